//! The lane-change state machine: the legal successors of a state (the lesson's table), the status
//! of a lane change under way (its target, whether it is complete, whether it is past its point
//! of no return), the forced aborts, and the bookkeeping when a successor is chosen.
//!
//! Hysteresis lives here too: a lane change under way that is still safe, feasible and legal is
//! carried on ([`carries_on`]), and a prepare state that has lasted `max_prepare_s` is aborted.

use super::BehaviorPlanner;
use super::frame::CheckedInput;
use crate::config::PlannerConfig;
use common::frenet::Lanes;
use common::messages::{BehaviorState, TurnSignal};
use common::time::Stamp;
use serde::{Deserialize, Serialize};

/// How far ahead a lane change's point of no return is judged, seconds (one behavior period at
/// 2 Hz: the next decision comes too late to turn back before the body crosses the line).
pub(super) const NO_RETURN_LOOKAHEAD_S: f64 = 0.5;

/// Lateral direction of a lane change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub(super) enum Side {
    Left,
    Right,
}

pub(super) fn side_of(state: BehaviorState) -> Option<Side> {
    match state {
        BehaviorState::KeepLane => None,
        BehaviorState::PrepareLaneChangeLeft | BehaviorState::LaneChangeLeft => Some(Side::Left),
        BehaviorState::PrepareLaneChangeRight | BehaviorState::LaneChangeRight => Some(Side::Right),
    }
}

pub(super) fn neighbour(lanes: Lanes, lane: usize, side: Side) -> Option<usize> {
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

/// Whether `state` is a prepare state.
pub(super) fn is_prepare(state: BehaviorState) -> bool {
    matches!(state, BehaviorState::PrepareLaneChangeLeft | BehaviorState::PrepareLaneChangeRight)
}

/// Whether `state` is a lane-change state.
pub(super) fn is_change(state: BehaviorState) -> bool {
    matches!(state, BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight)
}

/// Where a prepared or started lane change is going, and how far it is.
pub(super) struct ChangeStatus {
    /// The lane aimed at (a prepare state's neighbour, a lane change's remembered target).
    pub(super) target: Option<usize>,
    /// A lane change has reached its target lane (or lost its target).
    pub(super) complete: bool,
    /// A lane change is under way and not complete: keeping the lane would turn back.
    pub(super) abandoning: bool,
    /// ... and the body reaches over the line, or will within [`NO_RETURN_LOOKAHEAD_S`].
    pub(super) past_no_return: bool,
}

impl ChangeStatus {
    /// The status of `previous` with the remembered `planned_target`, for the checked input.
    pub(super) fn new(
        config: &PlannerConfig,
        previous: BehaviorState,
        planned_target: Option<usize>,
        checked: &CheckedInput,
    ) -> Self {
        let (lanes, ego_lane) = (checked.lanes, checked.ego_lane);
        let target = match previous {
            BehaviorState::KeepLane => None,
            BehaviorState::PrepareLaneChangeLeft | BehaviorState::PrepareLaneChangeRight => {
                side_of(previous).and_then(|side| neighbour(lanes, ego_lane, side))
            }
            BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight => {
                planned_target.filter(|lane| *lane < lanes.count)
            }
        };
        let complete =
            is_change(previous) && target.is_none_or(|target| target == ego_lane && settled(config, checked));
        let abandoning = is_change(previous) && !complete;
        let past_no_return = abandoning
            && target.is_some_and(|target| {
                if target == ego_lane {
                    return true;
                }
                let line_d = lanes.width_m * (ego_lane.max(target)) as f64;
                let body_to_line_m = (checked.ego.d_m - line_d).abs() - 0.5 * config.ego_width_m;
                let d_dot_mps = checked.ego.d_dot_mps;
                let toward_line_mps = if target > ego_lane { d_dot_mps } else { -d_dot_mps };
                let toward_line_mps = if toward_line_mps.is_finite() { toward_line_mps.max(0.0) } else { 0.0 };
                body_to_line_m <= toward_line_mps * NO_RETURN_LOOKAHEAD_S
            });
        Self { target, complete, abandoning, past_no_return }
    }
}

/// Whether the ego's body is inside its lane (not over a line), with at least a quarter lane of
/// play on a lane narrower than the car plus half a lane: a lane change is complete only then,
/// so no new one (back, typically) can start while the car still straddles the line it crossed.
fn settled(config: &PlannerConfig, checked: &CheckedInput) -> bool {
    let lanes = checked.lanes;
    let play_m = (0.5 * (lanes.width_m - config.ego_width_m)).max(0.25 * lanes.width_m);
    (checked.ego.d_m - lanes.center_d(checked.ego_lane)).abs() <= play_m
}

/// The lane a successor aims at, `None` when there is no such lane.
pub(super) fn successor_target(
    state: BehaviorState,
    change_target: Option<usize>,
    lanes: Lanes,
    ego_lane: usize,
) -> Option<usize> {
    match state {
        BehaviorState::KeepLane => Some(ego_lane),
        BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight => {
            change_target.or_else(|| side_of(state).and_then(|side| neighbour(lanes, ego_lane, side)))
        }
        _ => side_of(state).and_then(|side| neighbour(lanes, ego_lane, side)),
    }
}

/// Why only keep lane may follow: stale predictions, or a prepare state that lasted too long.
pub(super) fn forced_abort(
    config: &PlannerConfig,
    checked: &CheckedInput,
    previous: BehaviorState,
    prepare_since: Option<Stamp>,
) -> Option<String> {
    let stamp = checked.stamp;
    if checked.stale {
        Some(format!(
            "prediction is {:.3} s old (max {} s): keeping lane and slowing down",
            checked.prediction_age_s, config.max_prediction_age_s
        ))
    } else if let Some(since) = prepare_since
        && is_prepare(previous)
        && stamp.since(since).as_secs_f64() >= config.max_prepare_s
    {
        Some(format!(
            "prepared for {:.1} s (max {} s) without a gap",
            stamp.since(since).as_secs_f64(),
            config.max_prepare_s
        ))
    } else {
        None
    }
}

/// A lane change whose ego has stood (below [`REFUSED_SPEED_MPS`]) within [`REFUSED_OFF_CENTRE_M`]
/// of its lane's centre this long has been refused by the trajectory planner (it found no
/// pull-out that keeps its checks), seconds. Behavior then abandons it instead of asking for it
/// forever: stopped-vehicle seed 111 stood 9 m behind the stopped car for the rest of the run in
/// `LaneChangeRight` while the planner held still. (A pull-out waits at most 2 s before it rolls
/// sideways.)
pub(super) const REFUSED_AFTER_S: f64 = 4.0;
/// See [`REFUSED_AFTER_S`], metres.
pub(super) const REFUSED_OFF_CENTRE_M: f64 = 0.5;
/// See [`REFUSED_AFTER_S`], m/s.
pub(super) const REFUSED_SPEED_MPS: f64 = 0.5;
/// After a refused lane change its side is not prepared again for this long, seconds: the other
/// side (or keeping the lane) is tried first, so no prepare/change cycle on one side can hold
/// the car still while the other lane is free.
pub(super) const REFUSED_SIDE_REST_S: f64 = 6.0;

/// Since when a lane change under way has stood in its lane (`None`: it is not standing, or
/// `previous` is no lane change), given when it did so before.
pub(super) fn standing_since(checked: &CheckedInput, previous: BehaviorState, before: Option<Stamp>) -> Option<Stamp> {
    let off_centre_m = (checked.ego.d_m - checked.lanes.center_d(checked.ego_lane)).abs();
    let standing = checked.ego.speed_mps < REFUSED_SPEED_MPS && off_centre_m < REFUSED_OFF_CENTRE_M;
    (is_change(previous) && standing).then(|| before.unwrap_or(checked.stamp))
}

/// Why a lane change under way counts as refused by the planner (see [`REFUSED_AFTER_S`]).
pub(super) fn refused_change(checked: &CheckedInput, standing_since: Option<Stamp>) -> Option<String> {
    let standing_s = checked.stamp.since(standing_since?).as_secs_f64();
    (standing_s >= REFUSED_AFTER_S)
        .then(|| format!("lane change refused: standing in lane {} for {standing_s:.1} s", checked.ego_lane))
}

/// Above this speed a prepared lane change does not start while the body still straddles a line
/// (see [`hold_change_while_straddling`]), m/s. Below it a sideways move back into the lane is
/// slow (the car must roll forward to move sideways, and may stand behind an obstacle), and
/// starting the change is the quicker way off the line.
pub(super) const STRADDLE_HOLD_MIN_SPEED_MPS: f64 = 5.0;

/// Drops a prepare state's lane change while the body is not inside its lane ([`settled`]) at
/// speed ([`STRADDLE_HOLD_MIN_SPEED_MPS`]): after a change given up near the line, the turn back
/// overshoots over it, and taking the change up again from there added a second move to the
/// first, straddling the line for 3.0 s (highway-dense seed 787: given up 1.5 m from the line
/// centre and 0.8 m/s sideways, the body crossed the line while turning back, and the change was
/// prepared and taken up 1 s later) and 3.8 s (stale-prediction seed 83). The car comes back
/// into its lane first, then changes as a new move.
pub(super) fn hold_change_while_straddling(
    successors: &mut Vec<BehaviorState>,
    config: &PlannerConfig,
    checked: &CheckedInput,
    previous: BehaviorState,
) {
    if is_prepare(previous) && checked.ego.speed_mps >= STRADDLE_HOLD_MIN_SPEED_MPS && !settled(config, checked) {
        successors.retain(|state| !is_change(*state));
    }
}

/// Drops the prepare state of a side refused less than [`REFUSED_SIDE_REST_S`] ago.
pub(super) fn rest_refused_side(successors: &mut Vec<BehaviorState>, refused: Option<(Side, Stamp)>, stamp: Stamp) {
    if let Some((side, at)) = refused
        && stamp.since(at).as_secs_f64() < REFUSED_SIDE_REST_S
    {
        successors.retain(|state| !(is_prepare(*state) && side_of(*state) == Some(side)));
    }
}

/// How much safer turning back must be, past a lane change's point of no return, to be chosen:
/// the sum of the collision, buffer, time-to-collision and off-road costs (each in [0, 1]) of the
/// change must exceed keep lane's by this much. The rough trajectories' risk flickers by about
/// 0.1 from one decision to the next (cut-in seed 72: a time-to-collision cost of 0.079 turned
/// the change back at the line, the next decision took it up again, 4.1 s straddling); a close
/// call that only the change has costs 0.3 and more.
pub(super) const TURN_BACK_MARGIN: f64 = 0.25;

/// A lane change under way that is still safe, feasible and legal is carried on, whatever its
/// comfort and efficiency costs: turning back half-way only for those leaves the car straddling
/// the line (seen as a 5.1 s straddle on a highway sweep). Past the point of no return only a
/// safety problem that turning back (`keep_lane`, the keep-lane candidate's terms) clearly
/// avoids ([`TURN_BACK_MARGIN`]) stops it: one that keep lane has too (a close leader both
/// candidates follow, an object in the lane the body already reaches into) is no reason to cross
/// the line twice, as highway-dense seed 106 did, straddling it for 3.6 s.
pub(super) fn carries_on(
    terms: &crate::cost::CostTerms,
    past_no_return: bool,
    keep_lane: Option<&crate::cost::CostTerms>,
) -> bool {
    let risk = |t: &crate::cost::CostTerms| t.collision + t.buffer + t.time_to_collision + t.off_road;
    let turning_back_is_safer = keep_lane.is_none_or(|keep| risk(keep) + TURN_BACK_MARGIN < risk(terms));
    terms.is_safe_feasible_and_legal() || (past_no_return && (terms.is_safe() || !turning_back_is_safer))
}

/// The turn signal of a state.
pub(super) fn turn_signal(state: BehaviorState) -> TurnSignal {
    match side_of(state) {
        Some(Side::Left) => TurnSignal::Left,
        Some(Side::Right) => TurnSignal::Right,
        None => TurnSignal::Off,
    }
}

impl BehaviorPlanner {
    /// Enters the chosen state: remembers the lane aimed at and when a prepare state began.
    pub(super) fn enter(
        &mut self,
        chosen: BehaviorState,
        intended_lane: usize,
        previous: BehaviorState,
        checked: &CheckedInput,
    ) {
        let stamp = checked.stamp;
        if previous != chosen {
            self.change_standing_since = None;
        }
        match chosen {
            BehaviorState::KeepLane => {
                self.change_target = None;
                self.prepare_since = None;
            }
            BehaviorState::PrepareLaneChangeLeft | BehaviorState::PrepareLaneChangeRight => {
                self.change_target = Some(intended_lane);
                if previous != chosen {
                    self.prepare_since = Some(stamp);
                }
            }
            BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight => {
                self.change_target = Some(intended_lane);
                self.prepare_since = None;
            }
        }
        self.state = chosen;
    }
}
