//! A rear-axle plan (Hybrid A*'s poses with the body heading) read as direction segments: the
//! runs of points driven in one direction between cusps, the one the time reference is on
//! ([`segment_at`]), and the rear axle's errors against that segment alone ([`segment_error`]),
//! so the nearest-point search never jumps across a cusp.
//!
//! Read next: `rear_axle.rs`, the control law that uses them.

use common::geometry::Vec2;
use common::messages::TrajectoryPoint;
use common::time::Stamp;
use common::units::angle_diff;

/// Chords shorter than this (squared, m^2) are standstills: they belong to no direction.
const STANDING_CHORD_M2: f64 = 1e-18;

/// A run of chords (the path from point `i` to `i + 1` is chord `i`) driven in one direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Segment {
    /// The first chord.
    pub first: usize,
    /// One past the last chord.
    pub end: usize,
    /// +1 forward (along the body heading), -1 in reverse.
    pub direction: f64,
}

/// The direction chord `a -> b` is driven in: +1 when `b` lies ahead of `a` along their body
/// headings, -1 behind, 0 for a standstill (or a sideways or non-finite chord).
pub(super) fn chord_direction(a: &TrajectoryPoint, b: &TrajectoryPoint) -> f64 {
    let chord = Vec2::new(b.x_m - a.x_m, b.y_m - a.y_m);
    if !(chord.length_squared() > STANDING_CHORD_M2) {
        return 0.0;
    }
    let along = chord.dot(a.pose().direction() + b.pose().direction());
    if along > 0.0 {
        1.0
    } else if along < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The direction segment of the chord the time reference for `now` is on (the first chord
/// before the plan, the last after it). On a standstill (the pause at a cusp) it is the next
/// segment, so the wheels turn towards it while the vehicle waits; at the plan's final
/// standstill it is the last. `None` when the plan has fewer than two points or never moves.
///
/// `hint`, a segment of the same plan found before (the previous step's), is returned when the
/// moving chord lies on it, so that a step costs no walk over the whole segment: two sine-cosine
/// pairs per chord of a plan of thousands of points made this walk half of a maze run's time.
pub(super) fn segment_at(points: &[TrajectoryPoint], now: Stamp, hint: Option<Segment>) -> Option<Segment> {
    let chords = points.len().checked_sub(1).filter(|&n| n > 0)?;
    let direction_of = |chord: usize| chord_direction(&points[chord], &points[chord + 1]);
    let reference = points.partition_point(|p| p.stamp < now).saturating_sub(1).min(chords - 1);
    let moving = (reference..chords)
        .find(|&chord| direction_of(chord) != 0.0)
        .or_else(|| (0..reference).rev().find(|&chord| direction_of(chord) != 0.0))?;
    let direction = direction_of(moving);
    if let Some(hint) = hint
        && hint.direction == direction
        && (hint.first..hint.end).contains(&moving)
        && hint.end <= chords
        && (hint.first == 0 || direction_of(hint.first - 1) == -direction)
        && (hint.end == chords || direction_of(hint.end) == -direction)
    {
        return Some(hint);
    }
    let mut first = moving;
    while first > 0 && direction_of(first - 1) != -direction {
        first -= 1;
    }
    let mut end = moving + 1;
    while end < chords && direction_of(end) != -direction {
        end += 1;
    }
    Some(Segment { first, end, direction })
}

/// Where a point lies against one direction segment of a plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct SegmentError {
    /// Signed distance from the segment, metres (positive: left of the body heading's tangent).
    pub cross_track_m: f64,
    /// Body heading of the path at the nearest point, radians (interpolated between points).
    pub path_heading_rad: f64,
    /// The chord of the nearest point.
    pub chord: usize,
    /// Where on that chord, 0 to 1 (beyond on the segment's first and last chords).
    pub fraction: f64,
}

/// The signed curvature of chord `chord` of `points` (heading change per metre along the body
/// heading, the sign convention of the bicycle's `tan(steer) / wheelbase`); 0 for a standstill.
pub(super) fn chord_curvature_1pm(points: &[TrajectoryPoint], chord: usize, direction: f64) -> f64 {
    let (a, b) = (&points[chord], &points[chord + 1]);
    let length_m = Vec2::new(b.x_m - a.x_m, b.y_m - a.y_m).length();
    if !(length_m * length_m > STANDING_CHORD_M2) {
        return 0.0;
    }
    let curvature_1pm = angle_diff(b.heading_rad, a.heading_rad) / (direction * length_m);
    if curvature_1pm.is_finite() { curvature_1pm } else { 0.0 }
}

/// The nearest point of `segment` to `position` and the signed cross-track error there. The
/// segment's first and last moving chords extend beyond its ends (a vehicle that overshoots a
/// cusp sees the line it left along). `None` for non-finite input or a segment with no moving
/// chord.
pub(super) fn segment_error(points: &[TrajectoryPoint], segment: Segment, position: Vec2) -> Option<SegmentError> {
    if !position.is_finite() {
        return None;
    }
    let chord_of = |index: usize| {
        let (a, b) = (&points[index], &points[index + 1]);
        let start = Vec2::new(a.x_m, a.y_m);
        (start, Vec2::new(b.x_m, b.y_m) - start)
    };
    let moving = |index: &usize| chord_of(*index).1.length_squared() > STANDING_CHORD_M2;
    let first_moving = (segment.first..segment.end).find(moving)?;
    let last_moving = (segment.first..segment.end).rev().find(moving)?;
    let mut best: Option<(f64, usize, f64)> = None;
    for index in first_moving..=last_moving {
        let (start, chord) = chord_of(index);
        let length_squared = chord.length_squared();
        if !(length_squared > STANDING_CHORD_M2) {
            continue;
        }
        let mut fraction = (position - start).dot(chord) / length_squared;
        if index > first_moving {
            fraction = fraction.max(0.0);
        }
        if index < last_moving {
            fraction = fraction.min(1.0);
        }
        let distance_squared = (position - (start + fraction * chord)).length_squared();
        if best.is_none_or(|(best_distance, ..)| distance_squared < best_distance) {
            best = Some((distance_squared, index, fraction));
        }
    }
    let (_, chord, fraction) = best?;
    let (lower, upper) = (&points[chord], &points[chord + 1]);
    let weight = fraction.clamp(0.0, 1.0);
    let path_heading_rad = lower.heading_rad + angle_diff(upper.heading_rad, lower.heading_rad) * weight;
    let (start, chord_vector) = chord_of(chord);
    let tangent = segment.direction * chord_vector.normalize();
    let cross_track_m = tangent.perp_dot(position - start);
    Some(SegmentError { cross_track_m, path_heading_rad, chord, fraction })
}

/// The curvature `preview_m` ahead of the nearest point, in the direction of travel, within the
/// segment (its last moving chord's beyond it).
pub(super) fn preview_curvature_1pm(
    points: &[TrajectoryPoint],
    segment: Segment,
    error: &SegmentError,
    preview_m: f64,
) -> f64 {
    let length_of = |index: usize| {
        let (a, b) = (&points[index], &points[index + 1]);
        Vec2::new(b.x_m - a.x_m, b.y_m - a.y_m).length()
    };
    let mut remaining_m = preview_m - (1.0 - error.fraction.clamp(0.0, 1.0)) * length_of(error.chord);
    let mut chord = error.chord;
    for index in error.chord + 1..segment.end {
        if !(remaining_m > 0.0) {
            break;
        }
        let length_m = length_of(index);
        if length_m * length_m > STANDING_CHORD_M2 {
            chord = index;
            remaining_m -= length_m;
        }
    }
    chord_curvature_1pm(points, chord, segment.direction)
}
