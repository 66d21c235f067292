//! Process models in Frenet coordinates: how an object's `(s, d)` state evolves under each
//! hypothesis (constant velocity, constant acceleration, lane keeping, lane change left/right,
//! slowing to a stop), with process noise whose covariance grows with the horizon.
//!
//! A model is turned into a [`Plan`] once from a start state ([`ProcessModel::plan`]); the plan is
//! then evaluated at any time offset ([`Plan::at`]) without allocating. The predictor
//! ([`crate::predictor`]) uses the same plans for the one-step likelihoods of the multiple-model
//! estimator and for the predicted trajectories.
//!
//! Longitudinal motion is constant acceleration with a stop at zero speed (an object never starts
//! to reverse under a braking model). Lateral motion is one of: constant lateral velocity; a
//! critically damped approach to the lane centre (lane keeping); the jerk-minimal quintic
//! ([`common::polynomial::Polynomial::quintic`]) to the adjacent lane's centre (lane change),
//! whose duration is estimated from the observed `d` and `d_dot` between
//! [`ModelParameters::shortest_lane_change_s`] and [`ModelParameters::lane_change_duration_s`], so
//! that a fast change (a 1.5 s cut-in) is followed as well as a leisurely one.

use common::frenet::Lanes;
use common::polynomial::{AxisState, Polynomial};
use serde::{Deserialize, Serialize};

/// The kinematic state of an object in Frenet coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FrenetState {
    /// Road coordinate, metres (not wrapped: plans may run past the seam of a loop).
    pub s_m: f64,
    /// Lateral offset, metres, positive to the right of travel.
    pub d_m: f64,
    /// ds/dt, m/s.
    pub s_dot_mps: f64,
    /// dd/dt, m/s.
    pub d_dot_mps: f64,
    /// d^2s/dt^2 estimate, m/s^2 (used by the constant-acceleration model).
    pub s_ddot_mps2: f64,
}

impl FrenetState {
    /// True when every field is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        [self.s_m, self.d_m, self.s_dot_mps, self.d_dot_mps, self.s_ddot_mps2].iter().all(|v| v.is_finite())
    }
}

/// One hypothesis about how an object moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ProcessModel {
    /// Constant `s_dot` and `d_dot` (the linear point model; no lane semantics).
    ConstantVelocity,
    /// Constant `s_ddot` (the object's estimated acceleration) and constant `d_dot`.
    ConstantAcceleration,
    /// Constant `s_dot`; `d` settles to the current lane's centre (critically damped).
    LaneKeeping,
    /// Constant `s_dot`; `d` follows the jerk-minimal quintic to the centre of the lane on the left.
    LaneChangeLeft,
    /// Constant `s_dot`; `d` follows the jerk-minimal quintic to the centre of the lane on the right.
    LaneChangeRight,
    /// Brakes at a constant deceleration to a standstill; `d` settles to the lane centre.
    Stopping,
}

/// Below this `ds/dt` (m/s, negative: against the road) an object is oncoming.
const ONCOMING_MPS: f64 = 0.5;

impl ProcessModel {
    /// Every model, in the default bank's order.
    pub const ALL: [ProcessModel; 6] = [
        ProcessModel::ConstantVelocity,
        ProcessModel::ConstantAcceleration,
        ProcessModel::LaneKeeping,
        ProcessModel::LaneChangeLeft,
        ProcessModel::LaneChangeRight,
        ProcessModel::Stopping,
    ];

    /// The maneuver label of the model's trajectories.
    ///
    /// `common::messages::Maneuver` has no constant-acceleration variant, so both kinematic
    /// fallbacks are labelled [`common::messages::Maneuver::ConstantVelocity`].
    #[must_use]
    pub fn maneuver(self) -> common::messages::Maneuver {
        use common::messages::Maneuver;
        match self {
            ProcessModel::ConstantVelocity | ProcessModel::ConstantAcceleration => Maneuver::ConstantVelocity,
            ProcessModel::LaneKeeping => Maneuver::KeepLane,
            ProcessModel::LaneChangeLeft => Maneuver::LaneChangeLeft,
            ProcessModel::LaneChangeRight => Maneuver::LaneChangeRight,
            ProcessModel::Stopping => Maneuver::Stop,
        }
    }

    /// The plan of this model from `start`, or `None` where the model does not apply: lane models
    /// for an object off the carriageway or driving against the road (the lanes are the road's
    /// direction of travel: oncoming traffic keeps to its own lane, which is not one of them), a
    /// lane change towards a lane that does not exist.
    #[must_use]
    pub fn plan(self, start: &FrenetState, lanes: Lanes, parameters: &ModelParameters) -> Option<Plan> {
        let oncoming = start.s_dot_mps < -ONCOMING_MPS;
        let lane = near_lane(lanes, start.d_m).filter(|_| !oncoming);
        let keep_lateral = |center_d_m: f64| Lateral::Damped {
            center_d_m,
            offset_m: start.d_m - center_d_m,
            velocity_mps: start.d_dot_mps,
            omega_radps: parameters.lane_keep_omega_radps,
        };
        let longitudinal_cv = Longitudinal::new(start.s_m, start.s_dot_mps, 0.0);
        let drift = Lateral::Constant {
            d_m: start.d_m,
            velocity_mps: start.d_dot_mps,
            end_d_m: drift_end_d_m(start, lane.map(|_| lanes), parameters),
        };
        let (longitudinal, lateral) = match self {
            ProcessModel::ConstantVelocity => (longitudinal_cv, drift),
            ProcessModel::ConstantAcceleration => {
                let limit = parameters.max_acceleration_mps2;
                let acceleration = start.s_ddot_mps2.clamp(-limit, limit);
                (Longitudinal::new(start.s_m, start.s_dot_mps, acceleration), drift)
            }
            ProcessModel::LaneKeeping => (longitudinal_cv, keep_lateral(lanes.center_d(lane?))),
            ProcessModel::LaneChangeLeft | ProcessModel::LaneChangeRight => {
                // A lane change needs forward motion: a car's lateral speed is bounded by its
                // speed times the tangent of its heading, so a standing car cannot follow a
                // timed lateral template (a stopped car "changing lanes" on the spot would block
                // both neighbouring lanes for whoever wants to pass it).
                if !(start.s_dot_mps.abs() >= parameters.min_lane_change_speed_mps) {
                    return None;
                }
                let current = lane?;
                let target = if self == ProcessModel::LaneChangeLeft {
                    lanes.left_of(current)?
                } else {
                    lanes.right_of(current)?
                };
                let target_d_m = lanes.center_d(target);
                // Progress along the template change from the current lane's centre (a full-width
                // quintic): the remaining time and the template's acceleration there. The start
                // acceleration is the model's own (the template's), not an estimate, which is what
                // separates it from lane keeping and constant velocity in the one-step likelihood.
                // The template's duration is estimated from the observed lateral speed
                // ([`lane_change_duration_s`]), so that fast changes (cut-ins) are followed too.
                let origin_d_m = lanes.center_d(current);
                let width_m = target_d_m - origin_d_m;
                let progress = ((start.d_m - origin_d_m) / width_m).clamp(0.0, 0.999);
                let u = invert_smoothstep(progress);
                let toward_target_mps = start.d_dot_mps * width_m.signum();
                let full_s = lane_change_duration_s(progress, u, toward_target_mps, width_m.abs(), parameters);
                let duration_s = (full_s * (1.0 - u)).max(0.3);
                let template_acceleration =
                    width_m * (60.0 * u - 180.0 * u * u + 120.0 * u * u * u) / (full_s * full_s);
                let polynomial = Polynomial::quintic(
                    AxisState::new(start.d_m, start.d_dot_mps, template_acceleration),
                    AxisState::new(target_d_m, 0.0, 0.0),
                    duration_s,
                )
                .ok()?;
                (longitudinal_cv, Lateral::Quintic { polynomial, end_d_m: target_d_m })
            }
            ProcessModel::Stopping => {
                let braking =
                    if start.s_dot_mps >= 0.0 { -parameters.stop_decel_mps2 } else { parameters.stop_decel_mps2 };
                let lateral = match lane {
                    Some(lane) => keep_lateral(lanes.center_d(lane)),
                    None => keep_lateral(start.d_m),
                };
                (Longitudinal::new(start.s_m, start.s_dot_mps, braking), lateral)
            }
        };
        Some(Plan { longitudinal, lateral })
    }
}

/// Where the kinematic models' constant lateral drift ends, metres: the centre of the next lane
/// in the direction of the drift, for an object on the carriageway that moves along the lanes
/// (its heading relative to them within [`ModelParameters::along_lane_max_heading_rad`]); `None`
/// (no end) for one that crosses them, drives off the outermost lane or is off the carriageway
/// (`lanes` is `None`). A car drifting sideways along a highway is changing lanes: at a constant
/// lateral speed it would cross the next lane line too, into a lane it has no reason to take,
/// and every plan through that lane would collide with a motion no driver makes.
fn drift_end_d_m(start: &FrenetState, lanes: Option<Lanes>, parameters: &ModelParameters) -> Option<f64> {
    let lanes = lanes?;
    let along = start.d_dot_mps.abs() <= start.s_dot_mps * parameters.along_lane_max_heading_rad.tan();
    if !along || start.d_dot_mps == 0.0 || !(lanes.width_m > 0.0) {
        return None;
    }
    // Lane centres are at (k + 1/2) * width; the next one strictly beyond d in the drift's sign.
    let position = start.d_m / lanes.width_m - 0.5;
    let next = if start.d_dot_mps > 0.0 { position.floor() + 1.0 } else { position.ceil() - 1.0 };
    let last = lanes.count.saturating_sub(1) as f64;
    (0.0..=last).contains(&next).then_some(lanes.width_m * (next + 0.5))
}

/// The lane an object at `d_m` belongs to, accepting up to half a lane beyond either edge of the
/// carriageway (sensor-fusion `d` of a car on the edge line is slightly outside); `None` beyond.
#[must_use]
pub fn near_lane(lanes: Lanes, d_m: f64) -> Option<usize> {
    let half = 0.5 * lanes.width_m;
    if !(d_m >= -half && d_m <= lanes.total_width_m() + half) {
        return None;
    }
    lanes.lane_of(d_m.clamp(0.0, lanes.total_width_m() - 1e-9))
}

/// Progress below which the template's normalised time is not trusted for the duration estimate
/// (the observed `d` is within noise of the lane centre).
const TRUSTED_PROGRESS: f64 = 0.1;
/// Peak rate of the quintic smoothstep, `ds/du` at `u = 1/2`.
const SMOOTHSTEP_PEAK_RATE: f64 = 1.875;

/// The duration of a whole lane change of `width_m` that is consistent with the observed speed
/// towards the target, seconds, clamped to
/// [`ModelParameters::shortest_lane_change_s`, `ModelParameters::lane_change_duration_s`].
///
/// The template (the smoothstep over duration `T`) moves at `width * s'(u) / T` at normalised
/// time `u`, so `T = width * s'(u) / speed`, with the speed reduced by
/// [`ModelParameters::lane_change_speed_margin_mps`] first so that speed noise does not shorten
/// a change of the nominal duration. Close to the lane centre the progress (hence `u`) is
/// within the noise of `d`, and the template's peak rate `s'(1/2) = 1.875` (the bound: no change
/// of duration `T` is faster) is blended in linearly up to [`TRUSTED_PROGRESS`]. A slow or
/// opposite lateral speed gives the nominal duration, so lane keeping objects are unaffected.
fn lane_change_duration_s(
    progress: f64,
    u: f64,
    toward_target_mps: f64,
    width_m: f64,
    parameters: &ModelParameters,
) -> f64 {
    let nominal_s = parameters.lane_change_duration_s;
    let shortest_s = parameters.shortest_lane_change_s.min(nominal_s);
    if !(toward_target_mps > 0.0) || !(width_m > 0.0) {
        return nominal_s;
    }
    let rate = if progress >= TRUSTED_PROGRESS {
        smoothstep_rate(u)
    } else {
        let trusted_rate = smoothstep_rate(invert_smoothstep(TRUSTED_PROGRESS));
        SMOOTHSTEP_PEAK_RATE + (trusted_rate - SMOOTHSTEP_PEAK_RATE) * progress / TRUSTED_PROGRESS
    };
    let speed_mps = toward_target_mps - parameters.lane_change_speed_margin_mps.max(0.0);
    if !(speed_mps > 0.0) {
        return nominal_s;
    }
    let estimate_s = width_m * rate / speed_mps;
    if estimate_s.is_finite() { estimate_s.clamp(shortest_s, nominal_s) } else { nominal_s }
}

/// `ds/du` of the quintic smoothstep `10u^3 - 15u^4 + 6u^5`: `30 u^2 (1 - u)^2`.
fn smoothstep_rate(u: f64) -> f64 {
    30.0 * u * u * (1.0 - u) * (1.0 - u)
}

/// The normalised time `u` in [0, 1] at which the quintic smoothstep `10u^3 - 15u^4 + 6u^5`
/// reaches `fraction` (bisection; the function is monotone).
fn invert_smoothstep(fraction: f64) -> f64 {
    if fraction <= 0.0 {
        return 0.0;
    }
    let (mut low, mut high) = (0.0f64, 1.0f64);
    for _ in 0..24 {
        let mid = 0.5 * (low + high);
        let value = mid * mid * mid * (10.0 + mid * (-15.0 + 6.0 * mid));
        if value < fraction {
            low = mid;
        } else {
            high = mid;
        }
    }
    0.5 * (low + high)
}

/// Tuning shared by the process models (missing serialised fields take their defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelParameters {
    /// Natural frequency of the critically damped lane-keeping response, rad/s.
    pub lane_keep_omega_radps: f64,
    /// Duration of a whole-lane change (jerk-minimal quintic) at a low lateral speed, seconds:
    /// the longest template the lane-change models use.
    pub lane_change_duration_s: f64,
    /// The shortest whole-lane change the lane-change models follow, seconds: a change observed
    /// moving faster laterally than the nominal template is given a shorter template (down to
    /// this), estimated from the observed `d` and `d_dot` (a cut-in takes about 1.5 s).
    pub shortest_lane_change_s: f64,
    /// The observed lateral speed is reduced by this before the lane-change duration is
    /// estimated from it, m/s (default 0.15, 1.5 sigma of the default `d_dot` noise).
    pub lane_change_speed_margin_mps: f64,
    /// Deceleration of the stopping model, m/s^2 (positive).
    pub stop_decel_mps2: f64,
    /// Bound on the acceleration the constant-acceleration model extrapolates, m/s^2.
    pub max_acceleration_mps2: f64,
    /// Below this speed along the lane the lane-change models do not apply (a standing car
    /// cannot move sideways on a timed template), m/s.
    pub min_lane_change_speed_mps: f64,
    /// An object whose heading relative to the lanes is within this moves along them, radians
    /// (default 0.5, about 29 degrees: a lane change at walking speed is within it, a car
    /// crossing the road is not); the constant-velocity and constant-acceleration models end
    /// its lateral drift at the centre of the next lane.
    pub along_lane_max_heading_rad: f64,
}

impl Default for ModelParameters {
    fn default() -> Self {
        Self {
            lane_keep_omega_radps: 0.8,
            lane_change_duration_s: 4.0,
            shortest_lane_change_s: 1.2,
            lane_change_speed_margin_mps: 0.15,
            stop_decel_mps2: 2.5,
            max_acceleration_mps2: 4.0,
            min_lane_change_speed_mps: 2.0,
            along_lane_max_heading_rad: 0.5,
        }
    }
}

/// White-noise-acceleration process noise of one model: the position variance grows as
/// `psd * t^3 / 3` and the velocity variance as `psd * t` along each axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProcessNoise {
    /// Power spectral density of the longitudinal acceleration noise, m^2/s^3.
    pub longitudinal_psd_m2ps3: f64,
    /// Power spectral density of the lateral acceleration noise, m^2/s^3.
    pub lateral_psd_m2ps3: f64,
}

impl ProcessNoise {
    /// The default noise of a model: kinematic models are looser laterally than the lane models.
    #[must_use]
    pub fn default_for(model: ProcessModel) -> Self {
        let (longitudinal_psd_m2ps3, lateral_psd_m2ps3) = match model {
            ProcessModel::ConstantVelocity => (0.5, 0.2),
            ProcessModel::ConstantAcceleration => (1.0, 0.2),
            ProcessModel::LaneKeeping => (0.5, 0.04),
            ProcessModel::LaneChangeLeft | ProcessModel::LaneChangeRight => (0.5, 0.08),
            ProcessModel::Stopping => (0.5, 0.04),
        };
        Self { longitudinal_psd_m2ps3, lateral_psd_m2ps3 }
    }

    /// Position variances (longitudinal, lateral) after `t_s`, m^2.
    #[must_use]
    pub fn position_variance_m2(&self, t_s: f64) -> (f64, f64) {
        let cube = t_s * t_s * t_s / 3.0;
        (self.longitudinal_psd_m2ps3 * cube, self.lateral_psd_m2ps3 * cube)
    }

    /// Velocity variances (longitudinal, lateral) after `t_s`, m^2/s^2.
    #[must_use]
    pub fn velocity_variance_m2ps2(&self, t_s: f64) -> (f64, f64) {
        (self.longitudinal_psd_m2ps3 * t_s, self.lateral_psd_m2ps3 * t_s)
    }
}

/// Constant acceleration from `(s0, v0)`, stopping (not reversing) when the acceleration opposes
/// the velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Longitudinal {
    s0_m: f64,
    v0_mps: f64,
    a_mps2: f64,
    /// When the object comes to rest under an opposing acceleration, seconds.
    stop_s: f64,
}

impl Longitudinal {
    fn new(s0_m: f64, v0_mps: f64, a_mps2: f64) -> Self {
        // Near standstill a negative acceleration would reverse the object; hold it instead.
        let a_mps2 = if v0_mps.abs() < 0.1 && a_mps2 * v0_mps.signum() < 0.0 { 0.0 } else { a_mps2 };
        let stop_s = if v0_mps * a_mps2 < 0.0 { -v0_mps / a_mps2 } else { f64::INFINITY };
        Self { s0_m, v0_mps, a_mps2, stop_s }
    }

    fn at(&self, t_s: f64) -> (f64, f64, f64) {
        let t = t_s.min(self.stop_s);
        let s = self.s0_m + self.v0_mps * t + 0.5 * self.a_mps2 * t * t;
        if t_s >= self.stop_s { (s, 0.0, 0.0) } else { (s, self.v0_mps + self.a_mps2 * t, self.a_mps2) }
    }
}

/// Lateral motion of a plan.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Lateral {
    /// Constant lateral velocity, held at `end_d_m` once there (when given).
    Constant {
        d_m: f64,
        velocity_mps: f64,
        end_d_m: Option<f64>,
    },
    Damped {
        center_d_m: f64,
        offset_m: f64,
        velocity_mps: f64,
        omega_radps: f64,
    },
    Quintic {
        polynomial: Polynomial,
        end_d_m: f64,
    },
}

impl Lateral {
    fn at(&self, t_s: f64) -> (f64, f64) {
        match *self {
            Lateral::Constant { d_m, velocity_mps, end_d_m } => {
                let d = d_m + velocity_mps * t_s;
                match end_d_m {
                    Some(end) if (d - end) * velocity_mps >= 0.0 => (end, 0.0),
                    _ => (d, velocity_mps),
                }
            }
            Lateral::Damped { center_d_m, offset_m, velocity_mps, omega_radps } => {
                // x(t) = (x0 + (v0 + w x0) t) e^{-w t}; x'(t) = (v0 - w (v0 + w x0) t) e^{-w t}.
                let b = velocity_mps + omega_radps * offset_m;
                let decay = (-omega_radps * t_s).exp();
                (center_d_m + (offset_m + b * t_s) * decay, (velocity_mps - omega_radps * b * t_s) * decay)
            }
            Lateral::Quintic { polynomial, end_d_m } => {
                if t_s >= polynomial.duration_s {
                    (end_d_m, 0.0)
                } else {
                    (polynomial.position(t_s), polynomial.velocity(t_s))
                }
            }
        }
    }
}

/// A model instantiated from a start state; evaluate it with [`Plan::at`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    longitudinal: Longitudinal,
    lateral: Lateral,
}

impl Plan {
    /// The predicted state `t_s` seconds after the start.
    #[must_use]
    pub fn at(&self, t_s: f64) -> FrenetState {
        let (s_m, s_dot_mps, s_ddot_mps2) = self.longitudinal.at(t_s);
        let (d_m, d_dot_mps) = self.lateral.at(t_s);
        FrenetState { s_m, d_m, s_dot_mps, d_dot_mps, s_ddot_mps2 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(d_m: f64, s_dot_mps: f64, d_dot_mps: f64) -> FrenetState {
        FrenetState { s_m: 100.0, d_m, s_dot_mps, d_dot_mps, s_ddot_mps2: 0.0 }
    }

    fn plan(model: ProcessModel, start: &FrenetState) -> Option<Plan> {
        model.plan(start, Lanes::default(), &ModelParameters::default())
    }

    #[test]
    fn lane_keeping_settles_to_the_centre() {
        let p = plan(ProcessModel::LaneKeeping, &state(5.0, 20.0, 0.3)).unwrap();
        let end = p.at(8.0);
        assert!((end.d_m - 6.0).abs() < 0.05, "{end:?}");
        assert!((end.s_m - 260.0).abs() < 1e-9);
    }

    #[test]
    fn oncoming_objects_have_no_lane_models() {
        let oncoming = state(6.0, -10.0, 0.0);
        for model in [ProcessModel::LaneKeeping, ProcessModel::LaneChangeLeft, ProcessModel::LaneChangeRight] {
            assert!(plan(model, &oncoming).is_none(), "{model:?}");
        }
        assert!(plan(ProcessModel::ConstantVelocity, &oncoming).is_some());
        // Creeping backwards within the threshold is not oncoming.
        assert!(plan(ProcessModel::LaneKeeping, &state(6.0, -0.4, 0.0)).is_some());
    }

    #[test]
    fn lane_change_reaches_the_adjacent_centre_and_only_where_it_exists() {
        let left = plan(ProcessModel::LaneChangeLeft, &state(6.0, 20.0, 0.0)).unwrap();
        assert!((left.at(4.0).d_m - 2.0).abs() < 1e-6);
        assert!((left.at(6.0).d_m - 2.0).abs() < 1e-9 && left.at(6.0).d_dot_mps == 0.0);
        assert!((left.at(2.0).d_m - 4.0).abs() < 1e-6, "half way at half time");
        // Half way through, the remaining half takes half the time.
        let half = plan(ProcessModel::LaneChangeLeft, &state(4.0, 20.0, -1.875)).unwrap();
        assert!((half.at(2.0).d_m - 2.0).abs() < 1e-6, "{:?}", half.at(2.0));
        let right = plan(ProcessModel::LaneChangeRight, &state(6.0, 20.0, 0.0)).unwrap();
        assert!((right.at(4.0).d_m - 10.0).abs() < 1e-9);
        assert!(plan(ProcessModel::LaneChangeLeft, &state(1.0, 20.0, 0.0)).is_none(), "no lane left of lane 0");
        assert!(plan(ProcessModel::LaneChangeRight, &state(11.0, 20.0, 0.0)).is_none(), "no lane right of lane 2");
        assert!(plan(ProcessModel::LaneKeeping, &state(-9.0, 20.0, 0.0)).is_none(), "off the carriageway");
        assert!(plan(ProcessModel::ConstantVelocity, &state(-9.0, 20.0, 0.0)).is_some());
    }

    #[test]
    fn a_sideways_drift_along_the_lanes_ends_at_the_next_lane_centre() {
        // Half way from lane 0 (d = 2) to lane 1 (d = 6) at 2 m/s sideways, 15 m/s along.
        for model in [ProcessModel::ConstantVelocity, ProcessModel::ConstantAcceleration] {
            let p = plan(model, &state(4.5, 15.0, 2.0)).unwrap();
            assert!((p.at(0.5).d_m - 5.5).abs() < 1e-9 && p.at(0.5).d_dot_mps == 2.0);
            assert!(p.at(0.75).d_m == 6.0 && p.at(5.0).d_m == 6.0 && p.at(5.0).d_dot_mps == 0.0, "{model:?}");
            let left = plan(model, &state(6.0, 15.0, -1.0)).unwrap();
            assert!(left.at(4.5).d_m == 2.0, "from a centre, the next one");
        }
        // Beyond the outermost lane centre, crossing the road, off the carriageway or oncoming:
        // no end.
        let cv = |d_m, s_dot_mps, d_dot_mps| plan(ProcessModel::ConstantVelocity, &state(d_m, s_dot_mps, d_dot_mps));
        assert!((cv(10.5, 15.0, 1.0).unwrap().at(2.0).d_m - 12.5).abs() < 1e-9);
        assert!((cv(4.5, 1.0, 3.0).unwrap().at(4.0).d_m - 16.5).abs() < 1e-9, "crossing");
        assert!((cv(-9.0, 15.0, 2.0).unwrap().at(4.0).d_m + 1.0).abs() < 1e-9, "off the carriageway");
        assert!((cv(4.5, -15.0, 2.0).unwrap().at(4.0).d_m - 12.5).abs() < 1e-9, "oncoming");
    }

    #[test]
    fn a_standing_car_has_no_lane_change_model() {
        let lanes = Lanes::default();
        let standing = state(lanes.center_d(1), 0.0, 0.0);
        assert!(plan(ProcessModel::LaneChangeLeft, &standing).is_none());
        assert!(plan(ProcessModel::LaneChangeRight, &standing).is_none());
        assert!(plan(ProcessModel::LaneKeeping, &standing).is_some());
        let rolling = state(lanes.center_d(1), 2.5, 0.0);
        assert!(plan(ProcessModel::LaneChangeLeft, &rolling).is_some());
        assert!(plan(ProcessModel::LaneChangeLeft, &state(lanes.center_d(1), f64::NAN, 0.0)).is_none());
    }

    #[test]
    fn a_fast_lane_change_gets_a_short_template() {
        // Half way through a 1.5 s change from d = 10 to d = 6 the quintic moves at its peak,
        // 1.875 * 4 m / 1.5 s = 5 m/s: the remaining half takes 0.75 s (with the speed margin,
        // 1.875 * 4 / 4.85 * 0.5 = 0.77 s).
        let fast = plan(ProcessModel::LaneChangeLeft, &state(8.0, 12.0, -5.0)).unwrap();
        assert!((fast.at(0.8).d_m - 6.0).abs() < 0.01, "{:?}", fast.at(0.8));
        // Never shorter than the shortest change, never longer than the nominal one.
        let faster = plan(ProcessModel::LaneChangeLeft, &state(8.0, 12.0, -20.0)).unwrap();
        assert!((faster.at(0.6).d_m - 6.0).abs() < 0.01 && (faster.at(0.5).d_m - 6.0).abs() > 0.01);
        let slow = plan(ProcessModel::LaneChangeLeft, &state(8.0, 12.0, -0.5)).unwrap();
        assert!((slow.at(1.5).d_m - 6.0).abs() > 0.05 && (slow.at(2.0).d_m - 6.0).abs() < 1e-6);
        // Moving away from the target, or keeping the lane: the nominal template.
        let away = plan(ProcessModel::LaneChangeLeft, &state(10.0, 12.0, 1.0)).unwrap();
        assert!((away.at(4.0).d_m - 6.0).abs() < 1e-6 && (away.at(3.0).d_m - 6.0).abs() > 0.1);
    }

    #[test]
    fn stopping_stops_and_never_reverses() {
        let p = plan(ProcessModel::Stopping, &state(6.0, 10.0, 0.0)).unwrap();
        let end = p.at(10.0);
        assert_eq!(end.s_dot_mps, 0.0);
        assert!((end.s_m - (100.0 + 100.0 / 5.0)).abs() < 1e-9, "v^2 / 2a = 20 m");
        let mut braking = state(6.0, 3.0, 0.0);
        braking.s_ddot_mps2 = -3.0;
        let ca = plan(ProcessModel::ConstantAcceleration, &braking).unwrap();
        assert_eq!(ca.at(5.0).s_dot_mps, 0.0);
        assert!((ca.at(5.0).s_m - 101.5).abs() < 1e-9);
        let stopped = plan(ProcessModel::Stopping, &state(6.0, 0.0, 0.0)).unwrap();
        assert_eq!(stopped.at(5.0).s_m, 100.0);
    }

    #[test]
    fn noise_grows_with_the_horizon() {
        let noise = ProcessNoise::default_for(ProcessModel::ConstantVelocity);
        let (a, _) = noise.position_variance_m2(1.0);
        let (b, _) = noise.position_variance_m2(2.0);
        assert!(b > a && a > 0.0);
    }
}
