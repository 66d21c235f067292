//! Road arithmetic shared by the planner's parts: distances along a possibly closed road and the
//! lane bit masks that say which lanes a footprint overlaps.

use common::frenet::Lanes;

/// The most lanes the planner handles (lanes are a bit mask); wider roads use the first 64.
pub const MAX_LANES: usize = 64;

/// Signed distance along the road from `from` to `to` (shortest way round on a loop):
/// `common::frenet::s_delta_on`.
pub(super) fn s_delta(from_m: f64, to_m: f64, loop_length_m: Option<f64>) -> f64 {
    common::frenet::s_delta_on(from_m, to_m, loop_length_m)
}

pub(super) fn lane_mask(lane: usize) -> u64 {
    if lane < MAX_LANES { 1u64 << lane } else { 0 }
}

/// Lanes overlapped by the lateral extent `[d - half_width, d + half_width]`.
pub(super) fn footprint_mask(d_m: f64, half_width_m: f64, lanes: Lanes) -> u64 {
    let count = lanes.count.min(MAX_LANES);
    if count == 0 || !d_m.is_finite() {
        return 0;
    }
    let shrink = 1e-6;
    let low = ((d_m - half_width_m + shrink) / lanes.width_m).floor();
    let high = ((d_m + half_width_m - shrink) / lanes.width_m).floor();
    let low = low.max(0.0);
    let high = high.min(count as f64 - 1.0);
    if !(low <= high) {
        return 0;
    }
    let mut mask = 0;
    for lane in (low as usize)..=(high as usize) {
        mask |= lane_mask(lane);
    }
    mask
}

/// `s_m` wrapped onto a closed road of `loop_length_m` (unchanged on an open road).
pub(super) fn wrap(s_m: f64, loop_length_m: Option<f64>) -> f64 {
    match loop_length_m {
        Some(length) => s_m.rem_euclid(length),
        None => s_m,
    }
}

/// Distance still to go along the road from `s_m` to the goal at `goal_s_m` (forward round the
/// loop on a closed road).
pub(super) fn goal_remaining_m(s_m: f64, goal_s_m: f64, loop_length_m: Option<f64>) -> f64 {
    match loop_length_m {
        Some(length) => (goal_s_m - s_m).rem_euclid(length),
        None => goal_s_m - s_m,
    }
}
