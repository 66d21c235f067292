//! Benchmark of one CommonRoad planning cycle on USA_US101-3_3_T-1 (12 recorded cars, six
//! lanes): the predictor on the object list at the initial step, then the Frenet planner with the
//! CommonRoad configuration from a cold start (no previous plan to stitch to), and the scenario
//! load. Skipped (with a note) without the reference data.

use common::messages::{BehaviorDecision, BehaviorState, Health, TurnSignal};
use common::time::Stamp;
use criterion::{Criterion, criterion_group, criterion_main};
use pipeline::runtime::stages::commonroad::planner_config;
use pipeline::scenario::commonroad::scenario_for;
use sim::commonroad::{ReplaySetup, ReplayWorld, RouteRoad};
use std::hint::black_box;
use trajectory::frenet_planner::{FrenetPlanner, PlannerInput};

fn bench(c: &mut Criterion) {
    let Some(path) = common::testdata::data_path("commonroad/USA_US101-3_3_T-1.xml") else { return };
    c.bench_function("commonroad_load_us101", |b| b.iter(|| commonroad::load_scenario(black_box(&path))));
    let loaded = scenario_for(&path, 2, None).expect("the built-in scenario");
    let data = commonroad::load_scenario(&path).expect("loads");
    let problem = data.planning_problems[0].clone();
    let route = commonroad::plan_route(&data.lanelets, &problem).expect("a route");
    let road = RouteRoad::new(&data, &route, &problem).expect("a road");
    let vehicle = commonroad::VehicleType::Bmw320i.parameters();
    let setup = ReplaySetup { problem, vehicle, road, object_sigma_m: 0.05, seed: 1 };
    let mut world = ReplayWorld::new(data.clone(), setup).expect("a world");
    let objects = world.object_list();
    let road = world.road().road.clone();
    let config = prediction::predictor::PredictorConfig::default();
    let mut predictor = prediction::predictor::Predictor::new(config).expect("valid");
    let predictions = predictor.step(&objects, &road);
    c.bench_function("commonroad_predict_us101", |b| {
        b.iter(|| {
            let mut fresh = prediction::predictor::Predictor::new(prediction::predictor::PredictorConfig::default())
                .expect("valid");
            fresh.step(black_box(&objects), &road)
        });
    });
    let ego = world.ego_state();
    let lane = world.road().sections[0].lane;
    let decision = BehaviorDecision {
        stamp: Stamp::ZERO,
        state: BehaviorState::KeepLane,
        target_lane: lane,
        target_speed_mps: 8.0,
        follow: None,
        horizon_s: 4.0,
        turn_signal: TurnSignal::Off,
        health: Health::Nominal,
    };
    let mut planner = FrenetPlanner::new(planner_config(&loaded.scenario, &world)).expect("valid");
    c.bench_function("commonroad_plan_us101", |b| {
        b.iter(|| {
            planner.reset();
            let input =
                PlannerInput { now: ego.stamp, ego: &ego, decision: &decision, predictions: &predictions, road: &road };
            planner.plan(black_box(&input))
        });
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
