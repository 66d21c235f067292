//! criterion bench of the incremental holonomic field on a 200 x 200 seeded maze that a car
//! discovers as it drives: unknown cells cost 1.5 (optimistic), and every 8 cells along the true
//! shortest path the cells within 15 cells of the car turn free or occupied (batches of a few
//! hundred). `trajectory/incremental_field/200x200` repairs the field after every batch,
//! `trajectory/incremental_field_deferred/200x200` only queues the repair and asks for the
//! car's cell (what a search from there needs first), `trajectory/field_from_scratch/200x200`
//! runs Dijkstra after every batch; all over the whole drive. The cells each expands are
//! printed before the timings, for this drive and for variants (unknown cost 1 or 3, with and
//! without occlusion).
//!
//! `hybrid_update_replan/400x400_step<k>` times one `HybridAStar::update_cells` with a scan's
//! new cells plus the `plan_from` replan, at replan k of the drive of
//! `scenarios::discovery_boxes` (100 m x 100 m at 0.25 m, a 15 m scanner, unknown cells at cost
//! 1.5); `collision_rebuild/400x400` and `collision_update_scan/400x400` compare building the
//! collision tables with updating them for one scan; `weighted_distance_field/400x400` (all
//! unknown) and `distance_field/400x400` (the true map) time a holonomic field from scratch. The whole drive's median and maximum are
//! printed by the `discovered_replan` example.

use common::Vec2;
use common::geometry::Pose2;
use common::maps::OccupancyGrid;
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use trajectory::collision::CollisionChecker;
use trajectory::grid_search::{Cell, Connectivity, IncrementalField, astar, distance_field, weighted_distance_field};
use trajectory::hybrid_astar::{Direction, HybridAStar};
use trajectory::scenarios::{self, Scanner};

const SIDE: usize = 200;
const UNKNOWN_COST: f64 = 1.5;
const SCAN_RADIUS_CELLS: usize = 20;
const SCALE: usize = 4;
const SCAN_EVERY_CELLS: usize = 8;

/// The discovery drive: the true costs, the start costs (all unknown), the goal and the batches.
struct Drive {
    initial: Vec<f64>,
    goal: Cell,
    batches: Vec<Vec<(Cell, f64)>>,
    /// Where the car is at each batch.
    cars: Vec<Cell>,
}

/// True when the straight line from `from` to `to` passes no occupied cell before `to` (the
/// cells it crosses, sampled at a quarter cell).
fn visible(grid: &OccupancyGrid, from: Cell, to: Cell) -> bool {
    let (dx, dy) = (to.0 as f64 - from.0 as f64, to.1 as f64 - from.1 as f64);
    let samples = (4.0 * dx.hypot(dy)).ceil() as usize;
    (1..samples).all(|k| {
        let t = k as f64 / samples as f64;
        let cell = ((from.0 as f64 + 0.5 + t * dx) as usize, (from.1 as f64 + 0.5 + t * dy) as usize);
        cell == to || !grid.is_occupied(cell.0, cell.1)
    })
}

fn drive(unknown_cost: f64, occlusion: bool) -> Drive {
    // A 16 x 16-room maze (49 x 49 cells) scaled by 4: 8-cell (2 m) corridors, 4-cell walls, in
    // a 200 x 200 grid whose extra columns and rows are walls.
    let small = scenarios::maze(11, 16, 16, 40);
    let mut grid = OccupancyGrid::new_free(SIDE, SIDE, 0.25, Vec2::ZERO).expect("valid size");
    for row in 0..SIDE {
        for column in 0..SIDE {
            grid.set_occupied(column, row, small.grid.is_occupied(column / SCALE, row / SCALE));
        }
    }
    let true_cost = |column: usize, row: usize| if grid.is_occupied(column, row) { f64::INFINITY } else { 1.0 };
    let scaled = |cell: Cell| (cell.0 * SCALE + SCALE / 2, cell.1 * SCALE + SCALE / 2);
    let start = scaled(small.grid.cell_of(small.start.position()).expect("start inside"));
    let goal = scaled(small.grid.cell_of(small.goal.position).expect("goal inside"));
    let path = astar(&grid, start, goal, Connectivity::Eight).expect("valid").expect("mazes are connected");
    let mut known = vec![false; SIDE * SIDE];
    let mut batches = Vec::new();
    let mut cars = Vec::new();
    for (step, &(car_column, car_row)) in path.cells.iter().enumerate() {
        if step % SCAN_EVERY_CELLS != 0 {
            continue;
        }
        let mut batch = Vec::new();
        let r = SCAN_RADIUS_CELLS;
        for row in car_row.saturating_sub(r)..(car_row + r + 1).min(SIDE) {
            for column in car_column.saturating_sub(r)..(car_column + r + 1).min(SIDE) {
                let (dc, dr) = (column.abs_diff(car_column), row.abs_diff(car_row));
                if dc * dc + dr * dr <= r * r
                    && !known[row * SIDE + column]
                    && (!occlusion || visible(&grid, (car_column, car_row), (column, row)))
                {
                    known[row * SIDE + column] = true;
                    batch.push(((column, row), true_cost(column, row)));
                }
            }
        }
        batches.push(batch);
        cars.push((car_column, car_row));
    }
    Drive { initial: vec![unknown_cost; SIDE * SIDE], goal, batches, cars }
}

/// Replays a drive, checks the incremental field against Dijkstra after every batch and prints
/// the expansions of both, and how many distances changed (a lower bound for any full repair).
fn summary(name: &str, drive: &Drive) {
    let start_field = IncrementalField::new(SIDE, SIDE, &drive.initial, drive.goal, 0.25).expect("valid");
    // Expansions per batch, and a check that both give the same field.
    let mut field = start_field.clone();
    let mut costs = drive.initial.clone();
    let (mut incremental_total, mut scratch_total, mut worst_ratio) = (0usize, 0usize, f64::INFINITY);
    let mut changed_total = 0usize;
    // Deferred repair, asked only for the car's cell (what a search from there needs first).
    let mut deferred = start_field.clone();
    let mut deferred_total = 0usize;
    let cells: usize = drive.batches.iter().map(Vec::len).sum();
    for (batch, &car) in drive.batches.iter().zip(&drive.cars) {
        let repaired_before = deferred.repaired_cells();
        deferred.update_deferred(batch).expect("valid batch");
        let at_car = deferred.distance_repaired(car);
        deferred_total += deferred.repaired_cells() - repaired_before;
        let before = field.field().to_vec();
        let stats = field.update(batch).expect("valid batch");
        changed_total += before.iter().zip(field.field()).filter(|(a, b)| a != b).count();
        for &((column, row), cost) in batch {
            costs[row * SIDE + column] = cost;
        }
        let scratch = weighted_distance_field(SIDE, SIDE, &costs, drive.goal, 0.25).expect("valid");
        assert!(scratch.distances_m.iter().zip(field.field()).all(|(a, b)| a == b || (a - b).abs() < 1e-9));
        assert_eq!(at_car, field.distance(car));
        incremental_total += stats.expanded_cells;
        scratch_total += scratch.expanded_cells;
        worst_ratio = worst_ratio.min(scratch.expanded_cells as f64 / stats.expanded_cells.max(1) as f64);
    }
    let batches = drive.batches.len();
    eprintln!(
        "{name}: {batches} batches, {:.0} cells per batch, {:.0} distances changed per batch; expanded \
         per batch: incremental {:.0}, from scratch {:.0}, ratio {:.1}x on average (worst batch {worst_ratio:.1}x); \
         deferred and asked for the car's cell {:.0} ({:.1}x)",
        cells as f64 / batches as f64,
        changed_total as f64 / batches as f64,
        incremental_total as f64 / batches as f64,
        scratch_total as f64 / batches as f64,
        scratch_total as f64 / incremental_total.max(1) as f64,
        deferred_total as f64 / batches as f64,
        scratch_total as f64 / deferred_total.max(1) as f64,
    );
}

fn incremental(c: &mut Criterion) {
    for (unknown_cost, occlusion) in [(1.0, false), (1.0, true), (UNKNOWN_COST, false), (3.0, true)] {
        summary(
            &format!("variant unknown cost {unknown_cost}, occlusion {occlusion}"),
            &drive(unknown_cost, occlusion),
        );
    }
    let drive = drive(UNKNOWN_COST, true);
    summary("incremental_field/200x200", &drive);
    let start_field = IncrementalField::new(SIDE, SIDE, &drive.initial, drive.goal, 0.25).expect("valid");
    let mut group = c.benchmark_group("trajectory");
    group.sample_size(10);
    group.bench_function("incremental_field/200x200", |b| {
        b.iter(|| {
            let mut field = start_field.clone();
            for batch in &drive.batches {
                black_box(field.update(black_box(batch)).expect("valid batch"));
            }
            field
        });
    });
    group.bench_function("incremental_field_deferred/200x200", |b| {
        b.iter(|| {
            let mut field = start_field.clone();
            for (batch, &car) in drive.batches.iter().zip(&drive.cars) {
                field.update_deferred(black_box(batch)).expect("valid batch");
                black_box(field.distance_repaired(car));
            }
            field
        });
    });
    group.bench_function("field_from_scratch/200x200", |b| {
        b.iter(|| {
            let mut costs = drive.initial.clone();
            for batch in &drive.batches {
                for &((column, row), cost) in batch {
                    costs[row * SIDE + column] = cost;
                }
                black_box(weighted_distance_field(SIDE, SIDE, &costs, drive.goal, 0.25).expect("valid"));
            }
        });
    });
    group.finish();
}

/// The discovery drive of `scenarios::discovery_boxes` up to replan `steps` (the car moves 2 m
/// per replan): the planner and the car's pose and direction then.
fn drive_to(steps: usize) -> (HybridAStar, Scanner, Pose2, Option<Direction>) {
    let scenario = scenarios::discovery_boxes();
    let mut planner = HybridAStar::from_cell_states(scenario.config, scenario.unknown_map()).expect("valid");
    let mut scanner = Scanner::new(&scenario.truth, 15.0, 6.0);
    let (mut pose, mut direction) = (scenario.start, None);
    for _ in 0..steps {
        planner.update_cells(&scanner.scan(&scenario.truth, &pose)).expect("cells inside");
        let plan = planner.plan_from(&pose, direction, &scenario.goal).expect("valid request");
        let path = plan.path.expect("the box world is solvable");
        let next = 8.min(path.poses.len() - 1);
        (pose, direction) = (path.poses[next].pose, Some(path.poses[next].direction));
    }
    (planner, scanner, pose, direction)
}

fn hybrid_discovery(c: &mut Criterion) {
    let scenario = scenarios::discovery_boxes();
    let mut group = c.benchmark_group("trajectory");
    group.sample_size(20);
    for steps in [10, 30] {
        let (planner, mut scanner, pose, direction) = drive_to(steps);
        let seen = scanner.scan(&scenario.truth, &pose);
        eprintln!("hybrid_update_replan/400x400_step{steps}: {} cells seen", seen.len());
        group.bench_function(format!("hybrid_update_replan/400x400_step{steps}"), |b| {
            b.iter_batched(
                || planner.clone(),
                |mut planner| {
                    planner.update_cells(black_box(&seen)).expect("cells inside");
                    let plan = planner.plan_from(&pose, direction, &scenario.goal).expect("valid request");
                    // Returned, so that dropping the clone is not timed.
                    (planner, plan)
                },
                BatchSize::PerIteration,
            );
        });
    }
    let goal_cell = scenario.truth.cell_of(scenario.goal.position).expect("goal inside");
    let unknown_costs = vec![1.5; 400 * 400];
    group.bench_function("weighted_distance_field/400x400", |b| {
        b.iter(|| weighted_distance_field(400, 400, black_box(&unknown_costs), goal_cell, 0.25).expect("valid"));
    });
    group.bench_function("distance_field/400x400", |b| {
        b.iter(|| distance_field(black_box(&scenario.truth), goal_cell, Connectivity::Eight).expect("valid"));
    });
    let footprint = scenario.config.vehicle.footprint();
    let mut scanner = Scanner::new(&scenario.truth, 15.0, 6.0);
    let flips: Vec<Cell> = scanner.scan(&scenario.truth, &scenario.start).iter().map(|&(c, r, _)| (c, r)).collect();
    let mut grid = scenario.truth.clone();
    let mut checker = CollisionChecker::new(&grid, footprint);
    group
        .bench_function("collision_rebuild/400x400", |b| b.iter(|| CollisionChecker::new(black_box(&grid), footprint)));
    group.bench_function("collision_update_scan/400x400", |b| {
        b.iter(|| {
            for &(column, row) in &flips {
                let occupied = !grid.is_occupied(column, row);
                grid.set_occupied(column, row, occupied);
            }
            checker.update_cells(black_box(&grid), &flips);
        });
    });
    group.finish();
}

criterion_group!(benches, incremental, hybrid_discovery);
criterion_main!(benches);
