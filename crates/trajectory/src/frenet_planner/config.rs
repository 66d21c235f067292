//! The planner's configuration: [`FrenetPlannerConfig`] with its [`CostWeights`], their
//! defaults (the Udacity highway) and [`FrenetPlannerConfig::validate`].
//!
//! Read next: `plan.rs`, the driver that uses them.

use serde::{Deserialize, Serialize};

/// Weights of a candidate's cost: `lateral * C_d + longitudinal * C_s` with
/// `C_d = jerk * J_d + time * T_d + lateral_offset * (d_T - lane centre)^2 + lane * |lane - target|
///  + lateral_delay * max(0, T_d - time left in the previous plan's manoeuvre to that lane)`
/// and `C_s = jerk * J_s + time * T_s + speed * (v_T - v_ref)^2 + follow_distance * offset^2`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CostWeights {
    /// Per unit of integrated squared jerk, (m^2/s^5)^-1.
    pub jerk: f64,
    /// Per second of polynomial horizon.
    pub time: f64,
    /// Per square metre of end offset from the lane centre.
    pub lateral_offset: f64,
    /// Per lane between the end lane and the target lane (large: leaving the target lane is for
    /// evasion only).
    pub lane: f64,
    /// Per (m/s)^2 of end-speed deviation from the reference speed.
    pub speed: f64,
    /// Per square metre of deviation from the follow position.
    pub follow_distance: f64,
    /// Per second a lateral manoeuvre would end later than the previous plan's manoeuvre to the
    /// same lane. Without it the horizon is chosen afresh at every replan from the remaining
    /// offset (the cheapest horizon shrinks only as offset^(1/3)), and a manoeuvre creeps.
    pub lateral_delay: f64,
    /// Per second the ego's body would spend across a lane line during a lateral manoeuvre:
    /// without it the cheapest change is always the longest (the jerk integral falls as the
    /// fifth power of the duration), and a change reversed on the line lingers there.
    pub straddle: f64,
    /// Scale of the lateral cost.
    pub lateral: f64,
    /// Scale of the longitudinal cost.
    pub longitudinal: f64,
}

impl Default for CostWeights {
    fn default() -> Self {
        Self {
            jerk: 0.1,
            time: 0.1,
            lateral_offset: 1.0,
            lane: 1000.0,
            speed: 1.0,
            follow_distance: 0.05,
            lateral_delay: 1.0,
            straddle: 3.0,
            lateral: 1.0,
            longitudinal: 1.0,
        }
    }
}

/// Everything the planner can be tuned with. Defaults fit the Udacity highway (50 mph limit,
/// 10 m/s^2, 10 m/s^3, points every 0.02 s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrenetPlannerConfig {
    /// Hard speed limit checked on the Cartesian output, m/s.
    pub speed_limit_mps: f64,
    /// The planner aims at this fraction of the limit at most (the map's `s` is not exact arc
    /// length and lanes off the reference line are faster on the outside of curves).
    pub speed_aim_fraction: f64,
    /// Candidates keep this far below the speed limit, m/s (or at most their start speed where
    /// that is closer to the limit): a tracking controller overshoots a plan that touches the
    /// limit by a little (the bicycle's by 0.2 mm/s at the top of a lane change).
    pub speed_tracking_margin_mps: f64,
    /// Hard limit on the total (vector) acceleration, m/s^2.
    pub max_accel_mps2: f64,
    /// Hard limit on the jerk (vector), m/s^3.
    pub max_jerk_mps3: f64,
    /// Candidates must meet `factor * limit` for acceleration and jerk (margin for stitching).
    pub limit_safety_factor: f64,
    /// Largest path curvature the vehicle can drive, 1/m.
    pub max_curvature_1pm: f64,
    /// Output point spacing, seconds.
    pub dt_s: f64,
    /// Length of the output trajectory (and of the collision check), seconds.
    pub horizon_s: f64,
    /// Durations of the lateral quintics, seconds.
    pub lateral_horizons_s: Vec<f64>,
    /// End offsets from the target lane's centre, metres (other lanes use their centre only).
    pub lateral_offsets_m: Vec<f64>,
    /// Durations of the longitudinal polynomials, seconds.
    pub longitudinal_horizons_s: Vec<f64>,
    /// End speeds relative to the reference speed for speed keeping, m/s (stopping is added).
    pub speed_offsets_mps: Vec<f64>,
    /// End offsets from the follow position, metres.
    pub follow_offsets_m: Vec<f64>,
    /// Below this speed the planner does not move laterally between lanes, m/s (except to pull out
    /// into a lane change it was asked for, with a delayed lateral move).
    pub low_speed_mps: f64,
    /// Speed-keeping candidates in the start lane that speed up end no faster than the current
    /// speed plus this times their duration, m/s^2: the ramp to a higher target is gentle (a
    /// quartic's peak is 1.5 times its mean acceleration) however far the target is. Lane
    /// changes are not ramped (they may need to speed up into their gap).
    pub comfort_accel_mps2: f64,
    /// Ego length, metres.
    pub ego_length_m: f64,
    /// Ego width, metres.
    pub ego_width_m: f64,
    /// Ego box inflation ahead and behind for the collision check, metres each.
    pub collision_margin_long_m: f64,
    /// Ego box inflation on each side for the collision check, metres.
    pub collision_margin_lat_m: f64,
    /// Hard headway: bumper gap to a vehicle ahead in the same lane >= `min_gap_m + min_time_gap_s * v`.
    pub min_gap_m: f64,
    /// See `min_gap_m`, seconds.
    pub min_time_gap_s: f64,
    /// Hard gap to a vehicle ahead that stands still (below 0.5 m/s), metres: room to pull out
    /// around it (a pull-out from standstill needs about 15 m: measured on stopped-vehicle.ron, 10 m left seed 7 stuck).
    pub min_stationary_gap_m: f64,
    /// Gap kept to a leader the planner picks itself: `min_gap_m + follow_time_gap_s * v_leader`.
    pub follow_time_gap_s: f64,
    /// Predicted hypotheses below this probability are ignored (an object's most probable one never is).
    pub min_hypothesis_probability: f64,
    /// At most this many candidates are checked in cost order before the braking fallback.
    pub max_checked: usize,
    /// Stitch to the previous plan only while the ego is within this distance of it, metres.
    pub stitch_tolerance_m: f64,
    /// An ego state older than this (without a plan to stitch to) makes the plan degraded, seconds.
    pub max_ego_age_s: f64,
    /// Length used for objects whose reported length is not positive and finite, metres.
    pub default_object_length_m: f64,
    /// Width used for objects whose reported width is not positive and finite, metres.
    pub default_object_width_m: f64,
    /// Cost weights.
    pub weights: CostWeights,
}

impl Default for FrenetPlannerConfig {
    fn default() -> Self {
        Self {
            speed_limit_mps: common::units::mph_to_mps(50.0),
            speed_aim_fraction: 0.97,
            speed_tracking_margin_mps: 0.05,
            max_accel_mps2: 10.0,
            max_jerk_mps3: 10.0,
            limit_safety_factor: 0.9,
            max_curvature_1pm: 0.2,
            dt_s: 0.02,
            horizon_s: 5.0,
            lateral_horizons_s: vec![3.0, 4.0, 5.0],
            lateral_offsets_m: vec![-0.5, -0.25, 0.0, 0.25, 0.5],
            longitudinal_horizons_s: vec![2.0, 3.0, 4.0, 5.0, 6.0, 8.0],
            speed_offsets_mps: vec![0.0, -1.0, -2.0, -3.0, -5.0, -8.0],
            follow_offsets_m: vec![-4.0, -2.0, 0.0, 2.0],
            low_speed_mps: 3.0,
            comfort_accel_mps2: 2.5,
            ego_length_m: 4.8,
            ego_width_m: 2.0,
            collision_margin_long_m: 0.5,
            collision_margin_lat_m: 0.2,
            min_gap_m: 2.0,
            min_time_gap_s: 0.5,
            min_stationary_gap_m: 15.0,
            follow_time_gap_s: 1.5,
            min_hypothesis_probability: 0.05,
            max_checked: 64,
            stitch_tolerance_m: 1.0,
            max_ego_age_s: 1.0,
            default_object_length_m: 4.8,
            default_object_width_m: 2.0,
            weights: CostWeights::default(),
        }
    }
}

/// A configuration value that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("frenet planner config: `{field}` {problem}")]
pub struct ConfigError {
    /// The offending field.
    pub field: &'static str,
    /// What is wrong with it.
    pub problem: String,
}

impl FrenetPlannerConfig {
    /// Checks every field; the planner is built only from a valid config.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_limits()?;
        self.validate_lattice()?;
        self.validate_vehicle_and_gaps()?;
        self.weights.validate()
    }

    /// The kinematic limits and the output's sampling.
    fn validate_limits(&self) -> Result<(), ConfigError> {
        positive("speed_limit_mps", self.speed_limit_mps)?;
        positive("speed_aim_fraction", self.speed_aim_fraction)?;
        non_negative("speed_tracking_margin_mps", self.speed_tracking_margin_mps)?;
        if !(self.speed_tracking_margin_mps < self.speed_limit_mps) {
            return Err(ConfigError {
                field: "speed_tracking_margin_mps",
                problem: format!(
                    "must be below speed_limit_mps ({} m/s), got {}",
                    self.speed_limit_mps, self.speed_tracking_margin_mps
                ),
            });
        }
        positive("max_accel_mps2", self.max_accel_mps2)?;
        positive("max_jerk_mps3", self.max_jerk_mps3)?;
        positive("limit_safety_factor", self.limit_safety_factor)?;
        positive("max_curvature_1pm", self.max_curvature_1pm)?;
        positive("dt_s", self.dt_s)?;
        positive("horizon_s", self.horizon_s)?;
        if self.speed_aim_fraction > 1.0 || self.limit_safety_factor > 1.0 {
            return Err(ConfigError {
                field: "speed_aim_fraction/limit_safety_factor",
                problem: "must not exceed 1".into(),
            });
        }
        let steps = self.horizon_s / self.dt_s;
        if !(4.0..=5000.0).contains(&steps) {
            return Err(ConfigError {
                field: "horizon_s",
                problem: format!("must be 4..5000 steps of dt_s, got {steps}"),
            });
        }
        Ok(())
    }

    /// The lattice's sample lists.
    fn validate_lattice(&self) -> Result<(), ConfigError> {
        list("lateral_horizons_s", &self.lateral_horizons_s, true)?;
        list("lateral_offsets_m", &self.lateral_offsets_m, false)?;
        list("longitudinal_horizons_s", &self.longitudinal_horizons_s, true)?;
        list("speed_offsets_mps", &self.speed_offsets_mps, false)?;
        list("follow_offsets_m", &self.follow_offsets_m, false)
    }

    /// The vehicle, the gaps, the inputs' tolerances and the check budget.
    fn validate_vehicle_and_gaps(&self) -> Result<(), ConfigError> {
        non_negative("low_speed_mps", self.low_speed_mps)?;
        positive("ego_length_m", self.ego_length_m)?;
        positive("ego_width_m", self.ego_width_m)?;
        non_negative("collision_margin_long_m", self.collision_margin_long_m)?;
        non_negative("collision_margin_lat_m", self.collision_margin_lat_m)?;
        non_negative("min_gap_m", self.min_gap_m)?;
        non_negative("min_time_gap_s", self.min_time_gap_s)?;
        non_negative("min_stationary_gap_m", self.min_stationary_gap_m)?;
        positive("comfort_accel_mps2", self.comfort_accel_mps2)?;
        non_negative("follow_time_gap_s", self.follow_time_gap_s)?;
        non_negative("min_hypothesis_probability", self.min_hypothesis_probability)?;
        positive("stitch_tolerance_m", self.stitch_tolerance_m)?;
        positive("max_ego_age_s", self.max_ego_age_s)?;
        positive("default_object_length_m", self.default_object_length_m)?;
        positive("default_object_width_m", self.default_object_width_m)?;
        if self.max_checked == 0 {
            return Err(ConfigError { field: "max_checked", problem: "must be at least 1".into() });
        }
        Ok(())
    }
}

impl CostWeights {
    /// Every weight must be non-negative and finite (`straddle` is not checked, as before the
    /// module was split).
    fn validate(&self) -> Result<(), ConfigError> {
        for (field, value) in [
            ("weights.jerk", self.jerk),
            ("weights.time", self.time),
            ("weights.lateral_offset", self.lateral_offset),
            ("weights.lane", self.lane),
            ("weights.speed", self.speed),
            ("weights.follow_distance", self.follow_distance),
            ("weights.lateral_delay", self.lateral_delay),
            ("weights.lateral", self.lateral),
            ("weights.longitudinal", self.longitudinal),
        ] {
            non_negative(field, value)?;
        }
        Ok(())
    }
}

fn positive(field: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ConfigError { field, problem: format!("must be positive and finite, got {value}") })
    }
}

fn non_negative(field: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError { field, problem: format!("must be non-negative and finite, got {value}") })
    }
}

/// A non-empty list of finite values (positive ones when `need_positive`).
fn list(field: &'static str, values: &[f64], need_positive: bool) -> Result<(), ConfigError> {
    if values.is_empty() {
        return Err(ConfigError { field, problem: "must not be empty".into() });
    }
    for value in values {
        if !value.is_finite() || (need_positive && *value <= 0.0) {
            return Err(ConfigError { field, problem: format!("contains the unusable value {value}") });
        }
    }
    Ok(())
}
