//! The lesson's road exercise as a deterministic simulation, plus the small lane world it runs in
//! (reused by the behaviour tests and the bench): a fixture, compiled only with the `fixtures`
//! feature.
//!
//! The exercise: a straight road of 4 lanes with lane speeds 6, 7, 8 and 9 m/s (lane 0 the slowest,
//! and the leftmost in this crate's convention), speed limit 10 m/s. Traffic is populated as in
//! the exercise: the road ahead of the start is cut into 1 m cells (the exercise's visible 40 m),
//! and each cell of each lane holds a vehicle with probability 0.15; every vehicle keeps its lane
//! and its lane's speed and does not react to the ego. The ego starts in lane 2 at s = 0 with its
//! lane's speed (a vehicle in its cell is removed), may accelerate and brake at 2 m/s^2, and takes
//! one decision per simulated second; it has to pass s = 300 m in lane 0 within 150 s.
//!
//! The ego executes a decision for one second: constant acceleration towards the target speed
//! (clamped to the limits), and in a lane-change state it moves to the target lane during that
//! second, occupying both lanes for the whole second (as conservative as the planner assumes).
//! A collision is an overlap of the 1 m cells in a lane at any of 20 sub-steps of a second.

use crate::config::{ConfigError, CostParams, PlannerConfig};
use crate::planner::{BehaviorInput, BehaviorPlanner, Explanation, Goal};
use common::frenet::Lanes;
use common::geometry::Pose2;
use common::messages::{
    BehaviorDecision, BehaviorState, EgoState, Maneuver, ObjectPrediction, PredictedPoint, PredictedTrajectory,
    Predictions, TrackedObject,
};
use common::time::{Duration, Stamp};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The exercise's parameters (the defaults are the lesson's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExerciseConfig {
    /// Speed of every vehicle in each lane, m/s; the lane count is the length.
    pub lane_speeds_mps: Vec<f64>,
    /// Speed limit, m/s.
    pub speed_limit_mps: f64,
    /// Probability that a 1 m cell of a lane holds a vehicle.
    pub traffic_density: f64,
    /// Length of road populated with traffic at the start, metres (the exercise's visible road).
    pub populated_length_m: f64,
    /// Ego acceleration and braking limit, m/s^2.
    pub max_accel_mps2: f64,
    /// The goal.
    pub goal: Goal,
    /// The ego's start lane.
    pub start_lane: usize,
    /// The ego's start s, metres.
    pub start_s_m: f64,
    /// Time limit, seconds.
    pub timeout_s: f64,
    /// Time between decisions, seconds.
    pub decision_period_s: f64,
    /// Length of every vehicle (one cell), metres.
    pub vehicle_length_m: f64,
    /// Lane width, metres.
    pub lane_width_m: f64,
}

impl Default for ExerciseConfig {
    fn default() -> Self {
        Self {
            lane_speeds_mps: vec![6.0, 7.0, 8.0, 9.0],
            speed_limit_mps: 10.0,
            traffic_density: 0.15,
            populated_length_m: 40.0,
            max_accel_mps2: 2.0,
            goal: Goal { lane: 0, s_m: 300.0 },
            start_lane: 2,
            start_s_m: 0.0,
            timeout_s: 150.0,
            decision_period_s: 1.0,
            vehicle_length_m: 1.0,
            lane_width_m: 4.0,
        }
    }
}

/// The planner configuration scaled to the exercise: a 1 m x 2 m ego (one cell), symmetric
/// 2 m/s^2 limits, 1 s steps and lane changes, and short gaps (0.5 m + 0.1 s): the exercise's
/// traffic is dense (a vehicle every 6.7 m on average), perfectly predicted and keeps its speed,
/// so highway gaps would leave no gap to merge into. The goal cost's lateral gain is 2 and the
/// approaching-goal weights apply over the last 200 m.
#[must_use]
pub fn exercise_planner_config(exercise: &ExerciseConfig) -> PlannerConfig {
    PlannerConfig {
        ego_length_m: exercise.vehicle_length_m,
        ego_width_m: 2.0,
        max_accel_mps2: exercise.max_accel_mps2,
        max_decel_mps2: exercise.max_accel_mps2,
        desired_speed_mps: exercise.speed_limit_mps,
        standstill_gap_m: 0.5,
        time_headway_s: 0.1,
        step_s: exercise.decision_period_s,
        horizon_s: 4.0 * exercise.decision_period_s,
        check_dt_s: 0.25 * exercise.decision_period_s,
        lane_change_duration_s: exercise.decision_period_s,
        default_object_length_m: exercise.vehicle_length_m,
        default_object_width_m: 2.0,
        approach_goal_distance_m: 200.0,
        gap_search_m: 60.0,
        max_prepare_s: 20.0,
        costs: CostParams { ttc_threshold_s: 1.0, goal_lateral_gain: 2.0, ..CostParams::default() },
        ..PlannerConfig::default()
    }
}

/// One vehicle of the lane world.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Vehicle {
    /// Identifier.
    pub id: u32,
    /// Lane.
    pub lane: usize,
    /// Road coordinate, metres.
    pub s_m: f64,
    /// Speed, m/s.
    pub speed_mps: f64,
}

/// The simulated ego.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimEgo {
    /// Lane.
    pub lane: usize,
    /// Road coordinate, metres.
    pub s_m: f64,
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Acceleration of the last second, m/s^2.
    pub accel_mps2: f64,
}

/// A straight multi-lane road with constant-speed lane-keeping traffic and one planned ego.
#[derive(Debug, Clone)]
pub struct LaneWorld {
    /// The lanes.
    pub lanes: Lanes,
    /// Speed limit, m/s.
    pub speed_limit_mps: f64,
    /// Everyone but the ego.
    pub vehicles: Vec<Vehicle>,
    /// The ego.
    pub ego: SimEgo,
    /// Length of every vehicle, metres.
    pub vehicle_length_m: f64,
    /// Ego acceleration limit, m/s^2.
    pub max_accel_mps2: f64,
    /// Ego braking limit, m/s^2 (positive).
    pub max_decel_mps2: f64,
    /// Time between decisions, seconds.
    pub decision_period_s: f64,
    /// Simulated time, seconds.
    pub time_s: f64,
    /// Goal handed to the planner.
    pub goal: Option<Goal>,
}

/// What one second of the world did.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldStep {
    /// The planner's decision at the start of the second.
    pub decision: BehaviorDecision,
    /// Vehicles the ego overlapped during the second.
    pub collided_with: Vec<u32>,
    /// The ego's lane before the second.
    pub lane_before: usize,
}

impl LaneWorld {
    /// The predictions the planner gets: every vehicle keeps its lane and speed (exact here).
    #[must_use]
    pub fn predictions(&self, horizon_s: f64) -> Predictions {
        let stamp = Stamp::from_secs_f64(self.time_s);
        let points = (horizon_s / self.decision_period_s).ceil() as usize + 1;
        let objects = self
            .vehicles
            .iter()
            .map(|v| {
                let d_m = self.lanes.center_d(v.lane);
                let object = TrackedObject {
                    id: v.id,
                    x_m: v.s_m,
                    y_m: -d_m,
                    vx_mps: v.speed_mps,
                    vy_mps: 0.0,
                    s_m: v.s_m,
                    d_m,
                    length_m: self.vehicle_length_m,
                    width_m: 2.0,
                };
                let trajectory = PredictedTrajectory {
                    maneuver: Maneuver::KeepLane,
                    probability: 1.0,
                    points: (0..=points)
                        .map(|i| {
                            let t = i as f64 * self.decision_period_s;
                            let s_m = v.s_m + v.speed_mps * t;
                            PredictedPoint {
                                stamp: stamp + Duration::from_secs_f64(t),
                                x_m: s_m,
                                y_m: -d_m,
                                s_m,
                                d_m,
                                speed_mps: v.speed_mps,
                                sigma_m: 0.0,
                            }
                        })
                        .collect(),
                };
                ObjectPrediction { object, trajectories: vec![trajectory] }
            })
            .collect();
        Predictions { stamp, objects, health: common::messages::Health::Nominal }
    }

    /// The ego as the planner sees it.
    #[must_use]
    pub fn ego_state(&self) -> EgoState {
        let d_m = self.lanes.center_d(self.ego.lane);
        EgoState {
            stamp: Stamp::from_secs_f64(self.time_s),
            pose: Pose2::new(self.ego.s_m, -d_m, 0.0),
            speed_mps: self.ego.speed_mps,
            accel_mps2: self.ego.accel_mps2,
            s_m: self.ego.s_m,
            s_dot_mps: self.ego.speed_mps,
            s_ddot_mps2: self.ego.accel_mps2,
            d_m,
            d_dot_mps: 0.0,
            d_ddot_mps2: 0.0,
        }
    }

    /// One decision and one period of simulated motion.
    pub fn step(&mut self, planner: &mut BehaviorPlanner) -> WorldStep {
        let predictions = self.predictions(planner.config().horizon_s + self.decision_period_s);
        let input = BehaviorInput {
            stamp: Stamp::from_secs_f64(self.time_s),
            ego: self.ego_state(),
            predictions: &predictions,
            lanes: self.lanes,
            closed_road_length_m: None,
            speed_limit_mps: self.speed_limit_mps,
            goal: self.goal,
        };
        let decision = planner.step(&input);
        self.execute(decision)
    }

    /// Moves everyone for one period with the ego following `decision`.
    pub fn execute(&mut self, decision: BehaviorDecision) -> WorldStep {
        let period = self.decision_period_s;
        let ego = self.ego;
        let mut accel =
            ((decision.target_speed_mps - ego.speed_mps) / period).clamp(-self.max_accel_mps2, self.max_accel_mps2);
        if ego.speed_mps + accel * period < 0.0 {
            accel = -ego.speed_mps / period;
        }
        let changing = matches!(decision.state, BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight)
            && decision.target_lane < self.lanes.count
            && decision.target_lane.abs_diff(ego.lane) == 1;
        let new_lane = if changing { decision.target_lane } else { ego.lane };
        let mut collided_with = Vec::new();
        const SUBSTEPS: usize = 20;
        for vehicle in &self.vehicles {
            if vehicle.lane != ego.lane && vehicle.lane != new_lane {
                continue;
            }
            for i in 1..=SUBSTEPS {
                let t = period * i as f64 / SUBSTEPS as f64;
                let ego_s = ego.s_m + ego.speed_mps * t + 0.5 * accel * t * t;
                let other_s = vehicle.s_m + vehicle.speed_mps * t;
                if (ego_s - other_s).abs() < self.vehicle_length_m {
                    collided_with.push(vehicle.id);
                    break;
                }
            }
        }
        for vehicle in &mut self.vehicles {
            vehicle.s_m += vehicle.speed_mps * period;
        }
        self.ego = SimEgo {
            lane: new_lane,
            s_m: ego.s_m + ego.speed_mps * period + 0.5 * accel * period * period,
            speed_mps: (ego.speed_mps + accel * period).max(0.0),
            accel_mps2: accel,
        };
        self.time_s += period;
        WorldStep { decision, collided_with, lane_before: ego.lane }
    }
}

/// How one run of the exercise ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// True when the ego passed the goal s in the goal lane within the timeout.
    pub reached_goal: bool,
    /// Simulated seconds until the ego passed the goal s (or the timeout).
    pub time_s: f64,
    /// The ego's lane at the end.
    pub final_lane: usize,
    /// Lane changes made.
    pub lane_changes: usize,
    /// Collisions (vehicle overlaps, counted once per vehicle and second).
    pub collisions: usize,
}

/// Populates the exercise's world for `seed`.
#[must_use]
pub fn populate(seed: u64, exercise: &ExerciseConfig) -> LaneWorld {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let lanes = Lanes { count: exercise.lane_speeds_mps.len(), width_m: exercise.lane_width_m };
    let mut vehicles = Vec::new();
    let cells = exercise.populated_length_m.max(0.0).floor() as usize;
    let mut id = 0;
    for (lane, speed) in exercise.lane_speeds_mps.iter().enumerate() {
        for cell in 0..cells {
            let s_m = exercise.start_s_m + cell as f64;
            if rng.random::<f64>() < exercise.traffic_density {
                id += 1;
                if lane == exercise.start_lane && cell == 0 {
                    continue; // the ego's cell
                }
                vehicles.push(Vehicle { id, lane, s_m, speed_mps: *speed });
            }
        }
    }
    let start_speed = exercise.lane_speeds_mps.get(exercise.start_lane).copied().unwrap_or(0.0);
    LaneWorld {
        lanes,
        speed_limit_mps: exercise.speed_limit_mps,
        vehicles,
        ego: SimEgo { lane: exercise.start_lane, s_m: exercise.start_s_m, speed_mps: start_speed, accel_mps2: 0.0 },
        vehicle_length_m: exercise.vehicle_length_m,
        max_accel_mps2: exercise.max_accel_mps2,
        max_decel_mps2: exercise.max_accel_mps2,
        decision_period_s: exercise.decision_period_s,
        time_s: 0.0,
        goal: Some(exercise.goal),
    }
}

/// Runs the exercise for `seed` with `planner_config` (see [`exercise_planner_config`]).
pub fn run(seed: u64, exercise: &ExerciseConfig, planner_config: PlannerConfig) -> Result<Outcome, ConfigError> {
    run_observed(seed, exercise, planner_config, &mut |_, _, _| {})
}

/// [`run`], calling `observer` after every second with the world, the step and the planner's
/// explanation (for traces).
pub fn run_observed(
    seed: u64,
    exercise: &ExerciseConfig,
    planner_config: PlannerConfig,
    observer: &mut dyn FnMut(&LaneWorld, &WorldStep, &Explanation),
) -> Result<Outcome, ConfigError> {
    let mut planner = BehaviorPlanner::try_new(planner_config)?;
    let mut world = populate(seed, exercise);
    let mut lane_changes = 0;
    let mut collisions = 0;
    let steps = (exercise.timeout_s / exercise.decision_period_s).round().max(0.0) as usize;
    for _ in 0..steps {
        let report = world.step(&mut planner);
        observer(&world, &report, planner.explanation());
        collisions += report.collided_with.len();
        if world.ego.lane != report.lane_before {
            lane_changes += 1;
        }
        if world.ego.s_m > exercise.goal.s_m {
            return Ok(Outcome {
                reached_goal: world.ego.lane == exercise.goal.lane,
                time_s: world.time_s,
                final_lane: world.ego.lane,
                lane_changes,
                collisions,
            });
        }
    }
    Ok(Outcome { reached_goal: false, time_s: world.time_s, final_lane: world.ego.lane, lane_changes, collisions })
}
