//! What a step considered and why it chose what it chose: the per-candidate cost breakdown
//! ([`CandidateCost`]), the step's [`Explanation`] (kept by the planner for the pipeline's
//! recording), and the human-readable reason when a prepared or started lane change is given up
//! ([`Abort`]).

use super::states::{is_change, is_prepare};
use crate::config::{Situation, Weights};
use crate::cost::CostTerms;
use common::messages::BehaviorState;
use common::time::Stamp;
use serde::{Deserialize, Serialize};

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

impl Explanation {
    /// Starts the explanation of a step: no candidates, no choice, no abort yet.
    pub(super) fn begin(&mut self, stamp: Stamp, previous_state: BehaviorState, situation: Situation) {
        self.stamp = stamp;
        self.previous_state = previous_state;
        self.situation = situation;
        self.candidates.clear();
        self.chosen = None;
        self.abort = None;
    }
}

/// The abort when the chosen candidate leaves a prepare state, or a lane change before it reached
/// its lane (`None` otherwise); `forced` is the reason when only keep lane was allowed.
pub(super) fn abort_of(
    candidates: &[CandidateCost],
    chosen: &CandidateCost,
    previous: BehaviorState,
    change_complete: bool,
    target_lane: usize,
    forced: Option<&String>,
    weights: &Weights,
) -> Option<Abort> {
    let left_prepare = is_prepare(previous) && chosen.state == BehaviorState::KeepLane;
    let left_change = is_change(previous) && chosen.state == BehaviorState::KeepLane && !change_complete;
    if !(left_prepare || left_change) {
        return None;
    }
    let reason = match forced {
        Some(reason) => reason.clone(),
        None => abort_reason(candidates, previous, target_lane, weights),
    };
    Some(Abort { from: previous, target_lane, reason })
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
