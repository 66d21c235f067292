//! Augmented-MCL recovery: the short- and long-term likelihood averages, and the injection of
//! pose hypotheses drawn from the observations (two observations matched to a landmark pair at
//! the same distance) in place of the least likely particles.

use super::ParticleFilter;
use super::config::RecoveryConfig;
use super::math::normal;
use common::geometry::{Pose2, Vec2};
use rand::RngExt;

impl ParticleFilter {
    /// Augmented MCL, with the averages of the previous steps: injects pose hypotheses when the
    /// short-term average likelihood fell behind the long-term one or the best particle does not
    /// fit the observations. Returns the best log-likelihood, injected particles included.
    pub(super) fn recover(
        &mut self,
        recovery: RecoveryConfig,
        best_log_likelihood: f64,
        reasons: &mut Vec<String>,
    ) -> f64 {
        let n_obs = self.observations.len() as f64;
        let fit_before_injection = -2.0 * best_log_likelihood / n_obs;
        let mut inject_fraction = 0.0;
        if self.w_slow > 0.0 {
            inject_fraction = (1.0 - self.w_fast / (recovery.ratio * self.w_slow)).max(0.0);
        }
        if n_obs >= 3.0 && fit_before_injection > recovery.lost_fit {
            inject_fraction = inject_fraction.max(recovery.lost_injection_fraction);
            reasons.push(format!(
                "observations did not fit the map (mean squared residual {fit_before_injection:.1} sigma^2); \
                 injecting pose hypotheses"
            ));
        }
        inject_fraction = inject_fraction.min(recovery.max_injection_fraction);
        if inject_fraction > 0.0 {
            best_log_likelihood.max(self.inject(inject_fraction, recovery))
        } else {
            best_log_likelihood
        }
    }

    pub(super) fn update_recovery_averages(&mut self, mean_likelihood: f64) {
        let Some(recovery) = self.config.recovery else { return };
        if self.w_slow <= 0.0 {
            self.w_slow = mean_likelihood;
            self.w_fast = mean_likelihood;
        } else {
            self.w_slow += recovery.alpha_slow * (mean_likelihood - self.w_slow);
            self.w_fast += recovery.alpha_fast * (mean_likelihood - self.w_fast);
        }
    }

    /// Replaces the `fraction` of particles with the lowest posterior by pose hypotheses drawn
    /// from the current observations, with the mean prior weight and their own likelihood (a
    /// mixture proposal: they are weighted by the same observations as everybody else).
    /// Returns the best log-likelihood among them.
    pub(super) fn inject(&mut self, fraction: f64, recovery: RecoveryConfig) -> f64 {
        let n = self.particles.len();
        let count = ((fraction * n as f64) + self.rng.random::<f64>()).floor() as usize;
        let count = count.min(n.saturating_sub(1));
        if count == 0 {
            return f64::NEG_INFINITY;
        }
        self.indices.clear();
        self.indices.extend(0..n);
        let posterior = |i: usize| self.log_weights[i] + self.log_likelihoods[i];
        let mut order = std::mem::take(&mut self.indices);
        order.select_nth_unstable_by(count - 1, |&a, &b| posterior(a).total_cmp(&posterior(b)).then(a.cmp(&b)));
        let mean_log_weight = -(n as f64).ln();
        let n_obs = self.observations.len() as f64;
        let mut best = f64::NEG_INFINITY;
        for &index in &order[..count] {
            let (pose, fit) = self.sample_hypothesis(recovery);
            let (sin, cos) = pose.heading_rad.sin_cos();
            let p = &mut self.particles;
            (p.x[index], p.y[index], p.heading[index], p.cos[index], p.sin[index]) =
                (pose.x_m, pose.y_m, pose.heading_rad, cos, sin);
            let log_likelihood = -0.5 * fit * n_obs;
            self.log_weights[index] = mean_log_weight;
            self.log_likelihoods[index] = log_likelihood;
            best = best.max(log_likelihood);
        }
        self.indices = order;
        self.diagnostics.injected = count;
        best
    }

    /// A pose drawn from the observations: two observations matched to a landmark pair at the
    /// same distance; the best of `hypothesis_tries` by fit. Uniform over the map otherwise.
    pub(super) fn sample_hypothesis(&mut self, recovery: RecoveryConfig) -> (Pose2, f64) {
        let count = self.observations.len();
        let tolerance_m =
            self.config.gate_sigmas * self.config.observation_sigma_x_m.max(self.config.observation_sigma_y_m);
        let mut best: Option<(f64, Pose2)> = None;
        // Two observations fix a pose exactly, so they cannot tell a right match from a wrong one.
        if count >= 3 && !self.landmark_pairs.is_empty() {
            for _ in 0..recovery.hypothesis_tries.max(1) {
                let a = self.rng.random_range(0..count);
                let mut b = self.rng.random_range(0..count - 1);
                if b >= a {
                    b += 1;
                }
                let (oa, ob) = (self.observations[a], self.observations[b]);
                let separation = oa.distance(ob);
                if separation < 2.0 * tolerance_m {
                    continue;
                }
                let start = self.landmark_pairs.partition_point(|p| p.0 < separation - tolerance_m);
                let end = self.landmark_pairs.partition_point(|p| p.0 <= separation + tolerance_m);
                if end <= start {
                    continue;
                }
                let (_, i, j) = self.landmark_pairs[self.rng.random_range(start..end)];
                let (la, lb) = (self.lookup.positions()[i as usize], self.lookup.positions()[j as usize]);
                let heading = (lb - la).to_angle() - (ob - oa).to_angle();
                let (s, c) = heading.sin_cos();
                let position = la - Vec2::new(c * oa.x - s * oa.y, s * oa.x + c * oa.y);
                let sigma = recovery.hypothesis_sigma;
                let pose = Pose2::new(
                    position.x + sigma.x_m * normal(&mut self.rng),
                    position.y + sigma.y_m * normal(&mut self.rng),
                    heading + sigma.heading_rad * normal(&mut self.rng),
                );
                let fit = self.pose_fit(&pose);
                if best.is_none_or(|(best_fit, _)| fit < best_fit) {
                    best = Some((fit, pose));
                }
            }
        }
        match best {
            Some((fit, pose)) if pose.is_finite() => (pose, fit),
            _ => {
                let pose = self.uniform_pose();
                (pose, self.pose_fit(&pose))
            }
        }
    }
}
