//! The junction's geometry: twelve lane paths ([`LanePath`]: one per approach and manoeuvre,
//! sampled every 0.2 m with headings and speed limits) and the conflict table between them
//! ([`JunctionGeometry`]).

use super::{Approach, IntersectionSpec, JunctionTurn, PathKind};
use common::geometry::{Pose2, Vec2};
use common::maps::MapLine;

/// Path sample spacing, metres.
const PATH_STEP_M: f64 = 0.2;
/// Length of the pre-positioning drift before the stop line, metres.
const PREPARE_M: f64 = 25.0;
/// Deceleration the speed profiles plan with ahead of a turn, m/s^2.
const PROFILE_DECEL_MPS2: f64 = 1.5;

/// One lane path through the junction, sampled about every 0.2 m.
#[derive(Debug, Clone, PartialEq)]
pub struct LanePath {
    /// Which path.
    pub kind: PathKind,
    /// Points on the path (about 0.2 m apart), map frame.
    pub points: Vec<Vec2>,
    /// Arc length at each point (along the chords), metres.
    pub s_m: Vec<f64>,
    /// Heading at each point, radians.
    pub heading_rad: Vec<f64>,
    /// Speed limit at each point (the road's limit, the turn's lateral-acceleration limit and the
    /// deceleration ahead of the turn), m/s.
    pub speed_limit_mps: Vec<f64>,
    /// Arc length of the stop line (the junction's edge), metres.
    pub stop_line_s_m: f64,
    /// Arc length where the path leaves the junction, metres.
    pub box_exit_s_m: f64,
}

impl LanePath {
    /// Total length, metres.
    #[must_use]
    pub fn length_m(&self) -> f64 {
        self.s_m.last().copied().unwrap_or(0.0)
    }

    fn locate(&self, s_m: f64) -> (usize, f64) {
        let s = s_m.clamp(0.0, self.length_m());
        let index = self.s_m.partition_point(|v| *v <= s).saturating_sub(1).min(self.points.len().saturating_sub(2));
        let span = self.s_m[index + 1] - self.s_m[index];
        let fraction = if span > 0.0 { ((s - self.s_m[index]) / span).clamp(0.0, 1.0) } else { 0.0 };
        (index, fraction)
    }

    /// The pose at arc length `s_m` (clamped to the path): a cubic Hermite segment between the
    /// two samples around it, with their exact headings as tangents.
    #[must_use]
    pub fn pose_at(&self, s_m: f64) -> Pose2 {
        let (i, u) = self.locate(s_m);
        let span = self.s_m[i + 1] - self.s_m[i];
        let (p0, p1) = (self.points[i], self.points[i + 1]);
        let direction = |h: f64| Vec2::new(h.cos(), h.sin());
        let (t0, t1) = (direction(self.heading_rad[i]) * span, direction(self.heading_rad[i + 1]) * span);
        let (u2, u3) = (u * u, u * u * u);
        let p =
            p0 * (2.0 * u3 - 3.0 * u2 + 1.0) + t0 * (u3 - 2.0 * u2 + u) + p1 * (-2.0 * u3 + 3.0 * u2) + t1 * (u3 - u2);
        let d = p0 * (6.0 * u2 - 6.0 * u)
            + t0 * (3.0 * u2 - 4.0 * u + 1.0)
            + p1 * (-6.0 * u2 + 6.0 * u)
            + t1 * (3.0 * u2 - 2.0 * u);
        let heading = if d.length_squared() > 0.0 { d.y.atan2(d.x) } else { self.heading_rad[i] };
        Pose2::new(p.x, p.y, heading)
    }

    /// The speed limit at `s_m`, m/s.
    #[must_use]
    pub fn speed_limit_at(&self, s_m: f64) -> f64 {
        let (i, f) = self.locate(s_m);
        self.speed_limit_mps[i] + (self.speed_limit_mps[i + 1] - self.speed_limit_mps[i]) * f
    }

    /// The arc length of the point of the path between `from_m` and `to_m` closest to `point`,
    /// and the distance to it, metres.
    #[must_use]
    pub fn project(&self, point: Vec2, from_m: f64, to_m: f64) -> (f64, f64) {
        let (start, _) = self.locate(from_m);
        let (end, _) = self.locate(to_m);
        let mut best = (from_m, f64::INFINITY);
        for i in start..=(end + 1).min(self.points.len() - 1) {
            let distance = self.points[i].distance(point);
            if distance < best.1 {
                best = (self.s_m[i], distance);
            }
        }
        best
    }
}

/// The junction: its size and the twelve lane paths with their conflicts.
#[derive(Debug, Clone, PartialEq)]
pub struct JunctionGeometry {
    /// Half the side of the junction box (centre to stop line), metres.
    pub half_size_m: f64,
    /// Lane width, metres.
    pub lane_width_m: f64,
    /// The paths, indexed by [`PathKind::index`].
    pub paths: Vec<LanePath>,
    /// `conflicts[i][j]`: paths `i` and `j` come within 2.6 m of each other between their stop
    /// lines and 10 m past the junction (paths of one approach never conflict: they queue).
    pub conflicts: Vec<Vec<bool>>,
}

/// Heading fraction of a turn at arc fraction `u` (smoothstep).
fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// The unit turn (length 1, entry along +x from the origin) turning `angle_rad`: its points at
/// `steps + 1` equally spaced arc fractions.
fn unit_turn(angle_rad: f64, steps: usize) -> Vec<Vec2> {
    let mut points = Vec::with_capacity(steps + 1);
    let mut p = Vec2::ZERO;
    points.push(p);
    let du = 1.0 / steps as f64;
    for k in 0..steps {
        // Midpoint rule on the heading.
        let heading = angle_rad * smoothstep((k as f64 + 0.5) * du);
        p += Vec2::new(heading.cos(), heading.sin()) * du;
        points.push(p);
    }
    points
}

impl JunctionGeometry {
    /// The geometry of a scenario's junction.
    #[must_use]
    pub fn new(spec: &IntersectionSpec) -> Self {
        let lane_width_m = spec.lane_width_m.get();
        let half_size_m = lane_width_m + spec.corner_radius_m.get();
        let mut paths = Vec::with_capacity(12);
        for approach in Approach::ALL {
            for turn in JunctionTurn::ALL {
                paths.push(build_path(PathKind { approach, turn }, spec, half_size_m));
            }
        }
        let mut conflicts = vec![vec![false; paths.len()]; paths.len()];
        for i in 0..paths.len() {
            for j in (i + 1)..paths.len() {
                if paths[i].kind.approach == paths[j].kind.approach {
                    continue;
                }
                let zone = |p: &LanePath| {
                    p.points
                        .iter()
                        .zip(&p.s_m)
                        .filter(|(_, s)| **s >= p.stop_line_s_m && **s <= p.box_exit_s_m + 10.0)
                        .map(|(q, _)| *q)
                        .collect::<Vec<_>>()
                };
                let (a, b) = (zone(&paths[i]), zone(&paths[j]));
                let close = a.iter().any(|p| b.iter().any(|q| p.distance(*q) < 2.6));
                conflicts[i][j] = close;
                conflicts[j][i] = close;
            }
        }
        Self { half_size_m, lane_width_m, paths, conflicts }
    }

    /// The path of a kind.
    #[must_use]
    pub fn path(&self, kind: PathKind) -> &LanePath {
        &self.paths[kind.index()]
    }

    /// The junction as map lines for the recording and the report, for approaches
    /// `approach_length_m` long: the kerbs as one closed outline (the kerb of each approach, its
    /// corner arc and the kerb of the road it turns into, the four joined across the roads' far
    /// ends), split in two halves that are the first and the last line (drawn as boundaries),
    /// and between them the centre line of each road up to its stop line.
    #[must_use]
    pub fn outline(&self, approach_length_m: f64) -> Vec<MapLine> {
        const ARC_STEPS: usize = 16;
        let w = self.lane_width_m;
        let half = self.half_size_m;
        let radius_m = (half - w).max(0.0);
        let far = half + approach_length_m;
        // In the frame of the approach from the south (see `build_path`): its right kerb up to
        // the junction, the corner arc around (half, -half), the lower kerb of the eastern road.
        let mut kerb = vec![Vec2::new(w, -far), Vec2::new(w, -half)];
        for k in 1..ARC_STEPS {
            let angle = std::f64::consts::PI - std::f64::consts::FRAC_PI_2 * k as f64 / ARC_STEPS as f64;
            kerb.push(Vec2::new(half, -half) + Vec2::new(angle.cos(), angle.sin()) * radius_m);
        }
        kerb.push(Vec2::new(half, -w));
        kerb.push(Vec2::new(far, -w));
        let divider = [Vec2::new(0.0, -far), Vec2::new(0.0, -half)];
        // A quarter turn counter-clockwise maps one approach's corner onto the next one's.
        let turn = |p: Vec2, quarters: usize| (0..quarters).fold(p, |q, _| Vec2::new(-q.y, q.x));
        let corner = |quarters: usize| kerb.iter().map(|p| turn(*p, quarters)).collect::<Vec<_>>();
        let mut first = corner(0);
        first.extend(corner(1));
        let mut last = corner(2);
        last.extend(corner(3));
        if let Some(start) = first.first() {
            last.push(*start);
        }
        let mut lines = vec![MapLine { points: first, edge: true }];
        for quarters in 0..4 {
            lines.push(MapLine { points: divider.iter().map(|p| turn(*p, quarters)).collect(), edge: false });
        }
        lines.push(MapLine { points: last, edge: true });
        lines
    }
}

fn build_path(kind: PathKind, spec: &IntersectionSpec, half_size_m: f64) -> LanePath {
    let w = spec.lane_width_m.get();
    let length = spec.approach_length_m.get();
    let drift_m = 0.15
        * w
        * match kind.turn {
            JunctionTurn::Left => -1.0,
            JunctionTurn::Straight => 0.0,
            JunctionTurn::Right => 1.0,
        };
    let prepare_m = PREPARE_M.min(0.5 * length);
    let north = std::f64::consts::FRAC_PI_2;
    // In the frame of a vehicle coming from the south: x to the right, heading +y. Every point
    // lies exactly on the smooth curve, with its exact heading (the path is interpolated between
    // them by cubic Hermite segments, so positions are smooth to well below a millimetre).
    let mut local: Vec<(Vec2, f64)> = Vec::new();
    let entry_y = -half_size_m - length;
    let approach_steps = (length / PATH_STEP_M).ceil() as usize;
    for k in 0..approach_steps {
        let y = entry_y + length * k as f64 / approach_steps as f64;
        let u = (y - (-half_size_m - prepare_m)) / prepare_m;
        let slope = if (0.0..=1.0).contains(&u) { drift_m * 6.0 * u * (1.0 - u) / prepare_m } else { 0.0 };
        local.push((Vec2::new(0.5 * w + drift_m * smoothstep(u), y), 1f64.atan2(slope)));
    }
    let start = Vec2::new(0.5 * w + drift_m, -half_size_m);
    let exit_end = half_size_m + length;
    match kind.turn {
        JunctionTurn::Straight => {
            let steps = ((exit_end + half_size_m) / PATH_STEP_M).ceil() as usize;
            for k in 0..=steps {
                let y = -half_size_m + (exit_end + half_size_m) * k as f64 / steps as f64;
                local.push((Vec2::new(start.x, y), north));
            }
        }
        JunctionTurn::Left | JunctionTurn::Right => {
            const SUBSTEPS: usize = 64;
            let left = kind.turn == JunctionTurn::Left;
            // Distance from the curve's start to the corner of the entry and exit centre lines.
            let corner_m = if left { half_size_m + 0.5 * w } else { half_size_m - 0.5 * w };
            let angle = if left { std::f64::consts::FRAC_PI_2 } else { -std::f64::consts::FRAC_PI_2 };
            // Entry along +x: the corner lies at (corner distance, 0), which for a quarter turn
            // is the end's x; the unit curve's end fixes the scale.
            let unit_end = unit_turn(angle, 8192).last().copied().unwrap_or(Vec2::X);
            let curve_length_m = corner_m / unit_end.x.max(1e-9);
            let steps = (curve_length_m / PATH_STEP_M).ceil() as usize;
            let fine = unit_turn(angle, steps * SUBSTEPS);
            // Rotate the unit curve (entry +x) into the local frame (entry +y): +90 degrees.
            for k in 0..=steps {
                let q = fine[k * SUBSTEPS] * curve_length_m;
                let heading = north + angle * smoothstep(k as f64 / steps as f64);
                local.push((start + Vec2::new(-q.y, q.x), heading));
            }
            let (end, _) = *local.last().expect("the curve has points");
            let (direction, heading) = if left { (Vec2::new(-1.0, 0.0), std::f64::consts::PI) } else { (Vec2::X, 0.0) };
            let remaining_m = exit_end - end.x.abs();
            let exit_steps = (remaining_m / PATH_STEP_M).ceil().max(1.0) as usize;
            for k in 1..=exit_steps {
                local.push((end + direction * (remaining_m * k as f64 / exit_steps as f64), heading));
            }
        }
    }
    let rotation_rad = kind.approach.rotation_rad();
    let rotation = common::geometry::Transform2::new(Vec2::ZERO, rotation_rad);
    let points: Vec<Vec2> = local.iter().map(|(p, _)| rotation.rotate(*p)).collect();
    let headings: Vec<f64> = local.iter().map(|(_, h)| common::units::angle_diff(h + rotation_rad, 0.0)).collect();
    finish_path(kind, points, headings, spec, half_size_m)
}

fn finish_path(
    kind: PathKind,
    points: Vec<Vec2>,
    heading_rad: Vec<f64>,
    spec: &IntersectionSpec,
    half_size_m: f64,
) -> LanePath {
    let mut s_m = Vec::with_capacity(points.len());
    let mut total = 0.0;
    for (i, p) in points.iter().enumerate() {
        if i > 0 {
            total += points[i - 1].distance(*p);
        }
        s_m.push(total);
    }
    let n = points.len();
    let curvature: Vec<f64> = (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            if b > a && s_m[b] > s_m[a] {
                common::units::angle_diff(heading_rad[b], heading_rad[a]).abs() / (s_m[b] - s_m[a])
            } else {
                0.0
            }
        })
        .collect();
    let lateral = spec.max_lateral_accel_mps2.get();
    let limit = spec.speed_limit_mps.get();
    let mut speed_limit_mps: Vec<f64> =
        curvature.iter().map(|k| if *k > 1e-6 { limit.min((lateral / k).sqrt()) } else { limit }).collect();
    for i in (0..n.saturating_sub(1)).rev() {
        let reachable = (speed_limit_mps[i + 1].powi(2) + 2.0 * PROFILE_DECEL_MPS2 * (s_m[i + 1] - s_m[i])).sqrt();
        speed_limit_mps[i] = speed_limit_mps[i].min(reachable);
    }
    let inside = |p: Vec2| p.x.abs() <= half_size_m + 1e-9 && p.y.abs() <= half_size_m + 1e-9;
    let stop_line_s_m = points.iter().position(|p| inside(*p)).map_or(0.0, |i| s_m[i]);
    let box_exit_s_m = (0..n).rev().find(|i| inside(points[*i])).map_or(stop_line_s_m, |i| s_m[i]);
    LanePath { kind, points, s_m, heading_rad, speed_limit_mps, stop_line_s_m, box_exit_s_m }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> IntersectionSpec {
        ron::from_str("IntersectionSpec()").unwrap()
    }

    #[test]
    fn paths_join_the_lanes_and_conflicts_are_geometric() {
        let geometry = JunctionGeometry::new(&spec());
        let h = geometry.half_size_m;
        assert_eq!(geometry.paths.len(), 12);
        for path in &geometry.paths {
            assert!((path.stop_line_s_m - 60.0).abs() < 0.5, "{:?} {}", path.kind, path.stop_line_s_m);
            // Consecutive points 0.2 m apart, heading continuous.
            for w in path.points.windows(2) {
                assert!((w[0].distance(w[1]) - 0.2).abs() < 0.02, "{:?}", path.kind);
            }
            for w in path.heading_rad.windows(2) {
                assert!(common::units::angle_diff(w[1], w[0]).abs() < 0.1, "{:?}", path.kind);
            }
            let end = *path.points.last().unwrap();
            assert!((end.x.abs().max(end.y.abs()) - (h + 60.0)).abs() < 0.3, "{:?} ends at {end}", path.kind);
        }
        let south_left = geometry.path(PathKind { approach: Approach::South, turn: JunctionTurn::Left });
        let end = *south_left.points.last().unwrap();
        assert!(end.x < 0.0 && (end.y - 1.75).abs() < 0.05, "exits west on the north lane: {end}");
        let south_right = geometry.path(PathKind { approach: Approach::South, turn: JunctionTurn::Right });
        let end = *south_right.points.last().unwrap();
        assert!(end.x > 0.0 && (end.y + 1.75).abs() < 0.05, "exits east on the south lane: {end}");
        assert!(south_right.speed_limit_mps.iter().any(|v| *v < 6.0), "slows for the turn");
        let index = |approach, turn| PathKind { approach, turn }.index();
        let c = &geometry.conflicts;
        assert!(c[index(Approach::South, JunctionTurn::Left)][index(Approach::North, JunctionTurn::Straight)]);
        assert!(c[index(Approach::South, JunctionTurn::Straight)][index(Approach::West, JunctionTurn::Straight)]);
        assert!(c[index(Approach::South, JunctionTurn::Right)][index(Approach::West, JunctionTurn::Straight)], "merge");
        assert!(!c[index(Approach::South, JunctionTurn::Straight)][index(Approach::North, JunctionTurn::Straight)]);
        assert!(!c[index(Approach::South, JunctionTurn::Right)][index(Approach::North, JunctionTurn::Right)]);
        assert_eq!(PathKind { approach: Approach::South, turn: JunctionTurn::Left }.exit(), Approach::West);
        assert_eq!(PathKind { approach: Approach::East, turn: JunctionTurn::Right }.exit(), Approach::North);
    }

    #[test]
    fn the_outline_is_closed_and_its_kerbs_keep_off_the_lanes() {
        let spec = spec();
        let geometry = JunctionGeometry::new(&spec);
        let lines = geometry.outline(spec.approach_length_m.get());
        // The outline's two halves first and last, four centre lines between them.
        assert_eq!(lines.len(), 6);
        assert!(lines[0].edge && lines[5].edge && lines[1..5].iter().all(|line| !line.edge));
        let (first, last) = (&lines[0].points, &lines[5].points);
        assert!(first.last().unwrap().distance(last[0]) < 3.0 * geometry.lane_width_m, "the halves join");
        assert!(last.last().unwrap().distance(first[0]) < 1e-9, "the outline is closed");
        // Every path's centre stays inside the kerbs (its turns drift 0.15 lanes towards them),
        // apart from the roads' far ends, where the outline closes across the roads.
        let far_m = geometry.half_size_m + spec.approach_length_m.get();
        let kerb_points: Vec<Vec2> = first.iter().chain(last.iter()).copied().collect();
        for path in &geometry.paths {
            for point in path.points.iter().filter(|p| p.x.abs().max(p.y.abs()) < far_m - 1.0) {
                let nearest_m = kerb_points
                    .windows(2)
                    .map(|w| {
                        let (a, b) = (w[0], w[1]);
                        let t = ((*point - a).dot(b - a) / (b - a).dot(b - a).max(1e-12)).clamp(0.0, 1.0);
                        point.distance(a + (b - a) * t)
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!(nearest_m > 0.3 * geometry.lane_width_m, "{:?} at {point:?}: {nearest_m} m", path.kind);
            }
        }
    }
}
