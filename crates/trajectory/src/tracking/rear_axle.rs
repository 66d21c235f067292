//! Tracking a rear-axle plan (Hybrid A*'s: rear-axle poses, body heading, signed speed, cusps):
//! the gains of the rear-wheel feedback law ([`RearWheelConfig`]), the plan frame option
//! ([`PlanFrame`]) and the step of that mode, [`PathTracker::step_rear_axle`].
//!
//! Lateral: rear-wheel position feedback (Samson 1995, "Control of chained systems: application
//! to path following and time-varying point-stabilization of mobile robots", IEEE TAC 40(1);
//! Paden et al. 2016, "A Survey of Motion Planning and Control Techniques for Self-Driving Urban
//! Vehicles", IEEE T-IV 1(1), section V-B.2). With `e` the rear axle's cross-track error, `θe`
//! its body heading minus the path's, `κ` the path curvature and `d` the segment's direction,
//! the commanded curvature is `κ cos θe / (1 - κ e) - k_θ d θe - k_e e sin θe / θe`; with it
//! `V = e² + θe² / k_e` decreases as `-2 k_θ |v| θe² / k_e` driven either way, so one law serves
//! forward and reverse segments. The law needs only the sign of the speed, so it stays defined
//! at a standstill (and turns the wheels towards the next segment during a cusp's pause).
//! Chosen over Stanley because Stanley acts at the front axle, which a rear-axle path does not
//! pass through on turns, and it is only stable driving forward; over pure pursuit because that
//! has no heading term and cuts corners by its look-ahead.
//!
//! Longitudinal: as the centre mode's law but signed, on the rear axle: feed-forward of the
//! plan's acceleration + PI on the signed speed error + P on the position error along the body
//! heading, which pulls the vehicle onto the reference from either side, so at a cusp it comes
//! to rest on the switch. Within a segment the command never starts or speeds up motion against
//! the segment's direction (it waits, or brakes to rest): a vehicle early at a cusp waits for
//! the reference instead of creeping back and forth.
//!
//! The reference clock: the wheels turn at a limited rate, and Hybrid A* plans step between
//! full-lock arcs (a planned pause at a cusp is shorter than a lock-to-lock turn), so the
//! reference is read on a clock of its own, behind `now` by [`TrackingState::reference_delay_s`]:
//! it stops while the vehicle stands with its wheels more than `start_steer_tolerance_rad` from
//! the law's angle (steering on the spot), and slows while moving as the wheels' lag grows from
//! `slow_steer_gap_rad` to `stop_steer_gap_rad` (the reference speed scales with the clock's
//! rate). A vehicle that left a full-lock arc late has no steering left to regain it; one that
//! slows to steer stays on the path and arrives a few seconds late, which a parking manoeuvre
//! can afford. The segment search uses the same clock, so it stays with the vehicle. The clock
//! never runs before the plan's stamp: a new plan, stamped at the time it is made, starts on time.
//!
//! Read next: `segments.rs`.

use super::controller::{Longitudinal, SegmentHint};
use super::segments::{Segment, preview_curvature_1pm, segment_at, segment_error};
use super::{
    BicycleCommand, PathTracker, TrackingConfigError, TrackingInput, TrackingOutput, TrackingState, non_negative,
    positive,
};
use common::time::Duration;
use common::units::angle_diff;
use serde::{Deserialize, Serialize};

/// How a plan's points are to be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum PlanFrame {
    /// Vehicle-centre points whose heading is the direction of travel, driven forward (the
    /// Frenet and highway planners'): Stanley at the front axle.
    #[default]
    CentreCourse,
    /// Rear-axle points whose heading is the body's, with signed speeds and cusps (Hybrid A*'s
    /// plans, `HybridPath::to_trajectory` and `retime`): rear-wheel feedback, forward and reverse.
    RearAxleBody,
}

/// The gains of the rear-wheel feedback law ([`PlanFrame::RearAxleBody`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RearWheelConfig {
    /// `k_θ`: the heading error's gain, 1/m (per metre driven).
    pub heading_gain_1pm: f64,
    /// `k_e`: the cross-track error's gain, 1/m^2. Along the distance driven the linearised
    /// error obeys `e'' + k_θ e' + k_e e = 0`; `k_θ² = 4 k_e` is critically damped.
    pub cross_track_gain_1pm2: f64,
    /// The curvature feed-forward is read this long ahead (at the reference speed) of the
    /// nearest point, so the rate-limited wheels start turning before a step in curvature,
    /// seconds.
    pub curvature_preview_s: f64,
    /// At a standstill the vehicle starts only once its wheels are this close to the law's
    /// angle, radians (the reference clock waits meanwhile; see [`PathTracker::step`]).
    pub start_steer_tolerance_rad: f64,
    /// While moving, the reference clock slows once the wheels lag the law's angle by more
    /// than this, radians (the two smoothing stages alone lag by about the steering rate times
    /// `2 steer_smoothing_s`).
    pub slow_steer_gap_rad: f64,
    /// ... and stops at this lag, radians (the vehicle slows to let its wheels turn).
    pub stop_steer_gap_rad: f64,
}

impl Default for RearWheelConfig {
    fn default() -> Self {
        Self {
            heading_gain_1pm: 2.0,
            cross_track_gain_1pm2: 1.0,
            curvature_preview_s: 0.3,
            start_steer_tolerance_rad: 0.05,
            slow_steer_gap_rad: 0.15,
            stop_steer_gap_rad: 0.4,
        }
    }
}

impl RearWheelConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), TrackingConfigError> {
        positive("heading_gain_1pm", self.heading_gain_1pm)?;
        positive("cross_track_gain_1pm2", self.cross_track_gain_1pm2)?;
        non_negative("curvature_preview_s", self.curvature_preview_s)?;
        positive("start_steer_tolerance_rad", self.start_steer_tolerance_rad)?;
        positive("slow_steer_gap_rad", self.slow_steer_gap_rad)?;
        positive("stop_steer_gap_rad", self.stop_steer_gap_rad)?;
        if self.stop_steer_gap_rad <= self.slow_steer_gap_rad {
            return Err(TrackingConfigError {
                field: "stop_steer_gap_rad",
                problem: format!(
                    "must exceed slow_steer_gap_rad ({}), got {}",
                    self.slow_steer_gap_rad, self.stop_steer_gap_rad
                ),
            });
        }
        Ok(())
    }
}

/// The smallest `1 - κ e` the feed-forward divides by (the vehicle near the path's centre of
/// curvature).
const MIN_CURVATURE_FACTOR: f64 = 0.2;

/// A command that brings the vehicle to rest: full deceleration against its motion, none when
/// it stands (or its speed is not finite).
pub(super) fn brake_to_rest(speed_mps: f64, decel_mps2: f64) -> f64 {
    if speed_mps > 0.0 {
        -decel_mps2
    } else if speed_mps < 0.0 {
        decel_mps2
    } else {
        0.0
    }
}

impl PathTracker {
    /// One step on a rear-axle plan ([`PlanFrame::RearAxleBody`]); see the module docs.
    ///
    /// Degraded outputs: a non-finite vehicle state gives straight wheels and a braking command
    /// (none at rest or for a non-finite speed) with `on_plan` false and the state reset; a plan
    /// with fewer than two distinct points holds the wheels; a plan that does not cover `now`
    /// (empty, not yet started or in the past) brakes to rest at `starved_decel_mps2`, steering
    /// along the plan's first or last segment when it has one. Every output is finite.
    pub(super) fn step_rear_axle(
        &self,
        state: TrackingState,
        input: &TrackingInput<'_>,
    ) -> (TrackingOutput, TrackingState) {
        let params = self.params();
        let vehicle = input.vehicle;
        let dt_s = if input.dt_s.is_finite() { input.dt_s.max(0.0) } else { 0.0 };
        let starved_decel = self.config().starved_decel_mps2.min(params.max_decel_mps2);
        if !vehicle.is_finite() {
            let speed = if vehicle.speed_mps.is_finite() { vehicle.speed_mps } else { 0.0 };
            let command = BicycleCommand { steer_rad: 0.0, accel_mps2: brake_to_rest(speed, starved_decel) };
            return (TrackingOutput { command, ..TrackingOutput::default() }, TrackingState::default());
        }
        let state = state.finite_for(&vehicle);
        let delay_s = if state.reference_delay_s.is_finite() { state.reference_delay_s.max(0.0) } else { 0.0 };
        // The reference clock: behind `now` by the time spent waiting for the wheels, but never
        // before the plan's stamp (so a new plan, stamped now, starts without delay).
        let delay_s = delay_s.min(input.now.since(input.plan.stamp).as_secs_f64().max(0.0));
        let input = &TrackingInput { now: input.now + Duration::from_secs_f64(-delay_s), ..*input };
        let plan = input.plan;
        let hint = state
            .segment_hint
            .filter(|hint| hint.plan_stamp == plan.stamp && hint.points == plan.points.len())
            .map(|hint| Segment { first: hint.first, end: hint.end, direction: hint.direction });
        let segment = segment_at(&plan.points, input.now, hint);
        let (lateral, steer_target_rad) = match segment {
            Some(segment) => self.rear_wheel_steer(input, segment),
            None => (None, vehicle.steer_rad),
        };
        let (steer_stage_rad, steer_rad) = self.smooth_steer(&state, steer_target_rad, dt_s);
        let direction = segment.map_or(0.0, |s| s.direction);
        // The reference clock slows while the wheels lag the law's angle by more than
        // `slow_steer_gap_rad` and stops at `stop_steer_gap_rad` (the vehicle slows to steer);
        // at a standstill the vehicle does not start before its wheels are within
        // `start_steer_tolerance_rad` (steering on the spot).
        let gains = self.rear_wheel();
        let steer_gap_rad = (steer_target_rad - vehicle.steer_rad).abs();
        let clock_rate = if segment.is_none() || !steer_gap_rad.is_finite() {
            1.0
        } else if vehicle.speed_mps == 0.0 && steer_gap_rad > gains.start_steer_tolerance_rad {
            0.0
        } else {
            let band_rad = (gains.stop_steer_gap_rad - gains.slow_steer_gap_rad).max(1e-9);
            (1.0 - (steer_gap_rad - gains.slow_steer_gap_rad) / band_rad).clamp(0.0, 1.0)
        };
        let (longitudinal, integral_m) = self.signed_longitudinal(&state, input, dt_s, direction, clock_rate);
        let waiting = longitudinal.on_plan && vehicle.speed_mps == 0.0 && clock_rate == 0.0;
        let accel_mps2 = if waiting {
            0.0
        } else if longitudinal.on_plan {
            self.keep_direction(longitudinal.accel_mps2, vehicle.speed_mps, direction)
        } else {
            brake_to_rest(vehicle.speed_mps, starved_decel)
        };
        let accel_mps2 =
            if accel_mps2.is_finite() { accel_mps2 } else { brake_to_rest(vehicle.speed_mps, starved_decel) };
        let command = BicycleCommand {
            steer_rad: if steer_rad.is_finite() { steer_rad } else { vehicle.steer_rad },
            accel_mps2: self.within_limits(accel_mps2, vehicle.speed_mps),
        };
        let output = TrackingOutput {
            command,
            cross_track_m: lateral.map_or(0.0, |(e, _)| e),
            heading_error_rad: lateral.map_or(0.0, |(_, h)| h),
            along_track_m: longitudinal.along_track_m,
            speed_error_mps: longitudinal.speed_error_mps,
            on_plan: longitudinal.on_plan,
        };
        let finite_or = |value: f64, fallback: f64| if value.is_finite() { value } else { fallback };
        let kept_integral_m = if waiting { state.speed_error_integral_m } else { integral_m };
        let next = TrackingState {
            speed_error_integral_m: finite_or(kept_integral_m, 0.0),
            steer_stage_rad: finite_or(steer_stage_rad, vehicle.steer_rad),
            steer_command_rad: command.steer_rad,
            segment_direction: direction,
            reference_delay_s: if longitudinal.on_plan { delay_s + (1.0 - clock_rate) * dt_s } else { delay_s },
            segment_hint: segment.map(|segment| SegmentHint {
                plan_stamp: plan.stamp,
                points: plan.points.len(),
                first: segment.first,
                end: segment.end,
                direction: segment.direction,
            }),
        };
        (output, next)
    }

    /// Rear-wheel feedback on `segment`: ((cross-track, heading error) of the rear axle, wheel
    /// angle within the limit).
    fn rear_wheel_steer(&self, input: &TrackingInput<'_>, segment: Segment) -> (Option<(f64, f64)>, f64) {
        let params = self.params();
        let gains = self.rear_wheel();
        let vehicle = &input.vehicle;
        let points = &input.plan.points;
        let Some(error) = segment_error(points, segment, vehicle.rear_axle.position()) else {
            return (None, vehicle.steer_rad);
        };
        let heading_error_rad = angle_diff(vehicle.rear_axle.heading_rad, error.path_heading_rad);
        let reference_speed_mps = input.plan.point_at(input.now).map_or(0.0, |p| p.speed_mps.abs());
        let preview_m = reference_speed_mps.max(vehicle.speed_mps.abs()) * gains.curvature_preview_s;
        let curvature_1pm = preview_curvature_1pm(points, segment, &error, preview_m);
        let cross_track_m = error.cross_track_m;
        let sinc = if heading_error_rad.abs() < 1e-6 { 1.0 } else { heading_error_rad.sin() / heading_error_rad };
        let feed_forward =
            curvature_1pm * heading_error_rad.cos() / (1.0 - curvature_1pm * cross_track_m).max(MIN_CURVATURE_FACTOR);
        let curvature_command_1pm = feed_forward
            - gains.heading_gain_1pm * segment.direction * heading_error_rad
            - gains.cross_track_gain_1pm2 * cross_track_m * sinc;
        let steer_rad =
            (params.wheelbase_m * curvature_command_1pm).atan().clamp(-params.max_steer_rad, params.max_steer_rad);
        let steer_rad = if steer_rad.is_finite() { steer_rad } else { vehicle.steer_rad };
        (Some((cross_track_m, -heading_error_rad)), steer_rad)
    }

    /// Signed longitudinal law on the rear axle: (the law's result, the speed integral to keep,
    /// cleared when the segment's direction changes, with the anti-windup applied).
    fn signed_longitudinal(
        &self,
        state: &TrackingState,
        input: &TrackingInput<'_>,
        dt_s: f64,
        direction: f64,
        clock_rate: f64,
    ) -> (Longitudinal, f64) {
        let config = self.config();
        let params = self.params();
        let vehicle = &input.vehicle;
        let Some(point) = input.plan.point_at(input.now) else {
            let off = Longitudinal {
                accel_mps2: 0.0,
                along_track_m: 0.0,
                speed_error_mps: 0.0,
                integral_m: 0.0,
                on_plan: false,
            };
            return (off, 0.0);
        };
        let half_step = Duration::from_secs_f64(0.5 * dt_s);
        // On a clock running at rate r the reference moves at r v and accelerates at r^2 a.
        let feed_forward = clock_rate
            * clock_rate
            * input.plan.point_at(input.now + half_step).map_or(point.accel_mps2, |p| p.accel_mps2);
        let along_track_m = (point.pose().position() - vehicle.rear_axle.position()).dot(point.pose().direction());
        let speed_error_mps = clock_rate * point.speed_mps - vehicle.speed_mps;
        let previous_integral_m = if direction == state.segment_direction { state.speed_error_integral_m } else { 0.0 };
        let limit = config.speed_integral_limit_m;
        let integral_m = (previous_integral_m + speed_error_mps * dt_s).clamp(-limit, limit);
        let accel_mps2 = feed_forward
            + config.speed_gain_1ps * speed_error_mps
            + config.speed_integral_gain_1ps2 * integral_m
            + config.position_gain_1ps2 * along_track_m;
        // Anti-windup: the integral does not grow while the command saturates (speeding up and
        // slowing down are limited differently, so the larger limit bounds either sign).
        let bound = params.max_accel_mps2.max(params.max_decel_mps2);
        let saturated = accel_mps2.abs() > bound;
        let kept_m =
            if saturated && integral_m.abs() > previous_integral_m.abs() { previous_integral_m } else { integral_m };
        let law = Longitudinal { accel_mps2, along_track_m, speed_error_mps, integral_m, on_plan: true };
        (law, kept_m)
    }

    /// `accel_mps2` within the bicycle's limits along its direction of travel (the speed's sign,
    /// from rest the command's): `max_accel_mps2` speeding up, `max_decel_mps2` slowing down.
    fn within_limits(&self, accel_mps2: f64, speed_mps: f64) -> f64 {
        let params = self.params();
        let travel = if speed_mps > 0.0 || (speed_mps == 0.0 && accel_mps2 >= 0.0) { 1.0 } else { -1.0 };
        travel * (travel * accel_mps2).clamp(-params.max_decel_mps2, params.max_accel_mps2)
    }

    /// The command with motion against the segment's `direction` neither started nor sped up:
    /// at rest it waits, moving the wrong way it brakes to rest.
    fn keep_direction(&self, accel_mps2: f64, speed_mps: f64, direction: f64) -> f64 {
        if direction == 0.0 || direction * accel_mps2 >= 0.0 || direction * speed_mps > 0.0 {
            return accel_mps2;
        }
        brake_to_rest(speed_mps, self.params().max_decel_mps2)
    }
}
