//! Path tracking properties: the bicycle keeps its steering-angle, steering-rate and
//! acceleration limits and never reverses for any finite command; the controller's command is
//! finite and within the limits for any finite plan and state; path errors are exact on straight
//! plans in any pose of the plane; and in closed loop the controller brings a vehicle started off
//! a circular plan (offset, heading error, speed error) onto it.

use common::geometry::{Pose2, Vec2};
use common::messages::{Trajectory, TrajectoryPoint};
use common::motion::arc;
use common::time::{Duration, Stamp};
use proptest::prelude::*;
use trajectory::tracking::{
    BicycleCommand, BicycleParams, BicycleState, PathTracker, StanleyConfig, TrackingInput, TrackingState, path_error,
    step_bicycle,
};

const DT_S: f64 = 0.02;

fn params() -> impl Strategy<Value = BicycleParams> {
    (1.5f64..4.0, 0.2f64..1.2, 0.05f64..2.0, 0.5f64..5.0, 0.5f64..10.0).prop_map(
        |(wheelbase_m, max_steer_rad, max_steer_rate_radps, max_accel_mps2, max_decel_mps2)| BicycleParams {
            wheelbase_m,
            max_steer_rad,
            max_steer_rate_radps,
            max_accel_mps2,
            max_decel_mps2,
        },
    )
}

/// A plan of `points` points every 0.02 s from `start` along an arc of `curvature_1pm` at
/// `speed_mps` (curvature and heading as the planners fill them in).
fn arc_plan(start: Pose2, curvature_1pm: f64, speed_mps: f64, points: usize) -> Trajectory {
    let points = (0..points)
        .map(|k| {
            let pose = arc(&start, speed_mps * DT_S * k as f64, curvature_1pm);
            TrajectoryPoint {
                stamp: Stamp::ZERO + Duration::from_nanos(20_000_000 * k as i64),
                x_m: pose.x_m,
                y_m: pose.y_m,
                heading_rad: pose.heading_rad,
                speed_mps,
                accel_mps2: 0.0,
                curvature_1pm,
            }
        })
        .collect();
    Trajectory { stamp: Stamp::ZERO, points, health: Default::default() }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn the_bicycle_keeps_its_limits(
        params in params(),
        pose in common::strategies::pose(1e3),
        speed_mps in 0.0f64..40.0,
        steer_fraction in -1.0f64..1.0,
        steer_wanted in -3.0f64..3.0,
        accel_wanted in -50.0f64..50.0,
        dt_s in 0.001f64..0.2,
    ) {
        let state = BicycleState { rear_axle: pose, speed_mps, steer_rad: steer_fraction * params.max_steer_rad };
        let next = step_bicycle(&params, &state, BicycleCommand { steer_rad: steer_wanted, accel_mps2: accel_wanted }, dt_s);
        prop_assert!(next.is_finite());
        prop_assert!(next.steer_rad.abs() <= params.max_steer_rad + 1e-12);
        prop_assert!((next.steer_rad - state.steer_rad).abs() <= params.max_steer_rate_radps * dt_s + 1e-12);
        prop_assert!(next.speed_mps >= 0.0);
        prop_assert!(next.speed_mps - speed_mps <= params.max_accel_mps2 * dt_s + 1e-9);
        prop_assert!(speed_mps - next.speed_mps <= params.max_decel_mps2 * dt_s + 1e-9);
        // It moves no farther than its faster speed allows, and turns no more than the sharpest
        // wheel angle over that distance does.
        let moved_m = next.rear_axle.position().distance(pose.position());
        prop_assert!(moved_m <= speed_mps.max(next.speed_mps) * dt_s + 1e-9);
        let turned_rad = common::units::angle_diff(next.rear_axle.heading_rad, pose.heading_rad).abs();
        let max_turn = speed_mps.max(next.speed_mps) * dt_s * params.max_steer_rad.tan() / params.wheelbase_m;
        prop_assert!(turned_rad <= max_turn + 1e-9, "{turned_rad} > {max_turn}");
    }

    #[test]
    fn the_command_is_finite_and_within_the_limits(
        params in params(),
        start in common::strategies::pose(1e3),
        curvature_1pm in -0.2f64..0.2,
        plan_speed_mps in 0.0f64..30.0,
        points in 0usize..60,
        offset in common::strategies::point(20.0),
        heading_rad in -4.0f64..4.0,
        speed_mps in 0.0f64..40.0,
        steer_fraction in -1.0f64..1.0,
        integral_m in -2.0f64..2.0,
        now_s in -1.0f64..3.0,
    ) {
        let plan = arc_plan(start, curvature_1pm, plan_speed_mps, points);
        let tracker = PathTracker::new(StanleyConfig::default(), params).unwrap();
        let vehicle = BicycleState {
            rear_axle: Pose2::new(start.x_m + offset.x, start.y_m + offset.y, heading_rad),
            speed_mps,
            steer_rad: steer_fraction * params.max_steer_rad,
        };
        let input = TrackingInput { now: Stamp::from_secs_f64(now_s), dt_s: DT_S, plan: &plan, vehicle };
        let (output, next) = tracker.step(TrackingState { speed_error_integral_m: integral_m, ..TrackingState::for_vehicle(&vehicle) }, &input);
        let command = output.command;
        prop_assert!(command.steer_rad.is_finite() && command.accel_mps2.is_finite());
        prop_assert!(command.steer_rad.abs() <= params.max_steer_rad);
        prop_assert!(command.accel_mps2 <= params.max_accel_mps2 && command.accel_mps2 >= -params.max_decel_mps2);
        prop_assert!(next.speed_error_integral_m.abs() <= StanleyConfig::default().speed_integral_limit_m);
        prop_assert!(output.cross_track_m.is_finite() && output.heading_error_rad.is_finite());
        // The same state and input give the same step (the controller is a pure function).
        prop_assert_eq!(tracker.step(TrackingState { speed_error_integral_m: integral_m, ..TrackingState::for_vehicle(&vehicle) }, &input), (output, next));
    }

    #[test]
    fn cross_track_error_is_the_signed_distance_from_a_straight_plan(
        start in common::strategies::pose(1e3),
        along_m in 0.0f64..9.0,
        offset_m in -5.0f64..5.0,
        heading_rad in -3.0f64..3.0,
    ) {
        let plan = arc_plan(start, 0.0, 10.0, 50);
        let direction = start.direction();
        let left = Vec2::new(-direction.y, direction.x);
        let position = start.position() + along_m * direction + offset_m * left;
        let error = path_error(&plan, position, heading_rad).unwrap();
        prop_assert!((error.cross_track_m - offset_m).abs() < 1e-6, "{error:?}");
        let expected = common::units::angle_diff(start.heading_rad, heading_rad);
        prop_assert!(common::units::angle_diff(error.heading_error_rad, expected).abs() < 1e-9);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn the_controller_brings_the_vehicle_onto_a_circular_plan(
        radius_m in 60.0f64..2000.0,
        left in proptest::bool::ANY,
        plan_speed_mps in 5.0f64..25.0,
        offset_m in -1.0f64..1.0,
        heading_error_rad in -0.05f64..0.05,
        speed_error_mps in -2.0f64..2.0,
    ) {
        let params = BicycleParams::default();
        let curvature_1pm = if left { 1.0 / radius_m } else { -1.0 / radius_m };
        let plan = arc_plan(Pose2::new(0.0, 0.0, 0.0), curvature_1pm, plan_speed_mps, 500);
        let tracker = PathTracker::new(StanleyConfig::default(), params).unwrap();
        let mut vehicle = BicycleState::from_centre(
            Pose2::new(0.0, offset_m, heading_error_rad),
            plan_speed_mps + speed_error_mps,
            &params,
        );
        let mut state = TrackingState::for_vehicle(&vehicle);
        let mut worst_m: f64 = 0.0;
        let mut last_m = f64::INFINITY;
        for k in 0..450 {
            let input = TrackingInput {
                now: Stamp::ZERO + Duration::from_nanos(20_000_000 * k),
                dt_s: DT_S,
                plan: &plan,
                vehicle,
            };
            let (output, next) = tracker.step(state, &input);
            state = next;
            vehicle = step_bicycle(&params, &vehicle, output.command, DT_S);
            let centre = vehicle.centre_pose(&params);
            last_m = path_error(&plan, centre.position(), centre.heading_rad).unwrap().cross_track_m.abs();
            worst_m = worst_m.max(last_m);
        }
        prop_assert!(worst_m <= offset_m.abs() + 0.5, "worst {worst_m} m from {offset_m} m");
        prop_assert!(last_m < 0.02, "after 9 s still {last_m} m off");
        let centre_speed = vehicle.centre_speed_mps();
        prop_assert!((centre_speed - plan_speed_mps).abs() < 0.05, "{centre_speed} vs {plan_speed_mps}");
    }
}
