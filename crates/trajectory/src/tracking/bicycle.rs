//! The kinematic bicycle about the rear axle: its parameters and limits, its reverse gear
//! ([`ReverseParams`]), its state (rear-axle pose, signed speed, front-wheel angle), the command,
//! and [`step_bicycle_signed`] / [`step_bicycle`] (forward only), exact arcs over sub-steps.
//!
//! Read next: `controller.rs`, which drives it.

use super::{TrackingConfigError, non_negative, positive};
use common::geometry::{Pose2, Vec2};
use common::motion::arc;
use serde::{Deserialize, Serialize};

/// The vehicle: geometry and actuator limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BicycleParams {
    /// Distance between the axles, metres.
    pub wheelbase_m: f64,
    /// Largest front-wheel angle either way, radians (below pi/2).
    pub max_steer_rad: f64,
    /// Largest rate of change of the front-wheel angle, rad/s.
    pub max_steer_rate_radps: f64,
    /// Largest forward acceleration, m/s^2.
    pub max_accel_mps2: f64,
    /// Largest deceleration (a positive number), m/s^2.
    pub max_decel_mps2: f64,
}

impl Default for BicycleParams {
    fn default() -> Self {
        Self {
            wheelbase_m: 2.8,
            max_steer_rad: 0.6,
            max_steer_rate_radps: 0.5,
            max_accel_mps2: 3.0,
            max_decel_mps2: 8.0,
        }
    }
}

impl BicycleParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), TrackingConfigError> {
        positive("wheelbase_m", self.wheelbase_m)?;
        positive("max_steer_rad", self.max_steer_rad)?;
        if self.max_steer_rad >= 1.5 {
            return Err(TrackingConfigError {
                field: "max_steer_rad",
                problem: format!("must be below 1.5 rad, got {}", self.max_steer_rad),
            });
        }
        positive("max_steer_rate_radps", self.max_steer_rate_radps)?;
        positive("max_accel_mps2", self.max_accel_mps2)?;
        positive("max_decel_mps2", self.max_decel_mps2)
    }
}

/// The bicycle's reverse gear (a separate type so that [`BicycleParams`] keeps its fields).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReverseParams {
    /// Largest speed in reverse, m/s (a positive number; 0: the vehicle never reverses).
    pub max_reverse_speed_mps: f64,
}

impl ReverseParams {
    /// No reverse gear: [`step_bicycle_signed`] with it is [`step_bicycle`].
    pub const NONE: Self = Self { max_reverse_speed_mps: 0.0 };

    /// A reverse gear up to `max_reverse_speed_mps`.
    #[must_use]
    pub fn up_to(max_reverse_speed_mps: f64) -> Self {
        Self { max_reverse_speed_mps }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), TrackingConfigError> {
        non_negative("max_reverse_speed_mps", self.max_reverse_speed_mps)
    }

    /// Whether the vehicle may drive backwards.
    #[must_use]
    pub fn allows_reverse(&self) -> bool {
        self.max_reverse_speed_mps > 0.0
    }
}

impl Default for ReverseParams {
    /// 2 m/s, a parking manoeuvre's reverse speed.
    fn default() -> Self {
        Self { max_reverse_speed_mps: 2.0 }
    }
}

/// The bicycle's state.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BicycleState {
    /// Pose of the rear axle's midpoint; the heading is the body's.
    pub rear_axle: Pose2,
    /// Speed of the rear axle along the body heading, m/s (negative in reverse; never negative
    /// under [`step_bicycle`]).
    pub speed_mps: f64,
    /// Front-wheel angle, radians (positive turns left).
    pub steer_rad: f64,
}

impl BicycleState {
    /// A vehicle with straight wheels whose centre is at `centre` (its heading the body's).
    #[must_use]
    pub fn from_centre(centre: Pose2, speed_mps: f64, params: &BicycleParams) -> Self {
        let rear = centre.position() - 0.5 * params.wheelbase_m * centre.direction();
        Self {
            rear_axle: Pose2::new(rear.x, rear.y, centre.heading_rad),
            speed_mps: speed_mps.max(0.0),
            steer_rad: 0.0,
        }
    }

    /// A vehicle with straight wheels whose rear axle is at `rear_axle` (its heading the body's)
    /// moving at `speed_mps` (signed), the convention of Hybrid A*'s plans.
    #[must_use]
    pub fn from_rear_axle(rear_axle: Pose2, speed_mps: f64) -> Self {
        Self { rear_axle, speed_mps, steer_rad: 0.0 }
    }

    /// The vehicle centre (half a wheelbase ahead of the rear axle).
    #[must_use]
    pub fn centre(&self, params: &BicycleParams) -> Vec2 {
        self.rear_axle.position() + 0.5 * params.wheelbase_m * self.rear_axle.direction()
    }

    /// The front axle's midpoint.
    #[must_use]
    pub fn front_axle(&self, params: &BicycleParams) -> Vec2 {
        self.rear_axle.position() + params.wheelbase_m * self.rear_axle.direction()
    }

    /// Direction of travel of the centre driving forward, radians: the body heading plus the
    /// centre's slip angle `atan(tan(steer) / 2)` (in reverse the centre moves the opposite way).
    #[must_use]
    pub fn centre_course_rad(&self) -> f64 {
        self.rear_axle.heading_rad + (0.5 * self.steer_rad.tan()).atan()
    }

    /// Speed of the centre, m/s (the rear axle's over the cosine of the slip angle).
    #[must_use]
    pub fn centre_speed_mps(&self) -> f64 {
        self.speed_mps * (1.0 + 0.25 * self.steer_rad.tan().powi(2)).sqrt()
    }

    /// The centre's pose with its direction of travel as heading (the convention of the planned
    /// points).
    #[must_use]
    pub fn centre_pose(&self, params: &BicycleParams) -> Pose2 {
        let centre = self.centre(params);
        Pose2::new(centre.x, centre.y, self.centre_course_rad())
    }

    /// Whether every field is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.rear_axle.is_finite() && self.speed_mps.is_finite() && self.steer_rad.is_finite()
    }
}

/// What the controller asks of the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BicycleCommand {
    /// Wanted front-wheel angle, radians.
    pub steer_rad: f64,
    /// Wanted acceleration along the body heading, m/s^2 (signed as the speed: negative brakes
    /// a vehicle moving forward and speeds up one in reverse).
    pub accel_mps2: f64,
}

/// Sub-steps per [`step_bicycle`] call: each drives an exact arc at the sub-step's mean
/// steering angle.
const SUBSTEPS: u32 = 4;

/// Advances the bicycle by `dt_s` under `command`, forward only: [`step_bicycle_signed`] without
/// a reverse gear. The wheels turn towards the wanted angle at most at the rate limit (and never
/// past the angle limit), the speed changes at the wanted acceleration within the limits and
/// stops at zero (no reversing; a negative speed in `state` is read as 0). Non-finite commands
/// are treated as "hold the wheels, coast".
#[must_use]
pub fn step_bicycle(params: &BicycleParams, state: &BicycleState, command: BicycleCommand, dt_s: f64) -> BicycleState {
    step_bicycle_signed(params, &ReverseParams::NONE, state, command, dt_s)
}

/// Advances the bicycle by `dt_s` under `command`, forward or in reverse.
///
/// The direction of travel over the step is the sign of the speed; from rest, the sign of the
/// wanted acceleration (reverse only with a reverse gear). Along that direction the acceleration
/// is limited to `max_accel_mps2` speeding up and `max_decel_mps2` slowing down, whichever way
/// the vehicle moves, and it does not speed up past `max_reverse_speed_mps` in reverse. A speed
/// that reaches zero stays there for the rest of the step: a change of direction is a stop, then
/// a start in the other direction on a later step (a gear change takes at least the rest of
/// the step). Non-finite commands are treated as "hold the wheels, coast"; a NaN speed as rest.
#[must_use]
pub fn step_bicycle_signed(
    params: &BicycleParams,
    reverse: &ReverseParams,
    state: &BicycleState,
    command: BicycleCommand,
    dt_s: f64,
) -> BicycleState {
    let steer_wanted = if command.steer_rad.is_finite() { command.steer_rad } else { state.steer_rad };
    let steer_wanted = steer_wanted.clamp(-params.max_steer_rad, params.max_steer_rad);
    let max_change = params.max_steer_rate_radps * dt_s;
    let steer_end = state.steer_rad + (steer_wanted - state.steer_rad).clamp(-max_change, max_change);
    let accel = if command.accel_mps2.is_finite() { command.accel_mps2 } else { 0.0 };
    let reversing = reverse.allows_reverse();
    let start_speed = if reversing && state.speed_mps < 0.0 { state.speed_mps } else { state.speed_mps.max(0.0) };
    // +1 forward, -1 in reverse; the arithmetic forward is the forward-only model's, term for term.
    let direction = if start_speed < 0.0 || (start_speed == 0.0 && accel < 0.0 && reversing) { -1.0 } else { 1.0 };
    let accel = (direction * accel).clamp(-params.max_decel_mps2, params.max_accel_mps2);
    let h = dt_s / f64::from(SUBSTEPS);
    let mut pose = state.rear_axle;
    let mut speed = direction * start_speed;
    for k in 0..SUBSTEPS {
        let fraction = (f64::from(k) + 0.5) / f64::from(SUBSTEPS);
        let steer = state.steer_rad + (steer_end - state.steer_rad) * fraction;
        let mut speed_end = speed + accel * h;
        if direction < 0.0 && accel > 0.0 {
            speed_end = speed_end.min(reverse.max_reverse_speed_mps.max(speed));
        }
        let distance_m = if speed_end >= 0.0 { 0.5 * (speed + speed_end) * h } else { speed * speed / (-2.0 * accel) };
        pose = arc(&pose, direction * distance_m, steer.tan() / params.wheelbase_m);
        speed = speed_end.max(0.0);
    }
    let speed_mps = if direction > 0.0 {
        speed
    } else if speed == 0.0 {
        0.0
    } else {
        -speed
    };
    BicycleState { rear_axle: pose, speed_mps, steer_rad: steer_end }
}
