//! Property tests of the Frenet planner: on random loops, from random ego states among random
//! constant-velocity vehicles and with random (also invalid) decisions, every returned trajectory
//! is finite and complete, and either meets the hard limits without touching any predicted box or
//! is marked degraded with a reason; a stitched replan starts exactly on the previous plan.

use common::frenet::FrenetRoad;
use common::geometry::{OrientedBox, Pose2, Vec2};
use common::messages::{
    BehaviorDecision, BehaviorState, EgoState, FollowTarget, Health, Maneuver, ObjectPrediction, PredictedPoint,
    PredictedTrajectory, Predictions, TrackedObject, Trajectory, TurnSignal,
};
use common::strategies::generated_loop;
use common::time::{Duration, Stamp};
use proptest::prelude::*;
use trajectory::frenet_planner::{FrenetPlanner, FrenetPlannerConfig, MeasuredLimits, PlannerInput};

/// (s offset from the ego, d, speed) of a constant-velocity car.
type Car = (f64, f64, f64);

fn predictions(road: &FrenetRoad, ego_s: f64, cars: &[Car], now: Stamp) -> Predictions {
    let objects = cars
        .iter()
        .enumerate()
        .map(|(i, &(ds, d, v))| {
            let point_at = |t_s: f64| {
                let s = road.wrap_s(ego_s + ds + v * t_s);
                let p = road.to_cartesian(s, d);
                PredictedPoint {
                    stamp: now + Duration::from_secs_f64(t_s),
                    x_m: p.x,
                    y_m: p.y,
                    s_m: s,
                    d_m: d,
                    speed_mps: v,
                    sigma_m: 0.0,
                }
            };
            let first = point_at(0.0);
            let heading = road.heading_at(first.s_m);
            let object = TrackedObject {
                id: i as u32,
                x_m: first.x_m,
                y_m: first.y_m,
                vx_mps: v * heading.cos(),
                vy_mps: v * heading.sin(),
                s_m: first.s_m,
                d_m: d,
                length_m: 4.8,
                width_m: 2.0,
            };
            let points = (0..=60).map(|k| point_at(0.1 * k as f64)).collect();
            ObjectPrediction {
                object,
                trajectories: vec![PredictedTrajectory { maneuver: Maneuver::KeepLane, probability: 1.0, points }],
            }
        })
        .collect();
    Predictions { stamp: now, objects, health: Health::Nominal }
}

/// `feasible`: the planner says a candidate passed every check (the plan may still be degraded
/// for bad input, e.g. an unknown lane, but must then meet the limits all the same).
fn check_output(
    trajectory: &Trajectory,
    feasible: bool,
    road: &FrenetRoad,
    ego_s: f64,
    cars: &[Car],
    now: Stamp,
) -> Result<(), TestCaseError> {
    prop_assert_eq!(trajectory.points.len(), 251);
    for p in &trajectory.points {
        prop_assert!(
            [p.x_m, p.y_m, p.heading_rad, p.speed_mps, p.accel_mps2, p.curvature_1pm].iter().all(|v| v.is_finite()),
            "{:?}",
            p
        );
    }
    if let Health::Degraded { reason } = &trajectory.health {
        prop_assert!(!reason.is_empty());
    } else {
        prop_assert!(feasible);
    }
    {
        if feasible {
            let measured = MeasuredLimits::of_trajectory(trajectory);
            prop_assert!(measured.max_speed_mps <= 22.352, "{:?}", measured);
            prop_assert!(measured.max_accel_mps2 <= 10.0, "{:?}", measured);
            prop_assert!(measured.max_jerk_mps3 <= 10.0, "{:?}", measured);
            // Where the ego is when the plan starts, relative to `ego_s`.
            let first = &trajectory.points[0];
            let ego_start_s = road
                .to_frenet(Vec2::new(first.x_m, first.y_m), Some(ego_s))
                .map_or(ego_s, |f| ego_s + road.s_delta(ego_s, f.s_m));
            for point in &trajectory.points {
                let t_s = (point.stamp - now).as_secs_f64();
                let ego_box = OrientedBox::new(Vec2::new(point.x_m, point.y_m), point.heading_rad, 4.8, 2.0);
                for &(ds, d, v) in cars {
                    let s = ego_s + ds + v * t_s;
                    let car = OrientedBox::new(road.to_cartesian(s, d), road.heading_at(s), 4.8, 2.0);
                    // Rear-end collisions by a follower in the ego's lane are the follower's to avoid.
                    let follower = ego_s + ds - ego_start_s < -4.8
                        && (d / 4.0).floor() == (trajectory_d(road, point, ego_s) / 4.0).floor();
                    prop_assert!(follower || !ego_box.overlaps(&car), "collision at {t_s} s with car {ds} {d} {v}");
                }
            }
        }
    }
    Ok(())
}

fn trajectory_d(road: &FrenetRoad, point: &common::messages::TrajectoryPoint, hint_s: f64) -> f64 {
    road.to_frenet(Vec2::new(point.x_m, point.y_m), Some(hint_s)).map_or(f64::NAN, |f| f.d_m)
}

fn car() -> impl Strategy<Value = Car> {
    (-80.0f64..120.0, prop_oneof![Just(2.0), Just(6.0), Just(10.0)], 0.0f64..25.0)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn every_plan_meets_the_hard_limits_or_is_degraded(
        road in generated_loop(),
        s_fraction in 0.0f64..1.0,
        d in 0.5f64..11.5,
        speed in 0.0f64..24.0,
        accel in -3.0f64..3.0,
        cars in proptest::collection::vec(car(), 0..10),
        lane in prop_oneof![9 => 0usize..3, 1 => Just(7usize)],
        target_speed in prop_oneof![1 => Just(f64::NAN), 9 => -5.0f64..40.0],
        follow in proptest::option::of(0u32..12),
    ) {
        let mut planner = FrenetPlanner::new(FrenetPlannerConfig::default()).unwrap();
        let s = s_fraction * road.length_m();
        let p = road.to_cartesian(s, d);
        let ego = EgoState {
            stamp: Stamp::ZERO,
            pose: Pose2::new(p.x, p.y, road.heading_at(s)),
            speed_mps: speed,
            accel_mps2: accel,
            ..EgoState::default()
        };
        let decision = BehaviorDecision {
            stamp: Stamp::ZERO,
            state: BehaviorState::KeepLane,
            target_lane: lane,
            target_speed_mps: target_speed,
            follow: follow.map(|object_id| FollowTarget { object_id, gap_m: 15.0 }),
            horizon_s: 5.0,
            turn_signal: TurnSignal::Off,
            health: Health::Nominal,
        };
        let now = Stamp::ZERO;
        let predictions_now = predictions(&road, s, &cars, now);
        let first = planner.plan(&PlannerInput { now, ego: &ego, decision: &decision, predictions: &predictions_now, road: &road });
        check_output(&first, planner.last_stats().feasible, &road, s, &cars, now)?;

        // Replan 0.1 s later from the planned state: stitched, starting on the previous plan.
        let next = first.points[5];
        let later = Stamp::from_nanos(100_000_000);
        let ego_later = EgoState { stamp: later, pose: next.pose(), speed_mps: next.speed_mps, accel_mps2: next.accel_mps2, ..EgoState::default() };
        let cars_later: Vec<Car> = cars.iter().map(|&(ds, d, v)| (ds + 0.1 * v, d, v)).collect();
        let predictions_later = predictions(&road, s, &cars_later, later);
        let second = planner.plan(&PlannerInput { now: later, ego: &ego_later, decision: &decision, predictions: &predictions_later, road: &road });
        prop_assert!(planner.last_stats().stitched);
        let start = second.points[0];
        prop_assert!((start.x_m - next.x_m).hypot(start.y_m - next.y_m) < 1e-6);
        check_output(&second, planner.last_stats().feasible, &road, s, &cars_later, later)?;
    }
}
