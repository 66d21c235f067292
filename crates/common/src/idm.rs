//! The Intelligent Driver Model (Treiber, Hennecke and Helbing 2000), the one car-following law
//! of the stack: the simulated traffic on the highway and at the junction, and the ego's speed
//! profile along a path (`trajectory::speed_profile`), all accelerate with [`Idm::accel`].
//!
//! `a = a_max (1 - (v / v0)^delta - (s* / s)^2)`, `s* = s0 + max(0, v T + v dv / (2 sqrt(a_max b)))`,
//! with `dv` the closing speed on the leader and `s` the bumper-to-bumper gap. Two guards keep it
//! finite: a desired speed at or below [`Idm::LOWEST_DESIRED_MPS`] means "stop" (free term -1,
//! braking at `a_max`), and the gap is floored at [`Idm::LOWEST_GAP_M`]. The result is not clamped:
//! each user bounds it by its vehicle's limits.

/// The model's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Idm {
    /// Maximum acceleration `a_max`, m/s^2.
    pub max_accel_mps2: f64,
    /// Comfortable deceleration `b`, m/s^2.
    pub comfortable_decel_mps2: f64,
    /// Minimum gap `s0`, metres.
    pub min_gap_m: f64,
    /// Desired time gap `T`, seconds.
    pub time_gap_s: f64,
    /// Acceleration exponent `delta`.
    pub exponent: f64,
}

/// What the vehicle follows: a leader or a standing obstacle (closing speed = own speed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdmLeader {
    /// Bumper-to-bumper gap, metres.
    pub gap_m: f64,
    /// Own speed minus the leader's, m/s.
    pub closing_mps: f64,
}

impl Idm {
    /// A desired speed at or below this means "stop", m/s.
    pub const LOWEST_DESIRED_MPS: f64 = 0.1;
    /// Gaps are floored at this, metres.
    pub const LOWEST_GAP_M: f64 = 0.1;

    /// The free-road term `a_max (1 - (v / v0)^delta)` (`-a_max` for a desire to stop), m/s^2.
    #[must_use]
    pub fn free_accel(&self, speed_mps: f64, desired_speed_mps: f64) -> f64 {
        let free = if desired_speed_mps > Self::LOWEST_DESIRED_MPS {
            1.0 - (speed_mps / desired_speed_mps).powf(self.exponent)
        } else {
            -1.0
        };
        self.max_accel_mps2 * free
    }

    /// The acceleration at `speed_mps` wanting `desired_speed_mps`, behind `leader` if any, m/s^2.
    #[must_use]
    pub fn accel(&self, speed_mps: f64, desired_speed_mps: f64, leader: Option<IdmLeader>) -> f64 {
        let (a, b) = (self.max_accel_mps2, self.comfortable_decel_mps2);
        let free = if desired_speed_mps > Self::LOWEST_DESIRED_MPS {
            1.0 - (speed_mps / desired_speed_mps).powf(self.exponent)
        } else {
            -1.0
        };
        let interaction = leader.map_or(0.0, |leader| {
            let desired_gap_m = self.min_gap_m
                + (speed_mps * self.time_gap_s + speed_mps * leader.closing_mps / (2.0 * (a * b).sqrt())).max(0.0);
            (desired_gap_m / leader.gap_m.max(Self::LOWEST_GAP_M)).powi(2)
        });
        a * (free - interaction)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HIGHWAY: Idm =
        Idm { max_accel_mps2: 1.0, comfortable_decel_mps2: 1.5, min_gap_m: 2.0, time_gap_s: 1.5, exponent: 4.0 };

    #[test]
    fn free_road_equilibrium_and_standstill() {
        assert!((HIGHWAY.accel(0.0, 20.0, None) - 1.0).abs() < 1e-12);
        assert!(HIGHWAY.accel(20.0, 20.0, None).abs() < 1e-12);
        assert_eq!(HIGHWAY.accel(5.0, 0.0, None), -1.0, "a desire to stop brakes at a_max");
        assert_eq!(HIGHWAY.free_accel(10.0, 20.0), HIGHWAY.accel(10.0, 20.0, None));
    }

    #[test]
    fn a_close_leader_brakes_and_a_zero_gap_stays_finite() {
        let close = HIGHWAY.accel(20.0, 20.0, Some(IdmLeader { gap_m: 5.0, closing_mps: 10.0 }));
        assert!(close < -5.0, "{close}");
        let touching = HIGHWAY.accel(1.0, 20.0, Some(IdmLeader { gap_m: 0.0, closing_mps: 1.0 }));
        assert!(touching.is_finite() && touching < -100.0, "{touching}");
        // At the equilibrium gap s0 + vT behind an equally fast leader, only the free term is left
        // minus one: a = a_max (1 - (v/v0)^4 - 1).
        let v = 10.0;
        let at_equilibrium = HIGHWAY.accel(v, 20.0, Some(IdmLeader { gap_m: 2.0 + v * 1.5, closing_mps: 0.0 }));
        assert!((at_equilibrium - (HIGHWAY.free_accel(v, 20.0) - 1.0)).abs() < 1e-12);
    }
}
