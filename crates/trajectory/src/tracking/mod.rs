//! Path tracking: a kinematic bicycle with actuator limits and the controller that drives it
//! along a timed plan ([`Trajectory`](common::messages::Trajectory) of vehicle-centre points,
//! as the planners here produce).
//!
//! - [`BicycleParams`] / [`BicycleState`] / [`step_bicycle`]: the kinematic bicycle about the rear
//!   axle (state: rear-axle pose, speed, front-wheel angle), integrated exactly on arcs over
//!   sub-steps, with a steering-angle limit, a steering-rate limit and acceleration / deceleration
//!   limits. It never reverses. The vehicle centre is half a wheelbase ahead of the rear axle.
//! - [`PathTracker`]: lateral control by the Stanley law (Thrun et al. 2006, "Stanley: the robot
//!   that won the DARPA Grand Challenge", eq. 9; Hoffmann et al. 2007): the path's heading at the
//!   front axle's nearest point minus the body heading, plus `atan(k e / (v_soft + v))` on the
//!   front axle's cross-track error `e` (less the front axle's off-tracking on a turn, so the
//!   centre, not the front axle, settles on the path), plus an optional yaw-rate damping term on the plan's
//!   curvature, smoothed by two first-order stages (see [`PathTracker::step`] for why).
//!   Longitudinal control: feed-forward of the plan's acceleration plus PI on the speed
//!   error and P on the position error along the path, both against the plan's point for the
//!   current time. [`PathTracker::step`] is a pure function: its state ([`TrackingState`], the
//!   speed-error integral) goes in and comes out explicitly.
//! - [`path_error`]: the signed cross-track and heading error of a pose against a plan's path
//!   (for metrics and replanning decisions).
//!
//! The plan's path is read as the polyline through its points with heading and curvature
//! interpolated linearly between them, so the errors change continuously as the vehicle passes
//! a point (a heading taken per segment would step by `curvature * spacing` at every point and
//! the steering with it). Signs: positive cross-track error is left of the path, positive
//! heading error means the path points left of the vehicle, positive steering turns left.
//!
//! Architecture invariant (as the rest of the crate): no IO, no clocks, no randomness; every
//! output is finite for finite input; no allocation per step.
//!
//! Files: `bicycle.rs` (the vehicle model), `path.rs` (the plan read as a path and as a timed
//! reference), `controller.rs` (the gains, the controller's state and [`PathTracker::step`]).

mod bicycle;
mod controller;
mod path;
#[cfg(test)]
mod tests;

pub use bicycle::{BicycleCommand, BicycleParams, BicycleState, step_bicycle};
pub use controller::{PathTracker, StanleyConfig, TrackingInput, TrackingOutput, TrackingState};
pub use path::{PathError, path_error};

/// A parameter value that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("tracking config: `{field}` {problem}")]
pub struct TrackingConfigError {
    /// The offending field.
    pub field: &'static str,
    /// What is wrong with it.
    pub problem: String,
}

pub(super) fn positive(field: &'static str, value: f64) -> Result<(), TrackingConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(TrackingConfigError { field, problem: format!("must be positive and finite, got {value}") })
    }
}

pub(super) fn non_negative(field: &'static str, value: f64) -> Result<(), TrackingConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(TrackingConfigError { field, problem: format!("must be non-negative and finite, got {value}") })
    }
}
