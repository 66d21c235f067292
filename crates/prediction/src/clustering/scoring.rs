//! Scoring a prototype prediction against the truth ([`PredictionScorer`]): the manoeuvre
//! accuracy when a vehicle commits (its top cluster's label against its true label), and the
//! displacement errors of the most probable hypothesis at 1 s and 3 s (ADE/FDE).

use common::Vec2;
use common::messages::{Maneuver, Predictions};
use common::time::{Duration, Stamp};
use std::collections::BTreeMap;

/// Displacement samples per scored prediction (3 s at 0.1 s).
const SCORED_STEPS: usize = 30;
/// Time between displacement samples, seconds.
const SCORE_STEP_S: f64 = 0.1;

/// The scores so far.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PredictionScores {
    /// Vehicles whose manoeuvre was scored.
    pub vehicles_scored: u64,
    /// Fraction of them whose top cluster had their true label.
    pub maneuver_accuracy: f64,
    /// Mean displacement error over the first second, metres.
    pub ade_1s_m: f64,
    /// Displacement error at 1 s, metres.
    pub fde_1s_m: f64,
    /// Mean displacement error over 3 s, metres.
    pub ade_3s_m: f64,
    /// Displacement error at 3 s, metres.
    pub fde_3s_m: f64,
    /// Predictions scored at 1 s and at 3 s.
    pub displacement_samples: (u64, u64),
}

/// Scores predictions whose hypotheses are prototypes (`Maneuver::Prototype(k)`) of clusters
/// labelled `labels`.
#[derive(Debug)]
pub struct PredictionScorer<L> {
    labels: Vec<L>,
    latest_top: BTreeMap<u32, usize>,
    pending: Vec<Pending>,
    scored: u64,
    correct: u64,
    sums: [f64; 4],
    counts: [u64; 2],
}

#[derive(Debug)]
struct Pending {
    id: u32,
    start: Stamp,
    predicted: Vec<Vec2>,
    errors: Vec<f64>,
}

impl<L: PartialEq> PredictionScorer<L> {
    /// A scorer with the clusters' labels.
    #[must_use]
    pub fn new(labels: Vec<L>) -> Self {
        Self {
            labels,
            latest_top: BTreeMap::new(),
            pending: Vec::new(),
            scored: 0,
            correct: 0,
            sums: [0.0; 4],
            counts: [0; 2],
        }
    }

    /// Takes in a prediction output: remembers each object's top cluster and the top
    /// hypothesis's positions every 0.1 s for 3 s.
    pub fn on_predictions(&mut self, predictions: &Predictions) {
        for object in &predictions.objects {
            let Some(top) = object.trajectories.iter().max_by(|a, b| a.probability.total_cmp(&b.probability)) else {
                continue;
            };
            if let Maneuver::Prototype(k) = top.maneuver {
                self.latest_top.insert(object.object.id, k as usize);
            }
            let predicted = (1..=SCORED_STEPS)
                .map(|n| {
                    let at = predictions.stamp + Duration::from_secs_f64(n as f64 * SCORE_STEP_S);
                    let index = top.points.partition_point(|p| p.stamp < at).min(top.points.len().saturating_sub(1));
                    top.points.get(index).map_or(Vec2::ZERO, |p| Vec2::new(p.x_m, p.y_m))
                })
                .collect();
            self.pending.push(Pending {
                id: object.object.id,
                start: predictions.stamp,
                predicted,
                errors: Vec::new(),
            });
        }
    }

    /// After a step of the world at `now`: scores the manoeuvre of each vehicle that committed
    /// (`committed`: id and true label) and the displacement samples now due against the true
    /// positions (`truth`: `None` once a vehicle has left, which ends its pending predictions).
    pub fn on_tick(&mut self, now: Stamp, committed: &[(u32, L)], truth: impl Fn(u32) -> Option<Vec2>) {
        for (id, label) in committed {
            self.scored += 1;
            let top = self.latest_top.get(id).and_then(|k| self.labels.get(*k));
            if top == Some(label) {
                self.correct += 1;
            }
        }
        let mut finished = Vec::new();
        for (index, pending) in self.pending.iter_mut().enumerate() {
            let next = pending.errors.len() + 1;
            let due = pending.start + Duration::from_secs_f64(next as f64 * SCORE_STEP_S);
            if due.nanos > now.nanos + 1_000 {
                continue;
            }
            match truth(pending.id) {
                Some(position) => pending.errors.push(position.distance(pending.predicted[next - 1])),
                None => {
                    finished.push(index);
                    continue;
                }
            }
            if pending.errors.len() == SCORED_STEPS {
                finished.push(index);
            }
        }
        for index in finished.into_iter().rev() {
            let pending = self.pending.swap_remove(index);
            self.finish(&pending);
        }
    }

    fn finish(&mut self, pending: &Pending) {
        let one_s = (1.0 / SCORE_STEP_S).round() as usize;
        if pending.errors.len() >= one_s {
            self.sums[0] += pending.errors[..one_s].iter().sum::<f64>() / one_s as f64;
            self.sums[1] += pending.errors[one_s - 1];
            self.counts[0] += 1;
        }
        if pending.errors.len() >= SCORED_STEPS {
            self.sums[2] += pending.errors.iter().sum::<f64>() / SCORED_STEPS as f64;
            self.sums[3] += pending.errors[SCORED_STEPS - 1];
            self.counts[1] += 1;
        }
    }

    /// The scores so far (0 where nothing was scored).
    #[must_use]
    pub fn scores(&self) -> PredictionScores {
        let mean = |sum: f64, count: u64| if count > 0 { sum / count as f64 } else { 0.0 };
        PredictionScores {
            vehicles_scored: self.scored,
            maneuver_accuracy: if self.scored > 0 { self.correct as f64 / self.scored as f64 } else { 0.0 },
            ade_1s_m: mean(self.sums[0], self.counts[0]),
            fde_1s_m: mean(self.sums[1], self.counts[0]),
            ade_3s_m: mean(self.sums[2], self.counts[1]),
            fde_3s_m: mean(self.sums[3], self.counts[1]),
            displacement_samples: (self.counts[0], self.counts[1]),
        }
    }
}
