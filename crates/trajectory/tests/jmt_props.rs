//! Jerk-minimal trajectories: the quintic meets its six boundary conditions to 1e-9 relative
//! (relative to the problem's own scale of position, velocity and acceleration), and bad input is
//! an error.

use proptest::prelude::*;
use trajectory::jmt::{AxisState, Polynomial, PolynomialError, quintic_coefficients};

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn a_quintic_meets_its_six_boundary_conditions(
        s0 in -1e4f64..1e4, v0 in -50.0f64..50.0, a0 in -20.0f64..20.0,
        s1 in -1e4f64..1e4, v1 in -50.0f64..50.0, a1 in -20.0f64..20.0,
        t in 0.05f64..30.0,
    ) {
        let p = Polynomial::quintic(AxisState::new(s0, v0, a0), AxisState::new(s1, v1, a1), t).unwrap();
        // The natural scales of this problem: what each quantity can be built from.
        let position_scale = s0.abs() + s1.abs() + (v0.abs() + v1.abs()) * t + (a0.abs() + a1.abs()) * t * t;
        let velocity_scale = position_scale / t;
        let acceleration_scale = position_scale / (t * t);
        let check = |got: f64, want: f64, scale: f64| (got - want).abs() <= 1e-9 * scale.max(f64::MIN_POSITIVE);
        prop_assert!(check(p.position(0.0), s0, position_scale));
        prop_assert!(check(p.velocity(0.0), v0, velocity_scale));
        prop_assert!(check(p.acceleration(0.0), a0, acceleration_scale));
        prop_assert!(check(p.position(t), s1, position_scale), "{} vs {}", p.position(t), s1);
        prop_assert!(check(p.velocity(t), v1, velocity_scale), "{} vs {}", p.velocity(t), v1);
        prop_assert!(check(p.acceleration(t), a1, acceleration_scale), "{} vs {}", p.acceleration(t), a1);
    }
}

#[test]
fn lesson_cases_and_bad_input() {
    let c = quintic_coefficients([0.0, 10.0, 0.0], [20.0, 15.0, 20.0], 2.0).unwrap();
    let want = [0.0, 10.0, 0.0, 0.0, -0.625, 0.3125];
    assert!(c.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12), "{c:?}");
    let c = quintic_coefficients([5.0, 10.0, 2.0], [-30.0, -20.0, -4.0], 5.0).unwrap();
    let want = [5.0, 10.0, 1.0, -3.0, 0.64, -0.0432];
    assert!(c.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12), "{c:?}");
    assert_eq!(quintic_coefficients([0.0; 3], [1.0; 3], 0.0), Err(PolynomialError::BadDuration(0.0)));
    assert_eq!(quintic_coefficients([0.0; 3], [1.0; 3], -2.0), Err(PolynomialError::BadDuration(-2.0)));
    assert!(matches!(quintic_coefficients([0.0; 3], [1.0; 3], f64::NAN), Err(PolynomialError::BadDuration(_))));
    assert_eq!(quintic_coefficients([f64::NAN, 0.0, 0.0], [1.0; 3], 1.0), Err(PolynomialError::NotFinite));
}
