//! Jerk-minimal polynomials in time: the quintic between two full states (position, velocity,
//! acceleration) and the quartic for velocity keeping (end position free).
//!
//! Used by trajectory (the Frenet planner and PTG), prediction (lane-change process models) and
//! behavior (rough trajectories). Closed-form solutions of the boundary-value problems
//! (Takahashi et al. 1989; Werling et al. 2010).

use serde::{Deserialize, Serialize};

/// Position, velocity and acceleration along one axis.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct AxisState {
    /// Position, metres.
    pub position: f64,
    /// Velocity, m/s.
    pub velocity: f64,
    /// Acceleration, m/s^2.
    pub acceleration: f64,
}

impl AxisState {
    /// A state from its three components.
    #[must_use]
    pub const fn new(position: f64, velocity: f64, acceleration: f64) -> Self {
        Self { position, velocity, acceleration }
    }

    fn is_finite(&self) -> bool {
        self.position.is_finite() && self.velocity.is_finite() && self.acceleration.is_finite()
    }
}

/// Why a polynomial could not be built.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PolynomialError {
    /// The duration is zero, negative or not finite.
    #[error("duration must be positive and finite, got {0} s")]
    BadDuration(f64),
    /// A boundary condition is NaN or infinite.
    #[error("boundary conditions must be finite")]
    NotFinite,
}

/// A polynomial of degree at most 5 in time: `c0 + c1 t + ... + c5 t^5`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Polynomial {
    /// Coefficients, lowest degree first.
    pub coefficients: [f64; 6],
    /// The duration the polynomial was solved for, seconds.
    pub duration_s: f64,
}

impl Polynomial {
    /// The jerk-minimal quintic from `start` to `end` in `duration_s`.
    ///
    /// ```
    /// use common::polynomial::{AxisState, Polynomial};
    /// let p = Polynomial::quintic(AxisState::new(0.0, 10.0, 0.0), AxisState::new(10.0, 10.0, 0.0), 1.0).unwrap();
    /// assert!((p.position(0.5) - 5.0).abs() < 1e-12);
    /// ```
    pub fn quintic(start: AxisState, end: AxisState, duration_s: f64) -> Result<Self, PolynomialError> {
        check(start, end, duration_s)?;
        let t = duration_s;
        let (t2, t3) = (t * t, t * t * t);
        let delta_position = end.position - (start.position + start.velocity * t + 0.5 * start.acceleration * t2);
        let delta_velocity = end.velocity - (start.velocity + start.acceleration * t);
        let delta_acceleration = end.acceleration - start.acceleration;
        let c3 = (10.0 * delta_position - 4.0 * delta_velocity * t + 0.5 * delta_acceleration * t2) / t3;
        let c4 = (-15.0 * delta_position + 7.0 * delta_velocity * t - delta_acceleration * t2) / (t3 * t);
        let c5 = (6.0 * delta_position - 3.0 * delta_velocity * t + 0.5 * delta_acceleration * t2) / (t3 * t2);
        Ok(Self { coefficients: [start.position, start.velocity, 0.5 * start.acceleration, c3, c4, c5], duration_s })
    }

    /// The jerk-minimal quartic reaching `end_velocity` and `end_acceleration` at `duration_s`
    /// with the end position free (velocity keeping).
    pub fn quartic(
        start: AxisState,
        end_velocity: f64,
        end_acceleration: f64,
        duration_s: f64,
    ) -> Result<Self, PolynomialError> {
        check(start, AxisState::new(0.0, end_velocity, end_acceleration), duration_s)?;
        let t = duration_s;
        let delta_velocity = end_velocity - (start.velocity + start.acceleration * t);
        let delta_acceleration = end_acceleration - start.acceleration;
        let c3 = (3.0 * delta_velocity - delta_acceleration * t) / (3.0 * t * t);
        let c4 = (delta_acceleration * t - 2.0 * delta_velocity) / (4.0 * t * t * t);
        Ok(Self { coefficients: [start.position, start.velocity, 0.5 * start.acceleration, c3, c4, 0.0], duration_s })
    }

    /// Position at time `t_s`.
    #[must_use]
    pub fn position(&self, t_s: f64) -> f64 {
        let c = &self.coefficients;
        c[0] + t_s * (c[1] + t_s * (c[2] + t_s * (c[3] + t_s * (c[4] + t_s * c[5]))))
    }

    /// First derivative at `t_s`.
    #[must_use]
    pub fn velocity(&self, t_s: f64) -> f64 {
        let c = &self.coefficients;
        c[1] + t_s * (2.0 * c[2] + t_s * (3.0 * c[3] + t_s * (4.0 * c[4] + t_s * 5.0 * c[5])))
    }

    /// Second derivative at `t_s`.
    #[must_use]
    pub fn acceleration(&self, t_s: f64) -> f64 {
        let c = &self.coefficients;
        2.0 * c[2] + t_s * (6.0 * c[3] + t_s * (12.0 * c[4] + t_s * 20.0 * c[5]))
    }

    /// Third derivative (jerk) at `t_s`.
    #[must_use]
    pub fn jerk(&self, t_s: f64) -> f64 {
        let c = &self.coefficients;
        6.0 * c[3] + t_s * (24.0 * c[4] + t_s * 60.0 * c[5])
    }

    /// The full state at `t_s`.
    #[must_use]
    pub fn state(&self, t_s: f64) -> AxisState {
        AxisState::new(self.position(t_s), self.velocity(t_s), self.acceleration(t_s))
    }
}

fn check(start: AxisState, end: AxisState, duration_s: f64) -> Result<(), PolynomialError> {
    if !(duration_s.is_finite() && duration_s > 0.0) {
        return Err(PolynomialError::BadDuration(duration_s));
    }
    if !(start.is_finite() && end.is_finite()) {
        return Err(PolynomialError::NotFinite);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
    }

    #[test]
    fn lesson_example_and_errors() {
        // The JMT lesson's first test case: start [0, 10, 0], end [10, 10, 0], T = 1 -> [0, 10, 0, 0, 0, 0].
        let p = Polynomial::quintic(AxisState::new(0.0, 10.0, 0.0), AxisState::new(10.0, 10.0, 0.0), 1.0).unwrap();
        for (got, want) in p.coefficients.iter().zip([0.0, 10.0, 0.0, 0.0, 0.0, 0.0]) {
            assert!(close(*got, want));
        }
        // Second case: [0, 10, 0] -> [20, 15, 20], T = 2 -> [0, 10, 0, 0, 0, 0] lesson answer
        // [0.0, 10.0, 0.0, 0.0, -0.625, 0.3125].
        let p = Polynomial::quintic(AxisState::new(0.0, 10.0, 0.0), AxisState::new(20.0, 15.0, 20.0), 2.0).unwrap();
        for (got, want) in p.coefficients.iter().zip([0.0, 10.0, 0.0, 0.0, -0.625, 0.3125]) {
            assert!(close(*got, want), "{:?}", p.coefficients);
        }
        assert_eq!(
            Polynomial::quintic(AxisState::default(), AxisState::default(), 0.0),
            Err(PolynomialError::BadDuration(0.0))
        );
        assert_eq!(
            Polynomial::quartic(AxisState::new(f64::NAN, 0.0, 0.0), 1.0, 0.0, 1.0),
            Err(PolynomialError::NotFinite)
        );
    }

    proptest! {
        #[test]
        fn quintic_meets_its_six_boundary_conditions(
            s0 in -100.0f64..100.0, v0 in -30.0f64..30.0, a0 in -10.0f64..10.0,
            s1 in -100.0f64..100.0, v1 in -30.0f64..30.0, a1 in -10.0f64..10.0, t in 0.1f64..20.0,
        ) {
            let start = AxisState::new(s0, v0, a0);
            let end = AxisState::new(s1, v1, a1);
            let p = Polynomial::quintic(start, end, t).unwrap();
            let tolerance = |x: f64| 1e-9 * (1.0 + x.abs()) * (1.0 + t.powi(2));
            prop_assert!((p.position(0.0) - s0).abs() <= tolerance(s0));
            prop_assert!((p.velocity(0.0) - v0).abs() <= tolerance(v0));
            prop_assert!((p.acceleration(0.0) - a0).abs() <= tolerance(a0));
            prop_assert!((p.position(t) - s1).abs() <= tolerance(s1.abs() + s0.abs() + 30.0 * t + 10.0 * t * t));
            prop_assert!((p.velocity(t) - v1).abs() <= tolerance(v1.abs() + 30.0 + 10.0 * t));
            prop_assert!((p.acceleration(t) - a1).abs() <= tolerance(a1.abs() + 10.0));
        }

        #[test]
        fn quartic_reaches_the_end_velocity(v0 in -30.0f64..30.0, a0 in -5.0f64..5.0, v1 in 0.0f64..30.0, t in 0.5f64..10.0) {
            let p = Polynomial::quartic(AxisState::new(5.0, v0, a0), v1, 0.0, t).unwrap();
            prop_assert!((p.velocity(t) - v1).abs() < 1e-8 * (1.0 + v1.abs() + v0.abs()));
            prop_assert!(p.acceleration(t).abs() < 1e-8 * (1.0 + a0.abs() + v0.abs()));
        }
    }
}
