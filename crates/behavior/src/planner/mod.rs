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
//! Hysteresis: the ego's lane is the one it was in until its centre is `LANE_HYSTERESIS_M` past a
//! line (the estimate's noise does not flip it at the line); a lane change is complete only once
//! the body is inside the new lane; a lane change back against the last completed one pays the
//! decaying `reversal` cost, and turning back from a lane change under way pays it in full
//! (commitment; past its point of no return only a risk that turning back clearly avoids stops
//! it). A prepare
//! state is abandoned when it is no longer the cheapest (typically because its gap closed) or
//! after `max_prepare_s`; a lane change the trajectory planner refused (no lateral progress for
//! `states::REFUSED_AFTER_S` at a standstill: no pull-out it could check) is abandoned, and its
//! side is not prepared again for `states::REFUSED_SIDE_REST_S`, so the other side is tried;
//! [`Explanation::abort`] records why.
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
//!
//! The parts (files of this folder), in the order a step uses them: `frame.rs` (the input checked
//! and repaired, the time grid, the frame the candidates share), `scene.rs` (the predictions
//! sampled on the grid), `states.rs` (the state machine: successors, the lane change under way,
//! forced aborts, the bookkeeping of the chosen state), `evaluate.rs` (one successor's costs) over
//! `rough.rs` (its rough trajectory) and `gap.rs` (the gap a prepare state lines up with),
//! `explain.rs` (the breakdown and abort reasons); `road.rs` holds the road arithmetic they share.

mod evaluate;
mod explain;
mod frame;
mod gap;
mod road;
mod rough;
mod scene;
mod states;
#[cfg(test)]
mod tests;

pub use explain::{Abort, CandidateCost, Explanation};
pub use road::MAX_LANES;
pub use states::{is_legal_transition, successor_states};

use crate::config::{ConfigError, PlannerConfig, Situation, Weights};
use common::frenet::Lanes;
use common::messages::{BehaviorDecision, BehaviorState, EgoState, FollowTarget, Health, Predictions, TurnSignal};
use common::time::Stamp;
use frame::{CheckedInput, Frame, Grid};
use rough::Rough;
use scene::{Scene, build_scene};
use serde::{Deserialize, Serialize};
use states::{ChangeStatus, Side, side_of};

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

/// The behavior planner (see the module documentation).
#[derive(Debug)]
pub struct BehaviorPlanner {
    config: PlannerConfig,
    state: BehaviorState,
    change_target: Option<usize>,
    /// The lane the ego was in at the last decision (`frame::LANE_HYSTERESIS_M`).
    held_lane: Option<usize>,
    prepare_since: Option<Stamp>,
    /// Since when the lane change under way has stood in its lane (`states::standing_since`).
    change_standing_since: Option<Stamp>,
    /// The side of the last lane change the trajectory planner refused, and when.
    refused: Option<(Side, Stamp)>,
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
            held_lane: None,
            prepare_since: None,
            change_standing_since: None,
            refused: None,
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
        self.explanation.begin(stamp, self.state, Situation::DegradedInput);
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
        self.change_standing_since = None;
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
        let mut problems: Vec<String> = Vec::new();
        let last_lane = self.change_target.unwrap_or(0);
        let checked = match frame::check_input(&self.config, input, last_lane, self.held_lane, &mut problems) {
            Ok(checked) => checked,
            Err(unusable) => return self.fallback(input.stamp, unusable.lane, input.ego.speed_mps, unusable.reason),
        };
        let (stamp, ego_lane) = (checked.stamp, checked.ego_lane);
        self.held_lane = Some(ego_lane);
        let config = &self.config;
        let grid = Grid::new(config);
        build_scene(&mut self.scene, input.predictions, &checked, grid, config, &mut problems);

        let previous = self.state;
        let since_last_change = self.last_change.map(|(side, at)| (side, stamp.since(at).as_secs_f64()));
        let change = ChangeStatus::new(config, previous, self.change_target, &checked);
        if change.complete
            && let (Some(side), Some(_)) = (side_of(previous), change.target)
        {
            self.last_change = Some((side, stamp));
        }
        let frame = Frame::new(config, &checked, grid, since_last_change, &change);
        let mut successors = successor_states(previous, ego_lane, checked.lanes, change.complete);
        self.change_standing_since = states::standing_since(&checked, previous, self.change_standing_since);
        let refused = states::refused_change(&checked, self.change_standing_since);
        if refused.is_some() {
            self.refused = side_of(previous).map(|side| (side, stamp));
        }
        states::rest_refused_side(&mut successors, self.refused, stamp);
        states::hold_change_while_straddling(&mut successors, config, &checked, previous);
        let forced_abort = refused.or_else(|| states::forced_abort(config, &checked, previous, self.prepare_since));
        if forced_abort.is_some() {
            successors.retain(|state| *state == BehaviorState::KeepLane);
        }
        let situation = frame::situation(config, &checked, &problems);
        let weights = *config.weights.for_situation(situation);

        self.explanation.begin(stamp, previous, situation);
        let candidates = Candidates { scene: &self.scene, rough: &mut self.rough, explanation: &mut self.explanation };
        let Some((chosen_index, follow)) =
            candidates.evaluate_all(&frame, &successors, previous, change.target, &weights)
        else {
            let reason = "no successor could be evaluated: keeping lane and slowing down".to_owned();
            return self.fallback(stamp, ego_lane, checked.ego.speed_mps, reason);
        };
        self.explanation.chosen = Some(chosen_index);
        let chosen = self.explanation.candidates[chosen_index].clone();
        let target_lane = change.target.unwrap_or(ego_lane);
        let forced = forced_abort.as_ref();
        let candidates = &self.explanation.candidates;
        let abort = explain::abort_of(candidates, &chosen, previous, change.complete, target_lane, forced, &weights);
        self.explanation.abort = abort;
        self.enter(chosen.state, chosen.intended_lane, previous, &checked);
        if let Some(reason) = forced_abort.filter(|_| checked.stale) {
            problems.push(reason);
        }
        decision(&self.config, &checked, &chosen, follow, grid, &problems)
    }
}

/// The planner's buffers for evaluating the successors of one step.
struct Candidates<'a> {
    scene: &'a Scene,
    rough: &'a mut Rough,
    explanation: &'a mut Explanation,
}

impl Candidates<'_> {
    /// Evaluates every successor into the explanation and returns the chosen one's index and
    /// follow target: the cheapest, unless it turns back from a lane change under way that
    /// `states::carries_on`.
    fn evaluate_all(
        self,
        frame: &Frame<'_>,
        successors: &[BehaviorState],
        previous: BehaviorState,
        change_target: Option<usize>,
        weights: &Weights,
    ) -> Option<(usize, Option<FollowTarget>)> {
        let mut best: Option<(usize, f64, Option<FollowTarget>)> = None;
        let mut committed: Option<(usize, Option<FollowTarget>)> = None;
        let mut keep_lane: Option<usize> = None;
        for &state in successors {
            let Some(target) = states::successor_target(state, change_target, frame.lanes, frame.ego_lane) else {
                continue;
            };
            let candidate = evaluate::evaluate(frame, self.scene, self.rough, state, target, weights);
            let follow = self.rough.follow;
            let index = self.explanation.candidates.len();
            if best.is_none_or(|(_, total, _)| candidate.total < total) {
                best = Some((index, candidate.total, follow));
            }
            if frame.abandoning_change
                && state == previous
                && states::carries_on(
                    &candidate.terms,
                    frame.past_no_return,
                    keep_lane.map(|keep| &self.explanation.candidates[keep].terms),
                )
            {
                committed = Some((index, follow));
            }
            if state == BehaviorState::KeepLane {
                keep_lane = Some(index);
            }
            self.explanation.candidates.push(candidate);
        }
        let candidates = &self.explanation.candidates;
        if let (Some((index, follow)), Some((best_index, _, _))) = (committed, best)
            && candidates[best_index].state == BehaviorState::KeepLane
        {
            best = Some((index, candidates[index].total, follow));
        }
        best.map(|(index, _, follow)| (index, follow))
    }
}

/// The decision for the chosen candidate; on stale predictions it slows down at least at
/// `max_decel_mps2 / 2`.
fn decision(
    config: &PlannerConfig,
    checked: &CheckedInput,
    chosen: &CandidateCost,
    follow: Option<FollowTarget>,
    grid: Grid,
    problems: &[String],
) -> BehaviorDecision {
    let mut target_speed_mps = chosen.target_speed_mps;
    if checked.stale {
        target_speed_mps =
            target_speed_mps.min((checked.ego.speed_mps - 0.5 * config.max_decel_mps2 * config.step_s).max(0.0));
    }
    BehaviorDecision {
        stamp: checked.stamp,
        state: chosen.state,
        target_lane: chosen.final_lane,
        target_speed_mps: if target_speed_mps.is_finite() { target_speed_mps.max(0.0) } else { 0.0 },
        follow: follow.filter(|f| f.gap_m.is_finite()),
        horizon_s: grid.steps as f64 * config.step_s,
        turn_signal: states::turn_signal(chosen.state),
        health: if problems.is_empty() { Health::Nominal } else { Health::degraded(problems.join("; ")) },
    }
}
