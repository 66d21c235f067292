//! The cost functions. Each maps one concern of one rough trajectory to [0, 1] and is shaped by
//! [`CostParams`]; the planner sums them with the situation's [`crate::config::Weights`]
//! (both sides are [`CostTerms`], whose module says how to add a term).
//!
//! | cost | category | value |
//! |---|---|---|
//! | `collision` | feasibility | 1 when the ego's footprint overlaps a predicted vehicle in a shared lane |
//! | `acceleration` | feasibility | 1 - exp(-excess / scale), braking demanded beyond `max_decel_mps2` |
//! | `buffer` | safety | max over samples of (1 - gap / (fraction * desired gap))^2, clamped to [0, 1] |
//! | `time_to_collision` | safety | max of (threshold - ttc) / threshold, clamped |
//! | `traffic_speed` | safety | 1 - exp(-(v_closing - tolerance) / scale), the fastest closing speed on a vehicle near the ego in the final lane |
//! | `target_gap` | safety | like `buffer`, in the lane a lane change aims at, while it moves there |
//! | `speed_limit` | legality | 1 - exp(-(v_max - limit) / scale) above the limit |
//! | `off_road` | legality | 1 when the intended or final lane is not on the road |
//! | `jerk` | comfort | 1 - exp(-(jerk - comfortable) / scale) |
//! | `lane_change` | comfort | `lane_change_penalty` (lane change) or `prepare_penalty` (prepare) |
//! | `reversal` | comfort | `reversal_penalty` exp(-t / decay) after a lane change, for moves back |
//! | `lane_speed` | efficiency | the lesson's (2 v_ref - v_intended - v_final) / (2 v_ref); a side lane's v is at least `next_lane_discount` times the speed of the lane beyond it |
//! | `goal_distance` | efficiency | the lesson's 1 - exp(-gain abs(delta d) / delta s), 1 once past the goal |

use crate::config::CostParams;
pub use crate::cost_terms::CostTerms;

/// Clamps into [0, 1]; NaN becomes 1 (the worst), so a numerical failure never looks attractive.
#[must_use]
pub fn unit(value: f64) -> f64 {
    if value.is_nan() { 1.0 } else { value.clamp(0.0, 1.0) }
}

/// 1 - exp(-excess / scale) for a positive excess, 0 otherwise.
#[must_use]
pub fn saturating_excess(excess: f64, scale: f64) -> f64 {
    if excess > 0.0 {
        unit(1.0 - (-excess / scale).exp())
    } else if excess.is_nan() {
        1.0
    } else {
        0.0
    }
}

/// Acceleration feasibility: braking demanded beyond the car's limit, `excess_mps2 >= 0`.
#[must_use]
pub fn acceleration_cost(excess_mps2: f64, params: &CostParams) -> f64 {
    saturating_excess(excess_mps2, params.accel_excess_scale_mps2)
}

/// The deficit of a bumper gap against the desired one, squared so that a slight shortfall costs
/// little: 0 at or above the desired gap, 1 at or below zero.
#[must_use]
pub fn gap_deficit(gap_m: f64, desired_m: f64) -> f64 {
    if gap_m <= 0.0 {
        1.0
    } else if desired_m <= 0.0 {
        0.0
    } else {
        unit(1.0 - gap_m / desired_m).powi(2)
    }
}

/// Time-to-collision cost: 0 when not closing or beyond the threshold, rising linearly to 1 at 0 s.
#[must_use]
pub fn ttc_cost(gap_m: f64, closing_speed_mps: f64, params: &CostParams) -> f64 {
    if closing_speed_mps <= 0.0 {
        return 0.0;
    }
    let ttc_s = gap_m.max(0.0) / closing_speed_mps;
    unit((params.ttc_threshold_s - ttc_s) / params.ttc_threshold_s)
}

/// Closing on nearby traffic: the fastest closing speed (the ego faster than a vehicle ahead, or
/// a vehicle behind faster than the ego; `None` without nearby vehicles), with a dead zone of
/// `traffic_speed_tolerance_mps`, then 1 - exp. A slower vehicle behind or a faster one ahead
/// opens its gap and costs nothing.
#[must_use]
pub fn traffic_speed_cost(closing_speed_mps: Option<f64>, params: &CostParams) -> f64 {
    match closing_speed_mps {
        Some(closing) => {
            saturating_excess(closing - params.traffic_speed_tolerance_mps, params.traffic_speed_scale_mps)
        }
        None => 0.0,
    }
}

/// Above the speed limit.
#[must_use]
pub fn speed_limit_cost(max_speed_mps: f64, limit_mps: f64, params: &CostParams) -> f64 {
    saturating_excess(max_speed_mps - limit_mps, params.speed_limit_scale_mps)
}

/// Jerk above the comfortable value.
#[must_use]
pub fn jerk_cost(jerk_mps3: f64, params: &CostParams) -> f64 {
    saturating_excess(jerk_mps3.abs() - params.comfortable_jerk_mps3, params.jerk_excess_scale_mps3)
}

/// Reversal hysteresis: `reversal_penalty * exp(-since / decay)` when the move goes back against
/// the last completed lane change.
#[must_use]
pub fn reversal_cost(is_reversal: bool, since_last_change_s: f64, params: &CostParams) -> f64 {
    if is_reversal {
        unit(params.reversal_penalty * (-since_last_change_s.max(0.0) / params.reversal_decay_s).exp())
    } else {
        0.0
    }
}

/// The lesson's inefficiency cost: how far the intended and final lanes' speeds fall below the
/// reference speed.
#[must_use]
pub fn lane_speed_cost(reference_mps: f64, intended_lane_mps: f64, final_lane_mps: f64) -> f64 {
    if !(reference_mps > 0.0) {
        return 0.0;
    }
    let intended = intended_lane_mps.min(reference_mps);
    let final_ = final_lane_mps.min(reference_mps);
    unit((2.0 * reference_mps - intended - final_) / (2.0 * reference_mps))
}

/// The lesson's goal-distance cost `1 - exp(-gain |delta d| / delta s)`: `lateral_m` is the
/// summed lateral distance of the intended and final lanes to the goal lane, `remaining_m` the
/// distance still to go along the road. Past the goal (`remaining_m <= 0`) it is 1 unless in the
/// goal lane.
#[must_use]
pub fn goal_distance_cost(lateral_m: f64, remaining_m: f64, params: &CostParams) -> f64 {
    if !(lateral_m > 0.0) {
        0.0
    } else if remaining_m > 0.0 {
        unit(1.0 - (-params.goal_lateral_gain * lateral_m / remaining_m).exp())
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_are_bounded_and_monotone() {
        let p = CostParams::default();
        assert_eq!(gap_deficit(-1.0, 10.0), 1.0);
        assert_eq!(gap_deficit(10.0, 10.0), 0.0);
        assert!((gap_deficit(5.0, 10.0) - 0.25).abs() < 1e-12);
        assert_eq!(ttc_cost(10.0, -1.0, &p), 0.0);
        assert!(ttc_cost(1.0, 1.0, &p) > ttc_cost(2.0, 1.0, &p));
        assert_eq!(lane_speed_cost(10.0, 10.0, 10.0), 0.0);
        assert!((lane_speed_cost(10.0, 5.0, 5.0) - 0.5).abs() < 1e-12);
        assert_eq!(goal_distance_cost(0.0, 10.0, &p), 0.0);
        assert_eq!(goal_distance_cost(4.0, -1.0, &p), 1.0);
        assert!(goal_distance_cost(4.0, 10.0, &p) > goal_distance_cost(4.0, 100.0, &p));
        assert_eq!(saturating_excess(f64::NAN, 1.0), 1.0);
        assert_eq!(unit(f64::NAN), 1.0);
        for x in [-1e300, -1.0, 0.0, 0.3, 1.0, 1e300, f64::INFINITY] {
            for value in [
                acceleration_cost(x, &p),
                speed_limit_cost(x, 0.0, &p),
                jerk_cost(x, &p),
                reversal_cost(true, x, &p),
                goal_distance_cost(x.abs(), x, &p),
                traffic_speed_cost(Some(x), &p),
            ] {
                assert!((0.0..=1.0).contains(&value), "{x} -> {value}");
            }
        }
    }
}
