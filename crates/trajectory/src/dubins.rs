//! Dubins curves: the shortest forward-only paths between two poses with a minimum turning
//! radius (Dubins 1957): the words LSL, RSR, LSR, RSL, RLR and LRL.
//!
//! Each word is built from the tangent geometry of the turning circles at both poses and
//! verified by integration, as in [`crate::reeds_shepp`], whose [`CurvePath`] type it returns.

use crate::reeds_shepp::{CurvePath, SegmentKind, accept, normalized_goal};
use common::Pose2;
use common::Vec2;
use std::f64::consts::TAU;

/// An angle in [0, 2 pi), with values a rounding error below 2 pi snapped to 0 (no full circles).
fn positive_angle(angle_rad: f64) -> f64 {
    let angle = angle_rad.rem_euclid(TAU);
    if angle > TAU - 1e-9 { 0.0 } else { angle }
}

/// Every Dubins candidate from `start` to `goal` for a minimum turning radius, verified.
#[must_use]
pub fn candidates(start: &Pose2, goal: &Pose2, radius_m: f64) -> Vec<CurvePath> {
    use SegmentKind::{Left as L, Right as R, Straight as S};
    let mut out = Vec::with_capacity(8);
    if !(radius_m > 0.0 && radius_m.is_finite() && start.is_finite() && goal.is_finite()) {
        return out;
    }
    let target = normalized_goal(start, goal, radius_m);
    let (x, y, phi) = target;
    let (sin, cos) = phi.sin_cos();
    let start_left = Vec2::new(0.0, 1.0);
    let start_right = Vec2::new(0.0, -1.0);
    let goal_left = Vec2::new(x - sin, y + cos);
    let goal_right = Vec2::new(x + sin, y - cos);

    // LSL and RSR: outer tangents.
    let between = goal_left - start_left;
    let theta = between.y.atan2(between.x);
    accept(
        &[(L, positive_angle(theta)), (S, between.length()), (L, positive_angle(phi - theta))],
        target,
        1.0,
        &mut out,
    );
    let between = goal_right - start_right;
    let theta = between.y.atan2(between.x);
    accept(
        &[(R, positive_angle(-theta)), (S, between.length()), (R, positive_angle(theta - phi))],
        target,
        1.0,
        &mut out,
    );

    // LSR and RSL: inner tangents, when the circles do not overlap.
    let between = goal_right - start_left;
    if between.length_squared() >= 4.0 {
        let straight = (between.length_squared() - 4.0).sqrt();
        let theta = between.y.atan2(between.x) + 2.0f64.atan2(straight);
        accept(&[(L, positive_angle(theta)), (S, straight), (R, positive_angle(theta - phi))], target, 1.0, &mut out);
    }
    let between = goal_left - start_right;
    if between.length_squared() >= 4.0 {
        let straight = (between.length_squared() - 4.0).sqrt();
        let theta = between.y.atan2(between.x) - 2.0f64.atan2(straight);
        accept(&[(R, positive_angle(-theta)), (S, straight), (L, positive_angle(phi - theta))], target, 1.0, &mut out);
    }

    // RLR and LRL: a third circle touching both, on either side.
    for (first, last, middle_kind) in [(start_right, goal_right, L), (start_left, goal_left, R)] {
        let between = last - first;
        let half = 0.5 * between.length();
        if !(1e-12..=2.0).contains(&half) {
            continue;
        }
        let normal = Vec2::new(-between.y, between.x) / (2.0 * half);
        let offset = (4.0 - half * half).sqrt();
        for side in [1.0, -1.0] {
            let middle = first + 0.5 * between + side * offset * normal;
            let u = 0.5 * (middle - first);
            let w = 0.5 * (middle - last);
            let segments = if middle_kind == L {
                let theta1 = (-u.x).atan2(u.y);
                let theta2 = (-w.x).atan2(w.y);
                [(R, positive_angle(-theta1)), (L, positive_angle(theta2 - theta1)), (R, positive_angle(theta2 - phi))]
            } else {
                let theta1 = u.x.atan2(-u.y);
                let theta2 = w.x.atan2(-w.y);
                [(L, positive_angle(theta1)), (R, positive_angle(theta1 - theta2)), (L, positive_angle(phi - theta2))]
            };
            accept(&segments, target, 1.0, &mut out);
        }
    }
    for path in &mut out {
        path.radius_m = radius_m;
        for segment in &mut path.segments {
            segment.length_m *= radius_m;
        }
    }
    out
}

/// The shortest Dubins path from `start` to `goal`, or `None` for invalid input.
#[must_use]
pub fn shortest(start: &Pose2, goal: &Pose2, radius_m: f64) -> Option<CurvePath> {
    candidates(start, goal, radius_m).into_iter().min_by(|a, b| a.length_m().total_cmp(&b.length_m()))
}

/// The length of the shortest Dubins path (the non-holonomic heuristic without reverse), metres;
/// infinite for invalid input.
#[must_use]
pub fn distance_m(start: &Pose2, goal: &Pose2, radius_m: f64) -> f64 {
    shortest(start, goal, radius_m).map_or(f64::INFINITY, |p| p.length_m())
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::units::wrap_angle;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    #[test]
    fn u_turn_is_half_a_circle() {
        // Facing +x, goal 2R to the left facing -x: a half circle to the left.
        let path = shortest(&Pose2::new(0.0, 0.0, 0.0), &Pose2::new(0.0, 6.0, std::f64::consts::PI), 3.0).unwrap();
        assert!((path.length_m() - 3.0 * std::f64::consts::PI).abs() < 1e-9, "{path:?}");
        assert!(shortest(&Pose2::new(0.0, 0.0, 0.0), &Pose2::new(1.0, 0.0, 0.0), 0.0).is_none());
    }

    proptest! {
        #[test]
        fn every_candidate_is_forward_and_reaches_the_goal(
            x in -20.0f64..20.0, y in -20.0f64..20.0, h in -PI..PI, gh in -PI..PI,
            radius in 0.5f64..6.0,
        ) {
            let start = Pose2::new(-1.0, 2.0, h);
            let goal = Pose2::new(x, y, gh);
            let all = candidates(&start, &goal, radius);
            // LSL and RSR always exist.
            prop_assert!(all.len() >= 2);
            for path in &all {
                prop_assert!(path.segments.iter().all(|s| s.length_m >= 0.0));
                let end = path.end_pose(&start);
                prop_assert!((end.x_m - goal.x_m).abs() < 1e-5 && (end.y_m - goal.y_m).abs() < 1e-5);
                prop_assert!(wrap_angle(end.heading_rad - goal.heading_rad).abs() < 1e-6);
            }
        }
    }
}
