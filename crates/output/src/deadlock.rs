//! The deadlock detector of a highway run: the ego standing (below [`STANDING_MPS`]) for more
//! than [`DEADLOCK_AFTER_S`] while a neighbouring lane is free for a pull-out is a deadlock, a
//! task failure (`Report::task_failure`: exit code 1 for a run, a failed seed in a sweep). The
//! runtime says each tick whether a neighbouring lane is free (`runtime/highway.rs`); this file
//! only keeps the spells.

use serde::{Deserialize, Serialize};

/// Below this speed the ego stands, m/s.
pub const STANDING_MPS: f64 = 0.1;
/// Standing longer than this with a free neighbouring lane is a deadlock, seconds.
pub const DEADLOCK_AFTER_S: f64 = 10.0;

/// The longest spell of standing with a free neighbouring lane, in the report when it was a
/// deadlock (longer than [`DEADLOCK_AFTER_S`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeadlockReport {
    /// When the spell began, seconds of simulated time.
    pub from_s: f64,
    /// How long it lasted (to the end of the run if it never ended), seconds.
    pub standing_s: f64,
}

/// The spells so far.
#[derive(Debug, Clone, Copy, Default)]
pub struct DeadlockDetector {
    since_s: Option<f64>,
    longest: Option<DeadlockReport>,
}

impl DeadlockDetector {
    /// Records one tick at `at_s`: the ego's speed and whether a neighbouring lane is free.
    pub fn record(&mut self, at_s: f64, speed_mps: f64, neighbour_free: bool) {
        if !(speed_mps < STANDING_MPS && neighbour_free) {
            self.since_s = None;
            return;
        }
        let from_s = *self.since_s.get_or_insert(at_s);
        let standing_s = at_s - from_s;
        if self.longest.is_none_or(|longest| standing_s > longest.standing_s) {
            self.longest = Some(DeadlockReport { from_s, standing_s });
        }
    }

    /// The longest spell, if it was a deadlock.
    #[must_use]
    pub fn deadlock(&self) -> Option<DeadlockReport> {
        self.longest.filter(|spell| spell.standing_s > DEADLOCK_AFTER_S)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standing_with_a_free_lane_for_more_than_ten_seconds_is_a_deadlock() {
        let mut detector = DeadlockDetector::default();
        // 8 s standing with a free lane, a blocked tick, then 10.5 s again.
        for tick in 0..400 {
            detector.record(f64::from(tick) * 0.02, 0.0, true);
        }
        detector.record(8.0, 0.0, false);
        assert_eq!(detector.deadlock(), None, "8 s is no deadlock");
        for tick in 0..=525 {
            detector.record(8.02 + f64::from(tick) * 0.02, 0.05, true);
        }
        let deadlock = detector.deadlock().expect("10.5 s is a deadlock");
        assert!((deadlock.from_s - 8.02).abs() < 1e-9 && (deadlock.standing_s - 10.5).abs() < 1e-9, "{deadlock:?}");
        // Standing in traffic with no free lane, or rolling, is none.
        let mut jammed = DeadlockDetector::default();
        for tick in 0..1000 {
            jammed.record(f64::from(tick) * 0.02, 0.0, false);
            jammed.record(f64::from(tick) * 0.02, 1.0, true);
        }
        assert_eq!(jammed.deadlock(), None);
    }

    #[test]
    fn a_deadlock_fails_the_run_and_says_when() {
        let mut report = crate::report::Report::new("stopped-vehicle", 132);
        assert_eq!(report.task_failure(), None);
        report.deadlock = Some(DeadlockReport { from_s: 103.5, standing_s: 211.5 });
        let failure = report.task_failure().expect("a deadlock is a task failure");
        assert!(failure.contains("deadlock") && failure.contains("211.5 s from 103.5 s"), "{failure}");
    }
}
