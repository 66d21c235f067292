//! A plan read as a path (the polyline through its points, heading and curvature interpolated:
//! [`path_error`]); as a timed reference it is `Trajectory::point_at`.
//!
//! Read next: `controller.rs`.

use common::geometry::{Pose2, Vec2};
use common::messages::Trajectory;
use common::units::angle_diff;

/// Where a point lies against a plan's path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathError {
    /// Signed distance from the path, metres (positive: left of it).
    pub cross_track_m: f64,
    /// Path heading at the nearest point minus the given heading, radians.
    pub heading_error_rad: f64,
    /// Path curvature at the nearest point, 1/m.
    pub curvature_1pm: f64,
    /// Index of the segment of the nearest point (the path from point `index` to `index + 1`).
    pub segment: usize,
}

/// The nearest point of a plan's path to `position`, and the errors of a vehicle there heading
/// `heading_rad`. The first and last segments extend beyond the plan's ends; a plan whose points
/// all coincide is read as a line through them along the first point's heading. `None` for an
/// empty plan or non-finite input.
#[must_use]
pub fn path_error(plan: &Trajectory, position: Vec2, heading_rad: f64) -> Option<PathError> {
    if !(position.is_finite() && heading_rad.is_finite()) {
        return None;
    }
    let points = &plan.points;
    let last_segment = points.len().checked_sub(2);
    let mut best: Option<(f64, usize, f64, Vec2)> = None;
    for (index, pair) in points.windows(2).enumerate() {
        let start = Vec2::new(pair[0].x_m, pair[0].y_m);
        let chord = Vec2::new(pair[1].x_m, pair[1].y_m) - start;
        let length_squared = chord.length_squared();
        if !(length_squared > 1e-18) {
            continue;
        }
        let mut fraction = (position - start).dot(chord) / length_squared;
        if index > 0 {
            fraction = fraction.max(0.0);
        }
        if Some(index) != last_segment {
            fraction = fraction.min(1.0);
        }
        let foot = start + fraction * chord;
        let distance_squared = (position - foot).length_squared();
        if best.is_none_or(|(best_distance, ..)| distance_squared < best_distance) {
            best = Some((distance_squared, index, fraction, chord));
        }
    }
    let Some((_, segment, fraction, chord)) = best else {
        let point = points.first()?;
        let offset = position - Vec2::new(point.x_m, point.y_m);
        let along = Pose2::new(0.0, 0.0, point.heading_rad).direction();
        return Some(PathError {
            cross_track_m: along.perp_dot(offset),
            heading_error_rad: angle_diff(point.heading_rad, heading_rad),
            curvature_1pm: point.curvature_1pm,
            segment: 0,
        });
    };
    let (lower, upper) = (&points[segment], &points[segment + 1]);
    let weight = fraction.clamp(0.0, 1.0);
    let path_heading = lower.heading_rad + angle_diff(upper.heading_rad, lower.heading_rad) * weight;
    let start = Vec2::new(lower.x_m, lower.y_m);
    let cross_track_m = chord.normalize().perp_dot(position - start);
    Some(PathError {
        cross_track_m,
        heading_error_rad: angle_diff(path_heading, heading_rad),
        curvature_1pm: lower.curvature_1pm + (upper.curvature_1pm - lower.curvature_1pm) * weight,
        segment,
    })
}
