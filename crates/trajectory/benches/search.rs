//! criterion benches for the trajectory crate's searches, on seeded inputs: grid A* and Dijkstra
//! on 1000 x 1000 cells, the dynamic-programming policies, and Hybrid A* on the reference demo,
//! the parking lot, parallel parking and a maze. `hybrid_astar/<name>` is cold (building the
//! planner and planning); `<name>_replan` reuses the collision tables and holonomic heuristic.

use common::Vec2;
use common::maps::OccupancyGrid;
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use trajectory::dynamic_programming::{Policy, StochasticConfig, StochasticPolicy};
use trajectory::grid_search::{Connectivity, astar, dijkstra};
use trajectory::hybrid_astar::HybridAStar;
use trajectory::scenarios::{self, Scenario};

/// A square grid with `density` of the cells occupied at random, corners kept free.
fn random_grid(side: usize, density: f64, seed: u64) -> OccupancyGrid {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut grid = OccupancyGrid::new_free(side, side, 1.0, Vec2::ZERO).expect("valid size");
    for row in 0..side {
        for column in 0..side {
            grid.set_occupied(column, row, rng.random::<f64>() < density);
        }
    }
    grid.set_occupied(0, 0, false);
    grid.set_occupied(side - 1, side - 1, false);
    grid
}

fn grid_search(c: &mut Criterion) {
    let grid = random_grid(1000, 0.2, 42);
    let goal = (999, 999);
    let path = astar(&grid, (0, 0), goal, Connectivity::Eight).expect("valid request").expect("seed 42 has a path");
    println!("astar 1000x1000: cost {:.1} m, {} expansions", path.cost_m, path.expansions);
    let mut group = c.benchmark_group("trajectory");
    group.sample_size(20);
    group.bench_function("astar/1000x1000", |b| {
        b.iter(|| astar(black_box(&grid), (0, 0), goal, Connectivity::Eight).expect("valid request"));
    });
    group.bench_function("astar_4/1000x1000", |b| {
        b.iter(|| astar(black_box(&grid), (0, 0), goal, Connectivity::Four).expect("valid request"));
    });
    group.bench_function("dijkstra/1000x1000", |b| {
        b.iter(|| dijkstra(black_box(&grid), (0, 0), goal, Connectivity::Eight).expect("valid request"));
    });
    let small = random_grid(100, 0.2, 7);
    group.bench_function("dp_policy/100x100", |b| b.iter(|| Policy::compute(black_box(&small), (50, 50))));
    let tiny = random_grid(30, 0.2, 7);
    let config = StochasticConfig { tolerance: 1e-6, ..StochasticConfig::default() };
    group.bench_function("value_iteration/30x30", |b| {
        b.iter(|| StochasticPolicy::compute(black_box(&tiny), (15, 15), &config));
    });
    group.finish();
}

fn hybrid(c: &mut Criterion, bench_name: &str, scenario: &Scenario) {
    let mut planner = HybridAStar::new(scenario.config, scenario.grid.clone()).expect("valid config");
    let plan = planner.plan(&scenario.start, &scenario.goal).expect("valid request");
    println!(
        "{}: found {}, {} expansions, {:.1} m",
        scenario.name,
        plan.path.is_some(),
        plan.expansions,
        plan.path.as_ref().map_or(0.0, |p| p.length_m)
    );
    let mut group = c.benchmark_group("trajectory");
    group.bench_function(format!("hybrid_astar/{bench_name}"), |b| {
        b.iter(|| {
            let mut fresh = HybridAStar::new(scenario.config, scenario.grid.clone()).expect("valid config");
            fresh.plan(black_box(&scenario.start), &scenario.goal).expect("valid request")
        });
    });
    group.bench_function(format!("hybrid_astar/{bench_name}_replan"), |b| {
        b.iter(|| planner.plan(black_box(&scenario.start), &scenario.goal).expect("valid request"));
    });
    group.finish();
}

fn hybrid_astar(c: &mut Criterion) {
    hybrid(c, "reference_demo", &scenarios::reference_demo());
    hybrid(c, "parking", &scenarios::parking_lot());
    hybrid(c, "parallel_parking", &scenarios::parallel_parking());
    hybrid(c, "maze", &scenarios::example_maze());
    hybrid(c, "blocked_street", &scenarios::blocked_street());
}

criterion_group!(benches, grid_search, hybrid_astar);
criterion_main!(benches);
