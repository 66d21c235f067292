//! The emergency braking profile, for any start within the limits: continuous in position,
//! speed and acceleration, within the deceleration and jerk limits, never reversing, and at the
//! target speed (or, in the documented case of a start braking too hard to release in time, below
//! it) when it ends.

use proptest::prelude::*;
use trajectory::braking::BrakingProfile;
use trajectory::jmt::AxisState;

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn braking_stays_within_its_limits_and_ends_at_the_target(
        s0 in -1e4f64..1e4, v0 in 0.0f64..40.0, a_fraction in -1.0f64..0.5, target_fraction in 0.0f64..1.0,
        decel in 1.0f64..12.0, jerk in 1.0f64..15.0,
    ) {
        let a0 = a_fraction * decel;
        let target = target_fraction * v0;
        let profile = BrakingProfile::new(AxisState::new(s0, v0, a0), target, decel, jerk);
        // The documented exceptions: a release that cannot avoid undershooting or reversing.
        let undershoots = a0 < 0.0 && a0 * a0 / (2.0 * jerk) > v0 - target;
        let reverses = a0 < 0.0 && a0 * a0 / (2.0 * jerk) > v0;
        let end = profile.state(profile.duration_s());
        if undershoots {
            prop_assert!(end.velocity <= target + 1e-9);
        } else {
            prop_assert!((end.velocity - target).abs() <= 1e-9 * (1.0 + v0), "{end:?} vs {target}");
        }
        if !reverses {
            prop_assert!(profile.jerk_mps3() <= jerk + 1e-12);
        }
        let dt = profile.duration_s().max(0.01) / 500.0;
        let mut previous = profile.state(-dt);
        for k in 0..=600 {
            let state = profile.state(k as f64 * dt);
            prop_assert!(state.position.is_finite() && state.velocity.is_finite());
            prop_assert!(state.velocity >= -1e-9, "{state:?}");
            prop_assert!(state.acceleration >= -decel.max(-a0) - 1e-9);
            // Continuity: no step larger than the limits allow over dt.
            let jerk_bound = profile.jerk_mps3() * dt + 1e-9;
            prop_assert!((state.acceleration - previous.acceleration).abs() <= jerk_bound, "{previous:?} {state:?}");
            prop_assert!((state.velocity - previous.velocity).abs() <= (decel.max(-a0) + a0.abs()) * dt + 1e-9);
            previous = state;
        }
    }
}
