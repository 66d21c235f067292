//! Benchmark of one Frenet planning cycle on the Udacity highway map (a stadium when the data is
//! absent) with 15 seeded surrounding vehicles: `cycle` is the usual case, `cycle_blocked` boxes
//! the ego in so that the whole check budget and the braking fallback are spent.

use common::frenet::{Closure, FrenetRoad, Lanes};
use common::geometry::Pose2;
use common::messages::{
    BehaviorDecision, BehaviorState, EgoState, FollowTarget, Health, Maneuver, ObjectPrediction, PredictedPoint,
    PredictedTrajectory, Predictions, TrackedObject, TurnSignal,
};
use common::road_geometry::RoadGeometry;
use common::testdata::data_path;
use common::time::{Duration, Stamp};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use trajectory::frenet_planner::{FrenetPlanner, FrenetPlannerConfig, PlannerInput};

fn road() -> FrenetRoad {
    match data_path("highway/highway_map.csv") {
        Some(path) => FrenetRoad::load_waypoints(&path, Closure::Closed { length_m: Some(6945.554) }, Lanes::default())
            .expect("the Udacity map loads"),
        None => RoadGeometry::stadium(2000.0, 300.0).build(Lanes::default()).expect("the stadium builds"),
    }
}

/// Constant-velocity predictions, points every 0.1 s for 5 s.
fn predictions(road: &FrenetRoad, cars: &[(f64, f64, f64)]) -> Predictions {
    let objects = cars
        .iter()
        .enumerate()
        .map(|(i, &(s0, d, v))| {
            let points: Vec<PredictedPoint> = (0..=50)
                .map(|k| {
                    let t = 0.1 * k as f64;
                    let s = road.wrap_s(s0 + v * t);
                    let p = road.to_cartesian(s, d);
                    PredictedPoint {
                        stamp: Stamp::ZERO + Duration::from_millis(100 * k),
                        x_m: p.x,
                        y_m: p.y,
                        s_m: s,
                        d_m: d,
                        speed_mps: v,
                        sigma_m: 0.0,
                    }
                })
                .collect();
            let heading = road.heading_at(s0);
            let object = TrackedObject {
                id: i as u32,
                x_m: points[0].x_m,
                y_m: points[0].y_m,
                vx_mps: v * heading.cos(),
                vy_mps: v * heading.sin(),
                s_m: road.wrap_s(s0),
                d_m: d,
                length_m: 4.8,
                width_m: 2.0,
            };
            ObjectPrediction {
                object,
                trajectories: vec![PredictedTrajectory { maneuver: Maneuver::KeepLane, probability: 1.0, points }],
            }
        })
        .collect();
    Predictions { stamp: Stamp::ZERO, objects, health: Health::Nominal }
}

fn bench_cycle(c: &mut Criterion) {
    let road = road();
    let ego_s = 1000.0;
    let p = road.to_cartesian(ego_s, 6.0);
    let ego = EgoState {
        stamp: Stamp::ZERO,
        pose: Pose2::new(p.x, p.y, road.heading_at(ego_s)),
        speed_mps: 20.0,
        s_m: ego_s,
        s_dot_mps: 20.0,
        d_m: 6.0,
        ..EgoState::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    // 15 vehicles within -100..+200 m in the three lanes, none overlapping the ego at the start.
    let mut cars = Vec::new();
    while cars.len() < 15 {
        let ds: f64 = rng.random_range(-100.0..200.0);
        let lane = rng.random_range(0..3usize);
        if ds.abs() < 15.0 {
            continue;
        }
        cars.push((ego_s + ds, 2.0 + 4.0 * lane as f64, rng.random_range(14.0..22.0)));
    }
    let leader = cars
        .iter()
        .enumerate()
        .filter(|(_, car)| car.1 == 6.0 && car.0 > ego_s)
        .min_by(|a, b| a.1.0.total_cmp(&b.1.0))
        .map(|(i, _)| FollowTarget { object_id: i as u32, gap_m: 20.0 });
    let decision = BehaviorDecision {
        stamp: Stamp::ZERO,
        state: BehaviorState::KeepLane,
        target_lane: 1,
        target_speed_mps: 21.0,
        follow: leader,
        horizon_s: 5.0,
        turn_signal: TurnSignal::Off,
        health: Health::Nominal,
    };
    let traffic = predictions(&road, &cars);
    // Boxed in: slow cars just ahead in every lane and beside the ego.
    let blocked = predictions(
        &road,
        &[
            (ego_s + 12.0, 2.0, 5.0),
            (ego_s + 12.0, 6.0, 5.0),
            (ego_s + 12.0, 10.0, 5.0),
            (ego_s, 2.0, 20.0),
            (ego_s, 10.0, 20.0),
        ],
    );
    for (name, predictions) in
        [("trajectory/frenet_planner/cycle", &traffic), ("trajectory/frenet_planner/cycle_blocked", &blocked)]
    {
        let mut planner = FrenetPlanner::new(FrenetPlannerConfig::default()).expect("the default config is valid");
        let input = PlannerInput { now: Stamp::ZERO, ego: &ego, decision: &decision, predictions, road: &road };
        let trajectory = planner.plan(&input);
        eprintln!("{name}: {:?}, health {:?}", planner.last_stats(), trajectory.health);
        c.bench_function(name, |b| b.iter(|| black_box(planner.plan(black_box(&input)))));
    }
}

criterion_group!(benches, bench_cycle);
criterion_main!(benches);
