//! Time-indexed obstacles: every relevant predicted trajectory (hypotheses above a probability,
//! and an object's most probable one always) sampled at the plan's own stamps, so stale
//! predictions are read at the right time; objects without a usable prediction move at constant
//! velocity. The samples of all tracks live in one buffer, `steps + 1` per track.
//!
//! Read next: `lattice.rs` (which picks leaders among these tracks).

use super::FrenetPlanner;
use common::frenet::FrenetRoad;
use common::geometry::Vec2;
use common::messages::{ObjectPrediction, PredictedPoint, Predictions, TrackedObject};
use common::time::{Duration, Stamp};

/// One predicted trajectory of one object, sampled at the plan's stamps.
#[derive(Debug, Clone, Copy)]
pub(super) struct Track {
    pub(super) object_id: u32,
    pub(super) length_m: f64,
    pub(super) width_m: f64,
    /// Radius of the circle around its box, metres.
    pub(super) radius_m: f64,
    /// The object's most probable hypothesis (used to pick leaders).
    pub(super) primary: bool,
    /// In the ego's start lane and behind it at the start: a follower, whose rear-end collisions
    /// while the ego stays in its lane are not the ego's to avoid.
    pub(super) follower: bool,
}

#[derive(Debug, Clone, Copy, Default)]
pub(super) struct ObjectSample {
    pub(super) center: Vec2,
    pub(super) heading_rad: f64,
    /// Unwrapped from the plan's start s.
    pub(super) s_m: f64,
    pub(super) d_m: f64,
}

impl Track {
    fn new(object_id: u32, length_m: f64, width_m: f64, primary: bool) -> Self {
        Self { object_id, length_m, width_m, radius_m: 0.5 * length_m.hypot(width_m), primary, follower: false }
    }
}

/// What the tracks of one cycle are sampled against: the plan's start time, `s` and lane.
#[derive(Clone, Copy)]
struct TrackCycle<'a> {
    road: &'a FrenetRoad,
    now: Stamp,
    s0: f64,
    start_lane: usize,
}

impl FrenetPlanner {
    /// Samples every relevant predicted trajectory at the plan's stamps. Returns how many
    /// trajectories were dropped for non-finite values.
    pub(super) fn build_tracks(
        &mut self,
        predictions: &Predictions,
        road: &FrenetRoad,
        now: Stamp,
        s0: f64,
        start_lane: usize,
    ) -> usize {
        self.tracks.clear();
        self.samples.clear();
        let cycle = TrackCycle { road, now, s0, start_lane };
        let mut non_finite = 0;
        for prediction in &predictions.objects {
            non_finite += self.push_object_tracks(prediction, predictions.stamp, cycle);
        }
        non_finite
    }

    /// The tracks of one object: its usable hypotheses, or constant velocity when it has none.
    /// Returns how many trajectories were dropped for non-finite values.
    fn push_object_tracks(&mut self, prediction: &ObjectPrediction, stamp: Stamp, cycle: TrackCycle<'_>) -> usize {
        let object = &prediction.object;
        let (default_length, default_width) = (self.config.default_object_length_m, self.config.default_object_width_m);
        let size = |value: f64, default: f64| if value.is_finite() && value > 0.0 { value } else { default };
        let length_m = size(object.length_m, default_length);
        let width_m = size(object.width_m, default_width);
        let best = prediction
            .trajectories
            .iter()
            .map(|t| t.probability)
            .filter(|p| p.is_finite())
            .fold(f64::NEG_INFINITY, f64::max);
        let mut non_finite = 0;
        let mut primary_done = false;
        let mut sampled_any = false;
        for hypothesis in &prediction.trajectories {
            let probability = if hypothesis.probability.is_finite() { hypothesis.probability } else { best };
            let is_best = probability >= best;
            if !(probability >= self.config.min_hypothesis_probability || is_best) || hypothesis.points.is_empty() {
                continue;
            }
            let finite = hypothesis
                .points
                .iter()
                .all(|p| p.x_m.is_finite() && p.y_m.is_finite() && p.s_m.is_finite() && p.d_m.is_finite());
            if !finite {
                non_finite += 1;
                continue;
            }
            let primary = is_best && !primary_done;
            primary_done |= primary;
            sampled_any = true;
            let track = Track::new(object.id, length_m, width_m, primary);
            let mut prepared = PreparedPoints::new(&hypothesis.points, object, cycle.road, cycle.s0);
            self.push_track(track, cycle, |t| prepared.sample(t));
        }
        if !sampled_any {
            // Sizes were defaulted above; the motion must be finite.
            let moving_finite = [object.x_m, object.y_m, object.vx_mps, object.vy_mps, object.s_m, object.d_m]
                .iter()
                .all(|v| v.is_finite());
            if moving_finite {
                let track = Track::new(object.id, length_m, width_m, true);
                self.push_track(track, cycle, |t| sample_constant_velocity(object, stamp, cycle.road, cycle.s0, t));
            } else {
                non_finite += 1;
            }
        }
        non_finite
    }

    /// Samples one track at the plan's stamps and keeps it if it comes near the ego's reach.
    fn push_track(
        &mut self,
        mut track: Track,
        cycle: TrackCycle<'_>,
        mut sample_at: impl FnMut(Stamp) -> ObjectSample,
    ) {
        let TrackCycle { road, now, s0, start_lane } = cycle;
        let first = self.samples.len();
        let reach_mps = 1.2 * self.config.speed_limit_mps;
        let margin_m = 30.0 + track.length_m;
        let mut relevant = false;
        for k in 0..=self.steps {
            let t = now + Duration::from_nanos(self.dt_nanos * k as i64);
            let sample = sample_at(t);
            let ahead = sample.s_m - s0;
            relevant |= ahead >= -margin_m && ahead <= reach_mps * k as f64 * self.config.dt_s + margin_m;
            self.samples.push(sample);
        }
        if !relevant {
            self.samples.truncate(first);
            return;
        }
        let start = self.samples[first];
        // Entirely behind the ego (not overlapping it) at the start.
        let behind_m = 0.5 * (track.length_m + self.config.ego_length_m);
        track.follower = start.s_m < s0 - behind_m && road.lanes().lane_of(start.d_m) == Some(start_lane);
        self.tracks.push(track);
    }

    pub(super) fn sample(&self, track: usize, step: usize) -> ObjectSample {
        self.samples[track * (self.steps + 1) + step.min(self.steps)]
    }

    /// The object's (unwrapped) s and s-rate at `t_s` after the plan start, extrapolated at
    /// constant speed beyond the horizon.
    pub(super) fn track_s_at(&self, track: usize, t_s: f64) -> (f64, f64) {
        let dt = self.config.dt_s;
        let last = self.steps;
        let step = ((t_s / dt).floor().max(0.0) as usize).min(last - 1);
        let a = self.sample(track, step);
        let b = self.sample(track, step + 1);
        let rate = (b.s_m - a.s_m) / dt;
        (a.s_m + rate * (t_s - step as f64 * dt), rate)
    }
}

/// A predicted trajectory prepared for reading at increasing stamps: unwrapped `s` per point and
/// heading per segment computed once; linear between points, the last segment's velocity after
/// the end, the object's own velocity when there is a single point, held before the first.
struct PreparedPoints {
    stamps: Vec<Stamp>,
    centers: Vec<Vec2>,
    s_m: Vec<f64>,
    d_m: Vec<f64>,
    /// Heading of the segment starting at each point (the last repeats the previous one).
    headings_rad: Vec<f64>,
    /// Velocity and s-rate used after the last point.
    end_velocity: Vec2,
    end_s_rate: f64,
    cursor: usize,
}

impl PreparedPoints {
    fn new(points: &[PredictedPoint], object: &TrackedObject, road: &FrenetRoad, s0: f64) -> Self {
        let n = points.len();
        let mut s_m = Vec::with_capacity(n);
        let mut unwrapped = s0 + road.s_delta(s0, points[0].s_m);
        for (i, p) in points.iter().enumerate() {
            if i > 0 {
                unwrapped += road.s_delta(points[i - 1].s_m, p.s_m);
            }
            s_m.push(unwrapped);
        }
        let centers: Vec<Vec2> = points.iter().map(|p| Vec2::new(p.x_m, p.y_m)).collect();
        let mut headings_rad = Vec::with_capacity(n);
        for i in 0..n {
            let heading = if i + 1 < n {
                let delta = centers[i + 1] - centers[i];
                if delta.length_squared() > 1e-6 {
                    delta.y.atan2(delta.x)
                } else {
                    road.frame_at(points[i].s_m).heading_rad
                }
            } else if i > 0 {
                headings_rad[i - 1]
            } else {
                let speed = object.vx_mps.hypot(object.vy_mps);
                if speed > 0.1 && speed.is_finite() {
                    object.vy_mps.atan2(object.vx_mps)
                } else {
                    road.frame_at(points[i].s_m).heading_rad
                }
            };
            headings_rad.push(heading);
        }
        let span = if n >= 2 { (points[n - 1].stamp - points[n - 2].stamp).as_secs_f64() } else { 0.0 };
        let (end_velocity, end_s_rate) = if span > 0.0 {
            ((centers[n - 1] - centers[n - 2]) / span, (s_m[n - 1] - s_m[n - 2]) / span)
        } else if object.vx_mps.is_finite() && object.vy_mps.is_finite() {
            let velocity = Vec2::new(object.vx_mps, object.vy_mps);
            (velocity, velocity.length())
        } else {
            (Vec2::ZERO, 0.0)
        };
        Self {
            stamps: points.iter().map(|p| p.stamp).collect(),
            centers,
            s_m,
            d_m: points.iter().map(|p| p.d_m).collect(),
            headings_rad,
            end_velocity,
            end_s_rate,
            cursor: 0,
        }
    }

    /// The sample at `t`; calls must come with non-decreasing `t`.
    fn sample(&mut self, t: Stamp) -> ObjectSample {
        let n = self.stamps.len();
        while self.cursor + 1 < n && self.stamps[self.cursor + 1] <= t {
            self.cursor += 1;
        }
        let i = self.cursor;
        if t <= self.stamps[i] {
            // At or before the first point (or exactly on a point): hold it.
            return ObjectSample {
                center: self.centers[i],
                heading_rad: self.headings_rad[i],
                s_m: self.s_m[i],
                d_m: self.d_m[i],
            };
        }
        if i + 1 < n {
            let span = (self.stamps[i + 1] - self.stamps[i]).as_secs_f64();
            let f = if span > 0.0 { ((t - self.stamps[i]).as_secs_f64() / span).clamp(0.0, 1.0) } else { 0.0 };
            return ObjectSample {
                center: self.centers[i] + (self.centers[i + 1] - self.centers[i]) * f,
                heading_rad: self.headings_rad[i],
                s_m: self.s_m[i] + f * (self.s_m[i + 1] - self.s_m[i]),
                d_m: self.d_m[i] + f * (self.d_m[i + 1] - self.d_m[i]),
            };
        }
        let beyond = (t - self.stamps[i]).as_secs_f64();
        ObjectSample {
            center: self.centers[i] + self.end_velocity * beyond,
            heading_rad: self.headings_rad[i],
            s_m: self.s_m[i] + self.end_s_rate * beyond,
            d_m: self.d_m[i],
        }
    }
}

/// An object with no usable prediction: constant velocity from the predictions' stamp.
fn sample_constant_velocity(
    object: &TrackedObject,
    stamp: Stamp,
    road: &FrenetRoad,
    s0: f64,
    t: Stamp,
) -> ObjectSample {
    let dt = (t - stamp).as_secs_f64();
    let velocity = Vec2::new(object.vx_mps, object.vy_mps);
    let speed = velocity.length();
    let heading = if speed > 0.1 { velocity.y.atan2(velocity.x) } else { road.frame_at(object.s_m).heading_rad };
    ObjectSample {
        center: Vec2::new(object.x_m, object.y_m) + velocity * dt,
        heading_rad: heading,
        s_m: s0 + road.s_delta(s0, object.s_m) + speed * dt,
        d_m: object.d_m,
    }
}
