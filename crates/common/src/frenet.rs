//! The Frenet road: a smooth reference line (a cubic spline in the road coordinate `s`) with
//! conversions between Cartesian (x, y) and Frenet (s, d) coordinates, and the lane layout.
//!
//! `d` is measured to the right of the direction of travel, as in the Udacity highway map (whose
//! (dx, dy) columns are the right-pointing unit normal); lane `i`'s centre is at
//! `d = width * (i + 0.5)`, so lane 0 is the leftmost. On a closed road `s` wraps at
//! [`FrenetRoad::length_m`]; conversions are exact across the seam.
//!
//! The Frenet frame's normal is the direction perpendicular to the chord from `s - h` to `s + h`
//! (`h` = [`NORMAL_CHORD_HALF_M`]), not to the spline's own tangent. On straights and circular
//! arcs the two agree exactly; elsewhere the chord direction is as smooth as the spline (C2),
//! while the spline's unit tangent is only C1, so curves at a lateral offset stay drivable: with
//! the plain tangent a 20 m/s drive 6 m off the Udacity line shows 60 m/s^3 jerk spikes at knots.
//! Conversions in both directions use the same frame, so round trips are exact.
//!
//! Build a road with [`FrenetRoad::from_waypoints`] (or [`FrenetRoad::load_waypoints`] for the
//! `highway_map.csv` format) or from segment geometry in [`crate::road_geometry`].

use crate::error::{DataError, DataErrorKind, Separator, parse_columns, read_text};
use crate::geometry::Vec2;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One row of a waypoint file: a point of the reference line and its arc-length coordinate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Waypoint {
    /// x position, metres.
    pub x_m: f64,
    /// y position, metres.
    pub y_m: f64,
    /// Road coordinate, metres; strictly increasing along the file.
    pub s_m: f64,
}

/// Whether the reference line is a loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Closure {
    /// An open road from the first to the last waypoint (extended by straight lines beyond).
    Open,
    /// A loop: the last waypoint connects back to the first. `length_m` is the `s` at which the
    /// loop closes; `None` takes the last waypoint's `s` plus its straight distance to the first.
    Closed {
        /// The loop length, metres.
        length_m: Option<f64>,
    },
}

/// The lanes of one carriageway: `count` lanes of `width_m`, lane 0 the leftmost.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lanes {
    /// Number of lanes (at least 1).
    pub count: usize,
    /// Width of every lane, metres.
    pub width_m: f64,
}

impl Default for Lanes {
    fn default() -> Self {
        Self { count: 3, width_m: 4.0 }
    }
}

impl Lanes {
    /// The `d` of a lane's centre line.
    #[must_use]
    pub fn center_d(&self, lane: usize) -> f64 {
        self.width_m * (lane as f64 + 0.5)
    }

    /// The lane containing lateral offset `d`, or `None` off the carriageway (or for NaN).
    #[must_use]
    pub fn lane_of(&self, d_m: f64) -> Option<usize> {
        let index = (d_m / self.width_m).floor();
        (index >= 0.0 && index < self.count as f64).then_some(index as usize)
    }

    /// The lane containing lateral offset `d`, or the nearest one off the carriageway (lane 0
    /// for NaN).
    #[must_use]
    pub fn nearest_lane(&self, d_m: f64) -> usize {
        let index = (d_m / self.width_m).floor();
        if index.is_nan() { 0 } else { index.clamp(0.0, self.count.saturating_sub(1) as f64) as usize }
    }

    /// The lane to the left, if there is one.
    #[must_use]
    pub fn left_of(&self, lane: usize) -> Option<usize> {
        lane.checked_sub(1).filter(|l| *l < self.count)
    }

    /// The lane to the right, if there is one.
    #[must_use]
    pub fn right_of(&self, lane: usize) -> Option<usize> {
        let right = lane + 1;
        (right < self.count).then_some(right)
    }

    /// Width of the whole carriageway, metres.
    #[must_use]
    pub fn total_width_m(&self) -> f64 {
        self.width_m * self.count as f64
    }
}

/// Why a set of waypoints does not make a road. `index` is the 0-based waypoint.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RoadError {
    /// Too few waypoints for the closure (2 for an open road, 3 for a loop).
    #[error("a road needs at least {needed} waypoints, found {found}")]
    TooFewWaypoints {
        /// Minimum for this closure.
        needed: usize,
        /// Number given.
        found: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("waypoint {index}: a coordinate is not finite")]
    NotFinite {
        /// 0-based waypoint.
        index: usize,
    },
    /// `s` does not increase strictly (a duplicate or decreasing value).
    #[error("waypoint {index}: s = {s_m} m does not increase on the previous waypoint's {previous_s_m} m")]
    NonIncreasingS {
        /// 0-based waypoint.
        index: usize,
        /// Its s.
        s_m: f64,
        /// The previous waypoint's s.
        previous_s_m: f64,
    },
    /// Two consecutive waypoints are at the same position.
    #[error("waypoint {index}: same position as the previous waypoint")]
    DuplicatePoint {
        /// 0-based waypoint.
        index: usize,
    },
    /// `s` advances by less than the straight distance between two waypoints, or by more than
    /// twice it: `s` is not the distance along the road (a wrong column, a unit mix-up, or a
    /// typo such as `1e26`).
    #[error(
        "waypoint {index}: s advances {step_m} m over a straight distance of {chord_m} m; s must be the \
         distance along the road (1 to 2 times the straight distance)"
    )]
    NotArcLength {
        /// 0-based waypoint (the end of the step; the waypoint count for a loop's closing step).
        index: usize,
        /// The step in `s`.
        step_m: f64,
        /// The straight distance.
        chord_m: f64,
    },
    /// The loop length is not beyond the last waypoint's `s`.
    #[error("loop length {length_m} m must exceed the last waypoint's s = {last_s_m} m")]
    BadLoopLength {
        /// Requested loop length.
        length_m: f64,
        /// Last waypoint's s.
        last_s_m: f64,
    },
    /// The lane layout is unusable.
    #[error("lanes: need at least one lane of positive finite width, got {count} x {width_m} m")]
    BadLanes {
        /// Lane count given.
        count: usize,
        /// Lane width given.
        width_m: f64,
    },
}

/// A Frenet coordinate pair.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Frenet {
    /// Along the road, metres (in [0, length) on a loop).
    pub s_m: f64,
    /// To the right of the reference line, metres.
    pub d_m: f64,
}

/// The reference line's local frame at some `s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrenetFrame {
    /// The reference point, metres.
    pub point: Vec2,
    /// d(point)/ds, the reference line's derivative.
    pub point_rate: Vec2,
    /// Unit tangent of the frame (direction of travel; the smoothed chord direction).
    pub tangent: Vec2,
    /// Unit normal pointing to the right of travel (the direction of +d).
    pub normal_right: Vec2,
    /// d(normal_right)/ds.
    pub normal_rate: Vec2,
    /// Heading of the tangent, radians.
    pub heading_rad: f64,
    /// Signed curvature of the frame, 1/m (positive when the road turns left): the rate of turn
    /// of the tangent per metre of travel along the line.
    pub curvature_1pm: f64,
    /// d(point)/ds along the tangent: 1 when `s` is exact arc length; close to 1 for waypoint
    /// files. A point at offset `d` moves `speed_scale * (1 + curvature * d)` metres per metre of s.
    pub speed_scale: f64,
}

/// Half the chord whose direction defines the Frenet frame's tangent, metres.
pub const NORMAL_CHORD_HALF_M: f64 = 5.0;

/// One cubic piece of the spline for both coordinates: value = c0 + c1 t + c2 t^2 + c3 t^3.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Piece {
    x: [f64; 4],
    y: [f64; 4],
}

/// A smooth road reference line with lanes. See the module documentation.
#[derive(Clone)]
pub struct FrenetRoad {
    /// Knot positions; `knots.len() == pieces.len() + 1`, last knot = end (loop length if closed).
    knots_s: Vec<f64>,
    pieces: Vec<Piece>,
    closed: bool,
    lanes: Lanes,
    /// Dense samples for the global nearest-point search.
    sample_tree: ImmutableKdTree<f64, 2>,
    sample_s: Vec<f64>,
    max_piece_m: f64,
    /// Half the chord of the frame's tangent ([`NORMAL_CHORD_HALF_M`] unless set).
    chord_half_m: f64,
}

impl std::fmt::Debug for FrenetRoad {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrenetRoad")
            .field("length_m", &self.length_m())
            .field("closed", &self.closed)
            .field("knots", &self.knots_s.len())
            .field("lanes", &self.lanes)
            .finish_non_exhaustive()
    }
}

/// Spacing of the samples used to seed the global projection, metres.
const SAMPLE_SPACING_M: f64 = 1.0;
/// Most samples of the projection table (100 MB with its tree).
const MAX_SAMPLES: f64 = 4_194_304.0;
/// `s` may run ahead of the straight distance by this factor at most (a semicircle between two
/// waypoints is pi / 2).
const MAX_ARC_TO_CHORD: f64 = 2.0;

/// Checks that a step of `s` between two waypoints a straight distance `chord_m` apart is an arc
/// length: at least the chord (less a rounding of 0.1 % and 1 mm) and at most
/// [`MAX_ARC_TO_CHORD`] times it plus 1 m.
fn check_arc_length(index: usize, step_m: f64, chord_m: f64) -> Result<(), RoadError> {
    let short = step_m < chord_m * (1.0 - 1e-3) - 1e-3;
    let long = step_m > chord_m * MAX_ARC_TO_CHORD + 1.0;
    if short || long || !chord_m.is_finite() {
        return Err(RoadError::NotArcLength { index, step_m, chord_m });
    }
    Ok(())
}
/// Newton iterations stop when the step falls below this, metres of s. Convergence is quadratic,
/// so the remaining error after such a step is far below a micrometre.
const NEWTON_TOLERANCE_M: f64 = 1e-6;
const NEWTON_MAX_ITERATIONS: usize = 30;

impl FrenetRoad {
    /// Fits a C2 cubic spline through the waypoints, parameterised by their `s`.
    ///
    /// An open road uses natural end conditions and straight extensions beyond its ends; a closed
    /// road is periodic, so heading and curvature are continuous across the seam.
    pub fn from_waypoints(waypoints: &[Waypoint], closure: Closure, lanes: Lanes) -> Result<Self, RoadError> {
        if lanes.count == 0 || !(lanes.width_m.is_finite() && lanes.width_m > 0.0) {
            return Err(RoadError::BadLanes { count: lanes.count, width_m: lanes.width_m });
        }
        let needed = if matches!(closure, Closure::Closed { .. }) { 3 } else { 2 };
        if waypoints.len() < needed {
            return Err(RoadError::TooFewWaypoints { needed, found: waypoints.len() });
        }
        for (index, w) in waypoints.iter().enumerate() {
            if !(w.x_m.is_finite() && w.y_m.is_finite() && w.s_m.is_finite()) {
                return Err(RoadError::NotFinite { index });
            }
            if index > 0 {
                let previous = waypoints[index - 1];
                if !(w.s_m > previous.s_m) {
                    return Err(RoadError::NonIncreasingS { index, s_m: w.s_m, previous_s_m: previous.s_m });
                }
                if w.x_m == previous.x_m && w.y_m == previous.y_m {
                    return Err(RoadError::DuplicatePoint { index });
                }
                let chord_m = (w.x_m - previous.x_m).hypot(w.y_m - previous.y_m);
                check_arc_length(index, w.s_m - previous.s_m, chord_m)?;
            }
        }
        // Shift so s starts at zero on open roads; loops keep the file's s (it is the map's s).
        let offset = if matches!(closure, Closure::Open) { waypoints[0].s_m } else { 0.0 };
        let mut knots_s: Vec<f64> = waypoints.iter().map(|w| w.s_m - offset).collect();
        let mut xs: Vec<f64> = waypoints.iter().map(|w| w.x_m).collect();
        let mut ys: Vec<f64> = waypoints.iter().map(|w| w.y_m).collect();
        let pieces = match closure {
            Closure::Open => {
                let mx = natural_second_derivatives(&knots_s, &xs);
                let my = natural_second_derivatives(&knots_s, &ys);
                build_pieces(&knots_s, &xs, &ys, &mx, &my)
            }
            Closure::Closed { length_m } => {
                let first = waypoints[0];
                let last = waypoints[waypoints.len() - 1];
                if first.s_m < 0.0 {
                    return Err(RoadError::NonIncreasingS { index: 0, s_m: first.s_m, previous_s_m: 0.0 });
                }
                let closing_gap = (last.x_m - first.x_m).hypot(last.y_m - first.y_m);
                let length_m = length_m.unwrap_or(last.s_m + closing_gap);
                if !(length_m.is_finite() && length_m > last.s_m) || closing_gap == 0.0 {
                    return Err(RoadError::BadLoopLength { length_m, last_s_m: last.s_m });
                }
                check_arc_length(waypoints.len(), first.s_m + length_m - last.s_m, closing_gap)?;
                // The closing knot repeats the first point at s = first.s + length.
                knots_s.push(first.s_m + length_m);
                xs.push(first.x_m);
                ys.push(first.y_m);
                let mx = periodic_second_derivatives(&knots_s, &xs);
                let my = periodic_second_derivatives(&knots_s, &ys);
                build_pieces(&knots_s, &xs, &ys, &mx, &my)
            }
        };
        let closed = matches!(closure, Closure::Closed { .. });
        let max_piece_m = knots_s.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
        let mut road = Self {
            knots_s,
            pieces,
            closed,
            lanes,
            sample_tree: ImmutableKdTree::new_from_slice(&[]),
            sample_s: Vec::new(),
            max_piece_m,
            chord_half_m: NORMAL_CHORD_HALF_M,
        };
        road.build_samples();
        Ok(road)
    }

    /// The same road with the frame's tangent taken over a chord of `2 * half_m` (clamped to
    /// 0.1-50 m) instead of [`NORMAL_CHORD_HALF_M`]. A shorter chord follows tight curves (a
    /// junction's 5-10 m radii, where a 10 m chord turns the frame early and bends the offset
    /// lanes); the default's smoothing suits highway radii with unevenly spaced knots.
    #[must_use]
    pub fn with_chord_half_m(mut self, half_m: f64) -> Self {
        self.chord_half_m = if half_m.is_finite() { half_m.clamp(0.1, 50.0) } else { NORMAL_CHORD_HALF_M };
        self
    }

    /// Loads a waypoint file in the Udacity `highway_map.csv` format (`x y s dx dy`, whitespace
    /// separated; the normal columns are checked to be present and finite but not used, since the
    /// spline gives its own).
    pub fn load_waypoints(path: &Path, closure: Closure, lanes: Lanes) -> Result<Self, DataError> {
        let file = path.display().to_string();
        Self::parse_waypoints(&read_text(path)?, &file, closure, lanes)
    }

    /// Parses the `highway_map.csv` format from text; `file` names the source in errors.
    pub fn parse_waypoints(text: &str, file: &str, closure: Closure, lanes: Lanes) -> Result<Self, DataError> {
        let rows = parse_columns(text, file, Separator::Whitespace, ["x", "y", "s", "dx", "dy"])?;
        let waypoints: Vec<Waypoint> =
            rows.iter().map(|(_, [x_m, y_m, s_m, _, _])| Waypoint { x_m: *x_m, y_m: *y_m, s_m: *s_m }).collect();
        Self::from_waypoints(&waypoints, closure, lanes).map_err(|error| {
            let line = match &error {
                RoadError::NotFinite { index }
                | RoadError::NonIncreasingS { index, .. }
                | RoadError::DuplicatePoint { index }
                | RoadError::NotArcLength { index, .. } => rows.get(*index).map(|(line, _)| *line),
                _ => None,
            };
            DataError { file: file.to_owned(), line, kind: DataErrorKind::Invalid(error.to_string()) }
        })
    }

    fn build_samples(&mut self) {
        let start = self.knots_s[0];
        let end = self.end_s();
        // One sample per metre up to MAX_SAMPLES (a 4000 km road), sparser beyond.
        let count = ((end - start) / SAMPLE_SPACING_M).ceil().clamp(1.0, MAX_SAMPLES) as usize;
        let mut points = Vec::with_capacity(count + 1);
        let mut sample_s = Vec::with_capacity(count + 1);
        for i in 0..=count {
            let s = start + (end - start) * i as f64 / count as f64;
            let p = self.point_on_spline(s);
            points.push([p.x, p.y]);
            sample_s.push(s);
        }
        self.sample_tree = ImmutableKdTree::new_from_slice(&points);
        self.sample_s = sample_s;
    }

    /// The length of the road: the loop length when closed, the last knot's `s` when open.
    #[must_use]
    pub fn length_m(&self) -> f64 {
        self.end_s() - self.knots_s[0]
    }

    /// True when the road is a loop.
    #[must_use]
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// The lane layout.
    #[must_use]
    pub fn lanes(&self) -> Lanes {
        self.lanes
    }

    fn end_s(&self) -> f64 {
        self.knots_s[self.knots_s.len() - 1]
    }

    /// Wraps `s` into the road's range on a loop (the identity on an open road).
    #[must_use]
    pub fn wrap_s(&self, s_m: f64) -> f64 {
        if !self.closed || !s_m.is_finite() {
            return s_m;
        }
        let start = self.knots_s[0];
        let wrapped = start + (s_m - start).rem_euclid(self.length_m());
        if wrapped >= self.end_s() { start } else { wrapped }
    }

    /// The signed distance along the road from `from_s` to `to_s`: on a loop the shorter way
    /// round (in (-L/2, L/2]), on an open road the plain difference.
    #[must_use]
    pub fn s_delta(&self, from_s_m: f64, to_s_m: f64) -> f64 {
        s_delta_on(from_s_m, to_s_m, self.closed.then(|| self.length_m()))
    }

    fn piece_index(&self, s: f64) -> usize {
        // Index of the last knot <= s, clamped to a valid piece.
        let upper = self.knots_s.partition_point(|k| *k <= s);
        upper.saturating_sub(1).min(self.pieces.len() - 1)
    }

    /// Position, first and second derivative of the spline at `s` (no wrapping or extension).
    fn eval(&self, s: f64) -> (Vec2, Vec2, Vec2) {
        let index = self.piece_index(s);
        let t = s - self.knots_s[index];
        let piece = &self.pieces[index];
        let value = |c: &[f64; 4]| c[0] + t * (c[1] + t * (c[2] + t * c[3]));
        let first = |c: &[f64; 4]| c[1] + t * (2.0 * c[2] + t * 3.0 * c[3]);
        let second = |c: &[f64; 4]| 2.0 * c[2] + 6.0 * c[3] * t;
        (
            Vec2::new(value(&piece.x), value(&piece.y)),
            Vec2::new(first(&piece.x), first(&piece.y)),
            Vec2::new(second(&piece.x), second(&piece.y)),
        )
    }

    fn point_on_spline(&self, s: f64) -> Vec2 {
        self.eval(s).0
    }

    /// Position and derivatives at any `s`: wrapped on loops, straight extensions beyond the ends
    /// of open roads.
    fn eval_extended(&self, s_m: f64) -> (Vec2, Vec2, Vec2) {
        if self.closed {
            return self.eval(self.wrap_s(s_m));
        }
        let start = self.knots_s[0];
        let end = self.end_s();
        if s_m < start {
            let (p, d1, _) = self.eval(start);
            (p + d1 * (s_m - start), d1, Vec2::ZERO)
        } else if s_m > end {
            let (p, d1, _) = self.eval(end);
            (p + d1 * (s_m - end), d1, Vec2::ZERO)
        } else {
            self.eval(s_m)
        }
    }

    /// The smoothed tangent at `s` and its derivative: the unit chord direction from s - h to
    /// s + h. Returns (point, point_rate, tangent, tangent_rate).
    fn chord_frame(&self, s_m: f64) -> (Vec2, Vec2, Vec2, Vec2) {
        let (point, point_rate, _) = self.eval_extended(s_m);
        let (ahead, ahead_rate, _) = self.eval_extended(s_m + self.chord_half_m);
        let (behind, behind_rate, _) = self.eval_extended(s_m - self.chord_half_m);
        let chord = ahead - behind;
        let length = chord.length();
        if !(length > 1e-9) {
            let tangent = point_rate.normalize_or(Vec2::X);
            return (point, point_rate, tangent, Vec2::ZERO);
        }
        let tangent = chord / length;
        let chord_rate = ahead_rate - behind_rate;
        let tangent_rate = (chord_rate - tangent * tangent.dot(chord_rate)) / length;
        (point, point_rate, tangent, tangent_rate)
    }

    /// The local frame of the reference line at `s`.
    #[must_use]
    pub fn frame_at(&self, s_m: f64) -> FrenetFrame {
        let (point, point_rate, tangent, tangent_rate) = self.chord_frame(s_m);
        let speed_scale = point_rate.dot(tangent);
        let turn_rate = tangent.perp_dot(tangent_rate); // d(heading)/ds
        let curvature_1pm = if speed_scale.abs() > 1e-12 { turn_rate / speed_scale } else { 0.0 };
        FrenetFrame {
            point,
            point_rate,
            tangent,
            normal_right: Vec2::new(tangent.y, -tangent.x),
            normal_rate: Vec2::new(tangent_rate.y, -tangent_rate.x),
            heading_rad: tangent.y.atan2(tangent.x),
            curvature_1pm,
            speed_scale,
        }
    }

    /// Heading of the reference line at `s`, radians.
    #[must_use]
    pub fn heading_at(&self, s_m: f64) -> f64 {
        self.frame_at(s_m).heading_rad
    }

    /// Signed curvature of the reference line at `s`, 1/m.
    #[must_use]
    pub fn curvature_at(&self, s_m: f64) -> f64 {
        self.frame_at(s_m).curvature_1pm
    }

    /// Frenet to Cartesian: the point `d` to the right of the reference line at `s`.
    #[must_use]
    pub fn to_cartesian(&self, s_m: f64, d_m: f64) -> Vec2 {
        let (point, _, tangent, _) = self.chord_frame(s_m);
        point + Vec2::new(tangent.y, -tangent.x) * d_m
    }

    /// Cartesian to Frenet: projects `point` onto the reference line.
    ///
    /// `hint_s` (the previous `s` of the same object) makes the call a few Newton steps; without
    /// it, or when the hinted solution is implausible (farther from the line than the
    /// carriageway is wide plus 10 m), a global search over the road is done first. Returns
    /// `None` for a non-finite point.
    #[must_use]
    pub fn to_frenet(&self, point: Vec2, hint_s_m: Option<f64>) -> Option<Frenet> {
        if !point.is_finite() {
            return None;
        }
        // A hinted answer on the carriageway is trusted; farther out the hint may have led Newton
        // to another stretch of road, so the global answer is computed too and the nearer wins.
        let trusted_m = self.lanes.total_width_m() + 2.0;
        let hinted = hint_s_m.filter(|h| h.is_finite()).map(|hint| self.project_from(point, hint));
        if let Some(frenet) = hinted.filter(|f| f.d_m.abs() <= trusted_m) {
            return Some(frenet);
        }
        let nearest = self.sample_tree.nearest_one::<SquaredEuclidean>(&[point.x, point.y]);
        let seed = self.sample_s[nearest.item as usize];
        let global = self.project_from(point, seed);
        Some(match hinted {
            Some(frenet) if frenet.d_m.abs() < global.d_m.abs() => frenet,
            _ => global,
        })
    }

    /// Newton's method on g(s) = (p - r(s)) . t(s) = 0 (t the frame tangent) from `seed`.
    fn project_from(&self, point: Vec2, seed: f64) -> Frenet {
        let start = self.knots_s[0];
        let end = self.end_s();
        let mut s = if self.closed { self.wrap_s(seed) } else { seed };
        let max_step = self.max_piece_m.max(1.0);
        for _ in 0..NEWTON_MAX_ITERATIONS {
            let (r, r_rate, tangent, tangent_rate) = self.chord_frame(s);
            let offset = point - r;
            let residual = offset.dot(tangent);
            // -dg/ds: positive near the line on the inner side of any curve tighter than |d|.
            let slope = r_rate.dot(tangent) - offset.dot(tangent_rate);
            let step = if slope > 1e-6 { residual / slope } else { residual / r_rate.length_squared().max(1e-12) };
            let step = step.clamp(-max_step, max_step);
            let next = s + step;
            s = if self.closed { if next >= start && next < end { next } else { self.wrap_s(next) } } else { next };
            if step.abs() < NEWTON_TOLERANCE_M {
                break;
            }
        }
        let (r, _, tangent, _) = self.chord_frame(s);
        Frenet { s_m: s, d_m: (point - r).dot(Vec2::new(tangent.y, -tangent.x)) }
    }
}

/// Second derivatives of the natural cubic spline through (knots, values) (Thomas algorithm).
fn natural_second_derivatives(knots: &[f64], values: &[f64]) -> Vec<f64> {
    let n = knots.len();
    let mut m = vec![0.0; n];
    if n < 3 {
        return m;
    }
    let h: Vec<f64> = knots.windows(2).map(|w| w[1] - w[0]).collect();
    // Unknowns m[1..n-1]; m[0] = m[n-1] = 0.
    let size = n - 2;
    let mut diag = vec![0.0; size];
    let mut rhs = vec![0.0; size];
    let mut upper = vec![0.0; size];
    let mut lower = vec![0.0; size];
    for i in 0..size {
        let k = i + 1;
        lower[i] = h[k - 1];
        diag[i] = 2.0 * (h[k - 1] + h[k]);
        upper[i] = h[k];
        rhs[i] = 6.0 * ((values[k + 1] - values[k]) / h[k] - (values[k] - values[k - 1]) / h[k - 1]);
    }
    let solution = solve_tridiagonal(&lower, &diag, &upper, &rhs);
    m[1..n - 1].copy_from_slice(&solution);
    m
}

/// Second derivatives of the periodic cubic spline; `values` repeats the first value at the end.
fn periodic_second_derivatives(knots: &[f64], values: &[f64]) -> Vec<f64> {
    // n distinct points, knots has n + 1 entries with knots[n] the closing knot.
    let n = knots.len() - 1;
    let h: Vec<f64> = knots.windows(2).map(|w| w[1] - w[0]).collect();
    let mut lower = vec![0.0; n];
    let mut diag = vec![0.0; n];
    let mut upper = vec![0.0; n];
    let mut rhs = vec![0.0; n];
    for i in 0..n {
        let h_prev = h[(i + n - 1) % n];
        let h_next = h[i];
        let value_prev = values[(i + n - 1) % n];
        let value_next = values[i + 1];
        lower[i] = h_prev;
        diag[i] = 2.0 * (h_prev + h_next);
        upper[i] = h_next;
        rhs[i] = 6.0 * ((value_next - values[i]) / h_next - (values[i] - value_prev) / h_prev);
    }
    let mut m = solve_cyclic_tridiagonal(&lower, &diag, &upper, &rhs);
    m.push(m[0]);
    m
}

/// Solves a tridiagonal system (lower[0] and upper[last] are ignored). Diagonally dominant input.
fn solve_tridiagonal(lower: &[f64], diag: &[f64], upper: &[f64], rhs: &[f64]) -> Vec<f64> {
    let n = diag.len();
    let mut c = vec![0.0; n];
    let mut d = vec![0.0; n];
    c[0] = upper[0] / diag[0];
    d[0] = rhs[0] / diag[0];
    for i in 1..n {
        let denominator = diag[i] - lower[i] * c[i - 1];
        c[i] = upper[i] / denominator;
        d[i] = (rhs[i] - lower[i] * d[i - 1]) / denominator;
    }
    let mut x = vec![0.0; n];
    x[n - 1] = d[n - 1];
    for i in (0..n - 1).rev() {
        x[i] = d[i] - c[i] * x[i + 1];
    }
    x
}

/// Solves a cyclic tridiagonal system (corner entries lower[0] and upper[n-1]) by the
/// Sherman-Morrison correction of the plain tridiagonal solve.
fn solve_cyclic_tridiagonal(lower: &[f64], diag: &[f64], upper: &[f64], rhs: &[f64]) -> Vec<f64> {
    let n = diag.len();
    let alpha = upper[n - 1]; // A[n-1][0]
    let beta = lower[0]; // A[0][n-1]
    let gamma = -diag[0];
    let mut modified = diag.to_vec();
    modified[0] -= gamma;
    modified[n - 1] -= alpha * beta / gamma;
    let x = solve_tridiagonal(lower, &modified, upper, rhs);
    let mut u = vec![0.0; n];
    u[0] = gamma;
    u[n - 1] = alpha;
    let z = solve_tridiagonal(lower, &modified, upper, &u);
    let factor = (x[0] + beta * x[n - 1] / gamma) / (1.0 + z[0] + beta * z[n - 1] / gamma);
    x.iter().zip(&z).map(|(xi, zi)| xi - factor * zi).collect()
}

fn build_pieces(knots: &[f64], xs: &[f64], ys: &[f64], mx: &[f64], my: &[f64]) -> Vec<Piece> {
    let coefficients = |values: &[f64], m: &[f64], i: usize| {
        let h = knots[i + 1] - knots[i];
        [
            values[i],
            (values[i + 1] - values[i]) / h - h * (2.0 * m[i] + m[i + 1]) / 6.0,
            0.5 * m[i],
            (m[i + 1] - m[i]) / (6.0 * h),
        ]
    };
    (0..knots.len() - 1).map(|i| Piece { x: coefficients(xs, mx, i), y: coefficients(ys, my, i) }).collect()
}

/// The signed distance along a road from `from_s_m` to `to_s_m`: on a loop of `loop_length_m`
/// the shorter way round (in (-L/2, L/2]), on an open road (`None`) the plain difference. What
/// [`FrenetRoad::s_delta`] computes, for code that knows only the loop's length.
#[must_use]
pub fn s_delta_on(from_s_m: f64, to_s_m: f64, loop_length_m: Option<f64>) -> f64 {
    let delta = to_s_m - from_s_m;
    match loop_length_m {
        Some(length) => {
            let wrapped = delta.rem_euclid(length);
            if wrapped > 0.5 * length { wrapped - length } else { wrapped }
        }
        None => delta,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(radius_m: f64, count: usize) -> Vec<Waypoint> {
        (0..count)
            .map(|i| {
                let angle = std::f64::consts::TAU * i as f64 / count as f64;
                // Counter-clockwise, so the road turns left and right is outward.
                Waypoint { x_m: radius_m * angle.cos(), y_m: radius_m * angle.sin(), s_m: radius_m * angle }
            })
            .collect()
    }

    #[test]
    fn circle_road_geometry() {
        let radius = 100.0;
        let road =
            FrenetRoad::from_waypoints(&circle(radius, 64), Closure::Closed { length_m: None }, Lanes::default())
                .unwrap();
        let true_length = std::f64::consts::TAU * radius;
        // Chord closure: 64 chords are a bit shorter than the circle.
        assert!((road.length_m() - true_length).abs() / true_length < 1e-3);
        let frame = road.frame_at(10.0);
        assert!((frame.curvature_1pm - 1.0 / radius).abs() < 1e-4, "{}", frame.curvature_1pm);
        let outside = road.to_cartesian(10.0, 6.0);
        assert!((outside.length() - (radius + 6.0)).abs() < 1e-3);
        let back = road.to_frenet(outside, None).unwrap();
        assert!((back.s_m - 10.0).abs() < 1e-9 && (back.d_m - 6.0).abs() < 1e-9);
        // Across the seam.
        let near_seam = road.to_cartesian(road.length_m() - 0.5, 2.0);
        let back = road.to_frenet(near_seam, Some(0.2)).unwrap();
        assert!((back.s_m - (road.length_m() - 0.5)).abs() < 1e-9, "{back:?}");
        assert!((road.s_delta(road.length_m() - 1.0, 2.0) - 3.0).abs() < 1e-9);
        assert!((road.wrap_s(-1.0) - (road.length_m() - 1.0)).abs() < 1e-9);
    }

    #[test]
    fn open_road_extends_straight() {
        let waypoints: Vec<Waypoint> =
            (0..5).map(|i| Waypoint { x_m: 10.0 * i as f64, y_m: 0.0, s_m: 10.0 * i as f64 }).collect();
        let lanes = Lanes { count: 2, width_m: 3.5 };
        let road = FrenetRoad::from_waypoints(&waypoints, Closure::Open, lanes).unwrap();
        assert_eq!(road.length_m(), 40.0);
        // Right of travel (+x) is -y.
        assert!((road.to_cartesian(5.0, 2.0) - Vec2::new(5.0, -2.0)).length() < 1e-12);
        let beyond = road.to_frenet(Vec2::new(47.0, 1.0), None).unwrap();
        assert!((beyond.s_m - 47.0).abs() < 1e-9 && (beyond.d_m + 1.0).abs() < 1e-9);
        let before = road.to_frenet(Vec2::new(-3.0, -1.0), Some(0.0)).unwrap();
        assert!((before.s_m + 3.0).abs() < 1e-9 && (before.d_m - 1.0).abs() < 1e-9);
        assert_eq!(lanes.lane_of(3.6), Some(1));
        assert_eq!(lanes.lane_of(7.1), None);
        assert_eq!(lanes.lane_of(-0.1), None);
        assert_eq!(lanes.nearest_lane(-0.1), 0);
        assert_eq!(lanes.nearest_lane(3.6), 1);
        assert_eq!(lanes.nearest_lane(f64::NAN), 0);
        assert_eq!(lanes.nearest_lane(1e9), lanes.count - 1);
        assert_eq!(Lanes { count: 0, width_m: 4.0 }.nearest_lane(5.0), 0, "no lanes: lane 0, no panic");
        assert_eq!(s_delta_on(990.0, 10.0, Some(1000.0)), 20.0);
        assert_eq!(s_delta_on(10.0, 990.0, Some(1000.0)), -20.0);
        assert_eq!(s_delta_on(10.0, 990.0, None), 980.0);
        assert_eq!(lanes.left_of(0), None);
        assert_eq!(lanes.right_of(0), Some(1));
        assert_eq!(lanes.right_of(1), None);
        assert!(road.to_frenet(Vec2::new(f64::NAN, 0.0), None).is_none());
    }

    #[test]
    fn bad_waypoints_are_errors() {
        let w = |x_m: f64, s_m: f64| Waypoint { x_m, y_m: 0.0, s_m };
        let lanes = Lanes::default();
        let check = |points: &[Waypoint], expected: &str| {
            let error = FrenetRoad::from_waypoints(points, Closure::Open, lanes).unwrap_err();
            assert_eq!(error.to_string(), expected);
        };
        check(&[w(0.0, 0.0)], "a road needs at least 2 waypoints, found 1");
        check(&[w(0.0, 0.0), w(1.0, 0.0)], "waypoint 1: s = 0 m does not increase on the previous waypoint's 0 m");
        check(&[w(0.0, 0.0), w(0.0, 1.0)], "waypoint 1: same position as the previous waypoint");
        check(&[w(0.0, 0.0), w(f64::NAN, 1.0)], "waypoint 1: a coordinate is not finite");
        let error =
            FrenetRoad::parse_waypoints("0 0 0 0 -1\n10 0 10 0 -1\n20 0 10 0 -1\n", "map.csv", Closure::Open, lanes)
                .unwrap_err();
        assert_eq!(
            error.to_string(),
            "map.csv:3: waypoint 2: s = 10 m does not increase on the previous waypoint's 10 m"
        );
        let error = FrenetRoad::parse_waypoints("0 0 0 0\n", "map.csv", Closure::Open, lanes).unwrap_err();
        assert_eq!(error.to_string(), "map.csv:1: missing column 5 (dy)");
        let bad_lanes =
            FrenetRoad::from_waypoints(&[w(0.0, 0.0), w(1.0, 1.0)], Closure::Open, Lanes { count: 0, width_m: 4.0 });
        assert!(bad_lanes.is_err());
    }
}
