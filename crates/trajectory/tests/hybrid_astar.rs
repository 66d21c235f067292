//! Hybrid A* on the shared scenarios (reference demo, parking lot, mazes): every plan is checked
//! pose by pose for collisions and kinematic reachability; plus bad requests, determinism, the
//! trajectory conversion, the example data files and the one-off footprint test on the lot.

use common::Vec2;
use common::geometry::Pose2;
use common::maps::OccupancyGrid;
use common::units::angle_diff;
use proptest::prelude::*;
use trajectory::collision::{collides_brute_force, footprint_collides};
use trajectory::hybrid_astar::{
    Direction, Goal, HybridAStar, HybridAStarConfig, HybridAStarError, HybridPath, is_single_primitive,
};
use trajectory::scenarios::{self, Scenario};

/// Checks a path: starts at the start, ends at the goal, every pose collision-free (by the brute
/// force reference), every pose one primitive away from its predecessor.
fn check_path(scenario: &Scenario, path: &HybridPath) {
    let config = &scenario.config;
    let first = path.poses.first().expect("a path has poses").pose;
    assert!(first.position().distance(scenario.start.position()) < 1e-9);
    let last = path.poses.last().expect("a path has poses").pose;
    assert!(last.position().distance(scenario.goal.position) < 1e-6, "ends at {last:?}");
    if let Some(heading) = scenario.goal.heading_rad {
        assert!(angle_diff(last.heading_rad, heading).abs() < 1e-6);
    }
    let footprint = config.vehicle.footprint();
    let max_piece_m = config.sample_step_m.min(scenario.grid.cell_size_m());
    for (i, p) in path.poses.iter().enumerate() {
        assert!(!collides_brute_force(&scenario.grid, &footprint.at(&p.pose)), "pose {i} collides: {p:?}");
        if i > 0 {
            let previous = &path.poses[i - 1].pose;
            assert!(
                is_single_primitive(previous, &p.pose, config.vehicle.max_curvature_1pm(), max_piece_m),
                "pose {i} is not one primitive from pose {}: {previous:?} -> {:?}",
                i - 1,
                p.pose
            );
        }
    }
    assert!(path.length_m >= scenario.start.position().distance(scenario.goal.position) - 1e-9);
}

fn solve(scenario: &Scenario) -> HybridPath {
    let mut planner = HybridAStar::new(scenario.config, scenario.grid.clone()).expect("valid config");
    let plan = planner.plan(&scenario.start, &scenario.goal).expect("valid request");
    let path = plan.path.unwrap_or_else(|| panic!("{} not solved after {} expansions", scenario.name, plan.expansions));
    eprintln!(
        "{}: {} expansions, {:.1} m, {} switches",
        scenario.name,
        plan.expansions,
        path.length_m,
        path.direction_switches()
    );
    check_path(scenario, &path);
    path
}

#[test]
fn reference_demo_is_solved() {
    solve(&scenarios::reference_demo());
}

#[test]
fn parking_lot_is_solved_with_reverse() {
    let scenario = scenarios::parking_lot();
    let path = solve(&scenario);
    assert!(path.poses.iter().any(|p| p.direction == Direction::Reverse), "backs into the slot");
}

// The pipeline's parking world checks the ego's box with `footprint_collides` every tick.
#[test]
fn the_parking_slot_is_free_and_its_neighbour_is_taken() {
    let scenario = scenarios::parking_lot();
    let footprint = scenario.config.vehicle.footprint();
    let heading_rad = scenario.goal.heading_rad.expect("the slot has a heading");
    let slot = Pose2::new(scenario.goal.position.x, scenario.goal.position.y, heading_rad);
    assert!(!footprint_collides(&scenario.grid, &footprint.at(&slot)));
    assert!(!footprint_collides(&scenario.grid, &footprint.at(&scenario.start)));
    let neighbour = Pose2::new(slot.x_m - 2.6, slot.y_m, heading_rad);
    assert!(footprint_collides(&scenario.grid, &footprint.at(&neighbour)));
    let path = solve(&scenario);
    assert!(path.poses.iter().all(|p| !footprint_collides(&scenario.grid, &footprint.at(&p.pose))));
}

#[test]
fn parallel_parking_is_solved_with_reverse() {
    let path = solve(&scenarios::parallel_parking());
    assert!(path.poses.iter().any(|p| p.direction == Direction::Reverse), "backs into the gap");
}

#[test]
fn a_blocked_street_is_left_by_turning_round_in_it() {
    let scenario = scenarios::blocked_street();
    let path = solve(&scenario);
    assert!(path.direction_switches() >= 1, "the street is too narrow to turn in one go");
    // Round the building: far longer than the 24 m straight through the block.
    assert!(path.length_m > 90.0, "{} m", path.length_m);
}

#[test]
fn example_maze_is_solved_by_the_tiny_vehicle() {
    solve(&scenarios::example_maze());
}

#[test]
fn forward_only_uses_dubins() {
    let mut scenario = scenarios::reference_demo();
    scenario.config.allow_reverse = false;
    // Arriving heading south at (50, 50) needs a turn the 16 m corridor cannot hold without
    // reversing; heading north it is a forward drive.
    scenario.goal = Goal::pose(Pose2::new(50.0, 50.0, 90f64.to_radians()));
    let path = solve(&scenario);
    assert!(path.poses.iter().all(|p| p.direction == Direction::Forward));
}

#[test]
fn goal_without_heading() {
    let mut scenario = scenarios::reference_demo();
    scenario.goal = Goal::position(50.0, 50.0);
    solve(&scenario);
}

#[test]
fn plans_are_deterministic_and_the_heuristic_is_reused() {
    let scenario = scenarios::parking_lot();
    let mut planner = HybridAStar::new(scenario.config, scenario.grid.clone()).unwrap();
    assert_eq!(planner.cached_heuristic_goal(), None);
    let first = planner.plan(&scenario.start, &scenario.goal).unwrap();
    let goal_cell = scenario.grid.cell_of(scenario.goal.position);
    assert_eq!(planner.cached_heuristic_goal(), goal_cell);
    let second = planner.plan(&scenario.start, &scenario.goal).unwrap();
    assert_eq!(first, second);
    let fresh = HybridAStar::new(scenario.config, scenario.grid.clone()).unwrap().plan(&scenario.start, &scenario.goal);
    assert_eq!(fresh.unwrap(), first);
}

#[test]
fn start_at_the_goal_is_a_one_pose_path() {
    let scenario = scenarios::reference_demo();
    let mut planner = HybridAStar::new(scenario.config, scenario.grid.clone()).unwrap();
    let path = planner.plan(&scenario.start, &Goal::pose(scenario.start)).unwrap().path.unwrap();
    assert_eq!((path.poses.len(), path.length_m), (1, 0.0));
}

#[test]
fn unreachable_goal_is_no_path_quickly() {
    let mut scenario = scenarios::reference_demo();
    // Close the gap above the first wall: the goal side is cut off.
    for row in 20..30 {
        scenario.grid.set_occupied(10, row, true);
    }
    let mut planner = HybridAStar::new(scenario.config, scenario.grid.clone()).unwrap();
    let plan = planner.plan(&scenario.start, &scenario.goal).unwrap();
    assert_eq!((plan.path, plan.expansions), (None, 0));
}

#[test]
fn expansion_limit_gives_no_path() {
    // Forward only, the demo goal (heading south) cannot be reached: the search stops at the cap.
    let mut scenario = scenarios::reference_demo();
    scenario.config.allow_reverse = false;
    scenario.config.max_expansions = 500;
    let mut planner = HybridAStar::new(scenario.config, scenario.grid.clone()).unwrap();
    let plan = planner.plan(&scenario.start, &scenario.goal).unwrap();
    assert_eq!((plan.path, plan.expansions), (None, 500));
}

#[test]
fn bad_requests_are_errors() {
    let scenario = scenarios::reference_demo();
    let mut planner = HybridAStar::new(scenario.config, scenario.grid.clone()).unwrap();
    let goal = scenario.goal;
    let check = |planner: &mut HybridAStar, start: Pose2, goal: Goal, expected: HybridAStarError| {
        assert_eq!(planner.plan(&start, &goal).unwrap_err(), expected);
    };
    check(&mut planner, Pose2::new(-5.0, 10.0, 0.0), goal, HybridAStarError::StartOutside(-5.0, 10.0));
    check(&mut planner, Pose2::new(21.0, 10.0, 0.0), goal, HybridAStarError::StartInCollision(21.0, 10.0));
    check(&mut planner, Pose2::new(f64::NAN, 10.0, 0.0), goal, HybridAStarError::NotFinite("start"));
    check(&mut planner, scenario.start, Goal::position(70.0, 1.0), HybridAStarError::GoalOutside(70.0, 1.0));
    check(&mut planner, scenario.start, Goal::position(41.0, 50.0), HybridAStarError::GoalInCollision(41.0, 50.0));
    let bad = HybridAStarConfig { heading_bins: 0, ..HybridAStarConfig::default() };
    assert!(matches!(HybridAStar::new(bad, scenario.grid.clone()), Err(HybridAStarError::InvalidConfig(_))));
}

#[test]
fn path_converts_to_a_trajectory() {
    let path = solve(&scenarios::parking_lot());
    let trajectory = path.to_trajectory(common::Stamp::from_nanos(5), 2.0);
    assert!(trajectory.health.is_nominal());
    assert_eq!(trajectory.points.len(), path.poses.len());
    assert!(trajectory.points.windows(2).all(|w| w[0].stamp <= w[1].stamp));
    assert!(trajectory.points.iter().any(|p| p.speed_mps < 0.0));
    let last = trajectory.points.last().unwrap();
    let expected_s = path.length_m / 2.0;
    assert!((last.stamp.as_secs_f64() - expected_s).abs() < 0.05 * expected_s + 1e-6);
    assert!(!path.to_trajectory(common::Stamp::ZERO, f64::NAN).health.is_nominal());
    // The stage-style call never fails: errors and no path are degraded, empty trajectories.
    let scenario = scenarios::parking_lot();
    let mut planner = HybridAStar::new(scenario.config, scenario.grid.clone()).unwrap();
    let planned = planner.plan_trajectory(common::Stamp::ZERO, &scenario.start, &scenario.goal, 2.0);
    assert!(planned.health.is_nominal() && planned.points.len() == path.poses.len());
    let inside_a_car = Pose2::new(4.5, 3.0, 0.0);
    let failed = planner.plan_trajectory(common::Stamp::ZERO, &inside_a_car, &scenario.goal, 2.0);
    assert!(failed.points.is_empty() && !failed.health.is_nominal());
}

#[test]
fn example_data_files_match_the_scenarios() {
    // Regenerate with UPDATE_EXPECT=1 after changing a scenario.
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/data");
    for scenario in [
        scenarios::reference_demo(),
        scenarios::parking_lot(),
        scenarios::parallel_parking(),
        scenarios::example_maze(),
    ] {
        let file = data.join(format!("{}.csv", scenario.name));
        let expected = scenarios::grid_to_csv(&scenario.grid);
        if std::env::var_os("UPDATE_EXPECT").is_some() {
            std::fs::write(&file, &expected).unwrap();
        }
        let found = std::fs::read_to_string(&file).unwrap_or_default();
        assert!(found == expected, "{} is stale; rerun with UPDATE_EXPECT=1", file.display());
        let parsed = OccupancyGrid::parse_csv(&found, "data", scenario.grid.cell_size_m(), Vec2::ZERO).unwrap();
        assert_eq!(parsed, scenario.grid);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Random small mazes with random free start and goal rooms and headings: when a path is
    /// found, every pose is collision-free and one primitive from its predecessor.
    #[test]
    fn random_maze_paths_are_valid(
        seed in 0u64..10_000, size in 2usize..5, openings in 0usize..4,
        start_room in (0usize..5, 0usize..5), goal_room in (0usize..5, 0usize..5),
        start_heading in -3.1f64..3.1, goal_heading in -3.1f64..3.1, reverse in any::<bool>(),
    ) {
        let mut scenario = scenarios::maze(seed, size, size, openings);
        let room = |r: (usize, usize)| ((3 * (r.0 % size) + 2) as f64, (3 * (r.1 % size) + 2) as f64);
        let (sx, sy) = room(start_room);
        let (gx, gy) = room(goal_room);
        scenario.start = Pose2::new(sx, sy, start_heading);
        scenario.goal = Goal::pose(Pose2::new(gx, gy, goal_heading));
        scenario.config.allow_reverse = reverse;
        scenario.config.max_expansions = 20_000;
        let mut planner = HybridAStar::new(scenario.config, scenario.grid.clone()).unwrap();
        let plan = planner.plan(&scenario.start, &scenario.goal).unwrap();
        if reverse {
            // With reverse every room of a connected maze is reachable at any heading.
            prop_assert!(plan.path.is_some(), "not solved: {} expansions", plan.expansions);
        }
        if let Some(path) = &plan.path {
            check_path(&scenario, path);
        }
    }
}

/// A 20 m x 20 m area at 0.5 m cells with a few random axis-aligned boxes.
fn random_boxes_grid(boxes: &[(f64, f64, f64, f64)]) -> OccupancyGrid {
    let mut grid = OccupancyGrid::new_free(40, 40, 0.5, Vec2::ZERO).expect("valid size");
    for &(x, y, w, h) in boxes {
        for row in 0..40 {
            for column in 0..40 {
                let c = grid.cell_center(column, row);
                if c.x >= x && c.x <= x + w && c.y >= y && c.y <= y + h {
                    grid.set_occupied(column, row, true);
                }
            }
        }
    }
    grid
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Random boxes, random collision-free start and goal poses for the demo car: every pose of
    /// a found path is collision-free and one primitive from its predecessor.
    #[test]
    fn random_box_map_paths_are_valid(
        boxes in proptest::collection::vec((0.0f64..18.0, 0.0f64..18.0, 0.5f64..4.0, 0.5f64..4.0), 0..6),
        start in (3.0f64..17.0, 3.0f64..17.0, -3.1f64..3.1),
        goal in (3.0f64..17.0, 3.0f64..17.0, -3.1f64..3.1),
        reverse in any::<bool>(),
    ) {
        let grid = random_boxes_grid(&boxes);
        let config = HybridAStarConfig {
            heading_bins: 36,
            step_m: 1.0,
            sample_step_m: 0.5,
            allow_reverse: reverse,
            max_expansions: 5_000,
            ..HybridAStarConfig::default()
        };
        let scenario = Scenario {
            name: "random_boxes",
            grid,
            start: Pose2::new(start.0, start.1, start.2),
            goal: Goal::pose(Pose2::new(goal.0, goal.1, goal.2)),
            config,
        };
        let mut planner = HybridAStar::new(scenario.config, scenario.grid.clone()).unwrap();
        match planner.plan(&scenario.start, &scenario.goal) {
            Ok(plan) => {
                if let Some(path) = &plan.path {
                    check_path(&scenario, path);
                }
            }
            Err(HybridAStarError::StartInCollision(..) | HybridAStarError::GoalInCollision(..)) => {
                let footprint = scenario.config.vehicle.footprint();
                let start_hit = collides_brute_force(&scenario.grid, &footprint.at(&scenario.start));
                let goal_pose = Pose2::new(goal.0, goal.1, goal.2);
                let goal_hit = collides_brute_force(&scenario.grid, &footprint.at(&goal_pose));
                prop_assert!(start_hit || goal_hit, "rejected a free start and goal");
            }
            Err(other) => prop_assert!(false, "unexpected error {other}"),
        }
    }
}
