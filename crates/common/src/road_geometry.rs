//! Road geometry written by hand (in scenario RON files): a start pose and a chain of straight,
//! circular-arc and clothoid segments, open or closed, turned into a [`FrenetRoad`].
//!
//! Real roads join straights and arcs with clothoids (curvature linear in arc length) so that the
//! lateral acceleration of a car at constant speed ramps instead of stepping; without them a
//! straight-to-arc joint of radius 300 m gives 10 m/s^3 of lateral jerk at 20 m/s.
//!
//! The segments are sampled at exact arc length and fitted with the same spline as waypoint files,
//! which smooths the curvature steps at segment joins into continuous ramps.

use crate::frenet::{Closure, FrenetRoad, Lanes, RoadError, Waypoint};
use crate::geometry::Pose2;
use crate::motion::arc;
use serde::{Deserialize, Serialize};

/// One piece of road geometry.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Segment {
    /// A straight line.
    Straight {
        /// Length, metres.
        length_m: f64,
    },
    /// A circular arc; a positive turn is to the left.
    Arc {
        /// Radius, metres.
        radius_m: f64,
        /// Signed turning angle, degrees (scenario files are edited by people).
        turn_deg: f64,
    },
    /// A clothoid (Euler spiral): curvature changes linearly from start to end; positive
    /// curvature turns left.
    Clothoid {
        /// Length, metres.
        length_m: f64,
        /// Curvature at the start, 1/m.
        start_curvature_1pm: f64,
        /// Curvature at the end, 1/m.
        end_curvature_1pm: f64,
    },
}

impl Segment {
    fn length_m(&self) -> f64 {
        match *self {
            Segment::Straight { length_m } | Segment::Clothoid { length_m, .. } => length_m,
            Segment::Arc { radius_m, turn_deg } => radius_m * turn_deg.to_radians().abs(),
        }
    }

    /// The pose `along` metres into the segment that starts at `start`.
    fn advance(&self, start: &Pose2, along_m: f64) -> Pose2 {
        match *self {
            Segment::Straight { .. } => arc(start, along_m, 0.0),
            Segment::Arc { radius_m, turn_deg } => arc(start, along_m, turn_deg.signum() / radius_m),
            Segment::Clothoid { length_m, start_curvature_1pm, end_curvature_1pm } => {
                // Arcs of the mid-step curvature over steps of at most 0.1 m: the position error
                // is O(step^2 * dkappa/ds) per step, far below a millimetre over any segment.
                let steps = (along_m / 0.1).ceil().max(1.0) as usize;
                let step_m = along_m / steps as f64;
                let rate = (end_curvature_1pm - start_curvature_1pm) / length_m;
                (0..steps)
                    .fold(*start, |pose, i| arc(&pose, step_m, start_curvature_1pm + rate * (i as f64 + 0.5) * step_m))
            }
        }
    }
}

/// A road described by segments.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadGeometry {
    /// Where the reference line starts and its initial heading.
    pub start: Pose2,
    /// The segments, in driving order.
    pub segments: Vec<Segment>,
    /// True for a loop: the end must meet the start (within 0.5 m and 1 degree).
    pub closed: bool,
}

/// Why a [`RoadGeometry`] does not make a road.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// A segment has a non-positive or non-finite size.
    #[error("segment {index}: {what}")]
    BadSegment {
        /// 0-based segment index.
        index: usize,
        /// What is wrong.
        what: String,
    },
    /// The loop does not close.
    #[error("the road is marked closed but ends {gap_m:.3} m and {heading_gap_deg:.3} deg away from its start")]
    DoesNotClose {
        /// Distance between end and start, metres.
        gap_m: f64,
        /// Heading mismatch, degrees.
        heading_gap_deg: f64,
    },
    /// The spline fit failed.
    #[error(transparent)]
    Road(#[from] RoadError),
}

/// Spacing of the samples taken along the segments, metres.
const SAMPLE_SPACING_M: f64 = 2.0;

impl RoadGeometry {
    /// The total length of the segments, metres.
    #[must_use]
    pub fn length_m(&self) -> f64 {
        self.segments.iter().map(Segment::length_m).sum()
    }

    /// Samples the segments and fits a [`FrenetRoad`] with the given lanes.
    pub fn build(&self, lanes: Lanes) -> Result<FrenetRoad, GeometryError> {
        if !self.start.is_finite() {
            return Err(GeometryError::BadSegment { index: 0, what: "the start pose is not finite".into() });
        }
        for (index, segment) in self.segments.iter().enumerate() {
            let ok = match *segment {
                Segment::Straight { length_m } => length_m.is_finite() && length_m > 0.0,
                Segment::Arc { radius_m, turn_deg } => {
                    radius_m.is_finite() && radius_m > 0.0 && turn_deg.is_finite() && turn_deg != 0.0
                }
                Segment::Clothoid { length_m, start_curvature_1pm, end_curvature_1pm } => {
                    length_m.is_finite()
                        && length_m > 0.0
                        && start_curvature_1pm.is_finite()
                        && end_curvature_1pm.is_finite()
                }
            };
            if !ok {
                return Err(GeometryError::BadSegment {
                    index,
                    what: format!("{segment:?}: lengths and radii must be positive and finite, turns non-zero"),
                });
            }
        }
        let mut waypoints = vec![Waypoint { x_m: self.start.x_m, y_m: self.start.y_m, s_m: 0.0 }];
        let mut pose = self.start;
        let mut s_m = 0.0;
        for segment in &self.segments {
            let length = segment.length_m();
            let steps = (length / SAMPLE_SPACING_M).ceil().max(1.0) as usize;
            let start_pose = pose;
            for step in 1..=steps {
                let along = length * step as f64 / steps as f64;
                let sample = segment.advance(&start_pose, along);
                waypoints.push(Waypoint { x_m: sample.x_m, y_m: sample.y_m, s_m: s_m + along });
                pose = sample;
            }
            s_m += length;
        }
        let closure = if self.closed {
            let end = waypoints.pop().expect("at least the start waypoint exists");
            let gap_m = (end.x_m - self.start.x_m).hypot(end.y_m - self.start.y_m);
            let heading_gap_deg = crate::units::angle_diff(pose.heading_rad, self.start.heading_rad).to_degrees().abs();
            if gap_m > 0.5 || heading_gap_deg > 1.0 {
                return Err(GeometryError::DoesNotClose { gap_m, heading_gap_deg });
            }
            Closure::Closed { length_m: Some(s_m) }
        } else {
            Closure::Open
        };
        Ok(FrenetRoad::from_waypoints(&waypoints, closure, lanes)?)
    }

    /// A closed loop of two straights joined by two half circles (a stadium).
    #[must_use]
    pub fn stadium(straight_m: f64, radius_m: f64) -> Self {
        Self {
            start: Pose2::new(0.0, 0.0, 0.0),
            segments: vec![
                Segment::Straight { length_m: straight_m },
                Segment::Arc { radius_m, turn_deg: 180.0 },
                Segment::Straight { length_m: straight_m },
                Segment::Arc { radius_m, turn_deg: 180.0 },
            ],
            closed: true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec2;

    #[test]
    fn stadium_builds_and_round_trips() {
        let geometry = RoadGeometry::stadium(300.0, 80.0);
        let road = geometry.build(Lanes::default()).unwrap();
        let expected = 600.0 + 2.0 * std::f64::consts::PI * 80.0;
        assert!((road.length_m() - expected).abs() < 1e-9);
        assert!(road.is_closed());
        for i in 0..200 {
            let s = road.length_m() * i as f64 / 200.0;
            for d in [-6.0, 0.0, 2.0, 10.0] {
                let p = road.to_cartesian(s, d);
                let back = road.to_frenet(p, None).unwrap();
                assert!(road.s_delta(back.s_m, s).abs() < 1e-6 && (back.d_m - d).abs() < 1e-6, "{s} {d} {back:?}");
            }
        }
        // Mid-arc curvature is 1/R (arc turns left).
        let mid_arc = 300.0 + 0.5 * std::f64::consts::PI * 80.0;
        assert!((road.curvature_at(mid_arc) - 1.0 / 80.0).abs() < 1e-4);
        assert!((road.to_cartesian(150.0, 0.0) - Vec2::new(150.0, 0.0)).length() < 1e-6);
    }

    #[test]
    fn clothoids_turn_by_their_mean_curvature_and_smooth_the_joint() {
        let radius = 300.0;
        let clothoid = Segment::Clothoid { length_m: 80.0, start_curvature_1pm: 0.0, end_curvature_1pm: 1.0 / radius };
        let end = clothoid.advance(&Pose2::new(0.0, 0.0, 0.0), 80.0);
        assert!((end.heading_rad - 80.0 / (2.0 * radius)).abs() < 1e-9);
        // Euler spiral: y(L) = L^3 / (6 R L) to leading order.
        assert!((end.y_m - 80.0f64.powi(2) / (6.0 * radius)).abs() < 0.01, "{end:?}");
        let geometry = RoadGeometry {
            start: Pose2::new(0.0, 0.0, 0.0),
            segments: vec![
                Segment::Straight { length_m: 200.0 },
                clothoid,
                Segment::Arc { radius_m: radius, turn_deg: 30.0 },
            ],
            closed: false,
        };
        let road = geometry.build(Lanes::default()).unwrap();
        // Curvature ramps through the clothoid instead of stepping.
        let mid = road.curvature_at(240.0);
        assert!((mid - 0.5 / radius).abs() < 2e-4, "{mid}");
        assert!((road.curvature_at(300.0) - 1.0 / radius).abs() < 1e-4);
    }

    #[test]
    fn geometry_errors() {
        let open_end = RoadGeometry { closed: true, ..RoadGeometry::stadium(300.0, 80.0) };
        let mut broken = open_end.clone();
        broken.segments.pop();
        assert!(matches!(broken.build(Lanes::default()), Err(GeometryError::DoesNotClose { .. })));
        let mut negative = open_end;
        negative.segments[0] = Segment::Straight { length_m: -1.0 };
        let message = negative.build(Lanes::default()).unwrap_err().to_string();
        assert!(message.starts_with("segment 0:"), "{message}");
    }
}
