//! Retiming a [`HybridPath`] into a timed [`Trajectory`]: per driving direction a smooth,
//! jerk-bounded speed profile from and to a standstill, a pause at every switch of direction,
//! and points every `tick_s` exactly on the path's arcs.
//!
//! This is the pipeline's parking retiming (`pipeline::parking_world::retime` and its helpers),
//! moved here term for term: the same float operations in the same order, so a caller that
//! passes the pipeline's tick (0.02 s) gets bit-identical trajectories. The only additions are
//! the `tick_s` argument (the pipeline read its `TICK_S` constant) and a guard that returns a
//! degraded, empty trajectory for a non-positive or non-finite `tick_s`, which the pipeline
//! never passes.
//!
//! Hybrid A*'s curvature still steps between arcs, so the lateral acceleration does too; each
//! direction segment's speed is capped so that the largest step stays within
//! [`PARKING_STEP_JERK_MPS3`] over one tick.

use super::{Direction, HybridPath};
use common::geometry::Pose2;
use common::messages::{Health, Trajectory, TrajectoryPoint};
use common::motion::arc;
use common::time::{Duration, Stamp};
use common::units::angle_diff;

/// Jerk bound of the parking speed profile, m/s^3 (a comfortable, slow manoeuvre).
pub const PARKING_MAX_JERK_MPS3: f64 = 1.0;
/// Bound on the jerk of a curvature step between arcs, m/s^3 (over one tick, as the pipeline's
/// report measures it; half the highway limit).
pub const PARKING_STEP_JERK_MPS3: f64 = 5.0;

/// The speed profile along a parking path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedProfile {
    /// Cruise speed, m/s.
    pub speed_mps: f64,
    /// Acceleration and deceleration, m/s^2.
    pub accel_mps2: f64,
    /// Standstill at each change of direction, seconds.
    pub switch_pause_s: f64,
}

/// One constant-curvature piece of a path.
struct Piece {
    from: Pose2,
    to: Pose2,
    /// Signed length (negative in reverse), metres.
    length_m: f64,
    curvature_1pm: f64,
    /// True when `arc(from, length_m, curvature_1pm)` reproduces `to` (else: interpolate linearly).
    exact: bool,
}

impl Piece {
    fn pose_at(&self, fraction: f64) -> Pose2 {
        if self.exact {
            arc(&self.from, self.length_m * fraction, self.curvature_1pm)
        } else {
            let p = self.from.position().lerp(self.to.position(), fraction);
            Pose2::new(
                p.x,
                p.y,
                self.from.heading_rad + angle_diff(self.to.heading_rad, self.from.heading_rad) * fraction,
            )
        }
    }
}

/// The path's pieces between consecutive poses, each with the direction that reaches its end.
fn pieces_of(path: &HybridPath) -> Vec<(Direction, Piece)> {
    path.poses
        .windows(2)
        .map(|pair| {
            let (from, to) = (pair[0].pose, pair[1].pose);
            let direction = pair[1].direction;
            let curvature_1pm = pair[1].curvature_1pm;
            let chord_m = from.position().distance(to.position());
            let turn_rad = angle_diff(to.heading_rad, from.heading_rad);
            let length_m = if curvature_1pm.abs() > 1e-9 && turn_rad.abs() > 1e-9 {
                turn_rad / curvature_1pm
            } else {
                direction.sign() * chord_m
            };
            let end = arc(&from, length_m, curvature_1pm);
            let exact = end.position().distance(to.position()) < 1e-3
                && angle_diff(end.heading_rad, to.heading_rad).abs() < 1e-3
                && length_m.abs() <= 4.0 * chord_m + 1e-6;
            let length_m = if exact { length_m } else { direction.sign() * chord_m };
            (direction, Piece { from, to, length_m, curvature_1pm, exact })
        })
        .collect()
}

/// The largest peak speed, at most `profile.speed_mps`, whose two ramps fit in `length_m`, and
/// the ramp duration for a peak speed.
fn peak_and_ramp(length_m: f64, profile: SpeedProfile) -> (f64, impl Fn(f64) -> f64) {
    let accel_mps2 = profile.accel_mps2.max(1e-6);
    // Peak acceleration 1.5 peak / ramp and start jerk 6 peak / ramp^2 set the ramp's length.
    let ramp_for =
        move |peak_mps: f64| (1.5 * peak_mps / accel_mps2).max((6.0 * peak_mps / PARKING_MAX_JERK_MPS3).sqrt());
    let fits = |peak_mps: f64| peak_mps * ramp_for(peak_mps) <= length_m;
    let mut peak_mps = profile.speed_mps.max(0.0);
    if !fits(peak_mps) {
        let (mut low, mut high) = (0.0, peak_mps);
        for _ in 0..60 {
            let mid = 0.5 * (low + high);
            if fits(mid) { low = mid } else { high = mid }
        }
        peak_mps = low;
    }
    (peak_mps, ramp_for)
}

/// Distance, speed and acceleration after `t_s` on a smooth speed profile over `length_m`, from
/// and to rest (also returns the total duration). Each ramp is a smoothstep in speed,
/// `v = peak (3u^2 - 2u^3)` over `ramp_s`, so the acceleration is continuous (at most
/// `profile.accel_mps2`) and the jerk is bounded by [`PARKING_MAX_JERK_MPS3`]; short pieces
/// lower the peak speed until both ramps fit.
fn speed_profile(length_m: f64, profile: SpeedProfile) -> (f64, impl Fn(f64) -> (f64, f64, f64)) {
    let (peak_mps, ramp_for) = peak_and_ramp(length_m, profile);
    let ramp_s = ramp_for(peak_mps).max(1e-9);
    let ramp_m = 0.5 * peak_mps * ramp_s;
    let cruise_s = if peak_mps > 1e-9 { ((length_m - 2.0 * ramp_m) / peak_mps).max(0.0) } else { 0.0 };
    let total_s = if peak_mps > 1e-9 { 2.0 * ramp_s + cruise_s } else { 0.0 };
    let ramp = move |t: f64| {
        let u = (t / ramp_s).clamp(0.0, 1.0);
        (
            peak_mps * ramp_s * (u * u * u - 0.5 * u * u * u * u),
            peak_mps * u * u * (3.0 - 2.0 * u),
            peak_mps * 6.0 * u * (1.0 - u) / ramp_s,
        )
    };
    let at = move |t: f64| {
        let t = t.clamp(0.0, total_s);
        if t < ramp_s {
            ramp(t)
        } else if t < ramp_s + cruise_s {
            (ramp_m + peak_mps * (t - ramp_s), peak_mps, 0.0)
        } else {
            let (s_m, v_mps, a_mps2) = ramp(total_s - t);
            (length_m - s_m, v_mps, -a_mps2)
        }
    };
    (total_s, at)
}

/// A distance, speed and acceleration profile over time.
type ProfileAt = Box<dyn Fn(f64) -> (f64, f64, f64)>;

/// [`speed_profile`] from `start_mps` instead of rest (the first segment of a plan made while
/// the car rolls): a smoothstep from the start speed to the peak, the cruise, the ramp to rest.
/// The peak is the largest, at most the cruise speed, whose ramps fit; when even a stop from
/// the start speed does not fit in `length_m` at the profile's bounds, the stop is compressed
/// into the length (harder than the bounds: the car cannot do better).
fn speed_profile_from(length_m: f64, start_mps: f64, profile: SpeedProfile) -> (f64, ProfileAt) {
    if !(start_mps.is_finite() && start_mps > 1e-9) {
        let (total_s, at) = speed_profile(length_m, profile);
        return (total_s, Box::new(at));
    }
    let accel_mps2 = profile.accel_mps2.max(1e-6);
    let ramp_for =
        move |change_mps: f64| (1.5 * change_mps / accel_mps2).max((6.0 * change_mps / PARKING_MAX_JERK_MPS3).sqrt());
    let needed_m = |peak_mps: f64| {
        0.5 * (start_mps + peak_mps) * ramp_for((peak_mps - start_mps).abs()) + 0.5 * peak_mps * ramp_for(peak_mps)
    };
    let length_m = length_m.max(0.0);
    let (peak_mps, up_s, down_s) = if needed_m(0.0) > length_m {
        // Only a compressed stop fits: one ramp from the start speed to rest over the length.
        (0.0, 2.0 * length_m / start_mps, 0.0)
    } else {
        let mut peak_mps = profile.speed_mps.max(0.0);
        if needed_m(peak_mps) > length_m {
            let (mut low, mut high) = (0.0, peak_mps);
            for _ in 0..60 {
                let mid = 0.5 * (low + high);
                if needed_m(mid) <= length_m { low = mid } else { high = mid }
            }
            peak_mps = low;
        }
        (peak_mps, ramp_for((peak_mps - start_mps).abs()), ramp_for(peak_mps))
    };
    let up_m = 0.5 * (start_mps + peak_mps) * up_s;
    let down_m = 0.5 * peak_mps * down_s;
    let cruise_s = if peak_mps > 1e-9 { ((length_m - up_m - down_m) / peak_mps).max(0.0) } else { 0.0 };
    let total_s = up_s + cruise_s + down_s;
    let change_mps = peak_mps - start_mps;
    let at = move |t: f64| {
        let t = t.clamp(0.0, total_s);
        if t < up_s {
            let u = t / up_s.max(1e-9);
            (
                start_mps * t + change_mps * up_s * (u * u * u - 0.5 * u * u * u * u),
                start_mps + change_mps * u * u * (3.0 - 2.0 * u),
                change_mps * 6.0 * u * (1.0 - u) / up_s.max(1e-9),
            )
        } else if t < up_s + cruise_s {
            (up_m + peak_mps * (t - up_s), peak_mps, 0.0)
        } else {
            let u = ((total_s - t) / down_s.max(1e-9)).clamp(0.0, 1.0);
            let tail_m = peak_mps * down_s * (u * u * u - 0.5 * u * u * u * u);
            (length_m - tail_m, peak_mps * u * u * (3.0 - 2.0 * u), -peak_mps * 6.0 * u * (1.0 - u) / down_s.max(1e-9))
        }
    };
    (total_s, Box::new(at))
}

/// A trajectory point `t_s` after `start`.
fn point(start: Stamp, t_s: f64, pose: Pose2, speed_mps: f64, accel_mps2: f64, curvature_1pm: f64) -> TrajectoryPoint {
    TrajectoryPoint {
        stamp: start + Duration::from_secs_f64(t_s),
        x_m: pose.x_m,
        y_m: pose.y_m,
        heading_rad: pose.heading_rad,
        speed_mps,
        accel_mps2,
        curvature_1pm,
    }
}

/// The profile of one direction segment: its cruise speed capped so that v^2 times the largest
/// curvature step between its arcs stays within [`PARKING_STEP_JERK_MPS3`] over one tick.
fn segment_profile(segment: &[(Direction, Piece)], profile: SpeedProfile, tick_s: f64) -> SpeedProfile {
    let largest_step_1pm =
        segment.windows(2).map(|w| (w[1].1.curvature_1pm - w[0].1.curvature_1pm).abs()).fold(0.0, f64::max);
    let mut segment_profile = profile;
    if largest_step_1pm > 1e-9 {
        let cap_mps = (PARKING_STEP_JERK_MPS3 * tick_s / largest_step_1pm).sqrt();
        segment_profile.speed_mps = segment_profile.speed_mps.min(cap_mps);
    }
    segment_profile
}

/// When a direction segment starts and the pose it ends in.
struct SegmentTiming {
    /// When the segment starts, seconds after the trajectory's start.
    start_s: f64,
    /// The pose the segment ends in.
    end_pose: Pose2,
}

/// Samples one direction segment every `tick_s` (plus its end) into `points` and returns its
/// duration. After a switch, the segment's first point is the held pose already in `points`.
fn push_segment(
    points: &mut Vec<TrajectoryPoint>,
    segment: &[(Direction, Piece)],
    timing: SegmentTiming,
    profile: SpeedProfile,
    (start, tick_s, start_mps): (Stamp, f64, f64),
) -> f64 {
    let mut starts_m = Vec::with_capacity(segment.len());
    let mut length_m = 0.0;
    for (_, piece) in segment {
        starts_m.push(length_m);
        length_m += piece.length_m.abs();
    }
    let (total_s, at) = speed_profile_from(length_m, start_mps, segment_profile(segment, profile, tick_s));
    let sign = segment.first().map_or(1.0, |(direction, _)| direction.sign());
    let steps = (total_s / tick_s).ceil().max(1.0) as usize;
    let mut current = 0;
    let first_step = usize::from(!points.is_empty());
    for k in first_step..=steps {
        let t_s = if k == steps { total_s } else { k as f64 * tick_s };
        let (s_m, v_mps, a_mps2) = at(t_s);
        while current + 1 < segment.len() && starts_m[current + 1] <= s_m {
            current += 1;
        }
        let piece = &segment[current].1;
        let piece_length_m = piece.length_m.abs();
        let pose = if k == steps {
            timing.end_pose
        } else if piece_length_m > 0.0 {
            piece.pose_at(((s_m - starts_m[current]) / piece_length_m).clamp(0.0, 1.0))
        } else {
            piece.to
        };
        points.push(point(start, timing.start_s + t_s, pose, sign * v_mps, sign * a_mps2, piece.curvature_1pm));
    }
    total_s
}

/// The path as a trajectory from `start`: per driving direction a smooth speed profile from
/// and to a standstill, a pause between directions (at least one tick), points every `tick_s`
/// on the path's arcs (plus the end of each direction). Speeds and accelerations are signed
/// (negative in reverse). An empty path, or a `tick_s` that is not positive and finite, gives
/// an empty trajectory with degraded health; a one-pose path gives one standing point.
///
/// Replaces `pipeline::parking_world::retime(path, start, profile)`: call it with the
/// pipeline's `TICK_S` as `tick_s` for the same trajectory bit for bit.
#[must_use]
pub fn retime(path: &HybridPath, start: Stamp, profile: SpeedProfile, tick_s: f64) -> Trajectory {
    retime_from(path, start, 0.0, profile, tick_s)
}

/// [`retime`] for a car already rolling at `start_mps` (unsigned, in the path's first driving
/// direction; 0 is [`retime`] exactly): the first direction segment ramps from that speed
/// instead of from rest, so a plan made on the move does not stop the car. A caller whose car
/// rolls against the path's first direction passes 0 (the car has to stop first anyway).
#[must_use]
pub fn retime_from(path: &HybridPath, start: Stamp, start_mps: f64, profile: SpeedProfile, tick_s: f64) -> Trajectory {
    let pieces = pieces_of(path);
    let mut points = Vec::new();
    let Some(first) = path.poses.first() else {
        return Trajectory { stamp: start, points, health: Health::degraded("an empty path") };
    };
    if !(tick_s.is_finite() && tick_s > 0.0) {
        let reason = format!("tick {tick_s} s is not positive and finite");
        return Trajectory { stamp: start, points, health: Health::degraded(reason) };
    }
    let mut segment_start_s = 0.0;
    let mut index = 0;
    while index < pieces.len() {
        let direction = pieces[index].0;
        let end = pieces[index..].iter().position(|(d, _)| *d != direction).map_or(pieces.len(), |n| index + n);
        let segment = &pieces[index..end];
        let end_pose = segment.last().map_or(first.pose, |(_, piece)| piece.to);
        let timing = SegmentTiming { start_s: segment_start_s, end_pose };
        let first_mps = if index == 0 { start_mps } else { 0.0 };
        let total_s = push_segment(&mut points, segment, timing, profile, (start, tick_s, first_mps));
        index = end;
        if index < pieces.len() {
            // The standstill at the switch (at least one tick): the end pose, held.
            segment_start_s += total_s + profile.switch_pause_s.max(tick_s);
            points.push(point(start, segment_start_s, end_pose, 0.0, 0.0, 0.0));
        }
    }
    if points.is_empty() {
        points.push(point(start, 0.0, first.pose, 0.0, 0.0, 0.0));
    }
    Trajectory { stamp: start, points, health: Health::Nominal }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hybrid_astar::PathPose;

    const TICK_S: f64 = 0.02;
    const PROFILE: SpeedProfile = SpeedProfile { speed_mps: 1.5, accel_mps2: 0.5, switch_pause_s: 0.5 };

    /// Samples `(direction, curvature, length)` arcs from the origin every `step_m` or less.
    fn path_of(arcs: &[(Direction, f64, f64)], step_m: f64) -> HybridPath {
        let mut pose = Pose2::new(0.0, 0.0, 0.0);
        let mut poses = vec![PathPose { pose, direction: arcs[0].0, curvature_1pm: 0.0 }];
        for &(direction, curvature_1pm, length_m) in arcs {
            let pieces = (length_m / step_m).ceil().max(1.0) as usize;
            for _ in 0..pieces {
                pose = arc(&pose, direction.sign() * length_m / pieces as f64, curvature_1pm);
                poses.push(PathPose { pose, direction, curvature_1pm });
            }
        }
        let length_m = arcs.iter().map(|a| a.2).sum();
        HybridPath { poses, length_m, cost: length_m, escape_poses: 0 }
    }

    #[test]
    fn a_long_piece_cruises_at_the_profile_speed_and_ends_at_rest() {
        let (total_s, at) = speed_profile(20.0, PROFILE);
        let (s_m, v_mps, _) = at(0.5 * total_s);
        assert!((v_mps - 1.5).abs() < 1e-12 && s_m > 0.0 && s_m < 20.0);
        assert_eq!(at(0.0), (0.0, 0.0, 0.0));
        let (s_end_m, v_end_mps, a_end_mps2) = at(total_s);
        assert!((s_end_m - 20.0).abs() < 1e-9 && v_end_mps.abs() < 1e-12 && a_end_mps2.abs() < 1e-12);
    }

    #[test]
    fn a_short_piece_lowers_the_peak_and_keeps_the_jerk_bound() {
        let (total_s, at) = speed_profile(0.5, PROFILE);
        let samples: Vec<_> = (0..=200).map(|k| at(total_s * f64::from(k) / 200.0)).collect();
        let peak_mps = samples.iter().map(|s| s.1).fold(0.0, f64::max);
        assert!(peak_mps < 1.5 && peak_mps > 0.1, "peak {peak_mps}");
        let dt_s = total_s / 200.0;
        for w in samples.windows(2) {
            assert!(((w[1].2 - w[0].2) / dt_s).abs() <= PARKING_MAX_JERK_MPS3 * (1.0 + 1e-3));
            assert!(w[1].2.abs() <= 0.5 + 1e-9);
        }
        assert!((samples[200].0 - 0.5).abs() < 1e-9);
    }

    #[test]
    fn a_plan_made_on_the_move_starts_at_the_car_s_speed_and_keeps_the_bounds() {
        let path = path_of(&[(Direction::Forward, 0.05, 12.0), (Direction::Reverse, 0.0, 3.0)], 0.25);
        assert_eq!(retime_from(&path, Stamp::ZERO, 0.0, PROFILE, TICK_S), retime(&path, Stamp::ZERO, PROFILE, TICK_S));
        for start_mps in [0.4, 1.5, 2.5] {
            let trajectory = retime_from(&path, Stamp::ZERO, start_mps, PROFILE, TICK_S);
            let points = &trajectory.points;
            assert!((points[0].speed_mps - start_mps).abs() < 1e-12, "{start_mps}: {}", points[0].speed_mps);
            for w in points.windows(2) {
                let dt_s = (w[1].stamp - w[0].stamp).as_secs_f64().max(1e-9);
                assert!((w[1].speed_mps - w[0].speed_mps).abs() <= 0.5 * dt_s + 1e-6, "{start_mps}: speed step");
                assert!(w[1].accel_mps2.abs() <= 0.5 + 1e-9, "{start_mps}: {}", w[1].accel_mps2);
            }
            let last = points.last().expect("points");
            assert!(
                last.speed_mps.abs() < 1e-12
                    && last.pose().position().distance(path.poses.last().unwrap().pose.position()) < 1e-9
            );
        }
        // Too short to stop within the bounds: the stop is compressed into the path, still at rest
        // at its end.
        let short = path_of(&[(Direction::Forward, 0.0, 0.3)], 0.1);
        let trajectory = retime_from(&short, Stamp::ZERO, 2.0, PROFILE, TICK_S);
        let last = trajectory.points.last().expect("points");
        assert!(last.speed_mps.abs() < 1e-12 && (last.x_m - 0.3).abs() < 1e-9);
        assert!(trajectory.points.iter().all(|p| p.speed_mps.is_finite() && p.x_m <= 0.3 + 1e-9));
    }

    #[test]
    fn pieces_of_an_arc_path_are_exact_and_signed() {
        let path = path_of(&[(Direction::Forward, 0.2, 2.0), (Direction::Reverse, -0.1, 1.0)], 0.25);
        let pieces = pieces_of(&path);
        assert_eq!(pieces.len(), path.poses.len() - 1);
        assert!(pieces.iter().all(|(_, p)| p.exact));
        let forward_m: f64 = pieces.iter().filter(|(d, _)| *d == Direction::Forward).map(|(_, p)| p.length_m).sum();
        let reverse_m: f64 = pieces.iter().filter(|(d, _)| *d == Direction::Reverse).map(|(_, p)| p.length_m).sum();
        assert!((forward_m - 2.0).abs() < 1e-9 && (reverse_m + 1.0).abs() < 1e-9);
    }

    #[test]
    fn a_switch_holds_the_pose_for_the_pause() {
        let path = path_of(&[(Direction::Forward, 0.0, 3.0), (Direction::Reverse, 0.0, 2.0)], 0.25);
        let trajectory = retime(&path, Stamp::ZERO, PROFILE, TICK_S);
        let points = &trajectory.points;
        let standing: Vec<_> = points.iter().filter(|p| p.speed_mps == 0.0).collect();
        // The start, the end of the forward run, the held pose and the end.
        assert_eq!(standing.len(), 4);
        let pause_s = standing[2].stamp.since(standing[1].stamp).as_secs_f64();
        assert!((pause_s - 0.5).abs() < 1e-6, "{pause_s}");
        assert!(standing[1].pose().position().distance(standing[2].pose().position()) < 1e-12);
        let last = points.last().expect("points");
        assert!(last.pose().position().distance(path.poses.last().expect("poses").pose.position()) < 1e-12);
    }

    #[test]
    fn degenerate_inputs_are_reported() {
        let empty = HybridPath { poses: Vec::new(), length_m: 0.0, cost: 0.0, escape_poses: 0 };
        let trajectory = retime(&empty, Stamp::ZERO, PROFILE, TICK_S);
        assert!(trajectory.points.is_empty() && !trajectory.health.is_nominal());
        let path = path_of(&[(Direction::Forward, 0.0, 1.0)], 0.25);
        for tick_s in [0.0, -0.02, f64::NAN, f64::INFINITY] {
            assert!(!retime(&path, Stamp::ZERO, PROFILE, tick_s).health.is_nominal());
        }
        let one = HybridPath { poses: path.poses[..1].to_vec(), length_m: 0.0, cost: 0.0, escape_poses: 0 };
        let trajectory = retime(&one, Stamp::ZERO, PROFILE, TICK_S);
        assert_eq!(trajectory.points.len(), 1);
        assert_eq!(trajectory.points[0].speed_mps, 0.0);
    }

    #[test]
    fn curvature_steps_cap_the_segment_speed() {
        let path = path_of(&[(Direction::Forward, 0.0, 5.0), (Direction::Forward, 0.3, 5.0)], 0.25);
        let pieces = pieces_of(&path);
        let capped = segment_profile(&pieces, PROFILE, TICK_S);
        assert!((capped.speed_mps - (5.0f64 * TICK_S / 0.3).sqrt()).abs() < 1e-9);
        let straight = path_of(&[(Direction::Forward, 0.0, 5.0)], 0.25);
        assert_eq!(segment_profile(&pieces_of(&straight), PROFILE, TICK_S), PROFILE);
    }
}
