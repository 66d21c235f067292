//! The predictor's configuration: the model bank, the observation noise, the intent fusion and
//! their validation.

use super::*;

/// One model of the bank: which process model, its prior probability and its process noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModelSpec {
    /// The process model.
    pub model: ProcessModel,
    /// Prior weight for a new object (the bank's priors are normalised over applicable models).
    pub prior: f64,
    /// The model's process noise.
    pub noise: ProcessNoise,
}

impl ModelSpec {
    /// A model with the given prior and its default process noise.
    #[must_use]
    pub fn new(model: ProcessModel, prior: f64) -> Self {
        Self { model, prior, noise: ProcessNoise::default_for(model) }
    }
}

/// One-sigma noise of the observed Frenet state (from the object list's position and velocity).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObservationNoise {
    /// Along the road, metres.
    pub s_m: f64,
    /// Across the road, metres.
    pub d_m: f64,
    /// ds/dt, m/s.
    pub s_dot_mps: f64,
    /// dd/dt, m/s.
    pub d_dot_mps: f64,
}

impl Default for ObservationNoise {
    fn default() -> Self {
        Self { s_m: 0.3, d_m: 0.1, s_dot_mps: 0.3, d_dot_mps: 0.1 }
    }
}

/// The predictor's configuration. [`PredictorConfig::default`] is the tuned default; fields
/// missing from a serialised configuration take their default values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PredictorConfig {
    /// How far ahead trajectories reach, seconds (default 5).
    pub horizon_s: f64,
    /// Time between trajectory points, seconds (default 0.1). Points are at `k * step_s` for
    /// `k = 1 ..= round(horizon_s / step_s)`.
    pub step_s: f64,
    /// The model bank, in output order (default: every [`ProcessModel`] once).
    pub models: Vec<ModelSpec>,
    /// Tuning of the process models.
    pub parameters: ModelParameters,
    /// Noise of the observed Frenet state.
    pub observation_noise: ObservationNoise,
    /// Lowest probability an applicable model keeps after an update (default 1e-3).
    pub probability_floor: f64,
    /// An object unseen for longer than this is forgotten, seconds (default 3).
    pub track_timeout_s: f64,
    /// Observations further apart than this do not update the probabilities, seconds (default 1).
    pub max_update_gap_s: f64,
    /// Time constant of the low-pass longitudinal acceleration estimate, seconds (default 0.5).
    pub acceleration_time_constant_s: f64,
    /// The lane-change intent classifier and filter fused with the model probabilities
    /// (default: on, with the built-in classifier); `None` (`null` when serialised) leaves the
    /// probabilities to the multiple-model estimation alone.
    pub intent: Option<IntentFusion>,
}

/// How the hybrid intent filter ([`crate::intent`]) feeds the predictor.
///
/// Per object the filter's belief `b` over (left, keep, right) is updated with every observation
/// that updates the model probabilities. The published probability of model `i` is
/// `mu_i (b_g / pi_g)^weight`, normalised, where `mu_i` is the multiple-model probability, `g`
/// the model's intent group (the lane change left, the lane change right, and keep for every
/// other model) and `pi` the classifier's class prior: the filter's evidence for each group, as
/// a likelihood ratio, multiplies the estimator's. The estimator's own recursion is not changed
/// (the fusion is applied to the output only, so the same observations are not fed back twice).
/// When an object crosses into the target lane of a change, the estimator hands the change to
/// lane keeping; the filter, trained on whole maneuvers, still sees the change while the object
/// settles into its new lane, so the intent is not fused until the filter's belief in that
/// direction falls below 1/2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IntentFusion {
    /// Exponent of the intent evidence (default 1: the two combined as independent experts;
    /// 0 ignores the intent).
    pub weight: f64,
    /// A three-class classifier, trained for the lane geometry in its options (the object's `d`
    /// is mapped from the road's lanes to the classifier's by lane index and offset), filtered
    /// as by [`crate::intent::IntentFilter`]. `None`: the built-in phase-resolved model
    /// ([`IntentFusion::builtin`]), trained when the predictor is built.
    pub classifier: Option<GaussianNaiveBayes>,
    /// The filter. `None`: [`IntentFilterConfig::default`]. With the built-in model only its
    /// floor, cap and step are used (the transition matrix is estimated from the training data);
    /// with a supplied classifier all of it.
    pub filter: Option<IntentFilterConfig>,
}

impl Default for IntentFusion {
    fn default() -> Self {
        Self { weight: 1.0, classifier: None, filter: None }
    }
}

/// Seed of the built-in classifier's training traffic.
const BUILTIN_TRAINING_SEED: u64 = 0x1a7e;
/// The built-in classifier's features: the lateral speed and the signed position within the lane.
pub const BUILTIN_INTENT_FEATURES: [Feature; 2] = [Feature::DDot, Feature::LaneOffset];

/// Phases per lane change of the built-in intent model.
pub const BUILTIN_INTENT_PHASES: usize = 8;

impl IntentFusion {
    /// The built-in intent model: a [`PhasedIntentModel`] with [`BUILTIN_INTENT_PHASES`] phases
    /// per lane change on [`BUILTIN_INTENT_FEATURES`], trained on [`intent_training_set`] traffic
    /// (300 objects for 15 s at 10 Hz, lane changes of 1.5 to 6 s, 4 m lanes, the observation
    /// noise of `noise`); its transition matrix is estimated from the same label sequences, so
    /// it carries the maneuver durations of the data. `filter` supplies the floor, the cap on one
    /// observation's evidence and the step. Deterministic; no data files.
    pub fn builtin(noise: &ObservationNoise, filter: IntentFilterConfig) -> Result<PhasedIntentModel, ConfigError> {
        let lanes = common::frenet::Lanes::default();
        let traffic = TrafficConfig {
            objects: 300,
            duration_s: 15.0,
            step_s: filter.step_s,
            lane_change_duration_s: 6.0,
            shortest_lane_change_s: Some(1.5),
            d_noise_m: noise.d_m,
            velocity_noise_mps: noise.d_dot_mps,
            speed_range_mps: (8.0, 30.0),
        };
        let set = intent_training_set(&traffic, lanes, BUILTIN_TRAINING_SEED).map_err(ConfigError::Invalid)?;
        let options = GnbOptions {
            features: BUILTIN_INTENT_FEATURES.to_vec(),
            lane_width_m: lanes.width_m,
            lane_center_offset_m: lanes.center_d(0),
            variance_floor: 1e-4,
        };
        PhasedIntentModel::train(&set, &options, BUILTIN_INTENT_PHASES, filter)
            .map_err(|e| ConfigError::Invalid(format!("intent model: {e}")))
    }
}

impl Default for PredictorConfig {
    fn default() -> Self {
        Self {
            horizon_s: 5.0,
            step_s: 0.1,
            models: vec![
                ModelSpec::new(ProcessModel::ConstantVelocity, 0.15),
                ModelSpec::new(ProcessModel::ConstantAcceleration, 0.15),
                ModelSpec::new(ProcessModel::LaneKeeping, 0.4),
                ModelSpec::new(ProcessModel::LaneChangeLeft, 0.1),
                ModelSpec::new(ProcessModel::LaneChangeRight, 0.1),
                ModelSpec::new(ProcessModel::Stopping, 0.1),
            ],
            parameters: ModelParameters::default(),
            observation_noise: ObservationNoise::default(),
            probability_floor: 1e-3,
            track_timeout_s: 3.0,
            max_update_gap_s: 1.0,
            acceleration_time_constant_s: 0.5,
            intent: Some(IntentFusion::default()),
        }
    }
}

/// Why a [`PredictorConfig`] was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A field is out of range; the message says which and why.
    #[error("prediction config: {0}")]
    Invalid(String),
}

impl PredictorConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = |value: f64, name: &str| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(ConfigError::Invalid(format!("{name} must be positive and finite, got {value}")))
            }
        };
        positive(self.horizon_s, "horizon_s")?;
        positive(self.step_s, "step_s")?;
        positive(self.track_timeout_s, "track_timeout_s")?;
        positive(self.max_update_gap_s, "max_update_gap_s")?;
        positive(self.acceleration_time_constant_s, "acceleration_time_constant_s")?;
        positive(self.parameters.lane_keep_omega_radps, "parameters.lane_keep_omega_radps")?;
        positive(self.parameters.lane_change_duration_s, "parameters.lane_change_duration_s")?;
        positive(self.parameters.shortest_lane_change_s, "parameters.shortest_lane_change_s")?;
        positive(self.parameters.stop_decel_mps2, "parameters.stop_decel_mps2")?;
        positive(self.parameters.max_acceleration_mps2, "parameters.max_acceleration_mps2")?;
        let noise = &self.observation_noise;
        positive(noise.s_m, "observation_noise.s_m")?;
        positive(noise.d_m, "observation_noise.d_m")?;
        positive(noise.s_dot_mps, "observation_noise.s_dot_mps")?;
        positive(noise.d_dot_mps, "observation_noise.d_dot_mps")?;
        let points = (self.horizon_s / self.step_s).round();
        if !(1.0..=MAX_POINTS as f64).contains(&points) {
            return Err(ConfigError::Invalid(format!(
                "horizon_s / step_s must give 1..={MAX_POINTS} points, got {points}"
            )));
        }
        if !(self.probability_floor.is_finite() && (0.0..0.5).contains(&self.probability_floor)) {
            return Err(ConfigError::Invalid(format!(
                "probability_floor must be in [0, 0.5), got {}",
                self.probability_floor
            )));
        }
        if self.models.is_empty() {
            return Err(ConfigError::Invalid("models must not be empty".into()));
        }
        if let Some(intent) = &self.intent
            && !(intent.weight.is_finite() && (0.0..=10.0).contains(&intent.weight))
        {
            return Err(ConfigError::Invalid(format!("intent.weight must be in [0, 10], got {}", intent.weight)));
        }
        for (index, spec) in self.models.iter().enumerate() {
            positive(spec.prior, &format!("models[{index}].prior"))?;
            let psd = [spec.noise.longitudinal_psd_m2ps3, spec.noise.lateral_psd_m2ps3];
            if !psd.iter().all(|v| v.is_finite() && *v >= 0.0) {
                return Err(ConfigError::Invalid(format!("models[{index}].noise must be finite and non-negative")));
            }
        }
        Ok(())
    }
}
