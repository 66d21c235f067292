//! The behavior planner: the lane-change state machine and its transition function.
//!
//! Each [`BehaviorPlanner::step`] follows the lesson's structure: the legal successors of the
//! current state ([`successor_states`]) -> one rough trajectory per successor -> the weighted sum
//! of the cost functions in [`crate::cost`] -> the cheapest. The per-candidate breakdown of the
//! last step is kept in [`Explanation`] for the pipeline's recording.
//!
//! A rough trajectory is kinematic: constant acceleration over each `step_s` up to `horizon_s`,
//! sampled every `check_dt_s`. Its speed follows the lesson's leader logic: as fast as the
//! reference speed (the lower of the limit and `desired_speed_mps`) allows while the gap to the
//! leader of every lane it occupies ends the step at the desired gap (standstill + headway *
//! speed) and can still be braked to the leader's speed; it does not brake into a closing
//! follower harder than the leader makes necessary. Keep lane drives in the ego's lane; a prepare
//! state stays in it too but lines up with the nearest reachable acceptable gap of the target
//! lane (matching that gap's speed, the lesson's "match the speed of the gap"); a lane change
//! occupies both lanes for the whole move (`lane_change_duration_s` per lane width), then the
//! target lane.
//!
//! Hysteresis: a lane change back against the last completed one pays the decaying `reversal`
//! cost, and turning back from a lane change under way pays it in full (commitment). A prepare
//! state is abandoned when it is no longer the cheapest (typically because its gap closed) or
//! after `max_prepare_s`; [`Explanation::abort`] records why.
//!
//! Predictions are advanced from their stamp to the input's stamp (interpolating the predicted
//! points by their stamps, constant speed beyond them); the ego state is advanced from its own
//! stamp the same way. Predictions older (or newer) than `max_prediction_age_s` are not trusted:
//! the planner then keeps its lane and slows down, with degraded health; younger ones widen the
//! standstill gap by `stale_gap_growth_mps` per second of age.
//!
//! Documented safe decisions (never a panic): an empty road (no lanes, or a bad lane width) or a
//! non-finite ego state gives keep lane, lane 0 (or the last target), slowing down at
//! `max_decel_mps2 / 2` for one step (to 0 when the speed is unknown), with degraded health.
//! Objects whose s or d is not finite are ignored; other non-finite fields are replaced
//! conservatively (speed 0, default size); both degrade health and switch to the
//! `degraded_input` weights. An ego off the carriageway uses the nearest lane; a goal lane off the
//! road uses the nearest lane; a bad speed limit holds the current speed.

use crate::config::{ConfigError, PlannerConfig, Situation, Weights};
use crate::cost::{self, CostTerms};
use common::frenet::Lanes;
use common::messages::{
    BehaviorDecision, BehaviorState, EgoState, FollowTarget, Health, ObjectPrediction, PredictedTrajectory,
    Predictions, TurnSignal,
};
use common::time::Stamp;
use serde::{Deserialize, Serialize};

/// The most lanes the planner handles (lanes are a bit mask); wider roads use the first 64.
pub const MAX_LANES: usize = 64;

/// Where the ego wants to be: a lane at a road coordinate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Goal {
    /// The goal lane (0 = leftmost).
    pub lane: usize,
    /// The goal's road coordinate, metres.
    pub s_m: f64,
}

/// One step's input.
#[derive(Debug, Clone, Copy)]
pub struct BehaviorInput<'a> {
    /// The time of the decision; predictions and the ego state are advanced to it.
    pub stamp: Stamp,
    /// The ego state (Frenet s, d and speed are used).
    pub ego: EgoState,
    /// The latest predictions, possibly stale.
    pub predictions: &'a Predictions,
    /// The lane layout.
    pub lanes: Lanes,
    /// `Some(length)` on a closed road (s wraps at `length`), `None` on an open road.
    pub closed_road_length_m: Option<f64>,
    /// The speed limit, m/s.
    pub speed_limit_mps: f64,
    /// Where to go, if anywhere.
    pub goal: Option<Goal>,
}

/// Why a prepared or started lane change was given up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Abort {
    /// The state that was abandoned.
    pub from: BehaviorState,
    /// The lane it aimed at.
    pub target_lane: usize,
    /// Human-readable reason, e.g. "gap in lane 1 closed: rear gap 1.2 m, wanted 9.0 m (object 4)".
    pub reason: String,
}

/// The cost breakdown of one successor state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidateCost {
    /// The successor state.
    pub state: BehaviorState,
    /// The lane the maneuver aims at.
    pub intended_lane: usize,
    /// The lane the rough trajectory ends in.
    pub final_lane: usize,
    /// Speed at the end of the first step, m/s.
    pub target_speed_mps: f64,
    /// Every cost, unweighted, in [0, 1].
    pub terms: CostTerms,
    /// The weighted sum.
    pub total: f64,
    /// The smallest bumper gap in the aimed-at lane while moving there, metres (lane changes only).
    pub target_gap_m: Option<f64>,
    /// The object at that smallest gap.
    pub target_gap_object: Option<u32>,
}

/// What the last step considered and why it chose what it chose.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Explanation {
    /// The decision's stamp.
    pub stamp: Stamp,
    /// The state before the step.
    pub previous_state: BehaviorState,
    /// The weight set used.
    pub situation: Situation,
    /// One entry per successor evaluated, in successor order.
    pub candidates: Vec<CandidateCost>,
    /// Index of the chosen candidate (`None` for a fallback decision without candidates).
    pub chosen: Option<usize>,
    /// Set when a prepare or lane-change state was abandoned in this step.
    pub abort: Option<Abort>,
}

/// Lateral direction of a lane change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
enum Side {
    Left,
    Right,
}

fn side_of(state: BehaviorState) -> Option<Side> {
    match state {
        BehaviorState::KeepLane => None,
        BehaviorState::PrepareLaneChangeLeft | BehaviorState::LaneChangeLeft => Some(Side::Left),
        BehaviorState::PrepareLaneChangeRight | BehaviorState::LaneChangeRight => Some(Side::Right),
    }
}

fn neighbour(lanes: Lanes, lane: usize, side: Side) -> Option<usize> {
    match side {
        Side::Left => lanes.left_of(lane),
        Side::Right => lanes.right_of(lane),
    }
}

/// The legal successors of `state` for an ego in `lane` (the lesson's table, without any state
/// that would leave the road): keep lane -> keep lane, prepare left, prepare right; prepare left
/// -> keep lane, prepare left, lane change left; lane change left -> keep lane, lane change left
/// (the latter only while the change is not complete); symmetric on the right.
#[must_use]
pub fn successor_states(state: BehaviorState, lane: usize, lanes: Lanes, change_complete: bool) -> Vec<BehaviorState> {
    use BehaviorState::*;
    let mut states = vec![KeepLane];
    let has = |side| lane < lanes.count && neighbour(lanes, lane, side).is_some();
    match state {
        KeepLane => {
            if has(Side::Left) {
                states.push(PrepareLaneChangeLeft);
            }
            if has(Side::Right) {
                states.push(PrepareLaneChangeRight);
            }
        }
        PrepareLaneChangeLeft if has(Side::Left) => states.extend([PrepareLaneChangeLeft, LaneChangeLeft]),
        PrepareLaneChangeRight if has(Side::Right) => states.extend([PrepareLaneChangeRight, LaneChangeRight]),
        LaneChangeLeft if !change_complete => states.push(LaneChangeLeft),
        LaneChangeRight if !change_complete => states.push(LaneChangeRight),
        _ => {}
    }
    states
}

/// True when `next` may follow `previous` in the state machine (ignoring the road's edges).
#[must_use]
pub fn is_legal_transition(previous: BehaviorState, next: BehaviorState) -> bool {
    use BehaviorState::*;
    matches!(
        (previous, next),
        (_, KeepLane)
            | (KeepLane, PrepareLaneChangeLeft | PrepareLaneChangeRight)
            | (PrepareLaneChangeLeft, PrepareLaneChangeLeft | LaneChangeLeft)
            | (PrepareLaneChangeRight, PrepareLaneChangeRight | LaneChangeRight)
            | (LaneChangeLeft, LaneChangeLeft)
            | (LaneChangeRight, LaneChangeRight)
    )
}

/// Signed distance along the road from `from` to `to` (shortest way round on a loop).
fn s_delta(from_m: f64, to_m: f64, loop_length_m: Option<f64>) -> f64 {
    let delta = to_m - from_m;
    match loop_length_m {
        Some(length) => {
            let wrapped = delta.rem_euclid(length);
            if wrapped > 0.5 * length { wrapped - length } else { wrapped }
        }
        None => delta,
    }
}

fn lane_mask(lane: usize) -> u64 {
    if lane < MAX_LANES { 1u64 << lane } else { 0 }
}

/// Lanes overlapped by the lateral extent `[d - half_width, d + half_width]`.
fn footprint_mask(d_m: f64, half_width_m: f64, lanes: Lanes) -> u64 {
    let count = lanes.count.min(MAX_LANES);
    if count == 0 || !d_m.is_finite() {
        return 0;
    }
    let shrink = 1e-6;
    let low = ((d_m - half_width_m + shrink) / lanes.width_m).floor();
    let high = ((d_m + half_width_m - shrink) / lanes.width_m).floor();
    let low = low.max(0.0);
    let high = high.min(count as f64 - 1.0);
    if !(low <= high) {
        return 0;
    }
    let mut mask = 0;
    for lane in (low as usize)..=(high as usize) {
        mask |= lane_mask(lane);
    }
    mask
}

/// One predicted object on the planner's time grid.
#[derive(Debug, Clone, Copy)]
struct TrackInfo {
    id: u32,
    half_length_m: f64,
}

#[derive(Debug, Clone, Copy, Default)]
struct TrackSample {
    s_m: f64,
    speed_mps: f64,
    lanes: u64,
}

#[derive(Debug, Clone, Copy, Default)]
struct EgoSample {
    s_m: f64,
    speed_mps: f64,
    lanes: u64,
}

/// Predicted objects sampled at the grid times `k * dt`, `k = 0..=n`.
#[derive(Debug, Default)]
struct Scene {
    tracks: Vec<TrackInfo>,
    samples: Vec<TrackSample>,
    per_track: usize,
}

impl Scene {
    fn sample(&self, track: usize, k: usize) -> &TrackSample {
        &self.samples[track * self.per_track + k]
    }
}

/// Everything fixed for one step, shared by the candidates.
struct Frame<'a> {
    config: &'a PlannerConfig,
    lanes: Lanes,
    loop_length_m: Option<f64>,
    speed_limit_mps: f64,
    reference_speed_mps: f64,
    ego: EgoState,
    ego_lane: usize,
    standstill_gap_m: f64,
    steps: usize,
    per_step: usize,
    dt_s: f64,
    goal: Option<Goal>,
    since_last_change: Option<(Side, f64)>,
    /// A lane change is under way and not complete: keeping the lane would turn back.
    abandoning_change: bool,
    /// ... and the ego's body reaches over the line into the target lane, or will within
    /// [`NO_RETURN_LOOKAHEAD_S`] at its lateral speed: turning back from there is no safer than
    /// going on (and leaves the car straddling the line for longer), so only a safety problem
    /// stops the change.
    past_no_return: bool,
}

/// A rough trajectory for one successor.
#[derive(Debug, Default)]
struct Rough {
    samples: Vec<EgoSample>,
    accels: Vec<f64>,
    brake_excess_mps2: f64,
    follow: Option<FollowTarget>,
    /// The speed the first step aims at before the acceleration bound, m/s.
    first_target_mps: f64,
}

/// How far ahead a lane change's point of no return is judged, seconds (one behavior period at
/// 2 Hz: the next decision comes too late to turn back before the body crosses the line).
const NO_RETURN_LOOKAHEAD_S: f64 = 0.5;

/// The behavior planner (see the module documentation).
#[derive(Debug)]
pub struct BehaviorPlanner {
    config: PlannerConfig,
    state: BehaviorState,
    change_target: Option<usize>,
    prepare_since: Option<Stamp>,
    last_change: Option<(Side, Stamp)>,
    scene: Scene,
    rough: Rough,
    explanation: Explanation,
}

impl BehaviorPlanner {
    /// A planner from a validated configuration; a bad configuration is an error.
    pub fn try_new(config: PlannerConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            state: BehaviorState::KeepLane,
            change_target: None,
            prepare_since: None,
            last_change: None,
            scene: Scene::default(),
            rough: Rough::default(),
            explanation: Explanation::default(),
        })
    }

    /// A planner; panics on an invalid configuration (use [`Self::try_new`] for loaded ones).
    #[must_use]
    pub fn new(config: PlannerConfig) -> Self {
        match Self::try_new(config) {
            Ok(planner) => planner,
            Err(error) => panic!("invalid behavior configuration: {error}"),
        }
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// The current state of the machine.
    #[must_use]
    pub fn state(&self) -> BehaviorState {
        self.state
    }

    /// The cost breakdown of the last step.
    #[must_use]
    pub fn explanation(&self) -> &Explanation {
        &self.explanation
    }

    fn fallback(&mut self, stamp: Stamp, lane: usize, speed_mps: f64, reason: String) -> BehaviorDecision {
        let target_speed_mps = if speed_mps.is_finite() {
            (speed_mps - 0.5 * self.config.max_decel_mps2 * self.config.step_s).max(0.0)
        } else {
            0.0
        };
        self.explanation.stamp = stamp;
        self.explanation.previous_state = self.state;
        self.explanation.situation = Situation::DegradedInput;
        self.explanation.candidates.clear();
        self.explanation.chosen = None;
        self.explanation.abort = None;
        if self.state != BehaviorState::KeepLane {
            self.explanation.abort = Some(Abort {
                from: self.state,
                target_lane: self.change_target.unwrap_or(lane),
                reason: format!("unsafe input: {reason}"),
            });
        }
        self.state = BehaviorState::KeepLane;
        self.change_target = None;
        self.prepare_since = None;
        BehaviorDecision {
            stamp,
            state: BehaviorState::KeepLane,
            target_lane: lane,
            target_speed_mps,
            follow: None,
            horizon_s: self.config.horizon_s,
            turn_signal: TurnSignal::Off,
            health: Health::degraded(reason),
        }
    }

    /// One decision. Never panics; every number in the output is finite.
    pub fn step(&mut self, input: &BehaviorInput<'_>) -> BehaviorDecision {
        let config = &self.config;
        let mut problems: Vec<String> = Vec::new();
        let stamp = input.stamp;
        let lanes_ok = input.lanes.count > 0 && input.lanes.width_m.is_finite() && input.lanes.width_m > 0.0;
        let ego_ok = [input.ego.s_m, input.ego.d_m, input.ego.speed_mps].iter().all(|v| v.is_finite());
        let last_lane = self.change_target.unwrap_or(0);
        if !lanes_ok {
            let reason = format!(
                "road has no usable lanes ({} x {} m): keeping lane and slowing down",
                input.lanes.count, input.lanes.width_m
            );
            return self.fallback(stamp, 0, input.ego.speed_mps, reason);
        }
        let mut lanes = input.lanes;
        if lanes.count > MAX_LANES {
            problems.push(format!("{} lanes; only the first {MAX_LANES} are used", lanes.count));
            lanes.count = MAX_LANES;
        }
        if !ego_ok {
            let lane = last_lane.min(lanes.count - 1);
            return self.fallback(
                stamp,
                lane,
                input.ego.speed_mps,
                "ego state is not finite: keeping lane and slowing down".to_owned(),
            );
        }
        let loop_length_m = match input.closed_road_length_m {
            Some(length) if length.is_finite() && length > 0.0 => Some(length),
            Some(length) => {
                problems.push(format!("closed road length {length} m is unusable; treating the road as open"));
                None
            }
            None => None,
        };
        let mut ego = input.ego;
        ego.speed_mps = ego.speed_mps.max(0.0);
        if !ego.accel_mps2.is_finite() {
            ego.accel_mps2 = 0.0;
        }
        // Advance the ego to the decision time at constant speed.
        let ego_age_s = stamp.since(ego.stamp).as_secs_f64();
        if ego_age_s > 0.0 && ego_age_s <= config.max_prediction_age_s {
            ego.s_m += ego.speed_mps * ego_age_s;
        } else if ego_age_s.abs() > config.max_prediction_age_s {
            problems.push(format!("ego state is {ego_age_s:.3} s from the decision time"));
        }
        if let Some(length) = loop_length_m {
            ego.s_m = ego.s_m.rem_euclid(length);
        }
        let ego_lane = match lanes.lane_of(ego.d_m) {
            Some(lane) => lane,
            None => {
                problems.push(format!("ego d = {:.2} m is off the carriageway; using the nearest lane", ego.d_m));
                if ego.d_m < 0.0 { 0 } else { lanes.count - 1 }
            }
        };
        let speed_limit_mps = if input.speed_limit_mps.is_finite() && input.speed_limit_mps >= 0.0 {
            input.speed_limit_mps
        } else {
            problems.push(format!("speed limit {} is unusable; holding the current speed", input.speed_limit_mps));
            ego.speed_mps.min(config.desired_speed_mps)
        };
        let goal = input.goal.and_then(|goal| {
            if !goal.s_m.is_finite() {
                problems.push("goal s is not finite; goal ignored".to_owned());
                None
            } else if goal.lane >= lanes.count {
                problems.push(format!("goal lane {} is off the road; using lane {}", goal.lane, lanes.count - 1));
                Some(Goal { lane: lanes.count - 1, s_m: goal.s_m })
            } else {
                Some(goal)
            }
        });
        let prediction_age_s = stamp.since(input.predictions.stamp).as_secs_f64();
        let stale = prediction_age_s.abs() > config.max_prediction_age_s;
        if let Health::Degraded { reason } = &input.predictions.health {
            problems.push(format!("prediction degraded: {reason}"));
        }

        let steps = ((config.horizon_s / config.step_s).round() as usize).max(1);
        let per_step = ((config.step_s / config.check_dt_s).round() as usize).max(1);
        let dt_s = config.step_s / per_step as f64;
        let samples = steps * per_step + 1;
        build_scene(
            &mut self.scene,
            input.predictions,
            prediction_age_s,
            samples,
            dt_s,
            lanes,
            loop_length_m,
            config,
            &mut problems,
        );

        let standstill_gap_m = config.standstill_gap_m
            + config.stale_gap_growth_mps * prediction_age_s.abs().min(config.max_prediction_age_s);
        let mut frame = Frame {
            config,
            lanes,
            loop_length_m,
            speed_limit_mps,
            reference_speed_mps: speed_limit_mps.min(config.desired_speed_mps),
            ego,
            ego_lane,
            standstill_gap_m,
            steps,
            per_step,
            dt_s,
            goal,
            since_last_change: self.last_change.map(|(side, at)| (side, stamp.since(at).as_secs_f64())),
            abandoning_change: false,
            past_no_return: false,
        };

        // Where a lane change in progress is going, and whether it is done.
        let previous = self.state;
        let change_target = match previous {
            BehaviorState::KeepLane => None,
            BehaviorState::PrepareLaneChangeLeft | BehaviorState::PrepareLaneChangeRight => {
                side_of(previous).and_then(|side| neighbour(lanes, ego_lane, side))
            }
            BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight => {
                self.change_target.filter(|lane| *lane < lanes.count)
            }
        };
        let change_complete = matches!(previous, BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight)
            && change_target.is_none_or(|target| target == ego_lane);
        if change_complete && let (Some(side), Some(_)) = (side_of(previous), change_target) {
            self.last_change = Some((side, stamp));
        }
        frame.abandoning_change =
            matches!(previous, BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight) && !change_complete;
        frame.past_no_return = frame.abandoning_change
            && change_target.is_some_and(|target| {
                let line_d = lanes.width_m * (ego_lane.max(target)) as f64;
                let body_to_line_m = (ego.d_m - line_d).abs() - 0.5 * config.ego_width_m;
                let toward_line_mps = if target > ego_lane { ego.d_dot_mps } else { -ego.d_dot_mps };
                let toward_line_mps = if toward_line_mps.is_finite() { toward_line_mps.max(0.0) } else { 0.0 };
                body_to_line_m <= toward_line_mps * NO_RETURN_LOOKAHEAD_S
            });
        let frame = frame;
        let mut successors = successor_states(previous, ego_lane, lanes, change_complete);
        let mut forced_abort: Option<String> = None;
        if stale {
            forced_abort = Some(format!(
                "prediction is {prediction_age_s:.3} s old (max {} s): keeping lane and slowing down",
                config.max_prediction_age_s
            ));
        } else if let Some(since) = self.prepare_since
            && matches!(previous, BehaviorState::PrepareLaneChangeLeft | BehaviorState::PrepareLaneChangeRight)
            && stamp.since(since).as_secs_f64() >= config.max_prepare_s
        {
            forced_abort = Some(format!(
                "prepared for {:.1} s (max {} s) without a gap",
                stamp.since(since).as_secs_f64(),
                config.max_prepare_s
            ));
        }
        if forced_abort.is_some() {
            successors.retain(|state| *state == BehaviorState::KeepLane);
        }
        let situation = if stale || !problems.is_empty() {
            Situation::DegradedInput
        } else if goal.is_some_and(|goal| {
            let remaining = goal_remaining_m(ego.s_m, goal.s_m, loop_length_m);
            remaining >= 0.0 && remaining <= config.approach_goal_distance_m
        }) {
            Situation::ApproachingGoal
        } else {
            Situation::Cruise
        };
        let weights = *config.weights.for_situation(situation);

        self.explanation.stamp = stamp;
        self.explanation.previous_state = previous;
        self.explanation.situation = situation;
        self.explanation.candidates.clear();
        self.explanation.abort = None;
        let mut best: Option<(usize, f64, Option<FollowTarget>)> = None;
        // A lane change under way that is still safe, feasible and legal is carried on, whatever
        // its comfort and efficiency costs: turning back half-way only for those leaves the car
        // straddling the line (seen as a 5.1 s straddle on a highway sweep).
        let mut committed: Option<(usize, Option<FollowTarget>)> = None;
        for state in successors {
            let target = match state {
                BehaviorState::KeepLane => ego_lane,
                BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight => {
                    match change_target.or_else(|| side_of(state).and_then(|side| neighbour(lanes, ego_lane, side))) {
                        Some(lane) => lane,
                        None => continue,
                    }
                }
                _ => match side_of(state).and_then(|side| neighbour(lanes, ego_lane, side)) {
                    Some(lane) => lane,
                    None => continue,
                },
            };
            let candidate = evaluate(&frame, &self.scene, &mut self.rough, state, target, &weights);
            let follow = self.rough.follow;
            let index = self.explanation.candidates.len();
            if best.is_none_or(|(_, total, _)| candidate.total < total) {
                best = Some((index, candidate.total, follow));
            }
            let carries_on =
                candidate.terms.is_safe_feasible_and_legal() || (frame.past_no_return && candidate.terms.is_safe());
            if frame.abandoning_change && state == previous && carries_on {
                committed = Some((index, follow));
            }
            self.explanation.candidates.push(candidate);
        }
        if let (Some((index, follow)), Some((best_index, _, _))) = (committed, best)
            && self.explanation.candidates[best_index].state == BehaviorState::KeepLane
        {
            best = Some((index, self.explanation.candidates[index].total, follow));
        }
        let Some((chosen_index, _, follow)) = best else {
            let reason = "no successor could be evaluated: keeping lane and slowing down".to_owned();
            return self.fallback(stamp, ego_lane, ego.speed_mps, reason);
        };
        self.explanation.chosen = Some(chosen_index);
        let chosen = self.explanation.candidates[chosen_index].clone();

        // Abort bookkeeping: leaving a prepare state, or a lane change before reaching its lane.
        let left_prepare =
            matches!(previous, BehaviorState::PrepareLaneChangeLeft | BehaviorState::PrepareLaneChangeRight)
                && chosen.state == BehaviorState::KeepLane;
        let left_change = matches!(previous, BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight)
            && chosen.state == BehaviorState::KeepLane
            && !change_complete;
        if left_prepare || left_change {
            let target_lane = change_target.unwrap_or(ego_lane);
            let reason = match &forced_abort {
                Some(reason) => reason.clone(),
                None => abort_reason(&self.explanation.candidates, previous, target_lane, &weights),
            };
            self.explanation.abort = Some(Abort { from: previous, target_lane, reason });
        }
        match chosen.state {
            BehaviorState::KeepLane => {
                self.change_target = None;
                self.prepare_since = None;
            }
            BehaviorState::PrepareLaneChangeLeft | BehaviorState::PrepareLaneChangeRight => {
                self.change_target = Some(chosen.intended_lane);
                if previous != chosen.state {
                    self.prepare_since = Some(stamp);
                }
            }
            BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight => {
                self.change_target = Some(chosen.intended_lane);
                self.prepare_since = None;
            }
        }
        self.state = chosen.state;

        let mut target_speed_mps = chosen.target_speed_mps;
        if stale {
            target_speed_mps =
                target_speed_mps.min((ego.speed_mps - 0.5 * config.max_decel_mps2 * config.step_s).max(0.0));
        }
        if let Some(reason) = forced_abort.as_ref().filter(|_| stale) {
            problems.push(reason.clone());
        }
        let turn_signal = match side_of(chosen.state) {
            Some(Side::Left) => TurnSignal::Left,
            Some(Side::Right) => TurnSignal::Right,
            None => TurnSignal::Off,
        };
        BehaviorDecision {
            stamp,
            state: chosen.state,
            target_lane: chosen.final_lane,
            target_speed_mps: if target_speed_mps.is_finite() { target_speed_mps.max(0.0) } else { 0.0 },
            follow: follow.filter(|f| f.gap_m.is_finite()),
            horizon_s: steps as f64 * config.step_s,
            turn_signal,
            health: if problems.is_empty() { Health::Nominal } else { Health::degraded(problems.join("; ")) },
        }
    }
}

fn goal_remaining_m(s_m: f64, goal_s_m: f64, loop_length_m: Option<f64>) -> f64 {
    match loop_length_m {
        Some(length) => (goal_s_m - s_m).rem_euclid(length),
        None => goal_s_m - s_m,
    }
}

fn abort_reason(
    candidates: &[CandidateCost],
    previous: BehaviorState,
    target_lane: usize,
    weights: &Weights,
) -> String {
    // The continuation of the abandoned state explains the abort; else the worst move to that lane.
    let same = candidates.iter().find(|c| c.state == previous && c.intended_lane == target_lane);
    let continued = candidates.iter().filter(|c| c.state != BehaviorState::KeepLane && c.intended_lane == target_lane);
    let Some(worst) = same.or_else(|| continued.max_by(|a, b| a.total.total_cmp(&b.total))) else {
        return format!("{previous:?} into lane {target_lane} is no longer possible");
    };
    let (term, contribution) = worst.terms.dominant(weights);
    match (term, worst.target_gap_m) {
        ("target_gap" | "collision" | "buffer" | "time_to_collision", Some(gap)) => format!(
            "gap in lane {target_lane} closed: smallest gap {gap:.1} m to object {} ({term} cost {:.2}, weighted {contribution:.1})",
            worst.target_gap_object.map_or_else(|| "?".to_owned(), |id| id.to_string()),
            match term {
                "target_gap" => worst.terms.target_gap,
                "collision" => worst.terms.collision,
                "buffer" => worst.terms.buffer,
                _ => worst.terms.time_to_collision,
            }
        ),
        _ => format!(
            "keeping lane is cheaper: {:?} costs {:.1}, dominated by {term} ({contribution:.1})",
            worst.state, worst.total
        ),
    }
}

#[expect(clippy::too_many_arguments, reason = "one call site; the arguments are the step's context")]
fn build_scene(
    scene: &mut Scene,
    predictions: &Predictions,
    prediction_age_s: f64,
    samples: usize,
    dt_s: f64,
    lanes: Lanes,
    loop_length_m: Option<f64>,
    config: &PlannerConfig,
    problems: &mut Vec<String>,
) {
    scene.tracks.clear();
    scene.samples.clear();
    scene.per_track = samples;
    let mut ignored: Vec<u32> = Vec::new();
    let mut repaired: Vec<u32> = Vec::new();
    for prediction in &predictions.objects {
        let object = &prediction.object;
        if !(object.s_m.is_finite() && object.d_m.is_finite()) {
            ignored.push(object.id);
            continue;
        }
        if !object.is_finite() {
            repaired.push(object.id);
        }
        let length = if object.length_m.is_finite() && object.length_m > 0.0 {
            object.length_m
        } else {
            config.default_object_length_m
        };
        let width = if object.width_m.is_finite() && object.width_m > 0.0 {
            object.width_m
        } else {
            config.default_object_width_m
        };
        let info = TrackInfo { id: object.id, half_length_m: 0.5 * length };
        let usable: Vec<&PredictedTrajectory> = usable_hypotheses(prediction, config.min_hypothesis_probability);
        if usable.is_empty() {
            if !prediction.trajectories.is_empty() {
                repaired.push(object.id);
            }
            let speed = object.speed_mps();
            let speed = if speed.is_finite() { speed } else { 0.0 };
            scene.tracks.push(info);
            for k in 0..samples {
                let offset_s = prediction_age_s + k as f64 * dt_s;
                let s_m = wrap(object.s_m + speed * offset_s, loop_length_m);
                let lanes_mask = footprint_mask(object.d_m, 0.5 * width, lanes);
                scene.samples.push(TrackSample { s_m, speed_mps: speed, lanes: lanes_mask });
            }
            continue;
        }
        for hypothesis in usable {
            scene.tracks.push(info);
            let mut cursor = 0;
            for k in 0..samples {
                let offset_s = prediction_age_s + k as f64 * dt_s;
                let (s_m, d_m, speed) =
                    sample_hypothesis(hypothesis, predictions.stamp, offset_s, &mut cursor, loop_length_m);
                let lanes_mask = footprint_mask(d_m, 0.5 * width, lanes);
                scene.samples.push(TrackSample { s_m: wrap(s_m, loop_length_m), speed_mps: speed, lanes: lanes_mask });
            }
        }
    }
    if !ignored.is_empty() {
        problems.push(format!("objects {ignored:?} have non-finite s or d and are ignored"));
    }
    if !repaired.is_empty() {
        repaired.sort_unstable();
        repaired.dedup();
        problems.push(format!("objects {repaired:?} have non-finite fields; replaced conservatively"));
    }
}

fn wrap(s_m: f64, loop_length_m: Option<f64>) -> f64 {
    match loop_length_m {
        Some(length) => s_m.rem_euclid(length),
        None => s_m,
    }
}

/// Hypotheses with finite, time-ordered points and enough probability (the most probable one if
/// none has enough).
fn usable_hypotheses(prediction: &ObjectPrediction, min_probability: f64) -> Vec<&PredictedTrajectory> {
    let valid = |t: &&PredictedTrajectory| {
        !t.points.is_empty()
            && t.probability.is_finite()
            && t.points.iter().all(|p| p.s_m.is_finite() && p.d_m.is_finite() && p.speed_mps.is_finite())
            && t.points.windows(2).all(|w| w[0].stamp < w[1].stamp)
    };
    let mut usable: Vec<&PredictedTrajectory> =
        prediction.trajectories.iter().filter(valid).filter(|t| t.probability >= min_probability).collect();
    if usable.is_empty()
        && let Some(best) =
            prediction.trajectories.iter().filter(valid).max_by(|a, b| a.probability.total_cmp(&b.probability))
    {
        usable.push(best);
    }
    usable
}

/// (s, d, speed) of a hypothesis `offset_s` after the prediction stamp: linear between points,
/// constant speed along s beyond them.
fn sample_hypothesis(
    hypothesis: &PredictedTrajectory,
    prediction_stamp: Stamp,
    offset_s: f64,
    cursor: &mut usize,
    loop_length_m: Option<f64>,
) -> (f64, f64, f64) {
    let points = &hypothesis.points;
    let time_of = |i: usize| points[i].stamp.since(prediction_stamp).as_secs_f64();
    let first = &points[0];
    if offset_s <= time_of(0) {
        return (first.s_m + first.speed_mps.max(0.0) * (offset_s - time_of(0)), first.d_m, first.speed_mps.max(0.0));
    }
    let last_index = points.len() - 1;
    if offset_s >= time_of(last_index) {
        let last = &points[last_index];
        return (
            last.s_m + last.speed_mps.max(0.0) * (offset_s - time_of(last_index)),
            last.d_m,
            last.speed_mps.max(0.0),
        );
    }
    while *cursor + 1 < last_index && time_of(*cursor + 1) < offset_s {
        *cursor += 1;
    }
    let (a, b) = (&points[*cursor], &points[*cursor + 1]);
    let (ta, tb) = (time_of(*cursor), time_of(*cursor + 1));
    let fraction = ((offset_s - ta) / (tb - ta)).clamp(0.0, 1.0);
    let s_m = a.s_m + fraction * s_delta(a.s_m, b.s_m, loop_length_m);
    let d_m = a.d_m + fraction * (b.d_m - a.d_m);
    let speed = (a.speed_mps + fraction * (b.speed_mps - a.speed_mps)).max(0.0);
    (s_m, d_m, speed)
}

/// The gap a prepare state lines up with in the target lane.
#[derive(Debug, Clone, Copy)]
struct GapPlan {
    /// Speed that moves the ego towards the gap (and matches it once there), m/s.
    speed_mps: f64,
    /// 0 when an acceptable gap is within reach, else 1 - length / needed of the best one.
    deficit: f64,
    /// Length of the chosen gap (bumper to bumper between its vehicles), metres.
    length_m: f64,
    /// A vehicle bounding the chosen gap when it is not acceptable.
    blocking: Option<u32>,
}

#[derive(Debug, Clone, Copy)]
struct LaneVehicle {
    id: u32,
    rel_now_m: f64,
    rel_end_m: f64,
    half_length_m: f64,
    speed_mps: f64,
}

/// Picks the nearest acceptable gap in `lane` (ego length plus the desired gaps both sides, now
/// and at the horizon) within `gap_search_m`, and the speed that lines the ego up with it.
fn plan_gap(frame: &Frame<'_>, scene: &Scene, lane: usize) -> GapPlan {
    let config = frame.config;
    let mask = lane_mask(lane);
    let last = scene.per_track.saturating_sub(1);
    let half_ego = 0.5 * config.ego_length_m;
    let reach = config.gap_search_m;
    let horizon = last as f64 * frame.dt_s;
    let mut vehicles: Vec<LaneVehicle> = Vec::new();
    for (track, info) in scene.tracks.iter().enumerate() {
        let now = scene.sample(track, 0);
        if now.lanes & mask == 0 {
            continue;
        }
        let rel_now_m = s_delta(frame.ego.s_m, now.s_m, frame.loop_length_m);
        if rel_now_m.abs() > reach + 2.0 * (config.standstill_gap_m + info.half_length_m) + 100.0 {
            continue;
        }
        let end = scene.sample(track, last);
        // Relative to where the ego would be at the horizon at its current speed.
        let rel_end_m = s_delta(frame.ego.s_m + frame.ego.speed_mps * horizon, end.s_m, frame.loop_length_m)
            + frame.ego.speed_mps * horizon;
        vehicles.push(LaneVehicle {
            id: info.id,
            rel_now_m,
            rel_end_m,
            half_length_m: info.half_length_m,
            speed_mps: now.speed_mps,
        });
    }
    vehicles.sort_by(|a, b| a.rel_now_m.total_cmp(&b.rel_now_m));
    // The ego cannot pass its own lane's leader: gaps ahead are reachable only as far as the
    // leader lets it get (now, plus what the leader gains on the gap while preparing).
    let own_leader = leader(frame, scene, lane_mask(frame.ego_lane), 0, frame.ego.s_m);
    let own_follower = follower(frame, scene, lane_mask(frame.ego_lane), 0, frame.ego.s_m);
    let g0 = frame.standstill_gap_m;
    let h = config.time_headway_s;
    let v_ref = frame.reference_speed_mps;
    let mut best_ok: Option<(f64, f64)> = None; // (time to reach, speed)
    // Line up at most half the traffic-speed tolerance away from the gap's speed.
    let tolerance = 0.5 * config.costs.traffic_speed_tolerance_mps.max(0.2);
    let speed_cap = own_leader.map_or(v_ref, |(_, leader_speed, _)| leader_speed.min(v_ref));
    let mut best_bad: Option<GapPlan> = None;
    for i in 0..=vehicles.len() {
        let rear = i.checked_sub(1).map(|j| vehicles[j]);
        let front = vehicles.get(i).copied();
        let gap_speed = match (rear, front) {
            (Some(r), _) => r.speed_mps,
            (None, Some(f)) => f.speed_mps.min(v_ref),
            (None, None) => v_ref,
        };
        let desired_rear = rear.map_or(0.0, |r| g0 + h * r.speed_mps);
        let desired_front = g0 + h * gap_speed;
        let low = rear.map_or(f64::NEG_INFINITY, |r| r.rel_now_m + r.half_length_m + half_ego + desired_rear);
        let high = front.map_or(f64::INFINITY, |f| f.rel_now_m - f.half_length_m - half_ego - desired_front);
        let length_now = match (rear, front) {
            (Some(r), Some(f)) => (f.rel_now_m - f.half_length_m) - (r.rel_now_m + r.half_length_m),
            _ => f64::INFINITY,
        };
        let length_end = match (rear, front) {
            (Some(r), Some(f)) => (f.rel_end_m - f.half_length_m) - (r.rel_end_m + r.half_length_m),
            _ => f64::INFINITY,
        };
        let length = length_now.min(length_end);
        let needed = config.ego_length_m + desired_rear + if front.is_some() { desired_front } else { 0.0 };
        // Aim at the middle of the gap (a car length inside an open-ended one).
        let displacement = match (low.is_finite(), high.is_finite()) {
            (true, true) => 0.5 * (low + high),
            (true, false) => (low + config.ego_length_m).max(0.0),
            (false, true) => (high - config.ego_length_m).min(0.0),
            (false, false) => 0.0,
        };
        if displacement.abs() > reach {
            continue;
        }
        if let Some((leader_gap, leader_speed, _)) = own_leader
            && displacement > 0.0
        {
            let room =
                leader_gap - (g0 + h * leader_speed) + (leader_speed - gap_speed).max(0.0) * config.max_prepare_s;
            if displacement > room {
                continue;
            }
        }
        if let Some((follower_gap, follower_speed, _)) = own_follower
            && displacement < 0.0
        {
            let room =
                follower_gap - (g0 + h * follower_speed) + (gap_speed - follower_speed).max(0.0) * config.max_prepare_s;
            if -displacement > room {
                continue;
            }
        }
        let speed = if front.is_none() && displacement <= 0.0 && low <= 0.0 {
            v_ref.max(gap_speed)
        } else {
            gap_speed + (displacement / config.gap_approach_time_s).clamp(-tolerance, tolerance)
        }
        .clamp(0.0, v_ref.max(0.0));
        if length >= needed && low <= high {
            // Time to line up: ahead as fast as the own lane allows, behind by slowing down.
            let closing_mps =
                if displacement > 0.0 { (speed_cap - gap_speed).min(tolerance) } else { gap_speed.min(tolerance) };
            let time_s = if displacement == 0.0 { 0.0 } else { displacement.abs() / closing_mps.max(0.1) };
            if best_ok.is_none_or(|(t, _)| time_s < t) {
                best_ok = Some((time_s, speed));
            }
        } else {
            let deficit = cost::gap_deficit(length, config.costs.buffer_fraction * needed);
            let blocking = rear.or(front).map(|v| v.id);
            if best_bad.is_none_or(|b| deficit < b.deficit) {
                best_bad = Some(GapPlan { speed_mps: speed, deficit, length_m: length, blocking });
            }
        }
    }
    match (best_ok, best_bad) {
        (Some((_, speed_mps)), _) => GapPlan { speed_mps, deficit: 0.0, length_m: f64::INFINITY, blocking: None },
        (None, Some(bad)) => bad,
        (None, None) => GapPlan { speed_mps: frame.ego.speed_mps, deficit: 1.0, length_m: 0.0, blocking: None },
    }
}

/// The leader of `mask` at grid index `k` ahead of `s_m`: (gap, speed, id).
fn leader(frame: &Frame<'_>, scene: &Scene, mask: u64, k: usize, s_m: f64) -> Option<(f64, f64, u32)> {
    let half_ego = 0.5 * frame.config.ego_length_m;
    let mut best: Option<(f64, f64, u32)> = None;
    for (track, info) in scene.tracks.iter().enumerate() {
        let sample = scene.sample(track, k);
        if sample.lanes & mask == 0 {
            continue;
        }
        let delta = s_delta(s_m, sample.s_m, frame.loop_length_m);
        if delta <= 0.0 {
            continue;
        }
        let gap = delta - info.half_length_m - half_ego;
        if best.is_none_or(|(g, _, _)| gap < g) {
            best = Some((gap, sample.speed_mps, info.id));
        }
    }
    best
}

/// The nearest vehicle of `mask` at grid index `k` behind `s_m`: (gap, speed, id).
fn follower(frame: &Frame<'_>, scene: &Scene, mask: u64, k: usize, s_m: f64) -> Option<(f64, f64, u32)> {
    let half_ego = 0.5 * frame.config.ego_length_m;
    let mut best: Option<(f64, f64, u32)> = None;
    for (track, info) in scene.tracks.iter().enumerate() {
        let sample = scene.sample(track, k);
        if sample.lanes & mask == 0 {
            continue;
        }
        let delta = s_delta(s_m, sample.s_m, frame.loop_length_m);
        if delta > 0.0 {
            continue;
        }
        let gap = -delta - info.half_length_m - half_ego;
        if best.is_none_or(|(g, _, _)| gap < g) {
            best = Some((gap, sample.speed_mps, info.id));
        }
    }
    best
}

/// The least speed at the end of a step that keeps `margin` to a closing follower (assumed to
/// keep its speed) and leaves room to accelerate back to its speed at `max_accel_mps2`.
fn follower_floor(frame: &Frame<'_>, rear_gap_m: f64, rear_speed_mps: f64, speed_mps: f64, margin_m: f64) -> f64 {
    let step = frame.config.step_s;
    let accel = frame.config.max_accel_mps2;
    // f(x) = gap + (v + x) T / 2 - v_f T - margin - (v_f - x)^2 / (2 a) >= 0, with y = v_f - x >= 0:
    // y^2 + a T y - 2 a D = 0, D = gap + v T / 2 - v_f T / 2 - margin (= f(v_f)).
    let d = rear_gap_m + 0.5 * speed_mps * step - 0.5 * rear_speed_mps * step - margin_m;
    if d < 0.0 {
        // Even matching the follower's speed is too slow: the one-step bound.
        return 2.0 * (margin_m + rear_speed_mps * step - rear_gap_m) / step - speed_mps;
    }
    let y = 0.5 * (-accel * step + (accel * accel * step * step + 8.0 * accel * d).sqrt());
    rear_speed_mps - y
}

/// The speed the leader rule allows at the end of a step: the gap after `step_s` is at least the
/// desired gap (standstill + headway * speed), and, when faster than the leader, what is left
/// beyond it suffices to brake to the leader's speed at `max_decel_mps2`. The leader is assumed to
/// keep its speed.
fn allowed_speed(frame: &Frame<'_>, gap_m: f64, leader_speed_mps: f64, speed_mps: f64) -> f64 {
    let step = frame.config.step_s;
    let slope = 0.5 * step + frame.config.time_headway_s;
    let slack = gap_m + leader_speed_mps * step - 0.5 * speed_mps * step - frame.standstill_gap_m;
    let one_step = slack / slope;
    if one_step <= leader_speed_mps {
        return one_step;
    }
    // slack - slope x - (x - v_l)^2 / (2 b) >= 0: the larger root of the quadratic in x.
    let brake = frame.config.max_decel_mps2;
    let a = -0.5 / brake;
    let b = leader_speed_mps / brake - slope;
    let c = slack - leader_speed_mps * leader_speed_mps * 0.5 / brake;
    let discriminant = b * b - 4.0 * a * c;
    if discriminant < 0.0 {
        return leader_speed_mps;
    }
    let root = (-b - discriminant.sqrt()) / (2.0 * a);
    one_step.min(root.max(leader_speed_mps))
}

/// Builds the rough trajectory of one successor into `rough` and returns its cost breakdown.
fn evaluate(
    frame: &Frame<'_>,
    scene: &Scene,
    rough: &mut Rough,
    state: BehaviorState,
    target_lane: usize,
    weights: &Weights,
) -> CandidateCost {
    let config = frame.config;
    let lanes = frame.lanes;
    let half_width = 0.5 * config.ego_width_m;
    let start_mask = footprint_mask(frame.ego.d_m, half_width, lanes) | lane_mask(frame.ego_lane);
    let is_prepare = matches!(state, BehaviorState::PrepareLaneChangeLeft | BehaviorState::PrepareLaneChangeRight);
    let is_change = matches!(state, BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight);
    // The lane the ego drives in: its own for keep lane and prepare, the target for a change.
    let drive_lane = if is_change { target_lane } else { frame.ego_lane };
    let intended_lane = target_lane;
    let final_lane = drive_lane;
    let drive_mask = lane_mask(drive_lane);
    let move_s = (lanes.center_d(drive_lane) - frame.ego.d_m).abs() / lanes.width_m * config.lane_change_duration_s;

    let gap_plan = is_prepare.then(|| plan_gap(frame, scene, target_lane));

    rough.samples.clear();
    rough.accels.clear();
    rough.brake_excess_mps2 = 0.0;
    rough.follow = None;
    let mut s_m = frame.ego.s_m;
    let mut speed = frame.ego.speed_mps;
    rough.samples.push(EgoSample { s_m, speed_mps: speed, lanes: start_mask | drive_mask });
    let occupancy = |t: f64| if t <= move_s + 1e-9 { start_mask | drive_mask } else { drive_mask };
    for step in 0..frame.steps {
        let k0 = step * frame.per_step;
        let t0 = k0 as f64 * frame.dt_s;
        let mut target = frame.reference_speed_mps;
        let mut binding: Option<(f64, u32)> = None;
        let consider = |mask: u64, target: &mut f64, binding: &mut Option<(f64, u32)>| {
            if let Some((gap, leader_speed, id)) = leader(frame, scene, mask, k0, s_m) {
                let allowed = allowed_speed(frame, gap, leader_speed, speed);
                if allowed < *target {
                    *target = allowed;
                    *binding = Some((gap, id));
                }
                if step == 0 && binding.is_none() && mask == drive_mask {
                    *binding = Some((f64::INFINITY, id));
                }
            }
        };
        consider(occupancy(t0), &mut target, &mut binding);
        // The leader rule bounds what is feasible; a prepare state may choose to go slower to
        // line up with its gap, which is a choice and not a feasibility problem.
        let leader_target = target;
        if let Some(plan) = &gap_plan {
            target = target.min(plan.speed_mps);
        }
        // Do not brake into a closing follower harder than the leader makes necessary: the
        // least speed that keeps half the standstill gap behind, capped by the speed that keeps
        // half of it in front.
        let step_s = config.step_s;
        let margin = 0.5 * frame.standstill_gap_m;
        if let Some((rear_gap, rear_speed, _)) = follower(frame, scene, occupancy(t0), k0, s_m) {
            let rear_floor = follower_floor(frame, rear_gap, rear_speed, speed, margin);
            let front_ceiling = leader(frame, scene, occupancy(t0), k0, s_m)
                .map_or(f64::INFINITY, |(gap, v_l, _)| 2.0 * (gap + v_l * step_s - margin) / step_s - speed);
            if rear_floor > target {
                target = rear_floor.min(front_ceiling).max(target);
            }
        }
        let demanded = (target - speed) / config.step_s;
        let mut accel = demanded.clamp(-config.max_decel_mps2, config.max_accel_mps2);
        let leader_demand = (leader_target - speed) / config.step_s;
        rough.brake_excess_mps2 = rough.brake_excess_mps2.max(-leader_demand - config.max_decel_mps2);
        if speed + accel * config.step_s < 0.0 {
            accel = -speed / config.step_s;
        }
        if step == 0 {
            rough.first_target_mps = target;
            let end_speed = speed + accel * config.step_s;
            rough.follow = binding.map(|(_, id)| FollowTarget {
                object_id: id,
                gap_m: frame.standstill_gap_m + config.time_headway_s * end_speed,
            });
        }
        rough.accels.push(accel);
        for i in 1..=frame.per_step {
            let t = i as f64 * frame.dt_s;
            let s = s_m + speed * t + 0.5 * accel * t * t;
            let v = speed + accel * t;
            rough.samples.push(EgoSample { s_m: s, speed_mps: v, lanes: occupancy(t0 + t) });
        }
        s_m += speed * config.step_s + 0.5 * accel * config.step_s * config.step_s;
        speed = (speed + accel * config.step_s).max(0.0);
    }

    let mut terms = CostTerms::default();
    let params = &config.costs;
    let half_ego = 0.5 * config.ego_length_m;
    let headway = config.time_headway_s;
    let mut min_target_gap: Option<(f64, u32)> = None;
    // Where the aimed-at lane matters: while moving for a change, after the prepare step for a prepare.
    let (gap_from_s, gap_to_s) = if is_change { (0.0, move_s) } else { (f64::INFINITY, f64::NEG_INFINITY) };
    let target_mask = lane_mask(target_lane);
    for (k, ego_sample) in rough.samples.iter().enumerate().skip(1) {
        let t = k as f64 * frame.dt_s;
        let in_gap_window = t >= gap_from_s - 1e-9 && t <= gap_to_s + 1e-9;
        for (track, info) in scene.tracks.iter().enumerate() {
            let sample = scene.sample(track, k);
            let shares = sample.lanes & ego_sample.lanes != 0;
            let in_target = in_gap_window && sample.lanes & target_mask != 0;
            if !shares && !in_target {
                continue;
            }
            let delta = s_delta(ego_sample.s_m, sample.s_m, frame.loop_length_m);
            let gap = delta.abs() - info.half_length_m - half_ego;
            let (desired, closing) = if delta > 0.0 {
                (frame.standstill_gap_m + headway * ego_sample.speed_mps, ego_sample.speed_mps - sample.speed_mps)
            } else {
                (frame.standstill_gap_m + headway * sample.speed_mps, sample.speed_mps - ego_sample.speed_mps)
            };
            if shares {
                if gap < 0.0 {
                    terms.collision = 1.0;
                }
                terms.buffer = terms.buffer.max(cost::gap_deficit(gap, params.buffer_fraction * desired));
                terms.time_to_collision = terms.time_to_collision.max(cost::ttc_cost(gap, closing, params));
            }
            if in_target {
                terms.target_gap = terms.target_gap.max(cost::gap_deficit(gap, params.buffer_fraction * desired));
                if min_target_gap.is_none_or(|(g, _)| gap < g) {
                    min_target_gap = Some((gap, info.id));
                }
            }
        }
    }
    if let Some(plan) = &gap_plan {
        terms.target_gap = plan.deficit;
        min_target_gap = plan.blocking.map(|id| (plan.length_m, id)).filter(|(gap, _)| gap.is_finite());
    }
    terms.acceleration = cost::acceleration_cost(rough.brake_excess_mps2.max(0.0), params);

    // Traffic speed: closing on vehicles in the final lane near the ego at the end of the first
    // step (ahead: the ego faster; behind: the other faster).
    let k_first = frame.per_step;
    let ego_first = rough.samples[k_first];
    let mut closing: Option<f64> = None;
    for track in 0..scene.tracks.len() {
        let sample = scene.sample(track, k_first);
        let delta = s_delta(ego_first.s_m, sample.s_m, frame.loop_length_m);
        if sample.lanes & drive_mask != 0 && delta.abs() <= params.traffic_window_m {
            let closing_mps = if delta >= 0.0 {
                ego_first.speed_mps - sample.speed_mps
            } else {
                sample.speed_mps - ego_first.speed_mps
            };
            closing = Some(closing.map_or(closing_mps, |worst: f64| worst.max(closing_mps)));
        }
    }
    terms.traffic_speed = cost::traffic_speed_cost(closing, params);
    let max_speed = rough.samples.iter().map(|s| s.speed_mps).fold(frame.ego.speed_mps, f64::max);
    terms.speed_limit = cost::speed_limit_cost(max_speed, frame.speed_limit_mps, params);
    terms.off_road = if intended_lane < lanes.count && final_lane < lanes.count { 0.0 } else { 1.0 };
    let mut previous_accel = frame.ego.accel_mps2;
    for accel in &rough.accels {
        terms.jerk = terms.jerk.max(cost::jerk_cost((accel - previous_accel) / config.step_s, params));
        previous_accel = *accel;
    }
    terms.lane_change = if is_change {
        params.lane_change_penalty
    } else if is_prepare {
        params.prepare_penalty
    } else {
        0.0
    };
    terms.reversal = match (side_of(state), frame.since_last_change) {
        (Some(side), Some((last_side, since))) if intended_lane != frame.ego_lane || is_change => {
            cost::reversal_cost(side != last_side, since, params)
        }
        // Commitment: turning back from a lane change under way is a reversal at time zero.
        (None, _) if frame.abandoning_change => cost::reversal_cost(true, 0.0, params),
        _ => 0.0,
    };
    let lane_speed = |lane: usize| {
        let mask = lane_mask(lane);
        let mut speed_cap = frame.reference_speed_mps;
        for (track, info) in scene.tracks.iter().enumerate() {
            let sample = scene.sample(track, 0);
            if sample.lanes & mask == 0 {
                continue;
            }
            let delta = s_delta(frame.ego.s_m, sample.s_m, frame.loop_length_m);
            if delta >= -(info.half_length_m + half_ego) && delta <= params.lane_speed_lookahead_m {
                speed_cap = speed_cap.min(sample.speed_mps);
            }
        }
        speed_cap
    };
    // A lane to the side also opens the lane beyond it (a second change, hence the discount).
    let prospect = |lane: usize| {
        let beyond = match lane.cmp(&frame.ego_lane) {
            std::cmp::Ordering::Less => lane.checked_sub(1),
            std::cmp::Ordering::Greater => Some(lane + 1).filter(|beyond| *beyond < lanes.count),
            std::cmp::Ordering::Equal => None,
        };
        let speed = lane_speed(lane);
        beyond.map_or(speed, |beyond| speed.max(params.next_lane_discount * lane_speed(beyond)))
    };
    terms.lane_speed = cost::lane_speed_cost(frame.reference_speed_mps, prospect(intended_lane), prospect(final_lane));
    terms.goal_distance = match frame.goal {
        Some(goal) => {
            let goal_d = lanes.center_d(goal.lane);
            let lateral = (goal_d - lanes.center_d(intended_lane)).abs() + (goal_d - lanes.center_d(final_lane)).abs();
            let lanes_left = goal.lane.abs_diff(final_lane) as f64;
            let remaining = goal_remaining_m(ego_first.s_m, goal.s_m, frame.loop_length_m)
                - lanes_left * params.goal_lane_change_allowance_s * frame.reference_speed_mps;
            cost::goal_distance_cost(lateral, remaining, params)
        }
        None => 0.0,
    };
    for (_, value) in terms.named() {
        debug_assert!((0.0..=1.0).contains(&value));
    }
    let total = terms.weighted_sum(weights);
    CandidateCost {
        state,
        intended_lane,
        final_lane,
        // Speeding up, the decision names the speed aimed at (the trajectory planner ramps to it
        // within its own limits; the rough trajectory's first-step speed would hold it to the
        // rough model's acceleration, 0 to 22 m/s in 25 s); slowing down, the first step's speed.
        target_speed_mps: if rough.first_target_mps > ego_first.speed_mps && rough.first_target_mps.is_finite() {
            rough.first_target_mps
        } else {
            ego_first.speed_mps
        },
        terms,
        total,
        target_gap_m: min_target_gap.map(|(gap, _)| gap),
        target_gap_object: min_target_gap.map(|(_, id)| id),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use BehaviorState::*;

    #[test]
    fn successors_follow_the_lesson_and_stay_on_the_road() {
        let lanes = Lanes { count: 3, width_m: 4.0 };
        assert_eq!(
            successor_states(KeepLane, 1, lanes, false),
            vec![KeepLane, PrepareLaneChangeLeft, PrepareLaneChangeRight]
        );
        assert_eq!(successor_states(KeepLane, 0, lanes, false), vec![KeepLane, PrepareLaneChangeRight]);
        assert_eq!(successor_states(KeepLane, 2, lanes, false), vec![KeepLane, PrepareLaneChangeLeft]);
        assert_eq!(
            successor_states(PrepareLaneChangeLeft, 1, lanes, false),
            vec![KeepLane, PrepareLaneChangeLeft, LaneChangeLeft]
        );
        assert_eq!(successor_states(PrepareLaneChangeLeft, 0, lanes, false), vec![KeepLane]);
        assert_eq!(successor_states(LaneChangeRight, 2, lanes, false), vec![KeepLane, LaneChangeRight]);
        assert_eq!(successor_states(LaneChangeRight, 2, lanes, true), vec![KeepLane]);
        let one = Lanes { count: 1, width_m: 4.0 };
        assert_eq!(successor_states(KeepLane, 0, one, false), vec![KeepLane]);
        for previous in [KeepLane, PrepareLaneChangeLeft, PrepareLaneChangeRight, LaneChangeLeft, LaneChangeRight] {
            for lane in 0..3 {
                for next in successor_states(previous, lane, lanes, false) {
                    assert!(is_legal_transition(previous, next), "{previous:?} -> {next:?}");
                }
            }
        }
        assert!(!is_legal_transition(KeepLane, LaneChangeLeft));
    }

    #[test]
    fn footprints_and_wrapping() {
        let lanes = Lanes { count: 3, width_m: 4.0 };
        assert_eq!(footprint_mask(6.0, 1.0, lanes), 0b010);
        assert_eq!(footprint_mask(8.0, 1.0, lanes), 0b110);
        assert_eq!(footprint_mask(-5.0, 1.0, lanes), 0);
        assert_eq!(footprint_mask(f64::NAN, 1.0, lanes), 0);
        assert_eq!(s_delta(990.0, 10.0, Some(1000.0)), 20.0);
        assert_eq!(s_delta(10.0, 990.0, Some(1000.0)), -20.0);
        assert_eq!(s_delta(10.0, 990.0, None), 980.0);
    }
}
