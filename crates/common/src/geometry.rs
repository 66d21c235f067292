//! Planar geometry: points ([`Vec2`]), poses ([`Pose2`]), rigid transforms ([`Transform2`]) and
//! oriented boxes ([`OrientedBox`]) with an exact overlap test.
//!
//! Transforms are named after the frames they connect and read like algebra:
//! `let p_in_map = map_from_vehicle * p_in_vehicle;`. The vehicle frame is x forward, y left.

use crate::units::wrap_angle;
use serde::{Deserialize, Serialize};
use std::ops::Mul;

/// A point or vector in the plane, in metres unless a name says otherwise.
pub type Vec2 = glam::DVec2;

/// A planar pose: position in metres and heading in radians (counter-clockwise from +x).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2 {
    /// x position, metres.
    pub x_m: f64,
    /// y position, metres.
    pub y_m: f64,
    /// Heading, radians, counter-clockwise from the x axis; kept in (-pi, pi] by the constructors.
    pub heading_rad: f64,
}

impl Pose2 {
    /// A pose with its heading wrapped to (-pi, pi].
    #[must_use]
    pub fn new(x_m: f64, y_m: f64, heading_rad: f64) -> Self {
        Self { x_m, y_m, heading_rad: wrap_angle(heading_rad) }
    }

    /// The position as a vector.
    #[must_use]
    pub fn position(&self) -> Vec2 {
        Vec2::new(self.x_m, self.y_m)
    }

    /// The unit vector along the heading.
    #[must_use]
    pub fn direction(&self) -> Vec2 {
        let (sin, cos) = self.heading_rad.sin_cos();
        Vec2::new(cos, sin)
    }

    /// True when all three components are finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite() && self.heading_rad.is_finite()
    }

    /// The transform from this pose's body frame into the frame the pose is expressed in
    /// (for a vehicle pose in the map: `map_from_vehicle`).
    #[must_use]
    pub fn to_transform(&self) -> Transform2 {
        Transform2::new(self.position(), self.heading_rad)
    }
}

/// A rigid transform in the plane (rotation then translation): `p_in_a = a_from_b * p_in_b`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Transform2 {
    /// Cosine of the rotation angle.
    cos: f64,
    /// Sine of the rotation angle.
    sin: f64,
    /// Translation, applied after the rotation.
    translation: Vec2,
}

impl Transform2 {
    /// The identity transform.
    pub const IDENTITY: Transform2 = Transform2 { cos: 1.0, sin: 0.0, translation: Vec2::ZERO };

    /// A transform that rotates by `angle_rad` and then translates by `translation`.
    #[must_use]
    pub fn new(translation: Vec2, angle_rad: f64) -> Self {
        let (sin, cos) = angle_rad.sin_cos();
        Self { cos, sin, translation }
    }

    /// The rotation angle in (-pi, pi].
    #[must_use]
    pub fn angle_rad(&self) -> f64 {
        self.sin.atan2(self.cos)
    }

    /// The translation part.
    #[must_use]
    pub fn translation(&self) -> Vec2 {
        self.translation
    }

    /// Rotates a vector without translating it (for directions and velocities).
    #[must_use]
    pub fn rotate(&self, v: Vec2) -> Vec2 {
        Vec2::new(self.cos * v.x - self.sin * v.y, self.sin * v.x + self.cos * v.y)
    }

    /// The inverse transform: `b_from_a = a_from_b.inverse()`.
    #[must_use]
    pub fn inverse(&self) -> Self {
        let cos = self.cos;
        let sin = -self.sin;
        let t = self.translation;
        let translation = -Vec2::new(cos * t.x - sin * t.y, sin * t.x + cos * t.y);
        Self { cos, sin, translation }
    }

    /// Applies the transform to a pose expressed in the source frame.
    #[must_use]
    pub fn transform_pose(&self, pose: &Pose2) -> Pose2 {
        let position = *self * pose.position();
        Pose2::new(position.x, position.y, pose.heading_rad + self.angle_rad())
    }
}

impl Mul<Vec2> for Transform2 {
    type Output = Vec2;
    #[expect(clippy::suspicious_arithmetic_impl, reason = "applying a rigid transform is rotate then translate")]
    fn mul(self, point: Vec2) -> Vec2 {
        self.rotate(point) + self.translation
    }
}

impl Mul<Transform2> for Transform2 {
    type Output = Transform2;
    /// Composition: `a_from_c = a_from_b * b_from_c`.
    fn mul(self, rhs: Transform2) -> Transform2 {
        let cos = self.cos * rhs.cos - self.sin * rhs.sin;
        let sin = self.sin * rhs.cos + self.cos * rhs.sin;
        // Renormalise so that long chains do not drift off the rotation group.
        let norm = cos.hypot(sin);
        let (cos, sin) = if norm > 0.0 { (cos / norm, sin / norm) } else { (1.0, 0.0) };
        Transform2 { cos, sin, translation: self * rhs.translation }
    }
}

/// An oriented rectangle: a vehicle footprint or an obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OrientedBox {
    /// Centre of the rectangle, metres.
    pub center: Vec2,
    /// Direction of the length axis, radians.
    pub heading_rad: f64,
    /// Half of the extent along the heading, metres.
    pub half_length_m: f64,
    /// Half of the extent across the heading, metres.
    pub half_width_m: f64,
}

impl OrientedBox {
    /// A box of full `length_m` by `width_m` centred at `center`.
    #[must_use]
    pub fn new(center: Vec2, heading_rad: f64, length_m: f64, width_m: f64) -> Self {
        Self { center, heading_rad, half_length_m: 0.5 * length_m, half_width_m: 0.5 * width_m }
    }

    /// The footprint of a vehicle whose reference point (e.g. the rear axle) is at `pose`, extending
    /// `front_m` ahead of it and `rear_m` behind it.
    #[must_use]
    pub fn from_reference_pose(pose: &Pose2, front_m: f64, rear_m: f64, width_m: f64) -> Self {
        let offset = 0.5 * (front_m - rear_m);
        let center = pose.position() + pose.direction() * offset;
        Self::new(center, pose.heading_rad, front_m + rear_m, width_m)
    }

    /// Unit vectors along the length and the width.
    #[must_use]
    pub fn axes(&self) -> (Vec2, Vec2) {
        let (sin, cos) = self.heading_rad.sin_cos();
        (Vec2::new(cos, sin), Vec2::new(-sin, cos))
    }

    /// The four corners, counter-clockwise starting front-left.
    #[must_use]
    pub fn corners(&self) -> [Vec2; 4] {
        let (along, across) = self.axes();
        let a = along * self.half_length_m;
        let b = across * self.half_width_m;
        let c = self.center;
        [c + a + b, c - a + b, c - a - b, c + a - b]
    }

    /// True when `point` lies inside or on the boundary.
    #[must_use]
    pub fn contains(&self, point: Vec2) -> bool {
        let (along, across) = self.axes();
        let rel = point - self.center;
        rel.dot(along).abs() <= self.half_length_m && rel.dot(across).abs() <= self.half_width_m
    }

    /// Exact overlap test by the separating-axis theorem (touching counts as overlap).
    #[must_use]
    pub fn overlaps(&self, other: &OrientedBox) -> bool {
        // Cheap rejection by bounding circles first.
        let between = other.center - self.center;
        let reach = self.half_length_m.hypot(self.half_width_m) + other.half_length_m.hypot(other.half_width_m);
        if between.length_squared() > reach * reach {
            return false;
        }
        let (a0, a1) = self.axes();
        let (b0, b1) = other.axes();
        for axis in [a0, a1, b0, b1] {
            let self_extent = self.half_length_m * a0.dot(axis).abs() + self.half_width_m * a1.dot(axis).abs();
            let other_extent = other.half_length_m * b0.dot(axis).abs() + other.half_width_m * b1.dot(axis).abs();
            if between.dot(axis).abs() > self_extent + other_extent {
                return false;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn map_from_vehicle_moves_points_forward() {
        let map_from_vehicle = Pose2::new(10.0, 5.0, FRAC_PI_2).to_transform();
        let ahead_in_vehicle = Vec2::new(2.0, 0.0);
        let ahead_in_map = map_from_vehicle * ahead_in_vehicle;
        assert!((ahead_in_map - Vec2::new(10.0, 7.0)).length() < 1e-12);
        let left_in_map = map_from_vehicle * Vec2::new(0.0, 1.0);
        assert!((left_in_map - Vec2::new(9.0, 5.0)).length() < 1e-12);
    }

    #[test]
    fn box_overlap_cases() {
        let a = OrientedBox::new(Vec2::ZERO, 0.0, 4.0, 2.0);
        assert!(a.overlaps(&OrientedBox::new(Vec2::new(3.9, 0.0), 0.0, 4.0, 2.0)));
        assert!(!a.overlaps(&OrientedBox::new(Vec2::new(4.1, 0.0), 0.0, 4.0, 2.0)));
        // Rotated 45 degrees, corner pointing at a: separated along the diagonal axis only.
        let diamond = OrientedBox::new(Vec2::new(3.3, 1.8), std::f64::consts::FRAC_PI_4, 1.0, 1.0);
        assert!(!a.overlaps(&diamond));
        assert!(a.contains(Vec2::new(1.9, -0.9)));
        assert!(!a.contains(Vec2::new(2.1, 0.0)));
        let from_rear = OrientedBox::from_reference_pose(&Pose2::new(0.0, 0.0, 0.0), 3.3, 1.0, 2.0);
        assert!((from_rear.center.x - 1.15).abs() < 1e-12);
    }

    fn transform() -> impl Strategy<Value = Transform2> {
        (-1e3f64..1e3, -1e3f64..1e3, -10.0f64..10.0).prop_map(|(x, y, a)| Transform2::new(Vec2::new(x, y), a))
    }

    proptest! {
        #[test]
        fn inverse_times_transform_is_identity(t in transform(), px in -1e3f64..1e3, py in -1e3f64..1e3) {
            let identity = t.inverse() * t;
            prop_assert!(identity.angle_rad().abs() < 1e-12);
            prop_assert!(identity.translation().length() < 1e-9);
            let p = Vec2::new(px, py);
            prop_assert!(((t.inverse() * (t * p)) - p).length() < 1e-9);
        }

        #[test]
        fn overlap_is_symmetric_and_consistent_with_corners(
            ax in -5.0f64..5.0, ay in -5.0f64..5.0, ah in -4.0f64..4.0,
            bx in -5.0f64..5.0, by in -5.0f64..5.0, bh in -4.0f64..4.0,
        ) {
            let a = OrientedBox::new(Vec2::new(ax, ay), ah, 4.0, 2.0);
            let b = OrientedBox::new(Vec2::new(bx, by), bh, 3.0, 1.5);
            prop_assert_eq!(a.overlaps(&b), b.overlaps(&a));
            // A corner inside the other box implies overlap.
            if b.corners().iter().any(|c| a.contains(*c)) || a.corners().iter().any(|c| b.contains(*c)) {
                prop_assert!(a.overlaps(&b));
            }
        }
    }
}
