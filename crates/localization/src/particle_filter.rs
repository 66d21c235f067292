//! The 2-D particle filter on a landmark map: CTRV prediction with Gaussian noise, nearest-
//! landmark association through [`NearestLandmarkLookup`], gated log-domain Gaussian weights,
//! ESS-triggered systematic resampling, KLD-adaptive particle count, and augmented-MCL recovery
//! with observation-driven pose hypotheses.
//!
//! One call of [`ParticleFilter::step`] is one filter cycle (predict, update, estimate,
//! resample). It never fails and never returns NaN: bad input is dropped or replaced, and the
//! returned [`PoseEstimate`] says so in its `health`.
//!
//! Design notes. The defaults of [`ParticleFilterConfig`] describe a generic vehicle; the
//! measured properties of the Udacity kidnapped-vehicle log are set by
//! [`crate::evaluation::log_config`], which documents each of them. The figures below are on that
//! log with [`crate::evaluation`]'s protocol, seeds 1..=10, GPS and global start, 200 particles,
//! unless they say otherwise.
//! - Motion model: CTRV of a reference point `reference_offset_m` ahead of the centre of
//!   rotation (default 0: the rear axle or centre, what the pose is usually given for), whose
//!   velocity leads the heading by `atan(offset * yaw_rate / speed) + yaw_rate * heading_lead_s`.
//!   The speed over a step can be extrapolated `speed_lookahead_steps` ahead with the last speed
//!   change (default 0: the control's speed is held over the step).
//! - Motion noise: additive Gaussian on (x, y, heading) after the CTRV step, default sigma
//!   (0.01 m, 0.01 m, 0.0003 rad) per step, five times larger right after an initialisation
//!   (decaying over 50 steps, so a cloud that collapsed on a biased first update can still move).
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
//!   0.21-0.63 m before, one after). Measured on seeds 1..=40 (GPS and global start, 200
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

use crate::association::NearestLandmarkLookup;
use crate::noise::NormalTable;
use crate::resample::{effective_sample_size, kld_bound, systematic_resample};
use common::geometry::{Pose2, Vec2};
use common::maps::LandmarkMap;
use common::messages::{Health, PoseEstimate};
use common::motion::CTRV_MIN_YAW_RATE_RADPS;
use common::time::Stamp;
use common::units::wrap_angle;
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The control applied over one step: speed and yaw rate.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Control {
    /// Forward speed, m/s.
    pub speed_mps: f64,
    /// Yaw rate, rad/s (counter-clockwise positive).
    pub yaw_rate_radps: f64,
}

/// The parts of the robust motion model (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum MotionComponent {
    /// The control was right: CTRV plus Gaussian noise.
    #[default]
    Nominal,
    /// The translation did not happen (a dropped wheel-odometry update, wheels spinning on the
    /// spot): the position holds, the heading still turns by the yaw rate.
    Hold,
    /// The translation was anything between none and twice the commanded one.
    Spread,
}

/// How a prediction uses the motion components.
#[derive(Debug, Clone, Copy, PartialEq)]
enum OutlierPlan {
    /// This fraction of the particles, evenly spread over the set, alternate between `Hold`
    /// and `Spread`; the rest are `Nominal`.
    Mixture(f64),
    /// Every particle takes this component.
    All(MotionComponent),
}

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

    fn is_valid(&self) -> bool {
        [self.x_m, self.y_m, self.heading_rad].iter().all(|s| s.is_finite() && *s >= 0.0)
    }
}

/// A GPS-like fix: a pose and its uncertainty.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GpsFix {
    /// The measured pose (map frame).
    pub pose: Pose2,
    /// Its standard deviations.
    pub sigma: PoseSigma,
}

/// What the filter consumes at every step.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StepInput {
    /// Time of the observations.
    pub stamp: Stamp,
    /// Time since the previous step, seconds (the control acts over it).
    pub dt_s: f64,
    /// The control applied since the previous step.
    pub control: Control,
    /// Landmark observations in the vehicle frame (x forward, y left), metres.
    pub observations: Vec<Vec2>,
    /// A GPS fix; used to initialise the filter when it has no particles yet.
    pub gps: Option<GpsFix>,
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

/// Parameters of the particle filter. The defaults describe a generic vehicle (see the module
/// docs); [`crate::evaluation::log_config`] adds the measured properties of the kidnapped-vehicle log.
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
    /// the step.
    pub speed_lookahead_steps: f64,
    /// The direction of motion leads the heading by `yaw_rate * heading_lead_s` (on top of the
    /// reference offset's slip), seconds: a heading that is logged late relative to the motion.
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

/// Why a [`ParticleFilter`] could not be built.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError(pub String);

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "invalid particle filter configuration: {}", self.0)
    }
}

impl std::error::Error for ConfigError {}

/// What happened in the last step, for logs and runners.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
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
}

/// The particle set as structure of arrays; `cos`/`sin` cache the heading's.
#[derive(Debug, Clone, Default)]
struct Particles {
    x: Vec<f64>,
    y: Vec<f64>,
    heading: Vec<f64>,
    cos: Vec<f64>,
    sin: Vec<f64>,
}

impl Particles {
    fn len(&self) -> usize {
        self.x.len()
    }

    fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.heading.clear();
        self.cos.clear();
        self.sin.clear();
    }

    fn push(&mut self, x: f64, y: f64, heading: f64) {
        let heading = wrap_angle(heading);
        let (sin, cos) = heading.sin_cos();
        self.x.push(x);
        self.y.push(y);
        self.heading.push(heading);
        self.cos.push(cos);
        self.sin.push(sin);
    }

    fn pose(&self, index: usize) -> Pose2 {
        Pose2 { x_m: self.x[index], y_m: self.y[index], heading_rad: self.heading[index] }
    }
}

/// The alternative motion hypothesis of the fixed-lag decision: the particle set that an earlier
/// step's runner-up motion component produced, moved nominally since.
#[derive(Debug, Clone)]
struct Alternative {
    particles: Particles,
    /// `ln w_i`, normalised.
    log_weights: Vec<f64>,
    /// ln of its posterior mass over the main set's, accumulated since it branched off.
    log_odds: f64,
    /// Steps of evidence still to come before the alternative is dropped.
    steps_left: u32,
}

/// One candidate of the exact motion-component test.
struct Branch {
    component: MotionComponent,
    particles: Particles,
    log_likelihoods: Vec<f64>,
    log_mass: f64,
}

/// `ln sum_i exp(log_weights_i + log_likelihoods_i)`.
fn log_sum_exp_sum(log_weights: &[f64], log_likelihoods: &[f64]) -> f64 {
    let max = log_weights.iter().zip(log_likelihoods).map(|(w, l)| w + l).fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return max;
    }
    let sum: f64 = log_weights.iter().zip(log_likelihoods).map(|(w, l)| exp_nonpositive(w + l - max)).sum();
    max + sum.ln()
}

/// `ln sum_i exp(log_values_i)`.
fn log_sum_exp(log_values: &[f64]) -> f64 {
    let max = log_values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return max;
    }
    max + log_values.iter().map(|v| exp_nonpositive(v - max)).sum::<f64>().ln()
}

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
}

/// Where an observation made from `pose` (vehicle frame: x forward, y left) lies in the map
/// frame: `map_from_vehicle * observation`, written out as in the weight loop.
#[inline]
#[must_use]
pub fn observation_in_map(pose: &Pose2, observation: Vec2) -> Vec2 {
    let (sin, cos) = pose.heading_rad.sin_cos();
    transform_observation(pose.x_m, pose.y_m, cos, sin, observation)
}

#[inline(always)]
fn transform_observation(x: f64, y: f64, cos: f64, sin: f64, o: Vec2) -> Vec2 {
    Vec2::new(x + cos * o.x - sin * o.y, y + sin * o.x + cos * o.y)
}

/// `exp(x)` for `x <= 0`, to about 2 ulp, without the libm call (the weight normalisation does
/// one per particle per step). Range reduction `x = n ln 2 + r` (Cody-Waite), a degree-12
/// Taylor polynomial for `exp(r)` on |r| <= ln 2 / 2 (truncation below 2e-16), and `2^n` from
/// the exponent bits. Below -708 (where the result would be subnormal) it returns 0; NaN gives NaN.
#[inline]
fn exp_nonpositive(x: f64) -> f64 {
    const LOG2_E: f64 = std::f64::consts::LOG2_E;
    // ln 2 split so that n * LN2_HI is exact (fdlibm's constants).
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    const ROUND: f64 = 6_755_399_441_055_744.0;
    if !(x >= -708.0) {
        return if x.is_nan() { x } else { 0.0 };
    }
    let x = x.min(0.0);
    let n = (x * LOG2_E + ROUND) - ROUND;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let mut p = 1.0 / 479_001_600.0;
    for k in (1..12).rev() {
        p = p * r + 1.0 / FACTORIALS[k];
    }
    let poly = p * r + 1.0;
    let scale = f64::from_bits(((n as i64 + 1023) as u64) << 52);
    poly * scale
}

/// k! for k in 0..12.
const FACTORIALS: [f64; 12] =
    [1.0, 1.0, 2.0, 6.0, 24.0, 120.0, 720.0, 5040.0, 40_320.0, 362_880.0, 3_628_800.0, 39_916_800.0];

/// The motion components, in the order of their indices.
const MOTION_COMPONENTS: [MotionComponent; 3] =
    [MotionComponent::Nominal, MotionComponent::Hold, MotionComponent::Spread];

/// The component with the largest of `log_masses`; a tie keeps the earlier (nominal first).
fn heaviest_component(log_masses: &[f64; 3]) -> MotionComponent {
    let mut winner = MotionComponent::Nominal;
    for component in MOTION_COMPONENTS {
        if log_masses[component as usize] > log_masses[winner as usize] {
            winner = component;
        }
    }
    winner
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

impl ParticleFilter {
    /// Builds a filter on `map`. The filter has no particles until it is initialised (explicitly
    /// or by the first [`step`](Self::step): from its GPS fix, else globally).
    pub fn new(config: ParticleFilterConfig, map: LandmarkMap, seed: u64) -> Result<Self, ConfigError> {
        let positive = |value: f64, name: &str| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(ConfigError(format!("{name} must be positive and finite, got {value}")))
            }
        };
        positive(config.observation_sigma_x_m, "observation_sigma_x_m")?;
        positive(config.observation_sigma_y_m, "observation_sigma_y_m")?;
        positive(config.sensor_range_m, "sensor_range_m")?;
        positive(config.gate_sigmas, "gate_sigmas")?;
        positive(config.lookup_cell_m, "lookup_cell_m")?;
        if !config.warmup_noise_factor.is_finite() {
            return Err(ConfigError("warmup_noise_factor must be finite".into()));
        }
        if !config.heading_lead_s.is_finite() {
            return Err(ConfigError("heading_lead_s must be finite".into()));
        }
        if !config.speed_lookahead_steps.is_finite() {
            return Err(ConfigError("speed_lookahead_steps must be finite".into()));
        }
        if !config.reference_offset_m.is_finite() {
            return Err(ConfigError("reference_offset_m must be finite".into()));
        }
        if config.particles == 0 {
            return Err(ConfigError("particles must be at least 1".into()));
        }
        if !(0.0..1.0).contains(&config.motion_outlier_fraction) {
            return Err(ConfigError(format!(
                "motion_outlier_fraction must be in [0, 1), got {}",
                config.motion_outlier_fraction
            )));
        }
        if !(config.motion_outlier_prior > 0.0 && config.motion_outlier_prior < 1.0) {
            return Err(ConfigError(format!(
                "motion_outlier_prior must be in (0, 1), got {}",
                config.motion_outlier_prior
            )));
        }
        if !(config.motion_hypothesis_min_probability > 0.0 && config.motion_hypothesis_min_probability < 1.0) {
            return Err(ConfigError(format!(
                "motion_hypothesis_min_probability must be in (0, 1), got {}",
                config.motion_hypothesis_min_probability
            )));
        }
        if !config.motion_noise.is_valid() {
            return Err(ConfigError("motion noise sigmas must be finite and non-negative".into()));
        }
        if let Some(kld) = config.kld {
            if kld.min_particles == 0 || kld.max_particles < kld.min_particles {
                return Err(ConfigError("kld needs 1 <= min_particles <= max_particles".into()));
            }
            positive(kld.bin_xy_m, "kld.bin_xy_m")?;
            positive(kld.bin_heading_rad, "kld.bin_heading_rad")?;
        }
        let Some(bounds) = map.bounds() else {
            return Err(ConfigError("the landmark map is empty".into()));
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
        Ok(Self {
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
        })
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

    /// The weighted mean of the last update (circular mean for the heading).
    #[must_use]
    pub fn weighted_mean(&self) -> Pose2 {
        self.mean
    }

    /// Diagnostics of the last step.
    #[must_use]
    pub fn diagnostics(&self) -> &StepDiagnostics {
        &self.diagnostics
    }

    fn reset_weights(&mut self) {
        let n = self.particles.len();
        let uniform = 1.0 / n.max(1) as f64;
        self.weights.clear();
        self.weights.resize(n, uniform);
        self.log_weights.clear();
        self.log_weights.resize(n, uniform.ln());
    }

    fn sanitized_sigma(sigma: PoseSigma) -> PoseSigma {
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
    }

    fn uniform_pose(&mut self) -> Pose2 {
        let (lo, hi) = self.bounds;
        let x = if hi.x > lo.x { self.rng.random_range(lo.x..hi.x) } else { lo.x };
        let y = if hi.y > lo.y { self.rng.random_range(lo.y..hi.y) } else { lo.y };
        Pose2::new(x, y, self.rng.random_range(-PI..PI))
    }

    fn set_estimates_unweighted(&mut self) {
        self.compute_estimates();
        self.best = self.mean;
    }

    /// One filter cycle: initialise if needed, predict, update, estimate, resample.
    pub fn step(&mut self, input: &StepInput) -> PoseEstimate {
        let mut reasons: Vec<String> = Vec::new();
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
        let mut just_initialised = false;
        if !self.initialised {
            match input.gps.filter(|fix| fix.pose.is_finite()) {
                Some(fix) => self.init_from_fix(&fix),
                None => self.init_global(),
            }
            just_initialised = true;
        }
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
        let predicted = !just_initialised && dt_s > 0.0;
        if predicted {
            let speed_mps = control.speed_mps;
            if let Some((previous_mps, previous_dt_s)) = self.previous_speed
                && self.config.speed_lookahead_steps != 0.0
            {
                let accel_mps2 = (speed_mps - previous_mps) / previous_dt_s;
                let extrapolated_mps = speed_mps + accel_mps2 * self.config.speed_lookahead_steps * dt_s;
                if extrapolated_mps.is_finite() {
                    control.speed_mps = extrapolated_mps;
                }
            }
            self.previous_speed = Some((speed_mps, dt_s));
        }
        let mut noise = self.config.motion_noise;
        if predicted {
            self.steps_since_init = self.steps_since_init.saturating_add(1);
            let warmup = self.config.warmup_steps.max(1) as f64;
            let remaining = (1.0 - f64::from(self.steps_since_init) / warmup).max(0.0);
            let factor = 1.0 + (self.config.warmup_noise_factor.max(1.0) - 1.0) * remaining;
            noise = PoseSigma::new(noise.x_m * factor, noise.y_m * factor, noise.heading_rad * factor);
        }
        let motion_outliers = if predicted {
            let plan = OutlierPlan::Mixture(self.config.motion_outlier_fraction);
            let outliers = self.predict(control, dt_s, noise, plan);
            std::mem::swap(&mut self.particles, &mut self.spare);
            outliers
        } else {
            self.outlier_flags.clear();
            self.outlier_flags.resize(self.particles.len(), MotionComponent::Nominal);
            self.outlier_offsets.clear();
            0
        };
        self.diagnostics = StepDiagnostics {
            observations_used: self.observations.len(),
            motion_outliers,
            ..StepDiagnostics::default()
        };
        let mut new_alternative = None;
        let mut step_log_prior = 0.0;
        let mut main_log_evidence = None;
        if !self.observations.is_empty() {
            let mut log_likelihoods = std::mem::take(&mut self.log_likelihoods);
            let mut best_log_likelihood = self.compute_log_likelihoods(&mut log_likelihoods);
            let n_obs = self.observations.len() as f64;
            if motion_outliers > 0 {
                let estimated = self.estimate_component_log_masses(&log_likelihoods);
                let winner = heaviest_component(&estimated);
                // The other components the subsample cannot rule out (posterior probability above
                // the threshold) are tested exactly and the runner-up is kept (fixed-lag decision).
                let keep_log_odds = self.config.motion_hypothesis_min_probability.ln();
                let ambiguous = self.config.motion_hypothesis_lag_steps > 0
                    && MOTION_COMPONENTS
                        .iter()
                        .any(|&c| c != winner && estimated[c as usize] - estimated[winner as usize] > keep_log_odds);
                if winner == MotionComponent::Nominal || ambiguous {
                    // The outliers moved back are nominal draws: score them where they are.
                    self.restore_outliers();
                    for &(index, _, _) in &self.outlier_offsets {
                        log_likelihoods[index] = -0.5 * self.pose_fit(&self.particles.pose(index)) * n_obs;
                    }
                }
                let component = if ambiguous {
                    let (component, alternative) =
                        self.exact_motion_test(&estimated, keep_log_odds, control, dt_s, noise, &mut log_likelihoods);
                    new_alternative = alternative;
                    component
                } else {
                    if winner != MotionComponent::Nominal {
                        // The control was wrong: the few outliers detected it, now the whole
                        // previous set (still in `spare`) is moved by the winning component.
                        std::mem::swap(&mut self.particles, &mut self.spare);
                        self.diagnostics.motion_outliers = self.predict(control, dt_s, noise, OutlierPlan::All(winner));
                        std::mem::swap(&mut self.particles, &mut self.spare);
                        self.compute_log_likelihoods(&mut log_likelihoods);
                    }
                    winner
                };
                self.diagnostics.motion_component = component;
                step_log_prior = self.component_log_prior(component);
                best_log_likelihood = log_likelihoods.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            }
            self.log_likelihoods = log_likelihoods;
            let fit_before_injection = -2.0 * best_log_likelihood / n_obs;
            if let Some(recovery) = self.config.recovery {
                // Augmented MCL, with the averages of the previous steps.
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
                    best_log_likelihood = best_log_likelihood.max(self.inject(inject_fraction, recovery));
                }
            }
            self.diagnostics.best_fit = -2.0 * best_log_likelihood / n_obs;
            let log_mean_likelihood = self.apply_log_likelihoods();
            match log_mean_likelihood {
                Some(log_mean) => self.update_recovery_averages((log_mean / n_obs).exp()),
                None => reasons.push("degenerate particle weights; reset to uniform".into()),
            }
            main_log_evidence = log_mean_likelihood.map(|log_mean| log_mean + step_log_prior);
        }
        if predicted {
            let alternative_log_prior =
                if motion_outliers > 0 { self.component_log_prior(MotionComponent::Nominal) } else { 0.0 };
            self.advance_alternative(control, dt_s, noise, main_log_evidence.map(|e| e - alternative_log_prior));
        }
        if let Some(new) = new_alternative
            && !self.diagnostics.motion_hypothesis_revised
            && self.alternative.as_ref().is_none_or(|old| old.log_odds < new.log_odds)
        {
            self.alternative = Some(new);
        }
        self.compute_estimates();
        let n = self.particles.len();
        let ess = effective_sample_size(&self.weights);
        self.diagnostics.effective_sample_size = ess;
        if ess < self.config.resample_ess_fraction * n as f64 {
            self.resample();
        }
        self.diagnostics.particles = self.particles.len();
        self.diagnostics.w_fast = self.w_fast;
        self.diagnostics.w_slow = self.w_slow;
        let health = if reasons.is_empty() { Health::Nominal } else { Health::degraded(reasons.join("; ")) };
        PoseEstimate { stamp: input.stamp, pose: self.mean, covariance: self.covariance, health }
    }

    /// Moves every particle by the motion model into `spare`: CTRV plus Gaussian noise; the
    /// outliers of `plan` then either drop the translation (`Hold`) or add an along-track offset
    /// stratified over `[-distance, distance]` (`Spread`). Records each particle's component and
    /// each outlier's offset; returns the number of outliers.
    fn predict(&mut self, control: Control, dt_s: f64, noise: PoseSigma, plan: OutlierPlan) -> usize {
        let source = std::mem::take(&mut self.particles);
        let mut target = std::mem::take(&mut self.spare);
        let outliers = self.predict_from(&source, &mut target, control, dt_s, noise, plan);
        self.particles = source;
        self.spare = target;
        outliers
    }

    /// [`predict`](Self::predict) from `source` into `target`.
    fn predict_from(
        &mut self,
        source: &Particles,
        target: &mut Particles,
        control: Control,
        dt_s: f64,
        noise: PoseSigma,
        plan: OutlierPlan,
    ) -> usize {
        // The log's yaw rate jumps by 2 pi / dt when its heading wraps: unwrap the heading change.
        let dtheta = wrap_angle(control.yaw_rate_radps * dt_s);
        let distance = control.speed_mps * dt_s;
        let (sin_d, cos_d) = dtheta.sin_cos();
        let straight = dtheta.abs() < CTRV_MIN_YAW_RATE_RADPS * dt_s;
        let radius = if straight { 0.0 } else { distance / dtheta };
        // The reference point moves on the same circle as the rear axle, along heading + slip.
        let offset_slip = if control.speed_mps.abs() > 1e-3 {
            (self.config.reference_offset_m * dtheta / dt_s.max(1e-9) / control.speed_mps).atan()
        } else {
            0.0
        };
        let slip = offset_slip + self.config.heading_lead_s * dtheta / dt_s.max(1e-9);
        let (sin_b, cos_b) = slip.sin_cos();
        let n = source.len();
        // Without a translation the outlier components coincide with the nominal one.
        let outliers = match plan {
            _ if distance == 0.0 || n == 0 => 0,
            OutlierPlan::Mixture(fraction) => {
                ((fraction * n as f64 + self.rng.random::<f64>()).floor() as usize).min(n)
            }
            OutlierPlan::All(MotionComponent::Nominal) => 0,
            OutlierPlan::All(_) => n,
        };
        // Outlier k sits at index floor(start + k * stride). In a mixture the even ones hold and
        // the odd ones spread; spread outlier j takes stratum (j + rotation) mod `spread_count`
        // of the along-track offset.
        let spread_count = match plan {
            OutlierPlan::Mixture(_) => outliers / 2,
            OutlierPlan::All(MotionComponent::Spread) => outliers,
            OutlierPlan::All(_) => 0,
        };
        let component_of = |k: usize| match plan {
            OutlierPlan::Mixture(_) if k.is_multiple_of(2) => (MotionComponent::Hold, 0),
            OutlierPlan::Mixture(_) => (MotionComponent::Spread, k / 2),
            OutlierPlan::All(component) => (component, k),
        };
        let stride = n as f64 / outliers.max(1) as f64;
        let start = self.rng.random::<f64>() * stride;
        let rotation = if spread_count > 0 { self.rng.random_range(0..spread_count) } else { 0 };
        self.outlier_flags.clear();
        self.outlier_flags.resize(n, MotionComponent::Nominal);
        self.outlier_offsets.clear();
        target.x.resize(n, 0.0);
        target.y.resize(n, 0.0);
        target.heading.resize(n, 0.0);
        target.cos.resize(n, 0.0);
        target.sin.resize(n, 0.0);
        // Small heading noise rotates the cached (cos, sin) by a Taylor series instead of a
        // sin_cos per particle (error below 1e-13 for |noise| < 0.05 rad, ~5 sigma at 0.01).
        let taylor = noise.heading_rad <= 0.01;
        let rng = &mut self.rng;
        let table = &self.normal_table;
        let (sx, sy, sh, sc, ss) =
            (&source.x[..n], &source.y[..n], &source.heading[..n], &source.cos[..n], &source.sin[..n]);
        let (tx, ty, th, tc, ts) = (
            &mut target.x[..n],
            &mut target.y[..n],
            &mut target.heading[..n],
            &mut target.cos[..n],
            &mut target.sin[..n],
        );
        for i in 0..n {
            let (c0, s0) = (sc[i], ss[i]);
            let (c, s) = (c0 * cos_b - s0 * sin_b, s0 * cos_b + c0 * sin_b);
            let (mut x, mut y) = (sx[i], sy[i]);
            if straight {
                x += distance * c;
                y += distance * s;
            } else {
                let s2 = s * cos_d + c * sin_d;
                let c2 = c * cos_d - s * sin_d;
                x += radius * (s2 - s);
                y += radius * (c - c2);
            }
            let [n1, n2, n3] = table.draw3(rng.next_u64());
            tx[i] = x + noise.x_m * n1;
            ty[i] = y + noise.y_m * n2;
            let epsilon = noise.heading_rad * n3;
            let mut heading = sh[i] + dtheta + epsilon;
            if heading > PI {
                heading -= 2.0 * PI;
            } else if heading <= -PI {
                heading += 2.0 * PI;
            }
            if !taylor {
                heading = wrap_angle(heading);
            }
            th[i] = heading;
            let (new_cos, new_sin) = if taylor {
                // Rotate by dtheta (exact) and by epsilon (Taylor), then renormalise (one Newton step).
                let (cd, sd) = (c0 * cos_d - s0 * sin_d, s0 * cos_d + c0 * sin_d);
                let e2 = epsilon * epsilon;
                let ce = 1.0 - e2 * (0.5 - e2 * (1.0 / 24.0));
                let se = epsilon * (1.0 - e2 * (1.0 / 6.0 - e2 * (1.0 / 120.0)));
                let (cn, sn) = (cd * ce - sd * se, sd * ce + cd * se);
                let correction = 1.5 - 0.5 * (cn * cn + sn * sn);
                (cn * correction, sn * correction)
            } else {
                let (sn, cn) = heading.sin_cos();
                (cn, sn)
            };
            tc[i] = new_cos;
            ts[i] = new_sin;
        }
        // The outliers, apart from the hot loop: the offset from the nominal prediction.
        for k in 0..outliers {
            let i = ((start + k as f64 * stride) as usize).min(n - 1);
            let (c0, s0) = (sc[i], ss[i]);
            let (c, s) = (c0 * cos_b - s0 * sin_b, s0 * cos_b + c0 * sin_b);
            let (component, j) = component_of(k);
            let (dx, dy) = if component == MotionComponent::Hold {
                // Minus the CTRV displacement.
                if straight {
                    (-distance * c, -distance * s)
                } else {
                    let s2 = s * cos_d + c * sin_d;
                    let c2 = c * cos_d - s * sin_d;
                    (-radius * (s2 - s), -radius * (c - c2))
                }
            } else {
                let stratum = (j + rotation) % spread_count.max(1);
                let u = (stratum as f64 + rng.random::<f64>()) / spread_count.max(1) as f64;
                let along = distance * (2.0 * u - 1.0);
                (along * c, along * s)
            };
            tx[i] += dx;
            ty[i] += dy;
            self.outlier_flags[i] = component;
            self.outlier_offsets.push((i, dx, dy));
        }
        outliers
    }

    /// Fills `out` with the log-likelihood of every particle and returns the largest.
    fn compute_log_likelihoods(&self, out: &mut Vec<f64>) -> f64 {
        self.log_likelihoods_of(&self.particles, out)
    }

    /// Fills `out` with the log-likelihood of every particle of `particles` and returns the largest.
    fn log_likelihoods_of(&self, particles: &Particles, out: &mut Vec<f64>) -> f64 {
        let inv_sx2 = 1.0 / (self.config.observation_sigma_x_m * self.config.observation_sigma_x_m);
        let inv_sy2 = 1.0 / (self.config.observation_sigma_y_m * self.config.observation_sigma_y_m);
        let gate2 = self.config.gate_sigmas * self.config.gate_sigmas;
        let range2 = self.config.sensor_range_m * self.config.sensor_range_m;
        let positions = self.lookup.positions();
        let lookup = &self.lookup;
        // A landmark within the gate of an observation closer than `range - gate` is always in
        // range, so only the far observations need the range test.
        let (near, far) = (&self.near_observations[..], &self.far_observations[..]);
        out.clear();
        let mut best = f64::NEG_INFINITY;
        let gated = |px: f64, py: f64| -> (f64, Option<Vec2>) {
            match positions.get(lookup.nearest_index_within_margin(px, py) as usize) {
                Some(landmark) => {
                    let (dx, dy) = (px - landmark.x, py - landmark.y);
                    let d2 = dx * dx * inv_sx2 + dy * dy * inv_sy2;
                    (if d2 < gate2 { d2 } else { gate2 }, Some(*landmark))
                }
                None => (gate2, None),
            }
        };
        let n = particles.len();
        let (xs, ys, coss, sins) = (&particles.x[..n], &particles.y[..n], &particles.cos[..n], &particles.sin[..n]);
        // Observation by observation, each particle's sum in the same order (near ones, then far
        // ones) as a particle-by-particle loop would add it. When the whole cloud's transformed
        // points of an observation fall where one landmark is nearest everywhere (the common
        // case: the cloud is much smaller than the spacing of the landmarks), that landmark
        // serves all particles without a lookup each; the results are the same bits either way.
        out.resize(n, 0.0);
        for (k, o) in near.iter().chain(far).enumerate() {
            let in_range_test = k >= near.len();
            // Plain comparisons (a NaN point is skipped here and gated below, as a lookup would).
            let (mut lo_x, mut lo_y, mut hi_x, mut hi_y) =
                (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
            for i in 0..n {
                let point = transform_observation(xs[i], ys[i], coss[i], sins[i], *o);
                lo_x = if point.x < lo_x { point.x } else { lo_x };
                lo_y = if point.y < lo_y { point.y } else { lo_y };
                hi_x = if point.x > hi_x { point.x } else { hi_x };
                hi_y = if point.y > hi_y { point.y } else { hi_y };
            }
            let (lo, hi) = (Vec2::new(lo_x, lo_y), Vec2::new(hi_x, hi_y));
            let sums = &mut out[..n];
            match lookup.nearest_in_box(lo, hi).and_then(|index| positions.get(index as usize)) {
                Some(&landmark) => {
                    for i in 0..n {
                        let (x, y) = (xs[i], ys[i]);
                        let point = transform_observation(x, y, coss[i], sins[i], *o);
                        let (dx, dy) = (point.x - landmark.x, point.y - landmark.y);
                        let d2 = dx * dx * inv_sx2 + dy * dy * inv_sy2;
                        let mut term = if d2 < gate2 { d2 } else { gate2 };
                        if in_range_test {
                            let in_range =
                                (landmark.x - x) * (landmark.x - x) + (landmark.y - y) * (landmark.y - y) <= range2;
                            term = if in_range { term } else { gate2 };
                        }
                        sums[i] += term;
                    }
                }
                None => {
                    for i in 0..n {
                        let (x, y) = (xs[i], ys[i]);
                        let point = transform_observation(x, y, coss[i], sins[i], *o);
                        let (d2, landmark) = gated(point.x, point.y);
                        let term = if in_range_test {
                            let in_range =
                                landmark.is_some_and(|l| (l.x - x) * (l.x - x) + (l.y - y) * (l.y - y) <= range2);
                            if in_range { d2 } else { gate2 }
                        } else {
                            d2
                        };
                        sums[i] += term;
                    }
                }
            }
        }
        for value in out.iter_mut() {
            *value *= -0.5;
            best = best.max(*value);
        }
        best
    }

    /// Multiplies the weights by the likelihoods and normalises. Returns the log of the
    /// weighted mean likelihood, or `None` when the weights were degenerate (then uniform).
    fn apply_log_likelihoods(&mut self) -> Option<f64> {
        let mut max = f64::NEG_INFINITY;
        for (lw, ll) in self.log_weights.iter_mut().zip(&self.log_likelihoods) {
            *lw += ll;
            if *lw > max {
                max = *lw;
            }
        }
        if !max.is_finite() {
            self.reset_weights();
            return None;
        }
        let mut sum = 0.0;
        for (w, lw) in self.weights.iter_mut().zip(&self.log_weights) {
            *w = exp_nonpositive(lw - max);
            sum += *w;
        }
        if !(sum.is_finite() && sum >= 1.0) {
            self.reset_weights();
            return None;
        }
        let inv_sum = 1.0 / sum;
        let log_norm = max + sum.ln();
        for (w, lw) in self.weights.iter_mut().zip(self.log_weights.iter_mut()) {
            *w *= inv_sum;
            *lw -= log_norm;
        }
        // The previous log-weights were normalised, so log_norm = ln(sum_i w_prev_i L_i).
        Some(log_norm)
    }

    /// ln of the prior of `component` in a step that tests the control.
    fn component_log_prior(&self, component: MotionComponent) -> f64 {
        let prior = self.config.motion_outlier_prior;
        match component {
            MotionComponent::Nominal => (1.0 - prior).ln(),
            MotionComponent::Hold | MotionComponent::Spread => (0.5 * prior).ln(),
        }
    }

    /// Estimates the log posterior masses (up to a common constant) of the motion components
    /// from the particles that sampled them, before the weights are updated: the Bayes
    /// comparison of "the control was right", "the translation did not happen" and "the
    /// translation was anything" given all observations of the step. Every particle counts with
    /// its component's prior share over its share of the particles (`1 - prior` for the nominal
    /// one, `prior / 2` for each outlier one).
    fn estimate_component_log_masses(&mut self, log_likelihoods: &[f64]) -> [f64; 3] {
        let n = log_likelihoods.len();
        let flags = &self.outlier_flags;
        // Every outlier, and the nominal particle after each (a systematic subsample of the
        // nominal ones, as the outliers are evenly spread): the nominal mass is estimated from as
        // many particles as the outlier masses, which keeps the test at a few percent of a step.
        self.indices.clear();
        for &(index, _, _) in &self.outlier_offsets {
            self.indices.push(index);
            let next = (index + 1) % n;
            if flags[next] == MotionComponent::Nominal {
                self.indices.push(next);
            }
        }
        let mut counts = [0usize; 3];
        for &index in &self.indices {
            counts[flags[index] as usize] += 1;
        }
        let mut log_factors = [f64::NEG_INFINITY; 3];
        for component in MOTION_COMPONENTS {
            let k = component as usize;
            if counts[k] > 0 {
                log_factors[k] = self.component_log_prior(component) - (counts[k] as f64).ln();
            }
        }
        let posterior = |i: usize| self.log_weights[i] + log_likelihoods[i] + log_factors[flags[i] as usize];
        let max = self.indices.iter().map(|&i| posterior(i)).fold(f64::NEG_INFINITY, f64::max);
        let mut masses = [0.0; 3];
        if max.is_finite() {
            for &i in &self.indices {
                masses[flags[i] as usize] += exp_nonpositive(posterior(i) - max);
            }
        }
        masses.map(|mass| if mass > 0.0 { mass.ln() + max } else { f64::NEG_INFINITY })
    }

    /// Moves the outlier particles of the last prediction back by their offset, which makes them
    /// nominal draws. No particle is wasted, and no lone outlier that happens to fit this step's
    /// noise better lingers in the set.
    fn restore_outliers(&mut self) {
        for &(index, dx, dy) in &self.outlier_offsets {
            self.particles.x[index] -= dx;
            self.particles.y[index] -= dy;
            self.outlier_flags[index] = MotionComponent::Nominal;
        }
    }

    /// The exact test of a step whose subsample test was ambiguous: every component that
    /// `estimated` (the subsample's log masses) does not rule out moves the whole previous set
    /// (in `spare`; the nominal branch is the current set, outliers restored, scored in
    /// `log_likelihoods`), and its log mass is `ln prior + ln sum_i w_i L_i` over all particles.
    /// The heaviest branch becomes the current set (`log_likelihoods` are its own); the runner-up
    /// is returned as the alternative of the fixed-lag decision if it is not ruled out either.
    fn exact_motion_test(
        &mut self,
        estimated: &[f64; 3],
        keep_log_odds: f64,
        control: Control,
        dt_s: f64,
        noise: PoseSigma,
        log_likelihoods: &mut Vec<f64>,
    ) -> (MotionComponent, Option<Alternative>) {
        let winner_estimate = estimated.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mut branches = Vec::with_capacity(3);
        let nominal_mass =
            self.component_log_prior(MotionComponent::Nominal) + log_sum_exp_sum(&self.log_weights, log_likelihoods);
        branches.push(Branch {
            component: MotionComponent::Nominal,
            particles: std::mem::take(&mut self.particles),
            log_likelihoods: std::mem::take(log_likelihoods),
            log_mass: nominal_mass,
        });
        let previous = std::mem::take(&mut self.spare);
        for component in [MotionComponent::Hold, MotionComponent::Spread] {
            if estimated[component as usize] - winner_estimate <= keep_log_odds {
                continue;
            }
            let mut particles = Particles::default();
            self.predict_from(&previous, &mut particles, control, dt_s, noise, OutlierPlan::All(component));
            let mut branch_log_likelihoods = Vec::new();
            self.log_likelihoods_of(&particles, &mut branch_log_likelihoods);
            let log_mass =
                self.component_log_prior(component) + log_sum_exp_sum(&self.log_weights, &branch_log_likelihoods);
            branches.push(Branch { component, particles, log_likelihoods: branch_log_likelihoods, log_mass });
        }
        self.spare = previous;
        // Heaviest first; a tie keeps the earlier (nominal first) component.
        branches.sort_by(|a, b| b.log_mass.total_cmp(&a.log_mass));
        let mut branches = branches.into_iter();
        let winner = branches.next().expect("the nominal branch is always there");
        let alternative = branches.next().filter(|b| b.log_mass - winner.log_mass > keep_log_odds).map(|b| {
            let mut log_weights: Vec<f64> =
                self.log_weights.iter().zip(&b.log_likelihoods).map(|(w, l)| w + l).collect();
            let log_norm = log_sum_exp(&log_weights);
            log_weights.iter_mut().for_each(|w| *w -= log_norm);
            Alternative {
                particles: b.particles,
                log_weights,
                log_odds: b.log_mass - winner.log_mass,
                steps_left: self.config.motion_hypothesis_lag_steps,
            }
        });
        self.particles = winner.particles;
        *log_likelihoods = winner.log_likelihoods;
        if winner.component != MotionComponent::Nominal {
            self.diagnostics.motion_outliers = self.particles.len();
        }
        (winner.component, alternative)
    }

    /// Moves the alternative hypothesis by the nominal motion model and, with the step's
    /// observations, adds its evidence minus the main set's (`main_log_evidence`, the log
    /// weighted mean likelihood of the main set with its motion component's prior relative to
    /// the nominal one) to its log odds. An alternative that has become the heavier replaces the
    /// main set (which becomes the alternative); after its lag, or once its posterior probability
    /// is below `motion_hypothesis_min_probability`, it is dropped.
    fn advance_alternative(&mut self, control: Control, dt_s: f64, noise: PoseSigma, main_log_evidence: Option<f64>) {
        let Some(mut alternative) = self.alternative.take() else { return };
        let mut moved = std::mem::take(&mut self.alternative_spare);
        self.predict_from(
            &alternative.particles,
            &mut moved,
            control,
            dt_s,
            noise,
            OutlierPlan::All(MotionComponent::Nominal),
        );
        std::mem::swap(&mut alternative.particles, &mut moved);
        self.alternative_spare = moved;
        let Some(main_log_evidence) = main_log_evidence else {
            self.alternative = Some(alternative);
            return;
        };
        let mut log_likelihoods = std::mem::take(&mut self.alternative_log_likelihoods);
        self.log_likelihoods_of(&alternative.particles, &mut log_likelihoods);
        let log_evidence = log_sum_exp_sum(&alternative.log_weights, &log_likelihoods);
        if log_evidence.is_finite() {
            for (w, l) in alternative.log_weights.iter_mut().zip(&log_likelihoods) {
                *w += l - log_evidence;
            }
            alternative.log_odds += log_evidence - main_log_evidence;
        } else {
            alternative.log_odds = f64::NEG_INFINITY;
        }
        self.alternative_log_likelihoods = log_likelihoods;
        alternative.steps_left = alternative.steps_left.saturating_sub(1);
        if alternative.log_odds > 0.0 {
            std::mem::swap(&mut self.particles, &mut alternative.particles);
            std::mem::swap(&mut self.log_weights, &mut alternative.log_weights);
            self.weights.clear();
            self.weights.extend(self.log_weights.iter().map(|&w| exp_nonpositive(w)));
            alternative.log_odds = -alternative.log_odds;
            self.diagnostics.motion_hypothesis_revised = true;
        }
        // Below the threshold it would not have been kept in the first place: drop it early.
        let keep_log_odds = self.config.motion_hypothesis_min_probability.ln();
        if alternative.steps_left > 0 && alternative.log_odds > keep_log_odds {
            self.alternative = Some(alternative);
        }
    }

    fn update_recovery_averages(&mut self, mean_likelihood: f64) {
        let Some(recovery) = self.config.recovery else { return };
        if self.w_slow <= 0.0 {
            self.w_slow = mean_likelihood;
            self.w_fast = mean_likelihood;
        } else {
            self.w_slow += recovery.alpha_slow * (mean_likelihood - self.w_slow);
            self.w_fast += recovery.alpha_fast * (mean_likelihood - self.w_fast);
        }
    }

    fn compute_estimates(&mut self) {
        let n = self.particles.len();
        if n == 0 {
            return;
        }
        let p = &self.particles;
        let (mut sx, mut sy, mut sc, mut ss) = (0.0, 0.0, 0.0, 0.0);
        let mut best = (0, f64::NEG_INFINITY);
        for i in 0..n {
            let w = self.weights[i];
            sx += w * p.x[i];
            sy += w * p.y[i];
            sc += w * p.cos[i];
            ss += w * p.sin[i];
            if w > best.1 {
                best = (i, w);
            }
        }
        let heading = if sc == 0.0 && ss == 0.0 { p.heading[best.0] } else { ss.atan2(sc) };
        let mean = Pose2 { x_m: sx, y_m: sy, heading_rad: heading };
        let (mut cxx, mut cxy, mut cxh, mut cyy, mut cyh, mut chh) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let w = self.weights[i];
            let (dx, dy) = (p.x[i] - sx, p.y[i] - sy);
            let mut dh = p.heading[i] - heading;
            if dh > PI {
                dh -= 2.0 * PI;
            } else if dh < -PI {
                dh += 2.0 * PI;
            }
            let (wx, wy) = (w * dx, w * dy);
            cxx += wx * dx;
            cxy += wx * dy;
            cxh += wx * dh;
            cyy += wy * dy;
            cyh += wy * dh;
            chh += w * dh * dh;
        }
        let cov = [[cxx, cxy, cxh], [cxy, cyy, cyh], [cxh, cyh, chh]];
        self.best = p.pose(best.0);
        if mean.is_finite() && cov.iter().flatten().all(|v| v.is_finite()) {
            self.mean = mean;
            self.covariance = cov;
        } else {
            self.mean = self.best;
        }
    }

    fn target_count(&mut self, n: usize) -> usize {
        let Some(kld) = self.config.kld else { return n };
        let offset = self.rng.random::<f64>();
        systematic_resample(&self.weights, n, offset, &mut self.indices);
        self.bin_keys.clear();
        let mut previous = usize::MAX;
        for &index in &self.indices {
            if index == previous {
                continue;
            }
            previous = index;
            let bx = (self.particles.x[index] / kld.bin_xy_m).floor() as i64 & 0x1f_ffff;
            let by = (self.particles.y[index] / kld.bin_xy_m).floor() as i64 & 0x1f_ffff;
            let bh = (self.particles.heading[index] / kld.bin_heading_rad).floor() as i64 & 0x1f_ffff;
            self.bin_keys.push(((bx as u64) << 42) | ((by as u64) << 21) | bh as u64);
        }
        self.bin_keys.sort_unstable();
        self.bin_keys.dedup();
        let bound = kld_bound(self.bin_keys.len(), kld.epsilon, kld.z_quantile).ceil();
        (bound as usize).clamp(kld.min_particles, kld.max_particles)
    }

    fn resample(&mut self) {
        let n = self.particles.len();
        let target = self.target_count(n);
        let offset = self.rng.random::<f64>();
        systematic_resample(&self.weights, target, offset, &mut self.indices);
        self.spare.clear();
        let (from, to, indices) = (&self.particles, &mut self.spare, &self.indices);
        to.x.extend(indices.iter().map(|&i| from.x[i]));
        to.y.extend(indices.iter().map(|&i| from.y[i]));
        to.heading.extend(indices.iter().map(|&i| from.heading[i]));
        to.cos.extend(indices.iter().map(|&i| from.cos[i]));
        to.sin.extend(indices.iter().map(|&i| from.sin[i]));
        std::mem::swap(&mut self.particles, &mut self.spare);
        self.reset_weights();
        self.diagnostics.resampled = true;
    }

    /// Replaces the `fraction` of particles with the lowest posterior by pose hypotheses drawn
    /// from the current observations, with the mean prior weight and their own likelihood (a
    /// mixture proposal: they are weighted by the same observations as everybody else).
    /// Returns the best log-likelihood among them.
    fn inject(&mut self, fraction: f64, recovery: RecoveryConfig) -> f64 {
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

    /// Mean squared Mahalanobis residual per observation of `pose`, gated and range-checked
    /// exactly like the particle weights.
    fn pose_fit(&self, pose: &Pose2) -> f64 {
        let (s, c) = pose.heading_rad.sin_cos();
        let gate2 = self.config.gate_sigmas * self.config.gate_sigmas;
        let range2 = self.config.sensor_range_m * self.config.sensor_range_m;
        let (sx, sy) = (self.config.observation_sigma_x_m, self.config.observation_sigma_y_m);
        let mut sum = 0.0;
        for o in &self.observations {
            let point = transform_observation(pose.x_m, pose.y_m, c, s, *o);
            let landmark =
                self.lookup.positions().get(self.lookup.nearest_index_within_margin(point.x, point.y) as usize);
            sum += match landmark {
                Some(l) if l.distance_squared(pose.position()) <= range2 => {
                    let d = point - *l;
                    let d2 = (d.x / sx).powi(2) + (d.y / sy).powi(2);
                    if d2 < gate2 { d2 } else { gate2 }
                }
                _ => gate2,
            };
        }
        sum / self.observations.len().max(1) as f64
    }

    /// A pose drawn from the observations: two observations matched to a landmark pair at the
    /// same distance; the best of `hypothesis_tries` by fit. Uniform over the map otherwise.
    fn sample_hypothesis(&mut self, recovery: RecoveryConfig) -> (Pose2, f64) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use common::maps::Landmark;

    fn square_map() -> LandmarkMap {
        let points = [(0.0, 0.0), (20.0, 0.0), (0.0, 20.0), (20.0, 20.0), (10.0, 35.0), (-12.0, 8.0)];
        LandmarkMap::new(
            points.iter().enumerate().map(|(i, &(x_m, y_m))| Landmark { id: i as u32, x_m, y_m }).collect(),
        )
    }

    fn observe(map: &LandmarkMap, pose: &Pose2) -> Vec<Vec2> {
        let vehicle_from_map = pose.to_transform().inverse();
        map.landmarks().iter().map(|l| vehicle_from_map * l.position()).filter(|p| p.length() <= 50.0).collect()
    }

    #[test]
    fn converges_on_a_noise_free_fix() {
        let map = square_map();
        let truth = Pose2::new(8.0, 9.0, 0.4);
        let mut filter = ParticleFilter::new(ParticleFilterConfig::default(), map.clone(), 3).unwrap();
        let fix = GpsFix { pose: Pose2::new(8.3, 8.8, 0.41), sigma: PoseSigma::new(0.3, 0.3, 0.01) };
        let estimate = filter.step(&StepInput {
            observations: observe(&map, &truth),
            gps: Some(fix),
            dt_s: 0.1,
            ..StepInput::default()
        });
        assert!(estimate.health.is_nominal(), "{:?}", estimate.health);
        let best = filter.best_particle();
        assert!((best.x_m - 8.0).abs() < 0.15 && (best.y_m - 9.0).abs() < 0.15, "{best:?}");
    }

    #[test]
    fn nan_observations_degrade_health_but_never_produce_nan() {
        let map = square_map();
        let mut filter = ParticleFilter::new(ParticleFilterConfig::default(), map, 1).unwrap();
        let fix = GpsFix { pose: Pose2::new(8.0, 9.0, 0.4), sigma: PoseSigma::new(0.3, 0.3, 0.01) };
        let input = StepInput {
            observations: vec![Vec2::new(f64::NAN, 1.0), Vec2::new(1e300, -1e300)],
            gps: Some(fix),
            control: Control { speed_mps: f64::INFINITY, yaw_rate_radps: 0.0 },
            dt_s: f64::NAN,
            ..StepInput::default()
        };
        let estimate = filter.step(&input);
        assert!(!estimate.health.is_nominal());
        assert!(estimate.pose.is_finite());
        assert!(estimate.covariance.iter().flatten().all(|v| v.is_finite()));
        let again = filter.step(&input);
        assert!(again.pose.is_finite());
    }

    #[test]
    fn fast_exp_matches_libm() {
        let mut x = 0.0;
        while x > -700.0 {
            let (fast, exact) = (exp_nonpositive(x), x.exp());
            assert!((fast - exact).abs() <= 4.0 * f64::EPSILON * exact, "{x}: {fast} vs {exact}");
            x -= 0.013_7;
        }
        assert_eq!(exp_nonpositive(0.0), 1.0);
        assert_eq!(exp_nonpositive(-800.0), 0.0);
        assert_eq!(exp_nonpositive(f64::NEG_INFINITY), 0.0);
        assert!(exp_nonpositive(f64::NAN).is_nan());
    }

    /// Regression: a control that says the vehicle drove 0.9 m while it stood still must not move
    /// the estimate (the kidnapped-vehicle log has such steps).
    #[test]
    fn a_wrong_control_is_recognised_and_not_followed() {
        let map = square_map();
        let truth = Pose2::new(8.0, 9.0, 0.4);
        let mut filter = ParticleFilter::new(ParticleFilterConfig::default(), map.clone(), 5).unwrap();
        let fix = GpsFix { pose: Pose2::new(8.1, 8.9, 0.41), sigma: PoseSigma::new(0.1, 0.1, 0.005) };
        let mut input =
            StepInput { observations: observe(&map, &truth), gps: Some(fix), dt_s: 0.1, ..StepInput::default() };
        for _ in 0..30 {
            filter.step(&input);
            assert_eq!(filter.diagnostics().motion_component, MotionComponent::Nominal);
            input.gps = None;
        }
        input.control = Control { speed_mps: 9.0, yaw_rate_radps: 0.0 };
        filter.step(&input);
        assert_eq!(filter.diagnostics().motion_component, MotionComponent::Hold);
        let best = filter.best_particle();
        assert!(best.position().distance(truth.position()) < 0.1, "{best:?}");
    }

    #[test]
    fn right_controls_are_followed() {
        let map = square_map();
        let mut truth = Pose2::new(-5.0, 9.0, 0.1);
        let mut filter = ParticleFilter::new(ParticleFilterConfig::default(), map.clone(), 6).unwrap();
        let fix = GpsFix { pose: truth, sigma: PoseSigma::new(0.1, 0.1, 0.005) };
        let control = Control { speed_mps: 8.0, yaw_rate_radps: 0.0 };
        for step in 0..40 {
            if step > 0 {
                truth = Pose2::new(
                    truth.x_m + 0.8 * truth.heading_rad.cos(),
                    truth.y_m + 0.8 * truth.heading_rad.sin(),
                    0.1,
                );
            }
            let input = StepInput {
                observations: observe(&map, &truth),
                gps: (step == 0).then_some(fix),
                control: if step > 0 { control } else { Control::default() },
                dt_s: 0.1,
                ..StepInput::default()
            };
            filter.step(&input);
            assert_eq!(filter.diagnostics().motion_component, MotionComponent::Nominal, "step {step}");
            assert!(filter.diagnostics().motion_outliers > 0 || step == 0, "step {step}");
        }
        let best = filter.best_particle();
        assert!(best.position().distance(truth.position()) < 0.1, "{best:?} vs {truth:?}");
    }

    /// Regression: the observations of one step can favour a wrong move (here they are of a pose
    /// 0.6 m ahead, a 5-sigma noise event of six observations) while the control was right. The
    /// step's decision cannot know better, but the fixed-lag decision must undo it at the next
    /// step instead of letting the cloud drift back over many steps.
    #[test]
    fn a_wrong_motion_decision_is_undone_by_the_next_observations() {
        let map = square_map();
        let mut truth = Pose2::new(-5.0, 9.0, 0.1);
        let mut filter = ParticleFilter::new(ParticleFilterConfig::default(), map.clone(), 6).unwrap();
        let fix = GpsFix { pose: truth, sigma: PoseSigma::new(0.1, 0.1, 0.005) };
        let control = Control { speed_mps: 8.0, yaw_rate_radps: 0.0 };
        for step in 0..33 {
            if step > 0 {
                truth = Pose2::new(
                    truth.x_m + 0.8 * truth.heading_rad.cos(),
                    truth.y_m + 0.8 * truth.heading_rad.sin(),
                    0.1,
                );
            }
            let seen_from = if step == 30 {
                Pose2::new(truth.x_m + 0.6 * truth.heading_rad.cos(), truth.y_m + 0.6 * truth.heading_rad.sin(), 0.1)
            } else {
                truth
            };
            let input = StepInput {
                observations: observe(&map, &seen_from),
                gps: (step == 0).then_some(fix),
                control: if step > 0 { control } else { Control::default() },
                dt_s: 0.1,
                ..StepInput::default()
            };
            filter.step(&input);
            let error_m = filter.best_particle().position().distance(truth.position());
            match step {
                30 => assert_eq!(filter.diagnostics().motion_component, MotionComponent::Spread, "the premise"),
                31 => {
                    assert!(filter.diagnostics().motion_hypothesis_revised, "step 31: {:?}", filter.diagnostics());
                    assert!(error_m < 0.2, "step 31: {error_m} m");
                }
                32 => assert!(error_m < 0.1, "step 32: {error_m} m"),
                _ => {}
            }
        }
    }

    /// Drives identical particles without noise or observations and returns the pose after each
    /// control.
    fn dead_reckon(config: ParticleFilterConfig, controls: &[Control]) -> Vec<Pose2> {
        let config = ParticleFilterConfig {
            motion_noise: PoseSigma::new(0.0, 0.0, 0.0),
            motion_outlier_fraction: 0.0,
            warmup_noise_factor: 1.0,
            ..config
        };
        let mut filter = ParticleFilter::new(config, square_map(), 1).unwrap();
        filter.init_from_fix(&GpsFix { pose: Pose2::new(0.0, 0.0, 0.0), sigma: PoseSigma::new(0.0, 0.0, 0.0) });
        controls
            .iter()
            .map(|&control| filter.step(&StepInput { control, dt_s: 0.1, ..StepInput::default() }).pose)
            .collect()
    }

    #[test]
    fn speed_lookahead_extrapolates_the_last_speed_change() {
        let controls = [10.0, 12.0, 12.0].map(|speed_mps| Control { speed_mps, yaw_rate_radps: 0.0 });
        let held = dead_reckon(ParticleFilterConfig::default(), &controls);
        let config = ParticleFilterConfig { speed_lookahead_steps: 1.0, ..ParticleFilterConfig::default() };
        let ahead = dead_reckon(config, &controls);
        let x = |poses: &[Pose2]| poses.iter().map(|p| p.x_m).collect::<Vec<_>>();
        for (got, want) in x(&held).iter().zip([1.0, 2.2, 3.4]) {
            assert!((got - want).abs() < 1e-9, "held: {:?}", x(&held));
        }
        // The first step has no previous speed; the second extrapolates 12 + 2, the third 12 + 0.
        for (got, want) in x(&ahead).iter().zip([1.0, 2.4, 3.6]) {
            assert!((got - want).abs() < 1e-9, "lookahead: {:?}", x(&ahead));
        }
    }

    #[test]
    fn heading_lead_turns_the_direction_of_motion() {
        let control = [Control { speed_mps: 10.0, yaw_rate_radps: 1.0 }];
        let config = ParticleFilterConfig { heading_lead_s: 0.15, ..ParticleFilterConfig::default() };
        let pose = dead_reckon(config, &control)[0];
        // CTRV's chord follows the mid-step heading (0.05 rad); the lead adds 0.15 s * 1 rad/s.
        let direction = pose.y_m.atan2(pose.x_m);
        assert!((direction - 0.2).abs() < 1e-9, "{pose:?}");
        assert!((pose.heading_rad - 0.1).abs() < 1e-9, "{pose:?}");
    }

    #[test]
    fn empty_map_is_a_configuration_error() {
        let error = ParticleFilter::new(ParticleFilterConfig::default(), LandmarkMap::new(Vec::new()), 1).unwrap_err();
        assert!(error.to_string().contains("map is empty"), "{error}");
    }
}
