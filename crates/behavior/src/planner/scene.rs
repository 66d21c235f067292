//! The scene: every usable predicted hypothesis sampled on the planner's time grid (one track per
//! hypothesis), and the queries on it (a lane's leader and follower at a grid time).
//!
//! Predictions are advanced from their stamp to the decision's (interpolating the predicted points
//! by their stamps, constant speed beyond them); objects with a non-finite s or d are dropped and
//! other non-finite fields replaced conservatively, each reported as a problem.

use super::frame::{CheckedInput, Frame, Grid};
use super::road::{footprint_mask, s_delta, wrap};
use crate::config::PlannerConfig;
use common::frenet::Lanes;
use common::messages::{ObjectPrediction, PredictedTrajectory, Predictions, TrackedObject};
use common::time::Stamp;

/// One predicted object on the planner's time grid.
#[derive(Debug, Clone, Copy)]
pub(super) struct TrackInfo {
    pub(super) id: u32,
    pub(super) half_length_m: f64,
}

#[derive(Debug, Clone, Copy, Default)]
pub(super) struct TrackSample {
    pub(super) s_m: f64,
    pub(super) speed_mps: f64,
    pub(super) lanes: u64,
}

/// Predicted objects sampled at the grid times `k * dt`, `k = 0..=n`.
#[derive(Debug, Default)]
pub(super) struct Scene {
    pub(super) tracks: Vec<TrackInfo>,
    pub(super) samples: Vec<TrackSample>,
    pub(super) per_track: usize,
}

impl Scene {
    pub(super) fn sample(&self, track: usize, k: usize) -> &TrackSample {
        &self.samples[track * self.per_track + k]
    }
}

/// Where and how often the tracks are sampled.
struct SampleGrid {
    prediction_age_s: f64,
    samples: usize,
    dt_s: f64,
    lanes: Lanes,
    loop_length_m: Option<f64>,
}

/// Samples every usable hypothesis of every object into `scene` (reusing its buffers); the problems
/// met (objects ignored or repaired) are added to `problems`.
pub(super) fn build_scene(
    scene: &mut Scene,
    predictions: &Predictions,
    checked: &CheckedInput,
    grid: Grid,
    config: &PlannerConfig,
    problems: &mut Vec<String>,
) {
    let sample_grid = SampleGrid {
        prediction_age_s: checked.prediction_age_s,
        samples: grid.samples(),
        dt_s: grid.dt_s,
        lanes: checked.lanes,
        loop_length_m: checked.loop_length_m,
    };
    scene.tracks.clear();
    scene.samples.clear();
    scene.per_track = sample_grid.samples;
    let mut ignored: Vec<u32> = Vec::new();
    let mut repaired: Vec<u32> = Vec::new();
    for prediction in &predictions.objects {
        let object = &prediction.object;
        if !(object.s_m.is_finite() && object.d_m.is_finite()) {
            ignored.push(object.id);
            continue;
        }
        if !object.is_finite() {
            repaired.push(object.id);
        }
        let (length, width) = object_size(object, config);
        let info = TrackInfo { id: object.id, half_length_m: 0.5 * length };
        let usable: Vec<&PredictedTrajectory> = usable_hypotheses(prediction, config.min_hypothesis_probability);
        if usable.is_empty() {
            if !prediction.trajectories.is_empty() {
                repaired.push(object.id);
            }
            push_constant_speed_track(scene, info, object, width, &sample_grid);
            continue;
        }
        for hypothesis in usable {
            push_hypothesis_track(scene, info, hypothesis, predictions.stamp, width, &sample_grid);
        }
    }
    if !ignored.is_empty() {
        problems.push(format!("objects {ignored:?} have non-finite s or d and are ignored"));
    }
    if !repaired.is_empty() {
        repaired.sort_unstable();
        repaired.dedup();
        problems.push(format!("objects {repaired:?} have non-finite fields; replaced conservatively"));
    }
}

/// Length and width, the configured defaults where missing or not finite, metres.
fn object_size(object: &TrackedObject, config: &PlannerConfig) -> (f64, f64) {
    let length = if object.length_m.is_finite() && object.length_m > 0.0 {
        object.length_m
    } else {
        config.default_object_length_m
    };
    let width =
        if object.width_m.is_finite() && object.width_m > 0.0 { object.width_m } else { config.default_object_width_m };
    (length, width)
}

/// An object without a usable hypothesis: at its current speed (0 if not finite) in its lane.
fn push_constant_speed_track(
    scene: &mut Scene,
    info: TrackInfo,
    object: &TrackedObject,
    width_m: f64,
    grid: &SampleGrid,
) {
    let speed = object.speed_mps();
    let speed = if speed.is_finite() { speed } else { 0.0 };
    scene.tracks.push(info);
    for k in 0..grid.samples {
        let offset_s = grid.prediction_age_s + k as f64 * grid.dt_s;
        let s_m = wrap(object.s_m + speed * offset_s, grid.loop_length_m);
        let lanes_mask = footprint_mask(object.d_m, 0.5 * width_m, grid.lanes);
        scene.samples.push(TrackSample { s_m, speed_mps: speed, lanes: lanes_mask });
    }
}

/// One hypothesis of an object, as its own track.
fn push_hypothesis_track(
    scene: &mut Scene,
    info: TrackInfo,
    hypothesis: &PredictedTrajectory,
    prediction_stamp: Stamp,
    width_m: f64,
    grid: &SampleGrid,
) {
    scene.tracks.push(info);
    let mut cursor = 0;
    for k in 0..grid.samples {
        let offset_s = grid.prediction_age_s + k as f64 * grid.dt_s;
        let (s_m, d_m, speed) =
            sample_hypothesis(hypothesis, prediction_stamp, offset_s, &mut cursor, grid.loop_length_m);
        let lanes_mask = footprint_mask(d_m, 0.5 * width_m, grid.lanes);
        scene.samples.push(TrackSample { s_m: wrap(s_m, grid.loop_length_m), speed_mps: speed, lanes: lanes_mask });
    }
}

/// Hypotheses with finite, time-ordered points and enough probability (the most probable one if
/// none has enough).
pub(super) fn usable_hypotheses(prediction: &ObjectPrediction, min_probability: f64) -> Vec<&PredictedTrajectory> {
    let valid = |t: &&PredictedTrajectory| {
        !t.points.is_empty()
            && t.probability.is_finite()
            && t.points.iter().all(|p| p.s_m.is_finite() && p.d_m.is_finite() && p.speed_mps.is_finite())
            && t.points.windows(2).all(|w| w[0].stamp < w[1].stamp)
    };
    let mut usable: Vec<&PredictedTrajectory> =
        prediction.trajectories.iter().filter(valid).filter(|t| t.probability >= min_probability).collect();
    if usable.is_empty()
        && let Some(best) =
            prediction.trajectories.iter().filter(valid).max_by(|a, b| a.probability.total_cmp(&b.probability))
    {
        usable.push(best);
    }
    usable
}

/// (s, d, speed) of a hypothesis `offset_s` after the prediction stamp: linear between points,
/// constant speed along s beyond them.
pub(super) fn sample_hypothesis(
    hypothesis: &PredictedTrajectory,
    prediction_stamp: Stamp,
    offset_s: f64,
    cursor: &mut usize,
    loop_length_m: Option<f64>,
) -> (f64, f64, f64) {
    let points = &hypothesis.points;
    let time_of = |i: usize| points[i].stamp.since(prediction_stamp).as_secs_f64();
    let first = &points[0];
    if offset_s <= time_of(0) {
        return (first.s_m + first.speed_mps.max(0.0) * (offset_s - time_of(0)), first.d_m, first.speed_mps.max(0.0));
    }
    let last_index = points.len() - 1;
    if offset_s >= time_of(last_index) {
        let last = &points[last_index];
        return (
            last.s_m + last.speed_mps.max(0.0) * (offset_s - time_of(last_index)),
            last.d_m,
            last.speed_mps.max(0.0),
        );
    }
    while *cursor + 1 < last_index && time_of(*cursor + 1) < offset_s {
        *cursor += 1;
    }
    let (a, b) = (&points[*cursor], &points[*cursor + 1]);
    let (ta, tb) = (time_of(*cursor), time_of(*cursor + 1));
    let fraction = ((offset_s - ta) / (tb - ta)).clamp(0.0, 1.0);
    let s_m = a.s_m + fraction * s_delta(a.s_m, b.s_m, loop_length_m);
    let d_m = a.d_m + fraction * (b.d_m - a.d_m);
    let speed = (a.speed_mps + fraction * (b.speed_mps - a.speed_mps)).max(0.0);
    (s_m, d_m, speed)
}

/// The leader of `mask` at grid index `k` ahead of `s_m`: (gap, speed, id).
pub(super) fn leader(frame: &Frame<'_>, scene: &Scene, mask: u64, k: usize, s_m: f64) -> Option<(f64, f64, u32)> {
    let half_ego = 0.5 * frame.config.ego_length_m;
    let mut best: Option<(f64, f64, u32)> = None;
    for (track, info) in scene.tracks.iter().enumerate() {
        let sample = scene.sample(track, k);
        if sample.lanes & mask == 0 {
            continue;
        }
        let delta = s_delta(s_m, sample.s_m, frame.loop_length_m);
        if delta <= 0.0 {
            continue;
        }
        let gap = delta - info.half_length_m - half_ego;
        if best.is_none_or(|(g, _, _)| gap < g) {
            best = Some((gap, sample.speed_mps, info.id));
        }
    }
    best
}

/// The nearest vehicle of `mask` at grid index `k` behind `s_m`: (gap, speed, id).
pub(super) fn follower(frame: &Frame<'_>, scene: &Scene, mask: u64, k: usize, s_m: f64) -> Option<(f64, f64, u32)> {
    let half_ego = 0.5 * frame.config.ego_length_m;
    let mut best: Option<(f64, f64, u32)> = None;
    for (track, info) in scene.tracks.iter().enumerate() {
        let sample = scene.sample(track, k);
        if sample.lanes & mask == 0 {
            continue;
        }
        let delta = s_delta(s_m, sample.s_m, frame.loop_length_m);
        if delta > 0.0 {
            continue;
        }
        let gap = -delta - info.half_length_m - half_ego;
        if best.is_none_or(|(g, _, _)| gap < g) {
            best = Some((gap, sample.speed_mps, info.id));
        }
    }
    best
}
