//! Units and angles: wrapping to (-pi, pi] and the conversions used at the edges of the system.
//!
//! Inside the stack everything is SI (metres, seconds, radians); miles per hour and degrees only
//! appear when reading or printing, and are converted here.

use std::f64::consts::{PI, TAU};

/// Metres per second in one mile per hour (1609.344 m / 3600 s).
pub const MPS_PER_MPH: f64 = 1609.344 / 3600.0;

/// Wraps an angle to the half-open interval (-pi, pi].
///
/// Non-finite input is returned unchanged (NaN stays NaN) so that callers can detect it; every
/// finite input lands in the interval, and wrapping is idempotent.
///
/// ```
/// use common::units::wrap_angle;
/// assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
/// assert_eq!(wrap_angle(-std::f64::consts::PI), std::f64::consts::PI);
/// ```
#[must_use]
pub fn wrap_angle(angle_rad: f64) -> f64 {
    if !angle_rad.is_finite() {
        return angle_rad;
    }
    if angle_rad > -PI && angle_rad <= PI {
        return angle_rad;
    }
    // rem_euclid gives [0, 2pi); shift so the result is in [-pi, pi), then flip the -pi end.
    let wrapped = (angle_rad + PI).rem_euclid(TAU) - PI;
    if wrapped <= -PI { wrapped + TAU } else { wrapped }
}

/// The signed smallest difference `a - b` between two angles, in (-pi, pi].
#[must_use]
pub fn angle_diff(a_rad: f64, b_rad: f64) -> f64 {
    wrap_angle(a_rad - b_rad)
}

/// Converts miles per hour to metres per second.
#[must_use]
pub fn mph_to_mps(speed_mph: f64) -> f64 {
    speed_mph * MPS_PER_MPH
}

/// Converts metres per second to miles per hour.
#[must_use]
pub fn mps_to_mph(speed_mps: f64) -> f64 {
    speed_mps / MPS_PER_MPH
}

/// Converts degrees to radians.
#[must_use]
pub fn deg_to_rad(angle_deg: f64) -> f64 {
    angle_deg.to_radians()
}

/// Converts radians to degrees.
#[must_use]
pub fn rad_to_deg(angle_rad: f64) -> f64 {
    angle_rad.to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn wrap_known_values() {
        let check = |input: f64, expected: f64| {
            let got = wrap_angle(input);
            assert!((got - expected).abs() < 1e-12, "wrap({input}) = {got}, expected {expected}");
        };
        check(0.0, 0.0);
        check(PI, PI);
        check(-PI, PI);
        check(TAU, 0.0);
        check(1.5 * PI, -0.5 * PI);
        check(-1.5 * PI, 0.5 * PI);
        check(7.0 * PI, PI);
        assert!(wrap_angle(f64::NAN).is_nan());
    }

    #[test]
    fn speed_conversions_round_trip() {
        assert!((mph_to_mps(50.0) - 22.352).abs() < 1e-9);
        assert!((mps_to_mph(mph_to_mps(37.5)) - 37.5).abs() < 1e-12);
        assert!((rad_to_deg(deg_to_rad(15.0)) - 15.0).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn wrap_lands_in_interval_and_is_idempotent(angle in -1.0e6f64..1.0e6) {
            let wrapped = wrap_angle(angle);
            prop_assert!(wrapped > -PI && wrapped <= PI, "{angle} -> {wrapped}");
            prop_assert_eq!(wrap_angle(wrapped), wrapped);
            // Same direction as the input.
            prop_assert!((wrapped.sin() - angle.sin()).abs() < 1e-6);
            prop_assert!((wrapped.cos() - angle.cos()).abs() < 1e-6);
        }

        #[test]
        fn angle_diff_is_antisymmetric_up_to_pi(a in -10.0f64..10.0, b in -10.0f64..10.0) {
            let forward = angle_diff(a, b);
            let backward = angle_diff(b, a);
            prop_assert!((forward + backward).abs() < 1e-9 || (forward.abs() - PI).abs() < 1e-9);
        }
    }
}
