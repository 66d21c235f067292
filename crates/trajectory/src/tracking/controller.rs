//! The path-tracking controller: its gains ([`StanleyConfig`]), its state between steps
//! ([`TrackingState`]), its input and output, and [`PathTracker::step`] (Stanley steering with
//! two smoothing stages, feed-forward + PI on speed + P on position).
//!
//! Read next: `path.rs` (the errors it acts on).

use super::{
    BicycleCommand, BicycleParams, BicycleState, PathError, PlanFrame, RearWheelConfig, ReverseParams,
    TrackingConfigError, non_negative, path_error, positive, step_bicycle_signed,
};
use common::messages::Trajectory;
use common::time::{Duration, Stamp};
use serde::{Deserialize, Serialize};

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
    /// Rear-axle plans: the direction (+1 forward, -1 reverse, 0 none) of the plan segment of
    /// the previous step; the speed-error integral is cleared when it changes. Unused (kept as
    /// it came) on centre plans.
    #[serde(default)]
    pub segment_direction: f64,
    /// Rear-axle plans: how far the reference clock is behind the input's `now`, seconds (it
    /// stops or slows while the wheels lag the law's angle; at most the time since the plan's
    /// stamp). Unused on centre plans.
    #[serde(default)]
    pub reference_delay_s: f64,
    /// Rear-axle plans: the direction segment of the previous step and the plan it was found on,
    /// so that the next step on the same plan need not walk the segment again. Unused on centre
    /// plans.
    #[serde(default)]
    pub segment_hint: Option<SegmentHint>,
}

/// A direction segment of a rear-axle plan: chords `first..end` (chord `i` runs from point `i` to
/// `i + 1`) driven in `direction` (+1 forward, -1 reverse), on the plan stamped `plan_stamp` with
/// `points` points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegmentHint {
    /// The stamp of the plan the segment was found on.
    pub plan_stamp: Stamp,
    /// Its number of points.
    pub points: usize,
    /// The segment's first chord.
    pub first: usize,
    /// One past its last chord.
    pub end: usize,
    /// +1 forward, -1 in reverse.
    pub direction: f64,
}

impl TrackingState {
    /// The state for starting on a vehicle: no integral, the smoother at its wheel angle.
    #[must_use]
    pub fn for_vehicle(vehicle: &BicycleState) -> Self {
        let steer = if vehicle.steer_rad.is_finite() { vehicle.steer_rad } else { 0.0 };
        Self { speed_error_integral_m: 0.0, steer_stage_rad: steer, steer_command_rad: steer, ..Self::default() }
    }

    /// The state with a non-finite smoother stage replaced by the vehicle's wheel angle.
    pub(super) fn finite_for(self, vehicle: &BicycleState) -> Self {
        TrackingState {
            steer_stage_rad: if self.steer_stage_rad.is_finite() { self.steer_stage_rad } else { vehicle.steer_rad },
            steer_command_rad: if self.steer_command_rad.is_finite() {
                self.steer_command_rad
            } else {
                vehicle.steer_rad
            },
            ..self
        }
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

/// One controller step's output: the command and the errors it acted on (on rear-axle plans,
/// [`PlanFrame::RearAxleBody`], the errors are the rear axle's and the speeds signed).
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
/// The path-tracking controller: on centre plans Stanley steering, feed-forward + PI + P
/// longitudinal control; on rear-axle plans rear-wheel feedback and the same law signed
/// (`rear_axle.rs`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathTracker {
    config: StanleyConfig,
    params: BicycleParams,
    frame: PlanFrame,
    rear_wheel: RearWheelConfig,
    reverse: ReverseParams,
}

impl PathTracker {
    /// A controller for centre plans ([`PlanFrame::CentreCourse`]) and a vehicle that drives
    /// forward only, from validated gains and parameters.
    pub fn new(config: StanleyConfig, params: BicycleParams) -> Result<Self, TrackingConfigError> {
        config.validate()?;
        params.validate()?;
        let (frame, rear_wheel, reverse) = (PlanFrame::CentreCourse, RearWheelConfig::default(), ReverseParams::NONE);
        Ok(Self { config, params, frame, rear_wheel, reverse })
    }

    /// A controller for rear-axle plans with cusps ([`PlanFrame::RearAxleBody`], Hybrid A*'s)
    /// and a vehicle with a reverse gear. `config` gives the longitudinal gains, the steering
    /// smoothing and the braking off the plan; its Stanley gains are unused.
    pub fn for_rear_axle_plans(
        config: StanleyConfig,
        rear_wheel: RearWheelConfig,
        params: BicycleParams,
        reverse: ReverseParams,
    ) -> Result<Self, TrackingConfigError> {
        config.validate()?;
        rear_wheel.validate()?;
        params.validate()?;
        reverse.validate()?;
        Ok(Self { config, params, frame: PlanFrame::RearAxleBody, rear_wheel, reverse })
    }

    /// How the controller reads plans.
    #[must_use]
    pub fn plan_frame(&self) -> PlanFrame {
        self.frame
    }

    /// The rear-wheel feedback gains (used on rear-axle plans).
    #[must_use]
    pub fn rear_wheel(&self) -> &RearWheelConfig {
        &self.rear_wheel
    }

    /// The vehicle's reverse gear ([`ReverseParams::NONE`] for centre plans).
    #[must_use]
    pub fn reverse(&self) -> &ReverseParams {
        &self.reverse
    }

    /// The vehicle this controller drives, advanced by `dt_s` under `command`:
    /// [`step_bicycle_signed`] with the controller's parameters and reverse gear (for centre
    /// plans that is [`super::step_bicycle`]).
    #[must_use]
    pub fn drive(&self, vehicle: &BicycleState, command: BicycleCommand, dt_s: f64) -> BicycleState {
        step_bicycle_signed(&self.params, &self.reverse, vehicle, command, dt_s)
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
    ///
    /// On rear-axle plans ([`PlanFrame::RearAxleBody`]) the step is the rear-wheel feedback
    /// law of `rear_axle.rs` instead, with its own degraded outputs (see the module docs).
    #[must_use]
    pub fn step(&self, state: TrackingState, input: &TrackingInput<'_>) -> (TrackingOutput, TrackingState) {
        match self.frame {
            PlanFrame::CentreCourse => self.step_centre(state, input),
            PlanFrame::RearAxleBody => self.step_rear_axle(state, input),
        }
    }

    /// [`Self::step`] on a centre plan.
    fn step_centre(&self, state: TrackingState, input: &TrackingInput<'_>) -> (TrackingOutput, TrackingState) {
        let params = &self.params;
        let vehicle = input.vehicle;
        let dt_s = if input.dt_s.is_finite() { input.dt_s.max(0.0) } else { 0.0 };
        let brake = -self.config.starved_decel_mps2.min(params.max_decel_mps2);
        if !vehicle.is_finite() {
            let command = BicycleCommand { steer_rad: 0.0, accel_mps2: brake };
            return (TrackingOutput { command, ..TrackingOutput::default() }, TrackingState::default());
        }
        let state = state.finite_for(&vehicle);
        let (lateral, steer_rad) = self.stanley_steer(input.plan, &vehicle);
        let (steer_stage_rad, steer_rad) = self.smooth_steer(&state, steer_rad, dt_s);
        let longitudinal = self.longitudinal(&state, input, dt_s, brake);
        // Anti-windup: the integral does not grow while the command saturates in its direction.
        let accel_mps2 = longitudinal.accel_mps2;
        let saturated = accel_mps2 > params.max_accel_mps2 || accel_mps2 < -params.max_decel_mps2;
        let integral_m = if saturated && longitudinal.integral_m.abs() > state.speed_error_integral_m.abs() {
            state.speed_error_integral_m
        } else {
            longitudinal.integral_m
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
            along_track_m: longitudinal.along_track_m,
            speed_error_mps: longitudinal.speed_error_mps,
            on_plan: longitudinal.on_plan,
        };
        let finite_or = |value: f64, fallback: f64| if value.is_finite() { value } else { fallback };
        let next = TrackingState {
            speed_error_integral_m: finite_or(integral_m, 0.0),
            steer_stage_rad: finite_or(steer_stage_rad, vehicle.steer_rad),
            steer_command_rad: command.steer_rad,
            ..state
        };
        (output, next)
    }

    /// Lateral: Stanley at the front axle, within the angle limit (the wheels' angle when there is
    /// no path or the law is not finite), with the front axle's path error it acted on.
    fn stanley_steer(&self, plan: &Trajectory, vehicle: &BicycleState) -> (Option<PathError>, f64) {
        let params = &self.params;
        let config = &self.config;
        let speed = vehicle.speed_mps.max(0.0);
        let heading = vehicle.rear_axle.heading_rad;
        let lateral = path_error(plan, vehicle.front_axle(params), heading);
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
        (lateral, if steer_rad.is_finite() { steer_rad } else { vehicle.steer_rad })
    }

    /// The two first-order smoothing stages: (first stage, commanded steering).
    pub(super) fn smooth_steer(&self, state: &TrackingState, steer_rad: f64, dt_s: f64) -> (f64, f64) {
        if self.config.steer_smoothing_s > 0.0 {
            let alpha = 1.0 - (-dt_s / self.config.steer_smoothing_s).exp();
            let stage = state.steer_stage_rad + alpha * (steer_rad - state.steer_stage_rad);
            (stage, state.steer_command_rad + alpha * (stage - state.steer_command_rad))
        } else {
            (steer_rad, steer_rad)
        }
    }

    /// Longitudinal: the plan's point for now, its acceleration over the step (feed-forward),
    /// PI on the speed error and P on the position error along the path; braking off the plan.
    fn longitudinal(&self, state: &TrackingState, input: &TrackingInput<'_>, dt_s: f64, brake: f64) -> Longitudinal {
        let config = &self.config;
        let vehicle = &input.vehicle;
        let centre = vehicle.centre(&self.params);
        let centre_speed = vehicle.centre_speed_mps();
        let half_step = Duration::from_secs_f64(0.5 * dt_s);
        let Some(point) = input.plan.point_at(input.now) else {
            return Longitudinal {
                accel_mps2: brake,
                along_track_m: 0.0,
                speed_error_mps: 0.0,
                integral_m: 0.0,
                on_plan: false,
            };
        };
        let feed_forward = input.plan.point_at(input.now + half_step).map_or(point.accel_mps2, |p| p.accel_mps2);
        let tangent = point.pose().direction();
        let along_track_m = (point.pose().position() - centre).dot(tangent);
        let speed_error_mps = point.speed_mps - centre_speed;
        let limit = config.speed_integral_limit_m;
        let integral_m = (state.speed_error_integral_m + speed_error_mps * dt_s).clamp(-limit, limit);
        let accel_mps2 = feed_forward
            + config.speed_gain_1ps * speed_error_mps
            + config.speed_integral_gain_1ps2 * integral_m
            + config.position_gain_1ps2 * along_track_m;
        Longitudinal { accel_mps2, along_track_m, speed_error_mps, integral_m, on_plan: true }
    }
}

/// The longitudinal law's result for one step.
pub(super) struct Longitudinal {
    /// Before the limits and the anti-windup.
    pub(super) accel_mps2: f64,
    pub(super) along_track_m: f64,
    pub(super) speed_error_mps: f64,
    /// The speed-error integral before the anti-windup.
    pub(super) integral_m: f64,
    pub(super) on_plan: bool,
}
