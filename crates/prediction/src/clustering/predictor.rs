//! The clustering predictor ([`ClusterPredictor`]): each object's track matched against a
//! [`PrototypeModel`]'s prototypes, the likely clusters' continuations as the hypotheses.

use super::model::{PrototypeModel, cumulative};
use super::{MatcherConfig, PrototypeMatcher, projected_arc_length};
use common::Vec2;
use common::messages::{
    Health, Maneuver, ObjectList, ObjectPrediction, PredictedPoint, PredictedTrajectory, Predictions, TrackedObject,
};
use common::time::{Duration, Stamp};
use std::collections::BTreeMap;
use std::sync::Arc;

/// The predictor's options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClusterPredictorConfig {
    /// Point noise of the matching (at least 0.05 m is used), metres.
    pub sigma_m: f64,
    /// Length of each hypothesis, seconds.
    pub horizon_s: f64,
    /// Time step of the hypotheses' points, seconds.
    pub step_s: f64,
    /// The matching uses the last this many metres of a track.
    pub match_window_m: f64,
    /// A track keeps a point only after moving this far from the last one kept, metres.
    pub track_spacing_m: f64,
}

impl Default for ClusterPredictorConfig {
    fn default() -> Self {
        Self { sigma_m: 0.6, horizon_s: 4.0, step_s: 0.1, match_window_m: 30.0, track_spacing_m: 0.5 }
    }
}

struct Track {
    points: Vec<Vec2>,
    last_seen: Stamp,
}

/// Per object: its track so far (a point per `track_spacing_m` of travel), the belief over the
/// learned clusters from the track's last `match_window_m` ([`PrototypeMatcher`]), and for each
/// cluster with at least 2 % (at most four, renormalised to sum to 1) the prototype's
/// continuation from the object, timed by the cluster's learned speed profile blended from the
/// object's measured speed (the difference decays with a 1.5 s time constant). A track not seen
/// for 1 s is forgotten. With one point the belief is the cluster priors gated by the distance
/// to each prototype (2 m scale).
pub struct ClusterPredictor<L> {
    model: Arc<PrototypeModel<L>>,
    matcher: PrototypeMatcher,
    config: ClusterPredictorConfig,
    tracks: BTreeMap<u32, Track>,
    belief: Vec<f64>,
    log_priors: Vec<f64>,
}

impl<L> ClusterPredictor<L> {
    /// The predictor for a learned model.
    #[must_use]
    pub fn new(model: Arc<PrototypeModel<L>>, config: ClusterPredictorConfig) -> Self {
        let matcher = PrototypeMatcher::new(
            &model.clustering,
            MatcherConfig { compare_points: 40, sigma_m: config.sigma_m.max(0.05) },
        );
        let total: usize = model.clustering.clusters.iter().map(|c| c.members.len()).sum();
        let log_priors =
            model.clustering.clusters.iter().map(|c| (c.members.len() as f64 / total.max(1) as f64).ln()).collect();
        Self { model, matcher, config, tracks: BTreeMap::new(), belief: Vec::new(), log_priors }
    }

    fn hypothesis(
        &self,
        k: usize,
        partial: &[Vec2],
        object: &TrackedObject,
        stamp: Stamp,
        probability: f64,
    ) -> PredictedTrajectory {
        let continuation = self.matcher.continuation(k, partial);
        let arcs = cumulative(&continuation);
        let length_m = arcs.last().copied().unwrap_or(0.0);
        let start_arc_m =
            self.matcher.prototype(k).map_or(0.0, |p| projected_arc_length(p, partial[partial.len() - 1]));
        let speed_now = object.speed_mps();
        let offset = speed_now - self.model.speed_at(k, start_arc_m);
        let step_s = self.config.step_s;
        let steps = (self.config.horizon_s / step_s).round() as usize;
        let mut points = Vec::with_capacity(steps + 1);
        let mut along_m = 0.0;
        for n in 0..=steps {
            let t_s = n as f64 * step_s;
            let speed_mps = (self.model.speed_at(k, start_arc_m + along_m) + offset * (-t_s / 1.5).exp()).max(0.0);
            let position = point_along(&continuation, &arcs, along_m);
            points.push(PredictedPoint {
                stamp: stamp + Duration::from_secs_f64(t_s),
                x_m: position.x,
                y_m: position.y,
                s_m: along_m,
                d_m: 0.0,
                speed_mps,
                sigma_m: 0.3 + 0.5 * t_s,
            });
            if along_m >= length_m {
                break;
            }
            along_m = (along_m + speed_mps * step_s).min(length_m);
        }
        PredictedTrajectory { maneuver: Maneuver::Prototype(k as u32), probability, points }
    }

    /// Predicts every finite object of `input`; the hypotheses' probabilities sum to 1 per
    /// object. Degraded health when the model has no clusters.
    pub fn step(&mut self, input: &ObjectList) -> Predictions {
        let forget_before = Stamp::from_nanos(input.stamp.nanos - 1_000_000_000);
        self.tracks.retain(|_, track| track.last_seen >= forget_before);
        let spacing_m = self.config.track_spacing_m;
        let window = (self.config.match_window_m / spacing_m) as usize;
        let mut objects = Vec::with_capacity(input.objects.len());
        for object in input.objects.iter().filter(|o| o.is_finite()) {
            let position = Vec2::new(object.x_m, object.y_m);
            let track =
                self.tracks.entry(object.id).or_insert_with(|| Track { points: Vec::new(), last_seen: input.stamp });
            track.last_seen = input.stamp;
            if track.points.last().is_none_or(|last| last.distance(position) >= spacing_m) {
                track.points.push(position);
            }
            // The recent part of the track: the manoeuvre shows there, and the matching does not
            // depend on where the track began.
            let recent = track.points.len().saturating_sub(window);
            let mut partial = track.points[recent..].to_vec();
            if partial.last().is_some_and(|last| *last != position) {
                partial.push(position);
            }
            if partial.len() >= 2 {
                self.matcher.belief_into(&partial, &mut self.belief);
            } else {
                // One point: the priors, gated by the distance to each prototype.
                self.belief.clear();
                for (k, log_prior) in self.log_priors.iter().enumerate() {
                    let distance_m = self.matcher.prototype(k).map_or(f64::INFINITY, |p| {
                        p.iter().map(|q| q.distance(position)).fold(f64::INFINITY, f64::min)
                    });
                    self.belief.push(log_prior - 0.5 * (distance_m / 2.0).powi(2));
                }
                common::gaussian::normalize_log_weights(&mut self.belief);
            }
            let mut ranked: Vec<(usize, f64)> =
                self.belief.iter().copied().enumerate().filter(|(_, p)| p.is_finite()).collect();
            ranked.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            let mut kept: Vec<(usize, f64)> = ranked.iter().copied().filter(|(_, p)| *p >= 0.02).take(4).collect();
            if kept.is_empty() {
                kept = ranked.into_iter().take(1).map(|(k, _)| (k, 1.0)).collect();
            }
            let total: f64 = kept.iter().map(|(_, p)| p).sum();
            let trajectories = kept
                .iter()
                .map(|(k, p)| {
                    let probability = if total > 0.0 { p / total } else { 1.0 / kept.len() as f64 };
                    self.hypothesis(*k, &partial, object, input.stamp, probability)
                })
                .collect();
            objects.push(ObjectPrediction { object: *object, trajectories });
        }
        let health = if self.model.clustering.clusters.is_empty() {
            Health::degraded("no clusters learned")
        } else {
            Health::Nominal
        };
        Predictions { stamp: input.stamp, objects, health }
    }
}

/// The point `along_m` along a polyline with arc lengths `arcs` (clamped to its ends).
fn point_along(points: &[Vec2], arcs: &[f64], along_m: f64) -> Vec2 {
    if points.is_empty() {
        return Vec2::ZERO;
    }
    let after = arcs.partition_point(|a| *a < along_m);
    if after == 0 {
        return points[0];
    }
    if after >= points.len() {
        return points[points.len() - 1];
    }
    let span = arcs[after] - arcs[after - 1];
    let f = if span > 0.0 { (along_m - arcs[after - 1]) / span } else { 0.0 };
    points[after - 1].lerp(points[after], f)
}
