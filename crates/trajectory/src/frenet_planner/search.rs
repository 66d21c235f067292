//! The lazy checks: the pairs are taken cheapest first from a binary heap (built in linear time;
//! usually one or a few are taken, so a full sort would be wasted) and checked until one passes
//! or `max_checked` is spent; a lateral or longitudinal candidate that failed with several
//! partners is skipped from then on. Then the braking fallback (`fallback.rs`).
//!
//! Read next: `feasibility.rs` (the checks) and `fallback.rs`.

use super::FrenetPlanner;
use super::fallback::{Failure, FailureLog};
use super::feasibility::Context;
use std::collections::BinaryHeap;

/// After this many failed pairs a lateral or longitudinal candidate is not checked again.
const MAX_FAILURES_PER_CANDIDATE: u8 = 3;

/// A pair's place in the check order: cheapest first (a reversed order for the max-heap), ties by
/// index so that the order is deterministic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Ranked {
    pub(super) cost: f64,
    pub(super) index: u32,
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

impl FrenetPlanner {
    /// Checks the pairs in cost order, then braking. Returns the first pair that passes, and
    /// the least bad failure (the cheapest one that keeps the distance, when there is one).
    pub(super) fn search(&mut self, context: &Context<'_>) -> (Option<usize>, Option<(f64, usize, Failure)>) {
        let mut order = std::mem::take(&mut self.order);
        order.clear();
        order
            .extend(self.pairs.iter().enumerate().map(|(index, pair)| Ranked { cost: pair.cost, index: index as u32 }));
        let mut order = BinaryHeap::from(order);
        let mut log = FailureLog::new(std::mem::take(&mut self.keeping_distance), self.config.min_gap_m);
        self.reset_failure_counts();
        let mut deferred: Vec<Ranked> = Vec::new();
        let chosen = match self.check_cheapest_first(context, &mut order, &mut deferred, &mut log) {
            None => {
                let braking = self.check_braking(context, &mut order, deferred, &mut log);
                if braking.is_none() {
                    self.prefer_cheapest_keeping_distance(&mut log);
                }
                braking
            }
            Some(index) if self.is_unasked(context, index) => {
                self.brake_rather_than_swerve(context, index, &mut order, deferred, &mut log)
            }
            Some(index) => Some(index),
        };
        self.order = order.into_vec();
        let least_bad = log.least_bad;
        self.keeping_distance = log.keeping_distance;
        (chosen, least_bad)
    }

    /// Whether a pair ends in a lane nobody asked for: neither the decision's nor the start lane
    /// nor the lane a change under way is committed to (an evasive move of the planner's own).
    fn is_unasked(&self, context: &Context<'_>, index: usize) -> bool {
        let lane = self.lateral[self.pairs[index].lateral as usize].lane;
        lane != context.target_lane
            && lane != context.start_lane
            && self.lateral_commitment.is_none_or(|(_, committed)| committed != lane)
    }

    /// A pair in an unasked lane (`swerve`) passed: braking in the start lane is checked first,
    /// and taken when it passes or keeps `min_gap_m` within the limits (`None` then, with that
    /// braking as the least bad in `log`). An evasive lane change the decision did not ask for
    /// is the last resort, not the first answer to a short headway: taken at once, it swerved
    /// across lanes (two lanes on a three-lane road when the next one failed too) whenever the
    /// leader braked, and back when braking passed again, and into lanes behavior had not vetted
    /// for their traffic (the other side from the change it was preparing). Of the brakes that
    /// keep the distance, behind a moving vehicle the cheapest is taken (its time gap recovers
    /// as it drives on), behind a standing one the one that stops farthest back: the room to a
    /// standing car is what the pull-out round it needs (taking the cheapest, which rolls on
    /// closest, the car came to rest 3.5 m behind it, stopped-vehicle seed 99, and stood there).
    fn brake_rather_than_swerve(
        &mut self,
        context: &Context<'_>,
        swerve: usize,
        order: &mut BinaryHeap<Ranked>,
        deferred: Vec<Ranked>,
        log: &mut FailureLog,
    ) -> Option<usize> {
        let mut braking_log = FailureLog::new(Vec::new(), self.config.min_gap_m);
        if let Some(braking) = self.check_braking(context, order, deferred, &mut braking_log) {
            return Some(braking);
        }
        let keeping = &braking_log.keeping_distance;
        let behind_standing = keeping.iter().any(|&(_, failure)| match failure {
            Failure::Headway { step, object_id, .. } => self.is_standing(object_id, step),
            _ => false,
        });
        let closest = |failure: &Failure| match *failure {
            Failure::Headway { closest_m, .. } => closest_m,
            _ => 0.0,
        };
        let best = if behind_standing {
            keeping.iter().max_by(|a, b| closest(&a.1).total_cmp(&closest(&b.1)).then(b.0.cmp(&a.0)))
        } else {
            self.cheapest(keeping)
        };
        let Some(&(index, failure)) = best else { return Some(swerve) };
        log.least_bad = Some((failure.badness(self.steps, self.config.min_gap_m), index, failure));
        None
    }

    /// Whether object `object_id`'s most probable hypothesis stands at `step` (moves less than
    /// 0.5 m/s to the next step).
    fn is_standing(&self, object_id: u32, step: usize) -> bool {
        self.tracks.iter().position(|track| track.primary && track.object_id == object_id).is_some_and(|track| {
            let (here, next) = (self.sample(track, step), self.sample(track, step + 1));
            (next.s_m - here.s_m).abs() < 0.5 * self.config.dt_s
        })
    }

    fn reset_failure_counts(&mut self) {
        self.lateral_failures.clear();
        self.lateral_failures.resize(self.lateral.len(), 0);
        self.longitudinal_failures.clear();
        self.longitudinal_failures.resize(self.longitudinal.len(), 0);
        self.tried.clear();
        self.tried.resize(self.pairs.len(), false);
    }

    /// Pops pairs cheapest first until one passes or the budget is spent; pairs of candidates
    /// that failed too often are set aside in `deferred` (braking may still take them).
    fn check_cheapest_first(
        &mut self,
        context: &Context<'_>,
        order: &mut BinaryHeap<Ranked>,
        deferred: &mut Vec<Ranked>,
        log: &mut FailureLog,
    ) -> Option<usize> {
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
            match self.check(context, index) {
                None => return Some(index),
                Some(failure) => {
                    self.lateral_failures[pair.lateral as usize] += 1;
                    self.longitudinal_failures[pair.longitudinal as usize] += 1;
                    log.record(index, failure, self.steps);
                }
            }
        }
        None
    }
}
