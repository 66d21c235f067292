//! The intersection run's stages: the learned clustering prediction ([`train`] before the run,
//! then [`ClusterPrediction`]: `prediction::clustering::ClusterPredictor`) and the planner
//! ([`IntersectionPlanner`]): go or yield by `behavior::crossing::decide` (until committed), then
//! `trajectory::speed_profile`'s jerk-limited speed profile along the route, to a stop 1 m before
//! the stop line when yielding. The planner composes the two stage crates' decisions on the
//! junction's lane paths; the rules are theirs.

use crate::ports::{IntersectionPlan, IntersectionPlanInput};
use crate::runtime::stage_thread::Stage;
use crate::scenario::LoadedScenario;
use behavior::crossing::{CrossingDecision, CrossingQuery, SweptBox, decide};
use common::geometry::{OrientedBox, Vec2};
use common::messages::{ObjectList, Predictions};
use prediction::clustering::{
    ClusterPredictor, ClusterPredictorConfig, ClusteringConfig, LabelledTrack, PrototypeModel,
};
use sim::TICK_S;
use sim::intersection::world::STOP_MARGIN_M;
use sim::intersection::{IntersectionSpec, JunctionGeometry, LanePath, PathKind, can_stop_before};
use std::collections::BTreeMap;
use std::sync::Arc;
use trajectory::speed_profile::{Leader, Profile, ProfileStart};

/// The ego's conflict zone ends this far past the junction (merges onto its exit lane), metres.
const ZONE_AFTER_M: f64 = 10.0;
/// Points per resampled training track.
const RESAMPLE_POINTS: usize = 48;
/// Fewest training tracks to learn from.
const MIN_TRAINING_TRACKS: usize = 12;

/// The learned prediction model of a junction: clusters labelled with the true path.
pub type LearnedModel = PrototypeModel<PathKind>;

/// Simulates the scenario's traffic without the ego (`sim::intersection::training_tracks`),
/// clusters the tracks and labels each cluster. Fails when there are too few tracks to learn from.
pub fn train(loaded: &LoadedScenario, geometry: &Arc<JunctionGeometry>) -> Result<LearnedModel, String> {
    let scenario = &loaded.scenario;
    let spec = scenario.intersection.as_ref().ok_or("the scenario has no intersection section")?;
    let tracks: Vec<LabelledTrack<PathKind>> =
        sim::intersection::training_tracks(spec, geometry, scenario.seed, scenario.traffic.idm, scenario.sensors)
            .into_iter()
            .map(|t| LabelledTrack { label: t.kind, points: t.points, speeds_mps: t.speeds_mps })
            .collect();
    if tracks.len() < MIN_TRAINING_TRACKS {
        return Err(format!(
            "training recorded {} tracks in {} s: too few to learn from (raise training_s or arrivals_per_min)",
            tracks.len(),
            spec.training_s.get()
        ));
    }
    let config = ClusteringConfig { resample_points: RESAMPLE_POINTS, merge_threshold_m: spec.merge_threshold_m.get() };
    PrototypeModel::fit(&tracks, &config).map_err(|e| e.to_string())
}

/// The clustering prediction as the prediction stage.
pub struct ClusterPrediction(ClusterPredictor<PathKind>);

impl ClusterPrediction {
    /// The stage for a learned model: the matcher's point noise and the hypotheses' horizon.
    #[must_use]
    pub fn new(model: Arc<LearnedModel>, sigma_m: f64, horizon_s: f64) -> Self {
        let config = ClusterPredictorConfig { sigma_m, horizon_s, ..ClusterPredictorConfig::default() };
        Self(ClusterPredictor::new(model, config))
    }
}

impl Stage for ClusterPrediction {
    type Input = ObjectList;
    type Output = Arc<Predictions>;
    fn step(&mut self, input: ObjectList) -> Arc<Predictions> {
        Arc::new(self.0.step(&input))
    }
}

/// The ego's speed profile along `path` (`trajectory::speed_profile::simulate_profile` under the
/// path's speed limits): from `start` (s, speed, acceleration), to a standing target at
/// `stop_at_m` and behind a `leader` (gap, speed) if given, for `horizon_s`.
pub fn simulate_profile(
    path: &LanePath,
    start: (f64, f64, f64),
    stop_at_m: Option<f64>,
    leader: Option<(f64, f64)>,
    horizon_s: f64,
) -> Profile {
    let (s_m, speed_mps, accel_mps2) = start;
    trajectory::speed_profile::simulate_profile(
        &|s_m: f64| path.speed_limit_at(s_m),
        &sim::intersection::world::EGO_LIMITS,
        ProfileStart { s_m, speed_mps, accel_mps2 },
        stop_at_m,
        leader.map(|(gap_m, speed_mps)| Leader { gap_m, speed_mps }),
        horizon_s,
    )
}

/// The planner stage: decides go or yield with [`decide`] (until committed), then plans the
/// jerk-limited speed profile along the route (to a stop 1 m before the stop line when yielding).
pub struct IntersectionPlanner {
    geometry: Arc<JunctionGeometry>,
    ego_length_m: f64,
    ego_width_m: f64,
    yield_probability: f64,
    margin_s: f64,
    crossing: usize,
    committed: bool,
    last_go: bool,
    swept: BTreeMap<usize, Vec<(f64, OrientedBox)>>,
}

impl IntersectionPlanner {
    /// The planner for a junction and an ego.
    #[must_use]
    pub fn new(geometry: Arc<JunctionGeometry>, spec: &IntersectionSpec, ego_length_m: f64, ego_width_m: f64) -> Self {
        Self {
            geometry,
            ego_length_m,
            ego_width_m,
            yield_probability: spec.yield_probability.get(),
            margin_s: spec.margin_s.get(),
            crossing: usize::MAX,
            committed: false,
            last_go: false,
            swept: BTreeMap::new(),
        }
    }

    /// The predictions without the objects on the ego's own approach lane moving along it (the
    /// leader, which the profile follows, and the vehicles queued behind the ego, which wait for
    /// it): they do not cross its path.
    fn without_own_lane(path: &LanePath, predictions: &Predictions) -> Predictions {
        let objects = predictions
            .objects
            .iter()
            .filter(|prediction| {
                let object = &prediction.object;
                let position = Vec2::new(object.x_m, object.y_m);
                let (along_m, distance_m) = path.project(position, 0.0, path.stop_line_s_m);
                let velocity = Vec2::new(object.vx_mps, object.vy_mps);
                let aligned = velocity.length() < 1.0
                    || velocity.dot(path.pose_at(along_m).direction()) >= 0.7 * velocity.length();
                let on_lane = distance_m <= 1.5 && along_m < path.stop_line_s_m - 0.5 && aligned;
                !on_lane
            })
            .cloned()
            .collect();
        Predictions { stamp: predictions.stamp, objects, health: predictions.health.clone() }
    }

    /// The nearest predicted object ahead on the route (within 1.5 m of it, moving along it or
    /// nearly standing): gap and speed.
    fn leader(&self, path: &LanePath, s_m: f64, predictions: &Predictions, age_s: f64) -> Option<(f64, f64)> {
        let mut best: Option<(f64, f64)> = None;
        for prediction in &predictions.objects {
            let object = &prediction.object;
            let velocity = Vec2::new(object.vx_mps, object.vy_mps);
            let position = Vec2::new(object.x_m, object.y_m) + velocity * age_s;
            let (along_m, distance_m) = path.project(position, s_m, s_m + 60.0);
            if distance_m > 1.5 || along_m <= s_m {
                continue;
            }
            let tangent = path.pose_at(along_m).direction();
            let speed = velocity.length();
            if speed >= 1.0 && velocity.dot(tangent) < 0.7 * speed {
                continue;
            }
            let gap = along_m - s_m - 0.5 * (self.ego_length_m + object.length_m);
            if best.is_none_or(|(g, _)| gap < g) {
                best = Some((gap, speed));
            }
        }
        best
    }
}

impl Stage for IntersectionPlanner {
    type Input = IntersectionPlanInput;
    type Output = Arc<IntersectionPlan>;
    fn step(&mut self, input: IntersectionPlanInput) -> Arc<IntersectionPlan> {
        if input.crossing != self.crossing {
            self.crossing = input.crossing;
            self.committed = false;
            self.last_go = false;
        }
        let geometry = Arc::clone(&self.geometry);
        let path = geometry.path(input.route);
        let (s, v, a) = (input.s_m, input.speed_mps.max(0.0), input.accel_mps2);
        let age_s = input.stamp.since(input.predictions.stamp).as_secs_f64().max(0.0);
        let leader = self.leader(path, s, &input.predictions, age_s);
        let half = 0.5 * self.ego_length_m;
        let stop_target_m = path.stop_line_s_m - STOP_MARGIN_M - half;
        let horizon_s = 10.0;
        let decision = if self.committed || s + half >= path.stop_line_s_m {
            self.committed = true;
            CrossingDecision::Go
        } else {
            let go = simulate_profile(path, (s, v, a), None, leader, horizon_s);
            let now_s = input.stamp.as_secs_f64();
            let time_of = |target: f64| go.s_m.iter().position(|x| *x >= target).map(|k| now_s + k as f64 * TICK_S);
            let (length_m, width_m) = (self.ego_length_m, self.ego_width_m);
            let footprints = self.swept.entry(input.route.index()).or_insert_with(|| {
                let mut boxes = Vec::new();
                let mut at = path.stop_line_s_m - half;
                while at <= path.box_exit_s_m + ZONE_AFTER_M + half {
                    let pose = path.pose_at(at);
                    boxes.push((at, OrientedBox::new(pose.position(), pose.heading_rad, length_m, width_m)));
                    at += 1.0;
                }
                boxes
            });
            // Each footprint is occupied while the ego's centre is within a length of it; one the
            // ego does not reach within the horizon is not part of this crossing window.
            let swept: Vec<SweptBox> = footprints
                .iter()
                .filter_map(|(at, footprint)| {
                    let enter_s = time_of(at - length_m)?;
                    let exit_s = time_of(at + length_m).unwrap_or(now_s + horizon_s);
                    Some(SweptBox { footprint: *footprint, enter_s, exit_s })
                })
                .collect();
            let others = Self::without_own_lane(path, &input.predictions);
            let query = CrossingQuery {
                swept: &swept,
                margin_s: self.margin_s,
                yield_probability: self.yield_probability,
                inflate_m: 0.3,
            };
            let decision = decide(&query, &others);
            let can_stop = can_stop_before(path, s, v, self.ego_length_m);
            let decision = if !can_stop && self.last_go { CrossingDecision::Go } else { decision };
            if decision == CrossingDecision::Go && (!can_stop || s >= stop_target_m - 0.5) {
                self.committed = true;
            }
            decision
        };
        self.last_go = decision == CrossingDecision::Go;
        let stop_at = (decision != CrossingDecision::Go).then_some(stop_target_m);
        let profile = simulate_profile(path, (s, v, a), stop_at, leader, 8.0);
        Arc::new(IntersectionPlan {
            crossing: input.crossing,
            stamp: input.stamp,
            s_m: profile.s_m,
            speed_mps: profile.speed_mps,
            accel_mps2: profile.accel_mps2,
            decision,
            committed: self.committed,
        })
    }
}
