//! The fallback when no candidate passes within the budget: braking in the start lane is always
//! checked (the lattice's stopping candidates, then the emergency profiles), and the failures are
//! ranked ([`Failure::badness`]) so that the limits are kept, and the distance no harder than
//! needed (the cheapest candidate that keeps `min_gap_m` within the limits).
//!
//! Read next: `output.rs`.

use super::FrenetPlanner;
use super::cost::EMERGENCY_COST;
use super::feasibility::Context;
use super::search::Ranked;
use std::collections::BinaryHeap;

/// At most this many braking candidates are checked after the budget is spent.
const MAX_EMERGENCY_CHECKS: usize = 32;
/// A limit excess up to this fraction ranks before a headway violation in the fallback.
const SMALL_EXCESS: f64 = 0.1;

/// Why a candidate failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Failure {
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
    pub(super) fn badness(&self, steps: usize, min_gap_m: f64) -> f64 {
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
    pub(super) fn keeps_distance_within_limits(&self, min_gap_m: f64) -> bool {
        matches!(*self, Failure::Headway { closest_m, excess, .. } if excess <= 0.0 && closest_m >= min_gap_m)
    }

    pub(super) fn describe(&self, dt_s: f64) -> String {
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

/// The failures of one cycle's checks: the least bad so far (badness, pair index, failure), and
/// the candidates short of the headway that keep the distance within the limits.
pub(super) struct FailureLog {
    pub(super) least_bad: Option<(f64, usize, Failure)>,
    /// Scratch buffer of the planner, handed back after the cycle.
    pub(super) keeping_distance: Vec<(usize, Failure)>,
    min_gap_m: f64,
}

impl FailureLog {
    /// An empty log reusing `keeping_distance`'s allocation.
    pub(super) fn new(mut keeping_distance: Vec<(usize, Failure)>, min_gap_m: f64) -> Self {
        keeping_distance.clear();
        Self { least_bad: None, keeping_distance, min_gap_m }
    }

    pub(super) fn record(&mut self, index: usize, failure: Failure, steps: usize) {
        if failure.keeps_distance_within_limits(self.min_gap_m) {
            self.keeping_distance.push((index, failure));
        }
        let badness = failure.badness(steps, self.min_gap_m);
        if self.least_bad.is_none_or(|(best, _, _)| badness < best) {
            self.least_bad = Some((badness, index, failure));
        }
    }
}

impl FrenetPlanner {
    /// Always tries braking in the start lane and a committed change's lane (cheapest first) before giving up: the lattice's
    /// stopping candidates not tried yet, then the emergency profiles. Returns the pair that
    /// passes, if any.
    pub(super) fn check_braking(
        &mut self,
        context: &Context<'_>,
        order: &mut BinaryHeap<Ranked>,
        deferred: Vec<Ranked>,
        log: &mut FailureLog,
    ) -> Option<usize> {
        let mut braking: Vec<Ranked> = order
            .drain()
            .chain(deferred)
            .filter(|ranked| {
                let pair = self.pairs[ranked.index as usize];
                !self.tried[ranked.index as usize]
                    && self.longitudinal[pair.longitudinal as usize].stop
                    && self.brakes_in(self.lateral[pair.lateral as usize].lane, context.start_lane)
            })
            .collect();
        braking.sort_unstable_by(|a, b| b.cmp(a));
        // The start lane's braking first; the committed change's lane only when none of it
        // passes (a last resort, as before the change was braking-capable).
        let (start_lane, committed): (Vec<Ranked>, Vec<Ranked>) = braking.into_iter().partition(|ranked| {
            self.lateral[self.pairs[ranked.index as usize].lateral as usize].lane == context.start_lane
        });
        let split = |list: Vec<Ranked>| -> (Vec<Ranked>, Vec<Ranked>) {
            list.into_iter().partition(|ranked| {
                self.longitudinal[self.pairs[ranked.index as usize].longitudinal as usize].emergency
            })
        };
        let (start_emergency, start_lattice) = split(start_lane);
        let (committed_emergency, committed_lattice) = split(committed);
        let order = start_lattice
            .into_iter()
            .take(MAX_EMERGENCY_CHECKS)
            .chain(start_emergency)
            .chain(committed_lattice.into_iter().take(MAX_EMERGENCY_CHECKS))
            .chain(committed_emergency);
        for ranked in order {
            let index = ranked.index as usize;
            self.stats.checked += 1;
            match self.check(context, index) {
                None => return Some(index),
                Some(failure) => log.record(index, failure, self.steps),
            }
        }
        None
    }

    /// Whether braking is tried in `lane`: the start lane, or the lane a lane change under way is
    /// committed to (see `build_lattice`).
    fn brakes_in(&self, lane: usize, start_lane: usize) -> bool {
        lane == start_lane || self.lateral_commitment.is_some_and(|(_, committed)| committed == lane)
    }

    /// Short of the headway but keeping the distance, within the limits: the cheapest such
    /// becomes the least bad. (Ranking these by their shortfall would always pick the hardest
    /// braking: a stop shortens the shortfall a little more than matching the leader's speed
    /// does.)
    pub(super) fn prefer_cheapest_keeping_distance(&self, log: &mut FailureLog) {
        let Some((badness, _, failure)) = log.least_bad else { return };
        if !failure.keeps_distance_within_limits(self.config.min_gap_m) {
            return;
        }
        if let Some(&(index, failure)) = self.cheapest(&log.keeping_distance) {
            log.least_bad = Some((badness, index, failure));
        }
    }

    /// The cheapest of `failures` by [`Self::base_cost`], ties to the lower index.
    pub(super) fn cheapest<'a>(&self, failures: &'a [(usize, Failure)]) -> Option<&'a (usize, Failure)> {
        failures.iter().min_by(|a, b| self.base_cost(a.0).total_cmp(&self.base_cost(b.0)).then(a.0.cmp(&b.0)))
    }

    /// A pair's cost without the emergency profiles' surcharge (which only orders the checks).
    pub(super) fn base_cost(&self, index: usize) -> f64 {
        let pair = self.pairs[index];
        let emergency = self.longitudinal[pair.longitudinal as usize].emergency;
        pair.cost - if emergency { self.config.weights.longitudinal * EMERGENCY_COST } else { 0.0 }
    }
}
