//! Motion models shared by several stages: constant velocity, CTRV (constant turn rate and
//! velocity, with the straight-line branch for near-zero yaw rate), the kinematic bicycle and
//! odometry.
//!
//! All are deterministic; filters add their own noise around them. Poses are rear-axle (bicycle)
//! or body-centre (the others) poses in the map frame.

use crate::geometry::Pose2;
use crate::units::wrap_angle;
use serde::{Deserialize, Serialize};

/// Below this yaw rate CTRV uses the straight-line limit (the exact formula divides by it).
pub const CTRV_MIN_YAW_RATE_RADPS: f64 = 1e-5;

/// Moves a pose straight along its heading at `speed_mps` for `dt_s`.
#[must_use]
pub fn constant_velocity(pose: &Pose2, speed_mps: f64, dt_s: f64) -> Pose2 {
    let distance = speed_mps * dt_s;
    let (sin, cos) = pose.heading_rad.sin_cos();
    Pose2 { x_m: pose.x_m + distance * cos, y_m: pose.y_m + distance * sin, heading_rad: pose.heading_rad }
}

/// Constant turn rate and velocity: the pose after driving `speed_mps` while turning at
/// `yaw_rate_radps` for `dt_s`.
///
/// For |yaw rate| below [`CTRV_MIN_YAW_RATE_RADPS`] the limit (a straight line) is used, so the
/// result is continuous in the yaw rate and never divides by zero.
#[must_use]
pub fn ctrv(pose: &Pose2, speed_mps: f64, yaw_rate_radps: f64, dt_s: f64) -> Pose2 {
    if yaw_rate_radps.abs() < CTRV_MIN_YAW_RATE_RADPS {
        let mut moved = constant_velocity(pose, speed_mps, dt_s);
        moved.heading_rad = wrap_angle(pose.heading_rad + yaw_rate_radps * dt_s);
        return moved;
    }
    let theta = pose.heading_rad;
    let theta_next = theta + yaw_rate_radps * dt_s;
    let radius = speed_mps / yaw_rate_radps;
    Pose2 {
        x_m: pose.x_m + radius * (theta_next.sin() - theta.sin()),
        y_m: pose.y_m + radius * (theta.cos() - theta_next.cos()),
        heading_rad: wrap_angle(theta_next),
    }
}

/// Kinematic bicycle about the rear axle: drive `distance_m` (negative in reverse) with the front
/// wheels at `steer_rad`, for a vehicle of `wheelbase_m`. Exact arc integration.
#[must_use]
pub fn bicycle_rear_axle(pose: &Pose2, distance_m: f64, steer_rad: f64, wheelbase_m: f64) -> Pose2 {
    let curvature_1pm = steer_rad.tan() / wheelbase_m;
    arc(pose, distance_m, curvature_1pm)
}

/// Drives `distance_m` along a circular arc of signed `curvature_1pm` (positive turns left).
#[must_use]
pub fn arc(pose: &Pose2, distance_m: f64, curvature_1pm: f64) -> Pose2 {
    let (sin, cos) = pose.heading_rad.sin_cos();
    arc_parts(pose, sin, cos, distance_m, curvature_1pm).0
}

/// [`arc`] for a caller that has the sine and cosine of `pose`'s heading, returning also those
/// of the new heading: one sine-cosine per piece along a sampled primitive instead of the three
/// an arc and a footprint check take apart. The same arithmetic as [`arc`], so the same bits.
#[must_use]
pub fn arc_sin_cos(pose: &Pose2, sin: f64, cos: f64, distance_m: f64, curvature_1pm: f64) -> (Pose2, f64, f64) {
    let (moved, turned) = arc_parts(pose, sin, cos, distance_m, curvature_1pm);
    let (new_sin, new_cos) = match turned {
        // `turned` is the sine-cosine of the unwrapped heading: the new one's unless wrapped.
        Some((s1, c1)) if moved.heading_rad.to_bits() == (pose.heading_rad + distance_m * curvature_1pm).to_bits() => {
            (s1, c1)
        }
        _ if moved.heading_rad.to_bits() == pose.heading_rad.to_bits() => (sin, cos),
        _ => moved.heading_rad.sin_cos(),
    };
    (moved, new_sin, new_cos)
}

/// The arc from `pose` (whose heading has sine `sin` and cosine `cos`), with the sine-cosine of
/// the unwrapped new heading when the turn needed it.
fn arc_parts(pose: &Pose2, sin: f64, cos: f64, distance_m: f64, curvature_1pm: f64) -> (Pose2, Option<(f64, f64)>) {
    let dtheta = distance_m * curvature_1pm;
    let turned = pose.heading_rad + dtheta;
    if dtheta.abs() < 1e-9 {
        let moved = Pose2 {
            x_m: pose.x_m + distance_m * cos,
            y_m: pose.y_m + distance_m * sin,
            heading_rad: wrap_angle(turned),
        };
        return (moved, None);
    }
    let radius = 1.0 / curvature_1pm;
    let (s1, c1) = turned.sin_cos();
    let moved = Pose2 {
        x_m: pose.x_m + radius * (s1 - sin),
        y_m: pose.y_m + radius * (cos - c1),
        heading_rad: wrap_angle(turned),
    };
    (moved, Some((s1, c1)))
}

/// The odometry motion model: a rotation, a translation, and a second rotation, all in the body
/// frame of the start pose (Thrun, Burgard and Fox, Probabilistic Robotics, 5.4).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Odometry {
    /// First rotation, radians.
    pub rotation1_rad: f64,
    /// Translation, metres.
    pub translation_m: f64,
    /// Second rotation, radians.
    pub rotation2_rad: f64,
}

impl Odometry {
    /// A straight move measured by a wheel encoder: `wheel_turns` times the wheel circumference.
    #[must_use]
    pub fn from_wheel_turns(wheel_turns: f64, wheel_circumference_m: f64) -> Self {
        Self { rotation1_rad: 0.0, translation_m: wheel_turns * wheel_circumference_m, rotation2_rad: 0.0 }
    }

    /// The odometry that explains the motion from `before` to `after`.
    #[must_use]
    pub fn between(before: &Pose2, after: &Pose2) -> Self {
        let dx = after.x_m - before.x_m;
        let dy = after.y_m - before.y_m;
        let translation_m = dx.hypot(dy);
        let rotation1_rad = if translation_m > 1e-9 { wrap_angle(dy.atan2(dx) - before.heading_rad) } else { 0.0 };
        let rotation2_rad = wrap_angle(after.heading_rad - before.heading_rad - rotation1_rad);
        Self { rotation1_rad, translation_m, rotation2_rad }
    }

    /// Applies the odometry to a pose.
    #[must_use]
    pub fn apply(&self, pose: &Pose2) -> Pose2 {
        let heading = pose.heading_rad + self.rotation1_rad;
        let (sin, cos) = heading.sin_cos();
        Pose2::new(
            pose.x_m + self.translation_m * cos,
            pose.y_m + self.translation_m * sin,
            heading + self.rotation2_rad,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn ctrv_quarter_circle() {
        // 10 m/s at pi/20 rad/s for 10 s: a quarter circle of radius 200/pi.
        let end = ctrv(&Pose2::new(0.0, 0.0, 0.0), 10.0, FRAC_PI_2 / 10.0, 10.0);
        let radius = 10.0 / (FRAC_PI_2 / 10.0);
        assert!((end.x_m - radius).abs() < 1e-9 && (end.y_m - radius).abs() < 1e-9);
        assert!((end.heading_rad - FRAC_PI_2).abs() < 1e-12);
        // The lesson's CTRV example: (102, 65, 5pi/8), v 110 m/s, yaw rate pi/8, dt 0.1 s.
        let lesson =
            ctrv(&Pose2::new(102.0, 65.0, 5.0 * std::f64::consts::PI / 8.0), 110.0, std::f64::consts::PI / 8.0, 0.1);
        assert!((lesson.x_m - 97.59).abs() < 0.01 && (lesson.y_m - 75.08).abs() < 0.01);
    }

    #[test]
    fn odometry_from_wheel_turns() {
        let odo = Odometry::from_wheel_turns(2.5, 0.8 * std::f64::consts::PI);
        let end = odo.apply(&Pose2::new(1.0, 1.0, FRAC_PI_2));
        assert!((end.x_m - 1.0).abs() < 1e-12 && (end.y_m - (1.0 + 2.0 * std::f64::consts::PI)).abs() < 1e-12);
    }

    proptest! {
        /// A primitive sampled with carried sines and cosines lands where repeated `arc` calls
        /// do, bit for bit, and carries the new heading's own sine and cosine (wraps included).
        #[test]
        fn arc_sin_cos_is_arc_with_the_new_headings_sine_and_cosine(
            h in -3.2f64..3.2, d in -2.0f64..2.0, k in prop_oneof![Just(0.0), Just(1e-12), -0.5f64..0.5], pieces in 1usize..40,
        ) {
            let (mut carried, mut by_arc) = (Pose2::new(3.0, -1.0, h), Pose2::new(3.0, -1.0, h));
            let (mut sin, mut cos) = carried.heading_rad.sin_cos();
            for _ in 0..pieces {
                (carried, sin, cos) = arc_sin_cos(&carried, sin, cos, d, k);
                by_arc = arc(&by_arc, d, k);
                prop_assert_eq!(carried.x_m.to_bits(), by_arc.x_m.to_bits());
                prop_assert_eq!(carried.y_m.to_bits(), by_arc.y_m.to_bits());
                prop_assert_eq!(carried.heading_rad.to_bits(), by_arc.heading_rad.to_bits());
                let (s, c) = carried.heading_rad.sin_cos();
                prop_assert_eq!((sin.to_bits(), cos.to_bits()), (s.to_bits(), c.to_bits()));
            }
        }

        #[test]
        fn ctrv_is_continuous_at_zero_yaw_rate(v in -30.0f64..30.0, h in -3.0f64..3.0, dt in 0.0f64..1.0) {
            let start = Pose2::new(1.0, 2.0, h);
            let straight = ctrv(&start, v, 0.0, dt);
            let tiny = ctrv(&start, v, 2.0 * CTRV_MIN_YAW_RATE_RADPS, dt);
            prop_assert!((straight.x_m - tiny.x_m).abs() < 1e-3 && (straight.y_m - tiny.y_m).abs() < 1e-3);
        }

        #[test]
        fn odometry_between_then_apply_is_identity(
            x0 in -50.0f64..50.0, y0 in -50.0f64..50.0, h0 in -3.1f64..3.1,
            x1 in -50.0f64..50.0, y1 in -50.0f64..50.0, h1 in -3.1f64..3.1,
        ) {
            let before = Pose2::new(x0, y0, h0);
            let after = Pose2::new(x1, y1, h1);
            let reached = Odometry::between(&before, &after).apply(&before);
            prop_assert!((reached.x_m - x1).abs() < 1e-9 && (reached.y_m - y1).abs() < 1e-9);
            prop_assert!(crate::units::angle_diff(reached.heading_rad, h1).abs() < 1e-9);
        }

        #[test]
        fn bicycle_agrees_with_ctrv(v in 0.1f64..30.0, steer in -0.5f64..0.5, dt in 0.01f64..1.0) {
            let start = Pose2::new(0.0, 0.0, 0.3);
            let wheelbase = 2.7;
            let by_bicycle = bicycle_rear_axle(&start, v * dt, steer, wheelbase);
            let by_ctrv = ctrv(&start, v, v * steer.tan() / wheelbase, dt);
            prop_assert!((by_bicycle.x_m - by_ctrv.x_m).abs() < 1e-6 && (by_bicycle.y_m - by_ctrv.y_m).abs() < 1e-6);
        }
    }
}
