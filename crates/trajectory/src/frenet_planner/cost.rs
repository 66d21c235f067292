//! The lattice's cost terms, each in closed form (Werling et al.): lateral
//! `C_d = jerk * J_d + time * T_d + lateral_offset * (d_T - lane centre)^2 + lane * |lane - target|
//! + lateral_delay * delay + straddle * time across a lane line` (a move along the distance as if
//! driven at the pull-out's rolling speed), longitudinal
//! `C_s = jerk * J_s + time * T_s + speed * (v_T - v_ref)^2 + follow_distance * offset^2`, and a
//! pair's `lateral * C_d + longitudinal * C_s` (see [`CostWeights`]).
//!
//! Read next: `search.rs` (the pairs checked in this cost order).

use super::config::CostWeights;
use super::lane_table::nearest_lane;
use super::lateral::DistancePath;
use crate::braking::BrakingProfile;
use crate::jmt::{Polynomial, jerk_squared_integral};
use common::frenet::Lanes;

/// Added to an emergency profile's cost: dearer than any lattice candidate.
pub(super) const EMERGENCY_COST: f64 = 1e4;

/// A lateral quintic's terms besides its jerk integral.
#[derive(Debug, Clone, Copy)]
pub(super) struct Lateral {
    pub(super) duration: f64,
    /// End offset from the lane centre, metres.
    pub(super) offset_m: f64,
    /// Lanes between the end lane and the target lane.
    pub(super) lane_gap: f64,
    /// How much later than the previous plan's manoeuvre to the same lane it ends, seconds.
    pub(super) delay_s: f64,
}

/// A lateral quintic to a lane: jerk, horizon, offset, lane, delay and straddle terms.
pub(super) fn lateral_cost(weights: &CostWeights, polynomial: &Polynomial, terms: &Lateral, straddle_s: f64) -> f64 {
    weights.jerk * jerk_squared_integral(polynomial)
        + weights.time * terms.duration
        + weights.lateral_offset * terms.offset_m.powi(2)
        + weights.lane * terms.lane_gap
        + weights.lateral_delay * terms.delay_s
        + weights.straddle * straddle_s
}

/// A lateral move along the distance, priced as the same path driven at `rolling_mps`: its
/// jerk integral in time is `v^5` times the one along the distance, its horizon the time the
/// rest of it takes; plus the offset and lane terms.
pub(super) fn distance_lateral_cost(
    weights: &CostWeights,
    path: &DistancePath,
    rolling_mps: f64,
    offset_m: f64,
    lane_gap: f64,
    s_now_m: f64,
) -> f64 {
    weights.jerk * rolling_mps.powi(5) * jerk_squared_integral(&path.polynomial)
        + weights.time * path.left_m(s_now_m) / rolling_mps
        + weights.lateral_offset * offset_m.powi(2)
        + weights.lane * lane_gap
}

/// A speed-keeping (or stopping) quartic's terms besides its jerk integral.
#[derive(Debug, Clone, Copy)]
pub(super) struct SpeedKeeping {
    pub(super) duration: f64,
    /// End speed minus the reference speed, m/s.
    pub(super) speed_error_mps: f64,
    /// The follow position behind a constraining leader at the end, if there is one.
    pub(super) follow_s: Option<f64>,
}

/// A speed-keeping quartic: jerk, horizon, speed and (behind a constraining leader) distance.
pub(super) fn speed_keeping_cost(weights: &CostWeights, polynomial: &Polynomial, terms: &SpeedKeeping) -> f64 {
    let duration = terms.duration;
    let gap_cost = terms
        .follow_s
        .map_or(0.0, |follow_s| weights.follow_distance * (polynomial.position(duration) - follow_s).powi(2));
    weights.jerk * jerk_squared_integral(polynomial)
        + weights.time * duration
        + weights.speed * terms.speed_error_mps.powi(2)
        + gap_cost
}

/// A following quintic's terms besides its jerk integral.
#[derive(Debug, Clone, Copy)]
pub(super) struct Following {
    pub(super) duration: f64,
    /// End offset from the follow position, metres.
    pub(super) offset: f64,
    /// End speed minus the reference speed, m/s.
    pub(super) speed_error_mps: f64,
}

/// A following quintic: jerk, horizon, distance and speed.
pub(super) fn following_cost(weights: &CostWeights, polynomial: &Polynomial, terms: &Following) -> f64 {
    weights.jerk * jerk_squared_integral(polynomial)
        + weights.time * terms.duration
        + weights.follow_distance * terms.offset * terms.offset
        + weights.speed * terms.speed_error_mps.powi(2)
}

/// An emergency braking profile: [`EMERGENCY_COST`] plus jerk and speed.
pub(super) fn emergency_cost(weights: &CostWeights, profile: &BrakingProfile, speed_error_mps: f64) -> f64 {
    EMERGENCY_COST + weights.jerk * profile.jerk_squared_integral() + weights.speed * speed_error_mps.powi(2)
}

/// A pair of a lateral and a longitudinal candidate.
pub(super) fn pair_cost(weights: &CostWeights, lateral: f64, longitudinal: f64) -> f64 {
    weights.lateral * lateral + weights.longitudinal * longitudinal
}

/// Time the body (of width `ego_width_m`) spends across a lane line while following
/// `polynomial`, seconds, sampled every 0.1 s: where its centre is more than half a lane minus
/// half the width off the nearest lane centre.
pub(super) fn straddle_s(polynomial: &Polynomial, lanes: Lanes, ego_width_m: f64) -> f64 {
    const STEP_S: f64 = 0.1;
    let allowed_m = 0.5 * lanes.width_m - 0.5 * ego_width_m;
    let samples = (polynomial.duration_s / STEP_S).ceil().max(0.0) as usize;
    let across = (0..samples)
        .filter(|&i| {
            let d_m = polynomial.position((i as f64 + 0.5) * STEP_S);
            (d_m - lanes.center_d(nearest_lane(lanes, d_m))).abs() > allowed_m
        })
        .count();
    across as f64 * STEP_S
}
