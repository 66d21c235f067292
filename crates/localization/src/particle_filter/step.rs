//! One filter cycle, [`ParticleFilter::step`], in named phases: take the observations, initialise
//! if needed, predict (with the speed extrapolation and the warm-up noise), update (the motion
//! decision, recovery, the weights), advance the fixed-lag alternative, estimate and resample.
//! [`StepDiagnostics`] says what happened.

use super::ParticleFilter;
use super::adaptive::LearningInput;
use super::calibration::MotionCalibration;
use super::config::PoseSigma;
use super::hypotheses::Alternative;
use super::input::{Control, StepInput};
use super::motion::{MotionComponent, OutlierPlan, StepMotion};
use common::messages::{Health, PoseEstimate};
use common::time::Stamp;
use serde::{Deserialize, Serialize};

/// What happened in the last step, for logs and runners.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepDiagnostics {
    /// Particles after the step.
    pub particles: usize,
    /// Effective sample size after the update (before resampling).
    pub effective_sample_size: f64,
    /// Whether the set was resampled.
    pub resampled: bool,
    /// Particles replaced by recovery hypotheses.
    pub injected: usize,
    /// Particles moved by the outlier component of the motion model.
    pub motion_outliers: usize,
    /// The motion component the step's posterior was collapsed onto: `Nominal` unless the
    /// observations contradicted the control.
    pub motion_component: MotionComponent,
    /// True when the alternative motion hypothesis of an earlier step (see
    /// [`ParticleFilterConfig::motion_hypothesis_lag_steps`]) overtook the main one in this step
    /// and replaced it.
    pub motion_hypothesis_revised: bool,
    /// Mean squared Mahalanobis residual per observation of the best particle (0 without
    /// observations).
    pub best_fit: f64,
    /// Observations used.
    pub observations_used: usize,
    /// Short-term average likelihood per observation.
    pub w_fast: f64,
    /// Long-term average likelihood per observation.
    pub w_slow: f64,
    /// The motion noise of the step's prediction (adaptive, warm-up included).
    pub motion_noise: PoseSigma,
    /// The motion calibration after the step.
    pub calibration: MotionCalibration,
    /// Clusters of the particle set (1 when it is compact).
    pub clusters: usize,
    /// Weight of the cluster the estimate is of.
    pub cluster_weight: f64,
}

impl Default for StepDiagnostics {
    fn default() -> Self {
        Self {
            particles: 0,
            effective_sample_size: 0.0,
            resampled: false,
            injected: 0,
            motion_outliers: 0,
            motion_component: MotionComponent::Nominal,
            motion_hypothesis_revised: false,
            best_fit: 0.0,
            observations_used: 0,
            w_fast: 0.0,
            w_slow: 0.0,
            motion_noise: PoseSigma::new(0.0, 0.0, 0.0),
            calibration: MotionCalibration::default(),
            clusters: 1,
            cluster_weight: 1.0,
        }
    }
}

/// The input's control and step length, with non-finite values replaced (and said so).
fn sanitized_control(input: &StepInput, reasons: &mut Vec<String>) -> (Control, f64) {
    let mut control = input.control;
    let mut dt_s = input.dt_s;
    if !(control.speed_mps.is_finite() && control.yaw_rate_radps.is_finite()) {
        reasons.push("non-finite control ignored".into());
        control = Control::default();
    }
    if !(dt_s.is_finite() && dt_s >= 0.0) {
        reasons.push(format!("invalid dt {dt_s} s treated as 0"));
        dt_s = 0.0;
    }
    (control, dt_s)
}

impl ParticleFilter {
    /// One filter cycle: initialise if needed, predict, update, estimate, resample.
    pub fn step(&mut self, input: &StepInput) -> PoseEstimate {
        let mut reasons: Vec<String> = Vec::new();
        let previous_mean = self.mean;
        let previous_speed = self.previous_speed;
        self.take_observations(input, &mut reasons);
        let just_initialised = self.ensure_initialised(input);
        let (control, dt_s) = sanitized_control(input, &mut reasons);
        let predicted = !just_initialised && dt_s > 0.0;
        let motion = if predicted {
            self.predicted_motion(control, dt_s)
        } else {
            StepMotion {
                control,
                dt_s,
                noise: self.config.motion_noise,
                heading_lead_s: self.calibration.heading_lead_s,
            }
        };
        let motion_outliers = self.predict_step(motion, predicted);
        self.diagnostics = StepDiagnostics {
            observations_used: self.observations.len(),
            motion_outliers,
            motion_noise: motion.noise,
            ..StepDiagnostics::default()
        };
        let (main_log_evidence, new_alternative) = if self.observations.is_empty() {
            (None, None)
        } else {
            self.update(motion, motion_outliers, &mut reasons)
        };
        if predicted {
            let alternative_log_prior =
                if motion_outliers > 0 { self.component_log_prior(MotionComponent::Nominal) } else { 0.0 };
            self.advance_alternative(motion, main_log_evidence.map(|e| e - alternative_log_prior));
        }
        self.offer_alternative(new_alternative);
        let estimate = self.finish_step(input.stamp, &reasons);
        let learned = LearningInput { previous_mean, control, dt_s, previous_speed, nominal: reasons.is_empty() };
        self.learn_motion(motion, predicted.then_some(learned));
        estimate
    }

    /// Keeps the input's finite observations, split into the near ones (closer than the sensor
    /// range minus the gate: their landmark is always in range) and the far ones.
    fn take_observations(&mut self, input: &StepInput, reasons: &mut Vec<String>) {
        self.observations.clear();
        self.observations.extend(input.observations.iter().copied().filter(|o| o.is_finite()));
        let gate_m = self.config.gate_sigmas * self.config.observation_sigma_x_m.max(self.config.observation_sigma_y_m);
        let near_limit_m = self.config.sensor_range_m - gate_m;
        self.near_observations.clear();
        self.far_observations.clear();
        for o in &self.observations {
            if o.length() < near_limit_m {
                self.near_observations.push(*o);
            } else {
                self.far_observations.push(*o);
            }
        }
        let dropped = input.observations.len() - self.observations.len();
        if dropped > 0 {
            reasons.push(format!("{dropped} non-finite observation(s) ignored"));
        }
    }

    /// Initialises the filter if it has no particles yet (from the input's fix, else globally);
    /// returns whether it did.
    fn ensure_initialised(&mut self, input: &StepInput) -> bool {
        if self.initialised {
            return false;
        }
        match input.gps.filter(|fix| fix.pose.is_finite()) {
            Some(fix) => self.init_from_fix(&fix),
            None => self.init_global(),
        }
        true
    }

    /// The motion of a predicted step: the control calibrated by the current
    /// [`MotionCalibration`](super::MotionCalibration) (speed extrapolated with the last speed
    /// change and scaled, yaw rate biased), and the motion noise: the adaptive noise, or the
    /// warm-up noise while it is larger.
    fn predicted_motion(&mut self, control: Control, dt_s: f64) -> StepMotion {
        let calibrated = self.calibration.apply(control, dt_s, self.previous_speed);
        self.previous_speed = Some((control.speed_mps, dt_s));
        let base = self.config.motion_noise;
        self.steps_since_init = self.steps_since_init.saturating_add(1);
        let warmup = self.config.warmup_steps.max(1) as f64;
        let remaining = (1.0 - f64::from(self.steps_since_init) / warmup).max(0.0);
        let factor = 1.0 + (self.config.warmup_noise_factor.max(1.0) - 1.0) * remaining;
        let adapted = self.adapted_noise();
        let noise = if remaining > 0.0 {
            PoseSigma::new(
                adapted.x_m.max(base.x_m * factor),
                adapted.y_m.max(base.y_m * factor),
                adapted.heading_rad.max(base.heading_rad * factor),
            )
        } else {
            adapted
        };
        self.diagnostics.motion_noise = noise;
        StepMotion { control: calibrated, dt_s, noise, heading_lead_s: self.calibration.heading_lead_s }
    }

    /// Moves the particles by the mixture motion model (the previous set stays in `spare`);
    /// without a prediction every particle counts as nominal. Returns the number of outliers.
    fn predict_step(&mut self, motion: StepMotion, predicted: bool) -> usize {
        if predicted {
            let plan = OutlierPlan::Mixture(self.config.motion_outlier_fraction);
            let outliers = self.predict(motion, plan);
            std::mem::swap(&mut self.particles, &mut self.spare);
            outliers
        } else {
            self.outlier_flags.clear();
            self.outlier_flags.resize(self.particles.len(), MotionComponent::Nominal);
            self.outlier_offsets.clear();
            0
        }
    }

    /// The measurement update with the step's (non-empty) observations: the particles'
    /// likelihoods, the motion-component decision when the step tested the control, recovery,
    /// and the new weights. Returns the main set's log evidence (its log weighted mean
    /// likelihood plus its motion component's log prior), `None` when the weights were
    /// degenerate, and this step's alternative hypothesis, if any.
    fn update(
        &mut self,
        motion: StepMotion,
        motion_outliers: usize,
        reasons: &mut Vec<String>,
    ) -> (Option<f64>, Option<Alternative>) {
        let mut log_likelihoods = std::mem::take(&mut self.log_likelihoods);
        let mut best_log_likelihood = self.compute_log_likelihoods(&mut log_likelihoods);
        let n_obs = self.observations.len() as f64;
        let mut step_log_prior = 0.0;
        let mut new_alternative = None;
        if motion_outliers > 0 {
            let (component, alternative) = self.decide_motion_component(motion, &mut log_likelihoods);
            new_alternative = alternative;
            step_log_prior = self.component_log_prior(component);
            best_log_likelihood = log_likelihoods.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        }
        self.log_likelihoods = log_likelihoods;
        if let Some(recovery) = self.config.recovery {
            best_log_likelihood = self.recover(recovery, best_log_likelihood, reasons);
        }
        self.diagnostics.best_fit = -2.0 * best_log_likelihood / n_obs;
        let log_mean_likelihood = self.apply_log_likelihoods();
        match log_mean_likelihood {
            Some(log_mean) => self.update_recovery_averages((log_mean / n_obs).exp()),
            None => reasons.push("degenerate particle weights; reset to uniform".into()),
        }
        (log_mean_likelihood.map(|log_mean| log_mean + step_log_prior), new_alternative)
    }

    /// Estimates, resamples when the effective sample size is low, and reports.
    fn finish_step(&mut self, stamp: Stamp, reasons: &[String]) -> PoseEstimate {
        let ess = self.compute_estimates();
        let n = self.particles.len();
        self.diagnostics.effective_sample_size = ess;
        if ess < self.config.resample_ess_fraction * n as f64 {
            self.resample();
        }
        self.diagnostics.particles = self.particles.len();
        self.diagnostics.w_fast = self.w_fast;
        self.diagnostics.w_slow = self.w_slow;
        let health = if reasons.is_empty() { Health::Nominal } else { Health::degraded(reasons.join("; ")) };
        PoseEstimate { stamp, pose: self.mean, covariance: self.covariance, health }
    }
}
