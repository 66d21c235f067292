//! Scoring the prediction against the world's truth ([`PredictionScorer`]).

use super::*;

/// Scores the prediction against the world's truth: the manoeuvre accuracy at the stop line and
/// the displacement errors of the most probable hypothesis at 1 s and 3 s.
#[derive(Debug, Default)]
pub struct PredictionScorer {
    labels: Vec<PathKind>,
    latest_top: BTreeMap<u32, usize>,
    pending: Vec<Pending>,
    /// Vehicles scored.
    pub scored: u64,
    /// Of which the top cluster had the true path.
    pub correct: u64,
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

/// Displacement samples per scored prediction (3 s at 0.1 s).
const SCORED_STEPS: usize = 30;

impl PredictionScorer {
    /// A scorer with the clusters' labels.
    #[must_use]
    pub fn new(labels: Vec<PathKind>) -> Self {
        Self { labels, ..Self::default() }
    }

    /// Takes in a prediction output.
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
                    let at = predictions.stamp + Duration::from_secs_f64(n as f64 * PREDICTION_STEP_S);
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

    /// Scores vehicles that entered the junction and due displacement samples after a world step.
    pub fn on_tick(&mut self, world: &IntersectionWorld) {
        for (id, kind) in &world.entered {
            self.scored += 1;
            let top = self.latest_top.get(id).and_then(|k| self.labels.get(*k));
            if top == Some(kind) {
                self.correct += 1;
            }
        }
        let now = world.now;
        let mut finished = Vec::new();
        for (index, pending) in self.pending.iter_mut().enumerate() {
            let next = pending.errors.len() + 1;
            let due = pending.start + Duration::from_secs_f64(next as f64 * PREDICTION_STEP_S);
            if due.nanos > now.nanos + 1_000 {
                continue;
            }
            match world.car_position(pending.id) {
                Some(truth) => pending.errors.push(truth.distance(pending.predicted[next - 1])),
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
        let one_s = (1.0 / PREDICTION_STEP_S).round() as usize;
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

    /// Writes the scores into the report.
    pub fn report_into(&self, report: &mut IntersectionReport) {
        report.vehicles_scored = self.scored;
        report.maneuver_accuracy = if self.scored > 0 { self.correct as f64 / self.scored as f64 } else { 0.0 };
        let mean = |sum: f64, count: u64| if count > 0 { sum / count as f64 } else { 0.0 };
        report.ade_1s_m = mean(self.sums[0], self.counts[0]);
        report.fde_1s_m = mean(self.sums[1], self.counts[0]);
        report.ade_3s_m = mean(self.sums[2], self.counts[1]);
        report.fde_3s_m = mean(self.sums[3], self.counts[1]);
        report.displacement_samples = (self.counts[0], self.counts[1]);
    }
}
