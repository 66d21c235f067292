//! The kinematic single-track (KS) model as the CommonRoad solution checker integrates it, so
//! states the stack writes into a solution are the states the checker simulates.
//!
//! Conventions (read in commonroad-vehicle-models 3.0.2 `vehiclemodels/vehicle_dynamics_ks.py`,
//! `utils/steering_constraints.py`, `utils/acceleration_constraints.py`, and
//! commonroad-drivability-checker 2025.4.0 `feasibility/vehicle_dynamics.py`,
//! `feasibility_checker.py`):
//! - The model's reference point is the rear axle. A solution's `x`, `y` are the centre of
//!   gravity, `b` (cog to rear axle) ahead of it: the checker subtracts `b·(cos ψ, sin ψ)`
//!   ([`KsState::from_centre`], [`KsState::centre`]).
//! - State `(x, y, δ, v, ψ)`, inputs `(δ̇, a)` held over the step; `ẋ = v cos ψ`, `ẏ = v sin ψ`,
//!   `δ̇ = δ̇_c`, `v̇ = a_c`, `ψ̇ = v tan δ / (a + b)`. The constrained inputs `δ̇_c`, `a_c` are
//!   recomputed from the state at every instant: steering rate 0 at a steering limit (pushing
//!   out), else clipped to `[v_min, v_max]`; acceleration 0 at a velocity limit (pushing out),
//!   else clipped to `[-a_max, a_lim(v)]` with `a_lim = a_max·v_switch/v` above `v_switch`.
//! - The checker integrates one step with scipy's `odeint` (LSODA, tolerances about 1.5e-8).
//!   Here the `(δ, v)` part is solved in closed form (it does not depend on the position) and
//!   the pose by RK4 on sub-steps split at the instants a constraint switches, which agrees with
//!   odeint to well under a micrometre per 0.1 s step.
//! - Before simulating, the checker rejects an input outside `[v_min, v_max] × [-a_max, a_max]`
//!   (rounded to 4 decimals) or one that violates the friction circle
//!   `a² + (v·ψ̇)² ≤ a_max²` ([`input_admissible`]).
//! - It accepts a transition when the state it simulates with its best-fit input is within
//!   2 cm in x and in y and 0.03 rad in orientation of the stated next state (rounded to 4
//!   decimals); velocity and steering angle are fitted, not compared.

use commonroad::{KsState as SolutionState, VehicleParameters};

/// A KS state; the position is the rear axle's.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct KsState {
    /// Rear axle x.
    pub x_m: f64,
    /// Rear axle y.
    pub y_m: f64,
    /// Front-wheel steering angle.
    pub steering_angle_rad: f64,
    /// Speed along the body.
    pub velocity_mps: f64,
    /// Heading of the body, counter-clockwise from +x.
    pub orientation_rad: f64,
}

/// The inputs, held over a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct KsInput {
    /// Steering angle rate.
    pub steering_rate_radps: f64,
    /// Longitudinal acceleration.
    pub acceleration_mps2: f64,
}

impl KsState {
    /// The state of a vehicle whose centre of gravity is at `centre_m` (the solution's position).
    #[must_use]
    pub fn from_centre(
        centre_m: [f64; 2],
        steering_angle_rad: f64,
        velocity_mps: f64,
        orientation_rad: f64,
        params: &VehicleParameters,
    ) -> Self {
        let b = params.cog_to_rear_axle_m;
        Self {
            x_m: centre_m[0] - b * orientation_rad.cos(),
            y_m: centre_m[1] - b * orientation_rad.sin(),
            steering_angle_rad,
            velocity_mps,
            orientation_rad,
        }
    }

    /// The solution's position: the centre of gravity, `b` ahead of the rear axle.
    #[must_use]
    pub fn centre(&self, params: &VehicleParameters) -> [f64; 2] {
        let b = params.cog_to_rear_axle_m;
        [self.x_m + b * self.orientation_rad.cos(), self.y_m + b * self.orientation_rad.sin()]
    }

    /// The state as a solution state at `time_step`.
    #[must_use]
    pub fn to_solution(&self, time_step: u32, params: &VehicleParameters) -> SolutionState {
        let [x_m, y_m] = self.centre(params);
        SolutionState {
            time_step,
            x_m,
            y_m,
            steering_angle_rad: self.steering_angle_rad,
            velocity_mps: self.velocity_mps,
            orientation_rad: self.orientation_rad,
        }
    }

    /// The KS state of a solution state.
    #[must_use]
    pub fn from_solution(state: &SolutionState, params: &VehicleParameters) -> Self {
        Self::from_centre(
            [state.x_m, state.y_m],
            state.steering_angle_rad,
            state.velocity_mps,
            state.orientation_rad,
            params,
        )
    }
}

/// The input clipped to the checker's input bounds (`[v_min, v_max]` steering rate,
/// `[-a_max, a_max]` acceleration); non-finite parts become 0.
#[must_use]
pub fn clip_input(input: KsInput, params: &VehicleParameters) -> KsInput {
    let finite = |value: f64| if value.is_finite() { value } else { 0.0 };
    KsInput {
        steering_rate_radps: finite(input.steering_rate_radps)
            .clamp(params.steering_rate_min_radps, params.steering_rate_max_radps),
        acceleration_mps2: finite(input.acceleration_mps2)
            .clamp(-params.acceleration_max_mps2, params.acceleration_max_mps2),
    }
}

/// Whether the checker would simulate this input from this state: within the input bounds
/// (rounded to 4 decimals, as it does) and inside the friction circle `a² + (v·ψ̇)² ≤ a_max²`
/// with `ψ̇ = v tan δ / l`.
#[must_use]
pub fn input_admissible(state: &KsState, input: KsInput, params: &VehicleParameters) -> bool {
    let round4 = |value: f64| (value * 1e4).round() / 1e4;
    let rate = round4(input.steering_rate_radps);
    let accel = round4(input.acceleration_mps2);
    let in_bounds = (params.steering_rate_min_radps..=params.steering_rate_max_radps).contains(&rate)
        && (-params.acceleration_max_mps2..=params.acceleration_max_mps2).contains(&accel);
    let yaw_rate = state.velocity_mps * state.steering_angle_rad.tan() / params.wheelbase_m();
    let lateral = state.velocity_mps * yaw_rate;
    in_bounds && input.acceleration_mps2.powi(2) + lateral.powi(2) <= params.acceleration_max_mps2.powi(2)
}

/// The steering angle `t` seconds into a step, and the instant (if inside `(0, dt)`) a limit
/// stops it.
fn steering_at(delta0_rad: f64, rate_radps: f64, t_s: f64, params: &VehicleParameters) -> f64 {
    let (min, max) = (params.steering_angle_min_rad, params.steering_angle_max_rad);
    if rate_radps > 0.0 {
        if delta0_rad >= max { delta0_rad } else { (delta0_rad + rate_radps * t_s).min(max) }
    } else if rate_radps < 0.0 {
        if delta0_rad <= min { delta0_rad } else { (delta0_rad + rate_radps * t_s).max(min) }
    } else {
        delta0_rad
    }
}

/// The steering limit's instant, if the rate reaches one.
fn steering_switch_s(delta0_rad: f64, rate_radps: f64, params: &VehicleParameters) -> Option<f64> {
    if rate_radps > 0.0 && delta0_rad < params.steering_angle_max_rad {
        Some((params.steering_angle_max_rad - delta0_rad) / rate_radps)
    } else if rate_radps < 0.0 && delta0_rad > params.steering_angle_min_rad {
        Some((params.steering_angle_min_rad - delta0_rad) / rate_radps)
    } else {
        None
    }
}

/// The speed profile of one step under a held acceleration `a` (already within `±a_max`):
/// linear until `v_c = a_max·v_switch/a` (where the power limit takes over and `v² ` grows
/// linearly), held at the velocity limits.
#[derive(Debug, Clone, Copy)]
struct SpeedProfile {
    v0_mps: f64,
    accel_mps2: f64,
    /// `a_max·v_switch`.
    power_m2ps3: f64,
    /// Where the power limit starts (infinite for `a <= 0`).
    power_from_mps: f64,
    /// The limit the speed stops at (`v_max` accelerating, `v_min` braking).
    stop_mps: f64,
    /// Whether the speed cannot change at all (at a limit, pushing out, or `a = 0`).
    held: bool,
}

impl SpeedProfile {
    fn new(v0_mps: f64, accel_mps2: f64, params: &VehicleParameters) -> Self {
        let power_m2ps3 = params.acceleration_max_mps2 * params.switching_velocity_mps;
        let held = accel_mps2 == 0.0
            || (accel_mps2 > 0.0 && v0_mps >= params.velocity_max_mps)
            || (accel_mps2 < 0.0 && v0_mps <= params.velocity_min_mps);
        let power_from_mps = if accel_mps2 > 0.0 {
            (power_m2ps3 / accel_mps2).max(params.switching_velocity_mps)
        } else {
            f64::INFINITY
        };
        let stop_mps = if accel_mps2 > 0.0 { params.velocity_max_mps } else { params.velocity_min_mps };
        Self { v0_mps, accel_mps2, power_m2ps3, power_from_mps, stop_mps, held }
    }

    /// When the linear phase ends (power limit reached), if it does.
    fn power_switch_s(&self) -> Option<f64> {
        (!self.held && self.v0_mps < self.power_from_mps && self.power_from_mps < self.stop_mps)
            .then(|| (self.power_from_mps - self.v0_mps) / self.accel_mps2)
    }

    /// When the speed reaches its limit, if it does.
    fn stop_s(&self) -> Option<f64> {
        if self.held {
            return None;
        }
        if self.accel_mps2 < 0.0 {
            return Some((self.stop_mps - self.v0_mps) / self.accel_mps2);
        }
        match self.power_switch_s() {
            Some(t1) => Some(t1 + (self.stop_mps.powi(2) - self.power_from_mps.powi(2)) / (2.0 * self.power_m2ps3)),
            None if self.v0_mps >= self.power_from_mps => {
                Some((self.stop_mps.powi(2) - self.v0_mps.powi(2)) / (2.0 * self.power_m2ps3))
            }
            None => Some((self.stop_mps - self.v0_mps) / self.accel_mps2),
        }
    }

    fn at(&self, t_s: f64) -> f64 {
        if self.held {
            return self.v0_mps;
        }
        if self.stop_s().is_some_and(|stop| t_s >= stop) {
            return self.stop_mps;
        }
        if self.accel_mps2 < 0.0 {
            return self.v0_mps + self.accel_mps2 * t_s;
        }
        let (from_mps, since_s) = match self.power_switch_s() {
            Some(t1) if t_s <= t1 => return self.v0_mps + self.accel_mps2 * t_s,
            Some(t1) => (self.power_from_mps, t_s - t1),
            None if self.v0_mps >= self.power_from_mps => (self.v0_mps, t_s),
            None => return self.v0_mps + self.accel_mps2 * t_s,
        };
        (from_mps.powi(2) + 2.0 * self.power_m2ps3 * since_s).sqrt()
    }
}

/// RK4 sub-steps per 0.1 s.
const SUB_STEPS_PER_100MS: f64 = 20.0;

/// One step of the KS model: the inputs (clipped to the input bounds, see [`clip_input`]) held
/// for `dt_s`, the model's state constraints applied as it applies them. A non-finite or
/// negative `dt_s` or a non-finite state returns the state unchanged.
#[must_use]
pub fn step_ks(state: KsState, input: KsInput, dt_s: f64, params: &VehicleParameters) -> KsState {
    let finite = [state.x_m, state.y_m, state.steering_angle_rad, state.velocity_mps, state.orientation_rad]
        .iter()
        .all(|value| value.is_finite());
    if !finite || !dt_s.is_finite() || dt_s <= 0.0 {
        return state;
    }
    let input = clip_input(input, params);
    let delta0 = state.steering_angle_rad;
    let rate = input.steering_rate_radps;
    let speed = SpeedProfile::new(state.velocity_mps, input.acceleration_mps2, params);
    let mut breaks: Vec<f64> = [steering_switch_s(delta0, rate, params), speed.power_switch_s(), speed.stop_s()]
        .into_iter()
        .flatten()
        .filter(|t| *t > 0.0 && *t < dt_s)
        .collect();
    breaks.push(dt_s);
    breaks.sort_by(f64::total_cmp);
    let wheelbase_m = params.wheelbase_m();
    let derivative = |t: f64, heading: f64| {
        let v = speed.at(t);
        let delta = steering_at(delta0, rate, t, params);
        [v * heading.cos(), v * heading.sin(), v * delta.tan() / wheelbase_m]
    };
    let mut pose = [state.x_m, state.y_m, state.orientation_rad];
    let mut t0 = 0.0;
    for t1 in breaks {
        let span = t1 - t0;
        let count = (span / 0.1 * SUB_STEPS_PER_100MS).ceil().max(1.0);
        let h = span / count;
        let mut t = t0;
        for _ in 0..count as usize {
            let k1 = derivative(t, pose[2]);
            let k2 = derivative(t + 0.5 * h, pose[2] + 0.5 * h * k1[2]);
            let k3 = derivative(t + 0.5 * h, pose[2] + 0.5 * h * k2[2]);
            let k4 = derivative(t + h, pose[2] + h * k3[2]);
            for (i, value) in pose.iter_mut().enumerate() {
                *value += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            t += h;
        }
        t0 = t1;
    }
    KsState {
        x_m: pose[0],
        y_m: pose[1],
        steering_angle_rad: steering_at(delta0, rate, dt_s, params),
        velocity_mps: speed.at(dt_s),
        orientation_rad: pose[2],
    }
}
