//! The highway as a kind of run: the four stages on a Frenet road with traffic.
//!
//! Behavior decides on where localization says the ego is (nothing before the first estimate):
//! the estimate carried forward to now by the motion since its input. The trajectory planner
//! starts from the state the ego tracks: the point-following world is a perfect controller, and
//! a plan started from an estimate would teleport the ego by the estimate's error (see
//! ARCHITECTURE.md, "Which pose each stage sees").

use super::{Drive, Ending, Flow, Inlets, Sinks};
use crate::ports::{BehaviorOutput, BehaviorStageInput, LocalizationOutput, TrajectoryStageInput};
use crate::scenario::LoadedScenario;
use crate::scenario::{LandmarkSpec, Reference};
use common::frenet::{Closure, FrenetRoad, Lanes};
use common::geometry::Pose2;
use common::maps::LandmarkMap;
use common::messages::{BehaviorDecision, Health, PoseEstimate, Predictions, Trajectory};
use common::time::{Duration, Stamp};
use common::units::angle_diff;
use output::metrics::MotionMetrics;
use output::recording::StaticMap;
use output::report::Report;
use output::run_log::OwnedFrame;
use sim::highway::{HighwaySetup, Landmarks, World};
use sim::{TICK_S, WorldError};
use std::sync::Arc;

/// A highway run: the world, the latest stage outputs and the motion metrics.
pub struct Highway {
    world: World,
    motion: MotionMetrics,
    pose: Option<PoseEstimate>,
    /// The true pose at the input of `pose`, for carrying the estimate forward by odometry.
    pose_truth: Option<Pose2>,
    particles: Arc<[Pose2]>,
    predictions: Arc<Predictions>,
    decision: Option<BehaviorDecision>,
    plan: Option<Arc<Trajectory>>,
    /// Ground truth at the latest localization input, to score the estimate when it arrives.
    truth_at_localization: Option<Pose2>,
    in_collision: bool,
    deadlock: crate::output::deadlock::DeadlockDetector,
    stop_distance_m: Option<f64>,
    /// Whether the stack drives (`driver: Planner`) or the world does (`LaneFollow`).
    planning: bool,
}

impl Highway {
    /// The highway world of a scenario.
    pub fn new(loaded: &LoadedScenario) -> Result<Self, WorldError> {
        let world = world_of(loaded)?;
        let scenario = &loaded.scenario;
        Ok(Self {
            stop_distance_m: scenario.stop.laps.map(|laps| laps.get() * world.road.length_m()),
            planning: scenario.ego.driver == crate::scenario::EgoDriver::Planner,
            world,
            motion: MotionMetrics::default(),
            pose: None,
            pose_truth: None,
            particles: Arc::from([]),
            predictions: Arc::new(Predictions {
                health: Health::degraded("no prediction yet"),
                ..Predictions::default()
            }),
            decision: None,
            plan: None,
            truth_at_localization: None,
            in_collision: false,
            deadlock: crate::output::deadlock::DeadlockDetector::default(),
        })
    }

    /// The world (for tests and the stage adapters).
    #[must_use]
    pub fn world(&self) -> &World {
        &self.world
    }

    fn record_collisions(&mut self, report: &mut Report) {
        let colliding_with = &self.world.collisions();
        self.in_collision = report.record_collisions(self.world.now.as_secs_f64(), colliding_with, self.in_collision);
    }

    fn frame(&self) -> OwnedFrame {
        let world = &self.world;
        let vehicles = world
            .traffic
            .vehicles
            .iter()
            .filter(|v| world.road.s_delta(world.ego.s_m, v.s_m).abs() < 150.0)
            .map(|v| (v.id, world.vehicle_box(v)))
            .collect();
        OwnedFrame::new(
            world.now,
            world.ego_box(),
            world.ego.speed_mps,
            vehicles,
            self.plan.clone(),
            Arc::clone(&self.predictions),
            self.pose.clone(),
            Arc::clone(&self.particles),
        )
    }
}

impl Drive for Highway {
    type PlanInput = TrajectoryStageInput;
    type Plan = Arc<Trajectory>;

    fn now(&self) -> Stamp {
        self.world.now
    }

    fn speed_limit_mps(&self) -> f64 {
        self.world.speed_limit_mps
    }

    fn static_map(&self) -> (StaticMap<'_>, &LandmarkMap) {
        (StaticMap::Road(&self.world.road), &self.world.landmarks)
    }

    fn on_localization(&mut self, now: Stamp, output: LocalizationOutput, sinks: &mut Sinks<'_>) -> Flow {
        let pose = &output.estimate;
        let error = self.truth_at_localization.map(|truth| {
            let error_m = (pose.pose.x_m - truth.x_m).hypot(pose.pose.y_m - truth.y_m);
            (error_m, angle_diff(pose.pose.heading_rad, truth.heading_rad).abs())
        });
        if let Some((error_m, heading_error_rad)) = error {
            sinks.report.record_localization(pose.stamp.as_secs_f64(), error_m, heading_error_rad);
        }
        sinks.log.localization(now, &output.estimate, output.particles.len(), error);
        self.pose = Some(output.estimate);
        self.pose_truth = self.truth_at_localization;
        self.particles = output.particles;
        Flow::Continue
    }

    fn on_predictions(&mut self, now: Stamp, predictions: Arc<Predictions>, sinks: &mut Sinks<'_>) -> Flow {
        sinks.log.prediction(now, &predictions);
        self.predictions = predictions;
        Flow::Continue
    }

    fn on_decision(&mut self, now: Stamp, output: BehaviorOutput, sinks: &mut Sinks<'_>) -> Flow {
        sinks.report.record_decision(&output.decision);
        sinks.log.decision(now, &output.decision, output.explanation.as_ref());
        self.decision = Some(output.decision);
        Flow::Continue
    }

    fn on_plan(&mut self, now: Stamp, plan: Arc<Trajectory>, _step_us: f64, sinks: &mut Sinks<'_>) -> Flow {
        sinks.log.plan(now, &plan);
        self.plan = Some(plan);
        Flow::Continue
    }

    fn submit(&mut self, now: Stamp, inlets: &mut Inlets<'_, TrajectoryStageInput, Arc<Trajectory>>) {
        inlets.localization(Duration::ZERO, || {
            self.truth_at_localization = Some(self.world.ego.pose);
            self.world.localization_input()
        });
        if self.planning {
            inlets.prediction(Duration::ZERO, || self.world.object_list());
        }
        let estimated_ego = match (&self.pose, self.pose_truth) {
            (Some(estimate), Some(then)) if self.planning => {
                self.world.ego_state_at(dead_reckon(estimate.pose, then, self.world.ego.pose))
            }
            _ => None,
        };
        let predictions_age = now.since(self.predictions.stamp);
        if let Some(ego) = estimated_ego {
            let predictions = Arc::clone(&self.predictions);
            inlets.behavior(predictions_age, || BehaviorStageInput { ego, predictions });
        }
        if self.planning
            && let Some(decision) = self.decision.clone()
        {
            let decision_age = now.since(decision.stamp);
            inlets.trajectory(decision_age.max(predictions_age), || {
                self.world.note_plan_request(self.plan.as_deref());
                TrajectoryStageInput {
                    ego: self.world.ego_state(),
                    decision,
                    predictions: Arc::clone(&self.predictions),
                }
            });
        }
    }

    fn advance(&mut self, tick: u64, sinks: &mut Sinks<'_>) -> Flow {
        let kidnaps_before = self.world.kidnap_times_s.len();
        self.world.step(self.plan.as_deref());
        if self.world.kidnap_times_s.len() > kidnaps_before {
            self.motion.restart();
        }
        let world = &self.world;
        self.motion.record(world.ego.pose.position(), TICK_S, world.speed_limit_mps, world.ego.d_m, world.road.lanes());
        sinks.report.record_traffic_allowed_speed(world.traffic_allowed_speed_mps());
        if self.planning {
            let neighbour_free = neighbour_lane_free(world);
            self.deadlock.record(world.now.as_secs_f64(), world.ego.speed_mps, neighbour_free);
        }
        self.record_collisions(sinks.report);
        for &at_s in &self.world.kidnap_times_s[sinks.report.kidnaps.len()..] {
            sinks.report.record_kidnap(at_s);
        }
        if sinks.log.is_active() {
            let frame = sinks.log.wants_frame(tick).then(|| self.frame());
            sinks.log.tick(tick, self.world.now, self.world.ego.pose.position(), TICK_S, frame);
        }
        if self.stop_distance_m.is_some_and(|stop| self.world.distance_m >= stop) {
            return Flow::Stop;
        }
        Flow::Continue
    }

    fn finish(self, _ending: &Ending, report: &mut Report) {
        report.finish_motion(&self.motion, self.world.distance_m, self.world.starved_ticks);
        report.tracking = self.world.tracking_report();
        report.deadlock = self.deadlock.deadlock();
    }
}

/// The highway world of a scenario: the road built from its segments or loaded from its waypoint
/// file, the landmarks listed, loaded or generated.
pub fn world_of(loaded: &LoadedScenario) -> Result<World, WorldError> {
    let scenario = &loaded.scenario;
    let lanes = Lanes { count: scenario.road.lanes.get(), width_m: scenario.road.lane_width_m.get() };
    let road = match &scenario.road.reference {
        Reference::Segments(geometry) => geometry.build(lanes).map_err(|e| WorldError::Road(e.to_string()))?,
        Reference::Waypoints { file, loop_length_m } => {
            let closure = match loop_length_m {
                Some(length) => Closure::Closed { length_m: Some(length.get()) },
                None => Closure::Open,
            };
            FrenetRoad::load_waypoints(&loaded.resolve(file), closure, lanes)?
        }
    };
    let landmarks = match &scenario.landmarks {
        LandmarkSpec::None => Landmarks::Given(LandmarkMap::new(Vec::new())),
        LandmarkSpec::Inline(list) => Landmarks::Given(LandmarkMap::new(list.clone())),
        LandmarkSpec::File(file) => Landmarks::Given(LandmarkMap::load_udacity(&loaded.resolve(file))?),
        LandmarkSpec::Generated { spacing_m, offset_m } => {
            Landmarks::Generated { spacing_m: spacing_m.get(), offset_m: offset_m.get() }
        }
        LandmarkSpec::Default => Landmarks::Generated { spacing_m: 25.0, offset_m: 5.0 },
    };
    World::new(HighwaySetup {
        seed: scenario.seed,
        road,
        speed_limit_mps: scenario.road.speed_limit_mps.get(),
        landmarks,
        ego: scenario.ego,
        traffic: &scenario.traffic,
        sensors: scenario.sensors,
    })
}

/// A pull-out needs this much of the neighbouring lane free behind the ego's centre, metres
/// (a vehicle at the limit covers it in about 2 s), ...
const PULL_OUT_FREE_BEHIND_M: f64 = 40.0;
/// ... and this much ahead of it.
const PULL_OUT_FREE_AHEAD_M: f64 = 20.0;

/// Whether a lane beside the ego's has no vehicle from [`PULL_OUT_FREE_BEHIND_M`] behind the
/// ego to [`PULL_OUT_FREE_AHEAD_M`] ahead (the deadlock detector's "free for a pull-out").
fn neighbour_lane_free(world: &World) -> bool {
    let lanes = world.road.lanes();
    let Some(ego_lane) = lanes.lane_of(world.ego.d_m) else { return false };
    [lanes.left_of(ego_lane), lanes.right_of(ego_lane)].into_iter().flatten().any(|lane| {
        !world.traffic.vehicles.iter().any(|vehicle| {
            let ahead_m = world.road.s_delta(world.ego.s_m, vehicle.s_m);
            let in_lane = vehicle.lane == lane || lanes.lane_of(vehicle.d_m) == Some(lane);
            in_lane && (-PULL_OUT_FREE_BEHIND_M..=PULL_OUT_FREE_AHEAD_M).contains(&ahead_m)
        })
    })
}

/// `now` as seen from `estimate`: the motion from `then` to `now` (what odometry measures over
/// the estimate's age) applied to the estimate, i.e. the map -> odometry -> vehicle chain.
fn dead_reckon(estimate: Pose2, then: Pose2, now: Pose2) -> Pose2 {
    let moved = then.to_transform().inverse().transform_pose(&now);
    estimate.to_transform().transform_pose(&moved)
}
