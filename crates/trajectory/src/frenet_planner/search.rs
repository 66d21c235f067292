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
        let mut chosen = self.check_cheapest_first(context, &mut order, &mut deferred, &mut log);
        if chosen.is_none() {
            chosen = self.check_braking(context, &mut order, deferred, &mut log);
        }
        self.order = order.into_vec();
        if chosen.is_none() {
            self.prefer_cheapest_keeping_distance(&mut log);
        }
        let least_bad = log.least_bad;
        self.keeping_distance = log.keeping_distance;
        (chosen, least_bad)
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
