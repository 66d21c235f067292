//! Path tracking: a kinematic bicycle with actuator limits and the controller that drives it
//! along a timed plan ([`Trajectory`] of vehicle-centre points, as the planners here produce).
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

use common::geometry::{Pose2, Vec2};
use common::messages::{Trajectory, TrajectoryPoint};
use common::motion::arc;
use common::time::{Duration, Stamp};
use common::units::angle_diff;
use serde::{Deserialize, Serialize};

/// A parameter value that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("tracking config: `{field}` {problem}")]
pub struct TrackingConfigError {
    /// The offending field.
    pub field: &'static str,
    /// What is wrong with it.
    pub problem: String,
}

fn positive(field: &'static str, value: f64) -> Result<(), TrackingConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(TrackingConfigError { field, problem: format!("must be positive and finite, got {value}") })
    }
}

fn non_negative(field: &'static str, value: f64) -> Result<(), TrackingConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(TrackingConfigError { field, problem: format!("must be non-negative and finite, got {value}") })
    }
}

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

/// The controller's gains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StanleyConfig {
    /// Stanley's `k`: the cross-track error decays at about this rate, 1/s.
    pub cross_track_gain_1ps: f64,
    /// Added to the speed in `atan(k e / (v_soft + v))`, so the law stays gentle near
    /// standstill, m/s.
    pub softening_speed_mps: f64,
    /// Yaw-rate damping: `+ gain * (v * plan curvature - yaw rate)` on the steering, seconds
    /// (0 turns it off).
    pub yaw_damping_s: f64,
    /// P gain on the speed error, 1/s.
    pub speed_gain_1ps: f64,
    /// I gain on the speed error, 1/s^2.
    pub speed_integral_gain_1ps2: f64,
    /// Bound on the speed-error integral (anti-windup), metres.
    pub speed_integral_limit_m: f64,
    /// P gain on the position error along the path, 1/s^2.
    pub position_gain_1ps2: f64,
    /// Deceleration when the plan does not cover the current time, m/s^2.
    pub starved_decel_mps2: f64,
    /// Time constant of each of the two first-order stages that smooth the steering command,
    /// seconds (0: unsmoothed). See [`PathTracker::step`].
    pub steer_smoothing_s: f64,
}

impl Default for StanleyConfig {
    fn default() -> Self {
        Self {
            cross_track_gain_1ps: 1.0,
            softening_speed_mps: 1.0,
            yaw_damping_s: 0.0,
            speed_gain_1ps: 2.0,
            speed_integral_gain_1ps2: 0.1,
            speed_integral_limit_m: 2.0,
            position_gain_1ps2: 1.0,
            starved_decel_mps2: 2.0,
            steer_smoothing_s: 0.1,
        }
    }
}

impl StanleyConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), TrackingConfigError> {
        non_negative("cross_track_gain_1ps", self.cross_track_gain_1ps)?;
        positive("softening_speed_mps", self.softening_speed_mps)?;
        non_negative("yaw_damping_s", self.yaw_damping_s)?;
        non_negative("speed_gain_1ps", self.speed_gain_1ps)?;
        non_negative("speed_integral_gain_1ps2", self.speed_integral_gain_1ps2)?;
        non_negative("speed_integral_limit_m", self.speed_integral_limit_m)?;
        non_negative("position_gain_1ps2", self.position_gain_1ps2)?;
        positive("starved_decel_mps2", self.starved_decel_mps2)?;
        non_negative("steer_smoothing_s", self.steer_smoothing_s)
    }
}

/// The controller's state between steps.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TrackingState {
    /// Integral of the speed error, metres (bounded by `speed_integral_limit_m`).
    pub speed_error_integral_m: f64,
    /// Output of the steering smoother's first stage, radians.
    pub steer_stage_rad: f64,
    /// The smoothed steering command of the previous step, radians.
    pub steer_command_rad: f64,
}

impl TrackingState {
    /// The state for starting on a vehicle: no integral, the smoother at its wheel angle.
    #[must_use]
    pub fn for_vehicle(vehicle: &BicycleState) -> Self {
        let steer = if vehicle.steer_rad.is_finite() { vehicle.steer_rad } else { 0.0 };
        Self { speed_error_integral_m: 0.0, steer_stage_rad: steer, steer_command_rad: steer }
    }
}

/// One controller step's input.
#[derive(Debug, Clone, Copy)]
pub struct TrackingInput<'a> {
    /// The time the command takes effect (the start of the step).
    pub now: Stamp,
    /// How long the command is held, seconds.
    pub dt_s: f64,
    /// The plan to follow.
    pub plan: &'a Trajectory,
    /// The vehicle.
    pub vehicle: BicycleState,
}

/// One controller step's output: the command and the errors it acted on.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TrackingOutput {
    /// The command (within the vehicle's angle and acceleration limits).
    pub command: BicycleCommand,
    /// The front axle's signed distance from the path, metres (positive: left of it).
    pub cross_track_m: f64,
    /// Path heading at the front axle's nearest point minus the body heading, radians.
    pub heading_error_rad: f64,
    /// How far the centre is behind the plan's point for `now`, along the path, metres.
    pub along_track_m: f64,
    /// Plan speed for `now` minus the centre's speed, m/s.
    pub speed_error_mps: f64,
    /// False when the plan does not cover `now` (the command then brakes).
    pub on_plan: bool,
}

/// Where a point lies against a plan's path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathError {
    /// Signed distance from the path, metres (positive: left of it).
    pub cross_track_m: f64,
    /// Path heading at the nearest point minus the given heading, radians.
    pub heading_error_rad: f64,
    /// Path curvature at the nearest point, 1/m.
    pub curvature_1pm: f64,
    /// Index of the segment of the nearest point (the path from point `index` to `index + 1`).
    pub segment: usize,
}

/// The nearest point of a plan's path to `position`, and the errors of a vehicle there heading
/// `heading_rad`. The first and last segments extend beyond the plan's ends; a plan whose points
/// all coincide is read as a line through them along the first point's heading. `None` for an
/// empty plan or non-finite input.
#[must_use]
pub fn path_error(plan: &Trajectory, position: Vec2, heading_rad: f64) -> Option<PathError> {
    if !(position.is_finite() && heading_rad.is_finite()) {
        return None;
    }
    let points = &plan.points;
    let last_segment = points.len().checked_sub(2);
    let mut best: Option<(f64, usize, f64, Vec2)> = None;
    for (index, pair) in points.windows(2).enumerate() {
        let start = Vec2::new(pair[0].x_m, pair[0].y_m);
        let chord = Vec2::new(pair[1].x_m, pair[1].y_m) - start;
        let length_squared = chord.length_squared();
        if !(length_squared > 1e-18) {
            continue;
        }
        let mut fraction = (position - start).dot(chord) / length_squared;
        if index > 0 {
            fraction = fraction.max(0.0);
        }
        if Some(index) != last_segment {
            fraction = fraction.min(1.0);
        }
        let foot = start + fraction * chord;
        let distance_squared = (position - foot).length_squared();
        if best.is_none_or(|(best_distance, ..)| distance_squared < best_distance) {
            best = Some((distance_squared, index, fraction, chord));
        }
    }
    let Some((_, segment, fraction, chord)) = best else {
        let point = points.first()?;
        let offset = position - Vec2::new(point.x_m, point.y_m);
        let along = Pose2::new(0.0, 0.0, point.heading_rad).direction();
        return Some(PathError {
            cross_track_m: along.perp_dot(offset),
            heading_error_rad: angle_diff(point.heading_rad, heading_rad),
            curvature_1pm: point.curvature_1pm,
            segment: 0,
        });
    };
    let (lower, upper) = (&points[segment], &points[segment + 1]);
    let weight = fraction.clamp(0.0, 1.0);
    let path_heading = lower.heading_rad + angle_diff(upper.heading_rad, lower.heading_rad) * weight;
    let start = Vec2::new(lower.x_m, lower.y_m);
    let cross_track_m = chord.normalize().perp_dot(position - start);
    Some(PathError {
        cross_track_m,
        heading_error_rad: angle_diff(path_heading, heading_rad),
        curvature_1pm: lower.curvature_1pm + (upper.curvature_1pm - lower.curvature_1pm) * weight,
        segment,
    })
}

/// The plan's point for `time`, every field interpolated linearly between the neighbouring
/// points (the heading along the shorter way round); `None` outside the plan's time span.
#[must_use]
pub fn reference_at(plan: &Trajectory, time: Stamp) -> Option<TrajectoryPoint> {
    let points = &plan.points;
    let after = points.partition_point(|p| p.stamp < time);
    let upper = *points.get(after)?;
    if upper.stamp == time {
        return Some(upper);
    }
    let lower = *points.get(after.checked_sub(1)?)?;
    let span_s = upper.stamp.since(lower.stamp).as_secs_f64();
    let fraction = if span_s > 0.0 { time.since(lower.stamp).as_secs_f64() / span_s } else { 1.0 };
    let lerp = |a: f64, b: f64| a + (b - a) * fraction;
    Some(TrajectoryPoint {
        stamp: time,
        x_m: lerp(lower.x_m, upper.x_m),
        y_m: lerp(lower.y_m, upper.y_m),
        heading_rad: lower.heading_rad + angle_diff(upper.heading_rad, lower.heading_rad) * fraction,
        speed_mps: lerp(lower.speed_mps, upper.speed_mps),
        accel_mps2: lerp(lower.accel_mps2, upper.accel_mps2),
        curvature_1pm: lerp(lower.curvature_1pm, upper.curvature_1pm),
    })
}

/// The path-tracking controller: Stanley steering, feed-forward + PI + P longitudinal control.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathTracker {
    config: StanleyConfig,
    params: BicycleParams,
}

impl PathTracker {
    /// A controller for a vehicle, from validated gains and parameters.
    pub fn new(config: StanleyConfig, params: BicycleParams) -> Result<Self, TrackingConfigError> {
        config.validate()?;
        params.validate()?;
        Ok(Self { config, params })
    }

    /// The gains.
    #[must_use]
    pub fn config(&self) -> &StanleyConfig {
        &self.config
    }

    /// The vehicle parameters.
    #[must_use]
    pub fn params(&self) -> &BicycleParams {
        &self.params
    }

    /// One control step: the command for the vehicle over `[now, now + dt_s]` and the next
    /// state. Pure: the same state and input give the same result.
    ///
    /// The Stanley steering passes two first-order stages of `steer_smoothing_s` each before it
    /// is commanded. The vehicle centre sits half a wheelbase ahead of the rear axle, so its
    /// lateral acceleration holds `v / 2` times the steering rate and its jerk `v / 2` times the
    /// steering acceleration: a step in the raw command (a new plan bends the path ahead of the
    /// front axle differently) would be a jerk spike of tens of m/s^3 at town speeds. Smoothed
    /// twice, the steering rate is continuous. A plan that does not cover
    /// `now` makes the command brake at `starved_decel_mps2` (still steering along the path when
    /// it has one); a non-finite vehicle state gives a braking, straight-wheel command.
    #[must_use]
    pub fn step(&self, state: TrackingState, input: &TrackingInput<'_>) -> (TrackingOutput, TrackingState) {
        let params = &self.params;
        let config = &self.config;
        let vehicle = input.vehicle;
        let dt_s = if input.dt_s.is_finite() { input.dt_s.max(0.0) } else { 0.0 };
        let brake = -config.starved_decel_mps2.min(params.max_decel_mps2);
        if !vehicle.is_finite() {
            let command = BicycleCommand { steer_rad: 0.0, accel_mps2: brake };
            return (TrackingOutput { command, ..TrackingOutput::default() }, TrackingState::default());
        }
        let state = TrackingState {
            steer_stage_rad: if state.steer_stage_rad.is_finite() { state.steer_stage_rad } else { vehicle.steer_rad },
            steer_command_rad: if state.steer_command_rad.is_finite() {
                state.steer_command_rad
            } else {
                vehicle.steer_rad
            },
            ..state
        };
        let speed = vehicle.speed_mps.max(0.0);
        let heading = vehicle.rear_axle.heading_rad;

        // Lateral: Stanley at the front axle.
        let lateral = path_error(input.plan, vehicle.front_axle(params), heading);
        let steer_rad = match lateral {
            Some(error) => {
                // On a turn of curvature k with the centre on the path, the front axle runs
                // 3/8 L^2 k outside it (radii sqrt(R^2 + L^2) and sqrt(R^2 + L^2 / 4) about the
                // rear axle's R): that offset is the front axle's target, not zero.
                let off_tracking_m = 0.375 * params.wheelbase_m * params.wheelbase_m * error.curvature_1pm;
                let cross_track_m = error.cross_track_m + off_tracking_m;
                let correction =
                    (config.cross_track_gain_1ps * cross_track_m / (config.softening_speed_mps + speed)).atan();
                let yaw_rate_radps = speed * vehicle.steer_rad.tan() / params.wheelbase_m;
                let damping = config.yaw_damping_s * (speed * error.curvature_1pm - yaw_rate_radps);
                error.heading_error_rad - correction + damping
            }
            None => vehicle.steer_rad,
        };
        let steer_rad = steer_rad.clamp(-params.max_steer_rad, params.max_steer_rad);
        let steer_rad = if steer_rad.is_finite() { steer_rad } else { vehicle.steer_rad };
        let (steer_stage_rad, steer_rad) = if config.steer_smoothing_s > 0.0 {
            let alpha = 1.0 - (-dt_s / config.steer_smoothing_s).exp();
            let stage = state.steer_stage_rad + alpha * (steer_rad - state.steer_stage_rad);
            (stage, state.steer_command_rad + alpha * (stage - state.steer_command_rad))
        } else {
            (steer_rad, steer_rad)
        };

        // Longitudinal: the plan's point for now, its acceleration over the step.
        let centre = vehicle.centre(params);
        let centre_speed = vehicle.centre_speed_mps();
        let half_step = Duration::from_secs_f64(0.5 * dt_s);
        let reference = reference_at(input.plan, input.now);
        let (accel_mps2, along_track_m, speed_error_mps, integral_m) = match reference {
            Some(point) => {
                let feed_forward =
                    reference_at(input.plan, input.now + half_step).map_or(point.accel_mps2, |p| p.accel_mps2);
                let tangent = point.pose().direction();
                let along_track_m = (point.pose().position() - centre).dot(tangent);
                let speed_error_mps = point.speed_mps - centre_speed;
                let limit = config.speed_integral_limit_m;
                let integral_m = (state.speed_error_integral_m + speed_error_mps * dt_s).clamp(-limit, limit);
                let accel = feed_forward
                    + config.speed_gain_1ps * speed_error_mps
                    + config.speed_integral_gain_1ps2 * integral_m
                    + config.position_gain_1ps2 * along_track_m;
                (accel, along_track_m, speed_error_mps, integral_m)
            }
            None => (brake, 0.0, 0.0, 0.0),
        };
        // Anti-windup: the integral does not grow while the command saturates in its direction.
        let saturated = accel_mps2 > params.max_accel_mps2 || accel_mps2 < -params.max_decel_mps2;
        let integral_m = if saturated && integral_m.abs() > state.speed_error_integral_m.abs() {
            state.speed_error_integral_m
        } else {
            integral_m
        };
        let accel_mps2 = if accel_mps2.is_finite() { accel_mps2 } else { brake };
        let command = BicycleCommand {
            steer_rad: if steer_rad.is_finite() { steer_rad } else { vehicle.steer_rad },
            accel_mps2: accel_mps2.clamp(-params.max_decel_mps2, params.max_accel_mps2),
        };
        let output = TrackingOutput {
            command,
            cross_track_m: lateral.map_or(0.0, |e| e.cross_track_m),
            heading_error_rad: lateral.map_or(0.0, |e| e.heading_error_rad),
            along_track_m,
            speed_error_mps,
            on_plan: reference.is_some(),
        };
        let finite_or = |value: f64, fallback: f64| if value.is_finite() { value } else { fallback };
        let next = TrackingState {
            speed_error_integral_m: finite_or(integral_m, 0.0),
            steer_stage_rad: finite_or(steer_stage_rad, vehicle.steer_rad),
            steer_command_rad: command.steer_rad,
        };
        (output, next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT_S: f64 = 0.02;

    /// A plan along a circle of `radius_m` (left turn; infinite for a straight line) from the
    /// origin heading +x at a constant `speed_mps`, starting at `start`, 5 s long.
    fn circle_plan(radius_m: f64, speed_mps: f64, start: Stamp) -> Trajectory {
        let curvature = 1.0 / radius_m;
        let points = (0..=250)
            .map(|k| {
                let distance = speed_mps * DT_S * f64::from(k);
                let pose = arc(&Pose2::new(0.0, 0.0, 0.0), distance, curvature);
                TrajectoryPoint {
                    stamp: start + Duration::from_secs_f64(DT_S * f64::from(k)),
                    x_m: pose.x_m,
                    y_m: pose.y_m,
                    heading_rad: pose.heading_rad,
                    speed_mps,
                    accel_mps2: 0.0,
                    curvature_1pm: curvature,
                }
            })
            .collect();
        Trajectory { stamp: start, points, health: Default::default() }
    }

    /// Drives `seconds` along `plan` from `vehicle`; returns the final state and the largest
    /// |cross-track error| of the centre after `settle_s`.
    fn drive(plan: &Trajectory, mut vehicle: BicycleState, seconds: f64, settle_s: f64) -> (BicycleState, f64) {
        let tracker = PathTracker::new(StanleyConfig::default(), BicycleParams::default()).unwrap();
        let params = *tracker.params();
        let mut state = TrackingState::for_vehicle(&vehicle);
        let mut worst: f64 = 0.0;
        let steps = (seconds / DT_S).round() as i64;
        for k in 0..steps {
            let now = plan.stamp + Duration::from_nanos(20_000_000 * k);
            let input = TrackingInput { now, dt_s: DT_S, plan, vehicle };
            let (output, next) = tracker.step(state, &input);
            state = next;
            vehicle = step_bicycle(&params, &vehicle, output.command, DT_S);
            if k as f64 * DT_S >= settle_s {
                let centre = vehicle.centre_pose(&params);
                let error = path_error(plan, centre.position(), centre.heading_rad).unwrap();
                worst = worst.max(error.cross_track_m.abs());
            }
        }
        (vehicle, worst)
    }

    #[test]
    fn the_bicycle_drives_the_circle_its_steering_angle_gives() {
        let params = BicycleParams { max_steer_rate_radps: 100.0, ..BicycleParams::default() };
        let steer = (params.wheelbase_m / 20.0).atan();
        let mut state = BicycleState { rear_axle: Pose2::new(0.0, -20.0, 0.0), speed_mps: 5.0, steer_rad: steer };
        for _ in 0..500 {
            state = step_bicycle(&params, &state, BicycleCommand { steer_rad: steer, accel_mps2: 0.0 }, DT_S);
            assert!((state.rear_axle.position().length() - 20.0).abs() < 1e-9);
        }
        // The centre turns on a slightly larger circle, ahead of the rear axle's direction.
        let centre_radius = state.centre(&params).length();
        assert!((centre_radius - (400.0f64 + 1.96).sqrt()).abs() < 1e-9, "{centre_radius}");
        assert!((state.centre_speed_mps() - 5.0 * centre_radius / 20.0).abs() < 1e-9);
    }

    #[test]
    fn the_bicycle_respects_its_limits_and_does_not_reverse() {
        let params = BicycleParams::default();
        let state = BicycleState { rear_axle: Pose2::new(0.0, 0.0, 0.0), speed_mps: 0.05, steer_rad: 0.0 };
        let next = step_bicycle(&params, &state, BicycleCommand { steer_rad: 2.0, accel_mps2: -100.0 }, DT_S);
        assert_eq!(next.speed_mps, 0.0);
        assert!((next.steer_rad - params.max_steer_rate_radps * DT_S).abs() < 1e-12);
        // It stopped within the tick: v^2 / (2 a) at the deceleration limit.
        let stopped_after_m = next.rear_axle.position().length();
        assert!((stopped_after_m - 0.05 * 0.05 / (2.0 * params.max_decel_mps2)).abs() < 1e-9, "{stopped_after_m}");
        let nan = step_bicycle(&params, &state, BicycleCommand { steer_rad: f64::NAN, accel_mps2: f64::NAN }, DT_S);
        assert!(nan.is_finite() && nan.steer_rad == 0.0 && nan.speed_mps == 0.05);
    }

    #[test]
    fn a_circle_is_tracked_to_the_centimetre_once_settled() {
        for (radius_m, speed_mps) in [(250.0, 22.0), (60.0, 12.0), (1e9, 25.0)] {
            let plan = circle_plan(radius_m, speed_mps, Stamp::ZERO);
            let vehicle = BicycleState::from_centre(Pose2::new(0.0, 0.0, 0.0), speed_mps, &BicycleParams::default());
            // Started with straight wheels, the error of entering the turn decays in about 1 s.
            let (_, worst) = drive(&plan, vehicle, 4.9, 3.5);
            assert!(worst < 0.01, "radius {radius_m} m at {speed_mps} m/s: {worst} m");
        }
    }

    #[test]
    fn an_offset_start_converges_without_overshoot() {
        let plan = circle_plan(1e9, 15.0, Stamp::ZERO);
        let params = BicycleParams::default();
        let vehicle = BicycleState::from_centre(Pose2::new(0.0, 1.0, 0.0), 15.0, &params);
        let (end, worst) = drive(&plan, vehicle, 4.9, 0.0);
        assert!(worst <= 1.0 + 1e-9, "{worst}");
        let centre = end.centre(&params);
        assert!(centre.y.abs() < 0.05 && centre.y > -0.01, "{centre:?}");
    }

    #[test]
    fn a_lagging_vehicle_catches_up_with_the_timed_plan() {
        let plan = circle_plan(1e9, 10.0, Stamp::ZERO);
        let params = BicycleParams::default();
        // 2 m behind and 1 m/s slow.
        let vehicle = BicycleState::from_centre(Pose2::new(-2.0, 0.0, 0.0), 9.0, &params);
        let (end, _) = drive(&plan, vehicle, 4.9, 0.0);
        let reference = reference_at(&plan, Stamp::from_secs_f64(4.9)).unwrap();
        let lag_m = reference.x_m - end.centre(&params).x;
        assert!(lag_m.abs() < 0.3, "{lag_m}");
        assert!((end.speed_mps - 10.0).abs() < 0.3, "{}", end.speed_mps);
    }

    #[test]
    fn path_errors_have_the_documented_signs() {
        let plan = circle_plan(1e9, 10.0, Stamp::ZERO);
        let left = path_error(&plan, Vec2::new(5.0, 0.5), 0.1).unwrap();
        assert!((left.cross_track_m - 0.5).abs() < 1e-6 && (left.heading_error_rad + 0.1).abs() < 1e-6, "{left:?}");
        // Beyond the ends the first and last segments extend.
        let before = path_error(&plan, Vec2::new(-3.0, -0.2), 0.0).unwrap();
        assert!((before.cross_track_m + 0.2).abs() < 1e-6 && before.segment == 0, "{before:?}");
        let standing = Trajectory { points: vec![plan.points[0]; 3], ..plan.clone() };
        assert!((path_error(&standing, Vec2::new(1.0, 0.3), 0.0).unwrap().cross_track_m - 0.3).abs() < 1e-9);
        assert!(path_error(&Trajectory::default(), Vec2::ZERO, 0.0).is_none());
    }

    #[test]
    fn outside_the_plan_the_command_brakes() {
        let plan = circle_plan(1e9, 10.0, Stamp::ZERO);
        let tracker = PathTracker::new(StanleyConfig::default(), BicycleParams::default()).unwrap();
        let vehicle = BicycleState::from_centre(Pose2::new(50.0, 0.0, 0.0), 10.0, tracker.params());
        let input = TrackingInput { now: Stamp::from_secs_f64(6.0), dt_s: DT_S, plan: &plan, vehicle };
        let (output, _) = tracker.step(TrackingState::default(), &input);
        assert!(!output.on_plan && output.command.accel_mps2 == -2.0);
        assert!(
            PathTracker::new(StanleyConfig::default(), BicycleParams { max_steer_rad: 1.6, ..Default::default() })
                .is_err()
        );
    }
}
