//! The filter's parameters ([`ParticleFilterConfig`] with its KLD and recovery parts, the
//! [`PoseSigma`] they use) and their validation; read the parent module's docs for what each
//! setting does and how it was measured.

use serde::{Deserialize, Serialize};

/// Standard deviations of a pose: x, y and heading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseSigma {
    /// Along map x, metres.
    pub x_m: f64,
    /// Along map y, metres.
    pub y_m: f64,
    /// Heading, radians.
    pub heading_rad: f64,
}

impl PoseSigma {
    /// A sigma from its three components.
    #[must_use]
    pub const fn new(x_m: f64, y_m: f64, heading_rad: f64) -> Self {
        Self { x_m, y_m, heading_rad }
    }

    pub(super) fn is_valid(&self) -> bool {
        [self.x_m, self.y_m, self.heading_rad].iter().all(|s| s.is_finite() && *s >= 0.0)
    }
}

/// KLD sampling (Fox, 2003): the particle count adapts to the spread of the posterior.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KldConfig {
    /// Bound on the Kullback-Leibler error.
    pub epsilon: f64,
    /// Upper `1 - delta` quantile of the standard normal.
    pub z_quantile: f64,
    /// Histogram bin size in x and y, metres.
    pub bin_xy_m: f64,
    /// Histogram bin size in heading, radians.
    pub bin_heading_rad: f64,
    /// Never fewer particles than this.
    pub min_particles: usize,
    /// Never more particles than this; also the size of a global initialisation.
    pub max_particles: usize,
}

impl Default for KldConfig {
    fn default() -> Self {
        Self {
            epsilon: 0.05,
            z_quantile: 2.326,
            bin_xy_m: 0.5,
            bin_heading_rad: 0.05,
            min_particles: 300,
            max_particles: 20_000,
        }
    }
}

/// Augmented MCL (Thrun, Burgard and Fox, Probabilistic Robotics, 8.3.5): random particles are
/// injected when the short-term average likelihood falls below the long-term one, and also while
/// the best particle cannot explain the observations at all.
///
/// Injected particles are drawn from the observations (two observations matched to two landmarks
/// at the same distance fix a pose), the best of a few candidates by their fit to all
/// observations; with fewer than three observations they are uniform over the map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RecoveryConfig {
    /// Smoothing of the long-term average likelihood.
    pub alpha_slow: f64,
    /// Smoothing of the short-term average likelihood.
    pub alpha_fast: f64,
    /// Inject with probability `max(0, 1 - w_fast / (ratio * w_slow))`.
    pub ratio: f64,
    /// The filter counts as lost when the best particle's mean squared Mahalanobis residual per
    /// observation exceeds this (with at least 3 observations; a kidnapped filter sees about
    /// `gate_sigmas^2`).
    pub lost_fit: f64,
    /// Fraction of the particles replaced at every step while lost.
    pub lost_injection_fraction: f64,
    /// Upper bound on the injected fraction.
    pub max_injection_fraction: f64,
    /// Candidates tried per injected particle.
    pub hypothesis_tries: usize,
    /// Noise added to an injected pose.
    pub hypothesis_sigma: PoseSigma,
}

impl Default for RecoveryConfig {
    fn default() -> Self {
        Self {
            alpha_slow: 0.001,
            alpha_fast: 0.1,
            ratio: 0.5,
            lost_fit: 10.0,
            lost_injection_fraction: 0.2,
            max_injection_fraction: 0.5,
            hypothesis_tries: 8,
            hypothesis_sigma: PoseSigma::new(0.1, 0.1, 0.005),
        }
    }
}

/// Online calibration of the motion model's systematic parameters (see
/// [`MotionCalibration`](super::MotionCalibration) and the parent module's docs): every
/// `stride_steps` the filter's own estimates `window_steps` apart are compared with dead
/// reckoning over the controls between them, and a recursive least-squares fit with forgetting
/// updates the parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CalibrationConfig {
    /// Steps between the two estimates a window compares.
    pub window_steps: u32,
    /// Steps between two windows.
    pub stride_steps: u32,
    /// Effective memory of the fit, windows (forgetting factor `1 - 1 / memory_windows`).
    pub memory_windows: f64,
    /// Prior standard deviations around the configured values (scale 1, the configured speed
    /// lookahead and heading lead, bias 0), in the order scale, lookahead (steps), lead (s),
    /// bias (rad/s).
    pub prior_sigma: [f64; 4],
    /// Lower bounds of the estimates, same order.
    pub lower: [f64; 4],
    /// Upper bounds of the estimates, same order.
    pub upper: [f64; 4],
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        Self {
            window_steps: 20,
            stride_steps: 5,
            memory_windows: 60.0,
            prior_sigma: [0.05, 0.5, 0.1, 0.02],
            lower: [0.8, -0.5, -0.2, -0.1],
            upper: [1.2, 1.5, 0.4, 0.1],
        }
    }
}

/// Process noise that follows the fit: the per-step motion noise is `gain` times the magnitude of
/// the recent mean signed correction the observations made to the predicted estimate
/// (exponential average with weight `smoothing` of the along-track, lateral and heading
/// corrections), for position and heading, bounded to `[min_factor, max_factor]` times
/// `motion_noise`. A model error of `d` per step shows as a steady correction of `d` per step
/// once the cloud lags, so the spread grows with it; random corrections average out (signed),
/// so a fitting model shrinks the noise back to the lower bound (the magnitude of the
/// corrections would grow with the noise itself and run away).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveNoiseConfig {
    /// Noise per unit of mean correction.
    pub gain: f64,
    /// Weight of the newest correction in the average.
    pub smoothing: f64,
    /// Lower bound, times `motion_noise`.
    pub min_factor: f64,
    /// Upper bound, times `motion_noise`.
    pub max_factor: f64,
}

impl Default for AdaptiveNoiseConfig {
    fn default() -> Self {
        Self { gain: 2.0, smoothing: 0.1, min_factor: 0.5, max_factor: 10.0 }
    }
}

/// Parameters of the particle filter. The defaults describe a generic vehicle whose motion
/// model calibrates itself online (see the module docs); [`crate::evaluation::log_config`] is an
/// example of a vehicle calibrated offline (the kidnapped-vehicle log's measured values).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParticleFilterConfig {
    /// Number of particles (tracking; a global initialisation uses `kld.max_particles` if set).
    pub particles: usize,
    /// Per-step motion noise added after the CTRV step.
    pub motion_noise: PoseSigma,
    /// After an initialisation the motion noise starts this many times larger and decays
    /// linearly to `motion_noise` over `warmup_steps`, so a cloud that collapsed on a biased first
    /// update can still move to the truth.
    pub warmup_noise_factor: f64,
    /// Length of the warm-up, steps.
    pub warmup_steps: u32,
    /// Distance of the tracked reference point ahead of the centre of rotation (the rear axle),
    /// metres. Its velocity leads the heading by `atan(offset * yaw_rate / speed)`; 0 is plain
    /// CTRV of the rear axle.
    pub reference_offset_m: f64,
    /// The speed applied over a step is the control's speed extrapolated this many steps ahead
    /// with the acceleration between the last two controls: 0 holds the control's speed over the
    /// step, 0.5 is the step's mean speed under constant acceleration, 1 the speed at the end of
    /// the step. With `calibration` this is the starting value of the estimate.
    pub speed_lookahead_steps: f64,
    /// The direction of motion leads the heading by `yaw_rate * heading_lead_s` (on top of the
    /// reference offset's slip), seconds: a heading that is logged late relative to the motion.
    /// With `calibration` this is the starting value of the estimate.
    pub heading_lead_s: f64,
    /// Robust motion model: the fraction of particles that every step sample the outlier
    /// components ([`MotionComponent::Hold`] and [`MotionComponent::Spread`], half each) to test
    /// the control against the observations (see the module docs). 0 disables the test.
    pub motion_outlier_fraction: f64,
    /// Prior probability that a step's control is wrong (shared equally by the two outlier
    /// components). Each particle counts with its component's prior over its share of the set,
    /// so the test does not depend on how many particles sample it.
    pub motion_outlier_prior: f64,
    /// Fixed-lag decision between motion components (see the module docs): when the step's test
    /// leaves another component with a posterior probability above
    /// `motion_hypothesis_min_probability`, that component's particle set is kept alongside for
    /// this many further steps and replaces the main set as soon as its accumulated evidence is
    /// larger. 0 decides on the step's observations alone.
    pub motion_hypothesis_lag_steps: u32,
    /// A motion component whose posterior probability after the step's test is above this is
    /// tested exactly (on the whole set) and kept as the alternative hypothesis.
    pub motion_hypothesis_min_probability: f64,
    /// Observation noise along the map x axis, metres.
    pub observation_sigma_x_m: f64,
    /// Observation noise along the map y axis, metres.
    pub observation_sigma_y_m: f64,
    /// Landmarks farther than this from a particle are not associated, metres.
    pub sensor_range_m: f64,
    /// Residuals beyond this many sigmas count as this many (robust, bounded likelihood).
    pub gate_sigmas: f64,
    /// Resample when the effective sample size falls below this fraction of the count.
    pub resample_ess_fraction: f64,
    /// Adaptive particle count; `None` keeps the count fixed.
    pub kld: Option<KldConfig>,
    /// Kidnap recovery; `None` disables injection.
    pub recovery: Option<RecoveryConfig>,
    /// Cell size of the association lookup grid, metres.
    pub lookup_cell_m: f64,
    /// Online motion calibration; `None` keeps the configured motion model.
    pub calibration: Option<CalibrationConfig>,
    /// Adaptive process noise; `None` keeps `motion_noise`.
    pub adaptive_noise: Option<AdaptiveNoiseConfig>,
    /// Cell size of the grid whose connected occupied cells form the clusters of the estimate,
    /// metres (see the parent module's docs).
    pub cluster_cell_m: f64,
}

impl Default for ParticleFilterConfig {
    fn default() -> Self {
        Self {
            particles: 200,
            motion_noise: PoseSigma::new(0.01, 0.01, 0.0003),
            reference_offset_m: 0.0,
            speed_lookahead_steps: 0.0,
            heading_lead_s: 0.0,
            warmup_noise_factor: 5.0,
            warmup_steps: 50,
            motion_outlier_fraction: 0.05,
            motion_outlier_prior: 0.001,
            motion_hypothesis_lag_steps: 3,
            motion_hypothesis_min_probability: 1e-3,
            observation_sigma_x_m: 0.3,
            observation_sigma_y_m: 0.3,
            sensor_range_m: 50.0,
            gate_sigmas: 4.0,
            resample_ess_fraction: 0.5,
            kld: None,
            recovery: Some(RecoveryConfig::default()),
            lookup_cell_m: crate::association::DEFAULT_CELL_M,
            calibration: Some(CalibrationConfig::default()),
            adaptive_noise: Some(AdaptiveNoiseConfig::default()),
            cluster_cell_m: 1.0,
        }
    }
}

impl ParticleFilterConfig {
    /// The configuration for a start without a fix: KLD sampling from `kld.max_particles` down
    /// to `particles`.
    #[must_use]
    pub fn global(particles: usize) -> Self {
        Self { particles, kld: Some(KldConfig { min_particles: particles, ..KldConfig::default() }), ..Self::default() }
    }
}

/// Why a [`ParticleFilter`] could not be built: the offending field and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid particle filter configuration: `{field}` {problem}")]
pub struct ConfigError {
    /// The offending field (`map` for the landmark map, `steps` for an empty data set).
    pub field: &'static str,
    /// What is wrong with it.
    pub problem: String,
}

impl ConfigError {
    /// An error for `field`.
    pub fn new(field: &'static str, problem: impl Into<String>) -> Self {
        Self { field, problem: problem.into() }
    }
}

impl ParticleFilterConfig {
    /// Checks every parameter that [`ParticleFilter::new`](super::ParticleFilter::new) relies on.
    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        let config = self;
        let positive = |value: f64, name: &'static str| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(ConfigError::new(name, format!("must be positive and finite, got {value}")))
            }
        };
        positive(config.observation_sigma_x_m, "observation_sigma_x_m")?;
        positive(config.observation_sigma_y_m, "observation_sigma_y_m")?;
        positive(config.sensor_range_m, "sensor_range_m")?;
        positive(config.gate_sigmas, "gate_sigmas")?;
        positive(config.lookup_cell_m, "lookup_cell_m")?;
        positive(config.cluster_cell_m, "cluster_cell_m")?;
        if let Some(c) = config.calibration {
            if c.window_steps == 0 || c.stride_steps == 0 || !(c.memory_windows >= 1.0) {
                return Err(ConfigError::new(
                    "calibration",
                    "needs window_steps, stride_steps >= 1 and memory_windows >= 1",
                ));
            }
            for k in 0..4 {
                positive(c.prior_sigma[k], "calibration.prior_sigma")?;
                if !(c.lower[k].is_finite() && c.upper[k].is_finite() && c.lower[k] <= c.upper[k]) {
                    return Err(ConfigError::new("calibration", "bounds must be finite with lower <= upper"));
                }
            }
        }
        if let Some(a) = config.adaptive_noise {
            positive(a.gain, "adaptive_noise.gain")?;
            positive(a.min_factor, "adaptive_noise.min_factor")?;
            if !(a.smoothing > 0.0 && a.smoothing <= 1.0 && a.max_factor >= a.min_factor && a.max_factor.is_finite()) {
                return Err(ConfigError::new(
                    "adaptive_noise",
                    "needs 0 < smoothing <= 1 and min_factor <= max_factor",
                ));
            }
        }
        if !config.warmup_noise_factor.is_finite() {
            return Err(ConfigError::new("warmup_noise_factor", "must be finite"));
        }
        if !config.heading_lead_s.is_finite() {
            return Err(ConfigError::new("heading_lead_s", "must be finite"));
        }
        if !config.speed_lookahead_steps.is_finite() {
            return Err(ConfigError::new("speed_lookahead_steps", "must be finite"));
        }
        if !config.reference_offset_m.is_finite() {
            return Err(ConfigError::new("reference_offset_m", "must be finite"));
        }
        if config.particles == 0 {
            return Err(ConfigError::new("particles", "must be at least 1"));
        }
        if !(0.0..1.0).contains(&config.motion_outlier_fraction) {
            return Err(ConfigError::new(
                "motion_outlier_fraction",
                format!("must be in [0, 1), got {}", config.motion_outlier_fraction),
            ));
        }
        if !(config.motion_outlier_prior > 0.0 && config.motion_outlier_prior < 1.0) {
            return Err(ConfigError::new(
                "motion_outlier_prior",
                format!("must be in (0, 1), got {}", config.motion_outlier_prior),
            ));
        }
        if !(config.motion_hypothesis_min_probability > 0.0 && config.motion_hypothesis_min_probability < 1.0) {
            return Err(ConfigError::new(
                "motion_hypothesis_min_probability",
                format!("must be in (0, 1), got {}", config.motion_hypothesis_min_probability),
            ));
        }
        if !config.motion_noise.is_valid() {
            return Err(ConfigError::new("motion_noise", "sigmas must be finite and non-negative"));
        }
        if let Some(kld) = config.kld {
            if kld.min_particles == 0 || kld.max_particles < kld.min_particles {
                return Err(ConfigError::new("kld", "needs 1 <= min_particles <= max_particles"));
            }
            positive(kld.bin_xy_m, "kld.bin_xy_m")?;
            positive(kld.bin_heading_rad, "kld.bin_heading_rad")?;
        }
        Ok(())
    }
}
