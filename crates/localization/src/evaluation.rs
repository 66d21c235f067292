//! The upstream evaluation protocol of the kidnapped-vehicle project (see
//! `shared/data/README.md`), shared by the `kidnapped_vehicle` example and the tests.
//!
//! GPS-seeded initialisation with sigma (0.3 m, 0.3 m, 0.01 rad); every step predicts with the
//! previous row's control (dt 0.1 s), adds seeded Gaussian noise sigma 0.3 m to each observation,
//! updates and resamples; the score is the cumulative mean of the best particle's |dx|, |dy| and
//! wrapped |dyaw|; a run passes when from step 100 on those means stay under 1 m, 1 m and 0.05
//! rad. The protocol's noise has its own RNG stream, so the filter's draws do not change it. The
//! runner steps the filter through a caller-supplied closure (the example times it there).
//! [`log_config`] sets the measured properties of the log by hand (an offline-calibrated
//! vehicle, for comparison; the default configuration calibrates itself).
//!
//! Estimates: the upstream score (`mean_error_*`, `passed`) and `max_error_m` are of the
//! highest-weight particle; `rmse_*` and `max_mean_error_m` of the weighted mean, which is what
//! the filter outputs. The best particle is the noisier of the two (it follows one particle's
//! fit to the step's observations), and more so with more particles.

use crate::data::KidnappedVehicleData;
use crate::particle_filter::{
    ConfigError, GpsFix, MotionComponent, ParticleFilter, ParticleFilterConfig, PoseSigma, StepInput,
};
use common::geometry::{Pose2, Vec2};
use common::messages::PoseEstimate;
use common::time::Stamp;
use common::units::angle_diff;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Upstream time step, seconds.
pub const DT_S: f64 = 0.1;
/// Upstream GPS noise (also the spread of the initial particles).
pub const GPS_SIGMA: PoseSigma = PoseSigma::new(0.3, 0.3, 0.01);
/// Upstream observation noise, metres.
pub const OBSERVATION_SIGMA_M: f64 = 0.3;
/// The pass criteria are checked from this step on.
pub const CHECK_FROM_STEP: usize = 100;
/// Upstream limit on the cumulative mean position error, metres.
pub const MAX_MEAN_ERROR_M: f64 = 1.0;
/// Upstream limit on the cumulative mean yaw error, radians.
pub const MAX_MEAN_ERROR_YAW_RAD: f64 = 0.05;
/// A kidnapping carries the filter's belief this far away, metres.
pub const KIDNAP_DISTANCE_M: f64 = 50.0;
/// "Converged" and "recovered" mean the best particle is within this distance, metres.
pub const RECOVERED_M: f64 = 1.0;

/// The kidnapped-vehicle log's reference point moves like this (see [`log_config`]): the
/// direction of motion over a step leads the heading by `yaw_rate * 0.15 s`, seconds.
pub const LOG_HEADING_LEAD_S: f64 = 0.15;
/// The log's position advances with the speed of the next control row, i.e. the held speed
/// extrapolated one step with the last speed change (see [`log_config`]).
pub const LOG_SPEED_LOOKAHEAD_STEPS: f64 = 1.0;
/// Per-step motion noise for the log in x and y, metres (see [`log_config`]).
pub const LOG_MOTION_SIGMA_XY_M: f64 = 0.005;
/// Per-step motion noise for the log in heading, radians (see [`log_config`]).
pub const LOG_MOTION_SIGMA_HEADING_RAD: f64 = 0.0002;

/// `config` with the measured properties of the kidnapped-vehicle log set by hand, and the
/// online calibration and adaptive noise switched off: an example of a vehicle calibrated
/// offline, kept for comparison (`kidnapped_vehicle --log-config`) and for the tests that pin the
/// figures of that fixed model. The default configuration finds these values itself (its
/// [`MotionCalibration`](crate::MotionCalibration) reaches a speed lookahead of about 1 and a
/// heading lead of about 0.145 s on this log). Measured on `gt_data.txt` and `control_data.txt` over the 2439 steps whose
/// ground truth moves as commanded (predicting each step from the true pose), and with the
/// filter on seeds 1..=10 (GPS start, 200 particles; "error" is the largest best-particle /
/// weighted-mean error after step 100):
/// - [`LOG_SPEED_LOOKAHEAD_STEPS`] = 1: the log's displacement from step i to i + 1 is row
///   i + 1's speed times dt (residual sd 2.8 mm), not row i's (sd 5.3 mm, and 2 cm short per step
///   while braking at 2 m/s^2, 0.31 m over the 15 braking steps before steps 237 and 1870: the
///   cause of the 0.21-0.29 m errors of the earlier filter). The filter only has rows up to i, so
///   it extrapolates: sd 2.8 mm, at most 2.5 cm over any 20 steps. Error 0.17 / 0.13 m with it;
///   0.35 / 0.34 m with 0.5 (a constant-acceleration mean speed); 0.57 / 0.56 m with 0 (held).
/// - [`LOG_HEADING_LEAD_S`] = 0.15 s with `reference_offset_m` = 0: the log moves along the
///   heading of step i + 2, 1.5 steps beyond the mid-step heading a CTRV chord follows (lateral
///   residual sd 2.1 mm). The earlier model, a reference point 1.1 m ahead (`atan(1.1 m *
///   yaw_rate / speed)`), fits fast turns but not slow ones (its best offset is 0.56 m at
///   2-4 m/s and 1.24 m at 8-10 m/s), drifts 0.19 m sideways over 20 steps of the slow turn
///   after step 1870, and gives error 0.28 / 0.26 m.
/// - [`LOG_MOTION_SIGMA_XY_M`] = 5 mm (twice the residual sd above) and
///   [`LOG_MOTION_SIGMA_HEADING_RAD`] = 0.0002 rad (the yaw rate reproduces the heading change
///   to 3.4e-5 rad): the cloud stays tight, which matters most for the best particle. Error
///   0.17 / 0.13 m (global 0.18 / 0.13 m); 4, 6 and 7.5 mm each put one run's best particle at
///   0.21 m; the generic 10 mm with 0.0003 rad puts 7 of 20 runs' best particle at 0.21 m (the
///   weighted mean stays at 0.13 m); 0.0003 rad raises the mean yaw error from 0.0011 to 0.0013
///   rad and one global run to 0.20 m.
#[must_use]
pub fn log_config(config: ParticleFilterConfig) -> ParticleFilterConfig {
    ParticleFilterConfig {
        reference_offset_m: 0.0,
        heading_lead_s: LOG_HEADING_LEAD_S,
        speed_lookahead_steps: LOG_SPEED_LOOKAHEAD_STEPS,
        motion_noise: PoseSigma::new(LOG_MOTION_SIGMA_XY_M, LOG_MOTION_SIGMA_XY_M, LOG_MOTION_SIGMA_HEADING_RAD),
        calibration: None,
        adaptive_noise: None,
        ..config
    }
}

/// How to run the protocol.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProtocolOptions {
    /// Seed of the protocol noise and of the filter.
    pub seed: u64,
    /// Start without a GPS fix.
    pub global: bool,
    /// Replace the particles at this step by particles around a pose 50 m away.
    pub kidnap_at: Option<usize>,
}

/// The scores of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProtocolSummary {
    /// Configured particle count (the global start's count when KLD sampling is on).
    pub particles: usize,
    /// Particles at the end of the run.
    pub final_particles: usize,
    /// Seed of the run.
    pub seed: u64,
    /// Whether the run started without a fix.
    pub global: bool,
    /// Steps run.
    pub steps: usize,
    /// Cumulative mean |dx| of the best particle, metres.
    pub mean_error_x_m: f64,
    /// Cumulative mean |dy| of the best particle, metres.
    pub mean_error_y_m: f64,
    /// Cumulative mean wrapped |dyaw| of the best particle, radians.
    pub mean_error_yaw_rad: f64,
    /// RMSE of the weighted-mean estimate in x, metres.
    pub rmse_x_m: f64,
    /// RMSE of the weighted-mean estimate in y, metres.
    pub rmse_y_m: f64,
    /// RMSE of the weighted-mean estimate in yaw, radians.
    pub rmse_yaw_rad: f64,
    /// Which estimate `max_error_m` measures: always `"best_particle"` (the upstream protocol's
    /// highest-weight particle); `max_mean_error_m` is the filter's output, the weighted mean.
    pub max_error_of: String,
    /// Largest position error of the best particle from step 100 on (a kidnapping's recovery
    /// excluded), metres.
    pub max_error_m: f64,
    /// The same for the weighted-mean estimate (the filter's [`PoseEstimate`]), metres.
    pub max_mean_error_m: f64,
    /// The upstream pass criteria.
    pub passed: bool,
    /// With `global`: the first step with best-particle error below 1 m.
    pub converged_step: Option<usize>,
    /// With `global`: the largest best-particle error after convergence (recovery excluded), metres.
    pub max_error_after_convergence_m: Option<f64>,
    /// With `global`: the same for the weighted mean, metres.
    pub max_mean_error_after_convergence_m: Option<f64>,
    /// The kidnapping step, if any.
    pub kidnap_at: Option<usize>,
    /// Steps from the kidnapping until the best particle is within 1 m again.
    pub recovery_steps: Option<usize>,
    /// Steps whose posterior the filter collapsed onto an outlier component of its motion model
    /// (the observations contradicted the control).
    pub motion_outlier_steps: usize,
    /// Steps at which the alternative motion hypothesis of an earlier, ambiguous step overtook
    /// the main one and replaced it (the fixed-lag decision revised the earlier step's).
    pub motion_hypothesis_revisions: usize,
    /// Steps with a degraded health.
    pub degraded_steps: usize,
    /// The filter's motion noise in x, metres per step.
    pub motion_sigma_x_m: f64,
    /// The filter's motion noise in y, metres per step.
    pub motion_sigma_y_m: f64,
    /// The filter's motion noise in heading, radians per step.
    pub motion_sigma_heading_rad: f64,
    /// The filter's reference point offset, metres.
    pub reference_offset_m: f64,
    /// The filter's heading lead, seconds.
    pub heading_lead_s: f64,
    /// The filter's speed lookahead, steps.
    pub speed_lookahead_steps: f64,
    /// The share of particles testing the outlier motion components.
    pub motion_outlier_fraction: f64,
    /// The prior probability of a wrong control per step.
    pub motion_outlier_prior: f64,
    /// The observation sigma the filter assumes, metres.
    pub observation_sigma_m: f64,
}

/// Runs the protocol on `data` with a filter built from `config`, stepping it through `step`
/// (normally `|filter, input| filter.step(input)`).
pub fn run_protocol(
    data: &KidnappedVehicleData,
    config: ParticleFilterConfig,
    options: ProtocolOptions,
    mut step_filter: impl FnMut(&mut ParticleFilter, &StepInput) -> PoseEstimate,
) -> Result<ProtocolSummary, ConfigError> {
    if data.steps() == 0 {
        return Err(ConfigError::new("steps", "is empty: the data set has no steps"));
    }
    let mut filter = ParticleFilter::new(config, data.map.clone(), options.seed)?;
    let mut protocol_rng = ChaCha8Rng::seed_from_u64(options.seed ^ 0x70c0_1d00_5eed_0001);
    let normal = |rng: &mut ChaCha8Rng| -> f64 { StandardNormal.sample(rng) };
    let truth0 = data.ground_truth[0];
    let gps = GpsFix {
        pose: Pose2::new(
            truth0.x_m + GPS_SIGMA.x_m * normal(&mut protocol_rng),
            truth0.y_m + GPS_SIGMA.y_m * normal(&mut protocol_rng),
            truth0.heading_rad + GPS_SIGMA.heading_rad * normal(&mut protocol_rng),
        ),
        sigma: GPS_SIGMA,
    };
    let steps = data.steps();
    let mut input = StepInput::default();
    let (mut sum_x, mut sum_y, mut sum_yaw) = (0.0, 0.0, 0.0);
    let (mut sq_x, mut sq_y, mut sq_yaw) = (0.0, 0.0, 0.0);
    let mut passed = true;
    let mut max_error_m: f64 = 0.0;
    let mut max_mean_error_m: f64 = 0.0;
    let mut converged_step = None;
    let mut max_after_convergence: f64 = 0.0;
    let mut max_mean_after_convergence: f64 = 0.0;
    let mut recovery_steps = None;
    let mut motion_outlier_steps = 0;
    let mut motion_hypothesis_revisions = 0;
    let mut degraded_steps = 0;
    for step in 0..steps {
        input.stamp = Stamp::from_nanos(step as i64 * 100_000_000);
        input.dt_s = DT_S;
        input.control = if step > 0 { data.controls[step - 1] } else { Default::default() };
        input.observations.clear();
        for observation in &data.observations[step] {
            let noise = Vec2::new(normal(&mut protocol_rng), normal(&mut protocol_rng)) * OBSERVATION_SIGMA_M;
            input.observations.push(*observation + noise);
        }
        input.gps = (step == 0 && !options.global).then_some(gps);
        let truth = data.ground_truth[step];
        if options.kidnap_at == Some(step) && filter.is_initialised() {
            let direction = protocol_rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let heading = protocol_rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let away = Pose2::new(
                truth.x_m + KIDNAP_DISTANCE_M * direction.cos(),
                truth.y_m + KIDNAP_DISTANCE_M * direction.sin(),
                heading,
            );
            let count = filter.particle_count();
            filter.replace_particles_around(away, GPS_SIGMA, count);
        }
        let estimate = step_filter(&mut filter, &input);
        motion_outlier_steps += usize::from(filter.diagnostics().motion_component != MotionComponent::Nominal);
        motion_hypothesis_revisions += usize::from(filter.diagnostics().motion_hypothesis_revised);
        degraded_steps += usize::from(!estimate.health.is_nominal());
        let best = filter.best_particle();
        let mean = estimate.pose;
        let (ex, ey) = ((best.x_m - truth.x_m).abs(), (best.y_m - truth.y_m).abs());
        let eyaw = angle_diff(best.heading_rad, truth.heading_rad).abs();
        sum_x += ex;
        sum_y += ey;
        sum_yaw += eyaw;
        let count = (step + 1) as f64;
        if step >= CHECK_FROM_STEP
            && (sum_x / count >= MAX_MEAN_ERROR_M
                || sum_y / count >= MAX_MEAN_ERROR_M
                || sum_yaw / count >= MAX_MEAN_ERROR_YAW_RAD)
        {
            passed = false;
        }
        sq_x += (mean.x_m - truth.x_m).powi(2);
        sq_y += (mean.y_m - truth.y_m).powi(2);
        sq_yaw += angle_diff(mean.heading_rad, truth.heading_rad).powi(2);
        let error_m = ex.hypot(ey);
        if converged_step.is_none() && error_m < RECOVERED_M {
            converged_step = Some(step);
        }
        let kidnapped = options.kidnap_at.is_some_and(|k| step >= k && recovery_steps.is_none());
        if let Some(k) = options.kidnap_at
            && kidnapped
            && error_m < RECOVERED_M
        {
            recovery_steps = Some(step - k);
        }
        if !kidnapped || recovery_steps.is_some() {
            let mean_error_m = (mean.x_m - truth.x_m).hypot(mean.y_m - truth.y_m);
            if step >= CHECK_FROM_STEP {
                max_error_m = max_error_m.max(error_m);
                max_mean_error_m = max_mean_error_m.max(mean_error_m);
            }
            if converged_step.is_some_and(|c| step > c) {
                max_after_convergence = max_after_convergence.max(error_m);
                max_mean_after_convergence = max_mean_after_convergence.max(mean_error_m);
            }
        }
    }
    let n = steps as f64;
    let config = filter.config();
    Ok(ProtocolSummary {
        particles: config.kld.map_or(config.particles, |k| k.max_particles),
        final_particles: filter.particle_count(),
        seed: options.seed,
        global: options.global,
        steps,
        mean_error_x_m: sum_x / n,
        mean_error_y_m: sum_y / n,
        mean_error_yaw_rad: sum_yaw / n,
        rmse_x_m: (sq_x / n).sqrt(),
        rmse_y_m: (sq_y / n).sqrt(),
        rmse_yaw_rad: (sq_yaw / n).sqrt(),
        max_error_of: "best_particle".into(),
        max_error_m,
        max_mean_error_m,
        passed,
        converged_step: converged_step.filter(|_| options.global),
        max_error_after_convergence_m: options.global.then_some(max_after_convergence),
        max_mean_error_after_convergence_m: options.global.then_some(max_mean_after_convergence),
        kidnap_at: options.kidnap_at,
        recovery_steps,
        motion_outlier_steps,
        motion_hypothesis_revisions,
        degraded_steps,
        motion_sigma_x_m: config.motion_noise.x_m,
        motion_sigma_y_m: config.motion_noise.y_m,
        motion_sigma_heading_rad: config.motion_noise.heading_rad,
        reference_offset_m: config.reference_offset_m,
        heading_lead_s: config.heading_lead_s,
        speed_lookahead_steps: config.speed_lookahead_steps,
        motion_outlier_fraction: config.motion_outlier_fraction,
        motion_outlier_prior: config.motion_outlier_prior,
        observation_sigma_m: config.observation_sigma_x_m,
    })
}
