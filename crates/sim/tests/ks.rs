//! The KS model against the CommonRoad checker's own integration (steps printed by
//! `tools/commonroad-judge/ks_reference.py`: scipy odeint on vehiclemodels' `vehicle_dynamics_ks`,
//! BMW 320i, 0.1 s), closed forms, and properties for any inputs.

use commonroad::VehicleType;
use proptest::prelude::*;
use sim::ks::{KsInput, KsState, input_admissible, step_ks};

fn bmw() -> commonroad::VehicleParameters {
    VehicleType::Bmw320i.parameters()
}

fn state(values: [f64; 5]) -> KsState {
    KsState {
        x_m: values[0],
        y_m: values[1],
        steering_angle_rad: values[2],
        velocity_mps: values[3],
        orientation_rad: values[4],
    }
}

fn values(state: KsState) -> [f64; 5] {
    [state.x_m, state.y_m, state.steering_angle_rad, state.velocity_mps, state.orientation_rad]
}

/// (state, input, the checker's next state), from `ks_reference.py`.
const REFERENCE: [([f64; 5], [f64; 2], [f64; 5]); 10] = [
    ([0.0, 0.0, 0.0, 10.0, 0.0], [0.0, 2.0], [1.0100000001490117, 0.0, 0.0, 10.2, 0.0]),
    (
        [1.0, 2.0, 0.1, 15.0, 0.5],
        [0.2, -3.0],
        [2.2804378708555144, 2.7516387458204945, 0.12000000000000006, 14.700000000000006, 0.563579883373997],
    ),
    (
        [0.0, 0.0, 1.05, 3.0, -1.0],
        [0.4, 1.0],
        [0.1905790796892694, -0.23738850819098978, 1.0660000070102607, 3.100000000000001, -0.7875288305993451],
    ),
    (
        [0.0, 0.0, -0.3, 7.0, 2.0],
        [-0.4, 8.0],
        [-0.27620077551569305, 0.6862209816688287, -0.34, 7.800000000000002, 1.9047814119344346],
    ),
    ([0.0, 0.0, 0.0, 7.0, 0.0], [0.0, 11.0], [0.7548289675446261, 0.0, 0.0, 8.087583345457862, 0.0]),
    (
        [5.0, -5.0, 0.02, 30.0, 3.0],
        [0.05, 6.0],
        [2.0111165733820817, -4.612501568257211, 0.025, 30.279261880344723, 3.026304838780107],
    ),
    (
        [0.0, 0.0, 0.0, 0.3, 0.0],
        [0.1, -11.5],
        [-0.027500000922398286, 1.247114415951826e-06, 0.010000000000000002, -0.85, -9.049439722857365e-05],
    ),
    ([0.0, 0.0, 0.0, 50.7, 0.0], [0.0, 4.0], [5.0769861826981115, 0.0, 0.0, 50.800000311254514, 0.0]),
    (
        [0.0, 0.0, -1.0, 2.0, 0.3],
        [-0.4, 0.0],
        [0.19424340117225272, 0.04707812277540133, -1.0400000000000005, 2.0, 0.17367362251140844],
    ),
    (
        [0.0, 0.0, 0.2, 8.0, 1.0],
        [-0.3, 0.5],
        [0.41313745029621246, 0.687852944148764, 0.16999999999999996, 8.050000000000002, 1.0582332379191957],
    ),
];

#[test]
fn one_step_matches_the_checkers_odeint_within_a_micrometre() {
    let params = bmw();
    for (from, [rate, accel], expected) in REFERENCE {
        let input = KsInput { steering_rate_radps: rate, acceleration_mps2: accel };
        assert!(input_admissible(&state(from), input, &params), "{from:?} {input:?}");
        let got = values(step_ks(state(from), input, 0.1, &params));
        for (i, (g, e)) in got.iter().zip(expected).enumerate() {
            // odeint's own error (rtol ~1.5e-8) is part of the difference.
            assert!((g - e).abs() < 1e-6, "{from:?} {input:?}: component {i}: {g} vs {e}");
        }
    }
}

#[test]
fn the_checker_rejects_inputs_outside_the_friction_circle() {
    let params = bmw();
    let turning = state([0.0, 0.0, -0.3, 7.0, 2.0]);
    assert!(!input_admissible(&turning, KsInput { steering_rate_radps: -0.4, acceleration_mps2: 11.5 }, &params));
    let fast = state([0.0, 0.0, 0.05, 50.7, 0.0]);
    assert!(!input_admissible(&fast, KsInput { steering_rate_radps: 0.0, acceleration_mps2: 4.0 }, &params));
    assert!(!input_admissible(&fast, KsInput { steering_rate_radps: 0.5, acceleration_mps2: 0.0 }, &params));
}

#[test]
fn straight_line_acceleration_follows_the_closed_form() {
    let params = bmw();
    let mut current = state([0.0, 0.0, 0.0, 2.0, 0.0]);
    let accel_mps2 = 3.0;
    for _ in 0..10 {
        current = step_ks(current, KsInput { steering_rate_radps: 0.0, acceleration_mps2: accel_mps2 }, 0.1, &params);
    }
    // One second: v = 2 + 3 = 5 (below v_switch), x = 2 + 1.5.
    assert!((current.velocity_mps - 5.0).abs() < 1e-12);
    assert!((current.x_m - 3.5).abs() < 1e-12 && current.y_m.abs() < 1e-12);
}

#[test]
fn above_the_switching_velocity_the_power_limit_holds() {
    let params = bmw();
    let power = params.acceleration_max_mps2 * params.switching_velocity_mps;
    let v0 = 20.0;
    let next = step_ks(
        state([0.0, 0.0, 0.0, v0, 0.0]),
        KsInput { steering_rate_radps: 0.0, acceleration_mps2: 11.5 },
        1.0,
        &params,
    );
    let expected_v = (v0 * v0 + 2.0 * power).sqrt();
    assert!((next.velocity_mps - expected_v).abs() < 1e-12);
    // x = ∫ v dt = ((v0² + 2Pt)^{3/2} - v0³) / (3P).
    let expected_x = (expected_v.powi(3) - v0.powi(3)) / (3.0 * power);
    assert!((next.x_m - expected_x).abs() < 1e-9, "{} vs {expected_x}", next.x_m);
}

#[test]
fn constant_steering_drives_a_circle_about_the_rear_axle_centre() {
    let params = bmw();
    let delta: f64 = 0.1;
    let radius_m = params.wheelbase_m() / delta.tan();
    let speed_mps = 5.0;
    let mut current = state([0.0, 0.0, delta, speed_mps, 0.0]);
    let steps = 50;
    for _ in 0..steps {
        current = step_ks(current, KsInput::default(), 0.1, &params);
    }
    let angle = speed_mps * f64::from(steps) * 0.1 / radius_m;
    assert!((current.orientation_rad - angle).abs() < 1e-12);
    assert!((current.x_m - radius_m * angle.sin()).abs() < 1e-9, "{current:?}");
    assert!((current.y_m - radius_m * (1.0 - angle.cos())).abs() < 1e-9, "{current:?}");
}

#[test]
fn the_centre_is_b_ahead_of_the_rear_axle_and_back() {
    let params = bmw();
    let ks = KsState::from_centre([10.0, 5.0], 0.1, 3.0, 0.5, &params);
    let [x, y] = ks.centre(&params);
    assert!((x - 10.0).abs() < 1e-12 && (y - 5.0).abs() < 1e-12);
    assert!((10.0 - ks.x_m - params.cog_to_rear_axle_m * 0.5f64.cos()).abs() < 1e-12);
    let solution = ks.to_solution(7, &params);
    assert_eq!(solution.time_step, 7);
    assert_eq!(KsState::from_solution(&solution, &params), ks);
}

#[test]
fn bad_steps_leave_the_state_alone() {
    let params = bmw();
    let start = state([1.0, 2.0, 0.1, 3.0, 0.4]);
    let input = KsInput { steering_rate_radps: 0.1, acceleration_mps2: 1.0 };
    assert_eq!(step_ks(start, input, -0.1, &params), start);
    assert_eq!(step_ks(start, input, f64::NAN, &params), start);
    let broken = state([f64::NAN, 0.0, 0.0, 1.0, 0.0]);
    assert!(step_ks(broken, input, 0.1, &params).x_m.is_nan());
    let nan_input = KsInput { steering_rate_radps: f64::NAN, acceleration_mps2: f64::INFINITY };
    let next = step_ks(start, nan_input, 0.1, &params);
    assert!(values(next).iter().all(|v| v.is_finite()));
}

proptest! {
    /// Whatever the inputs, the steering angle and speed stay within their limits.
    #[test]
    fn limits_hold_for_any_inputs(
        delta0 in -1.0f64..1.0,
        v0 in -10.0f64..50.0,
        inputs in prop::collection::vec((-2.0f64..2.0, -30.0f64..30.0), 1..60),
        dt_s in 0.01f64..0.5,
    ) {
        let params = bmw();
        let mut current = state([0.0, 0.0, delta0, v0, 0.0]);
        for (rate, accel) in inputs {
            current = step_ks(current, KsInput { steering_rate_radps: rate, acceleration_mps2: accel }, dt_s, &params);
            prop_assert!(current.steering_angle_rad.abs() <= params.steering_angle_max_rad + 1e-12);
            prop_assert!(current.velocity_mps <= params.velocity_max_mps + 1e-12);
            prop_assert!(current.velocity_mps >= params.velocity_min_mps - 1e-12);
            prop_assert!(values(current).iter().all(|v| v.is_finite()));
        }
    }

    /// At rest with zero inputs the vehicle stays put, whatever the steering angle.
    #[test]
    fn zero_inputs_at_rest_stay_put(x in -100.0f64..100.0, delta in -1.0f64..1.0, heading in -3.0f64..3.0) {
        let start = state([x, 2.0, delta, 0.0, heading]);
        prop_assert_eq!(step_ks(start, KsInput::default(), 0.1, &bmw()), start);
    }
}
