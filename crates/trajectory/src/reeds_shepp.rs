//! Reeds-Shepp curves: the shortest paths between two poses for a car that drives forward and
//! backward with a minimum turning radius (Reeds and Shepp, "Optimal paths for a car that goes
//! both forwards and backwards", Pacific J. Math. 145(2), 1990).
//!
//! The solver evaluates the paper's formula families (CSC, CCC, CCCC, CCSC, CCSCC) under the
//! time-flip, reflection and backwards symmetries and keeps every candidate whose end pose it
//! verifies by integration, so a candidate is never wrong, only possibly missing. The shared
//! [`CurvePath`] and [`Segment`] types are also used by [`crate::dubins`].

use common::Pose2;
use common::motion::arc;
use common::units::wrap_angle;
use std::f64::consts::{FRAC_PI_2, PI};

/// The kind of one segment of a curve path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum SegmentKind {
    /// Turning left at the minimum radius.
    Left,
    /// Straight.
    Straight,
    /// Turning right at the minimum radius.
    Right,
}

/// One segment: a kind and a signed length (negative when driven in reverse), metres.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Segment {
    /// Left, straight or right.
    pub kind: SegmentKind,
    /// Signed length along the path, metres (negative: reverse).
    pub length_m: f64,
}

/// A path of circular arcs at the minimum turning radius and straight lines.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CurvePath {
    /// The segments in driving order.
    pub segments: Vec<Segment>,
    /// Minimum turning radius the path was computed for, metres.
    pub radius_m: f64,
}

impl CurvePath {
    /// Total driven length (absolute), metres.
    #[must_use]
    pub fn length_m(&self) -> f64 {
        self.segments.iter().map(|s| s.length_m.abs()).sum()
    }

    /// Signed curvature of a segment kind, 1/m.
    #[must_use]
    pub fn curvature_1pm(&self, kind: SegmentKind) -> f64 {
        match kind {
            SegmentKind::Left => 1.0 / self.radius_m,
            SegmentKind::Straight => 0.0,
            SegmentKind::Right => -1.0 / self.radius_m,
        }
    }

    /// The end pose when driven from `start`.
    #[must_use]
    pub fn end_pose(&self, start: &Pose2) -> Pose2 {
        self.segments.iter().fold(*start, |pose, s| arc(&pose, s.length_m, self.curvature_1pm(s.kind)))
    }

    /// Poses along the path from `start` (excluded) every at most `step_m`; each segment is cut
    /// into equal pieces so that consecutive poses always lie on one segment. Calls
    /// `visit(pose, signed_piece_length_m, curvature_1pm)` for each; stops early when `visit`
    /// returns false, and then returns false.
    pub fn sample(&self, start: &Pose2, step_m: f64, mut visit: impl FnMut(&Pose2, f64, f64) -> bool) -> bool {
        let mut pose = *start;
        for segment in &self.segments {
            if segment.length_m == 0.0 {
                continue;
            }
            let pieces = (segment.length_m.abs() / step_m).ceil().max(1.0);
            let piece_m = segment.length_m / pieces;
            let curvature = self.curvature_1pm(segment.kind);
            for _ in 0..pieces as usize {
                pose = arc(&pose, piece_m, curvature);
                if !visit(&pose, piece_m, curvature) {
                    return false;
                }
            }
        }
        true
    }

    /// Number of changes of driving direction along the path.
    #[must_use]
    pub fn direction_switches(&self) -> usize {
        let signs: Vec<bool> = self.segments.iter().filter(|s| s.length_m != 0.0).map(|s| s.length_m > 0.0).collect();
        signs.windows(2).filter(|w| w[0] != w[1]).count()
    }
}

/// The goal expressed in the start's frame and scaled by the radius: (x, y, heading).
pub(crate) fn normalized_goal(start: &Pose2, goal: &Pose2, radius_m: f64) -> (f64, f64, f64) {
    let relative = start.to_transform().inverse() * goal.position();
    (relative.x / radius_m, relative.y / radius_m, wrap_angle(goal.heading_rad - start.heading_rad))
}

/// Verifies a normalized candidate (unit radius) and converts it to metres.
pub(crate) fn accept(
    segments: &[(SegmentKind, f64)],
    target: (f64, f64, f64),
    radius_m: f64,
    out: &mut Vec<CurvePath>,
) {
    if segments.iter().any(|(_, l)| !l.is_finite()) {
        return;
    }
    let unit = CurvePath {
        segments: segments.iter().map(|&(kind, length)| Segment { kind, length_m: length }).collect(),
        radius_m: 1.0,
    };
    let end = unit.end_pose(&Pose2::default());
    let (x, y, phi) = target;
    if (end.x_m - x).abs() > 1e-6 || (end.y_m - y).abs() > 1e-6 || wrap_angle(end.heading_rad - phi).abs() > 1e-6 {
        return;
    }
    out.push(CurvePath {
        segments: unit
            .segments
            .iter()
            .filter(|s| s.length_m.abs() > 1e-10)
            .map(|s| Segment { kind: s.kind, length_m: s.length_m * radius_m })
            .collect(),
        radius_m,
    });
}

const ZERO: f64 = 1e-10;

fn polar(x: f64, y: f64) -> (f64, f64) {
    (x.hypot(y), y.atan2(x))
}

fn tau_omega(u: f64, v: f64, xi: f64, eta: f64, phi: f64) -> (f64, f64) {
    let delta = wrap_angle(u - v);
    let a = u.sin() - delta.sin();
    let b = u.cos() - delta.cos() - 1.0;
    let t1 = (eta * a - xi * b).atan2(xi * a + eta * b);
    let t2 = 2.0 * (delta.cos() - v.cos() - u.cos()) + 3.0;
    let tau = if t2 < 0.0 { wrap_angle(t1 + PI) } else { wrap_angle(t1) };
    let omega = wrap_angle(tau - u + v - phi);
    (tau, omega)
}

/// Formula 8.1: L+ S+ L+.
fn lp_sp_lp(x: f64, y: f64, phi: f64) -> Option<[f64; 3]> {
    let (u, t) = polar(x - phi.sin(), y - 1.0 + phi.cos());
    if t < -ZERO {
        return None;
    }
    let v = wrap_angle(phi - t);
    (v >= -ZERO).then_some([t, u, v])
}

/// Formula 8.2: L+ S+ R+.
fn lp_sp_rp(x: f64, y: f64, phi: f64) -> Option<[f64; 3]> {
    let (u1, t1) = polar(x + phi.sin(), y - 1.0 - phi.cos());
    let u1 = u1 * u1;
    if u1 < 4.0 {
        return None;
    }
    let u = (u1 - 4.0).sqrt();
    let theta = 2.0f64.atan2(u);
    let t = wrap_angle(t1 + theta);
    let v = wrap_angle(t - phi);
    (t >= -ZERO && v >= -ZERO).then_some([t, u, v])
}

/// Formula 8.3: L+ R- L.
fn lp_rm_l(x: f64, y: f64, phi: f64) -> Option<[f64; 3]> {
    let (u1, theta) = polar(x - phi.sin(), y - 1.0 + phi.cos());
    if u1 > 4.0 {
        return None;
    }
    let u = -2.0 * (0.25 * u1).asin();
    let t = wrap_angle(theta + 0.5 * u + PI);
    let v = wrap_angle(phi - t + u);
    (t >= -ZERO && u <= ZERO).then_some([t, u, v])
}

/// Formula 8.7: L+ R+ L- R-.
fn lp_rup_lum_rm(x: f64, y: f64, phi: f64) -> Option<[f64; 4]> {
    let xi = x + phi.sin();
    let eta = y - 1.0 - phi.cos();
    let rho = 0.25 * (2.0 + xi.hypot(eta));
    if rho > 1.0 {
        return None;
    }
    let u = rho.acos();
    let (t, v) = tau_omega(u, -u, xi, eta, phi);
    (t >= -ZERO && v <= ZERO).then_some([t, u, -u, v])
}

/// Formula 8.8: L+ R- L- R+.
fn lp_rum_lum_rp(x: f64, y: f64, phi: f64) -> Option<[f64; 4]> {
    let xi = x + phi.sin();
    let eta = y - 1.0 - phi.cos();
    let rho = (20.0 - xi * xi - eta * eta) / 16.0;
    if !(0.0..=1.0).contains(&rho) {
        return None;
    }
    let u = -rho.acos();
    if u < -FRAC_PI_2 {
        return None;
    }
    let (t, v) = tau_omega(u, u, xi, eta, phi);
    (t >= -ZERO && v >= -ZERO).then_some([t, u, u, v])
}

/// Formula 8.9: L+ R-(pi/2) S- L-.
fn lp_rm_sm_lm(x: f64, y: f64, phi: f64) -> Option<[f64; 4]> {
    let (rho, theta) = polar(x - phi.sin(), y - 1.0 + phi.cos());
    if rho < 2.0 {
        return None;
    }
    let r = (rho * rho - 4.0).sqrt();
    let u = 2.0 - r;
    let t = wrap_angle(theta + r.atan2(-2.0));
    let v = wrap_angle(phi - FRAC_PI_2 - t);
    (t >= -ZERO && u <= ZERO && v <= ZERO).then_some([t, -FRAC_PI_2, u, v])
}

/// Formula 8.10: L+ R-(pi/2) S- R-.
fn lp_rm_sm_rm(x: f64, y: f64, phi: f64) -> Option<[f64; 4]> {
    let xi = x + phi.sin();
    let eta = y - 1.0 - phi.cos();
    let (rho, theta) = polar(-eta, xi);
    if rho < 2.0 {
        return None;
    }
    let t = theta;
    let u = 2.0 - rho;
    let v = wrap_angle(t + FRAC_PI_2 - phi);
    (t >= -ZERO && u <= ZERO && v <= ZERO).then_some([t, -FRAC_PI_2, u, v])
}

/// Formula 8.11: L+ R-(pi/2) S- L-(pi/2) R+.
fn lp_rm_s_lm_rp(x: f64, y: f64, phi: f64) -> Option<[f64; 5]> {
    let xi = x + phi.sin();
    let eta = y - 1.0 - phi.cos();
    let (rho, _) = polar(xi, eta);
    if rho < 2.0 {
        return None;
    }
    let u = 4.0 - (rho * rho - 4.0).sqrt();
    if u > ZERO {
        return None;
    }
    let t = wrap_angle(((4.0 - u) * xi - 2.0 * eta).atan2(-2.0 * xi + (u - 4.0) * eta));
    let v = wrap_angle(t - phi);
    (t >= -ZERO && v >= -ZERO).then_some([t, -FRAC_PI_2, u, -FRAC_PI_2, v])
}

use SegmentKind::{Left as L, Right as R, Straight as S};

fn reflect_kind(kind: SegmentKind) -> SegmentKind {
    match kind {
        L => R,
        R => L,
        S => S,
    }
}

/// An unverified candidate at unit radius: up to five segments.
type UnitWord = ([(SegmentKind, f64); 5], usize);

/// Tries one formula family under the four symmetries (identity, time flip, reflection, both).
fn with_symmetries<const N: usize>(
    (x, y, phi): (f64, f64, f64),
    word: [SegmentKind; N],
    formula: fn(f64, f64, f64) -> Option<[f64; N]>,
    reversed: bool,
    sink: &mut impl FnMut(&UnitWord),
) {
    for (flip, reflect) in [(false, false), (true, false), (false, true), (true, true)] {
        let xs = if flip { -x } else { x };
        let ys = if reflect { -y } else { y };
        let phis = if flip != reflect { -phi } else { phi };
        let Some(lengths) = formula(xs, ys, phis) else { continue };
        let mut segments = [(S, 0.0); 5];
        for (i, (&kind, length)) in word.iter().zip(lengths).enumerate() {
            segments[i] = (if reflect { reflect_kind(kind) } else { kind }, if flip { -length } else { length });
        }
        if reversed {
            segments[..N].reverse();
        }
        sink(&(segments, N));
    }
}

/// Calls `sink` with every unverified unit-radius candidate for a normalized target.
fn for_each_word(target: (f64, f64, f64), sink: &mut impl FnMut(&UnitWord)) {
    let (x, y, phi) = target;
    // The backwards symmetry: the same word driven in reverse order.
    let (sin, cos) = phi.sin_cos();
    let (xb, yb) = (x * cos + y * sin, x * sin - y * cos);
    with_symmetries((x, y, phi), [L, S, L], lp_sp_lp, false, sink);
    with_symmetries((x, y, phi), [L, S, R], lp_sp_rp, false, sink);
    with_symmetries((x, y, phi), [L, R, L], lp_rm_l, false, sink);
    with_symmetries((xb, yb, phi), [L, R, L], lp_rm_l, true, sink);
    with_symmetries((x, y, phi), [L, R, L, R], lp_rup_lum_rm, false, sink);
    with_symmetries((x, y, phi), [L, R, L, R], lp_rum_lum_rp, false, sink);
    with_symmetries((x, y, phi), [L, R, S, L], lp_rm_sm_lm, false, sink);
    with_symmetries((x, y, phi), [L, R, S, R], lp_rm_sm_rm, false, sink);
    with_symmetries((xb, yb, phi), [L, R, S, L], lp_rm_sm_lm, true, sink);
    with_symmetries((xb, yb, phi), [L, R, S, R], lp_rm_sm_rm, true, sink);
    with_symmetries((x, y, phi), [L, R, S, L, R], lp_rm_s_lm_rp, false, sink);
}

/// Every Reeds-Shepp candidate from `start` to `goal` for a minimum turning radius, verified.
#[must_use]
pub fn candidates(start: &Pose2, goal: &Pose2, radius_m: f64) -> Vec<CurvePath> {
    let mut out = Vec::with_capacity(48);
    if !(radius_m > 0.0 && radius_m.is_finite() && start.is_finite() && goal.is_finite()) {
        return out;
    }
    let target = normalized_goal(start, goal, radius_m);
    for_each_word(target, &mut |(segments, count)| accept(&segments[..*count], target, radius_m, &mut out));
    out
}

/// The shortest Reeds-Shepp path from `start` to `goal`, or `None` for invalid input.
#[must_use]
pub fn shortest(start: &Pose2, goal: &Pose2, radius_m: f64) -> Option<CurvePath> {
    candidates(start, goal, radius_m).into_iter().min_by(|a, b| a.length_m().total_cmp(&b.length_m()))
}

/// The length of the shortest Reeds-Shepp path (the non-holonomic heuristic with reverse),
/// metres; infinite for invalid input. Allocation-free: only the shortest word is verified
/// (falling back to the full verified search if it fails).
#[must_use]
pub fn distance_m(start: &Pose2, goal: &Pose2, radius_m: f64) -> f64 {
    if !(radius_m > 0.0 && radius_m.is_finite() && start.is_finite() && goal.is_finite()) {
        return f64::INFINITY;
    }
    let target = normalized_goal(start, goal, radius_m);
    let mut best: Option<UnitWord> = None;
    let mut best_length = f64::INFINITY;
    for_each_word(target, &mut |word| {
        let length: f64 = word.0[..word.1].iter().map(|(_, l)| l.abs()).sum();
        if length < best_length {
            best_length = length;
            best = Some(*word);
        }
    });
    let Some((segments, count)) = best else { return f64::INFINITY };
    let mut verified = Vec::with_capacity(1);
    accept(&segments[..count], target, radius_m, &mut verified);
    if verified.is_empty() {
        return shortest(start, goal, radius_m).map_or(f64::INFINITY, |p| p.length_m());
    }
    best_length * radius_m
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn straight_ahead_and_behind() {
        let start = Pose2::new(1.0, 2.0, 0.3);
        let ahead = Pose2::new(1.0 + 5.0 * 0.3f64.cos(), 2.0 + 5.0 * 0.3f64.sin(), 0.3);
        assert!((distance_m(&start, &ahead, 4.0) - 5.0).abs() < 1e-9);
        let path = shortest(&ahead, &start, 4.0).unwrap();
        assert!((path.length_m() - 5.0).abs() < 1e-9);
        assert!(path.segments.iter().all(|s| s.length_m < 0.0), "{path:?}");
        assert_eq!(distance_m(&start, &Pose2::new(f64::NAN, 0.0, 0.0), 4.0), f64::INFINITY);
    }

    proptest! {
        #[test]
        fn every_candidate_reaches_the_goal(
            x in -20.0f64..20.0, y in -20.0f64..20.0, h in -PI..PI, gh in -PI..PI,
            radius in 0.5f64..6.0,
        ) {
            let start = Pose2::new(0.5, -1.0, h);
            let goal = Pose2::new(x, y, gh);
            let all = candidates(&start, &goal, radius);
            prop_assert!(!all.is_empty());
            for path in &all {
                let end = path.end_pose(&start);
                prop_assert!((end.x_m - goal.x_m).abs() < 1e-5 && (end.y_m - goal.y_m).abs() < 1e-5);
                prop_assert!(wrap_angle(end.heading_rad - goal.heading_rad).abs() < 1e-6);
            }
            let best = shortest(&start, &goal, radius).unwrap();
            prop_assert!(best.length_m() + 1e-9 >= start.position().distance(goal.position()));
            // Reeds-Shepp paths include the Dubins ones, so they are never longer.
            let dubins = crate::dubins::distance_m(&start, &goal, radius);
            prop_assert!(best.length_m() <= dubins + 1e-6, "rs {} dubins {}", best.length_m(), dubins);
        }
    }
}
