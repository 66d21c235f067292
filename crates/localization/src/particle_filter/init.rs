//! Initialisation: particles around a GPS fix (also what a kidnapping looks like), uniform over
//! the map for a global start, and the uniform weights they start with.

use super::ParticleFilter;
use super::config::PoseSigma;
use super::input::GpsFix;
use super::math::normal;
use common::geometry::Pose2;
use rand::RngExt;
use std::f64::consts::PI;

impl ParticleFilter {
    pub(super) fn reset_weights(&mut self) {
        let n = self.particles.len();
        let uniform = 1.0 / n.max(1) as f64;
        self.weights.clear();
        self.weights.resize(n, uniform);
        self.log_weights.clear();
        self.log_weights.resize(n, uniform.ln());
    }

    pub(super) fn sanitized_sigma(sigma: PoseSigma) -> PoseSigma {
        let clean = |s: f64| if s.is_finite() { s.abs() } else { 0.0 };
        PoseSigma::new(clean(sigma.x_m), clean(sigma.y_m), clean(sigma.heading_rad))
    }

    /// Replaces the particle set by `count` particles drawn around `pose`, keeping the recovery
    /// statistics (this is what a kidnapping looks like to the filter).
    pub fn replace_particles_around(&mut self, pose: Pose2, sigma: PoseSigma, count: usize) {
        let sigma = Self::sanitized_sigma(sigma);
        let pose = if pose.is_finite() { pose } else { self.mean };
        self.particles.clear();
        for _ in 0..count.max(1) {
            let x = pose.x_m + sigma.x_m * normal(&mut self.rng);
            let y = pose.y_m + sigma.y_m * normal(&mut self.rng);
            let heading = pose.heading_rad + sigma.heading_rad * normal(&mut self.rng);
            self.particles.push(x, y, heading);
        }
        self.reset_weights();
        self.set_estimates_unweighted();
        self.initialised = true;
        self.steps_since_init = 0;
        self.alternative = None;
        self.restart_motion_learning();
    }

    /// Initialises `config.particles` particles around a fix.
    pub fn init_from_fix(&mut self, fix: &GpsFix) {
        self.replace_particles_around(fix.pose, fix.sigma, self.config.particles);
        self.previous_speed = None;
        self.w_slow = 0.0;
        self.w_fast = 0.0;
    }

    /// Initialises uniformly over the map's extent and all headings, with `kld.max_particles`
    /// particles when KLD sampling is on (else `config.particles`).
    pub fn init_global(&mut self) {
        let count = self.config.kld.map_or(self.config.particles, |kld| kld.max_particles);
        self.particles.clear();
        for _ in 0..count {
            let pose = self.uniform_pose();
            self.particles.push(pose.x_m, pose.y_m, pose.heading_rad);
        }
        self.reset_weights();
        self.set_estimates_unweighted();
        self.previous_speed = None;
        self.w_slow = 0.0;
        self.w_fast = 0.0;
        self.initialised = true;
        self.steps_since_init = 0;
        self.alternative = None;
        self.restart_motion_learning();
    }

    /// After an initialisation: the calibration's window restarts (the fit is kept, it is a
    /// property of the vehicle) and so does the noise average.
    fn restart_motion_learning(&mut self) {
        if let Some(calibrator) = &mut self.calibrator {
            calibrator.clear_window();
        }
        self.reset_noise_adaptation();
    }

    pub(super) fn uniform_pose(&mut self) -> Pose2 {
        let (lo, hi) = self.bounds;
        let x = if hi.x > lo.x { self.rng.random_range(lo.x..hi.x) } else { lo.x };
        let y = if hi.y > lo.y { self.rng.random_range(lo.y..hi.y) } else { lo.y };
        Pose2::new(x, y, self.rng.random_range(-PI..PI))
    }

    pub(super) fn set_estimates_unweighted(&mut self) {
        self.compute_estimates();
        self.best = self.mean;
    }
}
