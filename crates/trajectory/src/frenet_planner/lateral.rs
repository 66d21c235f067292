//! A candidate's lateral motion: a quintic in time (the lattice's at speed), or below the low
//! speed a quintic in the distance travelled along the road (Werling et al.'s low-speed mode).
//! A lateral move parameterised by time is not drivable from a standstill: its curvature
//! `d'' / s'^2` grows without bound as the speed goes to zero, so a pull-out had to wait until
//! the car rolled and then needed 15 m to a standing vehicle ahead (stopped-vehicle seeds 176,
//! 183, 411 stood 11 m behind it for the rest of the run). Along the distance the path's shape,
//! and with it its curvature, no longer depends on how fast the car rolls.
//!
//! Read next: `lattice.rs` (which candidates use which).

use super::lattice::LongitudinalPath;
use crate::jmt::{AxisState, ExtendedPolynomial, Polynomial};

/// A lateral motion `d` of a candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum LateralPath {
    /// `d(t)`: a quintic in time, held at its end velocity after it (possibly delayed).
    Time(ExtendedPolynomial),
    /// `d(s)`: a quintic in the distance travelled, held at its end after it.
    Distance(DistancePath),
}

/// `d` as a quintic in the distance travelled along the road since `s0_m`; the polynomial's
/// `duration_s` is the length of the move in metres, and it ends at rest sideways.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct DistancePath {
    pub(super) polynomial: Polynomial,
    pub(super) s0_m: f64,
}

impl DistancePath {
    /// The lateral state (in time) when the longitudinal state is `s`: the chain rule,
    /// `d' = q' s'` and `d'' = q'' s'^2 + q' s''`.
    #[must_use]
    pub(super) fn state_at(&self, s: AxisState) -> AxisState {
        let length_m = self.polynomial.duration_s;
        let travelled_m = s.position - self.s0_m;
        if travelled_m >= length_m {
            return AxisState::new(self.polynomial.position(length_m), 0.0, 0.0);
        }
        let q = self.polynomial.state(travelled_m.max(0.0));
        AxisState::new(
            q.position,
            q.velocity * s.velocity,
            q.acceleration * s.velocity * s.velocity + q.velocity * s.acceleration,
        )
    }

    /// The same path for a plan whose road coordinate is `shift_m` ahead of this one's.
    #[must_use]
    pub(super) fn shifted(mut self, shift_m: f64) -> Self {
        self.s0_m += shift_m;
        self
    }

    /// The distance still to travel at road coordinate `s_m`, metres (0 once done).
    #[must_use]
    pub(super) fn left_m(&self, s_m: f64) -> f64 {
        (self.polynomial.duration_s - (s_m - self.s0_m)).max(0.0)
    }
}

impl LateralPath {
    /// Position at `t_s` along the longitudinal motion `s`.
    #[must_use]
    pub(super) fn position(&self, t_s: f64, s: &LongitudinalPath) -> f64 {
        match self {
            Self::Time(path) => path.position(t_s),
            Self::Distance(path) => path.state_at(s.state(t_s)).position,
        }
    }

    /// Velocity at `t_s` along `s`.
    #[must_use]
    pub(super) fn velocity(&self, t_s: f64, s: &LongitudinalPath) -> f64 {
        match self {
            Self::Time(path) => path.velocity(t_s),
            Self::Distance(path) => path.state_at(s.state(t_s)).velocity,
        }
    }

    /// Position, velocity and acceleration at `t_s` along `s`.
    #[must_use]
    pub(super) fn state(&self, t_s: f64, s: &LongitudinalPath) -> AxisState {
        match self {
            Self::Time(path) => path.state(t_s),
            Self::Distance(path) => path.state_at(s.state(t_s)),
        }
    }

    /// Where the move ends.
    #[must_use]
    pub(super) fn end_position(&self) -> f64 {
        match self {
            Self::Time(path) => path.end_position(),
            Self::Distance(path) => path.polynomial.position(path.polynomial.duration_s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_distance_path_follows_the_chain_rule_and_rests_at_its_end() {
        let polynomial = Polynomial::quintic(AxisState::new(6.0, 0.0, 0.0), AxisState::new(10.0, 0.0, 0.0), 12.0)
            .expect("a valid quintic");
        let path = DistancePath { polynomial, s0_m: 100.0 };
        // At rest nothing moves sideways, whatever the shape.
        assert_eq!(path.state_at(AxisState::new(100.0, 0.0, 0.0)), AxisState::new(6.0, 0.0, 0.0));
        // Half-way at 4 m/s: d' = q'(6) * 4, and d'' = q''(6) * 16 + q'(6) * 1.
        let q = polynomial.state(6.0);
        let state = path.state_at(AxisState::new(106.0, 4.0, 1.0));
        assert!((state.velocity - 4.0 * q.velocity).abs() < 1e-12);
        assert!((state.acceleration - (16.0 * q.acceleration + q.velocity)).abs() < 1e-12);
        // Past its end it holds the end at rest, and a shifted copy is the same path further on.
        assert_eq!(path.state_at(AxisState::new(130.0, 5.0, 0.0)), AxisState::new(10.0, 0.0, 0.0));
        assert_eq!(path.shifted(50.0).state_at(AxisState::new(156.0, 4.0, 1.0)), state);
        assert_eq!(path.left_m(106.0), 6.0);
    }
}
