//! The Frenet highway planner the pipeline drives with (Werling et al. 2010, "Optimal trajectory
//! generation for dynamic street scenarios in a Frenet frame").
//!
//! One [`FrenetPlanner::plan`] call (the stage's `step`):
//! 1. **Start state**: the previous plan's Frenet state at `now` when the ego still follows it
//!    (stitching: consecutive plans share position, velocity and acceleration), else the ego state.
//! 2. **Time-indexed obstacles**: every predicted trajectory (hypotheses above a probability) is
//!    sampled at the plan's own 0.02 s stamps, so stale predictions are read at the right time.
//! 3. **Lattice**: lateral quintics to every lane centre (and offsets around the target lane)
//!    times longitudinal quartics (speed keeping, stopping) and quintics (following a leader) over
//!    several horizons. Each candidate's cost is closed-form (jerk integral, horizon, end-state
//!    deviations), so hundreds are scored in microseconds.
//! 4. **Lazy checks**: candidates in cost order are sampled in Cartesian coordinates through the
//!    road and checked on that output (speed, total acceleration and jerk by finite differences
//!    over 0.02 s, curvature, no reversing) and against the obstacles (oriented boxes plus a
//!    headway gap); the first that passes is the plan.
//! 5. **Fallback**: if none passes, braking in the start lane is always checked: the lattice's
//!    stopping candidates, then the emergency profiles of [`crate::braking`] (as hard as the
//!    limits allow, to a stop or to a leader's speed). The least-bad candidate is returned with
//!    [`Health::Degraded`] and the reason: a small limit excess first, then short of the headway
//!    but keeping `min_gap_m` within the limits (the cheapest such: no harder than needed), then
//!    closer within the limits (largest gap first), larger excesses, and collisions last (later
//!    first). The output is never empty and never NaN.
//!
//! All `s` inside one plan are unwrapped from the start `s` (the road wraps them when mapping to
//! Cartesian). Trajectory points are vehicle-centre positions.

use crate::braking::BrakingProfile;
use crate::jmt::{AxisState, ExtendedPolynomial, Polynomial, jerk_squared_integral};
use common::frenet::{FrenetRoad, Lanes};
use common::geometry::{OrientedBox, Vec2};
use common::messages::{
    BehaviorDecision, EgoState, Health, PredictedPoint, Predictions, TrackedObject, Trajectory, TrajectoryPoint,
};
use common::time::{Duration, Stamp};
use common::units::angle_diff;
use serde::{Deserialize, Serialize};
use std::collections::BinaryHeap;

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
    pub vehicle_length_m: f64,
    /// Ego width, metres.
    pub vehicle_width_m: f64,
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
    /// Size used for objects whose reported size is not positive and finite: length, width, metres.
    pub default_object_size_m: (f64, f64),
    /// Cost weights.
    pub weights: CostWeights,
}

impl Default for FrenetPlannerConfig {
    fn default() -> Self {
        Self {
            speed_limit_mps: common::units::mph_to_mps(50.0),
            speed_aim_fraction: 0.97,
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
            vehicle_length_m: 4.8,
            vehicle_width_m: 2.0,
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
            default_object_size_m: (4.8, 2.0),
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
        let positive = |field: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(ConfigError { field, problem: format!("must be positive and finite, got {value}") })
            }
        };
        let non_negative = |field: &'static str, value: f64| {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(ConfigError { field, problem: format!("must be non-negative and finite, got {value}") })
            }
        };
        positive("speed_limit_mps", self.speed_limit_mps)?;
        positive("speed_aim_fraction", self.speed_aim_fraction)?;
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
        let list = |field: &'static str, values: &[f64], need_positive: bool| {
            if values.is_empty() {
                return Err(ConfigError { field, problem: "must not be empty".into() });
            }
            for value in values {
                if !value.is_finite() || (need_positive && *value <= 0.0) {
                    return Err(ConfigError { field, problem: format!("contains the unusable value {value}") });
                }
            }
            Ok(())
        };
        list("lateral_horizons_s", &self.lateral_horizons_s, true)?;
        list("lateral_offsets_m", &self.lateral_offsets_m, false)?;
        list("longitudinal_horizons_s", &self.longitudinal_horizons_s, true)?;
        list("speed_offsets_mps", &self.speed_offsets_mps, false)?;
        list("follow_offsets_m", &self.follow_offsets_m, false)?;
        non_negative("low_speed_mps", self.low_speed_mps)?;
        positive("vehicle_length_m", self.vehicle_length_m)?;
        positive("vehicle_width_m", self.vehicle_width_m)?;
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
        positive("default_object_size_m.0", self.default_object_size_m.0)?;
        positive("default_object_size_m.1", self.default_object_size_m.1)?;
        if self.max_checked == 0 {
            return Err(ConfigError { field: "max_checked", problem: "must be at least 1".into() });
        }
        let w = &self.weights;
        for (field, value) in [
            ("weights.jerk", w.jerk),
            ("weights.time", w.time),
            ("weights.lateral_offset", w.lateral_offset),
            ("weights.lane", w.lane),
            ("weights.speed", w.speed),
            ("weights.follow_distance", w.follow_distance),
            ("weights.lateral_delay", w.lateral_delay),
            ("weights.lateral", w.lateral),
            ("weights.longitudinal", w.longitudinal),
        ] {
            non_negative(field, value)?;
        }
        Ok(())
    }
}

/// What one planning cycle needs. Borrowed, so the pipeline keeps ownership of its messages.
#[derive(Debug, Clone, Copy)]
pub struct PlannerInput<'a> {
    /// The time the new plan starts at (its first point); usually the cycle's time.
    pub now: Stamp,
    /// The latest ego state (from localization or the controller's feedback).
    pub ego: &'a EgoState,
    /// The latest behavior decision (target lane, speed, leader).
    pub decision: &'a BehaviorDecision,
    /// The latest predictions; their point stamps index them in time, so stale ones still work.
    pub predictions: &'a Predictions,
    /// The road.
    pub road: &'a FrenetRoad,
}

/// What the last cycle did (for logs, benches and the report).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PlanStats {
    /// Candidates (lateral x longitudinal pairs) generated and evaluated: cost in closed form
    /// and a Frenet-domain pre-check of each polynomial's acceleration, jerk and reversing.
    pub candidates: usize,
    /// Candidates that passed the pre-check (plus the braking ones) and were sorted by cost.
    pub sorted: usize,
    /// Candidates sampled in Cartesian coordinates and checked.
    pub checked: usize,
    /// Predicted object trajectories checked against (after the relevance filter).
    pub tracks: usize,
    /// True when the plan started from the previous plan's state.
    pub stitched: bool,
    /// Cost of the returned candidate.
    pub chosen_cost: f64,
    /// True when a candidate passed every check.
    pub feasible: bool,
}

/// Kinematic figures of a sampled path, by finite differences over the sample spacing.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MeasuredLimits {
    /// Largest `|p(k+1) - p(k)| / dt`, m/s.
    pub max_speed_mps: f64,
    /// Largest `|p(k+1) - 2 p(k) + p(k-1)| / dt^2`, m/s^2.
    pub max_accel_mps2: f64,
    /// Largest |third difference| / dt^3, m/s^3.
    pub max_jerk_mps3: f64,
    /// Largest |v x a| / |v|^3 where the (central) speed exceeds 0.5 m/s, 1/m.
    pub max_curvature_1pm: f64,
}

impl MeasuredLimits {
    /// Measures a path sampled every `dt_s` (fewer than 2/3/4 points leave speed/accel/jerk at 0).
    /// Non-finite positions give infinite figures.
    #[must_use]
    pub fn measure(positions: &[Vec2], dt_s: f64) -> Self {
        // Maxima of squared magnitudes, one square root each at the end.
        let inv = 1.0 / dt_s;
        let (mut speed2, mut accel2, mut jerk2, mut curvature2) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
        let mut non_finite = false;
        for w in positions.windows(2) {
            let v2 = (w[1] - w[0]).length_squared();
            non_finite |= v2.is_nan();
            speed2 = speed2.max(v2);
        }
        for w in positions.windows(3) {
            let accel = w[2] - 2.0 * w[1] + w[0];
            accel2 = accel2.max(accel.length_squared());
            let velocity = (w[2] - w[0]) * 0.5;
            let v2 = velocity.length_squared();
            // |v x a| / |v|^3 with both in per-step units; speed above 0.5 m/s.
            if v2 * inv * inv > 0.25 {
                let cross = velocity.perp_dot(accel);
                curvature2 = curvature2.max(cross * cross / (v2 * v2 * v2));
            }
        }
        for w in positions.windows(4) {
            jerk2 = jerk2.max((w[3] - 3.0 * w[2] + 3.0 * w[1] - w[0]).length_squared());
        }
        if non_finite {
            return Self {
                max_speed_mps: f64::INFINITY,
                max_accel_mps2: f64::INFINITY,
                max_jerk_mps3: f64::INFINITY,
                max_curvature_1pm: f64::INFINITY,
            };
        }
        Self {
            max_speed_mps: speed2.sqrt() * inv,
            max_accel_mps2: accel2.sqrt() * inv * inv,
            max_jerk_mps3: jerk2.sqrt() * inv * inv * inv,
            max_curvature_1pm: curvature2.sqrt(),
        }
    }

    /// Measures a trajectory's points (spacing taken from the first two stamps).
    #[must_use]
    pub fn of_trajectory(trajectory: &Trajectory) -> Self {
        let positions: Vec<Vec2> = trajectory.points.iter().map(|p| Vec2::new(p.x_m, p.y_m)).collect();
        let dt_s = match trajectory.points.as_slice() {
            [first, second, ..] => (second.stamp - first.stamp).as_secs_f64(),
            _ => return Self::default(),
        };
        if !(dt_s > 0.0) {
            return Self { max_speed_mps: f64::INFINITY, ..Self::default() };
        }
        Self::measure(&positions, dt_s)
    }
}

fn nan_to_inf(value: f64) -> f64 {
    if value.is_nan() { f64::INFINITY } else { value }
}

/// A Frenet state: longitudinal and lateral position, velocity and acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct FrenetState {
    s: AxisState,
    d: AxisState,
}

impl FrenetState {
    fn is_finite(&self) -> bool {
        [self.s.position, self.s.velocity, self.s.acceleration, self.d.position, self.d.velocity, self.d.acceleration]
            .iter()
            .all(|v| v.is_finite())
    }
}

/// A longitudinal motion: a lattice polynomial or the emergency braking profile.
#[derive(Debug, Clone, Copy)]
enum LongitudinalPath {
    Polynomial(ExtendedPolynomial),
    Braking(BrakingProfile),
}

impl LongitudinalPath {
    fn position(&self, t_s: f64) -> f64 {
        match self {
            Self::Polynomial(path) => path.position(t_s),
            Self::Braking(path) => path.position(t_s),
        }
    }

    fn velocity(&self, t_s: f64) -> f64 {
        match self {
            Self::Polynomial(path) => path.velocity(t_s),
            Self::Braking(path) => path.velocity(t_s),
        }
    }

    fn state(&self, t_s: f64) -> AxisState {
        match self {
            Self::Polynomial(path) => path.state(t_s),
            Self::Braking(path) => path.state(t_s),
        }
    }
}

/// The plan kept for stitching: the chosen motions from the plan's start.
#[derive(Debug, Clone, Copy)]
struct Plan {
    start: Stamp,
    s: LongitudinalPath,
    d: ExtendedPolynomial,
}

impl Plan {
    fn state(&self, t_s: f64) -> FrenetState {
        FrenetState { s: self.s.state(t_s), d: self.d.state(t_s) }
    }
}

#[derive(Debug, Clone, Copy)]
struct LateralCandidate {
    path: ExtendedPolynomial,
    cost: f64,
    lane: usize,
    /// Passes the Frenet-domain pre-check.
    plausible: bool,
}

#[derive(Debug, Clone, Copy)]
struct LongitudinalCandidate {
    path: LongitudinalPath,
    cost: f64,
    stop: bool,
    /// The emergency braking profile (checked last, after the lattice's stopping candidates).
    emergency: bool,
    /// Passes the Frenet-domain pre-check.
    plausible: bool,
}

#[derive(Debug, Clone, Copy)]
struct Pair {
    cost: f64,
    lateral: u32,
    longitudinal: u32,
}

/// A pair's place in the check order: cheapest first (a reversed order for the max-heap), ties by
/// index so that the order is deterministic.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Ranked {
    cost: f64,
    index: u32,
}

impl Eq for Ranked {}

impl Ord for Ranked {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        other.cost.total_cmp(&self.cost).then_with(|| other.index.cmp(&self.index))
    }
}

impl PartialOrd for Ranked {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

/// One predicted trajectory of one object, sampled at the plan's stamps.
#[derive(Debug, Clone, Copy)]
struct Track {
    object_id: u32,
    length_m: f64,
    width_m: f64,
    /// Radius of the circle around its box, metres.
    radius_m: f64,
    /// The object's most probable hypothesis (used to pick leaders).
    primary: bool,
    /// In the ego's start lane and behind it at the start: a follower, whose rear-end collisions
    /// while the ego stays in its lane are not the ego's to avoid.
    follower: bool,
}

#[derive(Debug, Clone, Copy, Default)]
struct ObjectSample {
    center: Vec2,
    heading_rad: f64,
    /// Unwrapped from the plan's start s.
    s_m: f64,
    d_m: f64,
}

/// Why a candidate failed.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Failure {
    /// Over a kinematic limit by this fraction (or reversing: 1).
    Limits { excess: f64 },
    /// Closer than the headway gap to a vehicle ahead; `deficit_m_s` integrates the shortfall,
    /// `closest_m` is the smallest bumper gap to a vehicle it was short of, `excess` is the limit
    /// excess as in `Limits` (0 when within).
    Headway { step: usize, object_id: u32, deficit_m_s: f64, closest_m: f64, excess: f64 },
    /// Boxes overlap.
    Collision { step: usize, object_id: u32, excess: f64 },
}

impl Failure {
    /// Lower is less bad. In order: a small limit excess (up to [`SMALL_EXCESS`]); a headway
    /// violation within the limits that keeps at least `min_gap_m` bumper to bumper (all such
    /// rank equal: the cheapest of them is taken, see `plan`); one within the limits that comes
    /// closer (the larger closest gap first); a larger limit excess; a headway violation beyond
    /// the limits; a collision (later first). A time gap too short after a cut-in is recovered by
    /// braking within the limits, and no harder than keeping the distance needs.
    fn badness(&self, steps: usize, min_gap_m: f64) -> f64 {
        match *self {
            Failure::Limits { excess } if excess <= SMALL_EXCESS => excess,
            Failure::Headway { closest_m, excess, .. } if excess <= 0.0 => {
                1e6 + if closest_m >= min_gap_m { 0.0 } else { 1.0 + (min_gap_m - closest_m).min(4e5) }
            }
            Failure::Limits { excess } => 2e6 + excess.min(4e5),
            Failure::Headway { deficit_m_s, excess, .. } => 3e6 + deficit_m_s.min(4e5) + 10.0 * excess.min(1e4),
            Failure::Collision { step, excess, .. } => 4e6 + (steps.saturating_sub(step)) as f64 + excess.min(0.5),
        }
    }

    /// A headway violation within the limits that keeps at least `min_gap_m`.
    fn keeps_distance_within_limits(&self, min_gap_m: f64) -> bool {
        matches!(*self, Failure::Headway { closest_m, excess, .. } if excess <= 0.0 && closest_m >= min_gap_m)
    }

    fn describe(&self, dt_s: f64) -> String {
        match *self {
            Failure::Limits { excess } => format!("exceeds a hard limit by {:.1}%", 100.0 * excess),
            Failure::Collision { step, object_id, .. } => {
                format!("collides with object {object_id} at {:.2} s", step as f64 * dt_s)
            }
            Failure::Headway { step, object_id, .. } => {
                format!("violates the headway to object {object_id} from {:.2} s", step as f64 * dt_s)
            }
        }
    }
}

/// The Frenet lattice planner. See the module documentation.
///
/// ```
/// use common::frenet::Lanes;
/// use common::messages::{BehaviorDecision, BehaviorState, EgoState, Health, Predictions, TurnSignal};
/// use common::road_geometry::RoadGeometry;
/// use common::{Pose2, Stamp};
/// use trajectory::frenet_planner::{FrenetPlanner, FrenetPlannerConfig, PlannerInput};
///
/// let road = RoadGeometry::stadium(400.0, 150.0).build(Lanes::default()).unwrap();
/// let mut planner = FrenetPlanner::new(FrenetPlannerConfig::default()).unwrap();
/// // Only the pose and speed are needed; the Frenet fields are used when they agree with them.
/// let p = road.to_cartesian(10.0, 6.0);
/// let ego = EgoState { pose: Pose2::new(p.x, p.y, road.heading_at(10.0)), speed_mps: 12.0, ..EgoState::default() };
/// let decision = BehaviorDecision {
///     stamp: Stamp::ZERO,
///     state: BehaviorState::KeepLane,
///     target_lane: 1,
///     target_speed_mps: 20.0,
///     follow: None,
///     horizon_s: 5.0,
///     turn_signal: TurnSignal::Off,
///     health: Health::Nominal,
/// };
/// let predictions = Predictions::default();
/// let input = PlannerInput { now: Stamp::ZERO, ego: &ego, decision: &decision, predictions: &predictions, road: &road };
/// let trajectory = planner.plan(&input);
/// assert!(trajectory.health.is_nominal());
/// assert_eq!(trajectory.points.len(), 251); // 5 s every 0.02 s, from `now`
/// ```
#[derive(Debug, Clone)]
pub struct FrenetPlanner {
    config: FrenetPlannerConfig,
    steps: usize,
    dt_nanos: i64,
    previous: Option<Plan>,
    stats: PlanStats,
    lateral: Vec<LateralCandidate>,
    longitudinal: Vec<LongitudinalCandidate>,
    pairs: Vec<Pair>,
    lateral_failures: Vec<u8>,
    longitudinal_failures: Vec<u8>,
    tried: Vec<bool>,
    order: Vec<Ranked>,
    /// Scratch: the checked candidates short of the headway that keep the distance, within the limits.
    keeping_distance: Vec<(usize, Failure)>,
    tracks: Vec<Track>,
    samples: Vec<ObjectSample>,
    positions: Vec<Vec2>,
    frenet: Vec<(f64, f64)>,
    lane_table: LaneTable,
    /// When stitched: the time left in the previous plan's lateral manoeuvre and its end lane.
    lateral_commitment: Option<(f64, usize)>,
}

/// At most this many braking candidates are checked after the budget is spent.
const MAX_EMERGENCY_CHECKS: usize = 32;
/// A limit excess up to this fraction ranks before a headway violation in the fallback.
const SMALL_EXCESS: f64 = 0.1;
/// How long a pull-out from below the low speed waits before it moves sideways, seconds.
const PULL_OUT_DELAYS_S: [f64; 2] = [1.0, 2.0];
/// A pull-out rolls to the low speed plus this, m/s.
const PULL_OUT_EXTRA_MPS: f64 = 2.0;
/// Fractions of the checked limits the emergency braking profiles use.
const EMERGENCY_STRENGTHS: [f64; 2] = [0.95, 0.75];
/// Added to an emergency profile's cost: dearer than any lattice candidate.
const EMERGENCY_COST: f64 = 1e4;

/// After this many failed pairs a lateral or longitudinal candidate is not checked again.
const MAX_FAILURES_PER_CANDIDATE: u8 = 3;

/// Leader the planner may follow in one lane.
#[derive(Debug, Clone, Copy)]
struct Leader {
    track: usize,
    gap_m: f64,
}

/// Per-cycle context shared by the checks.
struct Context<'a> {
    road: &'a FrenetRoad,
    start_lane: usize,
}

impl FrenetPlanner {
    /// A planner with a validated config and no previous plan.
    pub fn new(config: FrenetPlannerConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let steps = (config.horizon_s / config.dt_s).round() as usize;
        let dt_nanos = Duration::from_secs_f64(config.dt_s).nanos.max(1);
        Ok(Self {
            config,
            steps,
            dt_nanos,
            previous: None,
            stats: PlanStats::default(),
            lateral: Vec::new(),
            longitudinal: Vec::new(),
            pairs: Vec::new(),
            lateral_failures: Vec::new(),
            longitudinal_failures: Vec::new(),
            tried: Vec::new(),
            order: Vec::new(),
            keeping_distance: Vec::new(),
            tracks: Vec::new(),
            samples: Vec::new(),
            positions: Vec::with_capacity(steps + 3),
            frenet: Vec::with_capacity(steps + 3),
            lane_table: LaneTable::default(),
            lateral_commitment: None,
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &FrenetPlannerConfig {
        &self.config
    }

    /// What the last [`plan`](Self::plan) call did.
    #[must_use]
    pub fn last_stats(&self) -> PlanStats {
        self.stats
    }

    /// Forgets the previous plan (the next plan starts from the ego state).
    pub fn reset(&mut self) {
        self.previous = None;
    }

    /// One planning cycle. Never panics; the result always has `horizon_s / dt_s + 1` finite
    /// points from `input.now`, and is [`Health::Degraded`] with the reasons when a hard limit or
    /// collision could not be avoided or the input was unusable.
    pub fn plan(&mut self, input: &PlannerInput<'_>) -> Trajectory {
        let road = input.road;
        let lanes = road.lanes();
        let mut reasons: Vec<String> = Vec::new();
        self.stats = PlanStats::default();

        // 1. Start state: stitch to the previous plan, or start from the ego.
        let stitched = self.previous.and_then(|plan| self.stitch_state(&plan, input));
        let start = match stitched {
            Some(state) => {
                self.stats.stitched = true;
                Some(state)
            }
            None => self.ego_start_state(input, &mut reasons),
        };
        let Some(mut start) = start else {
            reasons.push("no usable ego state and no previous plan: holding still at the road".into());
            return self.hold_still(input, &reasons);
        };
        start.s.position = road.wrap_s(start.s.position);
        let s0 = start.s.position;
        let d0 = start.d.position;
        let start_lane = nearest_lane(lanes, d0);

        // 2. Decision.
        let aim_mps = self.config.speed_limit_mps * self.config.speed_aim_fraction;
        let target_lane = if input.decision.target_lane < lanes.count {
            input.decision.target_lane
        } else {
            reasons.push(format!(
                "decision target lane {} does not exist ({} lanes); keeping lane {start_lane}",
                input.decision.target_lane, lanes.count
            ));
            start_lane
        };
        let desired_mps = if input.decision.target_speed_mps.is_finite() {
            input.decision.target_speed_mps.clamp(0.0, aim_mps)
        } else {
            reasons.push("decision target speed is not finite; keeping the current speed".into());
            start.s.velocity.clamp(0.0, aim_mps)
        };

        // 3. Obstacles at the plan's stamps.
        let non_finite = self.build_tracks(input.predictions, road, input.now, s0, start_lane);
        if non_finite > 0 {
            reasons.push(format!("{non_finite} predicted trajectories were not finite and are ignored"));
        }
        self.stats.tracks = self.tracks.len();

        let reach_m = 1.3 * self.config.speed_limit_mps * self.config.horizon_s + 20.0;
        self.lane_table.build(road, s0 - 10.0, s0 + reach_m);

        // 4. Lattice.
        let follow = input.decision.follow.and_then(|follow| {
            let gap_m = if follow.gap_m.is_finite() { follow.gap_m.max(0.0) } else { self.config.min_gap_m };
            self.tracks
                .iter()
                .position(|track| track.primary && track.object_id == follow.object_id)
                .map(|track| Leader { track, gap_m })
        });
        self.lateral_commitment = match (stitched, self.previous) {
            (Some(_), Some(previous)) => {
                let left_s = previous.d.duration_s() - (input.now - previous.start).as_secs_f64();
                let end_d = previous.d.end_position();
                (left_s > 0.0).then(|| (left_s, nearest_lane(lanes, end_d)))
            }
            _ => None,
        };
        self.build_lattice(road, start, start_lane, target_lane, desired_mps, follow);
        self.stats.sorted = self.pairs.len();

        // 5. Lazy checks in cost order.
        // A binary heap (built in linear time) yields the pairs cheapest first; usually one or a
        // few are taken, so a full sort would be wasted.
        let context = Context { road, start_lane };
        let mut order = std::mem::take(&mut self.order);
        order.clear();
        order
            .extend(self.pairs.iter().enumerate().map(|(index, pair)| Ranked { cost: pair.cost, index: index as u32 }));
        let mut order = BinaryHeap::from(order);
        let mut chosen: Option<usize> = None;
        let mut least_bad: Option<(f64, usize, Failure)> = None;
        let mut keeping_distance = std::mem::take(&mut self.keeping_distance);
        keeping_distance.clear();
        let min_gap_m = self.config.min_gap_m;
        let mut record = |index: usize, failure: Failure, steps: usize| {
            if failure.keeps_distance_within_limits(min_gap_m) {
                keeping_distance.push((index, failure));
            }
            let badness = failure.badness(steps, min_gap_m);
            if least_bad.is_none_or(|(best, _, _)| badness < best) {
                least_bad = Some((badness, index, failure));
            }
        };
        // A longitudinal (lateral) candidate that failed with several partners is skipped from
        // then on, so the budget is not spent on near-copies of one failing motion.
        self.lateral_failures.clear();
        self.lateral_failures.resize(self.lateral.len(), 0);
        self.longitudinal_failures.clear();
        self.longitudinal_failures.resize(self.longitudinal.len(), 0);
        self.tried.clear();
        self.tried.resize(self.pairs.len(), false);
        let mut deferred: Vec<Ranked> = Vec::new();
        while self.stats.checked < self.config.max_checked {
            let Some(Ranked { index, .. }) = order.pop() else { break };
            let index = index as usize;
            let pair = self.pairs[index];
            if self.lateral_failures[pair.lateral as usize] >= MAX_FAILURES_PER_CANDIDATE
                || self.longitudinal_failures[pair.longitudinal as usize] >= MAX_FAILURES_PER_CANDIDATE
            {
                deferred.push(Ranked { cost: pair.cost, index: index as u32 });
                continue;
            }
            self.stats.checked += 1;
            self.tried[index] = true;
            match self.check(&context, index) {
                None => {
                    chosen = Some(index);
                    break;
                }
                Some(failure) => {
                    self.lateral_failures[pair.lateral as usize] += 1;
                    self.longitudinal_failures[pair.longitudinal as usize] += 1;
                    record(index, failure, self.steps);
                }
            }
        }
        if chosen.is_none() {
            // Always try braking in the start lane (cheapest first) before giving up: the
            // lattice's stopping candidates, then the emergency profiles.
            let mut braking: Vec<Ranked> = order
                .drain()
                .chain(deferred)
                .filter(|ranked| {
                    let pair = self.pairs[ranked.index as usize];
                    !self.tried[ranked.index as usize]
                        && self.longitudinal[pair.longitudinal as usize].stop
                        && self.lateral[pair.lateral as usize].lane == start_lane
                })
                .collect();
            braking.sort_unstable_by(|a, b| b.cmp(a));
            let (emergency, lattice): (Vec<Ranked>, Vec<Ranked>) = braking.into_iter().partition(|ranked| {
                self.longitudinal[self.pairs[ranked.index as usize].longitudinal as usize].emergency
            });
            for ranked in lattice.into_iter().take(MAX_EMERGENCY_CHECKS).chain(emergency) {
                let index = ranked.index as usize;
                self.stats.checked += 1;
                match self.check(&context, index) {
                    None => {
                        chosen = Some(index);
                        break;
                    }
                    Some(failure) => record(index, failure, self.steps),
                }
            }
        }
        self.order = order.into_vec();
        // Short of the headway but keeping the distance, within the limits: the cheapest such.
        // (Ranking these by their shortfall would always pick the hardest braking: a stop
        // shortens the shortfall a little more than matching the leader's speed does.)
        if chosen.is_none()
            && let Some((badness, _, failure)) = least_bad
            && failure.keeps_distance_within_limits(min_gap_m)
        {
            let emergency_cost = self.config.weights.longitudinal * EMERGENCY_COST;
            let base_cost = |index: usize| {
                let pair = self.pairs[index];
                pair.cost - if self.longitudinal[pair.longitudinal as usize].emergency { emergency_cost } else { 0.0 }
            };
            let cheapest =
                keeping_distance.iter().min_by(|a, b| base_cost(a.0).total_cmp(&base_cost(b.0)).then(a.0.cmp(&b.0)));
            if let Some(&(index, failure)) = cheapest {
                least_bad = Some((badness, index, failure));
            }
        }
        self.keeping_distance = keeping_distance;
        let index = match (chosen, least_bad) {
            (Some(index), _) => {
                self.stats.feasible = true;
                index
            }
            (None, Some((_, index, failure))) => {
                reasons.push(format!(
                    "no candidate passed the checks ({} of {} checked); returning the least bad, which {}",
                    self.stats.checked,
                    self.pairs.len(),
                    failure.describe(self.config.dt_s)
                ));
                index
            }
            (None, None) => {
                reasons.push("the lattice is empty".into());
                return self.hold_still(input, &reasons);
            }
        };
        let pair = self.pairs[index];
        self.stats.chosen_cost = pair.cost;
        let plan = Plan {
            start: input.now,
            s: self.longitudinal[pair.longitudinal as usize].path,
            d: self.lateral[pair.lateral as usize].path,
        };
        self.previous = Some(plan);
        self.output(road, &plan, input.now, &reasons)
    }

    /// The stage's `step`: the same as [`plan`](Self::plan).
    pub fn step(&mut self, input: &PlannerInput<'_>) -> Trajectory {
        self.plan(input)
    }

    /// The previous plan's state at `now`, if the ego still follows it.
    ///
    /// Stitching joins the plans in position, velocity and acceleration at `now`, so the
    /// follower must switch to the new plan at `now`: a caller whose plan takes effect later
    /// (compute latency) passes that later time as `now`. Switching later than `now` leaves a
    /// seam of about `jerk change * latency^3 / 6` in position, which a 0.02 s finite difference
    /// turns into a jerk spike (seen as 10.2 m/s^3 with a 20 ms latency before the pipeline
    /// planned for the handover time).
    fn stitch_state(&self, plan: &Plan, input: &PlannerInput<'_>) -> Option<FrenetState> {
        let t_s = (input.now - plan.start).as_secs_f64();
        if !(t_s >= 0.0 && t_s <= self.config.horizon_s) {
            return None;
        }
        let ego = input.ego;
        if ego.pose.is_finite() {
            let ego_t_s = (ego.stamp - plan.start).as_secs_f64();
            if ego_t_s >= 0.0 && ego_t_s <= self.config.horizon_s {
                let state = plan.state(ego_t_s);
                let planned = input.road.to_cartesian(state.s.position, state.d.position);
                if planned.distance(ego.pose.position()) > self.config.stitch_tolerance_m {
                    return None;
                }
            }
        }
        let state = plan.state(t_s);
        state.is_finite().then_some(state)
    }

    /// The ego's Frenet state, propagated to `now`.
    fn ego_start_state(&self, input: &PlannerInput<'_>, reasons: &mut Vec<String>) -> Option<FrenetState> {
        let Some(mut state) = ego_frenet(input.ego, input.road) else {
            reasons.push("the ego state is not finite".into());
            return None;
        };
        let age_s = (input.now - input.ego.stamp).as_secs_f64();
        if age_s > self.config.max_ego_age_s {
            reasons.push(format!("the ego state is {age_s:.2} s old"));
        }
        if age_s > 0.0 {
            // Constant acceleration (not below standstill) up to the age limit.
            let dt = age_s.min(self.config.max_ego_age_s);
            let v_end = (state.s.velocity + state.s.acceleration * dt).max(0.0);
            state.s.position += 0.5 * (state.s.velocity + v_end) * dt;
            state.s.velocity = v_end;
            state.d.position += state.d.velocity * dt;
        }
        // Never start reversing, and cap what the vehicle could physically be doing.
        state.s.velocity = state.s.velocity.max(0.0);
        let accel_cap = self.config.max_accel_mps2;
        state.s.acceleration = state.s.acceleration.clamp(-accel_cap, accel_cap);
        state.d.acceleration = state.d.acceleration.clamp(-accel_cap, accel_cap);
        Some(state)
    }

    /// Samples every relevant predicted trajectory at the plan's stamps. Returns how many
    /// trajectories were dropped for non-finite values.
    fn build_tracks(
        &mut self,
        predictions: &Predictions,
        road: &FrenetRoad,
        now: Stamp,
        s0: f64,
        start_lane: usize,
    ) -> usize {
        self.tracks.clear();
        self.samples.clear();
        let mut non_finite = 0;
        let (default_length, default_width) = self.config.default_object_size_m;
        for prediction in &predictions.objects {
            let object = &prediction.object;
            let size = |value: f64, default: f64| if value.is_finite() && value > 0.0 { value } else { default };
            let length_m = size(object.length_m, default_length);
            let width_m = size(object.width_m, default_width);
            let best = prediction
                .trajectories
                .iter()
                .map(|t| t.probability)
                .filter(|p| p.is_finite())
                .fold(f64::NEG_INFINITY, f64::max);
            let mut primary_done = false;
            let mut sampled_any = false;
            for hypothesis in &prediction.trajectories {
                let probability = if hypothesis.probability.is_finite() { hypothesis.probability } else { best };
                let is_best = probability >= best;
                if !(probability >= self.config.min_hypothesis_probability || is_best) || hypothesis.points.is_empty() {
                    continue;
                }
                let finite = hypothesis
                    .points
                    .iter()
                    .all(|p| p.x_m.is_finite() && p.y_m.is_finite() && p.s_m.is_finite() && p.d_m.is_finite());
                if !finite {
                    non_finite += 1;
                    continue;
                }
                let primary = is_best && !primary_done;
                primary_done |= primary;
                sampled_any = true;
                let track = Track {
                    object_id: object.id,
                    length_m,
                    width_m,
                    radius_m: 0.5 * length_m.hypot(width_m),
                    primary,
                    follower: false,
                };
                let mut prepared = PreparedPoints::new(&hypothesis.points, object, road, s0);
                self.push_track(track, road, now, s0, start_lane, |t| prepared.sample(t));
            }
            if !sampled_any {
                // Sizes were defaulted above; the motion must be finite.
                let moving_finite = [object.x_m, object.y_m, object.vx_mps, object.vy_mps, object.s_m, object.d_m]
                    .iter()
                    .all(|v| v.is_finite());
                if moving_finite {
                    let track = Track {
                        object_id: object.id,
                        length_m,
                        width_m,
                        radius_m: 0.5 * length_m.hypot(width_m),
                        primary: true,
                        follower: false,
                    };
                    let stamp = predictions.stamp;
                    self.push_track(track, road, now, s0, start_lane, |t| {
                        sample_constant_velocity(object, stamp, road, s0, t)
                    });
                } else {
                    non_finite += 1;
                }
            }
        }
        non_finite
    }

    fn push_track(
        &mut self,
        mut track: Track,
        road: &FrenetRoad,
        now: Stamp,
        s0: f64,
        start_lane: usize,
        mut sample_at: impl FnMut(Stamp) -> ObjectSample,
    ) {
        let first = self.samples.len();
        let reach_mps = 1.2 * self.config.speed_limit_mps;
        let margin_m = 30.0 + track.length_m;
        let mut relevant = false;
        for k in 0..=self.steps {
            let t = now + Duration::from_nanos(self.dt_nanos * k as i64);
            let sample = sample_at(t);
            let ahead = sample.s_m - s0;
            relevant |= ahead >= -margin_m && ahead <= reach_mps * k as f64 * self.config.dt_s + margin_m;
            self.samples.push(sample);
        }
        if !relevant {
            self.samples.truncate(first);
            return;
        }
        let start = self.samples[first];
        // Entirely behind the ego (not overlapping it) at the start.
        let behind_m = 0.5 * (track.length_m + self.config.vehicle_length_m);
        track.follower = start.s_m < s0 - behind_m && road.lanes().lane_of(start.d_m) == Some(start_lane);
        self.tracks.push(track);
    }

    fn sample(&self, track: usize, step: usize) -> ObjectSample {
        self.samples[track * (self.steps + 1) + step.min(self.steps)]
    }

    /// The object's (unwrapped) s and s-rate at `t_s` after the plan start, extrapolated at
    /// constant speed beyond the horizon.
    fn track_s_at(&self, track: usize, t_s: f64) -> (f64, f64) {
        let dt = self.config.dt_s;
        let last = self.steps;
        let step = ((t_s / dt).floor().max(0.0) as usize).min(last - 1);
        let a = self.sample(track, step);
        let b = self.sample(track, step + 1);
        let rate = (b.s_m - a.s_m) / dt;
        (a.s_m + rate * (t_s - step as f64 * dt), rate)
    }

    fn build_lattice(
        &mut self,
        road: &FrenetRoad,
        start: FrenetState,
        start_lane: usize,
        target_lane: usize,
        desired_mps: f64,
        follow: Option<Leader>,
    ) {
        let config = &self.config;
        let weights = config.weights;
        let lanes = road.lanes();
        self.lateral.clear();
        self.longitudinal.clear();
        self.pairs.clear();
        let low_speed = start.s.velocity < config.low_speed_mps;
        let s0 = start.s.position;
        let d0 = start.d.position;
        for lane in 0..lanes.count {
            // Below the low speed only the start lane is planned, except a lane change that was
            // asked for: it may pull out once the car rolls (a delayed lateral move, priced
            // against rolling to the pull-out speed, not following the vehicle it leaves behind).
            // Without it a car that stopped behind a stopped vehicle, boxed in, could never
            // leave: lateral moves need speed, and the stopped vehicle allows none in lane.
            let pull_out = low_speed
                && lane == target_lane
                && lane != start_lane
                && start.d.velocity.abs() < 0.2
                && start.d.acceleration.abs() < 0.5;
            if low_speed && lane != start_lane && !pull_out {
                continue;
            }
            let centre = lanes.center_d(lane);
            let lane_gap = lane.abs_diff(target_lane) as f64;
            let first_lateral = self.lateral.len();
            let mut ends: Vec<f64> = if lane == target_lane && !low_speed {
                config.lateral_offsets_m.iter().map(|offset| centre + offset).collect()
            } else {
                vec![centre]
            };
            if low_speed && !pull_out {
                ends.push(d0);
            }
            // The previous manoeuvre to this lane: its remaining time is one more horizon, and
            // ending later than it costs.
            let committed_left_s =
                self.lateral_commitment.filter(|(_, end_lane)| *end_lane == lane).map(|(left, _)| left);
            let continuation = committed_left_s.filter(|left| *left >= 0.3);
            if pull_out {
                let at_rest = AxisState::new(d0, 0.0, 0.0);
                for delay_s in PULL_OUT_DELAYS_S {
                    for &duration in &config.lateral_horizons_s {
                        let Ok(polynomial) = Polynomial::quintic(at_rest, AxisState::new(centre, 0.0, 0.0), duration)
                        else {
                            continue;
                        };
                        let cost = weights.jerk * jerk_squared_integral(&polynomial)
                            + weights.time * (delay_s + duration)
                            + weights.lane * lane_gap;
                        self.lateral.push(LateralCandidate {
                            path: ExtendedPolynomial::delayed(polynomial, delay_s),
                            cost,
                            lane,
                            plausible: within_frenet_limits(&polynomial, config, false, f64::INFINITY),
                        });
                    }
                }
            }
            for &d_end in ends.iter().filter(|_| !pull_out) {
                for duration in config.lateral_horizons_s.iter().copied().chain(continuation) {
                    let Ok(polynomial) = Polynomial::quintic(start.d, AxisState::new(d_end, 0.0, 0.0), duration) else {
                        continue;
                    };
                    let delay_s = committed_left_s.map_or(0.0, |left| (duration - left).max(0.0));
                    let cost = weights.jerk * jerk_squared_integral(&polynomial)
                        + weights.time * duration
                        + weights.lateral_offset * (d_end - centre).powi(2)
                        + weights.lane * lane_gap
                        + weights.lateral_delay * delay_s
                        + weights.straddle * straddle_s(&polynomial, lanes, config.vehicle_width_m);
                    let plausible = within_frenet_limits(&polynomial, config, false, f64::INFINITY);
                    self.lateral.push(LateralCandidate {
                        path: ExtendedPolynomial::new(polynomial),
                        cost,
                        lane,
                        plausible,
                    });
                }
            }
            // Cartesian speed = s_dot * speed_scale * (1 + curvature * d): the largest factor
            // over the reachable stretch converts the aimed speed into s_dot conservatively.
            // The aimed speed converts with the local factor; the limit with the largest factor
            // over the reachable stretch, so that no curve ahead pushes the output over it.
            let d_extremes = ends.iter().fold((d0, d0), |(lo, hi), d| (lo.min(*d), hi.max(*d)));
            let reach_m = config.speed_limit_mps * config.horizon_s + 10.0;
            let here = road.frame_at(s0);
            let factor = (here.speed_scale * (1.0 + here.curvature_1pm * centre)).max(0.1);
            let mut factor_max: f64 = factor;
            let mut factor_min: f64 = factor;
            let mut along = -5.0;
            while along <= reach_m {
                let frame = road.frame_at(s0 + along);
                for d in [d_extremes.0, d_extremes.1] {
                    let f = frame.speed_scale * (1.0 + frame.curvature_1pm * d);
                    factor_max = factor_max.max(f);
                    factor_min = factor_min.min(f);
                }
                along += 10.0;
            }
            let max_s_dot = 0.99 * config.speed_limit_mps / factor_max;
            let s_dot_ceiling = config.speed_limit_mps / factor_min.max(0.1);
            // Leaders in this lane: the decision's (target lane only) and the nearest ahead.
            let mut leaders: Vec<Leader> = Vec::with_capacity(2);
            if lane == target_lane
                && let Some(leader) = follow
                && (!pull_out || lanes.lane_of(self.sample(leader.track, 0).d_m) == Some(lane))
            {
                leaders.push(leader);
            }
            let nearest_ahead = (0..self.tracks.len())
                .filter(|&track| self.tracks[track].primary)
                .filter(|&track| {
                    let sample = self.sample(track, 0);
                    sample.s_m > s0 && lanes.lane_of(sample.d_m) == Some(lane)
                })
                .min_by(|&a, &b| self.sample(a, 0).s_m.total_cmp(&self.sample(b, 0).s_m));
            if let Some(track) = nearest_ahead
                && !leaders.iter().any(|l| self.tracks[l.track].object_id == self.tracks[track].object_id)
            {
                let (_, rate) = self.track_s_at(track, 0.0);
                leaders.push(Leader { track, gap_m: config.min_gap_m + config.follow_time_gap_s * rate.max(0.0) });
            }
            // The reference speed: the desired one, or a close leader's if slower.
            // The reference speed: the desired one, or a close leader's if slower; that leader's
            // follow position then also prices the speed-keeping candidates' end positions.
            let mut reference_mps =
                if pull_out { desired_mps.max(config.low_speed_mps + PULL_OUT_EXTRA_MPS) } else { desired_mps };
            let mut constraining: Option<Leader> = None;
            for leader in &leaders {
                let (s_now, rate) = self.track_s_at(leader.track, 0.0);
                let within_m = desired_mps * config.horizon_s + leader.gap_m + 20.0;
                let leader_mps = (rate * factor).max(0.0);
                if s_now - s0 < within_m && leader_mps < reference_mps {
                    reference_mps = leader_mps;
                    constraining = Some(*leader);
                }
            }
            let follow_s_by_horizon: Vec<Option<f64>> = config
                .longitudinal_horizons_s
                .iter()
                .map(|&duration| {
                    constraining.map(|leader| {
                        let (s_leader, _) = self.track_s_at(leader.track, duration);
                        s_leader - leader.gap_m - 0.5 * (self.tracks[leader.track].length_m + config.vehicle_length_m)
                    })
                })
                .collect();
            let first_longitudinal = self.longitudinal.len();
            let start_speed_mps = start.s.velocity * factor;
            // (speed, a stopping candidate, ramped at the comfortable acceleration): only
            // candidates that stay in the start lane are ramped; a lane change may need to speed
            // up into its gap, and a pull-out needs its speed by the time it moves sideways.
            let ramped = lane == start_lane;
            let speeds = config.speed_offsets_mps.iter().map(|offset| ((desired_mps + offset).max(0.0), false, ramped));
            let pull_out_speed = pull_out.then_some((config.low_speed_mps + PULL_OUT_EXTRA_MPS, false, false));
            for (speed_mps, stop, ramped) in speeds.chain(pull_out_speed).chain(std::iter::once((0.0, true, false))) {
                for (&duration, follow_s) in config.longitudinal_horizons_s.iter().zip(&follow_s_by_horizon) {
                    let ramp_mps = start_speed_mps + config.comfort_accel_mps2 * duration;
                    let speed_mps =
                        if ramped && speed_mps > start_speed_mps { speed_mps.min(ramp_mps) } else { speed_mps };
                    let end_s_dot = (speed_mps / factor).min(max_s_dot);
                    let Ok(polynomial) = Polynomial::quartic(start.s, end_s_dot, 0.0, duration) else {
                        continue;
                    };
                    let gap_cost = follow_s.map_or(0.0, |follow_s| {
                        weights.follow_distance * (polynomial.position(duration) - follow_s).powi(2)
                    });
                    let cost = weights.jerk * jerk_squared_integral(&polynomial)
                        + weights.time * duration
                        + weights.speed * (speed_mps - reference_mps).powi(2)
                        + gap_cost;
                    let plausible = stop || within_frenet_limits(&polynomial, config, true, s_dot_ceiling);
                    self.longitudinal.push(LongitudinalCandidate {
                        path: LongitudinalPath::Polynomial(ExtendedPolynomial::new(polynomial)),
                        cost,
                        stop,
                        emergency: false,
                        plausible,
                    });
                }
            }
            for leader in &leaders {
                let leader_length = self.tracks[leader.track].length_m;
                for &duration in &config.longitudinal_horizons_s {
                    let (s_leader, rate) = self.track_s_at(leader.track, duration);
                    let end_speed = rate.max(0.0);
                    if end_speed * factor > desired_mps + 0.5 {
                        continue;
                    }
                    let follow_s = s_leader - leader.gap_m - 0.5 * (leader_length + config.vehicle_length_m);
                    for &offset in &config.follow_offsets_m {
                        let s_end = follow_s + offset;
                        if s_end <= s0 {
                            continue;
                        }
                        let end = AxisState::new(s_end, end_speed, 0.0);
                        let Ok(polynomial) = Polynomial::quintic(start.s, end, duration) else { continue };
                        let cost = weights.jerk * jerk_squared_integral(&polynomial)
                            + weights.time * duration
                            + weights.follow_distance * offset * offset
                            + weights.speed * (end_speed * factor - reference_mps).powi(2);
                        let plausible = within_frenet_limits(&polynomial, config, true, s_dot_ceiling);
                        self.longitudinal.push(LongitudinalCandidate {
                            path: LongitudinalPath::Polynomial(ExtendedPolynomial::new(polynomial)),
                            cost,
                            stop: false,
                            emergency: false,
                            plausible,
                        });
                    }
                }
            }
            if lane == start_lane {
                // The emergency braking profiles: as hard as the limits allow (two strengths,
                // since the road's curvature adds to the braking), to a stop and to each
                // leader's speed. Priced like the rest plus a large constant: they are a last
                // resort, and are checked after the lattice's own stopping candidates.
                let mut targets = vec![0.0];
                targets.extend(leaders.iter().map(|leader| self.track_s_at(leader.track, 0.0).1.max(0.0)));
                for strength in EMERGENCY_STRENGTHS {
                    let decel = strength * config.limit_safety_factor * config.max_accel_mps2;
                    let jerk = strength * config.limit_safety_factor * config.max_jerk_mps3;
                    for &target in &targets {
                        if target >= start.s.velocity {
                            continue;
                        }
                        let profile = BrakingProfile::new(start.s, target, decel, jerk);
                        let cost = EMERGENCY_COST
                            + weights.jerk * profile.jerk_squared_integral()
                            + weights.speed * (target * factor - reference_mps).powi(2);
                        self.longitudinal.push(LongitudinalCandidate {
                            path: LongitudinalPath::Braking(profile),
                            cost,
                            stop: true,
                            emergency: true,
                            plausible: true,
                        });
                    }
                }
            }
            for lateral in first_lateral..self.lateral.len() {
                for longitudinal in first_longitudinal..self.longitudinal.len() {
                    self.stats.candidates += 1;
                    let braking = self.longitudinal[longitudinal].stop && lane == start_lane;
                    if !(braking || (self.lateral[lateral].plausible && self.longitudinal[longitudinal].plausible)) {
                        continue;
                    }
                    let cost = weights.lateral * self.lateral[lateral].cost
                        + weights.longitudinal * self.longitudinal[longitudinal].cost;
                    self.pairs.push(Pair { cost, lateral: lateral as u32, longitudinal: longitudinal as u32 });
                }
            }
        }
    }

    /// Samples a candidate at every step from -dt to horizon + dt into the scratch buffers.
    fn sample_candidate(&mut self, road: &FrenetRoad, s: &LongitudinalPath, d: &ExtendedPolynomial) {
        self.positions.clear();
        self.frenet.clear();
        let dt = self.config.dt_s;
        for k in 0..self.steps + 3 {
            let t = (k as f64 - 1.0) * dt;
            let s_m = s.position(t);
            let d_m = d.position(t);
            self.frenet.push((s_m, d_m));
            self.positions.push(self.lane_table.point(road, s_m, d_m));
        }
    }

    /// Checks one pair; `None` when it passes.
    fn check(&mut self, context: &Context<'_>, index: usize) -> Option<Failure> {
        let pair = self.pairs[index];
        let s = self.longitudinal[pair.longitudinal as usize].path;
        let d = self.lateral[pair.lateral as usize].path;
        self.sample_candidate(context.road, &s, &d);
        let config = &self.config;
        let dt = config.dt_s;
        // No reversing (checked on the polynomial: the Cartesian speed has no sign).
        let mut reverse = false;
        for k in 0..=self.steps {
            if s.velocity(k as f64 * dt) < -0.1 {
                reverse = true;
                break;
            }
        }
        let measured = MeasuredLimits::measure(&self.positions, dt);
        let ratios = [
            measured.max_speed_mps / config.speed_limit_mps,
            measured.max_accel_mps2 / (config.limit_safety_factor * config.max_accel_mps2),
            measured.max_jerk_mps3 / (config.limit_safety_factor * config.max_jerk_mps3),
            measured.max_curvature_1pm / config.max_curvature_1pm,
        ];
        let excess = ratios.iter().fold(if reverse { 1.0_f64 } else { 0.0 }, |worst, r| worst.max(r - 1.0));
        let excess = nan_to_inf(excess).max(0.0);
        match self.collision(context, self.lateral[pair.lateral as usize].lane) {
            Some(Failure::Headway { step, object_id, deficit_m_s, closest_m, .. }) => {
                Some(Failure::Headway { step, object_id, deficit_m_s, closest_m, excess })
            }
            Some(Failure::Collision { step, object_id, .. }) => Some(Failure::Collision { step, object_id, excess }),
            Some(limits @ Failure::Limits { .. }) => Some(limits),
            None => (excess > 0.0).then_some(Failure::Limits { excess }),
        }
    }

    /// The first collision (box overlap) or else the headway violation of the sampled candidate.
    /// After a headway violation the scan goes on, so that failures can be ranked (the first
    /// overlap, the integrated headway shortfall).
    fn collision(&self, context: &Context<'_>, candidate_lane: usize) -> Option<Failure> {
        if self.tracks.is_empty() {
            return None;
        }
        let mut first_headway: Option<(usize, u32)> = None;
        let mut headway_deficit_m_s = 0.0;
        let mut closest_m = f64::INFINITY;
        let config = &self.config;
        let lanes = context.road.lanes();
        let ego_length = config.vehicle_length_m + 2.0 * config.collision_margin_long_m;
        let ego_width = config.vehicle_width_m + 2.0 * config.collision_margin_lat_m;
        let ego_radius = 0.5 * ego_length.hypot(ego_width);
        let mut heading = 0.0;
        for k in 0..=self.steps {
            // Scratch index k + 1 is time k * dt.
            let (s_ego, d_ego) = self.frenet[k + 1];
            let velocity = self.positions[k + 2] - self.positions[k];
            let speed = (self.frenet[k + 2].0 - self.frenet[k].0) / (2.0 * config.dt_s);
            // The heading (an atan2) is computed only when a box test needs it.
            let mut ego_box: Option<OrientedBox> = None;
            let ego_in_start_lane = lanes.lane_of(d_ego) == Some(context.start_lane);
            for (index, track) in self.tracks.iter().enumerate() {
                let sample = self.sample(index, k);
                let ahead = sample.s_m - s_ego;
                let half_lengths = 0.5 * (track.length_m + config.vehicle_length_m);
                let reach = half_lengths
                    + config.collision_margin_long_m
                    + config.min_gap_m
                    + config.min_time_gap_s * speed.abs().max(config.speed_limit_mps)
                    + 1.0;
                if ahead.abs() > reach + 0.5 * (track.width_m + ego_width) {
                    continue;
                }
                if track.follower && ego_in_start_lane && ahead < 0.0 {
                    continue;
                }
                let lateral_overlap = (sample.d_m - d_ego).abs()
                    < 0.5 * (track.width_m + config.vehicle_width_m) + config.collision_margin_lat_m;
                // Headway ahead (the ego's speed sets it) and, once the ego has left its start
                // lane, behind (the other vehicle's speed sets it: no cutting in).
                let (deficit, gap_m) = if !lateral_overlap {
                    (0.0, f64::INFINITY)
                } else if ahead > 0.0 {
                    let gap_m = ahead - half_lengths;
                    let later = self.sample(index, (k + 1).min(self.steps));
                    let stationary = k < self.steps && (later.s_m - sample.s_m).abs() < 0.5 * config.dt_s;
                    let mut wanted_m = config.min_gap_m + config.min_time_gap_s * speed.max(0.0);
                    // (Only for a candidate that stays behind it: one that pulls out passes it.)
                    if stationary && lanes.lane_of(sample.d_m) == Some(candidate_lane) {
                        wanted_m = wanted_m.max(config.min_stationary_gap_m);
                    }
                    (wanted_m - gap_m, gap_m)
                } else if !ego_in_start_lane {
                    let later = self.sample(index, k + 1);
                    let object_speed = if k < self.steps { (later.s_m - sample.s_m) / config.dt_s } else { speed };
                    let gap_m = -ahead - half_lengths;
                    (config.min_gap_m + config.min_time_gap_s * object_speed.max(0.0) - gap_m, gap_m)
                } else {
                    (0.0, f64::INFINITY)
                };
                if deficit > 0.0 {
                    headway_deficit_m_s += deficit * config.dt_s;
                    closest_m = closest_m.min(gap_m);
                    first_headway.get_or_insert((k, track.object_id));
                }
                // Bounding circles first: the heading (an atan2) only when they meet.
                let reach_m = ego_radius + track.radius_m;
                if (sample.center - self.positions[k + 1]).length_squared() > reach_m * reach_m {
                    continue;
                }
                let ego_box = *ego_box.get_or_insert_with(|| {
                    if velocity.length_squared() > 1e-8 {
                        heading = velocity.y.atan2(velocity.x);
                    } else if k == 0 {
                        heading = context.road.frame_at(s_ego).heading_rad;
                    }
                    OrientedBox::new(self.positions[k + 1], heading, ego_length, ego_width)
                });
                let object_box = OrientedBox::new(sample.center, sample.heading_rad, track.length_m, track.width_m);
                if ego_box.overlaps(&object_box) {
                    return Some(Failure::Collision { step: k, object_id: track.object_id, excess: 0.0 });
                }
            }
        }
        first_headway.map(|(step, object_id)| Failure::Headway {
            step,
            object_id,
            deficit_m_s: headway_deficit_m_s,
            closest_m,
            excess: 0.0,
        })
    }

    /// Builds the output trajectory of a plan (and checks it is finite).
    fn output(&mut self, road: &FrenetRoad, plan: &Plan, now: Stamp, reasons: &[String]) -> Trajectory {
        self.sample_candidate(road, &plan.s, &plan.d);
        let dt = self.config.dt_s;
        let mut points = Vec::with_capacity(self.steps + 1);
        for k in 0..=self.steps {
            let (s_m, d_m) = self.frenet[k + 1];
            let position = self.positions[k + 1];
            let velocity = (self.positions[k + 2] - self.positions[k]) / (2.0 * dt);
            let accel = (self.positions[k + 2] - 2.0 * position + self.positions[k]) / (dt * dt);
            let speed = velocity.length();
            let t = k as f64 * dt;
            let (heading_rad, accel_mps2, curvature_1pm) = if speed > 0.05 {
                let curvature = if speed > 0.5 { velocity.perp_dot(accel) / speed.powi(3) } else { 0.0 };
                (velocity.y.atan2(velocity.x), accel.dot(velocity) / speed, curvature)
            } else {
                let frame = road.frame_at(s_m);
                let lane_curvature = frame.curvature_1pm / (1.0 + frame.curvature_1pm * d_m).max(0.1);
                (frame.heading_rad, plan.s.state(t).acceleration, lane_curvature)
            };
            points.push(TrajectoryPoint {
                stamp: now + Duration::from_nanos(self.dt_nanos * k as i64),
                x_m: position.x,
                y_m: position.y,
                heading_rad,
                speed_mps: speed,
                accel_mps2,
                curvature_1pm,
            });
        }
        let finite = points.iter().all(|p| {
            [p.x_m, p.y_m, p.heading_rad, p.speed_mps, p.accel_mps2, p.curvature_1pm].iter().all(|v| v.is_finite())
        });
        let mut reasons = reasons.to_vec();
        if !finite {
            reasons.push("the chosen candidate was not finite".into());
            self.previous = None;
            return self.hold_still_at(road, now, Vec2::ZERO, &reasons);
        }
        Trajectory { stamp: now, points, health: health_of(&reasons) }
    }

    /// A stationary trajectory where the ego is (or at the road's start when nothing is known).
    fn hold_still(&mut self, input: &PlannerInput<'_>, reasons: &[String]) -> Trajectory {
        self.previous = None;
        let ego = input.ego;
        let road = input.road;
        let position = if ego.pose.position().is_finite() {
            ego.pose.position()
        } else if ego.s_m.is_finite() && ego.d_m.is_finite() {
            road.to_cartesian(ego.s_m, ego.d_m)
        } else {
            road.to_cartesian(0.0, road.lanes().center_d(0))
        };
        self.hold_still_at(road, input.now, position, reasons)
    }

    fn hold_still_at(&self, road: &FrenetRoad, now: Stamp, position: Vec2, reasons: &[String]) -> Trajectory {
        let position = if position.is_finite() { position } else { road.to_cartesian(0.0, road.lanes().center_d(0)) };
        let s = road.to_frenet(position, None).map_or(0.0, |f| f.s_m);
        let frame = road.frame_at(s);
        let points = (0..=self.steps)
            .map(|k| TrajectoryPoint {
                stamp: now + Duration::from_nanos(self.dt_nanos * k as i64),
                x_m: position.x,
                y_m: position.y,
                heading_rad: frame.heading_rad,
                speed_mps: 0.0,
                accel_mps2: 0.0,
                curvature_1pm: 0.0,
            })
            .collect();
        let mut reasons = reasons.to_vec();
        if reasons.is_empty() {
            reasons.push("holding still".into());
        }
        Trajectory { stamp: now, points, health: health_of(&reasons) }
    }
}

/// The Frenet-domain pre-check: a polynomial whose own acceleration or jerk (sampled every
/// 0.2 s up to its duration or the horizon) exceeds 1.1 x the checked limits cannot meet them in
/// Cartesian coordinates (the road's speed factor is within a few per cent of 1), nor can a
/// longitudinal one that reverses or whose `s_dot` exceeds `max_velocity` (the speed limit over the
/// smallest speed factor of the stretch).
/// Time the body (of width `vehicle_width_m`) spends across a lane line while following
/// `polynomial`, seconds, sampled every 0.1 s: where its centre is more than half a lane minus
/// half the width off the nearest lane centre.
fn straddle_s(polynomial: &Polynomial, lanes: Lanes, vehicle_width_m: f64) -> f64 {
    const STEP_S: f64 = 0.1;
    let allowed_m = 0.5 * lanes.width_m - 0.5 * vehicle_width_m;
    let samples = (polynomial.duration_s / STEP_S).ceil().max(0.0) as usize;
    let across = (0..samples)
        .filter(|&i| {
            let d_m = polynomial.position((i as f64 + 0.5) * STEP_S);
            (d_m - lanes.center_d(nearest_lane(lanes, d_m))).abs() > allowed_m
        })
        .count();
    across as f64 * STEP_S
}

fn within_frenet_limits(
    polynomial: &Polynomial,
    config: &FrenetPlannerConfig,
    longitudinal: bool,
    max_velocity: f64,
) -> bool {
    let accel_limit = 1.1 * config.limit_safety_factor * config.max_accel_mps2;
    let jerk_limit = 1.1 * config.limit_safety_factor * config.max_jerk_mps3;
    let end = polynomial.duration_s.min(config.horizon_s);
    let samples = (end / 0.2).ceil().max(1.0) as usize;
    (0..=samples).all(|i| {
        let t = end * i as f64 / samples as f64;
        polynomial.acceleration(t).abs() <= accel_limit
            && polynomial.jerk(t).abs() <= jerk_limit
            && (!longitudinal || (polynomial.velocity(t) >= -0.1 && polynomial.velocity(t) <= max_velocity))
    })
}

/// The Cartesian point `d_m` right of the reference line at `s_m`: `FrenetRoad::to_cartesian`,
/// whose frame normal is already the smoothed chord normal (see `common::frenet`).
#[must_use]
pub fn lane_point(road: &FrenetRoad, s_m: f64, d_m: f64) -> Vec2 {
    road.to_cartesian(s_m, d_m)
}

/// [`lane_point`] tabulated for one cycle: the reference point and the frame normal with their
/// `s`-derivatives at nodes every [`LaneTable::SPACING_M`] (aligned to multiples of it, so
/// consecutive cycles share nodes), cubic Hermite in between. Within a spline piece the reference
/// point is a cubic, which Hermite interpolation reproduces exactly; the normal is smooth, so the
/// error is far below a micrometre, at a few nanoseconds per point instead of three spline
/// evaluations.
#[derive(Debug, Clone, Default)]
struct LaneTable {
    start_s_m: f64,
    /// (point, d point / ds, normal, d normal / ds) per node.
    nodes: Vec<[Vec2; 4]>,
}

impl LaneTable {
    const SPACING_M: f64 = 1.0;

    fn build(&mut self, road: &FrenetRoad, from_s_m: f64, to_s_m: f64) {
        self.nodes.clear();
        self.start_s_m = (from_s_m / Self::SPACING_M).floor() * Self::SPACING_M;
        let count = ((to_s_m - self.start_s_m) / Self::SPACING_M).ceil().max(1.0) as usize + 1;
        for i in 0..count {
            let frame = road.frame_at(self.start_s_m + i as f64 * Self::SPACING_M);
            self.nodes.push([frame.point, frame.point_rate, frame.normal_right, frame.normal_rate]);
        }
    }

    fn point(&self, road: &FrenetRoad, s_m: f64, d_m: f64) -> Vec2 {
        let x = (s_m - self.start_s_m) / Self::SPACING_M;
        let index = x.floor();
        if !(index >= 0.0 && (index as usize) + 1 < self.nodes.len()) {
            return lane_point(road, s_m, d_m);
        }
        let i = index as usize;
        let u = x - index;
        let (u2, u3) = (u * u, u * u * u);
        let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
        let h10 = (u3 - 2.0 * u2 + u) * Self::SPACING_M;
        let h01 = -2.0 * u3 + 3.0 * u2;
        let h11 = (u3 - u2) * Self::SPACING_M;
        let [p0, dp0, n0, dn0] = self.nodes[i];
        let [p1, dp1, n1, dn1] = self.nodes[i + 1];
        let on_line = p0 * h00 + dp0 * h10 + p1 * h01 + dp1 * h11;
        let normal = n0 * h00 + dn0 * h10 + n1 * h01 + dn1 * h11;
        on_line + normal * d_m
    }
}

fn health_of(reasons: &[String]) -> Health {
    if reasons.is_empty() { Health::Nominal } else { Health::degraded(reasons.join("; ")) }
}

/// The lane containing `d`, or the nearest one off the carriageway.
fn nearest_lane(lanes: Lanes, d_m: f64) -> usize {
    let index = (d_m / lanes.width_m).floor();
    if index.is_nan() { 0 } else { index.clamp(0.0, (lanes.count - 1) as f64) as usize }
}

/// The ego's Frenet state: the message's own Frenet fields when they agree with its pose, else
/// derived from the pose, speed and acceleration.
fn ego_frenet(ego: &EgoState, road: &FrenetRoad) -> Option<FrenetState> {
    let given = FrenetState {
        s: AxisState::new(ego.s_m, ego.s_dot_mps, ego.s_ddot_mps2),
        d: AxisState::new(ego.d_m, ego.d_dot_mps, ego.d_ddot_mps2),
    };
    if !(ego.pose.is_finite() && ego.speed_mps.is_finite()) {
        return given.is_finite().then_some(given);
    }
    // A wrong hint (e.g. a message whose Frenet fields were never filled) can make the hinted
    // projection converge on another part of the road: keep whichever of the hinted and the
    // global projections is closer to the reference line.
    let global = road.to_frenet(ego.pose.position(), None)?;
    let hinted = ego.s_m.is_finite().then(|| road.to_frenet(ego.pose.position(), Some(ego.s_m))).flatten();
    let projected = match hinted {
        Some(hinted) if hinted.d_m.abs() <= global.d_m.abs() + 1e-6 => hinted,
        _ => global,
    };
    let frame = road.frame_at(projected.s_m);
    let factor = (frame.speed_scale * (1.0 + frame.curvature_1pm * projected.d_m)).max(0.1);
    if given.is_finite()
        && road.s_delta(projected.s_m, ego.s_m).abs() < 0.5
        && (projected.d_m - ego.d_m).abs() < 0.5
        && ((ego.s_dot_mps * factor).hypot(ego.d_dot_mps) - ego.speed_mps).abs() < 0.5_f64.max(0.05 * ego.speed_mps)
    {
        return Some(given);
    }
    let relative = angle_diff(ego.pose.heading_rad, frame.heading_rad);
    let (sin, cos) = relative.sin_cos();
    let accel = if ego.accel_mps2.is_finite() { ego.accel_mps2 } else { 0.0 };
    Some(FrenetState {
        s: AxisState::new(projected.s_m, ego.speed_mps * cos / factor, accel * cos / factor),
        d: AxisState::new(projected.d_m, -ego.speed_mps * sin, -accel * sin),
    })
}

/// A predicted trajectory prepared for reading at increasing stamps: unwrapped `s` per point and
/// heading per segment computed once; linear between points, the last segment's velocity after
/// the end, the object's own velocity when there is a single point, held before the first.
struct PreparedPoints {
    stamps: Vec<Stamp>,
    centers: Vec<Vec2>,
    s_m: Vec<f64>,
    d_m: Vec<f64>,
    /// Heading of the segment starting at each point (the last repeats the previous one).
    headings_rad: Vec<f64>,
    /// Velocity and s-rate used after the last point.
    end_velocity: Vec2,
    end_s_rate: f64,
    cursor: usize,
}

impl PreparedPoints {
    fn new(points: &[PredictedPoint], object: &TrackedObject, road: &FrenetRoad, s0: f64) -> Self {
        let n = points.len();
        let mut s_m = Vec::with_capacity(n);
        let mut unwrapped = s0 + road.s_delta(s0, points[0].s_m);
        for (i, p) in points.iter().enumerate() {
            if i > 0 {
                unwrapped += road.s_delta(points[i - 1].s_m, p.s_m);
            }
            s_m.push(unwrapped);
        }
        let centers: Vec<Vec2> = points.iter().map(|p| Vec2::new(p.x_m, p.y_m)).collect();
        let mut headings_rad = Vec::with_capacity(n);
        for i in 0..n {
            let heading = if i + 1 < n {
                let delta = centers[i + 1] - centers[i];
                if delta.length_squared() > 1e-6 {
                    delta.y.atan2(delta.x)
                } else {
                    road.frame_at(points[i].s_m).heading_rad
                }
            } else if i > 0 {
                headings_rad[i - 1]
            } else {
                let speed = object.vx_mps.hypot(object.vy_mps);
                if speed > 0.1 && speed.is_finite() {
                    object.vy_mps.atan2(object.vx_mps)
                } else {
                    road.frame_at(points[i].s_m).heading_rad
                }
            };
            headings_rad.push(heading);
        }
        let span = if n >= 2 { (points[n - 1].stamp - points[n - 2].stamp).as_secs_f64() } else { 0.0 };
        let (end_velocity, end_s_rate) = if span > 0.0 {
            ((centers[n - 1] - centers[n - 2]) / span, (s_m[n - 1] - s_m[n - 2]) / span)
        } else if object.vx_mps.is_finite() && object.vy_mps.is_finite() {
            let velocity = Vec2::new(object.vx_mps, object.vy_mps);
            (velocity, velocity.length())
        } else {
            (Vec2::ZERO, 0.0)
        };
        Self {
            stamps: points.iter().map(|p| p.stamp).collect(),
            centers,
            s_m,
            d_m: points.iter().map(|p| p.d_m).collect(),
            headings_rad,
            end_velocity,
            end_s_rate,
            cursor: 0,
        }
    }

    /// The sample at `t`; calls must come with non-decreasing `t`.
    fn sample(&mut self, t: Stamp) -> ObjectSample {
        let n = self.stamps.len();
        while self.cursor + 1 < n && self.stamps[self.cursor + 1] <= t {
            self.cursor += 1;
        }
        let i = self.cursor;
        if t <= self.stamps[i] {
            // At or before the first point (or exactly on a point): hold it.
            return ObjectSample {
                center: self.centers[i],
                heading_rad: self.headings_rad[i],
                s_m: self.s_m[i],
                d_m: self.d_m[i],
            };
        }
        if i + 1 < n {
            let span = (self.stamps[i + 1] - self.stamps[i]).as_secs_f64();
            let f = if span > 0.0 { ((t - self.stamps[i]).as_secs_f64() / span).clamp(0.0, 1.0) } else { 0.0 };
            return ObjectSample {
                center: self.centers[i] + (self.centers[i + 1] - self.centers[i]) * f,
                heading_rad: self.headings_rad[i],
                s_m: self.s_m[i] + f * (self.s_m[i + 1] - self.s_m[i]),
                d_m: self.d_m[i] + f * (self.d_m[i + 1] - self.d_m[i]),
            };
        }
        let beyond = (t - self.stamps[i]).as_secs_f64();
        ObjectSample {
            center: self.centers[i] + self.end_velocity * beyond,
            heading_rad: self.headings_rad[i],
            s_m: self.s_m[i] + self.end_s_rate * beyond,
            d_m: self.d_m[i],
        }
    }
}

/// An object with no usable prediction: constant velocity from the predictions' stamp.
fn sample_constant_velocity(
    object: &TrackedObject,
    stamp: Stamp,
    road: &FrenetRoad,
    s0: f64,
    t: Stamp,
) -> ObjectSample {
    let dt = (t - stamp).as_secs_f64();
    let velocity = Vec2::new(object.vx_mps, object.vy_mps);
    let speed = velocity.length();
    let heading = if speed > 0.1 { velocity.y.atan2(velocity.x) } else { road.frame_at(object.s_m).heading_rad };
    ObjectSample {
        center: Vec2::new(object.x_m, object.y_m) + velocity * dt,
        heading_rad: heading,
        s_m: s0 + road.s_delta(s0, object.s_m) + speed * dt,
        d_m: object.d_m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::frenet::Lanes;
    use common::messages::{BehaviorState, TurnSignal};
    use common::road_geometry::RoadGeometry;

    fn road() -> FrenetRoad {
        RoadGeometry::stadium(400.0, 150.0).build(Lanes::default()).unwrap()
    }

    #[test]
    fn straddle_time_is_the_time_the_body_is_across_a_line() {
        let lanes = Lanes::default();
        let change = |duration_s: f64| {
            let p = Polynomial::quintic(AxisState::new(6.0, 0.0, 0.0), AxisState::new(2.0, 0.0, 0.0), duration_s);
            straddle_s(&p.unwrap(), lanes, 2.0)
        };
        // The body is across the line while d is between 5 and 3 m: the middle quarter to three
        // quarters of the move, 28.1% of a quintic change's duration.
        assert!((change(3.0) - 0.281 * 3.0).abs() < 0.11, "{}", change(3.0));
        assert!((change(5.0) - 0.281 * 5.0).abs() < 0.11, "{}", change(5.0));
        let keep = Polynomial::quintic(AxisState::new(6.3, 0.0, 0.0), AxisState::new(6.0, 0.0, 0.0), 3.0).unwrap();
        assert_eq!(straddle_s(&keep, lanes, 2.0), 0.0);
    }

    fn decision(lane: usize, speed: f64) -> BehaviorDecision {
        BehaviorDecision {
            stamp: Stamp::ZERO,
            state: BehaviorState::KeepLane,
            target_lane: lane,
            target_speed_mps: speed,
            follow: None,
            horizon_s: 5.0,
            turn_signal: TurnSignal::Off,
            health: Health::Nominal,
        }
    }

    fn ego_at(road: &FrenetRoad, s: f64, d: f64, speed: f64) -> EgoState {
        let p = road.to_cartesian(s, d);
        EgoState {
            stamp: Stamp::ZERO,
            pose: common::geometry::Pose2::new(p.x, p.y, road.heading_at(s)),
            speed_mps: speed,
            s_m: s,
            s_dot_mps: speed,
            d_m: d,
            ..EgoState::default()
        }
    }

    #[test]
    fn free_road_plan_is_nominal_and_within_limits() {
        let road = road();
        let mut planner = FrenetPlanner::new(FrenetPlannerConfig::default()).unwrap();
        let ego = ego_at(&road, 50.0, 6.0, 15.0);
        let predictions = Predictions::default();
        let decision = decision(1, 20.0);
        let input =
            PlannerInput { now: Stamp::ZERO, ego: &ego, decision: &decision, predictions: &predictions, road: &road };
        let trajectory = planner.plan(&input);
        assert!(trajectory.health.is_nominal(), "{:?}", trajectory.health);
        assert_eq!(trajectory.points.len(), 251);
        let stats = planner.last_stats();
        assert!(stats.candidates >= 500, "{stats:?}");
        let measured = MeasuredLimits::of_trajectory(&trajectory);
        assert!(measured.max_speed_mps <= 22.352 && measured.max_accel_mps2 <= 10.0 && measured.max_jerk_mps3 <= 10.0);
        assert!((trajectory.points[0].x_m - ego.pose.x_m).abs() < 1e-6);
    }

    #[test]
    fn lane_table_matches_the_smoothed_mapping() {
        let road = road();
        let mut table = LaneTable::default();
        table.build(&road, 380.0, 700.0);
        let mut worst: f64 = 0.0;
        for i in 0..3000 {
            let s = 380.0 + 0.1 * i as f64;
            for d in [-2.0, 2.0, 6.0, 10.0] {
                worst = worst.max(table.point(&road, s, d).distance(lane_point(&road, s, d)));
            }
        }
        assert!(worst < 1e-6, "{worst}");
    }

    #[test]
    fn unusable_predictions_fall_back_or_degrade() {
        use common::messages::{Maneuver, ObjectPrediction, PredictedTrajectory, TrackedObject};
        let road = road();
        let mut planner = FrenetPlanner::new(FrenetPlannerConfig::default()).unwrap();
        let ego = ego_at(&road, 50.0, 6.0, 15.0);
        let ahead = road.to_cartesian(90.0, 6.0);
        let stopped = TrackedObject {
            id: 3,
            x_m: ahead.x,
            y_m: ahead.y,
            vx_mps: 0.0,
            vy_mps: 0.0,
            s_m: 90.0,
            d_m: 6.0,
            length_m: f64::NAN,
            width_m: 2.0,
        };
        let nan_point = common::messages::PredictedPoint {
            stamp: Stamp::ZERO,
            x_m: f64::NAN,
            y_m: 0.0,
            s_m: 0.0,
            d_m: 0.0,
            speed_mps: 0.0,
            sigma_m: 0.0,
        };
        let predictions = Predictions {
            stamp: Stamp::ZERO,
            objects: vec![
                // No hypotheses: constant velocity from the object (here: standing in the ego's lane).
                ObjectPrediction { object: stopped, trajectories: vec![] },
                // A NaN hypothesis and a NaN object: ignored, and the plan says so.
                ObjectPrediction {
                    object: TrackedObject { id: 4, x_m: f64::NAN, ..stopped },
                    trajectories: vec![PredictedTrajectory {
                        maneuver: Maneuver::KeepLane,
                        probability: 1.0,
                        points: vec![nan_point],
                    }],
                },
            ],
            health: Health::Nominal,
        };
        let decision = decision(1, 20.0);
        let input =
            PlannerInput { now: Stamp::ZERO, ego: &ego, decision: &decision, predictions: &predictions, road: &road };
        let trajectory = planner.plan(&input);
        let Health::Degraded { reason } = &trajectory.health else { panic!("NaN predictions must be reported") };
        assert!(reason.contains("not finite"), "{reason}");
        assert!(planner.last_stats().feasible, "{:?}", planner.last_stats());
        // The standing car 40 m ahead is respected: the plan stops short of it or leaves the lane.
        for point in &trajectory.points {
            let frenet = road.to_frenet(Vec2::new(point.x_m, point.y_m), Some(60.0)).unwrap();
            assert!(frenet.s_m < 90.0 - 4.8 || (frenet.d_m - 6.0).abs() > 2.0, "{frenet:?}");
        }
    }

    #[test]
    fn bad_inputs_degrade_without_nan() {
        let road = road();
        let mut planner = FrenetPlanner::new(FrenetPlannerConfig::default()).unwrap();
        let predictions = Predictions::default();
        let mut nan_ego = ego_at(&road, 50.0, 6.0, 15.0);
        nan_ego.pose.x_m = f64::NAN;
        nan_ego.s_m = f64::NAN;
        for (ego, decision) in [
            (nan_ego, decision(1, 20.0)),
            (ego_at(&road, 50.0, 6.0, 15.0), decision(7, 20.0)),
            (ego_at(&road, 50.0, 6.0, 15.0), decision(1, f64::NAN)),
        ] {
            planner.reset();
            let input = PlannerInput {
                now: Stamp::ZERO,
                ego: &ego,
                decision: &decision,
                predictions: &predictions,
                road: &road,
            };
            let trajectory = planner.plan(&input);
            assert!(!trajectory.health.is_nominal());
            assert_eq!(trajectory.points.len(), 251);
            assert!(trajectory.points.iter().all(|p| p.x_m.is_finite() && p.speed_mps.is_finite()));
        }
        let bad = FrenetPlannerConfig { dt_s: 0.0, ..FrenetPlannerConfig::default() };
        assert_eq!(FrenetPlanner::new(bad).unwrap_err().field, "dt_s");
        let parsed: Result<FrenetPlannerConfig, _> = serde_json::from_str(r#"{"speed_limit": 3}"#);
        assert!(parsed.unwrap_err().to_string().contains("unknown field `speed_limit`"));
        // Partial configs take the defaults for the rest.
        let partial: FrenetPlannerConfig =
            serde_json::from_str(r#"{"speed_limit_mps": 20.0, "weights": {"lane": 50.0}}"#).unwrap();
        assert_eq!(partial.speed_limit_mps, 20.0);
        assert_eq!(partial.weights.lane, 50.0);
        assert_eq!(partial.weights.jerk, CostWeights::default().jerk);
        assert!(FrenetPlanner::new(partial).is_ok());
        let empty_lattice = FrenetPlannerConfig { lateral_horizons_s: vec![], ..FrenetPlannerConfig::default() };
        assert_eq!(
            FrenetPlanner::new(empty_lattice).unwrap_err().to_string(),
            "frenet planner config: `lateral_horizons_s` must not be empty"
        );
    }
}
