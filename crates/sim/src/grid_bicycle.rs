//! The ego of the grid worlds (a parking lot, a maze, a street network) as a kinematic bicycle
//! under `trajectory::tracking`'s controller in its rear-axle mode: Hybrid A*'s plans are
//! rear-axle poses with the body heading and signed speeds, so the controller follows them
//! forward and in reverse (rear-wheel feedback per driving direction, a stop on each cusp),
//! with the steering rate, acceleration and deceleration limits of a real car. The world's ego
//! pose is then the bicycle's rear axle and the motion metrics see its own motion, not the
//! plan's points.
//!
//! The controller reads the true vehicle state (as the highway's bicycle does): the plan comes
//! from the localization estimate, so the estimate's error shows as the car tracking a plan
//! that starts a few centimetres off it.

use crate::bicycle::TrackingReport;
use common::geometry::Pose2;
use common::histogram::LogHistogram;
use common::messages::Trajectory;
use common::time::{Duration, Stamp};
use trajectory::tracking::{
    BicycleParams, BicycleState, PathTracker, RearWheelConfig, ReverseParams, StanleyConfig, TrackingConfigError,
    TrackingInput, TrackingState,
};

/// Fastest reverse the grid worlds' bicycle allows, m/s (above every shipped plan's speed).
pub const MAX_REVERSE_MPS: f64 = 5.0;
/// How fast the drivetrain and brakes change the acceleration, m/s^3: the controller's command
/// steps (a plan that starts, a cusp, the reference clock waiting for the wheels), a car's
/// actuators do not. Half the highway's 10 m/s^3 jerk limit, so lateral jerk has room.
pub const MAX_ACCEL_RATE_MPS3: f64 = 5.0;

/// The bicycle ego of a grid world and its tracking metrics.
#[derive(Debug, Clone)]
pub struct RearAxleDriver {
    tracker: PathTracker,
    vehicle: BicycleState,
    tracking: TrackingState,
    /// |Cross-track error| of the rear axle in micrometres.
    cross_track_um: LogHistogram,
    cross_track_max_at_s: f64,
    heading_error_max_rad: f64,
    along_track_max_m: f64,
    max_steer_rad: f64,
    ticks_without_plan: u64,
    /// The acceleration the actuators deliver now, m/s^2.
    accel_mps2: f64,
}

impl RearAxleDriver {
    /// A bicycle with `params` standing at rear-axle pose `start` (straight wheels), tracked with
    /// `config`'s longitudinal gains and the rear-wheel law's default gains.
    pub fn new(params: BicycleParams, config: StanleyConfig, start: Pose2) -> Result<Self, TrackingConfigError> {
        let tracker = PathTracker::for_rear_axle_plans(
            config,
            RearWheelConfig::default(),
            params,
            ReverseParams::up_to(MAX_REVERSE_MPS),
        )?;
        let vehicle = BicycleState::from_rear_axle(start, 0.0);
        Ok(Self {
            tracker,
            tracking: TrackingState::for_vehicle(&vehicle),
            vehicle,
            cross_track_um: LogHistogram::default(),
            cross_track_max_at_s: 0.0,
            heading_error_max_rad: 0.0,
            along_track_max_m: 0.0,
            max_steer_rad: 0.0,
            ticks_without_plan: 0,
            accel_mps2: 0.0,
        })
    }

    /// One tick from `now` on `plan` (braking to a stop without one); returns the new rear-axle
    /// pose and signed speed.
    pub fn drive(&mut self, plan: Option<&Trajectory>, now: Stamp, dt_s: f64) -> (Pose2, f64) {
        let empty = Trajectory::default();
        let input = TrackingInput { now, dt_s, plan: plan.unwrap_or(&empty), vehicle: self.vehicle };
        let (output, tracking) = self.tracker.step(self.tracking, &input);
        self.tracking = tracking;
        let step = MAX_ACCEL_RATE_MPS3 * dt_s;
        self.accel_mps2 = output.command.accel_mps2.clamp(self.accel_mps2 - step, self.accel_mps2 + step);
        let command = trajectory::tracking::BicycleCommand { accel_mps2: self.accel_mps2, ..output.command };
        self.vehicle = self.tracker.drive(&self.vehicle, command, dt_s);
        if self.vehicle.speed_mps == 0.0 && output.command.accel_mps2.abs() < step {
            // At rest the brakes hold without a ramp.
            self.accel_mps2 = 0.0;
        }
        self.max_steer_rad = self.max_steer_rad.max(self.vehicle.steer_rad.abs());
        if plan.is_some_and(|p| !p.points.is_empty()) {
            if output.on_plan {
                let cross_track_um = output.cross_track_m.abs() * 1e6;
                if cross_track_um.is_finite() {
                    if cross_track_um > self.cross_track_um.max() {
                        self.cross_track_max_at_s = (now + Duration::from_secs_f64(dt_s)).as_secs_f64();
                    }
                    self.cross_track_um.record(cross_track_um);
                }
                if output.heading_error_rad.is_finite() {
                    self.heading_error_max_rad = self.heading_error_max_rad.max(output.heading_error_rad.abs());
                }
                if output.along_track_m.is_finite() {
                    self.along_track_max_m = self.along_track_max_m.max(output.along_track_m.abs());
                }
            } else {
                self.ticks_without_plan += 1;
            }
        }
        (self.vehicle.rear_axle, self.vehicle.speed_mps)
    }

    /// The tracking errors so far (of the rear axle against the plan's path).
    #[must_use]
    pub fn report(&self) -> TrackingReport {
        TrackingReport {
            cross_track_p50_m: self.cross_track_um.quantile(0.5) * 1e-6,
            cross_track_max_m: self.cross_track_um.max() * 1e-6,
            cross_track_max_at_s: self.cross_track_max_at_s,
            heading_error_max_rad: self.heading_error_max_rad,
            along_track_max_m: self.along_track_max_m,
            max_steer_rad: self.max_steer_rad,
            replans_off_plan: 0,
            ticks_without_plan: self.ticks_without_plan,
        }
    }
}
