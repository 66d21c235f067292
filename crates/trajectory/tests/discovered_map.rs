//! Hybrid A* on a map discovered on the way: cell updates give the plan a fresh planner would
//! make, the locally updated collision tables answer as rebuilt ones, pessimistic plans avoid
//! unknown cells and optimistic ones occupied cells, a car revealing a maze replans to the goal
//! on collision-free poses, plans respect the direction the car is rolling in, and bad updates
//! are typed errors.

use common::Vec2;
use common::geometry::Pose2;
use common::maps::OccupancyGrid;
use common::scan::CellState;
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trajectory::collision::{CollisionChecker, Footprint, collides_brute_force};
use trajectory::hybrid_astar::{
    CellMap, Direction, Goal, HybridAStar, HybridAStarConfig, HybridAStarError, HybridPath, UnknownCells,
};
use trajectory::scenarios;

/// The true states of a grid.
fn states_of(grid: &OccupancyGrid) -> Vec<CellState> {
    grid.cells().iter().map(|&o| if o { CellState::Occupied } else { CellState::Free }).collect()
}

fn map_of(grid: &OccupancyGrid, states: Vec<CellState>) -> CellMap {
    CellMap {
        columns: grid.columns(),
        rows: grid.rows(),
        cell_size_m: grid.cell_size_m(),
        origin: grid.origin(),
        states,
    }
}

/// The grid's states with the cells of columns `columns` and rows `rows` unknown.
fn with_unknown(grid: &OccupancyGrid, columns: std::ops::Range<usize>, rows: std::ops::Range<usize>) -> Vec<CellState> {
    let mut states = states_of(grid);
    for row in rows {
        for column in columns.clone() {
            states[grid.index(column, row)] = CellState::Unknown;
        }
    }
    states
}

/// The changes that turn `from` into `to`.
fn changes(grid: &OccupancyGrid, from: &[CellState], to: &[CellState]) -> Vec<(usize, usize, CellState)> {
    (0..from.len()).filter(|&i| from[i] != to[i]).map(|i| (i % grid.columns(), i / grid.columns(), to[i])).collect()
}

/// `grid` with the unknown cells of `states` occupied too.
fn unknown_occupied(grid: &OccupancyGrid, states: &[CellState]) -> OccupancyGrid {
    let mut blocked = grid.clone();
    for (i, state) in states.iter().enumerate() {
        if *state == CellState::Unknown {
            blocked.set_occupied(i % grid.columns(), i / grid.columns(), true);
        }
    }
    blocked
}

fn assert_free_on(grid: &OccupancyGrid, footprint: Footprint, path: &HybridPath) {
    for (i, p) in path.poses.iter().enumerate() {
        assert!(!collides_brute_force(grid, &footprint.at(&p.pose)), "pose {i} collides: {p:?}");
    }
}

fn optimistic(config: HybridAStarConfig, cost_factor: f64) -> HybridAStarConfig {
    HybridAStarConfig { unknown_cells: UnknownCells::Traversable { cost_factor }, ..config }
}

#[test]
fn an_update_then_a_plan_is_a_fresh_planners_plan() {
    let scenario = scenarios::reference_demo();
    let grid = &scenario.grid;
    let truth = states_of(grid);
    // The middle section (between the walls) starts unknown and is revealed in two steps.
    let start_states = with_unknown(grid, 11..20, 1..29);
    let half_states = with_unknown(grid, 11..20, 15..29);
    for config in [scenario.config, optimistic(scenario.config, 1.5), optimistic(scenario.config, 1.0)] {
        let mut planner = HybridAStar::from_cell_states(config, map_of(grid, start_states.clone())).unwrap();
        let first = planner.plan(&scenario.start, &scenario.goal).unwrap();
        for states in [&half_states, &truth] {
            let update = planner.update_cells(&changes(grid, &start_states, states)).unwrap();
            assert!(update.changed_cells > 0);
            let replanned = planner.plan(&scenario.start, &scenario.goal).unwrap();
            let mut fresh = HybridAStar::from_cell_states(config, map_of(grid, states.clone())).unwrap();
            assert_eq!(replanned, fresh.plan(&scenario.start, &scenario.goal).unwrap());
            // Back to the start states for the next step.
            planner.update_cells(&changes(grid, states, &start_states)).unwrap();
            assert_eq!(planner.plan(&scenario.start, &scenario.goal).unwrap(), first);
        }
    }
    // A fully known tri-state map plans as the grid does.
    let mut from_states = HybridAStar::from_cell_states(scenario.config, map_of(grid, truth)).unwrap();
    let mut from_grid = HybridAStar::new(scenario.config, grid.clone()).unwrap();
    assert_eq!(
        from_states.plan(&scenario.start, &scenario.goal).unwrap(),
        from_grid.plan(&scenario.start, &scenario.goal).unwrap()
    );
}

#[test]
fn locally_updated_collision_tables_answer_as_rebuilt_ones() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let footprint = Footprint { front_m: 3.3, rear_m: 1.0, width_m: 2.0 };
    let mut grid = OccupancyGrid::new_free(120, 80, 0.25, Vec2::ZERO).unwrap();
    for _ in 0..300 {
        grid.set_occupied(rng.random_range(0..120), rng.random_range(0..80), true);
    }
    let mut checker = CollisionChecker::new(&grid, footprint);
    for round in 0..12 {
        // A cluster of flips (a scan's worth) or, every fourth round, flips all over the grid.
        let (cx, cy) = (rng.random_range(0..120usize), rng.random_range(0..80usize));
        let spread = if round % 4 == 3 { 200 } else { 12 };
        let mut flipped = Vec::new();
        for _ in 0..60 {
            let column = (cx + rng.random_range(0..spread)).saturating_sub(spread / 2).min(119);
            let row = (cy + rng.random_range(0..spread)).saturating_sub(spread / 2).min(79);
            let occupied = !grid.is_occupied(column, row);
            grid.set_occupied(column, row, occupied);
            flipped.push((column, row));
        }
        checker.update_cells(&grid, &flipped);
        let fresh = CollisionChecker::new(&grid, footprint);
        for _ in 0..2_000 {
            let pose =
                Pose2::new(rng.random_range(-1.0..31.0), rng.random_range(-1.0..21.0), rng.random_range(-3.2..3.2));
            assert_eq!(checker.is_free(&pose), fresh.is_free(&pose), "round {round}, {pose:?}");
            let point = pose.position();
            assert!(checker.clearance_m(point) <= fresh.clearance_m(point));
            let cap_m = footprint.circumradius_m() + 0.25;
            assert!(checker.clearance_m(point) >= fresh.clearance_m(point).min(cap_m) - 1e-6);
        }
    }
}

/// The demo with the bottom of the middle section unknown: the way under the second wall
/// narrows from 18 m to 8 m unless the unknown part may be crossed.
fn demo_with_unknown() -> (scenarios::Scenario, Vec<CellState>) {
    let scenario = scenarios::reference_demo();
    let states = with_unknown(&scenario.grid, 11..20, 1..6);
    (scenario, states)
}

#[test]
fn pessimistic_plans_never_cross_unknown_cells() {
    let (scenario, states) = demo_with_unknown();
    let mut planner = HybridAStar::from_cell_states(scenario.config, map_of(&scenario.grid, states.clone())).unwrap();
    let path = planner.plan(&scenario.start, &scenario.goal).unwrap().path.expect("the way above the unknown part");
    assert_free_on(&unknown_occupied(&scenario.grid, &states), scenario.config.vehicle.footprint(), &path);
    // The goal inside an unknown region is in collision.
    let mut hidden_goal = states;
    hidden_goal[scenario.grid.index(25, 25)] = CellState::Unknown;
    let mut planner = HybridAStar::from_cell_states(scenario.config, map_of(&scenario.grid, hidden_goal)).unwrap();
    assert!(matches!(planner.plan(&scenario.start, &scenario.goal), Err(HybridAStarError::GoalInCollision(..))));
}

#[test]
fn optimistic_plans_never_cross_occupied_cells() {
    // Every way passes under the second wall, through the unknown part, around an obstacle in it.
    let mut scenario = scenarios::reference_demo();
    let mut states = with_unknown(&scenario.grid, 11..23, 1..10);
    for column in 14..16 {
        for row in 2..5 {
            states[scenario.grid.index(column, row)] = CellState::Occupied;
            scenario.grid.set_occupied(column, row, true);
        }
    }
    let config = optimistic(scenario.config, 1.0);
    let mut planner = HybridAStar::from_cell_states(config, map_of(&scenario.grid, states.clone())).unwrap();
    let path = planner.plan(&scenario.start, &scenario.goal).unwrap().path.expect("solvable");
    assert_free_on(&scenario.grid, config.vehicle.footprint(), &path);
    let over_unknown = path
        .poses
        .iter()
        .filter(|p| {
            scenario
                .grid
                .cell_of(p.pose.position())
                .is_some_and(|(c, r)| states[scenario.grid.index(c, r)] == CellState::Unknown)
        })
        .count();
    assert!(over_unknown > 0, "the free-space assumption drives through the unknown part");
    // A high cost factor keeps the same search off the unknown part where it can.
    let mut costly = HybridAStar::from_cell_states(optimistic(config, 50.0), map_of(&scenario.grid, states)).unwrap();
    let costly_path = costly.plan(&scenario.start, &scenario.goal).unwrap().path.expect("solvable");
    assert!(costly_path.cost > path.cost);
}

#[test]
fn a_car_revealing_a_maze_replans_to_the_goal_on_free_poses() {
    let scenario = scenarios::maze(3, 5, 5, 2);
    let grid = &scenario.grid;
    let truth = states_of(grid);
    let config = HybridAStarConfig { max_expansions: 50_000, ..optimistic(scenario.config, 1.2) };
    let mut known = vec![CellState::Unknown; truth.len()];
    let mut planner = HybridAStar::from_cell_states(config, map_of(grid, known.clone())).unwrap();
    let footprint = config.vehicle.footprint();
    let (scan_radius_m, drive_poses) = (3.0, 6);
    let mut pose = scenario.start;
    let mut direction = None;
    let mut replans = 0;
    for _ in 0..200 {
        // Reveal the true state of every cell within the scan radius.
        let mut seen = Vec::new();
        for (i, state) in truth.iter().enumerate() {
            let (column, row) = (i % grid.columns(), i / grid.columns());
            if known[i] == CellState::Unknown
                && grid.cell_center(column, row).distance(pose.position()) <= scan_radius_m
            {
                known[i] = *state;
                seen.push((column, row, *state));
            }
        }
        planner.update_cells(&seen).unwrap();
        let plan = planner.plan_from(&pose, direction, &scenario.goal).unwrap();
        replans += 1;
        let path = plan.path.unwrap_or_else(|| panic!("no path from {pose:?} after {} expansions", plan.expansions));
        assert!(planner.is_path_free(&path));
        let steps = drive_poses.min(path.poses.len() - 1);
        for p in &path.poses[..=steps] {
            assert!(!collides_brute_force(grid, &footprint.at(&p.pose)), "drove into {p:?}");
        }
        if steps + 1 == path.poses.len() {
            let last = path.poses[steps].pose;
            assert!(last.position().distance(scenario.goal.position) < 1e-6);
            assert!(replans > 3, "the maze took {replans} plans");
            return;
        }
        pose = path.poses[steps].pose;
        direction = Some(path.poses[steps].direction);
    }
    panic!("did not reach the goal after {replans} plans");
}

#[test]
fn plans_respect_the_direction_the_car_is_rolling_in() {
    let grid = OccupancyGrid::new_free(40, 30, 1.0, Vec2::ZERO).unwrap();
    let config = HybridAStarConfig { switch_penalty_m: 50.0, step_m: 1.5, ..HybridAStarConfig::default() };
    let mut planner = HybridAStar::new(config, grid).unwrap();
    let start = Pose2::new(20.0, 15.0, 0.0);
    let goal = Goal::pose(Pose2::new(15.0, 15.0, 0.0));
    let at_rest = planner.plan(&start, &goal).unwrap().path.expect("open field");
    assert_eq!(at_rest.poses[1].direction, Direction::Reverse, "backs up 5 m");
    let rolling_back = planner.plan_from(&start, Some(Direction::Reverse), &goal).unwrap().path.expect("open field");
    assert_eq!(rolling_back.cost, at_rest.cost);
    let rolling_on = planner.plan_from(&start, Some(Direction::Forward), &goal).unwrap().path.expect("open field");
    assert!(rolling_on.cost > at_rest.cost, "{} vs {}", rolling_on.cost, at_rest.cost);
    if rolling_on.poses[1].direction == Direction::Reverse {
        assert!(rolling_on.cost >= at_rest.cost + config.switch_penalty_m - 1e-9);
    }
}

#[test]
fn newly_seen_obstacles_block_the_path_and_costs_compare_with_the_heuristic() {
    let grid = OccupancyGrid::new_free(60, 30, 0.5, Vec2::ZERO).unwrap();
    let mut planner = HybridAStar::new(HybridAStarConfig::default(), grid).unwrap();
    assert_eq!(planner.heuristic_m(&Pose2::new(1.0, 1.0, 0.0)), None);
    let start = Pose2::new(5.0, 7.5, 0.0);
    let goal = Goal::pose(Pose2::new(25.0, 7.5, 0.0));
    assert_eq!(planner.prepare_heuristic(&Goal::position(31.0, 1.0)), Err(HybridAStarError::GoalOutside(31.0, 1.0)));
    planner.prepare_heuristic(&goal).unwrap();
    assert_eq!(planner.cached_heuristic_goal(), Some((50, 15)));
    assert!(planner.heuristic_m(&start).is_some_and(|h| (h - 20.0).abs() < 1e-9));
    let path = planner.plan(&start, &goal).unwrap().path.expect("open field");
    assert!(planner.is_path_free(&path));
    let remaining = planner.path_cost(&path, 0).expect("free");
    assert!(remaining <= path.cost + 1e-9 && remaining >= path.length_m - 1e-9, "{remaining} vs {}", path.cost);
    let heuristic_m = planner.heuristic_m(&start).expect("planned");
    assert!(heuristic_m <= remaining + 1e-9 && heuristic_m > 0.9 * 20.0);
    assert_eq!(planner.path_cost(&path, path.poses.len() - 1), Some(0.0));
    assert_eq!(planner.path_cost(&path, path.poses.len()), None);
    // A wall across the middle of the straight path.
    let wall: Vec<_> = (0..30).map(|row| (30, row, CellState::Occupied)).collect();
    let update = planner.update_cells(&wall).unwrap();
    assert_eq!((update.changed_cells, update.occupancy_changed_cells), (30, 30));
    // The heuristic also blocks the cells within the footprint's 1 m rear-axle clearance of the
    // wall (two cells either side), where no collision-free pose has its rear axle: 5 x 30.
    assert_eq!(update.heuristic_changed_cells, 150);
    assert!(!planner.is_path_free(&path));
    assert_eq!(planner.path_cost(&path, 0), None);
    assert_eq!(planner.heuristic_m(&start), Some(f64::INFINITY));
    assert!(planner.last_heuristic_repairs() == 0, "the plan before the update had nothing to repair");
    assert_eq!(planner.plan(&start, &goal).unwrap().path, None);
    assert_eq!(planner.cell_state(30, 3), Some(CellState::Occupied));
    assert_eq!(planner.cell_state(60, 3), None);
}

#[test]
fn bad_maps_and_updates_are_errors() {
    let grid = OccupancyGrid::new_free(10, 10, 1.0, Vec2::ZERO).unwrap();
    let config = HybridAStarConfig::default();
    let mut planner = HybridAStar::from_cell_states(config, map_of(&grid, states_of(&grid))).unwrap();
    let before = planner.clone().grid().clone();
    let outside = [(3, 3, CellState::Occupied), (10, 2, CellState::Occupied)];
    assert_eq!(planner.update_cells(&outside), Err(HybridAStarError::CellOutside(10, 2)));
    assert_eq!(planner.grid(), &before);
    assert_eq!(planner.update_cells(&[]).unwrap(), Default::default());
    let short = CellMap { states: vec![CellState::Free; 99], ..map_of(&grid, Vec::new()) };
    assert!(matches!(HybridAStar::from_cell_states(config, short), Err(HybridAStarError::InvalidMap(_))));
    let empty = CellMap { columns: 0, rows: 0, ..map_of(&grid, Vec::new()) };
    assert!(matches!(HybridAStar::from_cell_states(config, empty), Err(HybridAStarError::InvalidMap(_))));
    let nan_size = CellMap { cell_size_m: f64::NAN, ..map_of(&grid, states_of(&grid)) };
    assert!(matches!(HybridAStar::from_cell_states(config, nan_size), Err(HybridAStarError::InvalidMap(_))));
    for cost_factor in [0.5, f64::NAN, f64::INFINITY] {
        let bad = optimistic(config, cost_factor);
        let result = HybridAStar::from_cell_states(bad, map_of(&grid, states_of(&grid)));
        assert!(matches!(result, Err(HybridAStarError::InvalidConfig(_))), "{cost_factor}");
    }
}

fn cell_state() -> impl Strategy<Value = CellState> {
    prop_oneof![5 => Just(CellState::Free), 1 => Just(CellState::Occupied), 2 => Just(CellState::Unknown)]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    /// Random tri-state maps for the tiny vehicle and random batches of changes (some outside
    /// the grid): an update is an error that changes nothing or leaves the planner planning as
    /// a fresh one built from the same map, pessimistic or optimistic; never a panic.
    #[test]
    fn updates_plan_as_fresh_planners(
        states in proptest::collection::vec(cell_state(), 20 * 20),
        batches in proptest::collection::vec(
            proptest::collection::vec((0usize..22, 0usize..21, cell_state()), 0..40), 1..4),
        cost_factor in prop_oneof![Just(None), (1.0f64..3.0).prop_map(Some)],
    ) {
        let grid = OccupancyGrid::new_free(20, 20, 1.0, Vec2::ZERO).unwrap();
        let keep_free = |column: usize, row: usize| (1..4).contains(&column) && (1..4).contains(&row)
            || (16..19).contains(&column) && (16..19).contains(&row);
        let mut states = states;
        for (i, state) in states.iter_mut().enumerate() {
            if keep_free(i % 20, i / 20) {
                *state = CellState::Free;
            }
        }
        let mut config = HybridAStarConfig { max_expansions: 2_000, ..scenarios::tiny_vehicle_config() };
        if let Some(cost_factor) = cost_factor {
            config = optimistic(config, cost_factor);
        }
        let start = Pose2::new(2.0, 2.0, 0.5);
        let goal = Goal::pose(Pose2::new(17.5, 17.5, 1.5));
        let mut planner = HybridAStar::from_cell_states(config, map_of(&grid, states.clone())).unwrap();
        let first = planner.plan(&start, &goal).unwrap();
        prop_assert_eq!(&first, &HybridAStar::from_cell_states(config, map_of(&grid, states.clone())).unwrap().plan(&start, &goal).unwrap());
        for batch in batches {
            let batch: Vec<_> = batch.into_iter().filter(|&(c, r, _)| !keep_free(c, r)).collect();
            let outside = batch.iter().any(|&(c, r, _)| c >= 20 || r >= 20);
            match planner.update_cells(&batch) {
                Err(HybridAStarError::CellOutside(..)) => prop_assert!(outside),
                Err(other) => prop_assert!(false, "unexpected error {other}"),
                Ok(_) => {
                    prop_assert!(!outside);
                    for &(column, row, state) in &batch {
                        states[row * 20 + column] = state;
                    }
                }
            }
            let mut fresh = HybridAStar::from_cell_states(config, map_of(&grid, states.clone())).unwrap();
            prop_assert_eq!(planner.plan(&start, &goal).unwrap(), fresh.plan(&start, &goal).unwrap());
        }
    }
}

#[test]
fn a_start_inside_the_slack_is_led_out_and_one_beyond_it_is_refused() {
    // A wall along the bottom (y in [1.0, 1.25)); the car's right side reaches 1.15 m, 0.1 m into it.
    let mut grid = OccupancyGrid::new_free(80, 40, 0.25, Vec2::ZERO).unwrap();
    for column in 0..80 {
        grid.set_occupied(column, 4, true);
    }
    let start = Pose2::new(4.0, 2.15, 0.0);
    let goal = Goal::pose(Pose2::new(15.0, 5.0, 0.0));
    let strict = HybridAStarConfig { step_m: 1.0, sample_step_m: 0.25, ..HybridAStarConfig::default() };
    let mut refusing = HybridAStar::new(strict, grid.clone()).unwrap();
    assert_eq!(refusing.plan(&start, &goal), Err(HybridAStarError::StartInCollision(4.0, 2.15)));
    let mut planner = HybridAStar::new(HybridAStarConfig { start_slack_m: 0.25, ..strict }, grid).unwrap();
    let path = planner.plan(&start, &goal).unwrap().path.expect("led out of the wall");
    assert!(path.escape_poses >= 1, "the start itself overlaps");
    assert!(path.escape_poses < path.poses.len());
    assert!(!planner.checker().is_free(&path.poses[0].pose));
    assert!(path.poses[path.escape_poses..].iter().all(|p| planner.checker().is_free(&p.pose)));
    assert!(planner.is_path_free(&path), "the escape is held to the shrunk footprint");
    assert!(planner.path_cost(&path, 0).is_some());
    assert!(path.poses.last().unwrap().pose.position().distance(goal.position) < 1e-6);
    // 0.4 m into the wall is beyond the 0.25 m slack.
    let deeper = Pose2::new(4.0, 1.85, 0.0);
    assert_eq!(planner.plan(&deeper, &goal), Err(HybridAStarError::StartInCollision(4.0, 1.85)));
    // A slack that leaves no footprint is a configuration error.
    let bad = HybridAStarConfig { start_slack_m: 1.0, ..strict };
    assert!(matches!(bad.validate(), Err(HybridAStarError::InvalidConfig(_))));
}
