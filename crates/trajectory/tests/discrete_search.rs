//! Property tests of the discrete searches on random grids: A* costs equal Dijkstra's, A* paths
//! are connected and collision-free, and following the dynamic-programming policy reaches the
//! goal in exactly value-many steps.

use common::Vec2;
use common::maps::OccupancyGrid;
use proptest::prelude::*;
use trajectory::dynamic_programming::{Action, Policy, StochasticConfig, StochasticPolicy, TurnCosts, turn_policy};
use trajectory::grid_search::{
    Connectivity, GridSearchError, Heuristic, astar, astar_with, dijkstra, is_valid_path, path_cost_m,
};

/// A random grid of 1..24 x 1..24 cells with about `density` of them occupied.
fn random_grid() -> impl Strategy<Value = OccupancyGrid> {
    (1usize..24, 1usize..24, 0.0f64..0.45, any::<u64>(), 0.1f64..3.0).prop_map(
        |(columns, rows, density, seed, size)| {
            let mut grid =
                OccupancyGrid::new_free(columns, rows, size, Vec2::new(-1.0, 2.0)).expect("sizes are positive");
            let mut state = seed | 1;
            for row in 0..rows {
                for column in 0..columns {
                    // xorshift64: enough randomness for obstacle layouts.
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    grid.set_occupied(column, row, (state % 10_000) as f64 / 10_000.0 < density);
                }
            }
            grid
        },
    )
}

fn cell_in(grid: &OccupancyGrid, pick: (usize, usize)) -> (usize, usize) {
    (pick.0 % grid.columns(), pick.1 % grid.rows())
}

fn connectivity() -> impl Strategy<Value = Connectivity> {
    prop_oneof![Just(Connectivity::Four), Just(Connectivity::Eight)]
}

proptest! {
    #[test]
    fn astar_cost_equals_dijkstra_and_paths_are_valid(
        mut grid in random_grid(), start in (0usize..100, 0usize..100), goal in (0usize..100, 0usize..100),
        connectivity in connectivity(),
    ) {
        let start = cell_in(&grid, start);
        let goal = cell_in(&grid, goal);
        grid.set_occupied(start.0, start.1, false);
        grid.set_occupied(goal.0, goal.1, false);
        let by_astar = astar(&grid, start, goal, connectivity).unwrap();
        let by_dijkstra = dijkstra(&grid, start, goal, connectivity).unwrap();
        prop_assert_eq!(by_astar.is_some(), by_dijkstra.is_some());
        if let (Some(a), Some(d)) = (by_astar, by_dijkstra) {
            prop_assert!((a.cost_m - d.cost_m).abs() < 1e-9 * (1.0 + d.cost_m), "A* {} Dijkstra {}", a.cost_m, d.cost_m);
            prop_assert_eq!(a.cells.first().copied(), Some(start));
            prop_assert_eq!(a.cells.last().copied(), Some(goal));
            prop_assert!(is_valid_path(&grid, &a.cells, connectivity));
            prop_assert!((path_cost_m(&grid, &a.cells) - a.cost_m).abs() < 1e-9 * (1.0 + a.cost_m));
            prop_assert!(a.expansions <= d.expansions);
            for heuristic in [Heuristic::Zero, Heuristic::Euclidean, Heuristic::Manhattan, Heuristic::Octile] {
                match astar_with(&grid, start, goal, connectivity, heuristic) {
                    Ok(path) => {
                        let path = path.expect("reachable with any heuristic");
                        prop_assert!((path.cost_m - d.cost_m).abs() < 1e-9 * (1.0 + d.cost_m), "{:?}", heuristic);
                    }
                    Err(e) => prop_assert_eq!(e, GridSearchError::InadmissibleHeuristic(Heuristic::Manhattan, Connectivity::Eight)),
                }
            }
        }
    }

    #[test]
    fn blocked_or_outside_endpoints_are_errors(grid in random_grid(), pick in (0usize..100, 0usize..100)) {
        let cell = cell_in(&grid, pick);
        let outside = (grid.columns() + pick.0, cell.1);
        prop_assert!(astar(&grid, outside, cell, Connectivity::Eight).is_err());
        prop_assert!(dijkstra(&grid, cell, outside, Connectivity::Four).is_err());
        if grid.is_occupied(cell.0, cell.1) {
            prop_assert!(astar(&grid, cell, cell, Connectivity::Four).is_err());
            prop_assert!(Policy::compute(&grid, cell).is_err());
        }
    }

    #[test]
    fn following_the_policy_takes_value_many_steps(mut grid in random_grid(), goal in (0usize..100, 0usize..100)) {
        let goal = cell_in(&grid, goal);
        grid.set_occupied(goal.0, goal.1, false);
        let policy = Policy::compute(&grid, goal).unwrap();
        for row in 0..grid.rows() {
            for column in 0..grid.columns() {
                let Some(value) = policy.value((column, row)) else {
                    prop_assert!(policy.action((column, row)).is_none());
                    continue;
                };
                let mut at = (column, row);
                let mut steps = 0;
                while let Some(action) = policy.action(at) {
                    at = action.apply(&grid, at).expect("the policy stays on the grid");
                    prop_assert!(!grid.is_occupied(at.0, at.1));
                    steps += 1;
                    prop_assert!(steps <= value);
                }
                prop_assert_eq!(at, goal);
                prop_assert_eq!(steps, value);
                // The value is the 4-connected shortest path length.
                let shortest = astar(&grid, (column, row), goal, Connectivity::Four).unwrap().unwrap();
                prop_assert_eq!(shortest.cells.len() - 1, value as usize);
            }
        }
    }

    #[test]
    fn stochastic_values_are_finite_and_certain_moves_match_the_deterministic_values(
        mut grid in random_grid(), goal in (0usize..100, 0usize..100), p in 0.3f64..1.0,
    ) {
        let goal = cell_in(&grid, goal);
        grid.set_occupied(goal.0, goal.1, false);
        let deterministic = Policy::compute(&grid, goal).unwrap();
        // A collision ends the lesson's episode at a fixed cost; make it dearer than any path so
        // that the values are comparable with step counts.
        let config = StochasticConfig { success_probability: p, collision_cost: 1e4, tolerance: 1e-9, ..StochasticConfig::default() };
        let stochastic = StochasticPolicy::compute(&grid, goal, &config).unwrap();
        prop_assert!(stochastic.converged);
        let certain = StochasticPolicy::compute(&grid, goal, &StochasticConfig { success_probability: 1.0, ..config }).unwrap();
        for row in 0..grid.rows() {
            for column in 0..grid.columns() {
                let cell = (column, row);
                match deterministic.value(cell) {
                    Some(steps) => {
                        prop_assert!(stochastic.value(cell).is_finite());
                        prop_assert!(stochastic.value(cell) + 1e-6 >= f64::from(steps));
                        prop_assert!((certain.value(cell) - f64::from(steps)).abs() < 1e-6);
                    }
                    None => prop_assert!(stochastic.value(cell).is_infinite()),
                }
            }
        }
    }

    #[test]
    fn turn_policy_routes_are_legal_and_no_shorter_than_free_moves(
        mut grid in random_grid(), start in (0usize..100, 0usize..100), goal in (0usize..100, 0usize..100),
        heading in 0usize..4, costs in (0.0f64..5.0, 0.5f64..2.0, 0.0f64..30.0),
    ) {
        let start = cell_in(&grid, start);
        let goal = cell_in(&grid, goal);
        grid.set_occupied(start.0, start.1, false);
        grid.set_occupied(goal.0, goal.1, false);
        let costs = TurnCosts { right: costs.0, straight: costs.1, left: costs.2 };
        let plan = turn_policy(&grid, start, Action::ALL[heading], goal, &costs).unwrap();
        let free_moves = Policy::compute(&grid, goal).unwrap().value(start);
        let Some(plan) = plan else { return Ok(()) };
        prop_assert!(free_moves.is_some(), "a turn route exists only where a free route does");
        prop_assert!(plan.steps.len() >= free_moves.unwrap_or(0) as usize);
        let mut at = (start, Action::ALL[heading]);
        let mut cost = 0.0;
        for &(cell, facing, turn) in &plan.steps {
            prop_assert_eq!((cell, facing), at);
            let next_heading = turn.apply(facing);
            let next = next_heading.apply(&grid, cell).expect("stays on the grid");
            prop_assert!(!grid.is_occupied(next.0, next.1));
            cost += match turn {
                trajectory::dynamic_programming::GridTurn::Right => costs.right,
                trajectory::dynamic_programming::GridTurn::Straight => costs.straight,
                trajectory::dynamic_programming::GridTurn::Left => costs.left,
            };
            at = (next, next_heading);
        }
        prop_assert_eq!(at.0, goal);
        prop_assert!((cost - plan.cost).abs() < 1e-9 * (1.0 + cost));
    }
}
