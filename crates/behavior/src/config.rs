//! Planner configuration: vehicle limits, the rough-trajectory horizon, the parameters of every cost
//! function and the situation-dependent weight sets, loaded from RON with unknown fields rejected.
//!
//! [`PlannerConfig::validate`] (called by [`crate::BehaviorPlanner::try_new`] and
//! [`PlannerConfig::from_ron`]) turns a negative or non-finite weight or parameter into a
//! [`ConfigError`] that names the field. Read [`crate::cost`] next for what each parameter shapes.

use crate::cost_terms::{BadWeight, CostTerms};
use serde::{Deserialize, Serialize};

/// Why a configuration was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The RON text does not parse (unknown field, wrong type, syntax); the message has line and column.
    #[error("{file}: {message}")]
    Parse {
        /// Where the text came from (a path, or `<string>`).
        file: String,
        /// ron's message, with position.
        message: String,
    },
    /// The file could not be read.
    #[error("{file}: {message}")]
    Io {
        /// The path.
        file: String,
        /// The operating system's message.
        message: String,
    },
    /// A weight is negative or not finite.
    #[error("weight `{set}.{field}` = {value} must be finite and non-negative")]
    BadWeight {
        /// The weight set (`cruise`, `approaching_goal`, `degraded_input`).
        set: &'static str,
        /// The cost's field name.
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A parameter is outside its documented range.
    #[error("parameter `{field}` = {value} must be {expected}")]
    BadParameter {
        /// Dotted field name.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What was expected, e.g. "finite and > 0".
        expected: &'static str,
    },
}

/// One weight per cost function (see [`CostTerms`] for the terms, their order and how to add
/// one). The default orders the categories feasibility >> safety >> legality >> comfort >>
/// efficiency; in a file, a weight left out keeps its cruise value.
pub type Weights = CostTerms<f64>;

impl Weights {
    /// Near the goal: the goal-distance cost counts more than lane speed.
    #[must_use]
    pub fn approaching_goal() -> Self {
        WeightSets::from_cruise(Self::cruise()).approaching_goal
    }

    /// On stale or partly invalid input: safety and the lane-change penalty count more.
    #[must_use]
    pub fn degraded_input() -> Self {
        WeightSets::from_cruise(Self::cruise()).degraded_input
    }
}

/// Which weight set a decision used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum Situation {
    /// Normal driving.
    #[default]
    Cruise,
    /// A goal is set and within [`PlannerConfig::approach_goal_distance_m`].
    ApproachingGoal,
    /// Input is stale or partly invalid (takes precedence).
    DegradedInput,
}

/// The situation-dependent weight sets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WeightSets {
    /// Normal driving.
    pub cruise: Weights,
    /// Close to the goal.
    pub approaching_goal: Weights,
    /// Stale or partly invalid input.
    pub degraded_input: Weights,
}

impl Default for WeightSets {
    fn default() -> Self {
        Self::from_cruise(Weights::cruise())
    }
}

impl WeightSets {
    /// The three sets from a cruise set: near the goal the goal-distance cost counts 4 times as
    /// much; on degraded input the buffer, time-to-collision, target-gap and lane-change costs
    /// count 3 times as much (the defaults are `from_cruise(Weights::cruise())`).
    #[must_use]
    pub fn from_cruise(cruise: Weights) -> Self {
        Self {
            cruise,
            approaching_goal: Weights { goal_distance: 4.0 * cruise.goal_distance, ..cruise },
            degraded_input: Weights {
                buffer: 3.0 * cruise.buffer,
                time_to_collision: 3.0 * cruise.time_to_collision,
                target_gap: 3.0 * cruise.target_gap,
                lane_change: 3.0 * cruise.lane_change,
                ..cruise
            },
        }
    }

    /// The weights for a situation.
    #[must_use]
    pub fn for_situation(&self, situation: Situation) -> &Weights {
        match situation {
            Situation::Cruise => &self.cruise,
            Situation::ApproachingGoal => &self.approaching_goal,
            Situation::DegradedInput => &self.degraded_input,
        }
    }
}

/// Parameters of the cost functions (the shapes; the weights are separate).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CostParams {
    /// The buffer and target-gap costs start below this fraction of the desired gap (the leader
    /// rule aims at the whole desired gap), in [0, 1].
    pub buffer_fraction: f64,
    /// Acceleration excess (m/s^2) at which the acceleration cost reaches 1 - 1/e.
    pub accel_excess_scale_mps2: f64,
    /// Time to collision below which the TTC cost starts to rise, seconds.
    pub ttc_threshold_s: f64,
    /// Closing speed on nearby traffic that is still fine, m/s.
    pub traffic_speed_tolerance_mps: f64,
    /// Excess over the tolerance at which the traffic-speed cost reaches 1 - 1/e, m/s.
    pub traffic_speed_scale_mps: f64,
    /// Distance ahead and behind within which vehicles are "the traffic" of a lane, metres.
    pub traffic_window_m: f64,
    /// Excess over the limit at which the speed-limit cost reaches 1 - 1/e, m/s.
    pub speed_limit_scale_mps: f64,
    /// Jerk that is still comfortable, m/s^3.
    pub comfortable_jerk_mps3: f64,
    /// Jerk excess at which the jerk cost reaches 1 - 1/e, m/s^3.
    pub jerk_excess_scale_mps3: f64,
    /// Lane-change cost of a lane-change state, in [0, 1].
    pub lane_change_penalty: f64,
    /// Lane-change cost of a prepare state, in [0, 1].
    pub prepare_penalty: f64,
    /// Reversal cost right after a completed lane change, in [0, 1].
    pub reversal_penalty: f64,
    /// Decay time of the reversal cost after a completed lane change, seconds.
    pub reversal_decay_s: f64,
    /// How far ahead a lane's leader sets the lane's speed, metres.
    pub lane_speed_lookahead_m: f64,
    /// A move to a side lane is also worth the speed of the lane beyond it times this, when that
    /// is more (the way out of two slow lanes is two changes), in [0, 1]; 0 looks one lane over.
    pub next_lane_discount: f64,
    /// Multiplies |delta d| (metres) in the goal cost 1 - exp(-gain |delta d| / delta s).
    pub goal_lateral_gain: f64,
    /// Road reserved per lane change still needed, as seconds at the reference speed: delta s in
    /// the goal cost is shortened by it (0 gives the lesson's cost exactly).
    pub goal_lane_change_allowance_s: f64,
}

impl Default for CostParams {
    fn default() -> Self {
        Self {
            buffer_fraction: 0.8,
            accel_excess_scale_mps2: 1.0,
            ttc_threshold_s: 2.0,
            traffic_speed_tolerance_mps: 4.0,
            traffic_speed_scale_mps: 3.0,
            traffic_window_m: 30.0,
            speed_limit_scale_mps: 1.0,
            comfortable_jerk_mps3: 4.0,
            jerk_excess_scale_mps3: 4.0,
            lane_change_penalty: 0.002,
            prepare_penalty: 0.001,
            reversal_penalty: 0.05,
            reversal_decay_s: 5.0,
            lane_speed_lookahead_m: 60.0,
            next_lane_discount: 0.9,
            goal_lateral_gain: 1.0,
            goal_lane_change_allowance_s: 0.0,
        }
    }
}

/// Everything the planner needs besides its input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerConfig {
    /// Ego length, metres.
    pub ego_length_m: f64,
    /// Ego width, metres.
    pub ego_width_m: f64,
    /// Largest acceleration the car can do, m/s^2.
    pub max_accel_mps2: f64,
    /// Largest braking the planner may ask for, m/s^2 (positive).
    pub max_decel_mps2: f64,
    /// Cruise speed when the limit allows it (the target is the minimum of this and the limit), m/s.
    pub desired_speed_mps: f64,
    /// Gap kept to the leader at standstill, metres.
    pub standstill_gap_m: f64,
    /// Time headway kept to the leader, seconds (desired gap = standstill + headway * speed).
    pub time_headway_s: f64,
    /// Length of one constant-acceleration step of the rough trajectory, seconds; also the
    /// intended decision period.
    pub step_s: f64,
    /// Horizon of the rough trajectories, seconds (a whole number of steps, at least one).
    pub horizon_s: f64,
    /// Sampling interval of the rough trajectories for the costs, seconds.
    pub check_dt_s: f64,
    /// Time a full lane change takes, seconds.
    pub lane_change_duration_s: f64,
    /// Predictions older than this are not trusted: keep lane, slow down, degraded health.
    pub max_prediction_age_s: f64,
    /// Growth of the standstill gap with the prediction's age, metres per second of age.
    pub stale_gap_growth_mps: f64,
    /// Length assumed for objects whose length is missing or not finite, metres.
    pub default_object_length_m: f64,
    /// Width assumed for objects whose width is missing or not finite, metres.
    pub default_object_width_m: f64,
    /// Predicted hypotheses below this probability are ignored (unless it is the object's only one).
    pub min_hypothesis_probability: f64,
    /// A prepare state closes the distance to its gap in the target lane over this time, seconds.
    pub gap_approach_time_s: f64,
    /// Gaps in the target lane farther than this from the ego are not considered, metres.
    pub gap_search_m: f64,
    /// A prepare state that has lasted this long is aborted, seconds.
    pub max_prepare_s: f64,
    /// The approaching-goal weight set applies within this distance of the goal, metres.
    pub approach_goal_distance_m: f64,
    /// Cost-function shapes.
    pub costs: CostParams,
    /// Situation-dependent weights.
    pub weights: WeightSets,
}

impl Default for PlannerConfig {
    /// Highway defaults: a 4.5 m x 2 m car, 1 s steps over 4 s, 3 s lane changes.
    fn default() -> Self {
        Self {
            ego_length_m: 4.5,
            ego_width_m: 2.0,
            max_accel_mps2: 2.0,
            max_decel_mps2: 4.0,
            desired_speed_mps: 22.0,
            standstill_gap_m: 4.0,
            time_headway_s: 1.0,
            step_s: 1.0,
            horizon_s: 4.0,
            check_dt_s: 0.25,
            lane_change_duration_s: 3.0,
            max_prediction_age_s: 1.0,
            stale_gap_growth_mps: 5.0,
            default_object_length_m: 5.0,
            default_object_width_m: 2.5,
            min_hypothesis_probability: 0.1,
            gap_approach_time_s: 2.0,
            gap_search_m: 40.0,
            max_prepare_s: 10.0,
            approach_goal_distance_m: 150.0,
            costs: CostParams::default(),
            weights: WeightSets::default(),
        }
    }
}

fn positive(field: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::BadParameter { field, value, expected: "finite and > 0" })
    }
}

fn non_negative(field: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::BadParameter { field, value, expected: "finite and >= 0" })
    }
}

fn unit_interval(field: &'static str, value: f64) -> Result<(), ConfigError> {
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(ConfigError::BadParameter { field, value, expected: "in [0, 1]" })
    }
}

impl PlannerConfig {
    /// Parses RON text (unknown fields are errors) and validates it; `file` names the source in errors.
    pub fn from_ron(text: &str, file: &str) -> Result<Self, ConfigError> {
        let config: Self = ron::from_str(text)
            .map_err(|error| ConfigError::Parse { file: file.to_owned(), message: error.to_string() })?;
        config.validate()?;
        Ok(config)
    }

    /// Reads and parses a RON file (the explicit file loader; the planner itself does no IO).
    pub fn load_ron(path: &std::path::Path) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|error| ConfigError::Io { file: file.clone(), message: error.to_string() })?;
        Self::from_ron(&text, &file)
    }

    /// Checks every weight and parameter; the first problem is returned.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("ego_length_m", self.ego_length_m)?;
        positive("ego_width_m", self.ego_width_m)?;
        positive("max_accel_mps2", self.max_accel_mps2)?;
        positive("max_decel_mps2", self.max_decel_mps2)?;
        non_negative("desired_speed_mps", self.desired_speed_mps)?;
        non_negative("standstill_gap_m", self.standstill_gap_m)?;
        non_negative("time_headway_s", self.time_headway_s)?;
        positive("step_s", self.step_s)?;
        positive("horizon_s", self.horizon_s)?;
        positive("check_dt_s", self.check_dt_s)?;
        if self.check_dt_s > self.step_s {
            return Err(ConfigError::BadParameter {
                field: "check_dt_s",
                value: self.check_dt_s,
                expected: "at most step_s",
            });
        }
        if self.horizon_s / self.check_dt_s > 10_000.0 {
            return Err(ConfigError::BadParameter {
                field: "horizon_s",
                value: self.horizon_s,
                expected: "at most 10000 check intervals",
            });
        }
        positive("lane_change_duration_s", self.lane_change_duration_s)?;
        non_negative("max_prediction_age_s", self.max_prediction_age_s)?;
        non_negative("stale_gap_growth_mps", self.stale_gap_growth_mps)?;
        positive("default_object_length_m", self.default_object_length_m)?;
        positive("default_object_width_m", self.default_object_width_m)?;
        unit_interval("min_hypothesis_probability", self.min_hypothesis_probability)?;
        positive("gap_approach_time_s", self.gap_approach_time_s)?;
        non_negative("gap_search_m", self.gap_search_m)?;
        positive("max_prepare_s", self.max_prepare_s)?;
        non_negative("approach_goal_distance_m", self.approach_goal_distance_m)?;
        let c = &self.costs;
        unit_interval("costs.buffer_fraction", c.buffer_fraction)?;
        positive("costs.accel_excess_scale_mps2", c.accel_excess_scale_mps2)?;
        positive("costs.ttc_threshold_s", c.ttc_threshold_s)?;
        non_negative("costs.traffic_speed_tolerance_mps", c.traffic_speed_tolerance_mps)?;
        positive("costs.traffic_speed_scale_mps", c.traffic_speed_scale_mps)?;
        non_negative("costs.traffic_window_m", c.traffic_window_m)?;
        positive("costs.speed_limit_scale_mps", c.speed_limit_scale_mps)?;
        non_negative("costs.comfortable_jerk_mps3", c.comfortable_jerk_mps3)?;
        positive("costs.jerk_excess_scale_mps3", c.jerk_excess_scale_mps3)?;
        unit_interval("costs.lane_change_penalty", c.lane_change_penalty)?;
        unit_interval("costs.prepare_penalty", c.prepare_penalty)?;
        unit_interval("costs.reversal_penalty", c.reversal_penalty)?;
        positive("costs.reversal_decay_s", c.reversal_decay_s)?;
        non_negative("costs.lane_speed_lookahead_m", c.lane_speed_lookahead_m)?;
        unit_interval("costs.next_lane_discount", c.next_lane_discount)?;
        non_negative("costs.goal_lateral_gain", c.goal_lateral_gain)?;
        non_negative("costs.goal_lane_change_allowance_s", c.goal_lane_change_allowance_s)?;
        for (set, weights) in [
            ("cruise", &self.weights.cruise),
            ("approaching_goal", &self.weights.approaching_goal),
            ("degraded_input", &self.weights.degraded_input),
        ] {
            weights.validate().map_err(|BadWeight { field, value }| ConfigError::BadWeight { set, field, value })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_config_round_trips_through_ron_and_validates() {
        let config = PlannerConfig::default();
        config.validate().unwrap();
        let text = ron::ser::to_string_pretty(&config, ron::ser::PrettyConfig::default()).unwrap();
        assert_eq!(PlannerConfig::from_ron(&text, "<string>").unwrap(), config);
    }

    #[test]
    fn default_weights_order_the_categories() {
        let w = Weights::cruise();
        let feasibility = w.collision.min(w.acceleration);
        let safety = [w.buffer, w.time_to_collision, w.traffic_speed, w.target_gap];
        let legality = [w.speed_limit, w.off_road];
        let comfort = [w.jerk, w.lane_change, w.reversal];
        let efficiency = [w.lane_speed, w.goal_distance];
        let max = |v: &[f64]| v.iter().copied().fold(f64::MIN, f64::max);
        let min = |v: &[f64]| v.iter().copied().fold(f64::MAX, f64::min);
        assert!(feasibility >= 10.0 * max(&safety));
        assert!(min(&safety) >= 10.0 * max(&legality));
        assert!(min(&legality) >= 10.0 * max(&comfort));
        assert!(min(&comfort) >= 2.5 * max(&efficiency));
    }

    #[test]
    fn unknown_fields_and_bad_weights_are_errors() {
        let text = ron::to_string(&PlannerConfig::default()).unwrap();
        let unknown = text.replacen("ego_length_m", "ego_lenght_m", 1);
        assert!(matches!(PlannerConfig::from_ron(&unknown, "x.ron"), Err(ConfigError::Parse { .. })));
        for bad in [-1.0, f64::NAN, f64::INFINITY] {
            let mut config = PlannerConfig::default();
            config.weights.approaching_goal.buffer = bad;
            let error = config.validate().unwrap_err();
            assert!(error.to_string().contains("approaching_goal.buffer"), "{error}");
        }
        let config = PlannerConfig { step_s: 0.0, ..PlannerConfig::default() };
        assert!(config.validate().unwrap_err().to_string().contains("step_s"));
    }
}
