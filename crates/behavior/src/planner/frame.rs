//! One step's checked input and its frame: the input made safe to plan on (every repair reported
//! as a problem), the time grid of the rough trajectories, and the [`Frame`] the candidates share.
//!
//! An empty road (no lanes, or a bad lane width) or a non-finite ego state cannot be planned on and
//! gives [`Unusable`] (the planner then falls back on keeping its lane and slowing down). The ego
//! state is advanced from its own stamp to the decision's at constant speed; an ego off the
//! carriageway uses the nearest lane, a goal lane off the road the nearest lane, and a bad speed
//! limit holds the current speed.

use super::Goal;
use super::road::{MAX_LANES, goal_remaining_m};
use super::states::{ChangeStatus, Side};
use crate::config::{PlannerConfig, Situation};
use common::frenet::Lanes;
use common::messages::{EgoState, Health};
use common::time::Stamp;

use super::BehaviorInput;

/// Why a step's input cannot be planned on, and the lane of the fallback decision.
pub(super) struct Unusable {
    pub(super) lane: usize,
    pub(super) reason: String,
}

/// The input after its checks and repairs.
pub(super) struct CheckedInput {
    pub(super) stamp: Stamp,
    pub(super) lanes: Lanes,
    pub(super) loop_length_m: Option<f64>,
    /// Advanced to the decision time, speed >= 0, acceleration finite.
    pub(super) ego: EgoState,
    pub(super) ego_lane: usize,
    pub(super) speed_limit_mps: f64,
    pub(super) goal: Option<Goal>,
    pub(super) prediction_age_s: f64,
    /// The predictions are older (or newer) than `max_prediction_age_s`.
    pub(super) stale: bool,
}

/// How far past a lane line the ego's centre must be before it counts as in the next lane,
/// metres: the lane the planner holds (`held_lane`) is kept within this margin of its lines.
/// Without it the estimate's noise (centimetres, p99 about 0.1 m) flipped the ego's lane at every
/// decision while a lane change crossed the line, and with it the lane keep lane aims at, the side
/// a prepare state looks at and whether the change was complete: highway-dense seed 626 turned a
/// finished change back from the line and straddled it for 3.8 s.
pub(super) const LANE_HYSTERESIS_M: f64 = 0.5;

/// Checks and repairs the input; `last_lane` is the fallback lane for a non-finite ego state and
/// `held_lane` the lane the ego was in at the last decision (see [`LANE_HYSTERESIS_M`]).
pub(super) fn check_input(
    config: &PlannerConfig,
    input: &BehaviorInput<'_>,
    last_lane: usize,
    held_lane: Option<usize>,
    problems: &mut Vec<String>,
) -> Result<CheckedInput, Unusable> {
    let lanes = usable_lanes(input.lanes, problems)?;
    let ego_ok = [input.ego.s_m, input.ego.d_m, input.ego.speed_mps].iter().all(|v| v.is_finite());
    if !ego_ok {
        let reason = "ego state is not finite: keeping lane and slowing down".to_owned();
        return Err(Unusable { lane: last_lane.min(lanes.count - 1), reason });
    }
    let stamp = input.stamp;
    let loop_length_m = usable_loop_length(input.closed_road_length_m, problems);
    let ego = advanced_ego(config, input, loop_length_m, problems);
    let ego_lane = ego_lane_of(lanes, ego.d_m, held_lane, problems);
    let speed_limit_mps = usable_speed_limit(config, input.speed_limit_mps, &ego, problems);
    let goal = usable_goal(input.goal, lanes, problems);
    let prediction_age_s = stamp.since(input.predictions.stamp).as_secs_f64();
    let stale = prediction_age_s.abs() > config.max_prediction_age_s;
    if let Health::Degraded { reason } = &input.predictions.health {
        problems.push(format!("prediction degraded: {reason}"));
    }
    Ok(CheckedInput { stamp, lanes, loop_length_m, ego, ego_lane, speed_limit_mps, goal, prediction_age_s, stale })
}

/// The lanes, at most [`MAX_LANES`] of them; none, or a bad width, is unusable.
fn usable_lanes(lanes: Lanes, problems: &mut Vec<String>) -> Result<Lanes, Unusable> {
    let lanes_ok = lanes.count > 0 && lanes.width_m.is_finite() && lanes.width_m > 0.0;
    if !lanes_ok {
        let reason =
            format!("road has no usable lanes ({} x {} m): keeping lane and slowing down", lanes.count, lanes.width_m);
        return Err(Unusable { lane: 0, reason });
    }
    let mut lanes = lanes;
    if lanes.count > MAX_LANES {
        problems.push(format!("{} lanes; only the first {MAX_LANES} are used", lanes.count));
        lanes.count = MAX_LANES;
    }
    Ok(lanes)
}

fn usable_loop_length(closed_road_length_m: Option<f64>, problems: &mut Vec<String>) -> Option<f64> {
    match closed_road_length_m {
        Some(length) if length.is_finite() && length > 0.0 => Some(length),
        Some(length) => {
            problems.push(format!("closed road length {length} m is unusable; treating the road as open"));
            None
        }
        None => None,
    }
}

/// The ego with speed >= 0 and a finite acceleration, advanced to the decision time at constant
/// speed (when its stamp is not too far from it) and wrapped onto a closed road.
fn advanced_ego(
    config: &PlannerConfig,
    input: &BehaviorInput<'_>,
    loop_length_m: Option<f64>,
    problems: &mut Vec<String>,
) -> EgoState {
    let mut ego = input.ego;
    ego.speed_mps = ego.speed_mps.max(0.0);
    if !ego.accel_mps2.is_finite() {
        ego.accel_mps2 = 0.0;
    }
    let ego_age_s = input.stamp.since(ego.stamp).as_secs_f64();
    if ego_age_s > 0.0 && ego_age_s <= config.max_prediction_age_s {
        ego.s_m += ego.speed_mps * ego_age_s;
    } else if ego_age_s.abs() > config.max_prediction_age_s {
        problems.push(format!("ego state is {ego_age_s:.3} s from the decision time"));
    }
    if let Some(length) = loop_length_m {
        ego.s_m = ego.s_m.rem_euclid(length);
    }
    ego
}

/// The lane of the ego's centre, the held lane while the centre is within [`LANE_HYSTERESIS_M`]
/// of it.
fn ego_lane_of(lanes: Lanes, ego_d_m: f64, held_lane: Option<usize>, problems: &mut Vec<String>) -> usize {
    if let Some(held) = held_lane.filter(|lane| *lane < lanes.count) {
        let (left_line_m, right_line_m) = (lanes.width_m * held as f64, lanes.width_m * (held + 1) as f64);
        if (left_line_m - LANE_HYSTERESIS_M..=right_line_m + LANE_HYSTERESIS_M).contains(&ego_d_m) {
            return held;
        }
    }
    match lanes.lane_of(ego_d_m) {
        Some(lane) => lane,
        None => {
            problems.push(format!("ego d = {ego_d_m:.2} m is off the carriageway; using the nearest lane"));
            if ego_d_m < 0.0 { 0 } else { lanes.count - 1 }
        }
    }
}

fn usable_speed_limit(config: &PlannerConfig, limit_mps: f64, ego: &EgoState, problems: &mut Vec<String>) -> f64 {
    if limit_mps.is_finite() && limit_mps >= 0.0 {
        limit_mps
    } else {
        problems.push(format!("speed limit {limit_mps} is unusable; holding the current speed"));
        ego.speed_mps.min(config.desired_speed_mps)
    }
}

fn usable_goal(goal: Option<Goal>, lanes: Lanes, problems: &mut Vec<String>) -> Option<Goal> {
    goal.and_then(|goal| {
        if !goal.s_m.is_finite() {
            problems.push("goal s is not finite; goal ignored".to_owned());
            None
        } else if goal.lane >= lanes.count {
            problems.push(format!("goal lane {} is off the road; using lane {}", goal.lane, lanes.count - 1));
            Some(Goal { lane: lanes.count - 1, s_m: goal.s_m })
        } else {
            Some(goal)
        }
    })
}

/// The time grid of the rough trajectories: `steps` constant-acceleration steps of `per_step`
/// samples `dt_s` apart.
#[derive(Debug, Clone, Copy)]
pub(super) struct Grid {
    pub(super) steps: usize,
    pub(super) per_step: usize,
    pub(super) dt_s: f64,
}

impl Grid {
    pub(super) fn new(config: &PlannerConfig) -> Self {
        let steps = ((config.horizon_s / config.step_s).round() as usize).max(1);
        let per_step = ((config.step_s / config.check_dt_s).round() as usize).max(1);
        let dt_s = config.step_s / per_step as f64;
        Self { steps, per_step, dt_s }
    }

    /// Samples per trajectory, the start included.
    pub(super) fn samples(&self) -> usize {
        self.steps * self.per_step + 1
    }
}

/// The weight set for the step: degraded input takes precedence over a goal within
/// `approach_goal_distance_m`.
pub(super) fn situation(config: &PlannerConfig, checked: &CheckedInput, problems: &[String]) -> Situation {
    if checked.stale || !problems.is_empty() {
        Situation::DegradedInput
    } else if checked.goal.is_some_and(|goal| {
        let remaining = goal_remaining_m(checked.ego.s_m, goal.s_m, checked.loop_length_m);
        remaining >= 0.0 && remaining <= config.approach_goal_distance_m
    }) {
        Situation::ApproachingGoal
    } else {
        Situation::Cruise
    }
}

/// Everything fixed for one step, shared by the candidates.
pub(super) struct Frame<'a> {
    pub(super) config: &'a PlannerConfig,
    pub(super) lanes: Lanes,
    pub(super) loop_length_m: Option<f64>,
    pub(super) speed_limit_mps: f64,
    pub(super) reference_speed_mps: f64,
    pub(super) ego: EgoState,
    pub(super) ego_lane: usize,
    pub(super) standstill_gap_m: f64,
    pub(super) steps: usize,
    pub(super) per_step: usize,
    pub(super) dt_s: f64,
    pub(super) goal: Option<Goal>,
    pub(super) since_last_change: Option<(Side, f64)>,
    /// A lane change is under way and not complete: keeping the lane would turn back.
    pub(super) abandoning_change: bool,
    /// ... and the ego's body reaches over the line into the target lane, or will within
    /// [`super::states::NO_RETURN_LOOKAHEAD_S`] at its lateral speed: turning back from there is
    /// no safer than going on (and leaves the car straddling the line for longer), so only a
    /// safety problem stops the change.
    pub(super) past_no_return: bool,
}

impl<'a> Frame<'a> {
    /// The frame; the standstill gap grows with the predictions' age (up to the maximum age).
    pub(super) fn new(
        config: &'a PlannerConfig,
        checked: &CheckedInput,
        grid: Grid,
        since_last_change: Option<(Side, f64)>,
        change: &ChangeStatus,
    ) -> Self {
        let standstill_gap_m = config.standstill_gap_m
            + config.stale_gap_growth_mps * checked.prediction_age_s.abs().min(config.max_prediction_age_s);
        Self {
            config,
            lanes: checked.lanes,
            loop_length_m: checked.loop_length_m,
            speed_limit_mps: checked.speed_limit_mps,
            reference_speed_mps: checked.speed_limit_mps.min(config.desired_speed_mps),
            ego: checked.ego,
            ego_lane: checked.ego_lane,
            standstill_gap_m,
            steps: grid.steps,
            per_step: grid.per_step,
            dt_s: grid.dt_s,
            goal: checked.goal,
            since_last_change,
            abandoning_change: change.abandoning,
            past_no_return: change.past_no_return,
        }
    }
}
