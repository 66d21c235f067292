//! The emergency braking primitive: the fastest slow-down to a target speed that keeps the
//! deceleration and the jerk within given limits (a jerk-limited "S-curve" speed profile).
//!
//! The polynomials of the lattice spread their deceleration over a fixed horizon, so none of them
//! is the hardest braking the limits allow; when a vehicle cuts in close, every one of them is
//! either too gentle (the gap closes) or breaks the jerk limit. This profile is the missing
//! candidate. From the start state `(s0, v0, a0)` it runs three phases of constant jerk:
//! 1. the acceleration moves at the jerk limit from `a0` to the peak deceleration `-a_p`;
//! 2. it holds `-a_p` (absent when the speed to lose is too small to reach the limit);
//! 3. it returns at the jerk limit to zero, arriving exactly at the target speed.
//!
//! After that the speed is held (zero acceleration), like [`crate::jmt::ExtendedPolynomial`].
//! With `t1`, `t3` the ramp times, the speed lost is `(a0^2 - a_p^2) / 2J + a_p t2 + a_p^2 / 2J`
//! (ramps contribute the mean of their end accelerations times their duration), which gives `t2`
//! for `a_p = A`, or, when `t2` would be negative, `a_p = sqrt(a0^2 / 2 + J (v0 - v_target))`.
//!
//! Two starts cannot meet the target within the limits, and are documented degraded results:
//! - already braking so hard that even releasing at once at the jerk limit loses more speed than
//!   asked: the release still runs at the jerk limit and the end speed is below the target;
//! - that release would even reverse the car: the release runs faster than the jerk limit, just
//!   fast enough to end at standstill ([`BrakingProfile::jerk_mps3`] reports the jerk used).

use crate::jmt::AxisState;

/// One constant-jerk phase: its start time and state, and its jerk.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Phase {
    start_s: f64,
    state: AxisState,
    jerk_mps3: f64,
}

impl Phase {
    fn state_at(&self, t_s: f64) -> AxisState {
        let tau = t_s - self.start_s;
        let AxisState { position, velocity, acceleration } = self.state;
        let j = self.jerk_mps3;
        AxisState::new(
            position + velocity * tau + acceleration * tau * tau / 2.0 + j * tau * tau * tau / 6.0,
            velocity + acceleration * tau + j * tau * tau / 2.0,
            acceleration + j * tau,
        )
    }
}

/// A jerk-limited braking profile along one axis. See the module documentation.
///
/// ```
/// use trajectory::braking::BrakingProfile;
/// use trajectory::jmt::AxisState;
///
/// // From 20 m/s at 8 m/s^2 and 8 m/s^3: 1 s of ramp, 1.5 s at full braking, 1 s of release.
/// let brake = BrakingProfile::new(AxisState::new(0.0, 20.0, 0.0), 0.0, 8.0, 8.0);
/// assert!((brake.duration_s() - 3.5).abs() < 1e-9);
/// assert!(brake.state(brake.duration_s()).velocity.abs() < 1e-9);
/// assert!(brake.state(1.7).acceleration + 8.0 < 1e-9);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrakingProfile {
    phases: [Phase; 3],
    end: AxisState,
    duration_s: f64,
    jerk_mps3: f64,
    peak_decel_mps2: f64,
}

impl BrakingProfile {
    /// The profile from `start` to `target_mps` (clamped to `[0, start speed]`) with deceleration
    /// at most `max_decel_mps2` and jerk at most `max_jerk_mps3`. Non-finite or non-positive
    /// limits and a non-finite start give a profile that holds the start state at constant
    /// velocity (zero where the velocity is not finite); the output is always finite.
    #[must_use]
    pub fn new(start: AxisState, target_mps: f64, max_decel_mps2: f64, max_jerk_mps3: f64) -> Self {
        let usable = [start.position, start.velocity, start.acceleration].iter().all(|v| v.is_finite())
            && max_decel_mps2.is_finite()
            && max_decel_mps2 > 0.0
            && max_jerk_mps3.is_finite()
            && max_jerk_mps3 > 0.0;
        if !usable {
            let position = if start.position.is_finite() { start.position } else { 0.0 };
            let velocity = if start.velocity.is_finite() { start.velocity.max(0.0) } else { 0.0 };
            return Self::hold(AxisState::new(position, velocity, 0.0));
        }
        let v0 = start.velocity.max(0.0);
        let a0 = start.acceleration;
        let target = if target_mps.is_finite() { target_mps.clamp(0.0, v0) } else { 0.0 };
        let to_lose = v0 - target;
        let (j, big_a) = (max_jerk_mps3, max_decel_mps2);

        // Phase times (t1, t2, t3), the peak deceleration a_p and the release jerk.
        let (t1, t2, t3, peak, release_jerk);
        // Speed lost on the ramp from a0 to -A (the mean acceleration times its duration) and on
        // the release from -A to 0.
        let ramp_s = (a0 + big_a).abs() / j;
        let lost_at_limit = -(a0 - big_a) / 2.0 * ramp_s + big_a * big_a / (2.0 * j);
        if lost_at_limit <= to_lose {
            peak = big_a;
            t1 = ramp_s;
            t2 = (to_lose - lost_at_limit) / big_a;
            t3 = big_a / j;
            release_jerk = j;
        } else {
            let a_p = (a0 * a0 / 2.0 + j * to_lose).sqrt();
            if a_p >= -a0 && a_p <= big_a.max(-a0) {
                peak = a_p;
                t1 = (a0 + a_p) / j;
                t2 = 0.0;
                t3 = a_p / j;
                release_jerk = j;
            } else {
                // Already braking harder than the speed to lose allows: release at once.
                peak = (-a0).max(0.0);
                t1 = 0.0;
                t2 = 0.0;
                let release_lose = peak * peak / (2.0 * j);
                if release_lose <= v0 || peak == 0.0 {
                    t3 = peak / j;
                    release_jerk = j;
                } else {
                    // Releasing at the jerk limit would reverse: release just fast enough to stop.
                    t3 = 2.0 * v0 / peak;
                    release_jerk = if t3 > 0.0 { peak / t3 } else { 0.0 };
                }
            }
        }
        let first_jerk = match t1 > 0.0 {
            true if a0 > -peak => -j,
            true => j,
            false => 0.0,
        };
        let first = Phase { start_s: 0.0, state: start, jerk_mps3: first_jerk };
        let mut at_t1 = first.state_at(t1);
        at_t1.acceleration = -peak;
        let second = Phase { start_s: t1, state: at_t1, jerk_mps3: 0.0 };
        let at_t2 = second.state_at(t1 + t2);
        let third = Phase { start_s: t1 + t2, state: at_t2, jerk_mps3: release_jerk };
        let duration_s = t1 + t2 + t3;
        let mut end = third.state_at(duration_s);
        end.acceleration = 0.0;
        end.velocity = end.velocity.max(0.0);
        let profile = Self {
            phases: [first, second, third],
            end,
            duration_s,
            jerk_mps3: if t1 > 0.0 { j.max(release_jerk) } else { release_jerk },
            peak_decel_mps2: peak,
        };
        if [duration_s, end.position, end.velocity].iter().all(|v| v.is_finite()) {
            profile
        } else {
            Self::hold(AxisState::new(start.position, v0, 0.0))
        }
    }

    fn hold(state: AxisState) -> Self {
        let phase = Phase { start_s: 0.0, state, jerk_mps3: 0.0 };
        Self { phases: [phase; 3], end: state, duration_s: 0.0, jerk_mps3: 0.0, peak_decel_mps2: 0.0 }
    }

    /// When the target speed is reached (and the acceleration is back at zero), seconds.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// The largest jerk magnitude used (the limit, unless a release had to be faster).
    #[must_use]
    pub fn jerk_mps3(&self) -> f64 {
        self.jerk_mps3
    }

    /// The peak deceleration, m/s^2 (positive).
    #[must_use]
    pub fn peak_decel_mps2(&self) -> f64 {
        self.peak_decel_mps2
    }

    /// The integral of the squared jerk over the profile, in closed form.
    #[must_use]
    pub fn jerk_squared_integral(&self) -> f64 {
        let [first, _, third] = &self.phases;
        let t1 = self.phases[1].start_s;
        let t3 = self.duration_s - third.start_s;
        first.jerk_mps3.powi(2) * t1 + third.jerk_mps3.powi(2) * t3
    }

    /// Position, velocity and acceleration at `t_s` (before 0 the first phase is extended
    /// backwards, after the end the end speed is held).
    #[must_use]
    pub fn state(&self, t_s: f64) -> AxisState {
        if t_s >= self.duration_s {
            let end = self.end;
            return AxisState::new(end.position + end.velocity * (t_s - self.duration_s), end.velocity, 0.0);
        }
        let phase = self.phases.iter().rev().find(|phase| t_s >= phase.start_s).unwrap_or(&self.phases[0]);
        phase.state_at(t_s)
    }

    /// Position at `t_s`.
    #[must_use]
    pub fn position(&self, t_s: f64) -> f64 {
        self.state(t_s).position
    }

    /// Velocity at `t_s`.
    #[must_use]
    pub fn velocity(&self, t_s: f64) -> f64 {
        self.state(t_s).velocity
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_limits(profile: &BrakingProfile, decel: f64, jerk: f64) {
        let dt = 0.001;
        let mut previous = profile.state(0.0);
        for k in 1..=((profile.duration_s() + 1.0) / dt) as usize {
            let state = profile.state(k as f64 * dt);
            assert!(state.acceleration >= -decel - 1e-9, "{state:?}");
            assert!(((state.acceleration - previous.acceleration) / dt).abs() <= jerk + 1e-6, "{state:?}");
            assert!(state.velocity >= -1e-9);
            previous = state;
        }
    }

    #[test]
    fn trapezoid_reaches_the_limit_and_the_target() {
        let p = BrakingProfile::new(AxisState::new(5.0, 21.7, 0.5), 10.0, 8.0, 9.0);
        let end = p.state(p.duration_s());
        assert!((end.velocity - 10.0).abs() < 1e-9);
        assert_eq!(p.peak_decel_mps2(), 8.0);
        check_limits(&p, 8.0, 9.0);
        // Continuous in position, speed and acceleration at every phase boundary.
        for boundary in [p.phases[1].start_s, p.phases[2].start_s, p.duration_s()] {
            let (a, b) = (p.state(boundary - 1e-9), p.state(boundary + 1e-9));
            assert!((a.position - b.position).abs() < 1e-6 && (a.velocity - b.velocity).abs() < 1e-6);
            assert!((a.acceleration - b.acceleration).abs() < 1e-6, "{a:?} {b:?}");
        }
    }

    #[test]
    fn small_speed_changes_give_a_triangle_below_the_limit() {
        let p = BrakingProfile::new(AxisState::new(0.0, 10.0, 0.0), 9.0, 8.0, 8.0);
        assert!(p.peak_decel_mps2() < 8.0);
        assert!((p.state(p.duration_s()).velocity - 9.0).abs() < 1e-9);
        check_limits(&p, 8.0, 8.0);
        // Hand check: a_p = sqrt(J dv) = sqrt(8), total time 2 a_p / J.
        assert!((p.duration_s() - 2.0 * 8.0_f64.sqrt() / 8.0).abs() < 1e-12);
        assert!((p.jerk_squared_integral() - 64.0 * p.duration_s()).abs() < 1e-9);
    }

    #[test]
    fn a_hard_start_releases_and_never_reverses() {
        let p = BrakingProfile::new(AxisState::new(0.0, 0.5, -9.0), 0.4, 9.0, 9.0);
        assert!(p.state(p.duration_s()).velocity <= 0.4);
        let stop = BrakingProfile::new(AxisState::new(0.0, 0.2, -9.0), 0.0, 9.0, 9.0);
        assert!(stop.jerk_mps3() > 9.0, "the documented faster release");
        for k in 0..200 {
            assert!(stop.velocity(k as f64 * 0.01) >= -1e-9);
        }
    }

    #[test]
    fn a_start_beyond_the_limit_eases_to_it() {
        let p = BrakingProfile::new(AxisState::new(0.0, 30.0, -10.0), 0.0, 8.0, 8.0);
        assert!((p.state(0.25).acceleration + 8.0).abs() < 1e-9);
        assert!(p.state(p.duration_s()).velocity.abs() < 1e-9);
        assert!((p.state(1.0).acceleration + 8.0).abs() < 1e-9);
    }

    #[test]
    fn bad_limits_hold_the_start_speed() {
        let p = BrakingProfile::new(AxisState::new(1.0, 10.0, 0.0), 0.0, f64::NAN, 8.0);
        assert_eq!(p.duration_s(), 0.0);
        assert_eq!(p.velocity(3.0), 10.0);
        let q = BrakingProfile::new(AxisState::new(f64::NAN, f64::INFINITY, 0.0), 0.0, 8.0, 8.0);
        assert!(q.position(1.0).is_finite());
    }
}
