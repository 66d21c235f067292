//! Goal-aware speed: the speed to aim for so the ego is inside a goal's stretch of road during
//! its time window, at a speed inside its interval (a CommonRoad planning problem's goal).
//!
//! The law, with margins inside every bound (a fraction of the window, at most 2 m and 0.3 s):
//! - arrive in time: at least `(entry - s) / (arrive_by - now)`, where `entry` is just past
//!   the stretch's start and `arrive_by` just before the window closes;
//! - not too early: while the window is not open yet, at most `(exit - s) / (opens - now)`, so
//!   the ego is still short of the stretch's end when it opens;
//! - the cruise speed in between, capped by `max_speed_mps`, and inside the goal's speed
//!   interval when it has one.
//!
//! When the bounds cross, or arriving needs more than `max_speed_mps`, or the stretch was passed
//! before the window opened, the goal is not reachable by speed alone: the result says so and
//! holds the speed that comes closest.

use common::frenet::FrenetRoad;
use serde::{Deserialize, Serialize};

/// A goal as a stretch of road and a time window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GoalWindow {
    /// Where the stretch starts along the road, metres.
    pub s_start_m: f64,
    /// Where it ends, metres.
    pub s_end_m: f64,
    /// When the window opens, seconds.
    pub opens_s: f64,
    /// When it closes, seconds.
    pub closes_s: f64,
    /// The speed interval at the goal, if any, m/s.
    pub speed_mps: Option<(f64, f64)>,
}

/// The speed to aim for and whether the goal can be reached.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GoalSpeed {
    /// The target speed, m/s (finite, non-negative).
    pub target_mps: f64,
    /// False when no speed within the bounds reaches the goal in its window.
    pub reachable: bool,
}

/// Largest margin inside the stretch, metres.
const MAX_MARGIN_M: f64 = 2.0;
/// Largest margin inside the window, seconds.
const MAX_MARGIN_S: f64 = 0.3;
/// The shortest time the law divides by, seconds.
const MIN_TIME_S: f64 = 0.1;

/// The speed for `window` at `now_s` with the ego at `ego_s_m`. See the module documentation.
#[must_use]
pub fn goal_speed(window: &GoalWindow, now_s: f64, ego_s_m: f64, cruise_mps: f64, max_speed_mps: f64) -> GoalSpeed {
    let finite = |value: f64, fallback: f64| if value.is_finite() { value } else { fallback };
    let max_speed = finite(max_speed_mps, 0.0).max(0.0);
    let cruise = finite(cruise_mps, 0.0).clamp(0.0, max_speed);
    let inputs = [window.s_start_m, window.s_end_m, window.opens_s, window.closes_s, now_s, ego_s_m];
    if inputs.iter().any(|v| !v.is_finite()) {
        return GoalSpeed { target_mps: cruise, reachable: false };
    }
    let length_m = (window.s_end_m - window.s_start_m).max(0.0);
    let margin_m = (0.25 * length_m).min(MAX_MARGIN_M);
    let (entry_m, exit_m) = (window.s_start_m + margin_m, window.s_end_m - margin_m);
    let span_s = (window.closes_s - window.opens_s).max(0.0);
    let margin_s = (0.25 * span_s).min(MAX_MARGIN_S);
    let (opens_s, arrive_by_s) = (window.opens_s + margin_s, window.closes_s - margin_s);

    let min_mps = if ego_s_m < entry_m { (entry_m - ego_s_m) / (arrive_by_s - now_s).max(MIN_TIME_S) } else { 0.0 };
    let max_mps = if now_s < opens_s { (exit_m - ego_s_m).max(0.0) / (opens_s - now_s) } else { f64::INFINITY };
    let (interval_low, interval_high) = window.speed_mps.map_or((0.0, f64::INFINITY), |(low, high)| {
        let inset = 0.1 * (high - low).max(0.0);
        (low.max(0.0) + inset, high - inset)
    });
    let high = max_mps.min(max_speed).min(interval_high);
    let low = min_mps.max(interval_low);
    let passed = ego_s_m > exit_m && now_s < opens_s;
    let reachable = low <= high && !passed && now_s <= window.closes_s;
    let target = if reachable { cruise.clamp(low, high) } else { low.min(max_speed) };
    GoalSpeed { target_mps: finite(target, 0.0).clamp(0.0, max_speed), reachable }
}

/// The highest speed from which the lane at `d_m` can be driven from `s_m` over the next
/// `distance_m` with at most `lateral_accel_mps2` of lateral acceleration, braking at
/// `braking_mps2` before each curve: the least over the samples (every metre, at distance
/// `x` ahead) of `sqrt(a / kappa + 2 b x)`, with the lane's curvature `kappa / (1 - kappa d)`
/// (the reference's `kappa`, d to the right). Infinite on a straight and for non-finite input.
#[must_use]
pub fn curve_speed_mps(
    road: &FrenetRoad,
    s_m: f64,
    d_m: f64,
    distance_m: f64,
    lateral_accel_mps2: f64,
    braking_mps2: f64,
) -> f64 {
    let finite = [s_m, d_m, distance_m, lateral_accel_mps2, braking_mps2].iter().all(|v| v.is_finite());
    if !(finite && lateral_accel_mps2 > 0.0 && braking_mps2 >= 0.0) {
        return f64::INFINITY;
    }
    let steps = distance_m.clamp(0.0, 500.0).ceil() as usize;
    (0..=steps)
        .map(|k| {
            let ahead_m = k as f64;
            let kappa = road.curvature_at(s_m + ahead_m);
            let scale = 1.0 - kappa * d_m;
            let lane_kappa = if scale > 0.05 { (kappa / scale).abs() } else { f64::INFINITY };
            if lane_kappa > 0.0 {
                (lateral_accel_mps2 / lane_kappa + 2.0 * braking_mps2 * ahead_m).sqrt()
            } else {
                f64::INFINITY
            }
        })
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn window() -> GoalWindow {
        GoalWindow { s_start_m: 75.0, s_end_m: 150.0, opens_s: 3.5, closes_s: 4.0, speed_mps: None }
    }

    #[test]
    fn cruise_speed_when_it_arrives_in_time() {
        let speed = goal_speed(&window(), 0.0, 35.0, 12.0, 30.0);
        assert!(speed.reachable);
        assert_eq!(speed.target_mps, 12.0);
    }

    #[test]
    fn faster_when_cruise_arrives_late() {
        let speed = goal_speed(&window(), 0.0, 35.0, 5.0, 30.0);
        assert!(speed.reachable);
        // (77 - 35) m in (3.875 - 0) s.
        assert!((speed.target_mps - 42.0 / 3.875).abs() < 1e-9, "{speed:?}");
    }

    #[test]
    fn slower_when_cruise_passes_before_the_window_opens() {
        let speed = goal_speed(&window(), 0.0, 35.0, 60.0, 60.0);
        assert!(speed.reachable);
        assert!((speed.target_mps - 113.0 / 3.625).abs() < 1e-9, "{speed:?}");
    }

    #[test]
    fn inside_the_speed_interval() {
        let goal = GoalWindow { speed_mps: Some((0.0, 8.6)), ..window() };
        let speed = goal_speed(&goal, 0.0, 60.0, 12.0, 30.0);
        assert!(speed.reachable);
        assert!((speed.target_mps - 7.74).abs() < 1e-9, "{speed:?}");
    }

    #[test]
    fn unreachable_beyond_the_top_speed() {
        let speed = goal_speed(&window(), 0.0, 0.0, 10.0, 15.0);
        assert!(!speed.reachable);
        assert_eq!(speed.target_mps, 15.0);
    }

    #[test]
    fn curve_speed_is_the_lateral_limit_on_the_arc_and_grows_with_the_braking_distance() {
        use common::frenet::Lanes;
        use common::road_geometry::RoadGeometry;
        // A stadium: 200 m straights, 50 m radius (turning left), the lane centre 2 m right.
        let road = RoadGeometry::stadium(200.0, 50.0).build(Lanes { count: 1, width_m: 4.0 }).expect("builds");
        let on_arc_mps = (4.0_f64 * 52.0).sqrt();
        let arc_s_m = (0..4000).map(|k| f64::from(k) * 0.1).find(|s| road.curvature_at(*s) > 0.019).expect("an arc");
        let at_arc = curve_speed_mps(&road, arc_s_m + 10.0, 2.0, 5.0, 4.0, 1.5);
        assert!((at_arc - on_arc_mps).abs() < 0.05 * on_arc_mps, "{at_arc} vs {on_arc_mps}");
        let before = curve_speed_mps(&road, arc_s_m - 20.0, 2.0, 40.0, 4.0, 1.5);
        assert!(before > at_arc && before <= (on_arc_mps.powi(2) + 2.0 * 1.5 * 21.0).sqrt() + 0.5, "{before}");
        assert_eq!(curve_speed_mps(&road, arc_s_m, 2.0, 5.0, f64::NAN, 1.5), f64::INFINITY);
    }

    #[test]
    fn non_finite_input_is_unreachable_and_finite() {
        let speed = goal_speed(&window(), f64::NAN, 0.0, 10.0, 15.0);
        assert!(!speed.reachable);
        assert!(speed.target_mps.is_finite());
    }
}
