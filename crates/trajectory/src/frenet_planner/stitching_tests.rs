//! Tests of the stitching invariant (a plan that replaces another starts from the ego's position,
//! velocity and acceleration) in a small closed loop: the ego follows each plan point by point and
//! replans every 0.1 s, through a lane change that slows below the low speed, a pull-out from
//! standstill, and the switch into and out of the emergency profile. Every plan's own start must
//! match its start state (the planner also debug-asserts it), and the driven points keep 10 m/s^2
//! and 10 m/s^3 over 0.02 s.

use super::stitching::within_stitch_tolerance;
use super::{FrenetPlanner, FrenetPlannerConfig, MeasuredLimits, PlannerInput};
use common::frenet::{FrenetRoad, Lanes};
use common::geometry::{Pose2, Vec2};
use common::messages::{
    BehaviorDecision, BehaviorState, EgoState, Health, Maneuver, ObjectPrediction, PredictedPoint, PredictedTrajectory,
    Predictions, TrackedObject, TurnSignal,
};
use common::road_geometry::RoadGeometry;
use common::time::{Duration, Stamp};

fn road() -> FrenetRoad {
    RoadGeometry::stadium(400.0, 150.0).build(Lanes::default()).expect("a valid stadium")
}

/// A standing vehicle at `s_m` in lane `lane`, predicted to stay (5 s).
fn standing(road: &FrenetRoad, id: u32, s_m: f64, lane: usize, stamp: Stamp) -> ObjectPrediction {
    let d_m = road.lanes().center_d(lane);
    let p = road.to_cartesian(s_m, d_m);
    let object =
        TrackedObject { id, x_m: p.x, y_m: p.y, vx_mps: 0.0, vy_mps: 0.0, s_m, d_m, length_m: 4.5, width_m: 2.0 };
    let points = (0..=50)
        .map(|i| PredictedPoint {
            stamp: stamp + Duration::from_millis(100 * i),
            x_m: p.x,
            y_m: p.y,
            s_m,
            d_m,
            speed_mps: 0.0,
            sigma_m: 0.1,
        })
        .collect();
    ObjectPrediction {
        object,
        trajectories: vec![PredictedTrajectory { maneuver: Maneuver::KeepLane, probability: 1.0, points }],
    }
}

fn decision(state: BehaviorState, lane: usize, speed_mps: f64) -> BehaviorDecision {
    BehaviorDecision {
        stamp: Stamp::ZERO,
        state,
        target_lane: lane,
        target_speed_mps: speed_mps,
        follow: None,
        horizon_s: 5.0,
        turn_signal: TurnSignal::Off,
        health: Health::Nominal,
    }
}

/// What a closed-loop drive did.
struct Drive {
    limits: MeasuredLimits,
    worst_mismatch: (f64, f64, f64),
    final_d_m: f64,
    final_s_m: f64,
}

/// Follows the plans for `duration_s` from `(s, d)` at `speed`; `world(t)` gives the decision
/// and the standing vehicles at time `t`.
fn drive(
    start: (f64, f64, f64),
    duration_s: f64,
    mut world: impl FnMut(f64) -> (BehaviorDecision, Vec<(u32, f64, usize)>),
) -> Drive {
    let road = road();
    let (start_s, start_d, start_speed) = start;
    let mut planner = FrenetPlanner::new(FrenetPlannerConfig::default()).expect("the default config is valid");
    let p = road.to_cartesian(start_s, start_d);
    let mut ego = EgoState {
        stamp: Stamp::ZERO,
        pose: Pose2::new(p.x, p.y, road.heading_at(start_s)),
        speed_mps: start_speed,
        s_m: start_s,
        s_dot_mps: start_speed,
        d_m: start_d,
        ..EgoState::default()
    };
    let mut driven: Vec<Vec2> = Vec::new();
    let mut worst = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut last_s = start_s;
    let mut final_d_m = start_d;
    for cycle in 0..(duration_s / 0.1).round() as i64 {
        let t_s = 0.1 * cycle as f64;
        let now = Stamp::from_nanos(100_000_000 * cycle);
        let (decision, standing_vehicles) = world(t_s);
        let objects = standing_vehicles.iter().map(|&(id, s, lane)| standing(&road, id, s, lane, now)).collect();
        let predictions = Predictions { stamp: now, objects, health: Health::Nominal };
        let input = PlannerInput { now, ego: &ego, decision: &decision, predictions: &predictions, road: &road };
        let trajectory = planner.plan(&input);
        let mismatch = planner.last_start_mismatch();
        assert!(within_stitch_tolerance(mismatch), "t = {t_s:.1} s: mismatch {mismatch:?}");
        worst = (worst.0.max(mismatch.0), worst.1.max(mismatch.1), worst.2.max(mismatch.2));
        driven.extend(trajectory.points.iter().take(5).map(|point| Vec2::new(point.x_m, point.y_m)));
        let next = trajectory.points[5];
        let frenet = road.to_frenet(Vec2::new(next.x_m, next.y_m), Some(last_s)).expect("a finite point projects");
        last_s = frenet.s_m;
        final_d_m = frenet.d_m;
        ego = EgoState {
            stamp: next.stamp,
            pose: next.pose(),
            speed_mps: next.speed_mps,
            accel_mps2: next.accel_mps2,
            s_m: frenet.s_m,
            s_dot_mps: next.speed_mps,
            d_m: frenet.d_m,
            ..EgoState::default()
        };
    }
    Drive { limits: MeasuredLimits::measure(&driven, 0.02), worst_mismatch: worst, final_d_m, final_s_m: last_s }
}

fn assert_within_limits(name: &str, drive: &Drive) {
    let limits = drive.limits;
    assert!(limits.max_accel_mps2 <= 10.0, "{name}: {limits:?}, mismatch {:?}", drive.worst_mismatch);
    assert!(limits.max_jerk_mps3 <= 10.0, "{name}: {limits:?}, mismatch {:?}", drive.worst_mismatch);
}

/// Regression (stopped-vehicle seeds 36, 64 and cut-in seed 30): a lane change slowed below the
/// low speed while still moving sideways; the pull-out that replaced it started at rest sideways,
/// dropping 0.19 m/s of lateral velocity in one tick (483 m/s^3 at 0.2 m/s).
#[test]
fn a_lane_change_that_slows_below_the_low_speed_keeps_its_lateral_motion() {
    // From 4 m/s in lane 1 towards lane 0, asked to stop: the ego passes below 3 m/s mid-change.
    let drive = drive((50.0, 6.0, 4.0), 8.0, |_| (decision(BehaviorState::LaneChangeLeft, 0, 0.0), Vec::new()));
    assert_within_limits("slowing lane change", &drive);
}

#[test]
fn a_pull_out_from_standstill_starts_where_the_ego_stands() {
    // Standing 20 m behind a stopped vehicle in lane 1, asked into the free lane 0.
    let drive =
        drive((50.0, 6.0, 0.0), 12.0, |_| (decision(BehaviorState::LaneChangeLeft, 0, 10.0), vec![(7, 74.65, 1)]));
    assert_within_limits("pull-out", &drive);
    assert!((drive.final_d_m - 2.0).abs() < 0.3, "in lane 0: d = {}", drive.final_d_m);
    assert!(drive.final_s_m > 80.0, "past the stopped vehicle: s = {}", drive.final_s_m);
}

#[test]
fn switching_into_and_out_of_the_emergency_profile_is_seamless() {
    // At 20 m/s a standing vehicle appears 45 m ahead in the ego's lane at 1 s, with lane 0
    // blocked beside it, and disappears again at 3 s: the planner brakes hard, then speeds up.
    let drive = drive((50.0, 6.0, 20.0), 7.0, |t_s| {
        let ahead =
            if (1.0..3.0).contains(&t_s) { vec![(7, 120.0, 1), (8, 118.0, 0), (9, 118.0, 2)] } else { Vec::new() };
        (decision(BehaviorState::KeepLane, 1, 20.0), ahead)
    });
    assert!(within_stitch_tolerance(drive.worst_mismatch), "{:?}", drive.worst_mismatch);
}

/// Regression (stopped-vehicle seeds 176, 183 and 411): standing 11.4 m (bumper to bumper)
/// behind a stopped vehicle, the time-parameterised pull-out could not clear it within the
/// curvature limit, nor roll slowly enough, and the car stood for the rest of the run. Along the
/// distance it leaves, into either free lane, whatever speed behavior asks for.
#[test]
fn a_pull_out_from_eleven_metres_behind_a_stopped_vehicle_leaves() {
    for (state, lane) in [(BehaviorState::LaneChangeRight, 2), (BehaviorState::LaneChangeLeft, 0)] {
        for speed_mps in [10.0, 14.0, 22.0] {
            let drive = drive((50.0, 6.0, 0.0), 14.0, |_| (decision(state, lane, speed_mps), vec![(7, 66.08, 1)]));
            let name = format!("{state:?} at {speed_mps} m/s");
            assert_within_limits(&name, &drive);
            let lane_d_m = 4.0 * lane as f64 + 2.0;
            assert!((drive.final_d_m - lane_d_m).abs() < 0.3, "{name}: in lane {lane}: d = {}", drive.final_d_m);
            assert!(drive.final_s_m > 80.0, "{name}: past the stopped vehicle: s = {}", drive.final_s_m);
        }
    }
}

/// Regression (stopped-vehicle seed 961): standing 6.9 m (bumper to bumper) behind a stopped
/// vehicle, the shortest pull-out clears its box with the margins, but the headway to it (2 m
/// plus the time gap, while the car still overlapped it sideways) refused every one, and the car
/// stood for the rest of the run. A standing vehicle that a move along the distance leaves has no
/// headway, only its box.
#[test]
fn a_pull_out_from_seven_metres_behind_a_stopped_vehicle_leaves() {
    for (state, lane) in [(BehaviorState::LaneChangeRight, 2), (BehaviorState::LaneChangeLeft, 0)] {
        let drive = drive((50.0, 6.0, 0.0), 14.0, |_| (decision(state, lane, 14.0), vec![(7, 61.65, 1)]));
        let name = format!("{state:?}");
        assert_within_limits(&name, &drive);
        let lane_d_m = 4.0 * lane as f64 + 2.0;
        assert!((drive.final_d_m - lane_d_m).abs() < 0.3, "{name}: in lane {lane}: d = {}", drive.final_d_m);
        assert!(drive.final_s_m > 75.0, "{name}: past the stopped vehicle: s = {}", drive.final_s_m);
    }
}

/// Regression (stopped-vehicle seed 132): standing 7.3 m behind a stopped vehicle with behavior
/// asking for 4.7 m/s, the pull-out's partners rolled up to 5 m/s, and the lateral jerk where the
/// shortest move along the distance ends (`d'''(s) v^3`) failed them all; the car stopped in its
/// lane again cycle after cycle, crept on to 3.9 m and stood there. The pull-out rolls no faster
/// than its move keeps the jerk limit at, and leaves.
#[test]
fn a_pull_out_rolls_no_faster_than_its_sideways_move_keeps_the_jerk_limit() {
    for (state, lane) in [(BehaviorState::LaneChangeRight, 2), (BehaviorState::LaneChangeLeft, 0)] {
        for speed_mps in [2.0, 4.7] {
            let drive = drive((50.0, 6.0, 0.0), 14.0, |_| (decision(state, lane, speed_mps), vec![(7, 61.8, 1)]));
            let name = format!("{state:?} at {speed_mps} m/s");
            assert_within_limits(&name, &drive);
            let lane_d_m = 4.0 * lane as f64 + 2.0;
            assert!((drive.final_d_m - lane_d_m).abs() < 0.3, "{name}: in lane {lane}: d = {}", drive.final_d_m);
            assert!(drive.final_s_m > 65.0, "{name}: past the stopped vehicle: s = {}", drive.final_s_m);
        }
    }
}

/// A car cannot move sideways at a standstill: no plan from rest moves the car sideways before it
/// rolls (the Cartesian curvature is not measured below 0.5 m/s, and a sideways move is
/// straight).
#[test]
fn no_plan_moves_sideways_at_a_standstill() {
    // 3 m behind the stopped vehicle no pull-out fits: the car waits where it is.
    let drive =
        drive((50.0, 6.0, 0.0), 6.0, |_| (decision(BehaviorState::LaneChangeRight, 2, 14.0), vec![(7, 57.8, 1)]));
    assert!((drive.final_d_m - 6.0).abs() < 1e-6, "d = {}", drive.final_d_m);
}

/// Regression (stopped-vehicle seed 750, cut-in seed 22): behavior keeps the lane towards a
/// standing vehicle that braking can still stop behind within the limits; lanes 0 and 2 are
/// free. The in-lane plans short of the headway used up their lateral candidates' tries, a plan
/// into a lane nobody asked for passed first, and the car swerved. It brakes in its lane.
#[test]
fn braking_in_the_lane_beats_a_swerve_nobody_asked_for() {
    let drive = drive((50.0, 6.0, 20.0), 10.0, |_| (decision(BehaviorState::KeepLane, 1, 20.0), vec![(7, 120.0, 1)]));
    assert_within_limits("braking", &drive);
    assert!((drive.final_d_m - 6.0).abs() < 0.3, "in lane 1: d = {}", drive.final_d_m);
    assert!(drive.final_s_m < 120.0 - 4.5, "behind the standing vehicle: s = {}", drive.final_s_m);
}
