//! The prediction stage's entry point: [`Predictor::step`] takes the latest object list and the
//! road and returns, per object, one trajectory per applicable process model with the model's
//! probability from autonomous multiple-model estimation.
//!
//! Per tracked object id the predictor keeps the previous observation and a probability per model
//! of the bank ([`PredictorConfig::models`]). Each cycle it runs every model one step (the time
//! between the two observations) from the previous observation, scores the new observation under
//! each with a diagonal Gaussian (observation noise plus the model's process noise over the step)
//! and updates `mu_i <- L_i mu_i / sum_j L_j mu_j` in the log domain. A floor
//! ([`PredictorConfig::probability_floor`]) keeps every applicable model alive so it can come
//! back when the object changes its mind. There is no mixing between models (the autonomous
//! variant), so identical models keep identical probabilities. When an object crosses into the
//! target lane of a lane change, that change is complete: its probability moves to lane keeping.
//!
//! The published probabilities fuse the estimator's with the lane-change intent filter's
//! posterior ([`IntentFusion`], on by default): the filter's evidence for left / keep / right
//! multiplies the estimator's probabilities of the lane change left / right and of the other
//! models. The built-in intent model is trained on generated traffic when the predictor is
//! built (about 10 ms; no data files).
//!
//! Robustness: objects with a non-finite or implausible field (|speed| > 150 m/s, coordinates
//! beyond 1e7 m) are skipped and counted in `health`. Slow and stopped objects are predicted like
//! any other. An object that leaves the list keeps its state for
//! [`PredictorConfig::track_timeout_s`]; when it comes back within that time after a gap longer
//! than [`PredictorConfig::max_update_gap_s`] its probabilities are kept but not updated from
//! the stale observation; after the timeout it starts afresh. A stamp that goes backwards resets
//! the object.

use crate::gnb::{Feature, GaussianNaiveBayes, GnbOptions, Intent, LaneSample};
use crate::intent::{IntentFilterConfig, PhasedIntentFilter, PhasedIntentModel};
use crate::process::{FrenetState, ModelParameters, Plan, ProcessModel, ProcessNoise, near_lane};
use crate::synthetic::{TrafficConfig, intent_training_set};
use common::frenet::FrenetRoad;
use common::gaussian::normal_log_pdf;
use common::messages::{
    Health, Maneuver, ObjectList, ObjectPrediction, PredictedPoint, PredictedTrajectory, Predictions, TrackedObject,
};
use common::{Stamp, Vec2};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Objects faster than this are treated as implausible input, m/s.
const MAX_PLAUSIBLE_SPEED_MPS: f64 = 150.0;
/// Objects farther than this from the origin are treated as implausible input, metres.
const MAX_PLAUSIBLE_COORDINATE_M: f64 = 1.0e7;
/// At most this many points per trajectory.
const MAX_POINTS: usize = 10_000;

mod config;

pub use config::*;

/// What the predictor remembers about one object.
#[derive(Debug, Clone)]
struct Track {
    stamp: Stamp,
    state: FrenetState,
    /// One probability per model of the bank; 0 for models not applicable at the last update.
    probabilities: Vec<f64>,
    /// The intent filter, when the intent is fused.
    intent: Option<PhasedIntentFilter>,
    /// The direction of a change that has crossed into its target lane and is settling there:
    /// the filter still (rightly) sees that maneuver, but the estimator has handed it to lane
    /// keeping, so the intent is not fused until the filter's belief in it falls below 1/2.
    settling: Option<Intent>,
}

/// The resolved intent fusion of a predictor.
#[derive(Debug, Clone)]
struct IntentModel {
    model: PhasedIntentModel,
    /// A filter at its prior, cloned for every new track.
    filter: PhasedIntentFilter,
    /// The model's intent prior (left, keep, right).
    prior: [f64; 3],
    weight: f64,
    /// The classifier's lane geometry: (lane width, lane-centre offset), metres.
    lane_width_m: f64,
    lane_center_offset_m: f64,
}

impl IntentModel {
    /// The classifier's view of an observation: `d` mapped from the road's lanes to the
    /// classifier's by lane index and offset (scaled by the width ratio, as is `d_dot`).
    fn sample(&self, state: &FrenetState, lanes: common::frenet::Lanes) -> LaneSample {
        let scale = self.lane_width_m / lanes.width_m;
        LaneSample {
            s_m: state.s_m,
            d_m: self.lane_center_offset_m + (state.d_m - lanes.center_d(0)) * scale,
            s_dot_mps: state.s_dot_mps,
            d_dot_mps: state.d_dot_mps * scale,
        }
    }
}

/// The intent group of a model: the lane changes their direction, every other model keep.
fn intent_group(model: ProcessModel) -> Intent {
    match model {
        ProcessModel::LaneChangeLeft => Intent::Left,
        ProcessModel::LaneChangeRight => Intent::Right,
        _ => Intent::Keep,
    }
}

/// The prediction stage. Build with [`Predictor::new`], call [`Predictor::step`] every cycle.
#[derive(Debug, Clone)]
pub struct Predictor {
    config: PredictorConfig,
    tracks: HashMap<u32, Track>,
    /// Scratch: the plans of the current cycle's object, one per model.
    plans: Vec<Option<Plan>>,
    /// Scratch: log-weights of the update.
    log_weights: Vec<f64>,
    /// Scratch: the published (fused) probabilities of the current object.
    published: Vec<f64>,
    /// The intent classifier and filter, when fused.
    intent: Option<IntentModel>,
    /// Scratch: the reference frames (unwrapped s, point, right normal) at the current object's
    /// position and trajectory points, shared by the models (see `sample_points`).
    frames: Vec<Option<ReferenceFrame>>,
}

/// The reference line's point and right normal at one (unwrapped) `s`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ReferenceFrame {
    s_m: f64,
    point: Vec2,
    normal_right: Vec2,
}

impl Default for Predictor {
    /// A predictor with [`PredictorConfig::default`].
    fn default() -> Self {
        Self::new(PredictorConfig::default()).expect("the default configuration is valid (tested)")
    }
}

impl Predictor {
    /// A predictor with the given configuration; the configuration is validated.
    pub fn new(config: PredictorConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let point_count = (config.horizon_s / config.step_s).round() as usize;
        let models = config.models.len();
        let intent = match &config.intent {
            None => None,
            Some(fusion) => {
                let filter = fusion.filter.unwrap_or_default();
                let model = match &fusion.classifier {
                    Some(classifier) => PhasedIntentModel::from_classifier(classifier, filter),
                    None => IntentFusion::builtin(&config.observation_noise, filter)?,
                };
                let (lane_width_m, lane_center_offset_m) = model.lane_geometry();
                if !(lane_width_m.is_finite() && lane_width_m > 0.0 && lane_center_offset_m.is_finite()) {
                    return Err(ConfigError::Invalid(format!(
                        "intent.classifier lane geometry {lane_width_m} m / {lane_center_offset_m} m"
                    )));
                }
                let prior = model.intent_prior();
                let filter = model.filter();
                Some(IntentModel { model, filter, prior, weight: fusion.weight, lane_width_m, lane_center_offset_m })
            }
        };
        Ok(Self {
            config,
            tracks: HashMap::new(),
            plans: vec![None; models],
            log_weights: vec![0.0; models],
            published: vec![0.0; models],
            intent,
            frames: vec![None; point_count + 1],
        })
    }

    /// The configuration in use.
    #[must_use]
    pub fn config(&self) -> &PredictorConfig {
        &self.config
    }

    /// How many objects are currently remembered.
    #[must_use]
    pub fn tracked_count(&self) -> usize {
        self.tracks.len()
    }

    /// The current model probabilities of an object (one per model of the bank, in bank order),
    /// if it is tracked.
    #[must_use]
    pub fn model_probabilities(&self, id: u32) -> Option<&[f64]> {
        self.tracks.get(&id).map(|t| t.probabilities.as_slice())
    }

    /// The intent filter's belief (left, keep, right) of an object, if it is tracked and the
    /// intent is fused.
    #[must_use]
    pub fn intent_belief(&self, id: u32) -> Option<[f64; 3]> {
        let model = &self.intent.as_ref()?.model;
        self.tracks.get(&id).and_then(|t| t.intent.as_ref()).map(|f| f.intent_belief(model))
    }

    /// Forgets every object.
    pub fn reset(&mut self) {
        self.tracks.clear();
    }

    /// One prediction cycle: updates every listed object's model probabilities and returns its
    /// predicted trajectories (probabilities finite, non-negative, summing to 1 per object).
    pub fn step(&mut self, objects: &ObjectList, road: &FrenetRoad) -> Predictions {
        let mut predictions = Predictions::default();
        self.step_into(objects, road, &mut predictions);
        predictions
    }

    /// [`Predictor::step`] writing into `out`, reusing its allocations (the object, trajectory
    /// and point vectors of the previous cycle's output): a caller that keeps one `Predictions`
    /// per buffer makes steady-state cycles allocation-free. The result equals `step`'s.
    pub fn step_into(&mut self, objects: &ObjectList, road: &FrenetRoad, out: &mut Predictions) {
        let stamp = objects.stamp;
        let mut count = 0;
        let mut skipped: Vec<u32> = Vec::new();
        let mut degenerate = 0usize;
        for object in &objects.objects {
            let Some(observed) = self.observe(object, road) else {
                skipped.push(object.id);
                continue;
            };
            if count == out.objects.len() {
                out.objects.push(ObjectPrediction { object: *object, trajectories: Vec::new() });
            }
            if !self.predict_object(object, observed, stamp, road, &mut out.objects[count]) {
                degenerate += 1;
            }
            count += 1;
        }
        out.objects.truncate(count);
        let timeout_nanos = (self.config.track_timeout_s * 1e9).round() as i64;
        self.tracks.retain(|_, track| stamp.since(track.stamp).nanos <= timeout_nanos);
        out.stamp = stamp;
        out.health = if skipped.is_empty() && degenerate == 0 {
            Health::Nominal
        } else {
            let mut reason = String::new();
            if !skipped.is_empty() {
                reason.push_str(&format!(
                    "skipped {} object(s) with non-finite or implausible fields (ids {:?})",
                    skipped.len(),
                    &skipped[..skipped.len().min(8)]
                ));
            }
            if degenerate > 0 {
                if !reason.is_empty() {
                    reason.push_str("; ");
                }
                reason.push_str(&format!("{degenerate} object(s) had degenerate model likelihoods; priors used"));
            }
            Health::degraded(reason)
        };
    }

    /// The object's Frenet state on `road`, or `None` for unusable input.
    fn observe(&self, object: &TrackedObject, road: &FrenetRoad) -> Option<FrenetState> {
        if !object.is_finite()
            || object.speed_mps() > MAX_PLAUSIBLE_SPEED_MPS
            || object.x_m.abs().max(object.y_m.abs()) > MAX_PLAUSIBLE_COORDINATE_M
        {
            return None;
        }
        let frenet = road.to_frenet(Vec2::new(object.x_m, object.y_m), Some(object.s_m))?;
        let frame = road.frame_at(frenet.s_m);
        let velocity = Vec2::new(object.vx_mps, object.vy_mps);
        // ds/dt of the reference point: the tangential speed scaled to the offset lane
        // (1 + kappa d, d to the right, kappa positive turning left) and the spline's parameter rate.
        let scale = (frame.speed_scale * (1.0 + frame.curvature_1pm * frenet.d_m)).max(0.1);
        let state = FrenetState {
            s_m: frenet.s_m,
            d_m: frenet.d_m,
            s_dot_mps: velocity.dot(frame.tangent) / scale,
            d_dot_mps: velocity.dot(frame.normal_right),
            s_ddot_mps2: 0.0,
        };
        state.is_finite().then_some(state)
    }

    /// Updates one object's track and writes its prediction into `out` (reusing its vectors).
    /// Returns false when the update was degenerate (priors used).
    fn predict_object(
        &mut self,
        object: &TrackedObject,
        mut observed: FrenetState,
        stamp: Stamp,
        road: &FrenetRoad,
        out: &mut ObjectPrediction,
    ) -> bool {
        let lanes = road.lanes();
        let config = &self.config;
        for (plan, spec) in self.plans.iter_mut().zip(&config.models) {
            *plan = spec.model.plan(&observed, lanes, &config.parameters);
        }
        let mut normal = true;
        let intent_model = self.intent.as_ref();
        let track = self.tracks.entry(object.id).or_insert_with(|| Track {
            stamp,
            state: observed,
            probabilities: Vec::new(),
            intent: intent_model.map(|m| m.filter.clone()),
            settling: None,
        });
        let dt_s = stamp.since(track.stamp).as_secs_f64();
        let fresh = track.probabilities.is_empty() || dt_s < 0.0;
        if fresh {
            set_priors(&mut track.probabilities, &config.models, &self.plans);
            track.settling = None;
            if let (Some(filter), Some(model)) = (track.intent.as_mut(), intent_model) {
                filter.reset(&model.model);
                filter.update_after(&model.model, &model.sample(&observed, lanes), 0.0);
            }
        } else if dt_s > 0.0 && dt_s <= config.max_update_gap_s {
            // Low-pass estimate of the longitudinal acceleration from successive speeds.
            let raw = (observed.s_dot_mps - track.state.s_dot_mps) / dt_s;
            let alpha = dt_s / (config.acceleration_time_constant_s + dt_s);
            observed.s_ddot_mps2 = track.state.s_ddot_mps2 + alpha * (raw - track.state.s_ddot_mps2);
            let displacement_m = road.s_delta(track.state.s_m, observed.s_m);
            if let (Some(filter), Some(model)) = (track.intent.as_mut(), intent_model) {
                let belief = filter.update_after(&model.model, &model.sample(&observed, lanes), dt_s);
                if track.settling.is_some_and(|direction| belief[direction.index()] < 0.5) {
                    track.settling = None;
                }
            }
            for (i, spec) in config.models.iter().enumerate() {
                let log_likelihood = match spec.model.plan(&track.state, lanes, &config.parameters) {
                    Some(plan) => log_likelihood(&plan, &track.state, &observed, displacement_m, dt_s, spec, config),
                    None => f64::NEG_INFINITY,
                };
                self.log_weights[i] = track.probabilities[i].ln() + log_likelihood;
            }
            if common::gaussian::normalize_log_weights(&mut self.log_weights)
                == common::gaussian::Normalization::Degenerate
            {
                normal = false;
                set_priors(&mut track.probabilities, &config.models, &self.plans);
            } else {
                track.probabilities.copy_from_slice(&self.log_weights);
                // A lane change that has crossed into its target lane is now lane keeping there.
                let before = near_lane(lanes, track.state.d_m);
                let now = near_lane(lanes, observed.d_m);
                if let (Some(before), Some(now)) = (before, now)
                    && before != now
                {
                    let completed =
                        if now < before { ProcessModel::LaneChangeLeft } else { ProcessModel::LaneChangeRight };
                    transfer_completed_change(&mut track.probabilities, &config.models, &self.plans, completed);
                    track.settling = Some(intent_group(completed));
                }
                apply_floor(&mut track.probabilities, &self.plans, config.probability_floor);
            }
        } else {
            // Same stamp (a duplicate) or a long gap: keep the probabilities, restrict them to
            // the models applicable now.
            observed.s_ddot_mps2 = if dt_s == 0.0 { track.state.s_ddot_mps2 } else { 0.0 };
            apply_floor(&mut track.probabilities, &self.plans, config.probability_floor);
        }
        track.stamp = stamp;
        track.state = observed;
        let filter = track.intent.as_ref().filter(|_| track.settling.is_none());
        publish(&mut self.published, &track.probabilities, filter, intent_model, &config.models);
        out.object = *object;
        let trajectories = &mut out.trajectories;
        let mut count = 0;
        self.frames.iter_mut().for_each(|f| *f = None);
        if let Some(reference) = self.plans.iter().flatten().next() {
            fill_reference_frames(reference, config.step_s, road, &mut self.frames);
        }
        let mut fallback = None;
        let any = self.plans.iter().any(Option::is_some);
        if !any {
            // No model of the bank applies (e.g. lane models only, object off the road): fall
            // back to constant velocity so that every object has a future.
            let model = ProcessModel::ConstantVelocity;
            fallback =
                model.plan(&observed, lanes, &config.parameters).map(|plan| (plan, ProcessNoise::default_for(model)));
        }
        let bank =
            self.plans.iter().zip(&config.models).zip(&self.published).filter_map(|((plan, spec), p)| {
                plan.as_ref().map(|plan| (*plan, spec.noise, spec.model.maneuver(), *p))
            });
        let fallback = fallback.map(|(plan, noise)| (plan, noise, Maneuver::ConstantVelocity, 1.0));
        for (plan, noise, maneuver, probability) in bank.chain(fallback) {
            if count == trajectories.len() {
                trajectories.push(PredictedTrajectory { maneuver, probability, points: Vec::new() });
            }
            let trajectory = &mut trajectories[count];
            trajectory.maneuver = maneuver;
            trajectory.probability = probability;
            sample_points(&plan, &noise, config, stamp, road, &mut self.frames, &mut trajectory.points);
            count += 1;
        }
        trajectories.truncate(count);
        normal
    }
}

/// The published probabilities: the estimator's `probabilities` times each model's intent
/// evidence `(b_g / pi_g)^weight` ([`IntentFusion`]), normalised; the estimator's alone when the
/// intent is not fused or the product degenerates.
fn publish(
    published: &mut [f64],
    probabilities: &[f64],
    filter: Option<&PhasedIntentFilter>,
    model: Option<&IntentModel>,
    models: &[ModelSpec],
) {
    published.copy_from_slice(probabilities);
    let (Some(filter), Some(model)) = (filter, model) else { return };
    if model.weight == 0.0 {
        return;
    }
    let (belief, prior) = (filter.intent_belief(&model.model), model.prior);
    let evidence = [0, 1, 2].map(|g| (belief[g] / prior[g]).powf(model.weight));
    let mut sum = 0.0;
    for ((p, mu), spec) in published.iter_mut().zip(probabilities).zip(models) {
        *p = mu * evidence[intent_group(spec.model).index()];
        sum += *p;
    }
    if sum > 0.0 && sum.is_finite() {
        published.iter_mut().for_each(|p| *p /= sum);
    } else {
        published.copy_from_slice(probabilities);
    }
}

/// Moves the probability of the `completed` lane-change models to the applicable lane-keeping
/// models (equally); nothing moves when the bank has no applicable lane-keeping model.
fn transfer_completed_change(
    probabilities: &mut [f64],
    models: &[ModelSpec],
    plans: &[Option<Plan>],
    completed: ProcessModel,
) {
    let keepers = models
        .iter()
        .zip(plans)
        .filter(|(spec, plan)| spec.model == ProcessModel::LaneKeeping && plan.is_some())
        .count();
    if keepers == 0 {
        return;
    }
    let mut moved = 0.0;
    for (p, spec) in probabilities.iter_mut().zip(models) {
        if spec.model == completed {
            moved += *p;
            *p = 0.0;
        }
    }
    for ((p, spec), plan) in probabilities.iter_mut().zip(models).zip(plans) {
        if spec.model == ProcessModel::LaneKeeping && plan.is_some() {
            *p += moved / keepers as f64;
        }
    }
}

/// Priors of the models applicable now, normalised; zero for the others.
fn set_priors(probabilities: &mut Vec<f64>, models: &[ModelSpec], plans: &[Option<Plan>]) {
    probabilities.clear();
    probabilities.extend(models.iter().zip(plans).map(|(spec, plan)| if plan.is_some() { spec.prior } else { 0.0 }));
    normalize_or_uniform(probabilities, plans);
}

/// Zeroes the models not applicable now, lifts the others to at least `floor`, renormalises.
fn apply_floor(probabilities: &mut [f64], plans: &[Option<Plan>], floor: f64) {
    for (p, plan) in probabilities.iter_mut().zip(plans) {
        *p = if plan.is_some() && p.is_finite() { p.max(floor) } else { 0.0 };
    }
    normalize_or_uniform(probabilities, plans);
}

/// Normalises to sum 1; uniform over the applicable models when nothing is left.
fn normalize_or_uniform(probabilities: &mut [f64], plans: &[Option<Plan>]) {
    let sum: f64 = probabilities.iter().sum();
    if sum > 0.0 && sum.is_finite() {
        probabilities.iter_mut().for_each(|p| *p /= sum);
        return;
    }
    let applicable = plans.iter().filter(|p| p.is_some()).count();
    for (p, plan) in probabilities.iter_mut().zip(plans) {
        *p = if plan.is_some() { 1.0 / applicable as f64 } else { 0.0 };
    }
}

/// Log-likelihood of `observed` after `dt_s` under `plan` (started at `previous`).
fn log_likelihood(
    plan: &Plan,
    previous: &FrenetState,
    observed: &FrenetState,
    displacement_m: f64,
    dt_s: f64,
    spec: &ModelSpec,
    config: &PredictorConfig,
) -> f64 {
    let predicted = plan.at(dt_s);
    let noise = &config.observation_noise;
    let (position_s, position_d) = spec.noise.position_variance_m2(dt_s);
    let (velocity_s, velocity_d) = spec.noise.velocity_variance_m2ps2(dt_s);
    // Both observations are noisy; the velocity noise also moves the predicted position.
    let var_s = 2.0 * noise.s_m.powi(2) + position_s + (noise.s_dot_mps * dt_s).powi(2);
    let var_d = 2.0 * noise.d_m.powi(2) + position_d + (noise.d_dot_mps * dt_s).powi(2);
    let var_s_dot = 2.0 * noise.s_dot_mps.powi(2) + velocity_s;
    let var_d_dot = 2.0 * noise.d_dot_mps.powi(2) + velocity_d;
    let predicted_displacement_m = predicted.s_m - previous.s_m;
    normal_log_pdf(displacement_m, predicted_displacement_m, var_s.sqrt())
        + normal_log_pdf(observed.d_m, predicted.d_m, var_d.sqrt())
        + normal_log_pdf(observed.s_dot_mps, predicted.s_dot_mps, var_s_dot.sqrt())
        + normal_log_pdf(observed.d_dot_mps, predicted.d_dot_mps, var_d_dot.sqrt())
}

/// Fills `frames` (slot k at time `k * step_s`) with the reference line's point and right normal
/// along `plan`'s longitudinal profile. Points are exact; normals come from central differences
/// of the points (the chord between the neighbours is parallel to the tangent up to
/// `O(h^2 dkappa/ds)`), exact at both ends and wherever the neighbours are closer than 5 cm.
fn fill_reference_frames(plan: &Plan, step_s: f64, road: &FrenetRoad, frames: &mut [Option<ReferenceFrame>]) {
    let Some(last) = frames.len().checked_sub(1) else { return };
    for (k, slot) in frames.iter_mut().enumerate() {
        let s_m = plan.at(k as f64 * step_s).s_m;
        *slot = Some(ReferenceFrame { s_m, point: road.to_cartesian(road.wrap_s(s_m), 0.0), normal_right: Vec2::ZERO });
    }
    for k in 0..=last {
        let (before, after) = (frames[k.saturating_sub(1)], frames[(k + 1).min(last)]);
        let (Some(before), Some(after), Some(mut here)) = (before, after, frames[k]) else { continue };
        let ds = after.s_m - before.s_m;
        let chord = after.point - before.point;
        here.normal_right = if k > 0 && k < last && ds.abs() > 0.05 && chord.length_squared() > 0.0 {
            let tangent = chord.normalize() * ds.signum();
            Vec2::new(tangent.y, -tangent.x)
        } else {
            road.frame_at(road.wrap_s(here.s_m)).normal_right
        };
        frames[k] = Some(here);
    }
}

/// Reference frames farther apart than this are not interpolated, metres.
const MAX_INTERPOLATION_SPACING_M: f64 = 2.5;

/// The reference frame at unwrapped `s_m` by linear interpolation between the cached frames, when
/// they are uniformly spaced (a constant-speed profile, the first one sampled) at most
/// [`MAX_INTERPOLATION_SPACING_M`] apart and bracket `s_m`. The chord error is below
/// `spacing^2 / (8 R)`: under 8 mm for curve radii above 100 m.
fn interpolate_frame(frames: &[Option<ReferenceFrame>], s_m: f64) -> Option<(Vec2, Vec2)> {
    let (first, last) = (frames.first().copied()??, frames.last().copied()??);
    let intervals = frames.len().checked_sub(1).filter(|n| *n > 0)?;
    let spacing = (last.s_m - first.s_m) / intervals as f64;
    if !(spacing > 0.0 && spacing <= MAX_INTERPOLATION_SPACING_M && s_m >= first.s_m && s_m <= last.s_m) {
        return None;
    }
    let index = (((s_m - first.s_m) / spacing) as usize).min(intervals - 1);
    let (a, b) = (frames[index]?, frames[index + 1]?);
    if !(a.s_m <= s_m && s_m <= b.s_m && b.s_m > a.s_m) {
        return None;
    }
    let fraction = (s_m - a.s_m) / (b.s_m - a.s_m);
    Some((a.point.lerp(b.point, fraction), a.normal_right.lerp(b.normal_right, fraction).normalize_or(a.normal_right)))
}

/// The trajectory points of a plan, with a one-sigma position uncertainty growing with time.
///
/// `frames` (slot 0 the object's own position, slot k the k-th point) caches the reference
/// frames of the first plan sampled for this object. The models that share its longitudinal
/// profile (constant velocity, lane keeping, lane changes) then need no spline evaluation; the
/// others interpolate between the cached frames where [`interpolate_frame`] allows, and evaluate
/// the road exactly elsewhere.
fn sample_points(
    plan: &Plan,
    noise: &ProcessNoise,
    config: &PredictorConfig,
    stamp: Stamp,
    road: &FrenetRoad,
    frames: &mut [Option<ReferenceFrame>],
    points: &mut Vec<PredictedPoint>,
) {
    points.clear();
    let step_nanos = (config.step_s * 1e9).round() as i64;
    let count = frames.len() - 1;
    // Open roads do not wrap; on loops most points are already in range and skip the remainder.
    let road_length_m = if road.is_closed() { road.length_m() } else { f64::INFINITY };
    let observation = &config.observation_noise;
    let base_m2 = observation.s_m.powi(2) + observation.d_m.powi(2);
    let velocity_m2ps2 = observation.s_dot_mps.powi(2) + observation.d_dot_mps.powi(2);
    points.reserve(count);
    for k in 1..=count {
        let t_s = k as f64 * config.step_s;
        let state = plan.at(t_s);
        let s_m = if (0.0..road_length_m).contains(&state.s_m) { state.s_m } else { road.wrap_s(state.s_m) };
        let position = match frames[k] {
            Some(frame) if frame.s_m == state.s_m => frame.point + frame.normal_right * state.d_m,
            Some(_) => match interpolate_frame(frames, state.s_m) {
                Some((point, normal_right)) => point + normal_right * state.d_m,
                None => road.to_cartesian(s_m, state.d_m),
            },
            None => {
                let frame = road.frame_at(s_m);
                frames[k] =
                    Some(ReferenceFrame { s_m: state.s_m, point: frame.point, normal_right: frame.normal_right });
                frame.point + frame.normal_right * state.d_m
            }
        };
        let (position_s, position_d) = noise.position_variance_m2(t_s);
        let sigma_m = (base_m2 + velocity_m2ps2 * t_s * t_s + position_s + position_d).sqrt();
        points.push(PredictedPoint {
            stamp: Stamp::from_nanos(stamp.nanos.saturating_add(step_nanos.saturating_mul(k as i64))),
            x_m: position.x,
            y_m: position.y,
            s_m,
            d_m: state.d_m,
            speed_mps: state.s_dot_mps.abs(),
            sigma_m,
        });
    }
}

/// The total probability of one maneuver in an object's prediction (several models may share a
/// label, e.g. both kinematic fallbacks are `ConstantVelocity`).
#[must_use]
pub fn maneuver_probability(prediction: &ObjectPrediction, maneuver: Maneuver) -> f64 {
    prediction.trajectories.iter().filter(|t| t.maneuver == maneuver).map(|t| t.probability).sum()
}

/// The most probable trajectory of an object, if it has any.
#[must_use]
pub fn most_likely(prediction: &ObjectPrediction) -> Option<&PredictedTrajectory> {
    prediction.trajectories.iter().max_by(|a, b| a.probability.total_cmp(&b.probability))
}
