//! A CommonRoad planning problem as a kind of run: the recorded obstacles replayed at the
//! scenario's step, prediction, behavior (goal-aware) and the Frenet planner on the route's
//! road, and the KS ego driven by the tracking controller with its inputs held over each step.
//! Localization does not run: the problem gives the ego's exact state. The run ends when a goal
//! state holds, when the last goal window has closed, at `max_duration_s`, on Ctrl-C or when a
//! stage panics; the ego's states are the solution.

use super::stages::StackError;
use super::stages::commonroad::{UNREACHABLE, build_commonroad_stack};
use super::{Drive, Ending, Flow, Inlets, RunOptions, RunOutcome, Sinks, run};
use crate::ports::{BehaviorOutput, BehaviorStageInput, TrajectoryStageInput};
use crate::scenario::LoadedScenario;
use common::geometry::{Pose2, Vec2};
use common::maps::{LandmarkMap, MapLine};
use common::messages::{BehaviorDecision, Health, Predictions, Trajectory};
use common::time::{Duration, Stamp};
use commonroad::{CostFunction, Solution, VehicleModel, VehicleType};
use output::metrics::MotionMetrics;
use output::recording::StaticMap;
use output::report::Report;
use output::run_log::OwnedFrame;
use output::sections::{CommonRoadReport, HorizonErrors};
use prediction::evaluation::{TruthPoint, displacement_error};
use prediction::predictor::most_likely;
use sim::TICK_S;
use sim::commonroad::{ReplaySetup, ReplayWorld, RouteRoad};
use sim::ks::KsInput;
use std::sync::Arc;
use trajectory::tracking::{BicycleParams, BicycleState, PathTracker, StanleyConfig, TrackingInput, TrackingState};

/// A CommonRoad run. See the module documentation.
pub struct CommonRoadRun {
    world: ReplayWorld,
    vehicle_type: VehicleType,
    tracker: PathTracker,
    tracking: TrackingState,
    motion: MotionMetrics,
    map_lines: Vec<MapLine>,
    no_landmarks: LandmarkMap,
    speed_limit_mps: f64,
    predictions: Arc<Predictions>,
    decision: Option<BehaviorDecision>,
    plan: Option<Arc<Trajectory>>,
    in_collision: bool,
    unreachable_steps: u64,
    distance_m: f64,
    last_position: Option<Vec2>,
    scores: PredictionScores,
}

/// The horizons of the prediction scores, seconds.
const SCORE_HORIZONS_S: [f64; 3] = [1.0, 2.0, 3.0];

/// The predictor and constant velocity scored against the recorded obstacles.
#[derive(Debug, Default)]
struct PredictionScores {
    /// Each dynamic obstacle's recorded positions.
    truth: std::collections::BTreeMap<u32, Vec<TruthPoint>>,
    /// Per horizon: samples, then the sums of ADE, FDE, CV ADE, CV FDE.
    sums: [(u64, [f64; 4]); 3],
}

impl PredictionScores {
    fn new(scenario: &commonroad::Scenario) -> Self {
        let dt_s = scenario.time_step_s;
        let truth = scenario
            .dynamic_obstacles
            .iter()
            .map(|obstacle| {
                let states = std::iter::once(&obstacle.initial_state).chain(&obstacle.trajectory);
                let points = states
                    .map(|state| TruthPoint {
                        stamp: Stamp::from_secs_f64(f64::from(state.time_step) * dt_s),
                        position: Vec2::new(state.position_m[0], state.position_m[1]),
                        d_m: 0.0,
                    })
                    .collect();
                (u32::try_from(obstacle.id).unwrap_or(u32::MAX), points)
            })
            .collect();
        Self { truth, sums: [(0, [0.0; 4]); 3] }
    }

    /// Scores every object's most probable trajectory, and constant velocity from the object's
    /// state at the same stamps.
    fn add(&mut self, predictions: &Predictions) {
        for prediction in &predictions.objects {
            let Some(truth) = self.truth.get(&prediction.object.id) else { continue };
            let Some(trajectory) = most_likely(prediction) else { continue };
            let object = prediction.object;
            let mut constant_velocity = trajectory.clone();
            for point in &mut constant_velocity.points {
                let t_s = point.stamp.since(predictions.stamp).as_secs_f64();
                point.x_m = object.x_m + object.vx_mps * t_s;
                point.y_m = object.y_m + object.vy_mps * t_s;
            }
            for (slot, horizon_s) in self.sums.iter_mut().zip(SCORE_HORIZONS_S) {
                let stack = displacement_error(trajectory, predictions.stamp, truth, horizon_s);
                let baseline = displacement_error(&constant_velocity, predictions.stamp, truth, horizon_s);
                if let (Some((ade, fde)), Some((cv_ade, cv_fde))) = (stack, baseline) {
                    slot.0 += 1;
                    for (sum, value) in slot.1.iter_mut().zip([ade, fde, cv_ade, cv_fde]) {
                        *sum += value;
                    }
                }
            }
        }
    }

    fn report(&self) -> Vec<HorizonErrors> {
        self.sums
            .iter()
            .zip(SCORE_HORIZONS_S)
            .map(|((samples, sums), horizon_s)| {
                let mean = |sum: f64| if *samples > 0 { sum / *samples as f64 } else { 0.0 };
                HorizonErrors {
                    horizon_s,
                    samples: *samples,
                    ade_m: mean(sums[0]),
                    fde_m: mean(sums[1]),
                    cv_ade_m: mean(sums[2]),
                    cv_fde_m: mean(sums[3]),
                }
            })
            .collect()
    }
}

/// The lanelets' bounds as map lines (edges), then each goal region's outline (a marking): a
/// goal shape's outline, a goal lanelet's closed outline.
fn map_lines(scenario: &commonroad::Scenario, problem: &commonroad::PlanningProblem) -> Vec<MapLine> {
    let to_vec = |points: &[[f64; 2]]| points.iter().map(|p| Vec2::new(p[0], p[1])).collect::<Vec<Vec2>>();
    let mut lines: Vec<MapLine> = scenario
        .lanelets
        .iter()
        .flat_map(|l| {
            [
                MapLine { points: to_vec(&l.left_bound), edge: true },
                MapLine { points: to_vec(&l.right_bound), edge: true },
            ]
        })
        .collect();
    let closed = |mut points: Vec<Vec2>| {
        if let Some(&first) = points.first() {
            points.push(first);
        }
        MapLine { points, edge: false }
    };
    for goal in &problem.goal_states {
        match &goal.position {
            Some(commonroad::GoalPosition::Shapes(shapes)) => {
                lines.extend(shapes.iter().map(|shape| closed(to_vec(&shape.outline(24)))));
            }
            Some(commonroad::GoalPosition::Lanelets(ids)) => {
                for lanelet in ids.iter().filter_map(|id| scenario.lanelet(*id)) {
                    let outline: Vec<[f64; 2]> =
                        lanelet.left_bound.iter().chain(lanelet.right_bound.iter().rev()).copied().collect();
                    lines.push(closed(to_vec(&outline)));
                }
            }
            None => {}
        }
    }
    lines
}

impl CommonRoadRun {
    /// The run of `world` with the KS ego of `vehicle_type`.
    ///
    /// # Errors
    /// The tracking controller's parameters from the vehicle's (never for the published types).
    pub fn new(world: ReplayWorld, vehicle_type: VehicleType) -> Result<Self, StackError> {
        let vehicle = world.vehicle();
        let params = BicycleParams {
            wheelbase_m: vehicle.wheelbase_m(),
            max_steer_rad: vehicle.steering_angle_max_rad.min(-vehicle.steering_angle_min_rad).min(1.4),
            max_steer_rate_radps: vehicle.steering_rate_max_radps.min(-vehicle.steering_rate_min_radps),
            max_accel_mps2: vehicle.acceleration_max_mps2,
            max_decel_mps2: vehicle.acceleration_max_mps2,
        };
        let tracker = PathTracker::new(StanleyConfig::default(), params)
            .map_err(|e| StackError::Config { stage: "tracking", message: e.to_string() })?;
        let speed_limit_mps = world.vehicle().velocity_max_mps;
        Ok(Self {
            map_lines: map_lines(world.scenario(), world.problem()),
            scores: PredictionScores::new(world.scenario()),
            // The problem gives no wheel angle: the ego starts with straight wheels, for which
            // the controller's state is its default (no integral, the smoother at 0).
            tracking: TrackingState::default(),
            world,
            vehicle_type,
            tracker,
            motion: MotionMetrics::default(),
            no_landmarks: LandmarkMap::new(Vec::new()),
            speed_limit_mps,
            predictions: Arc::new(Predictions {
                health: Health::degraded("no prediction yet"),
                ..Predictions::default()
            }),
            decision: None,
            plan: None,
            in_collision: false,
            unreachable_steps: 0,
            distance_m: 0.0,
            last_position: None,
        })
    }

    /// The world.
    #[must_use]
    pub fn world(&self) -> &ReplayWorld {
        &self.world
    }

    /// The input for the next step: the tracking controller's wheel angle reached at the rate
    /// limit, its acceleration inside the friction circle the checker applies.
    fn control(&mut self) -> KsInput {
        let vehicle = self.world.vehicle();
        let dt_s = self.world.scenario().time_step_s;
        let ks = self.world.ego;
        let Some(plan) = self.plan.as_deref() else { return KsInput::default() };
        let state = BicycleState {
            rear_axle: Pose2::new(ks.x_m, ks.y_m, ks.orientation_rad),
            speed_mps: ks.velocity_mps.max(0.0),
            steer_rad: ks.steering_angle_rad,
        };
        let input = TrackingInput { now: self.world.now(), dt_s, plan, vehicle: state };
        let (output, next) = self.tracker.step(self.tracking, &input);
        self.tracking = next;
        let steering_rate_radps = (output.command.steer_rad - ks.steering_angle_rad) / dt_s;
        // The friction circle at the end of the step's steering: a² + (v ψ̇)² ≤ a_max².
        let steer_end = ks.steering_angle_rad
            + steering_rate_radps.clamp(vehicle.steering_rate_min_radps, vehicle.steering_rate_max_radps) * dt_s;
        let lateral =
            ks.velocity_mps.powi(2) * steer_end.abs().max(ks.steering_angle_rad.abs()).tan() / vehicle.wheelbase_m();
        let room = (vehicle.acceleration_max_mps2.powi(2) - lateral.powi(2)).max(0.0).sqrt() * 0.98;
        let mut acceleration_mps2 = output.command.accel_mps2.clamp(-room, room);
        if acceleration_mps2 > 0.0 {
            acceleration_mps2 = acceleration_mps2.min(0.98 * vehicle.acceleration_limit_mps2(ks.velocity_mps));
        }
        if ks.velocity_mps + acceleration_mps2 * dt_s < 0.0 {
            // The KS model would reverse: brake to a stop within the step instead.
            acceleration_mps2 = -ks.velocity_mps / dt_s;
        }
        KsInput { steering_rate_radps, acceleration_mps2 }
    }

    fn frame(&self) -> OwnedFrame {
        let vehicles =
            self.world.obstacles().iter().map(|o| (u32::try_from(o.id).unwrap_or(u32::MAX), o.outline)).collect();
        OwnedFrame::new(
            self.world.now(),
            self.world.ego_box(),
            self.world.ego.velocity_mps,
            vehicles,
            self.plan.clone(),
            Arc::clone(&self.predictions),
            None,
            Arc::from([]),
        )
    }

    /// The solution: the ego's states from the initial one to the last step.
    #[must_use]
    pub fn solution(&self) -> Solution {
        let scenario = self.world.scenario();
        Solution {
            scenario_id: scenario.id.clone(),
            format_version: scenario.version,
            vehicle_model: VehicleModel::Ks,
            vehicle_type: self.vehicle_type,
            cost_function: CostFunction::Sm1,
            planning_problem_id: self.world.problem().id,
            states: self.world.states.clone(),
        }
    }
}

impl Drive for CommonRoadRun {
    type PlanInput = TrajectoryStageInput;
    type Plan = Arc<Trajectory>;

    fn now(&self) -> Stamp {
        self.world.now()
    }

    fn speed_limit_mps(&self) -> f64 {
        self.speed_limit_mps
    }

    fn static_map(&self) -> (StaticMap<'_>, &LandmarkMap) {
        (StaticMap::Lines(&self.map_lines), &self.no_landmarks)
    }

    fn on_predictions(&mut self, now: Stamp, predictions: Arc<Predictions>, sinks: &mut Sinks<'_>) -> Flow {
        sinks.log.prediction(now, &predictions);
        self.scores.add(&predictions);
        self.predictions = predictions;
        Flow::Continue
    }

    fn on_decision(&mut self, now: Stamp, output: BehaviorOutput, sinks: &mut Sinks<'_>) -> Flow {
        if let Health::Degraded { reason } = &output.decision.health
            && reason.starts_with(UNREACHABLE)
        {
            self.unreachable_steps += 1;
        }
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
        inlets.prediction(Duration::ZERO, || self.world.object_list());
        let ego = self.world.ego_state();
        let predictions_age = now.since(self.predictions.stamp);
        let predictions = Arc::clone(&self.predictions);
        inlets.behavior(predictions_age, || BehaviorStageInput { ego, predictions });
        if let Some(decision) = self.decision.clone() {
            let age = now.since(decision.stamp).max(predictions_age);
            inlets.trajectory(age, || TrajectoryStageInput {
                ego,
                decision,
                predictions: Arc::clone(&self.predictions),
            });
        }
    }

    fn advance(&mut self, tick: u64, sinks: &mut Sinks<'_>) -> Flow {
        let input = if self.world.at_step_boundary() { self.control() } else { KsInput::default() };
        let collisions_before = self.world.collisions.len();
        self.world.step(input);
        let pose = self.world.ego_pose();
        if let Some(last) = self.last_position {
            self.distance_m += pose.position().distance(last);
        }
        self.last_position = Some(pose.position());
        let ego = self.world.ego_state();
        self.motion.record(pose.position(), TICK_S, self.speed_limit_mps * 1.01, ego.d_m, self.world.road().lanes());
        let colliding: Vec<u32> = if self.world.collisions.len() > collisions_before {
            self.world
                .collisions
                .last()
                .map_or_else(Vec::new, |(_, ids)| ids.iter().map(|&id| u32::try_from(id).unwrap_or(u32::MAX)).collect())
        } else {
            Vec::new()
        };
        if self.world.at_step_boundary() {
            self.in_collision =
                sinks.report.record_collisions(self.world.now().as_secs_f64(), &colliding, self.in_collision);
        }
        if sinks.log.is_active() {
            let frame = sinks.log.wants_frame(tick).then(|| self.frame());
            sinks.log.tick(tick, self.world.now(), pose.position(), TICK_S, frame);
        }
        let past_goals = self.world.time_step > self.world.last_goal_step();
        if self.world.at_step_boundary() && (self.world.goal_reached_step.is_some() || past_goals) {
            return Flow::Stop;
        }
        Flow::Continue
    }

    fn finish(self, _ending: &Ending, report: &mut Report) {
        report.finish_motion(&self.motion, self.distance_m, 0);
        let world = &self.world;
        let road = world.road();
        let collision_steps: Vec<u32> = world.collisions.iter().map(|(step, _)| *step).collect();
        let message = if let Some(&(step, ref ids)) = world.collisions.first() {
            Some(format!("collision at step {step} with obstacle {ids:?}"))
        } else if world.goal_reached_step.is_none() {
            Some(if self.unreachable_steps > 0 {
                format!("{UNREACHABLE}: no goal state held up to step {}", world.time_step)
            } else {
                format!("goal not reached: no goal state held up to step {}", world.time_step)
            })
        } else {
            world.off_road_steps.first().map(|step| format!("off the road at step {step}"))
        };
        report.commonroad = Some(CommonRoadReport {
            benchmark_id: self.solution().benchmark_id(),
            route: road.sections.iter().map(|s| s.lanelet_id).collect(),
            lanes: road.lanes().count,
            lane_width_m: road.lanes().width_m,
            lane_width_range_m: (road.min_lane_width_m, road.max_lane_width_m),
            goal_reached: world.goal_reached_step.is_some(),
            goal_reached_step: world.goal_reached_step,
            message,
            collision_steps,
            off_road_steps: world.off_road_steps.clone(),
            solution_states: world.states.len(),
            unreachable_steps: self.unreachable_steps,
            prediction_errors: self.scores.report(),
        });
        report.commonroad_solution = Some(self.solution());
    }
}

/// Loads the CommonRoad part of `loaded`, builds the world and the stack and runs it; the
/// report carries the solution (`Report::commonroad_solution`).
///
/// # Errors
/// [`StackError::Input`] for a file that does not load, a missing planning problem, no route to
/// the goal or a road that cannot be built; [`StackError::Config`] for a stage's configuration.
pub fn run_commonroad_with_stack(loaded: &LoadedScenario, options: &RunOptions) -> Result<RunOutcome, StackError> {
    let scenario = &loaded.scenario;
    let spec = scenario.commonroad.as_ref().ok_or_else(|| StackError::Input("not a CommonRoad scenario".into()))?;
    let path = loaded.resolve(&spec.file);
    let data = commonroad::load_scenario(&path).map_err(|e| StackError::Input(e.to_string()))?;
    let problem = match spec.planning_problem {
        Some(id) => data.planning_problems.iter().find(|p| p.id == id),
        None => data.planning_problems.first(),
    }
    .cloned()
    .ok_or_else(|| StackError::Input(format!("{}: no planning problem {:?}", path.display(), spec.planning_problem)))?;
    let vehicle_type =
        spec.vehicle().ok_or_else(|| StackError::Input(format!("vehicle type {}", spec.vehicle_type)))?;
    let route = commonroad::plan_route(&data.lanelets, &problem)
        .map_err(|e| StackError::Input(format!("{}: {UNREACHABLE}: {e}", path.display())))?;
    let road =
        RouteRoad::new(&data, &route, &problem).map_err(|e| StackError::Input(format!("{}: {e}", path.display())))?;
    let setup = ReplaySetup {
        problem,
        vehicle: vehicle_type.parameters(),
        road,
        object_sigma_m: scenario.sensors.object_sigma_m.get(),
        seed: scenario.seed,
    };
    let world = ReplayWorld::new(data, setup).map_err(|e| StackError::Input(format!("{}: {e}", path.display())))?;
    let stages = build_commonroad_stack(scenario, &world)?;
    let drive = CommonRoadRun::new(world, vehicle_type)?;
    Ok(run(loaded, drive, stages, options)?)
}
