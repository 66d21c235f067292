//! The driver: one [`FrenetPlanner::plan`] call runs the steps of the module documentation in
//! order (start state, decision, obstacles, lattice, lazy checks with the fallback, output).
//!
//! Read next: `stitching.rs`, the first step.

use super::FrenetPlanner;
use super::fallback::Failure;
use super::feasibility::Context;
use super::lane_table::nearest_lane;
use super::lattice::{LatticeGoal, Leader};
use super::stitching::{FrenetState, Plan};
use common::frenet::FrenetRoad;
use common::messages::{BehaviorDecision, EgoState, Predictions, Trajectory};
use common::time::Stamp;
use serde::{Deserialize, Serialize};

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

impl FrenetPlanner {
    /// One planning cycle. Never panics; the result always has `horizon_s / dt_s + 1` finite
    /// points from `input.now`, and is [`Health::Degraded`](common::messages::Health::Degraded)
    /// with the reasons when a hard limit or collision could not be avoided or the input was
    /// unusable.
    pub fn plan(&mut self, input: &PlannerInput<'_>) -> Trajectory {
        let road = input.road;
        let lanes = road.lanes();
        let mut reasons: Vec<String> = Vec::new();
        self.stats = PlanStats::default();

        // 1. Start state: stitch to the previous plan, or start from the ego.
        let (start, stitched) = self.start_state(input, &mut reasons);
        let Some(mut start) = start else {
            reasons.push("no usable ego state and no previous plan: holding still at the road".into());
            return self.hold_still(input, &reasons);
        };
        start.s.position = road.wrap_s(start.s.position);
        let s0 = start.s.position;
        let start_lane = nearest_lane(lanes, start.d.position);

        // 2. Decision.
        let (target_lane, desired_mps) = self.decision_targets(input.decision, start, start_lane, lanes, &mut reasons);

        // 3. Obstacles at the plan's stamps.
        let non_finite = self.build_tracks(input.predictions, road, input.now, s0, start_lane);
        if non_finite > 0 {
            reasons.push(format!("{non_finite} predicted trajectories were not finite and are ignored"));
        }
        self.stats.tracks = self.tracks.len();

        let reach_m = 1.3 * self.config.speed_limit_mps * self.config.horizon_s + 20.0;
        self.lane_table.build(road, s0 - 10.0, s0 + reach_m);

        // 4. Lattice.
        let follow = self.decision_leader(input.decision);
        self.lateral_commitment = self.lateral_commitment_at(stitched, input.now, lanes);
        self.distance_continuation = self.distance_continuation_at(stitched, input.now, s0);
        let goal = LatticeGoal { start, start_lane, target_lane, desired_mps, follow };
        self.build_lattice(road, &goal);
        self.stats.sorted = self.pairs.len();

        // 5. Lazy checks in cost order, then the braking fallback.
        let (chosen, least_bad) = self.search(&Context { road, start_lane, target_lane });
        self.finish(input, start, chosen, least_bad, reasons)
    }

    /// The previous plan's state at `now` if the ego still follows it (and `true`), else the
    /// ego's.
    fn start_state(&mut self, input: &PlannerInput<'_>, reasons: &mut Vec<String>) -> (Option<FrenetState>, bool) {
        match self.previous.and_then(|plan| self.stitch_state(&plan, input)) {
            Some(state) => {
                self.stats.stitched = true;
                (Some(state), true)
            }
            None => (self.ego_start_state(input, reasons), false),
        }
    }

    /// The decision's target lane and speed, made usable: a lane that does not exist keeps the
    /// start lane, a speed that is not finite keeps the current one; at most the aimed speed.
    fn decision_targets(
        &self,
        decision: &BehaviorDecision,
        start: FrenetState,
        start_lane: usize,
        lanes: common::frenet::Lanes,
        reasons: &mut Vec<String>,
    ) -> (usize, f64) {
        let aim_mps = self.config.speed_limit_mps * self.config.speed_aim_fraction;
        let target_lane = if decision.target_lane < lanes.count {
            decision.target_lane
        } else {
            reasons.push(format!(
                "decision target lane {} does not exist ({} lanes); keeping lane {start_lane}",
                decision.target_lane, lanes.count
            ));
            start_lane
        };
        let desired_mps = if decision.target_speed_mps.is_finite() {
            decision.target_speed_mps.clamp(0.0, aim_mps)
        } else {
            reasons.push("decision target speed is not finite; keeping the current speed".into());
            start.s.velocity.clamp(0.0, aim_mps)
        };
        (target_lane, desired_mps)
    }

    /// The decision's leader, if it is one of the tracks (its primary hypothesis).
    fn decision_leader(&self, decision: &BehaviorDecision) -> Option<Leader> {
        decision.follow.and_then(|follow| {
            let gap_m = if follow.gap_m.is_finite() { follow.gap_m.max(0.0) } else { self.config.min_gap_m };
            self.tracks
                .iter()
                .position(|track| track.primary && track.object_id == follow.object_id)
                .map(|track| Leader { track, gap_m })
        })
    }

    /// The chosen pair (or the least bad, with the reason) as the plan kept for stitching and
    /// the output trajectory.
    fn finish(
        &mut self,
        input: &PlannerInput<'_>,
        start: FrenetState,
        chosen: Option<usize>,
        least_bad: Option<(f64, usize, Failure)>,
        mut reasons: Vec<String>,
    ) -> Trajectory {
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
        // The stitching invariant: the plan starts from the start state (the previous plan's
        // state at `now`, or the ego's), in position, velocity and acceleration, at any speed and
        // whichever kind of candidate it is (lattice, pull-out or emergency profile).
        let mismatch = plan.start_mismatch(start);
        debug_assert!(
            super::stitching::within_stitch_tolerance(mismatch),
            "the plan does not start from its start state: mismatch {mismatch:?} (m, m/s, m/s^2), start {start:?}"
        );
        self.last_start_mismatch = mismatch;
        self.previous = Some(plan);
        self.output(input.road, &plan, input.now, &reasons)
    }
}
