//! Jerk-minimal trajectories (JMT): the quintic between two full states and the quartic for
//! velocity keeping, from `common::polynomial`, plus what the planners need on top: the closed-form
//! integral of the squared jerk and [`ExtendedPolynomial`], a polynomial held at constant velocity
//! after its duration.
//!
//! Read next: [`crate::ptg`] (the lesson's sampling search) and [`crate::frenet_planner`].

pub use common::polynomial::{AxisState, Polynomial, PolynomialError};
use serde::{Deserialize, Serialize};

/// The coefficients `[a0, ..., a5]` of the jerk-minimal quintic from `start` to `end`, each given
/// as `[position, velocity, acceleration]`, over `duration_s`.
///
/// ```
/// use trajectory::jmt::quintic_coefficients;
/// let c = quintic_coefficients([0.0, 10.0, 0.0], [10.0, 10.0, 0.0], 1.0).unwrap();
/// assert!((c[1] - 10.0).abs() < 1e-12);
/// ```
pub fn quintic_coefficients(start: [f64; 3], end: [f64; 3], duration_s: f64) -> Result<[f64; 6], PolynomialError> {
    let polynomial = Polynomial::quintic(
        AxisState::new(start[0], start[1], start[2]),
        AxisState::new(end[0], end[1], end[2]),
        duration_s,
    )?;
    Ok(polynomial.coefficients)
}

/// The integral of the squared jerk over `[0, duration_s]` of the polynomial, in closed form.
#[must_use]
pub fn jerk_squared_integral(polynomial: &Polynomial) -> f64 {
    let c = &polynomial.coefficients;
    let t = polynomial.duration_s;
    let (a, b, q) = (6.0 * c[3], 24.0 * c[4], 60.0 * c[5]);
    let (t2, t3) = (t * t, t * t * t);
    a * a * t + a * b * t2 + (b * b + 2.0 * a * q) * t3 / 3.0 + b * q * t3 * t / 2.0 + q * q * t3 * t2 / 5.0
}

/// A polynomial on `[0, duration_s]`, continued at its end velocity with zero acceleration after
/// (the planners' targets all end with zero acceleration, so this is C2 there). Before 0 the
/// polynomial itself is used. A delayed one holds its start position for `delay_s` first (a
/// lateral move that waits until the car rolls: from standstill no time-parameterised lateral
/// move is drivable, its curvature grows without bound as the speed goes to zero).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ExtendedPolynomial {
    /// The polynomial; its `duration_s` is where the extension starts.
    pub polynomial: Polynomial,
    /// Time the start position is held before the polynomial begins, seconds.
    #[serde(default)]
    pub delay_s: f64,
}

impl ExtendedPolynomial {
    /// Wraps a polynomial.
    #[must_use]
    pub const fn new(polynomial: Polynomial) -> Self {
        Self { polynomial, delay_s: 0.0 }
    }

    /// Holds the polynomial's start position for `delay_s` (negative or NaN: 0), then follows
    /// it; meant for polynomials that start at rest (zero velocity and acceleration).
    #[must_use]
    pub fn delayed(polynomial: Polynomial, delay_s: f64) -> Self {
        Self { polynomial, delay_s: if delay_s > 0.0 { delay_s } else { 0.0 } }
    }

    /// The delay plus the duration of the polynomial part (where the extension starts), seconds.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.delay_s + self.polynomial.duration_s
    }

    /// Position where the polynomial part ends.
    #[must_use]
    pub fn end_position(&self) -> f64 {
        self.polynomial.position(self.polynomial.duration_s)
    }

    /// Position at `t_s`.
    #[must_use]
    pub fn position(&self, t_s: f64) -> f64 {
        let Some(t_s) = self.local(t_s) else { return self.polynomial.position(0.0) };
        let end = self.polynomial.duration_s;
        if t_s <= end {
            self.polynomial.position(t_s)
        } else {
            self.polynomial.position(end) + self.polynomial.velocity(end) * (t_s - end)
        }
    }

    /// Velocity at `t_s`.
    #[must_use]
    pub fn velocity(&self, t_s: f64) -> f64 {
        let Some(t_s) = self.local(t_s) else { return 0.0 };
        self.polynomial.velocity(t_s.min(self.polynomial.duration_s))
    }

    /// Position, velocity and acceleration at `t_s`.
    #[must_use]
    pub fn state(&self, t_s: f64) -> AxisState {
        let Some(t_s) = self.local(t_s) else { return AxisState::new(self.polynomial.position(0.0), 0.0, 0.0) };
        let end = self.polynomial.duration_s;
        if t_s <= end {
            self.polynomial.state(t_s)
        } else {
            AxisState::new(self.position(t_s), self.polynomial.velocity(end), 0.0)
        }
    }

    /// The polynomial's own time for `t_s`, `None` while a delay holds.
    fn local(&self, t_s: f64) -> Option<f64> {
        if self.delay_s > 0.0 && t_s < self.delay_s { None } else { Some(t_s - self.delay_s) }
    }

    /// The same motion shifted by `offset_m` in position.
    #[must_use]
    pub fn shifted(mut self, offset_m: f64) -> Self {
        self.polynomial.coefficients[0] += offset_m;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jerk_integral_matches_numerical_quadrature() {
        let p = Polynomial::quintic(AxisState::new(1.0, 3.0, -1.0), AxisState::new(40.0, 12.0, 2.0), 3.5).unwrap();
        let steps = 20_000;
        let h = p.duration_s / steps as f64;
        // Simpson's rule is exact for the degree-4 integrand.
        let mut sum = 0.0;
        for i in 0..=steps {
            let weight = if i == 0 || i == steps {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            sum += weight * p.jerk(i as f64 * h).powi(2);
        }
        let numeric = sum * h / 3.0;
        let closed = jerk_squared_integral(&p);
        assert!((numeric - closed).abs() <= 1e-9 * closed.abs().max(1.0), "{numeric} vs {closed}");
    }

    #[test]
    fn extension_holds_the_end_velocity() {
        let p = Polynomial::quartic(AxisState::new(0.0, 5.0, 0.0), 10.0, 0.0, 2.0).unwrap();
        let e = ExtendedPolynomial::new(p);
        let end = p.position(2.0);
        assert!((e.position(3.0) - (end + 10.0)).abs() < 1e-9);
        assert!((e.velocity(7.0) - 10.0).abs() < 1e-9);
        assert_eq!(e.state(5.0).acceleration, 0.0);
        assert!((e.shifted(-3.0).position(1.0) - (p.position(1.0) - 3.0)).abs() < 1e-12);
    }

    #[test]
    fn a_delayed_polynomial_holds_then_follows() {
        let p = Polynomial::quintic(AxisState::new(6.0, 0.0, 0.0), AxisState::new(2.0, 0.0, 0.0), 4.0).unwrap();
        let e = ExtendedPolynomial::delayed(p, 1.5);
        assert_eq!(e.duration_s(), 5.5);
        assert_eq!(e.position(-0.02), 6.0);
        assert_eq!(e.state(1.0), AxisState::new(6.0, 0.0, 0.0));
        assert!((e.position(3.5) - p.position(2.0)).abs() < 1e-12);
        assert!((e.velocity(3.5) - p.velocity(2.0)).abs() < 1e-12);
        assert_eq!(e.end_position(), p.position(4.0));
        assert!((e.position(9.0) - 2.0).abs() < 1e-9);
        assert_eq!(ExtendedPolynomial::delayed(p, f64::NAN).delay_s, 0.0);
    }
}
