//! Path tracking: a kinematic bicycle with actuator limits and the controller that drives it
//! along a timed plan ([`Trajectory`](common::messages::Trajectory)), read in one of two frames
//! ([`PlanFrame`]): vehicle-centre points with the direction of travel as heading, driven
//! forward (the Frenet / highway planners', the default), or rear-axle points with the body
//! heading, signed speeds and cusps (Hybrid A*'s, for parking and multi-point turns).
//!
//! - [`BicycleParams`] / [`BicycleState`] / [`step_bicycle_signed`]: the kinematic bicycle about
//!   the rear axle (state: rear-axle pose, signed speed, front-wheel angle), integrated exactly
//!   on arcs over sub-steps, with a steering-angle limit, a steering-rate limit, acceleration /
//!   deceleration limits along the direction of travel and, with a [`ReverseParams`] gear, a
//!   reverse speed limit. A change of direction is a stop, then a start the other way on a later
//!   step. [`step_bicycle`] is the forward-only vehicle (no reverse gear: it never reverses).
//!   The vehicle centre is half a wheelbase ahead of the rear axle.
//! - [`PathTracker::new`], centre plans: lateral control by the Stanley law (Thrun et al. 2006,
//!   "Stanley: the robot that won the DARPA Grand Challenge", eq. 9; Hoffmann et al. 2007): the
//!   path's heading at the front axle's nearest point minus the body heading, plus
//!   `atan(k e / (v_soft + v))` on the front axle's cross-track error `e` (less the front axle's
//!   off-tracking on a turn, so the centre, not the front axle, settles on the path), plus an
//!   optional yaw-rate damping term on the plan's curvature, smoothed by two first-order stages
//!   (see [`PathTracker::step`] for why). Longitudinal control: feed-forward of the plan's
//!   acceleration plus PI on the speed error and P on the position error along the path, both
//!   against the plan's point for the current time.
//! - [`PathTracker::for_rear_axle_plans`], rear-axle plans: rear-wheel position feedback
//!   (Samson 1995; Paden et al. 2016, "A Survey of Motion Planning and Control Techniques for
//!   Self-Driving Urban Vehicles", section V-B.2), one law for both directions since it is
//!   stable driven either way and needs only the sign of the speed, with the curvature
//!   feed-forward read a little ahead ([`RearWheelConfig`]); the same longitudinal law, signed,
//!   on the rear axle. The plan is cut into direction segments at its cusps and the
//!   nearest-point search stays on the segment the time reference is on (during the pause at a
//!   cusp, the next one, so the wheels turn on the spot towards it), so it never jumps across a
//!   cusp; the position term brings the vehicle to rest on the cusp. The reference runs on a clock
//!   that stops while the vehicle stands with its wheels away from the law's angle and slows
//!   while they lag it (a planned pause is shorter than a lock-to-lock turn of rate-limited
//!   wheels, and a vehicle late onto a full-lock arc has no steering left to regain it), so the
//!   vehicle may arrive a few seconds after the plan. Within a segment the command never starts
//!   motion against the segment's direction.
//! - [`PathTracker::step`] is a pure function: its state ([`TrackingState`]: the speed-error
//!   integral, the smoother, the segment direction and the reference delay) goes in and comes
//!   out explicitly; [`PathTracker::drive`] advances the vehicle it was built for.
//! - [`path_error`]: the signed cross-track and heading error of a pose against a plan's path
//!   (for metrics and replanning decisions).
//!
//! The plan's path is read as the polyline through its points with heading and curvature
//! interpolated linearly between them, so the errors change continuously as the vehicle passes
//! a point (a heading taken per segment would step by `curvature * spacing` at every point and
//! the steering with it). Signs: positive cross-track error is left of the path (on rear-axle
//! plans: left of its body heading), positive heading error means the path points left of the
//! vehicle, positive steering turns left, positive speed and acceleration point along the body
//! heading.
//!
//! Bad input gives a documented degraded output, never a panic or a NaN: a non-finite vehicle
//! state gives straight wheels and braking (to rest, on rear-axle plans), an empty plan or one
//! that does not cover the time (not started or in the past) brakes with `on_plan` false.
//!
//! Architecture invariant (as the rest of the crate): no IO, no clocks, no randomness; every
//! output is finite for finite input; no allocation per step.
//!
//! Files: `bicycle.rs` (the vehicle model), `path.rs` (the plan read as a path and as a timed
//! reference), `controller.rs` (the gains, the controller's state and [`PathTracker::step`]),
//! `rear_axle.rs` (the rear-axle mode) and `segments.rs` (a plan's direction segments).

mod bicycle;
mod controller;
mod path;
mod rear_axle;
mod segments;
#[cfg(test)]
mod tests;

pub use bicycle::{BicycleCommand, BicycleParams, BicycleState, ReverseParams, step_bicycle, step_bicycle_signed};
pub use controller::{PathTracker, SegmentHint, StanleyConfig, TrackingInput, TrackingOutput, TrackingState};
pub use path::{PathError, path_error};
pub use rear_axle::{PlanFrame, RearWheelConfig};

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
