//! A jerk-limited 1-D speed profile along a path: track the path's speed limit (IDM's free-road
//! term, braking ahead of a lower limit), follow a leader assumed at constant speed, stop at a
//! standing target, with the acceleration moved towards its wish by at most the jerk limit per
//! step and the braking faded near standstill ([`simulate_profile`]); and the comfortable-stop
//! test before a stop line ([`can_stop_before`]).
//!
//! This is the pipeline's intersection ego profile (`pipeline::intersection_world`'s
//! `simulate_profile`, `Profile` and `can_stop_before`), moved here term for term: the same float
//! operations in the same order. The pipeline's constants become arguments ([`ProfileLimits`],
//! [`StopLine`]) and its `LanePath` becomes anything that gives a speed limit at an arc length
//! ([`SpeedLimitAlong`]: a closure `|s_m| path.speed_limit_at(s_m)`, or [`SampledSpeedLimits`]
//! over the path's `s_m` and `speed_limit_mps` samples). With the pipeline's values the output
//! is bit-identical. The one addition: limits that fail [`ProfileLimits::is_valid`] or a
//! negative or non-finite horizon give the start sample alone (instead of a panic in `clamp` or
//! an unbounded loop); the pipeline's constants and horizons always pass.

use common::idm::{Idm, IdmLeader};

/// Gives the speed limit at an arc length along a path.
pub trait SpeedLimitAlong {
    /// The speed limit at arc length `s_m`, m/s.
    fn speed_limit_at(&self, s_m: f64) -> f64;
}

impl<F: Fn(f64) -> f64> SpeedLimitAlong for F {
    fn speed_limit_at(&self, s_m: f64) -> f64 {
        self(s_m)
    }
}

/// Speed limits sampled along a path, linearly interpolated in arc length and held beyond its
/// ends: the interpolation of the pipeline's `LanePath::speed_limit_at`, operation for operation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampledSpeedLimits<'a> {
    s_m: &'a [f64],
    speed_limit_mps: &'a [f64],
}

impl<'a> SampledSpeedLimits<'a> {
    /// Limits `speed_limit_mps[i]` at arc lengths `s_m[i]` (non-decreasing); `None` unless both
    /// have the same length of at least two samples.
    #[must_use]
    pub fn new(s_m: &'a [f64], speed_limit_mps: &'a [f64]) -> Option<Self> {
        (s_m.len() >= 2 && s_m.len() == speed_limit_mps.len()).then_some(Self { s_m, speed_limit_mps })
    }

    /// The sample interval around `s_m` (clamped to the samples) and the fraction into it.
    fn locate(&self, s_m: f64) -> (usize, f64) {
        let length_m = self.s_m.last().copied().unwrap_or(0.0);
        let s = s_m.clamp(0.0, length_m);
        let index = self.s_m.partition_point(|v| *v <= s).saturating_sub(1).min(self.s_m.len().saturating_sub(2));
        let span = self.s_m[index + 1] - self.s_m[index];
        let fraction = if span > 0.0 { ((s - self.s_m[index]) / span).clamp(0.0, 1.0) } else { 0.0 };
        (index, fraction)
    }
}

impl SpeedLimitAlong for SampledSpeedLimits<'_> {
    fn speed_limit_at(&self, s_m: f64) -> f64 {
        let (i, f) = self.locate(s_m);
        self.speed_limit_mps[i] + (self.speed_limit_mps[i + 1] - self.speed_limit_mps[i]) * f
    }
}

/// The vehicle's limits and the profile's time step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileLimits {
    /// Largest acceleration, m/s^2 (IDM's `a`).
    pub max_accel_mps2: f64,
    /// Comfortable deceleration, m/s^2 (IDM's `b`, and the stop test's braking).
    pub comfort_decel_mps2: f64,
    /// Hardest braking, m/s^2.
    pub max_decel_mps2: f64,
    /// Largest change of acceleration, m/s^3.
    pub max_jerk_mps3: f64,
    /// Time between samples, seconds.
    pub step_s: f64,
}

impl ProfileLimits {
    /// True when every limit is finite, the accelerations and the step are positive and the
    /// hardest braking and the jerk bound are not negative.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        let values =
            [self.max_accel_mps2, self.comfort_decel_mps2, self.max_decel_mps2, self.max_jerk_mps3, self.step_s];
        values.iter().all(|v| v.is_finite())
            && self.max_accel_mps2 > 0.0
            && self.comfort_decel_mps2 > 0.0
            && self.max_decel_mps2 >= 0.0
            && self.max_jerk_mps3 >= 0.0
            && self.step_s > 0.0
    }
}

/// Where the profile starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileStart {
    /// Arc length, metres.
    pub s_m: f64,
    /// Speed, m/s (non-negative).
    pub speed_mps: f64,
    /// Acceleration, m/s^2.
    pub accel_mps2: f64,
}

/// A leader ahead on the path, assumed to keep its speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leader {
    /// Bumper-to-bumper gap at the start, metres.
    pub gap_m: f64,
    /// Its speed along the path, m/s.
    pub speed_mps: f64,
}

/// A stop line and how far before it the front should stop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopLine {
    /// Arc length of the line, metres.
    pub s_m: f64,
    /// The front stops this far before it, metres.
    pub margin_m: f64,
}

/// A simulated speed profile: one sample per step, the start first.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Profile {
    /// Arc length, metres.
    pub s_m: Vec<f64>,
    /// Speed, m/s.
    pub speed_mps: Vec<f64>,
    /// Acceleration, m/s^2.
    pub accel_mps2: Vec<f64>,
}

/// IDM's time headway, seconds.
const TIME_HEADWAY_S: f64 = 1.2;
/// IDM's acceleration exponent.
const EXPONENT: f64 = 4.0;
/// The gap kept to a standing target (and added to its distance), metres.
const STOP_GAP_M: f64 = 0.3;
/// The gap kept to a leader at standstill, metres.
const LEADER_GAP_M: f64 = 2.0;
/// Spacing and reach of the look-ahead for lower speed limits, metres.
const LOOK_AHEAD_STEP_M: f64 = 2.0;
/// How far the look-ahead reaches, metres.
const LOOK_AHEAD_M: f64 = 60.0;
/// Braking for a lower limit aims this much travel time early, seconds.
const AIM_EARLY_S: f64 = 0.5;
/// Braking for a lower limit plans over at least this distance, metres.
const LOWEST_BRAKING_M: f64 = 0.5;
/// Braking fades to zero over this time at the current speed, seconds.
const FADE_S: f64 = 0.6;
/// Build-up time of the braking in the stop test, seconds.
const BRAKE_BUILD_UP_S: f64 = 0.3;

/// The profile's IDM ([`common::idm::Idm`]) with the limits' acceleration and braking.
fn model(limits: &ProfileLimits, min_gap_m: f64) -> Idm {
    Idm {
        max_accel_mps2: limits.max_accel_mps2,
        comfortable_decel_mps2: limits.comfort_decel_mps2,
        min_gap_m,
        time_gap_s: TIME_HEADWAY_S,
        exponent: EXPONENT,
    }
}

/// IDM's acceleration at speed `v` towards `v0` behind a gap `gap` closing at `closing`.
fn idm(limits: &ProfileLimits, (v, v0): (f64, f64), gap: f64, closing: f64, min_gap: f64) -> f64 {
    model(limits, min_gap).accel(v, v0, Some(IdmLeader { gap_m: gap, closing_mps: closing }))
}

/// The free-road wish at speed `v` towards the limit `v0` here, lowered to meet every lower limit within the look-ahead.
fn free_road_accel<L: SpeedLimitAlong + ?Sized>(along: &L, limits: &ProfileLimits, s: f64, (v, v0): (f64, f64)) -> f64 {
    let mut wanted = model(limits, 0.0).free_accel(v, v0);
    // A lower limit ahead (a turn): the constant deceleration that meets it, aimed half a
    // second of travel early since the jerk limit makes the braking build up gradually.
    let mut ahead_m = LOOK_AHEAD_STEP_M;
    while ahead_m <= LOOK_AHEAD_M {
        let limit = along.speed_limit_at(s + ahead_m);
        if limit < v {
            let distance_m = (ahead_m - AIM_EARLY_S * v).max(LOWEST_BRAKING_M);
            wanted = wanted.min((limit * limit - v * v) / (2.0 * distance_m));
        }
        ahead_m += LOOK_AHEAD_STEP_M;
    }
    wanted
}

/// What one step of the profile asks for.
struct Wish<'a, L: ?Sized> {
    along: &'a L,
    limits: &'a ProfileLimits,
    s_start: f64,
    stop_at_m: Option<f64>,
    leader: Option<Leader>,
}

impl<L: SpeedLimitAlong + ?Sized> Wish<'_, L> {
    /// The wanted acceleration at `t` seconds, arc length `s` and speed `v`, within the limits.
    fn accel(&self, t: f64, s: f64, v: f64) -> f64 {
        let limits = self.limits;
        let v0 = self.along.speed_limit_at(s);
        let mut wanted = free_road_accel(self.along, limits, s, (v, v0));
        if let Some(target) = self.stop_at_m {
            wanted = wanted.min(idm(limits, (v, v0), target - s + STOP_GAP_M, v, STOP_GAP_M));
        }
        if let Some(Leader { gap_m: gap0, speed_mps: leader_speed }) = self.leader {
            let gap = gap0 + leader_speed * t - (s - self.s_start);
            wanted = wanted.min(idm(limits, (v, v0), gap, v - leader_speed, LEADER_GAP_M));
        }
        let wanted = wanted.clamp(-limits.max_decel_mps2, limits.max_accel_mps2);
        // Braking fades with the speed, so the car comes to rest without a jerk.
        wanted.max(-v / FADE_S)
    }
}

/// The ego's speed profile along a path: its speed limit tracked by IDM's free-road term, IDM
/// braking for a `leader` (assumed at constant speed) and for a standing target at
/// `stop_at_m`, the acceleration jerk-limited and the braking faded near standstill, one
/// sample every `limits.step_s` for `horizon_s` (`round(horizon_s / step_s) + 1` samples). The
/// speed never goes below zero. Invalid limits ([`ProfileLimits::is_valid`]) or a negative or
/// non-finite horizon give the start alone.
///
/// Replaces the pipeline's `simulate_profile(path, (s, v, a), stop_at_m, leader, horizon_s)`:
/// pass `&|s_m| path.speed_limit_at(s_m)` (or [`SampledSpeedLimits`] over `path.s_m` and
/// `path.speed_limit_mps`), the limits `{ max_accel_mps2: 1.5, comfort_decel_mps2: 2.5,
/// max_decel_mps2: 4.0, max_jerk_mps3: 2.0, step_s: TICK_S }`, and the leader's `(gap, speed)`
/// as a [`Leader`].
#[must_use]
pub fn simulate_profile<L: SpeedLimitAlong + ?Sized>(
    along: &L,
    limits: &ProfileLimits,
    start: ProfileStart,
    stop_at_m: Option<f64>,
    leader: Option<Leader>,
    horizon_s: f64,
) -> Profile {
    if !(limits.is_valid() && horizon_s.is_finite() && horizon_s >= 0.0) {
        let (s_m, speed_mps, accel_mps2) = (vec![start.s_m], vec![start.speed_mps], vec![start.accel_mps2]);
        return Profile { s_m, speed_mps, accel_mps2 };
    }
    let steps = (horizon_s / limits.step_s).round() as usize;
    let (mut s, mut v, mut a) = (start.s_m, start.speed_mps, start.accel_mps2);
    let mut profile = Profile {
        s_m: Vec::with_capacity(steps + 1),
        speed_mps: Vec::with_capacity(steps + 1),
        accel_mps2: Vec::with_capacity(steps + 1),
    };
    let wish = Wish { along, limits, s_start: s, stop_at_m, leader };
    for k in 0..=steps {
        profile.s_m.push(s);
        profile.speed_mps.push(v);
        profile.accel_mps2.push(a);
        let t = k as f64 * limits.step_s;
        let wanted = wish.accel(t, s, v);
        let step = limits.max_jerk_mps3 * limits.step_s;
        a += (wanted - a).clamp(-step, step);
        let mut v_next = v + a * limits.step_s;
        if v_next < 0.0 {
            v_next = 0.0;
            a = 0.0;
        }
        s += 0.5 * (v + v_next) * limits.step_s;
        v = v_next;
    }
    profile
}

/// True when a vehicle of `length_m` with its centre at `s_m`, at `speed_mps`, can still stop
/// at `limits.comfort_decel_mps2` after 0.3 s of build-up before the stop line: the stopping
/// distance must fit in `stop.s_m - stop.margin_m - 0.5 length_m - s_m + 1 m`. The 1 m of slack
/// is the pipeline's; with its 1 m margin the two cancel and the front may reach the line.
///
/// Replaces the pipeline's `can_stop_before(path, s_m, speed_mps, length_m)`: pass
/// `StopLine { s_m: path.stop_line_s_m, margin_m: STOP_MARGIN_M }` and its comfort deceleration.
#[must_use]
pub fn can_stop_before(limits: &ProfileLimits, stop: StopLine, s_m: f64, speed_mps: f64, length_m: f64) -> bool {
    let stopping_m = speed_mps * speed_mps / (2.0 * limits.comfort_decel_mps2) + BRAKE_BUILD_UP_S * speed_mps;
    stopping_m <= stop.s_m - stop.margin_m - 0.5 * length_m - s_m + 1.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pipeline's intersection ego.
    const LIMITS: ProfileLimits = ProfileLimits {
        max_accel_mps2: 1.5,
        comfort_decel_mps2: 2.5,
        max_decel_mps2: 4.0,
        max_jerk_mps3: 2.0,
        step_s: 0.02,
    };

    fn at(s_m: f64, speed_mps: f64) -> ProfileStart {
        ProfileStart { s_m, speed_mps, accel_mps2: 0.0 }
    }

    fn check_limits(profile: &Profile) {
        for w in profile.accel_mps2.windows(2) {
            assert!(((w[1] - w[0]) / LIMITS.step_s).abs() <= LIMITS.max_jerk_mps3 + 1e-9);
        }
        let accel_range = -LIMITS.max_decel_mps2..=LIMITS.max_accel_mps2;
        assert!(profile.accel_mps2.iter().all(|a| accel_range.contains(a)));
        assert!(profile.speed_mps.iter().all(|v| *v >= 0.0));
    }

    // Ported from the pipeline's `a_yielding_profile_stops_before_the_line_within_the_comfort_limits`
    // on a path with the turn's lower limit (11 m/s, 6 m/s from 40 m to 60 m).
    #[test]
    fn a_yielding_profile_stops_before_the_target_within_the_comfort_limits() {
        let s_m = [0.0, 30.0, 40.0, 60.0, 70.0, 120.0];
        let limit_mps = [11.0, 11.0, 6.0, 6.0, 11.0, 11.0];
        let along = SampledSpeedLimits::new(&s_m, &limit_mps).expect("six samples each");
        let target = 35.0 - 1.0 - 2.25;
        let profile = simulate_profile(&along, &LIMITS, at(2.25, 11.0), Some(target), None, 20.0);
        assert_eq!(profile.s_m.len(), 1001);
        let last = *profile.s_m.last().expect("samples");
        assert!(last <= target + 0.3 && last > target - 3.0, "stopped at {last}, target {target}");
        assert!(*profile.speed_mps.last().expect("samples") < 0.05);
        check_limits(&profile);
        // Going: through the turn, slowed to its limit.
        let go = simulate_profile(&along, &LIMITS, at(2.25, 11.0), None, None, 20.0);
        assert!(*go.s_m.last().expect("samples") > 70.0);
        let turn_mps = (0..go.s_m.len()).filter(|k| (45.0..60.0).contains(&go.s_m[*k])).map(|k| go.speed_mps[k]);
        assert!(turn_mps.fold(0.0, f64::max) < 6.5);
        check_limits(&go);
    }

    #[test]
    fn a_slower_leader_is_followed_at_a_distance() {
        let along = |_: f64| 15.0;
        let leader = Leader { gap_m: 20.0, speed_mps: 5.0 };
        let profile = simulate_profile(&along, &LIMITS, at(0.0, 10.0), None, Some(leader), 30.0);
        let k = profile.s_m.len() - 1;
        let gap_m = 20.0 + 5.0 * 30.0 - (profile.s_m[k] - profile.s_m[0]);
        assert!(gap_m > LEADER_GAP_M && (profile.speed_mps[k] - 5.0).abs() < 0.2, "gap {gap_m}");
        check_limits(&profile);
    }

    #[test]
    fn a_free_road_accelerates_to_the_limit() {
        let profile = simulate_profile(&|_: f64| 10.0, &LIMITS, at(0.0, 0.0), None, None, 30.0);
        let last_mps = *profile.speed_mps.last().expect("samples");
        assert!((last_mps - 10.0).abs() < 0.1, "{last_mps}");
        check_limits(&profile);
    }

    #[test]
    fn bad_limits_and_horizons_give_the_start_alone() {
        let bad = [
            (ProfileLimits { step_s: 0.0, ..LIMITS }, 1.0),
            (ProfileLimits { step_s: -0.02, ..LIMITS }, 1.0),
            (ProfileLimits { step_s: f64::NAN, ..LIMITS }, 1.0),
            (ProfileLimits { max_jerk_mps3: -1.0, ..LIMITS }, 1.0),
            (ProfileLimits { max_decel_mps2: f64::NAN, ..LIMITS }, 1.0),
            (ProfileLimits { comfort_decel_mps2: 0.0, ..LIMITS }, 1.0),
            (LIMITS, f64::INFINITY),
            (LIMITS, -1.0),
        ];
        for (limits, horizon_s) in bad {
            assert!(!limits.is_valid() || !horizon_s.is_finite() || horizon_s < 0.0);
            let profile = simulate_profile(&|_: f64| 10.0, &limits, at(1.0, 2.0), None, None, horizon_s);
            assert_eq!(profile.s_m, vec![1.0]);
        }
    }

    #[test]
    fn sampled_limits_interpolate_and_hold_beyond_the_ends() {
        let s_m = [0.0, 10.0, 10.0, 20.0];
        let limit_mps = [4.0, 8.0, 2.0, 2.0];
        let along = SampledSpeedLimits::new(&s_m, &limit_mps).expect("four samples each");
        assert_eq!(along.speed_limit_at(-5.0), 4.0);
        assert_eq!(along.speed_limit_at(5.0), 6.0);
        assert_eq!(along.speed_limit_at(15.0), 2.0);
        assert_eq!(along.speed_limit_at(99.0), 2.0);
        assert!(SampledSpeedLimits::new(&s_m[..1], &limit_mps[..1]).is_none());
        assert!(SampledSpeedLimits::new(&s_m, &limit_mps[..3]).is_none());
    }

    #[test]
    fn can_stop_before_is_the_comfortable_stopping_distance() {
        let stop = StopLine { s_m: 50.0, margin_m: 1.0 };
        // 10 m/s: 20 m + 3 m; the centre 2 m behind the front, which may reach the line.
        assert!(can_stop_before(&LIMITS, stop, 24.9, 10.0, 4.0));
        assert!(!can_stop_before(&LIMITS, stop, 25.1, 10.0, 4.0));
        assert!(can_stop_before(&LIMITS, stop, 47.9, 0.0, 4.0));
    }
}
