//! The CommonRoad replay world: the scenario's recorded obstacles at its time step, the ego as
//! the KS model with its inputs held over each step (as the solution checker assumes), and the
//! judge's rules checked on the way: goal reached, collisions, leaving the road.
//!
//! The world ticks at [`TICK_S`]; a scenario step spans `time_step_s / TICK_S` ticks (a whole
//! number, checked). At the first tick of a step the world takes the controller's input for the
//! whole step; between step boundaries the ego's pose is the KS solution part-way through it.
//! The object list holds the obstacles' states at the current step with the configured noise,
//! never their recorded future.

use super::road::RouteRoad;
use crate::TICK_S;
use crate::ks::{KsInput, KsState, clip_input, step_ks};
use common::geometry::{OrientedBox, Pose2, Vec2};
use common::messages::{EgoState, ObjectList, TrackedObject};
use common::time::Stamp;
use common::units::angle_diff;
use commonroad::route::lanelet_contains;
use commonroad::{
    GoalPosition, GoalState, KsState as SolutionState, PlanningProblem, Scenario, Shape, State, VehicleParameters,
    shape_contains,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Why a replay world cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplayError {
    /// The scenario's step is not a whole number of world ticks.
    #[error("time step {0} s is not a positive whole multiple of the world tick ({TICK_S} s)")]
    TimeStep(f64),
    /// The noise is not a finite, non-negative number.
    #[error("object noise {0} m must be finite and non-negative")]
    Noise(f64),
}

/// What the world needs besides the scenario.
#[derive(Debug, Clone)]
pub struct ReplaySetup {
    /// The planning problem to drive.
    pub problem: PlanningProblem,
    /// The ego's parameters.
    pub vehicle: VehicleParameters,
    /// The route as the stack's road.
    pub road: RouteRoad,
    /// Position noise of the object list (1 sigma, each axis), metres; see
    /// [`ReplayWorld::object_list`].
    pub object_sigma_m: f64,
    /// The seed of the noise.
    pub seed: u64,
}

/// An obstacle's box at a time step (a circle or polygon as its bounding box).
fn obstacle_box(shape: &Shape, state: &State) -> OrientedBox {
    let (length_m, width_m, offset, heading) = match shape {
        Shape::Rectangle { length_m, width_m, center_m, orientation_rad } => {
            (*length_m, *width_m, *center_m, *orientation_rad)
        }
        Shape::Circle { radius_m, center_m } => (2.0 * radius_m, 2.0 * radius_m, *center_m, 0.0),
        Shape::Polygon { vertices_m } => {
            let min = vertices_m.iter().fold([f64::INFINITY; 2], |m, v| [m[0].min(v[0]), m[1].min(v[1])]);
            let max = vertices_m.iter().fold([f64::NEG_INFINITY; 2], |m, v| [m[0].max(v[0]), m[1].max(v[1])]);
            (max[0] - min[0], max[1] - min[1], [0.5 * (min[0] + max[0]), 0.5 * (min[1] + max[1])], 0.0)
        }
    };
    let (sin, cos) = state.orientation_rad.sin_cos();
    let centre = Vec2::new(
        state.position_m[0] + offset[0] * cos - offset[1] * sin,
        state.position_m[1] + offset[0] * sin + offset[1] * cos,
    );
    OrientedBox::new(centre, state.orientation_rad + heading, length_m, width_m)
}

/// Whether `value` lies in the angle interval `[start, end]` (both wrapped the same way).
fn angle_in(value_rad: f64, start_rad: f64, end_rad: f64) -> bool {
    let middle = 0.5 * (start_rad + end_rad);
    angle_diff(value_rad, middle).abs() <= 0.5 * (end_rad - start_rad).abs() + 1e-9
}

/// One obstacle as the world sees it at a step: id, box, velocity.
#[derive(Debug, Clone, Copy)]
pub struct ObstacleAt {
    /// The obstacle's id.
    pub id: u64,
    /// Its box.
    pub outline: OrientedBox,
    /// Its velocity, m/s, map frame.
    pub velocity_mps: Vec2,
}

/// The replay world. See the module documentation.
#[derive(Debug, Clone)]
pub struct ReplayWorld {
    scenario: Scenario,
    setup: ReplaySetup,
    ticks_per_step: u32,
    /// The current scenario step (of the ego's last boundary state).
    pub time_step: u32,
    sub_tick: u32,
    boundary: KsState,
    input: KsInput,
    /// The ego now (part-way through the current step between boundaries).
    pub ego: KsState,
    /// The ego's states at every step so far, as solution states.
    pub states: Vec<SolutionState>,
    /// The first step at which a goal state held.
    pub goal_reached_step: Option<u32>,
    /// Steps with the ego's box overlapping an obstacle's, with the obstacles' ids.
    pub collisions: Vec<(u32, Vec<u64>)>,
    /// Steps at which a corner of the ego's box was on no lanelet.
    pub off_road_steps: Vec<u32>,
    rng: ChaCha8Rng,
}

impl ReplayWorld {
    /// The world of `scenario` at its planning problem's initial state.
    ///
    /// # Errors
    /// [`ReplayError`] for a time step that is no whole number of ticks or a bad noise.
    pub fn new(scenario: Scenario, setup: ReplaySetup) -> Result<Self, ReplayError> {
        let ratio = scenario.time_step_s / TICK_S;
        if !(ratio.is_finite() && ratio >= 1.0 && (ratio - ratio.round()).abs() < 1e-6) {
            return Err(ReplayError::TimeStep(scenario.time_step_s));
        }
        if !(setup.object_sigma_m.is_finite() && setup.object_sigma_m >= 0.0) {
            return Err(ReplayError::Noise(setup.object_sigma_m));
        }
        let start = setup.problem.initial_state;
        let ego =
            KsState::from_centre(start.position_m, 0.0, start.velocity_mps, start.orientation_rad, &setup.vehicle);
        let mut world = Self {
            ticks_per_step: ratio.round() as u32,
            time_step: start.time_step,
            sub_tick: 0,
            boundary: ego,
            input: KsInput::default(),
            ego,
            states: vec![ego.to_solution(start.time_step, &setup.vehicle)],
            goal_reached_step: None,
            collisions: Vec::new(),
            off_road_steps: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(setup.seed),
            scenario,
            setup,
        };
        world.check_step();
        Ok(world)
    }

    /// The scenario.
    #[must_use]
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The planning problem.
    #[must_use]
    pub fn problem(&self) -> &PlanningProblem {
        &self.setup.problem
    }

    /// The ego's parameters.
    #[must_use]
    pub fn vehicle(&self) -> &VehicleParameters {
        &self.setup.vehicle
    }

    /// The route as the stack's road.
    #[must_use]
    pub fn road(&self) -> &RouteRoad {
        &self.setup.road
    }

    /// The world's time.
    #[must_use]
    pub fn now(&self) -> Stamp {
        let step_s = f64::from(self.time_step) * self.scenario.time_step_s;
        Stamp::from_secs_f64(step_s + f64::from(self.sub_tick) * TICK_S)
    }

    /// True at the first tick of a step, when [`Self::step`] takes a new input.
    #[must_use]
    pub fn at_step_boundary(&self) -> bool {
        self.sub_tick == 0
    }

    /// The step at which the last goal window closes (the run's natural end).
    #[must_use]
    pub fn last_goal_step(&self) -> u32 {
        self.setup.problem.goal_states.iter().map(|goal| goal.time_step.end).max().unwrap_or(self.time_step)
    }

    /// The ego's box (centre of gravity, vehicle length and width).
    #[must_use]
    pub fn ego_box(&self) -> OrientedBox {
        let [x, y] = self.ego.centre(&self.setup.vehicle);
        OrientedBox::new(
            Vec2::new(x, y),
            self.ego.orientation_rad,
            self.setup.vehicle.length_m,
            self.setup.vehicle.width_m,
        )
    }

    /// The ego's centre pose.
    #[must_use]
    pub fn ego_pose(&self) -> Pose2 {
        let [x, y] = self.ego.centre(&self.setup.vehicle);
        Pose2::new(x, y, self.ego.orientation_rad)
    }

    /// The ego as the planners consume it: centre pose, speed, the held acceleration, Frenet
    /// coordinates on the route's road (the pose's own when it has no projection).
    #[must_use]
    pub fn ego_state(&self) -> EgoState {
        let pose = self.ego_pose();
        let road = &self.setup.road.road;
        let speed_mps = self.ego.velocity_mps;
        let accel_mps2 = self.input.acceleration_mps2;
        let mut state = EgoState { stamp: self.now(), pose, speed_mps, accel_mps2, ..EgoState::default() };
        if let Some(frenet) = road.to_frenet(pose.position(), None) {
            let relative = angle_diff(pose.heading_rad, road.heading_at(frenet.s_m));
            state.s_m = frenet.s_m;
            state.d_m = frenet.d_m;
            state.s_dot_mps = speed_mps * relative.cos();
            state.s_ddot_mps2 = accel_mps2 * relative.cos();
            state.d_dot_mps = -speed_mps * relative.sin();
            state.d_ddot_mps2 = -accel_mps2 * relative.sin();
        }
        state
    }

    /// The obstacles that exist at the current step, with their boxes and velocities.
    #[must_use]
    pub fn obstacles(&self) -> Vec<ObstacleAt> {
        let step = self.time_step;
        let mut out = Vec::new();
        for obstacle in &self.scenario.static_obstacles {
            out.push(ObstacleAt {
                id: obstacle.id,
                outline: obstacle_box(&obstacle.shape, &obstacle.initial_state),
                velocity_mps: Vec2::ZERO,
            });
        }
        for obstacle in &self.scenario.dynamic_obstacles {
            let Some(state) = obstacle.state_at(step) else { continue };
            let speed = state.velocity_mps.unwrap_or_else(|| {
                // Without a recorded speed: the distance from the previous step.
                obstacle.state_at(step.saturating_sub(1)).filter(|_| step > 0).map_or(0.0, |previous| {
                    (state.position_m[0] - previous.position_m[0]).hypot(state.position_m[1] - previous.position_m[1])
                        / self.scenario.time_step_s
                })
            });
            let (sin, cos) = state.orientation_rad.sin_cos();
            out.push(ObstacleAt {
                id: obstacle.id,
                outline: obstacle_box(&obstacle.shape, &state),
                velocity_mps: Vec2::new(speed * cos, speed * sin),
            });
        }
        out
    }

    /// The object list at the current step: every obstacle's centre with Gaussian noise of
    /// `object_sigma_m` per axis, its velocity with a tenth of that (m/s), on the route's road.
    pub fn object_list(&mut self) -> ObjectList {
        let sigma = self.setup.object_sigma_m;
        let gauss = |rng: &mut ChaCha8Rng, sigma: f64| Normal::new(0.0, sigma).map_or(0.0, |n| n.sample(rng));
        let road = &self.setup.road.road;
        let mut objects = Vec::new();
        for obstacle in self.obstacles() {
            let centre = obstacle.outline.center;
            let measured = centre + Vec2::new(gauss(&mut self.rng, sigma), gauss(&mut self.rng, sigma));
            let velocity =
                obstacle.velocity_mps + Vec2::new(gauss(&mut self.rng, 0.1 * sigma), gauss(&mut self.rng, 0.1 * sigma));
            let frenet = road.to_frenet(measured, None).unwrap_or_default();
            objects.push(TrackedObject {
                id: u32::try_from(obstacle.id).unwrap_or(u32::MAX),
                x_m: measured.x,
                y_m: measured.y,
                vx_mps: velocity.x,
                vy_mps: velocity.y,
                s_m: frenet.s_m,
                d_m: frenet.d_m,
                length_m: 2.0 * obstacle.outline.half_length_m,
                width_m: 2.0 * obstacle.outline.half_width_m,
            });
        }
        ObjectList { stamp: self.now(), objects }
    }

    /// Moves one tick. At a step boundary `input` (clipped to the checker's bounds) is held for
    /// the whole step; elsewhere it is ignored.
    pub fn step(&mut self, input: KsInput) {
        let params = &self.setup.vehicle;
        if self.sub_tick == 0 {
            self.input = clip_input(input, params);
        }
        self.sub_tick += 1;
        if self.sub_tick == self.ticks_per_step {
            self.boundary = step_ks(self.boundary, self.input, self.scenario.time_step_s, params);
            self.ego = self.boundary;
            self.sub_tick = 0;
            self.time_step += 1;
            self.states.push(self.ego.to_solution(self.time_step, params));
            self.check_step();
        } else {
            self.ego = step_ks(self.boundary, self.input, f64::from(self.sub_tick) * TICK_S, params);
        }
    }

    /// The judge's rules at the current step: goal, collisions, road.
    fn check_step(&mut self) {
        let ego_box = self.ego_box();
        let colliding: Vec<u64> =
            self.obstacles().iter().filter(|o| o.outline.overlaps(&ego_box)).map(|o| o.id).collect();
        if !colliding.is_empty() {
            self.collisions.push((self.time_step, colliding));
        }
        let on_road = |point: Vec2| self.scenario.lanelets.iter().any(|l| lanelet_contains(l, [point.x, point.y]));
        if !ego_box.corners().iter().all(|&corner| on_road(corner)) {
            self.off_road_steps.push(self.time_step);
        }
        if self.goal_reached_step.is_none()
            && let Some(state) = self.states.last()
            && self.setup.problem.goal_states.iter().any(|goal| self.goal_holds(goal, state))
        {
            self.goal_reached_step = Some(self.time_step);
        }
    }

    /// Whether a solution state satisfies a goal state (time, position, orientation, speed).
    #[must_use]
    pub fn goal_holds(&self, goal: &GoalState, state: &SolutionState) -> bool {
        let point = [state.x_m, state.y_m];
        let position = match &goal.position {
            None => true,
            Some(GoalPosition::Lanelets(ids)) => {
                ids.iter().filter_map(|id| self.scenario.lanelet(*id)).any(|l| lanelet_contains(l, point))
            }
            Some(GoalPosition::Shapes(shapes)) => shapes.iter().any(|shape| shape_contains(shape, point)),
        };
        goal.time_step.contains(state.time_step)
            && position
            && goal.orientation_rad.is_none_or(|i| angle_in(state.orientation_rad, i.start, i.end))
            && goal.velocity_mps.is_none_or(|i| i.contains(state.velocity_mps))
    }
}
