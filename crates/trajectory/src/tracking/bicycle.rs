//! The kinematic bicycle about the rear axle: its parameters and limits, its state (rear-axle
//! pose, speed, front-wheel angle), the command, and [`step_bicycle`], exact arcs over sub-steps.
//!
//! Read next: `controller.rs`, which drives it.

use super::{TrackingConfigError, positive};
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

/// The bicycle's state.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BicycleState {
    /// Pose of the rear axle's midpoint; the heading is the body's.
    pub rear_axle: Pose2,
    /// Speed of the rear axle, m/s (never negative).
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

    /// Direction of travel of the centre, radians: the body heading plus the centre's slip angle
    /// `atan(tan(steer) / 2)`.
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
    /// Wanted acceleration, m/s^2.
    pub accel_mps2: f64,
}

/// Sub-steps per [`step_bicycle`] call: each drives an exact arc at the sub-step's mean
/// steering angle.
const SUBSTEPS: u32 = 4;

/// Advances the bicycle by `dt_s` under `command`: the wheels turn towards the wanted angle at
/// most at the rate limit (and never past the angle limit), the speed changes at the wanted
/// acceleration within the limits and stops at zero (no reversing). Non-finite commands are
/// treated as "hold the wheels, coast".
#[must_use]
pub fn step_bicycle(params: &BicycleParams, state: &BicycleState, command: BicycleCommand, dt_s: f64) -> BicycleState {
    let steer_wanted = if command.steer_rad.is_finite() { command.steer_rad } else { state.steer_rad };
    let steer_wanted = steer_wanted.clamp(-params.max_steer_rad, params.max_steer_rad);
    let max_change = params.max_steer_rate_radps * dt_s;
    let steer_end = state.steer_rad + (steer_wanted - state.steer_rad).clamp(-max_change, max_change);
    let accel = if command.accel_mps2.is_finite() { command.accel_mps2 } else { 0.0 };
    let accel = accel.clamp(-params.max_decel_mps2, params.max_accel_mps2);
    let h = dt_s / f64::from(SUBSTEPS);
    let mut pose = state.rear_axle;
    let mut speed = state.speed_mps.max(0.0);
    for k in 0..SUBSTEPS {
        let fraction = (f64::from(k) + 0.5) / f64::from(SUBSTEPS);
        let steer = state.steer_rad + (steer_end - state.steer_rad) * fraction;
        let speed_end = speed + accel * h;
        let distance_m = if speed_end >= 0.0 { 0.5 * (speed + speed_end) * h } else { speed * speed / (-2.0 * accel) };
        pose = arc(&pose, distance_m, steer.tan() / params.wheelbase_m);
        speed = speed_end.max(0.0);
    }
    BicycleState { rear_axle: pose, speed_mps: speed, steer_rad: steer_end }
}
