//! Reverse driving and rear-axle plans: the bicycle keeps its limits in reverse and through
//! changes of direction; the rear-axle tracker converges onto a straight reverse segment and a
//! reverse arc, comes to rest on a cusp and drives on; its outputs stay finite and within the
//! limits on random plans with random cusps; bad input (NaN states, empty plans, plans in the
//! past, invalid parameters) gives the documented degraded output.

use common::geometry::Pose2;
use common::messages::Trajectory;
use common::motion::arc;
use common::time::{Duration, Stamp};
use common::units::angle_diff;
use proptest::prelude::*;
use trajectory::hybrid_astar::{Direction, HybridPath, PathPose, SpeedProfile, retime};
use trajectory::tracking::{
    BicycleCommand, BicycleParams, BicycleState, PathTracker, PlanFrame, RearWheelConfig, ReverseParams, StanleyConfig,
    TrackingInput, TrackingOutput, TrackingState, step_bicycle_signed,
};

const DT_S: f64 = 0.02;

/// The shipped parking scenario's profile (`scenarios/parking.ron`).
const PROFILE: SpeedProfile = SpeedProfile { speed_mps: 1.5, accel_mps2: 0.5, switch_pause_s: 0.5 };

fn tracker() -> PathTracker {
    PathTracker::for_rear_axle_plans(
        StanleyConfig::default(),
        RearWheelConfig::default(),
        BicycleParams::default(),
        ReverseParams::default(),
    )
    .expect("the defaults are valid")
}

/// Arcs `(reverse, curvature, length)` from `start`, sampled 0.25 m apart as Hybrid A* reports
/// its paths, retimed at the parking profile.
fn arc_plan(start: Pose2, arcs: &[(bool, f64, f64)]) -> Trajectory {
    let direction_of = |reverse: bool| if reverse { Direction::Reverse } else { Direction::Forward };
    let mut pose = start;
    let mut poses = vec![PathPose { pose, direction: direction_of(arcs[0].0), curvature_1pm: 0.0 }];
    for &(reverse, curvature_1pm, length_m) in arcs {
        let direction = direction_of(reverse);
        let pieces = (length_m / 0.25).ceil().max(1.0) as usize;
        for _ in 0..pieces {
            pose = arc(&pose, direction.sign() * length_m / pieces as f64, curvature_1pm);
            poses.push(PathPose { pose, direction, curvature_1pm });
        }
    }
    let length_m = arcs.iter().map(|a| a.2).sum();
    retime(&HybridPath { poses, length_m, cost: length_m, escape_poses: 0 }, Stamp::ZERO, PROFILE, DT_S)
}

/// Drives `plan` for its duration plus `extra_s` from `vehicle`, calling `each` on every step's
/// output and the vehicle after it; returns the final vehicle.
fn drive(
    tracker: &PathTracker,
    plan: &Trajectory,
    mut vehicle: BicycleState,
    extra_s: f64,
    mut each: impl FnMut(&TrackingOutput, &BicycleState),
) -> BicycleState {
    let mut state = TrackingState::for_vehicle(&vehicle);
    let duration_s = plan.points.last().map_or(0.0, |p| p.stamp.since(plan.stamp).as_secs_f64());
    let steps = ((duration_s + extra_s) / DT_S).round() as i64;
    for k in 0..steps {
        let now = plan.stamp + Duration::from_nanos(20_000_000 * k);
        let (output, next) = tracker.step(state, &TrackingInput { now, dt_s: DT_S, plan, vehicle });
        state = next;
        vehicle = tracker.drive(&vehicle, output.command, DT_S);
        each(&output, &vehicle);
    }
    vehicle
}

/// The largest |cross-track error| once `settle_m` has been driven, and the final vehicle.
fn settled_error(plan: &Trajectory, start: BicycleState, settle_m: f64) -> (f64, BicycleState) {
    let mut driven_m = 0.0;
    let mut worst_m: f64 = 0.0;
    let end = drive(&tracker(), plan, start, 5.0, |output, vehicle| {
        driven_m += vehicle.speed_mps.abs() * DT_S;
        if driven_m >= settle_m && output.on_plan {
            worst_m = worst_m.max(output.cross_track_m.abs());
        }
    });
    (worst_m, end)
}

#[test]
fn a_straight_reverse_segment_is_tracked_from_an_offset_start() {
    let plan = arc_plan(Pose2::new(0.0, 0.0, 0.0), &[(true, 0.0, 14.0)]);
    let start = BicycleState::from_rear_axle(Pose2::new(0.0, 0.3, 0.05), 0.0);
    let (worst_m, end) = settled_error(&plan, start, 6.0);
    eprintln!("straight reverse from 0.3 m off: worst {worst_m:.4} m after 6 m, ends at {:?}", end.rear_axle);
    assert!(worst_m < 0.05, "{worst_m} m");
    assert!((end.rear_axle.x_m + 14.0).abs() < 0.05 && end.speed_mps == 0.0, "{end:?}");
}

#[test]
fn a_reverse_arc_is_tracked_from_an_offset_start() {
    for curvature_1pm in [0.125, -0.125, 0.05] {
        let plan = arc_plan(Pose2::new(0.0, 0.0, 0.0), &[(true, curvature_1pm, 12.0)]);
        let start = BicycleState::from_rear_axle(Pose2::new(0.0, -0.2, 0.0), 0.0);
        let (worst_m, end) = settled_error(&plan, start, 5.0);
        let goal = plan.points.last().expect("points").pose();
        eprintln!("reverse arc {curvature_1pm} 1/m from 0.2 m off: worst {worst_m:.4} m after 5 m");
        assert!(worst_m < 0.05, "curvature {curvature_1pm}: {worst_m} m");
        assert!(end.rear_axle.position().distance(goal.position()) < 0.05, "{end:?} vs {goal:?}");
        assert!(angle_diff(end.rear_axle.heading_rad, goal.heading_rad).abs() < 0.03);
    }
}

#[test]
fn the_vehicle_comes_to_rest_on_a_cusp_and_drives_the_next_segment() {
    // Forward 2 m straight then 4 m bending left (a curvature step the rate-limited wheels lag),
    // back 5 m bending the other way, forward again 3 m.
    let arcs = [(false, 0.0, 2.0), (false, 0.15, 4.0), (true, -0.15, 5.0), (false, 0.0, 3.0)];
    let plan = arc_plan(Pose2::new(0.0, 0.0, 0.0), &arcs);
    let cusps: Vec<Pose2> = plan
        .points
        .windows(2)
        .filter(|w| w[0].speed_mps == 0.0 && w[1].speed_mps == 0.0 && w[0].pose() == w[1].pose())
        .map(|w| w[0].pose())
        .collect();
    assert_eq!(cusps.len(), 2);
    let incoming = [1.0, -1.0];
    let mut overshoots_m = [0.0f64; 2];
    let mut worst_m: f64 = 0.0;
    let mut stopped_near = [f64::INFINITY; 2];
    let start = BicycleState::from_rear_axle(Pose2::new(0.0, 0.0, 0.0), 0.0);
    let end = drive(&tracker(), &plan, start, 5.0, |output, vehicle| {
        worst_m = worst_m.max(output.cross_track_m.abs());
        for (i, cusp) in cusps.iter().enumerate() {
            let offset = vehicle.rear_axle.position() - cusp.position();
            if offset.length() < 1.0 {
                overshoots_m[i] = overshoots_m[i].max(incoming[i] * offset.dot(cusp.direction()));
                if vehicle.speed_mps == 0.0 {
                    stopped_near[i] = stopped_near[i].min(offset.length());
                }
            }
        }
    });
    let goal = plan.points.last().expect("points").pose();
    eprintln!(
        "cusps: overshoots {overshoots_m:?} m, stopped within {stopped_near:?} m, max cross-track {worst_m:.4} m, \
         final error {:.4} m",
        end.rear_axle.position().distance(goal.position())
    );
    assert!(overshoots_m.iter().all(|&o| o < 0.03), "{overshoots_m:?}");
    assert!(stopped_near.iter().all(|&d| d < 0.03), "{stopped_near:?}");
    assert!(worst_m < 0.1, "{worst_m}");
    assert!(end.rear_axle.position().distance(goal.position()) < 0.05 && end.speed_mps == 0.0);
}

#[test]
fn bad_input_gives_the_documented_degraded_output() {
    let tracker = tracker();
    let plan = arc_plan(Pose2::new(0.0, 0.0, 0.0), &[(true, 0.1, 5.0)]);
    let reversing = BicycleState { rear_axle: Pose2::new(0.0, 0.0, 0.0), speed_mps: -1.0, steer_rad: 0.2 };
    let step = |vehicle: BicycleState, plan: &Trajectory, now_s: f64| {
        let input = TrackingInput { now: Stamp::from_secs_f64(now_s), dt_s: DT_S, plan, vehicle };
        tracker.step(TrackingState::for_vehicle(&vehicle), &input).0
    };
    let finite = |output: &TrackingOutput| {
        [output.command.steer_rad, output.command.accel_mps2, output.cross_track_m, output.heading_error_rad]
            .iter()
            .all(|v| v.is_finite())
    };
    // A NaN pose: straight wheels, braking to rest against the motion, off the plan.
    let nan = BicycleState { rear_axle: Pose2::new(f64::NAN, 0.0, 0.0), ..reversing };
    let output = step(nan, &plan, 1.0);
    assert!(finite(&output) && !output.on_plan && output.command.steer_rad == 0.0 && output.command.accel_mps2 > 0.0);
    let all_nan = BicycleState { speed_mps: f64::NAN, ..nan };
    assert_eq!(step(all_nan, &plan, 1.0).command, BicycleCommand { steer_rad: 0.0, accel_mps2: 0.0 });
    // An empty plan: hold the wheels, brake to rest.
    let output = step(reversing, &Trajectory::default(), 1.0);
    assert!(finite(&output) && !output.on_plan && output.command.accel_mps2 == 2.0);
    assert!((output.command.steer_rad - 0.2).abs() < 1e-12);
    // A plan in the past: brake to rest, still steering along its last segment; at rest, stay.
    let output = step(reversing, &plan, 100.0);
    assert!(finite(&output) && !output.on_plan && output.command.accel_mps2 == 2.0);
    let parked = BicycleState { speed_mps: 0.0, ..reversing };
    assert_eq!(step(parked, &plan, 100.0).command.accel_mps2, 0.0);
    // A NaN state in the controller's state is replaced.
    let input = TrackingInput { now: Stamp::from_secs_f64(1.0), dt_s: f64::NAN, plan: &plan, vehicle: reversing };
    let broken = TrackingState { steer_stage_rad: f64::NAN, reference_delay_s: f64::NAN, ..TrackingState::default() };
    assert!(finite(&tracker.step(broken, &input).0));
    // A delay carried over from an older plan does not reach back before this plan's stamp.
    let later = Trajectory { stamp: Stamp::from_secs_f64(1.0), ..plan.clone() };
    let late = TrackingState { reference_delay_s: 30.0, ..TrackingState::for_vehicle(&reversing) };
    let input = TrackingInput { now: Stamp::from_secs_f64(1.5), dt_s: DT_S, plan: &later, vehicle: reversing };
    let (_, next) = tracker.step(late, &input);
    assert!(next.reference_delay_s <= 0.5 + DT_S, "{next:?}");
    // Invalid parameters are typed errors.
    let build = |rear_wheel: RearWheelConfig, reverse: ReverseParams| {
        PathTracker::for_rear_axle_plans(StanleyConfig::default(), rear_wheel, BicycleParams::default(), reverse)
    };
    let error = build(RearWheelConfig::default(), ReverseParams::up_to(f64::NAN)).expect_err("NaN");
    assert_eq!(error.field, "max_reverse_speed_mps");
    assert!(build(RearWheelConfig::default(), ReverseParams::up_to(-1.0)).is_err());
    let no_gain = RearWheelConfig { cross_track_gain_1pm2: 0.0, ..RearWheelConfig::default() };
    assert_eq!(build(no_gain, ReverseParams::default()).expect_err("zero gain").field, "cross_track_gain_1pm2");
    let no_tolerance = RearWheelConfig { start_steer_tolerance_rad: -0.1, ..RearWheelConfig::default() };
    assert!(build(no_tolerance, ReverseParams::default()).is_err());
    assert_eq!(tracker.plan_frame(), PlanFrame::RearAxleBody);
    let centre = PathTracker::new(StanleyConfig::default(), BicycleParams::default()).expect("valid");
    assert_eq!((centre.plan_frame(), *centre.reverse()), (PlanFrame::CentreCourse, ReverseParams::NONE));
}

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

/// Arcs with random directions (so random cusps), curvatures and lengths.
fn arcs() -> impl Strategy<Value = Vec<(bool, f64, f64)>> {
    prop::collection::vec((any::<bool>(), -0.2f64..0.2, 0.3f64..4.0), 1..6)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn the_reversing_bicycle_keeps_its_limits_through_changes_of_direction(
        params in params(),
        max_reverse_speed_mps in 0.0f64..5.0,
        pose in common::strategies::pose(1e3),
        speed_mps in -5.0f64..20.0,
        commands in prop::collection::vec((-3.0f64..3.0, -20.0f64..20.0), 1..40),
        dt_s in 0.001f64..0.2,
    ) {
        let reverse = ReverseParams::up_to(max_reverse_speed_mps);
        let speed_mps = if reverse.allows_reverse() { speed_mps.max(-max_reverse_speed_mps) } else { speed_mps.abs() };
        let mut state = BicycleState { rear_axle: pose, speed_mps, steer_rad: 0.0 };
        for (steer_rad, accel_mps2) in commands {
            let next = step_bicycle_signed(&params, &reverse, &state, BicycleCommand { steer_rad, accel_mps2 }, dt_s);
            prop_assert!(next.is_finite());
            prop_assert!(next.steer_rad.abs() <= params.max_steer_rad + 1e-12);
            prop_assert!((next.steer_rad - state.steer_rad).abs() <= params.max_steer_rate_radps * dt_s + 1e-12);
            prop_assert!(next.speed_mps >= -max_reverse_speed_mps - 1e-12, "{} m/s", next.speed_mps);
            // No sign change within a step: a change of direction passes through rest.
            prop_assert!(next.speed_mps * state.speed_mps >= 0.0, "{} then {}", state.speed_mps, next.speed_mps);
            // Speeding up along the direction of travel at most at max_accel, slowing at max_decel.
            let (before, after) = (state.speed_mps.abs(), next.speed_mps.abs());
            prop_assert!(after - before <= params.max_accel_mps2 * dt_s + 1e-9);
            prop_assert!(before - after <= params.max_decel_mps2 * dt_s + 1e-9);
            // It moves along its body heading the way its speed says (over less than a radian of turn),
            // no farther than its speed allows.
            let moved = next.rear_axle.position() - state.rear_axle.position();
            prop_assert!(moved.length() <= before.max(after) * dt_s + 1e-9);
            let sign = if state.speed_mps != 0.0 { state.speed_mps } else { next.speed_mps };
            let max_turn_rad = before.max(after) * dt_s * params.max_steer_rad.tan() / params.wheelbase_m;
            if max_turn_rad < 1.0 {
                prop_assert!(moved.dot(state.rear_axle.direction()) * sign >= -1e-9);
            }
            state = next;
        }
    }

    #[test]
    fn the_rear_axle_tracker_stays_finite_and_within_limits_on_random_cusp_plans(
        params in params(),
        start in common::strategies::pose(100.0),
        arcs in arcs(),
        offset in common::strategies::point(1.0),
        heading_error_rad in -0.3f64..0.3,
    ) {
        let plan = arc_plan(start, &arcs);
        let tracker = PathTracker::for_rear_axle_plans(
            StanleyConfig::default(),
            RearWheelConfig::default(),
            params,
            ReverseParams::default(),
        )
        .expect("valid");
        let vehicle = BicycleState::from_rear_axle(
            Pose2::new(start.x_m + offset.x, start.y_m + offset.y, start.heading_rad + heading_error_rad),
            0.0,
        );
        let mut previous = vehicle;
        let mut failure = None;
        drive(&tracker, &plan, vehicle, 2.0, |output, next| {
            let command = output.command;
            let finite = [command.steer_rad, command.accel_mps2, output.cross_track_m, output.heading_error_rad,
                output.along_track_m, output.speed_error_mps].iter().all(|v| v.is_finite());
            let limit = params.max_accel_mps2.max(params.max_decel_mps2);
            if failure.is_none() && !(finite && next.is_finite() && command.steer_rad.abs() <= params.max_steer_rad
                && command.accel_mps2.abs() <= limit && next.speed_mps >= -2.0 - 1e-12) {
                failure = Some((*output, previous, *next));
            }
            previous = *next;
        });
        prop_assert!(failure.is_none(), "{failure:?}");
    }
}
