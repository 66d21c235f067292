//! Evaluation helpers for the pipeline: displacement errors of predicted trajectories against
//! ground truth (ADE and FDE at 1, 3 and 5 s), and for lane changes the lead time between the
//! first confident intent and the lane-line crossing, with precision and recall.
//!
//! Definitions. For a predicted trajectory starting at stamp `t0` and a horizon `H`: ADE(H) is
//! the mean Euclidean distance between predicted points with `t0 < t <= t0 + H` and the ground
//! truth interpolated linearly in time at the same stamps; FDE(H) is that distance at the last
//! such point. A horizon is `None` when the ground truth does not cover `t0 + H` (within half a
//! step) or no point falls in it.
//!
//! Lane changes: a *crossing* is a sample whose lane ([`common::frenet::Lanes::lane_of`]) differs
//! from the previous sample's (left when the lane index decreases). A *detection* is the first
//! sample of a run where the probability of a direction exceeds the threshold (0.8 by default).
//! A detection is a true positive when a crossing of its direction follows within
//! `max_lead_s`; a crossing is recalled when a detection of its direction precedes it within
//! `max_lead_s`, and its lead time is the crossing stamp minus the earliest such detection's.
//! [`evaluate_sustained_lane_changes`] is the stricter variant where a confident intent must hold
//! until the crossing: an early flicker that is retracted counts as a false alarm, and the lead
//! time is measured from the confident intent that is not retracted; [`intent_flips`] counts
//! changes of the most probable intent.

use crate::predictor::{Predictor, maneuver_probability, most_likely};
use common::Vec2;
use common::frenet::{FrenetRoad, Lanes};
use common::messages::{Maneuver, ObjectList, PredictedTrajectory};
use common::time::Stamp;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A ground-truth position at a time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthPoint {
    /// Time.
    pub stamp: Stamp,
    /// Position, metres (map frame).
    pub position: Vec2,
    /// Frenet `d`, metres (for lane crossings; not used by the displacement errors).
    pub d_m: f64,
}

/// ADE and FDE at 1, 3 and 5 s, metres.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DisplacementErrors {
    /// Average displacement error over the first second.
    pub ade_1s_m: Option<f64>,
    /// Final displacement error at one second.
    pub fde_1s_m: Option<f64>,
    /// Average displacement error over three seconds.
    pub ade_3s_m: Option<f64>,
    /// Final displacement error at three seconds.
    pub fde_3s_m: Option<f64>,
    /// Average displacement error over five seconds.
    pub ade_5s_m: Option<f64>,
    /// Final displacement error at five seconds.
    pub fde_5s_m: Option<f64>,
}

/// Ground truth interpolated at `stamp`, if `truth` (sorted by stamp) covers it.
#[must_use]
pub fn interpolate_truth(truth: &[TruthPoint], stamp: Stamp) -> Option<Vec2> {
    let after = truth.partition_point(|p| p.stamp < stamp);
    let next = truth.get(after)?;
    if next.stamp == stamp {
        return Some(next.position);
    }
    let previous = truth.get(after.checked_sub(1)?)?;
    let span = next.stamp.since(previous.stamp).as_secs_f64();
    if span <= 0.0 {
        return Some(next.position);
    }
    let fraction = stamp.since(previous.stamp).as_secs_f64() / span;
    Some(previous.position.lerp(next.position, fraction))
}

/// ADE and FDE over `horizon_s` of one trajectory predicted at `start`, if covered.
#[must_use]
pub fn displacement_error(
    trajectory: &PredictedTrajectory,
    start: Stamp,
    truth: &[TruthPoint],
    horizon_s: f64,
) -> Option<(f64, f64)> {
    let end = start + common::time::Duration::from_secs_f64(horizon_s);
    let mut sum = 0.0;
    let mut count = 0usize;
    let mut last = None;
    for point in trajectory.points.iter().filter(|p| p.stamp > start && p.stamp <= end) {
        let truth_position = interpolate_truth(truth, point.stamp)?;
        let error = truth_position.distance(Vec2::new(point.x_m, point.y_m));
        sum += error;
        count += 1;
        last = Some((point.stamp, error));
    }
    let (last_stamp, fde) = last?;
    // The last point must reach the horizon (within half a step of the trajectory's spacing).
    let step_s = match trajectory.points.as_slice() {
        [a, b, ..] => b.stamp.since(a.stamp).as_secs_f64(),
        _ => horizon_s,
    };
    if end.since(last_stamp).as_secs_f64() > 0.5 * step_s + 1e-9 {
        return None;
    }
    Some((sum / count as f64, fde))
}

/// ADE and FDE at 1, 3 and 5 s of one trajectory predicted at `start`.
#[must_use]
pub fn displacement_errors(trajectory: &PredictedTrajectory, start: Stamp, truth: &[TruthPoint]) -> DisplacementErrors {
    let at = |h: f64| displacement_error(trajectory, start, truth, h);
    let (one, three, five) = (at(1.0), at(3.0), at(5.0));
    DisplacementErrors {
        ade_1s_m: one.map(|e| e.0),
        fde_1s_m: one.map(|e| e.1),
        ade_3s_m: three.map(|e| e.0),
        fde_3s_m: three.map(|e| e.1),
        ade_5s_m: five.map(|e| e.0),
        fde_5s_m: five.map(|e| e.1),
    }
}

/// Accumulates ADE/FDE over many predictions: means per horizon over the covered ones.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DisplacementSummary {
    sums: [f64; 6],
    counts: [usize; 6],
}

impl DisplacementSummary {
    /// Adds one prediction's errors.
    pub fn add(&mut self, errors: &DisplacementErrors) {
        let values =
            [errors.ade_1s_m, errors.fde_1s_m, errors.ade_3s_m, errors.fde_3s_m, errors.ade_5s_m, errors.fde_5s_m];
        for (i, value) in values.iter().enumerate() {
            if let Some(v) = value.filter(|v| v.is_finite()) {
                self.sums[i] += v;
                self.counts[i] += 1;
            }
        }
    }

    /// The mean errors (None where nothing was covered).
    #[must_use]
    pub fn mean(&self) -> DisplacementErrors {
        let m = |i: usize| (self.counts[i] > 0).then(|| self.sums[i] / self.counts[i] as f64);
        DisplacementErrors {
            ade_1s_m: m(0),
            fde_1s_m: m(1),
            ade_3s_m: m(2),
            fde_3s_m: m(3),
            ade_5s_m: m(4),
            fde_5s_m: m(5),
        }
    }
}

/// One object's intent at one time, for the lane-change evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IntentSample {
    /// Time.
    pub stamp: Stamp,
    /// Probability of a lane change to the left.
    pub p_left: f64,
    /// Probability of a lane change to the right.
    pub p_right: f64,
    /// The object's actual `d`, metres.
    pub d_m: f64,
}

/// Lane-change detection scores.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LaneChangeScores {
    /// Lead time of every recalled crossing, seconds.
    pub lead_times_s: Vec<f64>,
    /// Detections followed by a crossing of their direction.
    pub true_positives: usize,
    /// Detections not followed by such a crossing.
    pub false_positives: usize,
    /// Crossings not preceded by a detection.
    pub missed: usize,
    /// Crossings in total.
    pub crossings: usize,
}

impl LaneChangeScores {
    /// True positives over all detections (1 when there were none).
    #[must_use]
    pub fn precision(&self) -> f64 {
        let detections = self.true_positives + self.false_positives;
        if detections == 0 { 1.0 } else { self.true_positives as f64 / detections as f64 }
    }

    /// Recalled crossings over all crossings (1 when there were none).
    #[must_use]
    pub fn recall(&self) -> f64 {
        if self.crossings == 0 { 1.0 } else { (self.crossings - self.missed) as f64 / self.crossings as f64 }
    }

    /// Mean lead time of the recalled crossings, seconds.
    #[must_use]
    pub fn mean_lead_time_s(&self) -> Option<f64> {
        (!self.lead_times_s.is_empty()).then(|| self.lead_times_s.iter().sum::<f64>() / self.lead_times_s.len() as f64)
    }

    /// Adds another object's scores.
    pub fn merge(&mut self, other: &LaneChangeScores) {
        self.lead_times_s.extend_from_slice(&other.lead_times_s);
        self.true_positives += other.true_positives;
        self.false_positives += other.false_positives;
        self.missed += other.missed;
        self.crossings += other.crossings;
    }
}

/// Scores one object's intent time series (sorted by stamp); see the module docs.
#[must_use]
pub fn evaluate_lane_changes(
    samples: &[IntentSample],
    lanes: Lanes,
    threshold: f64,
    max_lead_s: f64,
) -> LaneChangeScores {
    // (stamp, direction) with direction -1 left, +1 right.
    let mut crossings: Vec<(Stamp, i32)> = Vec::new();
    let mut detections: Vec<(Stamp, i32)> = Vec::new();
    let mut previous_lane = None;
    let (mut left_on, mut right_on) = (false, false);
    for sample in samples {
        let lane = lanes.lane_of(sample.d_m);
        if let (Some(before), Some(now)) = (previous_lane, lane)
            && before != now
        {
            crossings.push((sample.stamp, if now < before { -1 } else { 1 }));
        }
        if lane.is_some() {
            previous_lane = lane;
        }
        let left = sample.p_left > threshold;
        let right = sample.p_right > threshold;
        if left && !left_on {
            detections.push((sample.stamp, -1));
        }
        if right && !right_on {
            detections.push((sample.stamp, 1));
        }
        (left_on, right_on) = (left, right);
    }
    let within = |detection: Stamp, crossing: Stamp| {
        let lead = crossing.since(detection).as_secs_f64();
        (0.0..=max_lead_s).contains(&lead)
    };
    let mut scores = LaneChangeScores { crossings: crossings.len(), ..LaneChangeScores::default() };
    for (stamp, direction) in &detections {
        if crossings.iter().any(|(c, d)| d == direction && within(*stamp, *c)) {
            scores.true_positives += 1;
        } else {
            scores.false_positives += 1;
        }
    }
    for (crossing, direction) in &crossings {
        let earliest =
            detections.iter().filter(|(s, d)| d == direction && within(*s, *crossing)).map(|(s, _)| *s).min();
        match earliest {
            Some(stamp) => scores.lead_times_s.push(crossing.since(stamp).as_secs_f64()),
            None => scores.missed += 1,
        }
    }
    scores
}

/// How [`evaluate_sustained_lane_changes`] scores: a confident intent must be sustained until the
/// crossing to count.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SustainedScoring {
    /// A direction is confident above this probability (0.8).
    pub threshold: f64,
    /// A confident direction is retracted when its probability falls to this or below (0.5: it
    /// is no longer the most probable intent).
    pub retract_below: f64,
    /// A detection must precede its crossing by at most this, seconds (5).
    pub max_lead_s: f64,
    /// A retraction this close before the crossing still counts as sustained, seconds (0.2):
    /// a predictor that hands a completed change to lane keeping when the *observed* `d` crosses
    /// the line may do so a sample before the true `d` does.
    pub crossing_tolerance_s: f64,
}

impl Default for SustainedScoring {
    fn default() -> Self {
        Self { threshold: 0.8, retract_below: 0.5, max_lead_s: 5.0, crossing_tolerance_s: 0.2 }
    }
}

/// Lane-change scores where early flickers count against the detector: an *episode* of a
/// direction starts at the first sample above `threshold` and ends at the first later sample at
/// or below `retract_below`. An episode is a true positive when a crossing of its direction
/// happens within `max_lead_s` of its start and before it ends (up to `crossing_tolerance_s`
/// after its end); every other episode is a false alarm, including a confident intent that is
/// retracted before the crossing and confirmed again later. A crossing's lead time is measured
/// from the start of the earliest true-positive episode alive at it; crossings without one are
/// missed.
#[must_use]
pub fn evaluate_sustained_lane_changes(
    samples: &[IntentSample],
    lanes: Lanes,
    scoring: &SustainedScoring,
) -> LaneChangeScores {
    let mut crossings: Vec<(Stamp, i32)> = Vec::new();
    // (start, end, direction); end None while still confident at the last sample.
    let mut episodes: Vec<(Stamp, Option<Stamp>, i32)> = Vec::new();
    let mut open: [Option<usize>; 2] = [None, None];
    let mut previous_lane = None;
    for sample in samples {
        let lane = lanes.lane_of(sample.d_m);
        if let (Some(before), Some(now)) = (previous_lane, lane)
            && before != now
        {
            crossings.push((sample.stamp, if now < before { -1 } else { 1 }));
        }
        if lane.is_some() {
            previous_lane = lane;
        }
        for (slot, (probability, direction)) in [(sample.p_left, -1), (sample.p_right, 1)].into_iter().enumerate() {
            match open[slot] {
                None if probability > scoring.threshold => {
                    episodes.push((sample.stamp, None, direction));
                    open[slot] = Some(episodes.len() - 1);
                }
                Some(index) if !(probability > scoring.retract_below) => {
                    episodes[index].1 = Some(sample.stamp);
                    open[slot] = None;
                }
                _ => {}
            }
        }
    }
    let alive_at = |episode: &(Stamp, Option<Stamp>, i32), crossing: Stamp, direction: i32| {
        let (start, end, episode_direction) = *episode;
        let lead = crossing.since(start).as_secs_f64();
        let before_end = end.is_none_or(|end| crossing.since(end).as_secs_f64() <= scoring.crossing_tolerance_s);
        episode_direction == direction && (0.0..=scoring.max_lead_s).contains(&lead) && before_end
    };
    let mut scores = LaneChangeScores { crossings: crossings.len(), ..LaneChangeScores::default() };
    for episode in &episodes {
        if crossings.iter().any(|(c, d)| alive_at(episode, *c, *d)) {
            scores.true_positives += 1;
        } else {
            scores.false_positives += 1;
        }
    }
    for (crossing, direction) in &crossings {
        let earliest = episodes.iter().filter(|e| alive_at(e, *crossing, *direction)).map(|e| e.0).min();
        match earliest {
            Some(stamp) => scores.lead_times_s.push(crossing.since(stamp).as_secs_f64()),
            None => scores.missed += 1,
        }
    }
    scores
}

/// How often the most probable of (left, keep, right) changes along an object's series, where
/// keep is everything that is not a lane change (`1 - p_left - p_right`).
#[must_use]
pub fn intent_flips(samples: &[IntentSample]) -> usize {
    let arg_max = |s: &IntentSample| {
        let keep = 1.0 - s.p_left - s.p_right;
        if s.p_left > keep && s.p_left >= s.p_right {
            0
        } else if s.p_right > keep && s.p_right > s.p_left {
            2
        } else {
            1
        }
    };
    samples.windows(2).filter(|w| arg_max(&w[0]) != arg_max(&w[1])).count()
}

/// Figures of a predictor run against ground truth ([`evaluate_run`]).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RunEvaluation {
    /// Lane-change lead time, precision and recall (threshold 0.8, 5 s window).
    pub lane_changes: LaneChangeScores,
    /// The same where a detection must be sustained until the crossing
    /// ([`evaluate_sustained_lane_changes`] with [`SustainedScoring::default`]).
    pub sustained_lane_changes: LaneChangeScores,
    /// Changes of the most probable intent, summed over objects ([`intent_flips`]).
    pub intent_flips: usize,
    /// Objects seen.
    pub objects: usize,
    /// Mean ADE/FDE of each object's most probable trajectory.
    pub most_likely: DisplacementErrors,
    /// Mean of the per-prediction minimum over the object's trajectories (minADE / minFDE).
    pub best_of_all: DisplacementErrors,
    /// Number of object predictions scored for displacement.
    pub scored: usize,
    /// Cycles whose health was degraded.
    pub degraded_cycles: usize,
}

/// Runs `predictor` over `lists` and scores it against `truth` (per object id, sorted by stamp).
/// Displacement errors are computed every `score_every` cycles where the truth covers the
/// horizon; lane changes from the lane-change probabilities at every cycle.
pub fn evaluate_run(
    predictor: &mut Predictor,
    road: &FrenetRoad,
    lists: &[ObjectList],
    truth: &BTreeMap<u32, Vec<TruthPoint>>,
    score_every: usize,
) -> RunEvaluation {
    let mut intents: BTreeMap<u32, Vec<IntentSample>> = BTreeMap::new();
    let (mut most_likely_summary, mut best_summary) = (DisplacementSummary::default(), DisplacementSummary::default());
    let mut evaluation = RunEvaluation::default();
    for (cycle, list) in lists.iter().enumerate() {
        let predictions = predictor.step(list, road);
        if !predictions.health.is_nominal() {
            evaluation.degraded_cycles += 1;
        }
        for prediction in &predictions.objects {
            let Some(object_truth) = truth.get(&prediction.object.id) else { continue };
            let Some(d_m) = object_truth.iter().find(|p| p.stamp == predictions.stamp).map(|p| p.d_m) else {
                continue;
            };
            intents.entry(prediction.object.id).or_default().push(IntentSample {
                stamp: predictions.stamp,
                p_left: maneuver_probability(prediction, Maneuver::LaneChangeLeft),
                p_right: maneuver_probability(prediction, Maneuver::LaneChangeRight),
                d_m,
            });
            if score_every == 0 || cycle % score_every != 0 {
                continue;
            }
            let Some(best_trajectory) = most_likely(prediction) else { continue };
            let errors = displacement_errors(best_trajectory, predictions.stamp, object_truth);
            if errors.fde_5s_m.is_none() {
                continue;
            }
            most_likely_summary.add(&errors);
            let all: Vec<DisplacementErrors> = prediction
                .trajectories
                .iter()
                .map(|t| displacement_errors(t, predictions.stamp, object_truth))
                .collect();
            let min = |get: fn(&DisplacementErrors) -> Option<f64>| {
                all.iter().filter_map(get).fold(None, |best: Option<f64>, v| Some(best.map_or(v, |b| b.min(v))))
            };
            best_summary.add(&DisplacementErrors {
                ade_1s_m: min(|e| e.ade_1s_m),
                fde_1s_m: min(|e| e.fde_1s_m),
                ade_3s_m: min(|e| e.ade_3s_m),
                fde_3s_m: min(|e| e.fde_3s_m),
                ade_5s_m: min(|e| e.ade_5s_m),
                fde_5s_m: min(|e| e.fde_5s_m),
            });
            evaluation.scored += 1;
        }
    }
    for series in intents.values() {
        evaluation.lane_changes.merge(&evaluate_lane_changes(series, road.lanes(), 0.8, 5.0));
        let sustained = evaluate_sustained_lane_changes(series, road.lanes(), &SustainedScoring::default());
        evaluation.sustained_lane_changes.merge(&sustained);
        evaluation.intent_flips += intent_flips(series);
    }
    evaluation.objects = intents.len();
    evaluation.most_likely = most_likely_summary.mean();
    evaluation.best_of_all = best_summary.mean();
    evaluation
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::messages::{Maneuver, PredictedPoint};

    fn stamp(t_s: f64) -> Stamp {
        Stamp::from_secs_f64(t_s)
    }

    #[test]
    fn ade_and_fde_of_a_constant_offset() {
        let points: Vec<PredictedPoint> = (1..=50)
            .map(|k| {
                let t = 0.1 * k as f64;
                PredictedPoint {
                    stamp: stamp(t),
                    x_m: 10.0 * t,
                    y_m: 1.0,
                    s_m: 0.0,
                    d_m: 0.0,
                    speed_mps: 10.0,
                    sigma_m: 1.0,
                }
            })
            .collect();
        let trajectory = PredictedTrajectory { maneuver: Maneuver::KeepLane, probability: 1.0, points };
        let truth: Vec<TruthPoint> = (0..=40)
            .map(|k| TruthPoint { stamp: stamp(0.1 * k as f64), position: Vec2::new(k as f64, 0.0), d_m: 0.0 })
            .collect();
        let errors = displacement_errors(&trajectory, Stamp::ZERO, &truth);
        assert!((errors.ade_1s_m.unwrap() - 1.0).abs() < 1e-9);
        assert!((errors.fde_3s_m.unwrap() - 1.0).abs() < 1e-9);
        assert_eq!(errors.ade_5s_m, None, "truth ends at 4 s");
    }

    #[test]
    fn lead_time_precision_and_recall() {
        let lanes = Lanes::default();
        // Left change crossing d = 4 at t = 3 s; confident from t = 1.5 s; a false alarm right at 6 s.
        let samples: Vec<IntentSample> = (0..80)
            .map(|k| {
                let t = 0.1 * k as f64;
                IntentSample {
                    stamp: stamp(t),
                    p_left: if (1.5..3.5).contains(&t) { 0.9 } else { 0.05 },
                    p_right: if (6.0..6.5).contains(&t) { 0.9 } else { 0.05 },
                    d_m: if t < 3.0 { 5.0 } else { 3.0 },
                }
            })
            .collect();
        let scores = evaluate_lane_changes(&samples, lanes, 0.8, 5.0);
        assert_eq!(scores.crossings, 1);
        assert_eq!(scores.lead_times_s.len(), 1);
        assert!((scores.lead_times_s[0] - 1.5).abs() < 1e-6);
        assert_eq!((scores.true_positives, scores.false_positives, scores.missed), (1, 1, 0));
        assert!((scores.precision() - 0.5).abs() < 1e-12 && scores.recall() == 1.0);
    }

    #[test]
    fn a_retracted_early_flicker_is_a_false_alarm_and_does_not_set_the_lead_time() {
        let lanes = Lanes::default();
        // Left crossing at 3 s. Confident at 0.5..0.7 s (flicker, retracted to 0.3), then from 2 s on.
        let samples: Vec<IntentSample> = (0..60)
            .map(|k| {
                let t = 0.1 * k as f64;
                let flicker = (0.5..0.75).contains(&t);
                let p_left = if flicker || (2.0..4.0).contains(&t) { 0.9 } else { 0.3 };
                IntentSample { stamp: stamp(t), p_left, p_right: 0.05, d_m: if t < 3.0 { 5.0 } else { 3.0 } }
            })
            .collect();
        let loose = evaluate_lane_changes(&samples, lanes, 0.8, 5.0);
        assert_eq!((loose.true_positives, loose.false_positives), (2, 0), "the loose score counts both");
        assert!((loose.lead_times_s[0] - 2.5).abs() < 1e-6);
        let strict = evaluate_sustained_lane_changes(&samples, lanes, &SustainedScoring::default());
        assert_eq!((strict.true_positives, strict.false_positives, strict.missed), (1, 1, 0));
        assert!((strict.lead_times_s[0] - 1.0).abs() < 1e-6, "{strict:?}");
        // Retracted 0.3 s before the crossing: not sustained, the crossing is missed.
        let late_drop: Vec<IntentSample> = samples
            .iter()
            .map(|s| IntentSample { p_left: if s.stamp.as_secs_f64() > 2.65 { 0.3 } else { s.p_left }, ..*s })
            .collect();
        let strict = evaluate_sustained_lane_changes(&late_drop, lanes, &SustainedScoring::default());
        assert_eq!((strict.true_positives, strict.false_positives, strict.missed), (0, 2, 1));
        assert_eq!(intent_flips(&samples), 4);
    }
}
