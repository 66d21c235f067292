//! The 2-D particle filter on a landmark map: CTRV prediction with Gaussian noise, nearest-
//! landmark association through [`NearestLandmarkLookup`], gated log-domain Gaussian weights,
//! ESS-triggered systematic resampling, KLD-adaptive particle count, and augmented-MCL recovery
//! with observation-driven pose hypotheses.
//!
//! One call of [`ParticleFilter::step`] is one filter cycle (predict, update, estimate,
//! resample). It never fails and never returns NaN: bad input is dropped or replaced, and the
//! returned [`PoseEstimate`](common::messages::PoseEstimate) says so in its `health`.
//!
//! Design notes. [`ParticleFilterConfig::default`] is the configuration for any vehicle: no
//! per-log constants. [`crate::evaluation::log_config`] is an example of a vehicle calibrated
//! offline (the Udacity kidnapped-vehicle log's measured timing, set by hand), kept for
//! comparison. Figures below without another source are on that log with
//! [`crate::evaluation`]'s protocol; "the family" is [`crate::synth::FAMILY`], 6 variants x 10
//! seeds of generated logs (`examples/synthetic_family.rs`).
//! - Self-calibrating motion model ([`MotionCalibration`], `calibration`): the speed over a step
//!   is `scale * (v + lookahead * dt * a)`, the yaw rate the control's plus a bias, and the
//!   direction of motion leads the heading by `yaw_rate * heading_lead`; the four parameters are
//!   fitted online by recursive least squares over 20-step windows of the filter's own estimates
//!   (dead reckoning between them), every 5 steps, with forgetting (60 windows), Huber weights,
//!   a weak prior around the configured values and bounds ([`CalibrationConfig`]). Measured:
//!   on the Udacity log it reaches lookahead 1.0-1.1 and lead 0.140-0.146 s (hand-measured: 1 and
//!   0.15 s); on the family, after 2000 steps, |error| at most 0.0007 in scale, 0.007 s in lead,
//!   0.0001 rad/s in bias and 0.19 steps in lookahead (identifiable only while accelerating).
//!   Convergence on the family (worst of 60 GPS-start runs, the step after which the estimate
//!   stays within 0.005 in scale, 0.001 rad/s in bias, 0.02 s in lead, 0.25 steps in
//!   lookahead): scale by step 180, bias by 110, lead by 400, lookahead by 900 (it is only seen
//!   while the speed changes). On the Udacity log the lead is 0.086 s at step 250 and 0.14 s by
//!   step 290 (its first sustained turn), which leaves 0.2-0.27 m errors around steps 250-270 on
//!   some seeds (see `tests/real_data.rs`).
//!   `speed_lookahead_steps` and `heading_lead_s` of the configuration are the starting values.
//! - Adaptive process noise ([`AdaptiveNoiseConfig`], `adaptive`): the noise is twice the
//!   magnitude of the mean signed correction of the predicted estimate (average over ~10 steps),
//!   bounded to 0.5-10x `motion_noise`: a model error of `d` per step shows as a steady correction
//!   `d` once the cloud lags, so the spread grows; random corrections average out, so it shrinks
//!   back when the model fits (on the Udacity log mostly at the lower bound, 5 mm / 0.00015 rad).
//!   The magnitude of the corrections would grow with the noise itself and ran away (a gain of 3
//!   on it put the noise at its cap and the cumulative mean error at 0.10 m).
//! - Estimate of the dominant cluster (`cluster`, `estimate`): while the cloud is compact
//!   (position standard deviation at most `cluster_cell_m`, 1 m) the weighted mean and
//!   covariance of all particles; otherwise particles fall into 1 m cells, touching occupied
//!   cells form clusters, and the estimate is the heaviest cluster's mean and covariance (as
//!   AMCL reports), never the mean of a multimodal cloud. [`StepDiagnostics`] reports the
//!   clusters and the dominant one's weight. The covariance is conservative: average NEES 1.9
//!   (3 would be consistent) on generated logs (`tests/synthetic_logs.rs`).
//! - Motion model: CTRV of a reference point `reference_offset_m` ahead of the centre of
//!   rotation (default 0, not calibrated), whose velocity leads the heading by
//!   `atan(offset * yaw_rate / speed)` plus the calibrated heading lead; the speed extrapolated
//!   with the last speed change by the calibrated lookahead (0: held over the step).
//! - Motion noise: additive Gaussian on (x, y, heading) after the CTRV step, nominal sigma
//!   (0.01 m, 0.01 m, 0.0003 rad) per step scaled by the adaptation above, and at least five times
//!   the nominal right after an initialisation (decaying over 50 steps, so a cloud that collapsed
//!   on a biased first update can still move).
//! - Robust motion model (Probabilistic Robotics' mixture models applied to motion): with prior
//!   probability `motion_outlier_prior` (default 0.001 per step; the log has 4 wrong controls in
//!   2443 steps, 0.0016) the control is wrong, and then either the translation did not happen
//!   ([`MotionComponent::Hold`]: a dropped odometry update; the log's vehicle stands still for a
//!   step while its controls say 0.6-0.9 m) or it was anything between none and twice the
//!   commanded one ([`MotionComponent::Spread`]). Every step `motion_outlier_fraction` (default
//!   0.05) of the particles, evenly spread over the set, sample the two outlier components (the
//!   spread ones stratified along the track); each particle counts with its component's prior
//!   over its share of the set, and the posterior is collapsed onto the heaviest component:
//!   normally the nominal one, and the outliers are moved back to nominal draws (nothing wasted);
//!   when the observations contradict the control, the whole previous set is moved by the
//!   winning outlier component. No threshold on residuals is involved; the prior is the only
//!   parameter. Measured: without the outlier components the error reaches 0.89 m at the
//!   log's wrong controls; priors of 0.0003 and 0.003 give the same runs as 0.001 on seeds
//!   1..=10, 0.01 raises false alarms (0.46 m); a fraction of 0.02 misses one wrong control on
//!   one global run (0.39 m), 0.1 is as good as 0.05.
//! - Fixed-lag decision between the motion components. The subsample test above is cheap but
//!   noisy, and one step's observations can be ambiguous however they are used. So when it
//!   leaves another component a posterior probability above `motion_hypothesis_min_probability`
//!   (default 1e-3; about 3% of the log's steps), the step is tested exactly: each such component
//!   moves the whole previous set, its mass is `ln prior + ln sum_i w_i L_i` over all particles,
//!   the heaviest branch becomes the set and the runner-up is kept as the alternative hypothesis
//!   for `motion_hypothesis_lag_steps` (default 3) further steps (or until its probability falls
//!   below the threshold), moved nominally and weighted
//!   by the same observations. Its log odds against the main set accumulate the two sets'
//!   evidence `ln sum_i w_i L_i` (with the main set's own component prior each step); as soon as
//!   they are positive the two swap. That is the MAP decision over the component sequence with
//!   a fixed lag, without a threshold on residuals. It cannot change the estimate *at* the
//!   ambiguous step, where that step's observations are all there is; it ends the excursion at
//!   the next step instead of letting the cloud drift back over many (seed 13: 12 steps at
//!   0.21-0.63 m before, one after). Measured with `log_config` on seeds 1..=40 (GPS and global start, 200
//!   particles): every step with either estimate 0.2 m or more off (after step 100) is a single
//!   step, at one of two kinds of steps: one of the log's two shortest wrong moves (step 1870,
//!   0.59 m with 9 observations; step 2443, 0.77 m with 5), or a step with a right control whose
//!   observations the "anything" component explains better than the nominal one (steps 1531 and
//!   1719: all six observations' noise points the same way along the track, 0.56-0.58 m on
//!   average, a 4.5-sigma event). 8 of the 40 runs fail the 0.2 m bound that way from a GPS
//!   start and 8 from a global one (seeds 12, 13, 18, 20, 30, 32, 34, 36; 0.49-0.76 m). The exact
//!   test on the whole set makes the same call at those steps (its log odds of "the control did
//!   not happen" at the 2443s missed on seeds 18 and 34 were -1.9 and -1.0, i.e. the observations there support
//!   the hold by 5.7 and 6.6 nats against the prior's 7.6); a larger prior trades those misses for
//!   false alarms, so the limit is the information of one step, not the estimator. CPU cost of
//!   the exact test and the alternative: +5-6% per run (CPU time at 200 and 1000 particles).
//! - Control artefacts: a yaw rate wrapped by `2 pi / dt` (the log's heading wraps at 2 pi) is
//!   unwrapped by wrapping `yaw_rate * dt` to (-pi, pi].
//! - Likelihood: each observation contributes `-0.5 min(d^2, gate^2)`, `d` its Mahalanobis distance
//!   to the associated landmark; the gate keeps one outlier from wiping out a good particle and
//!   keeps every weight finite.
//!
//! Code map: [`config`] (parameters and their validation), [`input`] (what a step consumes),
//! `calibration` (the online fit of the motion model), `adaptive` (what a step teaches the noise
//! and the calibration), `cluster` (the particle clusters),
//! `particles` (the structure-of-arrays particle set), `init` (GPS, global and kidnap
//! initialisation), `motion` (CTRV prediction and the outlier components), `likelihood`
//! (association and the gated weights), `hypotheses` (the motion-component decision and the
//! fixed-lag alternative), `recovery` (augmented MCL and pose hypotheses), `estimate` (the
//! weighted mean and covariance), `resampling` (ESS-triggered, KLD-adaptive), `step` (one
//! cycle, in named phases), `math` (log-sum-exp and the fast exponential) and `simd` (the
//! runtime dispatch of the hot loops to AVX-512 or AVX2 where the CPU has them, with the same
//! results).

mod adaptive;
mod calibration;
mod cluster;
mod config;
mod estimate;
mod hypotheses;
mod init;
mod input;
mod likelihood;
mod math;
mod motion;
mod particles;
mod recovery;
mod resampling;
mod simd;
mod step;
#[cfg(test)]
mod tests;

pub use calibration::MotionCalibration;
pub use config::{
    AdaptiveNoiseConfig, CalibrationConfig, ConfigError, KldConfig, ParticleFilterConfig, PoseSigma, RecoveryConfig,
};
pub use input::{Control, GpsFix, StepInput};
pub use motion::MotionComponent;
pub use particles::observation_in_map;
pub use step::StepDiagnostics;

use crate::association::NearestLandmarkLookup;
use crate::noise::NormalTable;
use calibration::Calibrator;
use common::geometry::{Pose2, Vec2};
use common::maps::LandmarkMap;
use hypotheses::Alternative;
use particles::Particles;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The particle filter (see the module docs).
#[derive(Debug, Clone)]
pub struct ParticleFilter {
    config: ParticleFilterConfig,
    lookup: NearestLandmarkLookup,
    /// Ordered landmark pairs (distance, i, j) sorted by distance, for pose hypotheses.
    landmark_pairs: Vec<(f64, u32, u32)>,
    bounds: (Vec2, Vec2),
    rng: ChaCha8Rng,
    normal_table: NormalTable,
    particles: Particles,
    spare: Particles,
    /// Per particle: the motion component that moved it in the last prediction.
    outlier_flags: Vec<MotionComponent>,
    /// The outlier particles of the last prediction: index and the along-track offset (x, y) added.
    outlier_offsets: Vec<(usize, f64, f64)>,
    /// `ln w_i`, normalised.
    log_weights: Vec<f64>,
    weights: Vec<f64>,
    log_likelihoods: Vec<f64>,
    observations: Vec<Vec2>,
    near_observations: Vec<Vec2>,
    far_observations: Vec<Vec2>,
    indices: Vec<usize>,
    bin_keys: Vec<u64>,
    initialised: bool,
    steps_since_init: u32,
    /// Speed and dt of the last control used in a prediction, for the acceleration.
    previous_speed: Option<(f64, f64)>,
    best: Pose2,
    mean: Pose2,
    covariance: [[f64; 3]; 3],
    w_slow: f64,
    w_fast: f64,
    diagnostics: StepDiagnostics,
    /// The alternative motion hypothesis, while the fixed-lag decision is open.
    alternative: Option<Alternative>,
    /// Scratch buffers of the alternative.
    alternative_spare: Particles,
    alternative_log_likelihoods: Vec<f64>,
    /// Scratch buffers of the prediction's noise.
    noise_draws: motion::NoiseDraws,
    /// The motion model's current calibration (the configured values without a calibrator).
    calibration: MotionCalibration,
    calibrator: Option<Calibrator>,
    /// Average signed correction of the predicted estimate by the observations: along track and
    /// lateral (m) and heading (rad), for the adaptive noise.
    mean_correction: [f64; 3],
    /// Scratch buffers of the clustering.
    clusters: cluster::ClusterScratch,
    /// Scratch buffers of the restored outliers' fit.
    fit_scratch: likelihood::FitScratch,
    /// Scratch buffer of the subsample test's posterior terms.
    subsample_terms: Vec<f64>,
}

impl ParticleFilter {
    /// Builds a filter on `map`. The filter has no particles until it is initialised (explicitly
    /// or by the first [`step`](Self::step): from its GPS fix, else globally).
    pub fn new(config: ParticleFilterConfig, map: LandmarkMap, seed: u64) -> Result<Self, ConfigError> {
        config.validate()?;
        let Some(bounds) = map.bounds() else {
            return Err(ConfigError::new("map", "is empty: no landmarks"));
        };
        let gate_m = config.gate_sigmas * config.observation_sigma_x_m.max(config.observation_sigma_y_m);
        // The margin covers the gate, so points outside the grid are gated anyway.
        let lookup = NearestLandmarkLookup::new(map, config.lookup_cell_m, gate_m * (1.0 + 1e-9) + 1e-9);
        let positions = lookup.positions();
        let mut landmark_pairs = Vec::new();
        for (i, a) in positions.iter().enumerate() {
            for (j, b) in positions.iter().enumerate() {
                let distance = a.distance(*b);
                if i != j && distance <= 2.0 * config.sensor_range_m {
                    landmark_pairs.push((distance, i as u32, j as u32));
                }
            }
        }
        landmark_pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let start = MotionCalibration {
            speed_lookahead_steps: config.speed_lookahead_steps,
            heading_lead_s: config.heading_lead_s,
            ..MotionCalibration::default()
        };
        let calibrator = config.calibration.map(|c| Calibrator::new(c, start, config.reference_offset_m));
        let calibration = calibrator.as_ref().map_or(start, Calibrator::estimate);
        let mut filter = Self {
            config,
            lookup,
            landmark_pairs,
            bounds,
            rng: ChaCha8Rng::seed_from_u64(seed),
            normal_table: NormalTable::new(),
            particles: Particles::default(),
            spare: Particles::default(),
            outlier_flags: Vec::new(),
            outlier_offsets: Vec::new(),
            log_weights: Vec::new(),
            weights: Vec::new(),
            log_likelihoods: Vec::new(),
            observations: Vec::new(),
            near_observations: Vec::new(),
            far_observations: Vec::new(),
            indices: Vec::new(),
            bin_keys: Vec::new(),
            initialised: false,
            steps_since_init: 0,
            previous_speed: None,
            best: Pose2::default(),
            mean: Pose2::default(),
            covariance: [[0.0; 3]; 3],
            w_slow: 0.0,
            w_fast: 0.0,
            diagnostics: StepDiagnostics::default(),
            alternative: None,
            alternative_spare: Particles::default(),
            alternative_log_likelihoods: Vec::new(),
            noise_draws: motion::NoiseDraws::default(),
            calibration,
            calibrator,
            mean_correction: [0.0; 3],
            clusters: cluster::ClusterScratch::default(),
            fit_scratch: likelihood::FitScratch::default(),
            subsample_terms: Vec::new(),
        };
        filter.reset_noise_adaptation();
        Ok(filter)
    }

    /// The motion model's current calibration (see [`MotionCalibration`]).
    #[must_use]
    pub fn motion_calibration(&self) -> MotionCalibration {
        self.calibration
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &ParticleFilterConfig {
        &self.config
    }

    /// The map.
    #[must_use]
    pub fn map(&self) -> &LandmarkMap {
        self.lookup.map()
    }

    /// True once the filter has particles.
    #[must_use]
    pub fn is_initialised(&self) -> bool {
        self.initialised
    }

    /// Number of particles.
    #[must_use]
    pub fn particle_count(&self) -> usize {
        self.particles.len()
    }

    /// The particles and their normalised weights.
    pub fn particles(&self) -> impl Iterator<Item = (Pose2, f64)> + '_ {
        (0..self.particles.len()).map(|i| (self.particles.pose(i), self.weights[i]))
    }

    /// The highest-weight particle of the last update.
    #[must_use]
    pub fn best_particle(&self) -> Pose2 {
        self.best
    }

    /// The estimate of the last update: the weighted mean (circular for the heading) of the
    /// dominant cluster of particles, which is the whole set when it is compact.
    #[must_use]
    pub fn weighted_mean(&self) -> Pose2 {
        self.mean
    }

    /// Diagnostics of the last step.
    #[must_use]
    pub fn diagnostics(&self) -> &StepDiagnostics {
        &self.diagnostics
    }
}
