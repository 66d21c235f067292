//! criterion bench of one behavior decision with 20 surrounding vehicles (`behavior/step/20`).

use behavior::road_exercise::{LaneWorld, SimEgo, Vehicle};
use behavior::{BehaviorInput, BehaviorPlanner, Goal, PlannerConfig};
use common::frenet::Lanes;
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn world_with(vehicles: usize, seed: u64) -> LaneWorld {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let lanes = Lanes { count: 3, width_m: 4.0 };
    // Exactly `vehicles` vehicles, none within 8 m of the ego.
    let mut placed = Vec::with_capacity(vehicles);
    while placed.len() < vehicles {
        let s_m: f64 = rng.random_range(-80.0..120.0);
        if s_m.abs() > 8.0 {
            let id = placed.len() as u32 + 1;
            placed.push(Vehicle { id, lane: rng.random_range(0..3), s_m, speed_mps: rng.random_range(15.0..25.0) });
        }
    }
    LaneWorld {
        lanes,
        speed_limit_mps: 22.0,
        vehicles: placed,
        ego: SimEgo { lane: 1, s_m: 0.0, speed_mps: 20.0, accel_mps2: 0.0 },
        vehicle_length_m: 4.5,
        max_accel_mps2: 2.0,
        max_decel_mps2: 4.0,
        decision_period_s: 1.0,
        time_s: 0.0,
        goal: Some(Goal { lane: 0, s_m: 2000.0 }),
    }
}

fn bench_step(c: &mut Criterion) {
    let world = world_with(20, 7);
    let config = PlannerConfig::default();
    let predictions = world.predictions(config.horizon_s + 1.0);
    let input = BehaviorInput {
        stamp: common::time::Stamp::ZERO,
        ego: world.ego_state(),
        predictions: &predictions,
        lanes: world.lanes,
        closed_road_length_m: None,
        speed_limit_mps: world.speed_limit_mps,
        goal: world.goal,
    };
    let mut planner = BehaviorPlanner::new(config);
    c.bench_function(&format!("behavior/step/{}", predictions.objects.len()), |b| {
        b.iter(|| black_box(planner.step(black_box(&input))))
    });
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
