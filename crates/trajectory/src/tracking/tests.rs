//! Unit tests of the bicycle and the path tracker: circles driven and tracked, limits, offset
//! starts, a lagging vehicle, error signs and braking outside the plan.

use super::*;
use common::geometry::{Pose2, Vec2};
use common::messages::{Trajectory, TrajectoryPoint};
use common::motion::arc;
use common::time::{Duration, Stamp};

const DT_S: f64 = 0.02;

/// A plan along a circle of `radius_m` (left turn; infinite for a straight line) from the
/// origin heading +x at a constant `speed_mps`, starting at `start`, 5 s long.
fn circle_plan(radius_m: f64, speed_mps: f64, start: Stamp) -> Trajectory {
    let curvature = 1.0 / radius_m;
    let points = (0..=250)
        .map(|k| {
            let distance = speed_mps * DT_S * f64::from(k);
            let pose = arc(&Pose2::new(0.0, 0.0, 0.0), distance, curvature);
            TrajectoryPoint {
                stamp: start + Duration::from_secs_f64(DT_S * f64::from(k)),
                x_m: pose.x_m,
                y_m: pose.y_m,
                heading_rad: pose.heading_rad,
                speed_mps,
                accel_mps2: 0.0,
                curvature_1pm: curvature,
            }
        })
        .collect();
    Trajectory { stamp: start, points, health: Default::default() }
}

/// Drives `seconds` along `plan` from `vehicle`; returns the final state and the largest
/// |cross-track error| of the centre after `settle_s`.
fn drive(plan: &Trajectory, mut vehicle: BicycleState, seconds: f64, settle_s: f64) -> (BicycleState, f64) {
    let tracker = PathTracker::new(StanleyConfig::default(), BicycleParams::default()).unwrap();
    let params = *tracker.params();
    let mut state = TrackingState::for_vehicle(&vehicle);
    let mut worst: f64 = 0.0;
    let steps = (seconds / DT_S).round() as i64;
    for k in 0..steps {
        let now = plan.stamp + Duration::from_nanos(20_000_000 * k);
        let input = TrackingInput { now, dt_s: DT_S, plan, vehicle };
        let (output, next) = tracker.step(state, &input);
        state = next;
        vehicle = step_bicycle(&params, &vehicle, output.command, DT_S);
        if k as f64 * DT_S >= settle_s {
            let centre = vehicle.centre_pose(&params);
            let error = path_error(plan, centre.position(), centre.heading_rad).unwrap();
            worst = worst.max(error.cross_track_m.abs());
        }
    }
    (vehicle, worst)
}

#[test]
fn the_bicycle_drives_the_circle_its_steering_angle_gives() {
    let params = BicycleParams { max_steer_rate_radps: 100.0, ..BicycleParams::default() };
    let steer = (params.wheelbase_m / 20.0).atan();
    let mut state = BicycleState { rear_axle: Pose2::new(0.0, -20.0, 0.0), speed_mps: 5.0, steer_rad: steer };
    for _ in 0..500 {
        state = step_bicycle(&params, &state, BicycleCommand { steer_rad: steer, accel_mps2: 0.0 }, DT_S);
        assert!((state.rear_axle.position().length() - 20.0).abs() < 1e-9);
    }
    // The centre turns on a slightly larger circle, ahead of the rear axle's direction.
    let centre_radius = state.centre(&params).length();
    assert!((centre_radius - (400.0f64 + 1.96).sqrt()).abs() < 1e-9, "{centre_radius}");
    assert!((state.centre_speed_mps() - 5.0 * centre_radius / 20.0).abs() < 1e-9);
}

#[test]
fn the_bicycle_respects_its_limits_and_does_not_reverse() {
    let params = BicycleParams::default();
    let state = BicycleState { rear_axle: Pose2::new(0.0, 0.0, 0.0), speed_mps: 0.05, steer_rad: 0.0 };
    let next = step_bicycle(&params, &state, BicycleCommand { steer_rad: 2.0, accel_mps2: -100.0 }, DT_S);
    assert_eq!(next.speed_mps, 0.0);
    assert!((next.steer_rad - params.max_steer_rate_radps * DT_S).abs() < 1e-12);
    // It stopped within the tick: v^2 / (2 a) at the deceleration limit.
    let stopped_after_m = next.rear_axle.position().length();
    assert!((stopped_after_m - 0.05 * 0.05 / (2.0 * params.max_decel_mps2)).abs() < 1e-9, "{stopped_after_m}");
    let nan = step_bicycle(&params, &state, BicycleCommand { steer_rad: f64::NAN, accel_mps2: f64::NAN }, DT_S);
    assert!(nan.is_finite() && nan.steer_rad == 0.0 && nan.speed_mps == 0.05);
}

#[test]
fn a_circle_is_tracked_to_the_centimetre_once_settled() {
    for (radius_m, speed_mps) in [(250.0, 22.0), (60.0, 12.0), (1e9, 25.0)] {
        let plan = circle_plan(radius_m, speed_mps, Stamp::ZERO);
        let vehicle = BicycleState::from_centre(Pose2::new(0.0, 0.0, 0.0), speed_mps, &BicycleParams::default());
        // Started with straight wheels, the error of entering the turn decays in about 1 s.
        let (_, worst) = drive(&plan, vehicle, 4.9, 3.5);
        assert!(worst < 0.01, "radius {radius_m} m at {speed_mps} m/s: {worst} m");
    }
}

#[test]
fn an_offset_start_converges_without_overshoot() {
    let plan = circle_plan(1e9, 15.0, Stamp::ZERO);
    let params = BicycleParams::default();
    let vehicle = BicycleState::from_centre(Pose2::new(0.0, 1.0, 0.0), 15.0, &params);
    let (end, worst) = drive(&plan, vehicle, 4.9, 0.0);
    assert!(worst <= 1.0 + 1e-9, "{worst}");
    let centre = end.centre(&params);
    assert!(centre.y.abs() < 0.05 && centre.y > -0.01, "{centre:?}");
}

#[test]
fn a_lagging_vehicle_catches_up_with_the_timed_plan() {
    let plan = circle_plan(1e9, 10.0, Stamp::ZERO);
    let params = BicycleParams::default();
    // 2 m behind and 1 m/s slow.
    let vehicle = BicycleState::from_centre(Pose2::new(-2.0, 0.0, 0.0), 9.0, &params);
    let (end, _) = drive(&plan, vehicle, 4.9, 0.0);
    let reference = plan.point_at(Stamp::from_secs_f64(4.9)).unwrap();
    let lag_m = reference.x_m - end.centre(&params).x;
    assert!(lag_m.abs() < 0.3, "{lag_m}");
    assert!((end.speed_mps - 10.0).abs() < 0.3, "{}", end.speed_mps);
}

#[test]
fn path_errors_have_the_documented_signs() {
    let plan = circle_plan(1e9, 10.0, Stamp::ZERO);
    let left = path_error(&plan, Vec2::new(5.0, 0.5), 0.1).unwrap();
    assert!((left.cross_track_m - 0.5).abs() < 1e-6 && (left.heading_error_rad + 0.1).abs() < 1e-6, "{left:?}");
    // Beyond the ends the first and last segments extend.
    let before = path_error(&plan, Vec2::new(-3.0, -0.2), 0.0).unwrap();
    assert!((before.cross_track_m + 0.2).abs() < 1e-6 && before.segment == 0, "{before:?}");
    let standing = Trajectory { points: vec![plan.points[0]; 3], ..plan.clone() };
    assert!((path_error(&standing, Vec2::new(1.0, 0.3), 0.0).unwrap().cross_track_m - 0.3).abs() < 1e-9);
    assert!(path_error(&Trajectory::default(), Vec2::ZERO, 0.0).is_none());
}

#[test]
fn outside_the_plan_the_command_brakes() {
    let plan = circle_plan(1e9, 10.0, Stamp::ZERO);
    let tracker = PathTracker::new(StanleyConfig::default(), BicycleParams::default()).unwrap();
    let vehicle = BicycleState::from_centre(Pose2::new(50.0, 0.0, 0.0), 10.0, tracker.params());
    let input = TrackingInput { now: Stamp::from_secs_f64(6.0), dt_s: DT_S, plan: &plan, vehicle };
    let (output, _) = tracker.step(TrackingState::default(), &input);
    assert!(!output.on_plan && output.command.accel_mps2 == -2.0);
    assert!(
        PathTracker::new(StanleyConfig::default(), BicycleParams { max_steer_rad: 1.6, ..Default::default() }).is_err()
    );
}

/// The previous step's segment as a hint never changes which segment a step finds: on a plan
/// with two cusps (forward, a pause, reverse, a pause, forward), for every reference time and
/// every hint found at any other time (and a hint whose ends are not cusps), the hinted search
/// equals the full walk.
#[test]
fn a_segment_hint_never_changes_the_segment_found() {
    use super::segments::{Segment, segment_at};
    let start = Stamp::from_secs_f64(1.0);
    let mut points = Vec::new();
    let mut x_m = 0.0;
    // (chords, metres per chord): 40 forward, 10 standing, 30 reverse, 10 standing, 40 forward.
    for (chords, step_m) in [(40, 0.05), (10, 0.0), (30, -0.05), (10, 0.0), (40, 0.05)] {
        for _ in 0..chords {
            points.push(TrajectoryPoint {
                stamp: start + Duration::from_secs_f64(DT_S * points.len() as f64),
                x_m,
                y_m: 0.0,
                heading_rad: 0.0,
                speed_mps: step_m / DT_S,
                accel_mps2: 0.0,
                curvature_1pm: 0.0,
            });
            x_m += step_m;
        }
    }
    let last = *points.last().unwrap();
    points.push(TrajectoryPoint { stamp: last.stamp + Duration::from_secs_f64(DT_S), x_m, ..last });
    let at = |k: usize| start + Duration::from_secs_f64(DT_S * k as f64 + 0.001);
    let hints: Vec<Segment> = (0..points.len())
        .filter_map(|k| segment_at(&points, at(k), None))
        .chain([Segment { first: 5, end: 20, direction: 1.0 }, Segment { first: 45, end: 60, direction: -1.0 }])
        .collect();
    for k in 0..points.len() + 5 {
        let walked = segment_at(&points, at(k), None);
        for hint in &hints {
            assert_eq!(segment_at(&points, at(k), Some(*hint)), walked, "reference {k}, hint {hint:?}");
        }
    }
}
