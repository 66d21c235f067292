//! The parking retiming ([`trajectory::hybrid_astar::retime`]): a Hybrid A* plan on the parking
//! lot fixture retimed as the pipeline's parking run does (starts and ends at rest, keeps the
//! profile, backs into the slot, bounded curvature-step jerk), and properties on random arc
//! paths: the speed never exceeds the profile's, stamps strictly increase, every change of
//! direction passes through a standstill, and every number is finite.

use common::geometry::Pose2;
use common::messages::Trajectory;
use common::motion::arc;
use common::time::Stamp;
use proptest::prelude::*;
use trajectory::hybrid_astar::{
    Direction, HybridAStar, HybridPath, PARKING_STEP_JERK_MPS3, PathPose, SpeedProfile, retime,
};
use trajectory::scenarios;

/// The pipeline's world tick, seconds.
const TICK_S: f64 = 0.02;

/// The shipped parking scenario's profile (`scenarios/parking.ron`).
const PROFILE: SpeedProfile = SpeedProfile { speed_mps: 1.5, accel_mps2: 0.5, switch_pause_s: 0.5 };

fn parking_path() -> HybridPath {
    let scenario = scenarios::parking_lot();
    let mut planner = HybridAStar::new(scenario.config, scenario.grid).expect("a valid config");
    let plan = planner.plan(&scenario.start, &scenario.goal).expect("a valid request");
    plan.path.expect("the parking lot is solvable")
}

// Ported from the pipeline's `retimed_paths_start_and_end_at_rest_and_respect_the_profile`
// (parking_world.rs), on the fixture lot instead of the pipeline's scenario file.
#[test]
fn retimed_parking_paths_start_and_end_at_rest_and_respect_the_profile() {
    let path = parking_path();
    let start = Stamp::from_secs_f64(0.02);
    let trajectory = retime(&path, start, PROFILE, TICK_S);
    assert!(trajectory.health.is_nominal());
    let points = &trajectory.points;
    let first_pose = path.poses.first().expect("poses").pose;
    assert_eq!(points[0].stamp, start, "the trajectory starts at the given stamp");
    assert!(points[0].pose().position().distance(first_pose.position()) < 1e-9);
    let last = points.last().expect("points");
    let goal = path.poses.last().expect("poses").pose;
    assert!(last.pose().position().distance(goal.position()) < 1e-6 && last.speed_mps == 0.0);
    assert!(points.windows(2).all(|w| w[0].stamp <= w[1].stamp));
    assert!(points.iter().all(|p| p.speed_mps.abs() <= 1.5 + 1e-9 && p.accel_mps2.abs() <= 0.5 + 1e-9));
    assert!(points.iter().any(|p| p.speed_mps < -0.3), "it backs into the slot");
    // A step in curvature between arcs steps the lateral acceleration within one tick: the
    // speed there keeps that jerk within the bound.
    for w in points.windows(2) {
        let speed_mps = w[0].speed_mps.abs().max(w[1].speed_mps.abs());
        let step_jerk_mps3 = speed_mps * speed_mps * (w[1].curvature_1pm - w[0].curvature_1pm).abs() / TICK_S;
        assert!(step_jerk_mps3 <= PARKING_STEP_JERK_MPS3 + 1e-6, "{step_jerk_mps3} m/s^3 at {:?}", w[1].stamp);
    }
    // Consecutive points are at most one tick of cruise apart along the path.
    for w in points.windows(2) {
        let dt_s = w[1].stamp.since(w[0].stamp).as_secs_f64();
        let step_m = w[0].pose().position().distance(w[1].pose().position());
        assert!(step_m <= 1.5 * dt_s + 1e-6, "{step_m} m in {dt_s} s");
    }
}

/// Arcs `(reverse, curvature, length)` sampled from `start` at most `step_m` apart, as Hybrid A*
/// reports its paths (each pose with the direction and curvature that reached it).
fn arc_path(start: Pose2, arcs: &[(bool, f64, f64)], step_m: f64) -> HybridPath {
    let direction_of = |reverse: bool| if reverse { Direction::Reverse } else { Direction::Forward };
    let mut pose = start;
    let mut poses = vec![PathPose { pose, direction: direction_of(arcs[0].0), curvature_1pm: 0.0 }];
    for &(reverse, curvature_1pm, length_m) in arcs {
        let direction = direction_of(reverse);
        let pieces = (length_m / step_m).ceil().max(1.0) as usize;
        for _ in 0..pieces {
            pose = arc(&pose, direction.sign() * length_m / pieces as f64, curvature_1pm);
            poses.push(PathPose { pose, direction, curvature_1pm });
        }
    }
    let length_m = arcs.iter().map(|a| a.2).sum();
    HybridPath { poses, length_m, cost: length_m, escape_poses: 0 }
}

fn arcs() -> impl Strategy<Value = Vec<(bool, f64, f64)>> {
    prop::collection::vec((any::<bool>(), -0.4f64..0.4, 0.05f64..6.0), 1..6)
}

fn profile() -> impl Strategy<Value = SpeedProfile> {
    (0.1f64..4.0, 0.1f64..2.0, 0.0f64..1.5).prop_map(|(speed_mps, accel_mps2, switch_pause_s)| SpeedProfile {
        speed_mps,
        accel_mps2,
        switch_pause_s,
    })
}

fn all_finite(trajectory: &Trajectory) -> bool {
    trajectory.points.iter().all(|p| {
        [p.x_m, p.y_m, p.heading_rad, p.speed_mps, p.accel_mps2, p.curvature_1pm].iter().all(|v| v.is_finite())
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn retimed_paths_keep_the_profile(
        start in common::strategies::pose(100.0),
        arcs in arcs(),
        profile in profile(),
        step_m in 0.1f64..1.0,
    ) {
        let path = arc_path(start, &arcs, step_m);
        let trajectory = retime(&path, Stamp::from_secs_f64(3.0), profile, TICK_S);
        prop_assert!(trajectory.health.is_nominal());
        prop_assert!(all_finite(&trajectory));
        let points = &trajectory.points;
        for p in points {
            prop_assert!(p.speed_mps.abs() <= profile.speed_mps + 1e-9, "{} m/s", p.speed_mps);
            prop_assert!(p.accel_mps2.abs() <= profile.accel_mps2 + 1e-9, "{} m/s^2", p.accel_mps2);
        }
        for w in points.windows(2) {
            prop_assert!(w[0].stamp < w[1].stamp, "stamps {:?} then {:?}", w[0].stamp, w[1].stamp);
            // A change of sign goes through a point at rest.
            prop_assert!(w[0].speed_mps * w[1].speed_mps >= 0.0, "{} then {} m/s", w[0].speed_mps, w[1].speed_mps);
        }
        let (first, last) = (points.first().expect("points"), points.last().expect("points"));
        prop_assert!(first.speed_mps == 0.0 && last.speed_mps == 0.0);
        let goal = path.poses.last().expect("poses").pose;
        prop_assert!(last.pose().position().distance(goal.position()) < 1e-9);
    }

    #[test]
    fn every_switch_of_direction_holds_a_standstill(
        arcs in arcs(),
        profile in profile(),
    ) {
        let path = arc_path(Pose2::new(0.0, 0.0, 0.0), &arcs, 0.25);
        let trajectory = retime(&path, Stamp::ZERO, profile, TICK_S);
        let switches = path.direction_switches();
        // Each switch: the segment ends at rest and the held pose follows after the pause.
        let holds = trajectory
            .points
            .windows(2)
            .filter(|w| w[0].speed_mps == 0.0 && w[1].speed_mps == 0.0 && w[0].pose() == w[1].pose())
            .map(|w| w[1].stamp.since(w[0].stamp).as_secs_f64())
            .collect::<Vec<_>>();
        prop_assert_eq!(holds.len(), switches);
        for pause_s in holds {
            prop_assert!(pause_s >= profile.switch_pause_s.max(TICK_S) - 1e-6, "{pause_s} s");
        }
    }
}
