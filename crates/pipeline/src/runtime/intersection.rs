//! An intersection as a kind of run: the clustering prediction and the go/yield planner, the
//! junction's traffic and the ego following the latest plan. Localization does not run: the
//! planner gets the ego's true state on its route. The run ends when the ego completed its
//! crossings, at `max_duration_s`, on Ctrl-C or when a stage panics.

use super::stages::StackError;
use super::stages::intersection::{ClusterPrediction, IntersectionPlanner, train};
use super::{Drive, Ending, Flow, Inlets, RunOptions, RunOutcome, Sinks, Stages, run};
use crate::ports::{IntersectionPlan, IntersectionPlanInput};
use crate::scenario::LoadedScenario;
use behavior::crossing::CrossingDecision;
use common::frenet::Lanes;
use common::geometry::OrientedBox;
use common::maps::LandmarkMap;
use common::messages::{Health, Predictions, Trajectory};
use common::time::{Duration, Stamp};
use output::metrics::MotionMetrics;
use output::recording::{MapLine, StaticMap};
use output::report::Report;
use output::run_log::OwnedFrame;
use output::sections::IntersectionReport;
use prediction::clustering::PredictionScorer;
use sim::TICK_S;
use sim::intersection::{IntersectionWorld, PathKind, route_of};
use std::sync::Arc;

/// No lanes in a junction's metrics: one lane as wide as the world.
const NO_LANES: Lanes = Lanes { count: 1, width_m: 1e9 };

/// An intersection run: the junction's world, the latest predictions and plan, the outcome.
pub struct Intersection {
    world: IntersectionWorld,
    motion: MotionMetrics,
    outcome: IntersectionReport,
    scorer: PredictionScorer<PathKind>,
    speed_limit_mps: f64,
    map_lines: Vec<MapLine>,
    no_landmarks: LandmarkMap,
    predictions: Arc<Predictions>,
    plan: Option<Arc<IntersectionPlan>>,
    /// The latest plan as a trajectory on the map (for the log).
    plan_trajectory: Option<Arc<Trajectory>>,
    in_collision: bool,
}

impl Intersection {
    /// The run of `world`; `summary` carries the training figures into the report, `labels`
    /// name each cluster's path for the manoeuvre accuracy.
    #[must_use]
    pub fn new(world: IntersectionWorld, summary: IntersectionReport, labels: Vec<PathKind>) -> Self {
        Self {
            map_lines: world.geometry.outline(world.spec.approach_length_m.get()),
            speed_limit_mps: world.spec.speed_limit_mps.get(),
            world,
            motion: MotionMetrics::default(),
            outcome: summary,
            scorer: PredictionScorer::new(labels),
            no_landmarks: LandmarkMap::new(Vec::new()),
            predictions: Arc::new(Predictions {
                health: Health::degraded("no prediction yet"),
                ..Predictions::default()
            }),
            plan: None,
            plan_trajectory: None,
            in_collision: false,
        }
    }

    fn record_motion(&mut self) {
        let limit_mps = self.speed_limit_mps * 1.01;
        if let Some(ego) = self.world.ego.filter(|e| e.active) {
            self.motion.record(ego.pose.position(), TICK_S, limit_mps, 0.5e9, NO_LANES);
            let path = self.world.geometry.path(ego.route);
            if ego.speed_mps < 0.2 && ego.s_m + 0.5 * ego.length_m < path.stop_line_s_m {
                self.outcome.time_waited_s += TICK_S;
            }
        } else if let Some(ego) = self.world.ego {
            // Off the map between crossings: the tick still counts (so `max_*_at_s` stay
            // simulated times), the jump to the next start does not.
            self.motion.record(ego.pose.position(), TICK_S, limit_mps, 0.5e9, NO_LANES);
            self.motion.restart();
        }
    }

    fn record_collisions(&mut self, report: &mut Report) {
        let colliding_with = &self.world.ego_collisions();
        self.in_collision = report.record_collisions(self.world.now.as_secs_f64(), colliding_with, self.in_collision);
    }

    fn log_tick(&self, tick: u64, sinks: &mut Sinks<'_>) {
        let Some(ego) = self.world.ego.filter(|_| sinks.log.is_active()) else { return };
        if self.world.teleported {
            sinks.log.restart_motion();
        }
        let frame = sinks.log.wants_frame(tick).then(|| {
            // The plan only while the ego drives the crossing it is for.
            let current = self.plan.as_ref().is_some_and(|p| ego.active && p.crossing == ego.crossing);
            OwnedFrame::new(
                self.world.now,
                OrientedBox::new(ego.pose.position(), ego.pose.heading_rad, ego.length_m, ego.width_m),
                ego.speed_mps,
                self.world.cars.iter().map(|car| (car.id, self.world.car_box(car))).collect(),
                self.plan_trajectory.clone().filter(|_| current),
                Arc::clone(&self.predictions),
                None,
                Arc::from([]),
            )
        });
        sinks.log.tick(tick, self.world.now, ego.pose.position(), TICK_S, frame);
    }
}

impl Drive for Intersection {
    type PlanInput = IntersectionPlanInput;
    type Plan = Arc<IntersectionPlan>;

    fn now(&self) -> Stamp {
        self.world.now
    }

    fn speed_limit_mps(&self) -> f64 {
        self.speed_limit_mps
    }

    fn static_map(&self) -> (StaticMap<'_>, &LandmarkMap) {
        (StaticMap::Lines(&self.map_lines), &self.no_landmarks)
    }

    fn on_predictions(&mut self, now: Stamp, predictions: Arc<Predictions>, sinks: &mut Sinks<'_>) -> Flow {
        self.scorer.on_predictions(&predictions);
        if sinks.log.is_active() {
            sinks.log.prediction(now, &predictions);
        }
        self.predictions = predictions;
        Flow::Continue
    }

    fn on_plan(&mut self, now: Stamp, plan: Arc<IntersectionPlan>, _step_us: f64, sinks: &mut Sinks<'_>) -> Flow {
        match plan.decision {
            CrossingDecision::Go => self.outcome.go_decisions += 1,
            CrossingDecision::Yield { .. } => self.outcome.yield_decisions += 1,
        }
        if sinks.log.is_active() {
            let route = route_of(&self.world.spec, plan.crossing);
            let trajectory = Arc::new(plan.on_map(self.world.geometry.path(route)));
            sinks.log.plan(now, &trajectory);
            self.plan_trajectory = Some(trajectory);
        }
        self.plan = Some(plan);
        Flow::Continue
    }

    fn submit(&mut self, now: Stamp, inlets: &mut Inlets<'_, IntersectionPlanInput, Arc<IntersectionPlan>>) {
        inlets.prediction(Duration::ZERO, || self.world.object_list());
        if let Some(ego) = self.world.ego.filter(|e| e.active) {
            let predictions = Arc::clone(&self.predictions);
            inlets.trajectory(now.since(predictions.stamp), || IntersectionPlanInput {
                stamp: now,
                crossing: ego.crossing,
                route: ego.route,
                s_m: ego.s_m,
                speed_mps: ego.speed_mps,
                accel_mps2: ego.accel_mps2,
                predictions,
            });
        }
    }

    fn advance(&mut self, tick: u64, sinks: &mut Sinks<'_>) -> Flow {
        let next = self.world.next_stamp();
        let ego_next = self
            .world
            .ego
            .and_then(|ego| self.plan.as_ref().filter(|plan| plan.crossing == ego.crossing))
            .and_then(|plan| plan.state_at(next));
        self.world.step(ego_next);
        let world = &self.world;
        self.scorer.on_tick(world.now, &world.entered, |id| world.car_position(id));
        if self.world.teleported {
            self.motion.restart();
        }
        self.record_motion();
        self.outcome.min_gap_m = self.outcome.min_gap_m.min(self.world.ego_min_gap_m());
        self.record_collisions(sinks.report);
        self.log_tick(tick, sinks);
        if self.world.crossing_times_s.len() >= self.outcome.crossings_required {
            self.outcome.completed = true;
            return Flow::Stop;
        }
        Flow::Continue
    }

    fn finish(mut self, ending: &Ending, report: &mut Report) {
        let outcome = &mut self.outcome;
        outcome.crossings_completed = self.world.crossing_times_s.len();
        outcome.crossing_times_s = self.world.crossing_times_s.clone();
        outcome.traffic_vehicles = self.world.spawned;
        outcome.traffic_collisions = self.world.traffic_collisions;
        if !outcome.min_gap_m.is_finite() {
            outcome.min_gap_m = -1.0;
        }
        let scores = self.scorer.scores();
        outcome.vehicles_scored = scores.vehicles_scored;
        outcome.maneuver_accuracy = scores.maneuver_accuracy;
        outcome.ade_1s_m = scores.ade_1s_m;
        outcome.fde_1s_m = scores.fde_1s_m;
        outcome.ade_3s_m = scores.ade_3s_m;
        outcome.fde_3s_m = scores.fde_3s_m;
        outcome.displacement_samples = scores.displacement_samples;
        if !outcome.completed {
            outcome.message = Some(match ending {
                Ending::StageFailed(reason) => format!("the run ended early: {reason}"),
                Ending::Interrupted => "interrupted before the crossings were completed".into(),
                Ending::Completed => format!(
                    "{} of {} crossings after {:.1} s (the time limit)",
                    outcome.crossings_completed,
                    outcome.crossings_required,
                    self.world.now.as_secs_f64()
                ),
            });
        }
        report.finish_motion(&self.motion, self.world.distance_m, self.world.starved_ticks);
        report.intersection = Some(self.outcome);
    }
}

/// Trains the model, builds the stages and runs an intersection scenario.
pub fn run_intersection_with_stack(loaded: &LoadedScenario, options: &RunOptions) -> Result<RunOutcome, StackError> {
    let scenario = &loaded.scenario;
    let spec = crate::scenario::intersection::spec_of(loaded)?;
    let world = crate::scenario::intersection::world_of(loaded)?;
    let training_start = super::wall_clock_now();
    let model =
        train(loaded, &world.geometry).map_err(|message| StackError::Config { stage: "prediction", message })?;
    let training_wall_s = training_start.elapsed().as_secs_f64();
    let summary = IntersectionReport {
        crossings_required: spec.crossings,
        training_tracks: model.tracks,
        clusters_learned: model.clustering.clusters.len(),
        cluster_purity: model.purity,
        training_wall_s,
        min_gap_m: f64::INFINITY,
        ..IntersectionReport::default()
    };
    let labels = model.labels.clone();
    let model = Arc::new(model);
    let prediction = ClusterPrediction::new(model, spec.matcher_sigma_m.get(), spec.prediction_horizon_s.get());
    let planner = IntersectionPlanner::new(
        Arc::clone(&world.geometry),
        spec,
        scenario.ego.length_m.get(),
        scenario.ego.width_m.get(),
    );
    let intersection = Intersection::new(world, summary, labels);
    Ok(run(loaded, intersection, Stages::none().prediction(prediction).trajectory(planner), options)?)
}
