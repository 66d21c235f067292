//! The stages of a CommonRoad run: the highway predictor and Frenet planner on the route's
//! road, and the lane-change state machine with the goal as its goal lane and the goal speed
//! law ([`behavior::goal`]) as its speed limit.

use super::{PredictionStage, StackError, TrajectoryStage};
use crate::ports::{BehaviorOutput, BehaviorStageInput, TrajectoryStageInput};
use crate::runtime::Stages;
use crate::runtime::stage_thread::Stage;
use crate::scenario::Scenario;
use behavior::goal::{GoalSpeed, GoalWindow, curve_speed_mps, goal_speed};
use behavior::planner::{BehaviorInput, BehaviorPlanner, Goal};
use common::frenet::FrenetRoad;
use common::messages::{BehaviorState, Health, Trajectory};
use sim::commonroad::ReplayWorld;
use std::sync::Arc;

/// Why a decision carries a degraded health: the goal cannot be reached by speed alone.
pub const UNREACHABLE: &str = "goal not reachable";

/// The planner's total acceleration limit as a fraction of the vehicle's `a_max` (the rest is
/// the tracking controller's).
const VEHICLE_ACCEL_FRACTION: f64 = 0.85;
/// The curve speed's lateral acceleration as a fraction of the planner's limit.
const CURVE_ACCEL_FRACTION: f64 = 0.6;
/// The braking the curve speed allows for before a curve, m/s^2.
const CURVE_BRAKING_MPS2: f64 = 1.5;

/// A goal window and the lane it is in.
#[derive(Debug, Clone, Copy)]
struct LaneWindow {
    window: GoalWindow,
    lane: usize,
}

/// The behavior stage of a CommonRoad run.
pub struct GoalBehaviorStage {
    planner: BehaviorPlanner,
    road: Arc<FrenetRoad>,
    windows: Vec<LaneWindow>,
    cruise_mps: f64,
    max_speed_mps: f64,
    /// The lateral acceleration the curve speed allows, m/s^2.
    lateral_accel_mps2: f64,
}

impl GoalBehaviorStage {
    /// The window to aim for at `now_s`: the first still open that the law can reach, else the
    /// first still open, else the last.
    fn speed(&self, now_s: f64, s_m: f64) -> Option<(LaneWindow, GoalSpeed)> {
        let speeds: Vec<(LaneWindow, GoalSpeed)> = self
            .windows
            .iter()
            .map(|w| (*w, goal_speed(&w.window, now_s, s_m, self.cruise_mps, self.max_speed_mps)))
            .collect();
        let open = |entry: &&(LaneWindow, GoalSpeed)| entry.0.window.closes_s >= now_s;
        speeds
            .iter()
            .filter(open)
            .find(|entry| entry.1.reachable)
            .or_else(|| speeds.iter().find(open))
            .or(speeds.last())
            .copied()
    }
}

impl Stage for GoalBehaviorStage {
    type Input = BehaviorStageInput;
    type Output = BehaviorOutput;
    fn step(&mut self, input: BehaviorStageInput) -> BehaviorOutput {
        let now_s = input.ego.stamp.as_secs_f64();
        let chosen = self.speed(now_s, input.ego.s_m);
        // Slow enough for the curves of the next four seconds, braking gently before each.
        let ego = &input.ego;
        let lookahead_m = 4.0 * ego.speed_mps.max(self.cruise_mps) + 10.0;
        let lane_d_m = self.road.lanes().center_d(self.road.lanes().nearest_lane(ego.d_m));
        let curve_mps =
            curve_speed_mps(&self.road, ego.s_m, lane_d_m, lookahead_m, self.lateral_accel_mps2, CURVE_BRAKING_MPS2);
        let speed_limit_mps = chosen.map_or(self.cruise_mps, |(_, speed)| speed.target_mps).min(curve_mps).max(0.1);
        let goal = chosen.map(|(w, _)| Goal { lane: w.lane, s_m: 0.5 * (w.window.s_start_m + w.window.s_end_m) });
        let behavior_input = BehaviorInput {
            stamp: input.ego.stamp,
            ego: input.ego,
            predictions: &input.predictions,
            lanes: self.road.lanes(),
            closed_road_length_m: None,
            speed_limit_mps,
            goal,
        };
        let mut decision = self.planner.step(&behavior_input);
        // The goal's lane is the lane to be in: a lane change the state machine wants (to pass a
        // standing or slow vehicle) becomes an evasion within the planner's lateral offsets
        // around it, from which the ego comes back in time for the goal's window.
        if let Some(goal) = goal
            && (decision.target_lane != goal.lane || decision.state != BehaviorState::KeepLane)
        {
            decision.target_lane = goal.lane;
            decision.state = BehaviorState::KeepLane;
            decision.follow = None;
            decision.target_speed_mps = speed_limit_mps;
        }
        // The state machine's reference speed may exceed the law's (it adds the lane's own
        // margin); the goal law and the planner's limit bound it.
        decision.target_speed_mps = decision.target_speed_mps.min(speed_limit_mps).min(self.max_speed_mps);
        if let Some((_, speed)) = chosen.filter(|(_, speed)| !speed.reachable) {
            decision.health = Health::degraded(format!(
                "{UNREACHABLE} by speed alone at {now_s:.1} s (aiming at {:.1} m/s)",
                speed.target_mps
            ));
        }
        BehaviorOutput { decision, explanation: Some(Arc::new(self.planner.explanation().clone())) }
    }
}

/// The cruise speed: the route's lowest speed limit, else the initial speed (at least 1 m/s);
/// and the top speed: the limit, else the larger of the initial speed and 1.3 times the
/// cruise speed, never above the vehicle's maximum.
fn speeds(world: &ReplayWorld) -> (f64, f64) {
    let scenario = world.scenario();
    let limit = world
        .road()
        .sections
        .iter()
        .filter_map(|section| scenario.lanelet(section.lanelet_id).and_then(|l| l.speed_limit_mps))
        .fold(f64::INFINITY, f64::min);
    let initial = world.problem().initial_state.velocity_mps.max(1.0);
    let vehicle_max = world.vehicle().velocity_max_mps;
    if limit.is_finite() {
        (limit.min(vehicle_max), limit.min(vehicle_max))
    } else {
        (initial.min(vehicle_max), (1.3 * initial).min(vehicle_max))
    }
}

/// The stages of a CommonRoad run on `world`'s road.
pub fn build_commonroad_stack(
    scenario: &Scenario,
    world: &ReplayWorld,
) -> Result<Stages<TrajectoryStageInput, Arc<Trajectory>>, StackError> {
    let config_error =
        |stage: &'static str| move |e: &dyn std::fmt::Display| StackError::Config { stage, message: e.to_string() };
    let road = Arc::new(world.road().road.clone());
    let vehicle = world.vehicle();
    let (cruise_mps, max_speed_mps) = speeds(world);
    let dt_s = world.scenario().time_step_s;
    let windows = world
        .road()
        .goals
        .iter()
        .filter_map(|span| {
            let goal = world.problem().goal_states.get(span.goal_index)?;
            let window = GoalWindow {
                s_start_m: span.s_start_m,
                s_end_m: span.s_end_m,
                opens_s: f64::from(goal.time_step.start) * dt_s,
                closes_s: f64::from(goal.time_step.end) * dt_s,
                speed_mps: goal.velocity_mps.map(|i| (i.start, i.end)),
            };
            Some(LaneWindow { window, lane: span.lane })
        })
        .collect();

    let predictor = prediction::predictor::Predictor::new(prediction::predictor::PredictorConfig::default())
        .map_err(|e| config_error("prediction")(&e))?;
    let behavior_config = behavior::config::PlannerConfig {
        desired_speed_mps: max_speed_mps,
        max_prediction_age_s: 1.0,
        ego_length_m: vehicle.length_m,
        ego_width_m: vehicle.width_m,
        ..behavior::config::PlannerConfig::default()
    };
    let planner = BehaviorPlanner::try_new(behavior_config).map_err(|e| config_error("behavior")(&e))?;
    let trajectory_config = planner_config(scenario, world);
    let max_accel_mps2 = trajectory_config.max_accel_mps2;
    let frenet_planner = trajectory::frenet_planner::FrenetPlanner::new(trajectory_config)
        .map_err(|e| config_error("trajectory")(&e))?;
    Ok(Stages::none()
        .prediction(PredictionStage { predictor, road: Arc::clone(&road) })
        .behavior(GoalBehaviorStage {
            planner,
            road: Arc::clone(&road),
            windows,
            cruise_mps,
            max_speed_mps,
            // Room left in the curve to brake.
            lateral_accel_mps2: CURVE_ACCEL_FRACTION * max_accel_mps2,
        })
        .trajectory(TrajectoryStage {
            planner: frenet_planner,
            road,
            handover: common::time::Duration::from_secs_f64(scenario.latency.trajectory_ms.get() / 1000.0),
        }))
}

/// The Frenet planner's configuration for a CommonRoad run on `world`: the scenario's `planner`
/// (the built-in one's evasive lattice, jerk and curvature), the vehicle's size, [`VEHICLE_ACCEL_FRACTION`] of its `a_max`
/// and the run's top speed.
#[must_use]
pub fn planner_config(scenario: &Scenario, world: &ReplayWorld) -> trajectory::frenet_planner::FrenetPlannerConfig {
    let vehicle = world.vehicle();
    let (_, max_speed_mps) = speeds(world);
    trajectory::frenet_planner::FrenetPlannerConfig {
        speed_limit_mps: max_speed_mps,
        ego_length_m: vehicle.length_m,
        ego_width_m: vehicle.width_m,
        // The vehicle's friction circle (the checker's `a_max`), less a margin for the tracking.
        max_accel_mps2: VEHICLE_ACCEL_FRACTION * vehicle.acceleration_max_mps2,
        ..scenario.planner.clone()
    }
}
