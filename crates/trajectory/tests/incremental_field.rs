//! Property tests of the incremental holonomic field: after any sequence of random cost changes
//! it equals a from-scratch Dijkstra everywhere, a deferred repair answers exactly where it is
//! asked, and with binary costs it equals `grid_search::distance_field` bit for bit.

use common::Vec2;
use common::maps::OccupancyGrid;
use proptest::prelude::*;
use trajectory::grid_search::{Cell, Connectivity, IncrementalField, distance_field, weighted_distance_field};

/// A cost factor: mostly free, some blocked, some in between.
fn cost() -> impl Strategy<Value = f64> {
    prop_oneof![4 => Just(1.0), 2 => Just(f64::INFINITY), 1 => Just(1.5), 1 => 1.0f64..4.0]
}

/// A binary cost: free or blocked.
fn binary_cost() -> impl Strategy<Value = f64> {
    prop_oneof![3 => Just(1.0), 1 => Just(f64::INFINITY)]
}

/// A grid of 1..40 x 1..40 cells with its costs.
fn grid_costs(cost: fn() -> BoxedStrategy<f64>) -> impl Strategy<Value = (usize, usize, Vec<f64>)> {
    (1usize..40, 1usize..40).prop_flat_map(move |(columns, rows)| {
        (Just(columns), Just(rows), proptest::collection::vec(cost(), columns * rows))
    })
}

/// Batches of changes: cells picked modulo the grid size.
fn batches(cost: fn() -> BoxedStrategy<f64>) -> impl Strategy<Value = Vec<Vec<((usize, usize), f64)>>> {
    proptest::collection::vec(proptest::collection::vec(((0usize..40, 0usize..40), cost()), 0..60), 1..6)
}

fn any_cost() -> BoxedStrategy<f64> {
    cost().boxed()
}

fn any_binary_cost() -> BoxedStrategy<f64> {
    binary_cost().boxed()
}

fn close(a: f64, b: f64) -> bool {
    (a.is_infinite() && b.is_infinite() && a == b) || (a - b).abs() <= 1e-9 * (1.0 + b.abs())
}

fn wrap(columns: usize, rows: usize, cell: (usize, usize)) -> Cell {
    (cell.0 % columns, cell.1 % rows)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn incremental_equals_from_scratch(
        (columns, rows, mut costs) in grid_costs(any_cost), goal in (0usize..40, 0usize..40),
        batches in batches(any_cost), cell_size_m in 0.1f64..3.0,
    ) {
        let goal = wrap(columns, rows, goal);
        let mut field = IncrementalField::new(columns, rows, &costs, goal, cell_size_m).unwrap();
        for batch in batches {
            let batch: Vec<_> = batch.into_iter().map(|(cell, cost)| (wrap(columns, rows, cell), cost)).collect();
            for &((column, row), cost) in &batch {
                costs[row * columns + column] = cost;
            }
            let stats = field.update(&batch).unwrap();
            prop_assert!(stats.changed_cells <= batch.len());
            let reference = weighted_distance_field(columns, rows, &costs, goal, cell_size_m).unwrap();
            for (index, (&found, &expected)) in field.field().iter().zip(&reference.distances_m).enumerate() {
                prop_assert!(close(found, expected), "cell {index}: incremental {found}, Dijkstra {expected}");
            }
        }
    }

    #[test]
    fn deferred_repairs_answer_exactly_where_asked(
        (columns, rows, mut costs) in grid_costs(any_cost), goal in (0usize..40, 0usize..40),
        batches in batches(any_cost), asked in proptest::collection::vec((0usize..40, 0usize..40), 1..8),
    ) {
        let goal = wrap(columns, rows, goal);
        let mut field = IncrementalField::new(columns, rows, &costs, goal, 1.0).unwrap();
        for batch in batches {
            let batch: Vec<_> = batch.into_iter().map(|(cell, cost)| (wrap(columns, rows, cell), cost)).collect();
            for &((column, row), cost) in &batch {
                costs[row * columns + column] = cost;
            }
            field.update_deferred(&batch).unwrap();
            let reference = weighted_distance_field(columns, rows, &costs, goal, 1.0).unwrap();
            for &cell in &asked {
                let (column, row) = wrap(columns, rows, cell);
                let found = field.distance_repaired((column, row));
                let expected = reference.distances_m[row * columns + column];
                prop_assert!(found == expected, "cell {:?}: deferred {found}, Dijkstra {expected}", (column, row));
            }
        }
        field.repair_all();
        prop_assert!(field.is_repaired());
        let reference = weighted_distance_field(columns, rows, &costs, goal, 1.0).unwrap();
        prop_assert_eq!(field.field(), &reference.distances_m[..]);
    }

    /// With the repair focused (D* Lite order) on a cell that moves between batches and between
    /// questions: every answer is still Dijkstra's, bit for bit.
    #[test]
    fn focused_deferred_repairs_answer_exactly_where_asked(
        (columns, rows, mut costs) in grid_costs(any_cost), goal in (0usize..40, 0usize..40),
        batches in batches(any_cost),
        asked in proptest::collection::vec(((0usize..40, 0usize..40), (0usize..40, 0usize..40)), 1..8),
    ) {
        let goal = wrap(columns, rows, goal);
        let mut field = IncrementalField::new(columns, rows, &costs, goal, 1.0).unwrap();
        for batch in batches {
            let batch: Vec<_> = batch.into_iter().map(|(cell, cost)| (wrap(columns, rows, cell), cost)).collect();
            for &((column, row), cost) in &batch {
                costs[row * columns + column] = cost;
            }
            field.update_deferred(&batch).unwrap();
            let reference = weighted_distance_field(columns, rows, &costs, goal, 1.0).unwrap();
            for &(focus, cell) in &asked {
                field.set_focus(wrap(columns, rows, focus));
                let (column, row) = wrap(columns, rows, cell);
                let found = field.distance_repaired((column, row));
                let expected = reference.distances_m[row * columns + column];
                prop_assert!(found == expected, "cell {:?}: focused {found}, Dijkstra {expected}", (column, row));
            }
        }
        field.repair_all();
        prop_assert!(field.is_repaired());
        let reference = weighted_distance_field(columns, rows, &costs, goal, 1.0).unwrap();
        prop_assert_eq!(field.field(), &reference.distances_m[..]);
    }

    /// Any input, NaN, negative and out-of-range ones included: a typed error or a field, never
    /// a panic, and a rejected batch changes nothing.
    #[test]
    fn bad_input_is_an_error_not_a_panic(
        columns in 0usize..6, rows in 0usize..6, goal in (0usize..8, 0usize..8),
        costs in proptest::collection::vec(prop_oneof![Just(f64::NAN), -2.0f64..5.0, Just(f64::INFINITY)], 0..40),
        changes in proptest::collection::vec(((0usize..8, 0usize..8), prop_oneof![Just(f64::NAN), -2.0f64..5.0]), 0..6),
    ) {
        let Ok(mut field) = IncrementalField::new(columns, rows, &costs, goal, 1.0) else { return Ok(()) };
        let before = field.field().to_vec();
        match field.update(&changes) {
            Ok(_) => prop_assert!(field.is_repaired()),
            Err(_) => prop_assert_eq!(field.field(), &before[..]),
        }
        let _ = field.update_deferred(&changes);
        for &(cell, _) in &changes {
            let _ = field.distance_repaired(cell);
        }
    }

    #[test]
    fn binary_costs_equal_distance_field(
        (columns, rows, mut costs) in grid_costs(any_binary_cost), goal in (0usize..40, 0usize..40),
        batches in batches(any_binary_cost),
    ) {
        let goal = wrap(columns, rows, goal);
        costs[goal.1 * columns + goal.0] = 1.0;
        let mut field = IncrementalField::new(columns, rows, &costs, goal, 0.25).unwrap();
        let mut grid = OccupancyGrid::new_free(columns, rows, 0.25, Vec2::ZERO).unwrap();
        for (index, cost) in costs.iter().enumerate() {
            grid.set_occupied(index % columns, index / columns, cost.is_infinite());
        }
        prop_assert_eq!(field.field(), &distance_field(&grid, goal, Connectivity::Eight).unwrap()[..]);
        for batch in batches {
            // The goal stays free (distance_field refuses a blocked source).
            let batch: Vec<_> = batch
                .into_iter()
                .map(|(cell, cost)| (wrap(columns, rows, cell), cost))
                .filter(|(cell, _)| *cell != goal)
                .collect();
            for &((column, row), cost) in &batch {
                grid.set_occupied(column, row, cost.is_infinite());
            }
            field.update(&batch).unwrap();
            // Bit for bit, not only within a tolerance.
            prop_assert_eq!(field.field(), &distance_field(&grid, goal, Connectivity::Eight).unwrap()[..]);
        }
    }
}

/// A wall closing near the goal of an open 400 x 400 grid changes the distances of most cells
/// (the way round it is longer for everything behind it). Asked about a cell beside the wall,
/// the focused repair (focus on that cell) expands under a third of the cells that plain LPA*
/// order, which repairs every cell nearer the goal first, expands (3.7x fewer when written);
/// both answer Dijkstra's distance.
#[test]
fn a_focused_repair_expands_fewer_cells_for_the_same_answer() {
    let side = 400;
    let goal = (200, 10);
    let wall: Vec<(Cell, f64)> = (160..240).map(|column| ((column, 20), f64::INFINITY)).collect();
    let asked = (200, 60);
    let mut costs = vec![1.0; side * side];
    let repairs = |focus: Option<Cell>| {
        let mut field = IncrementalField::new(side, side, &costs, goal, 0.25).unwrap();
        field.update_deferred(&wall).unwrap();
        if let Some(focus) = focus {
            field.set_focus(focus);
        }
        let before = field.repaired_cells();
        (field.distance_repaired(asked), field.repaired_cells() - before)
    };
    let (plain_m, plain_cells) = repairs(None);
    let (focused_m, focused_cells) = repairs(Some(asked));
    for ((column, row), cost) in &wall {
        costs[row * side + column] = *cost;
    }
    let reference = weighted_distance_field(side, side, &costs, goal, 0.25).unwrap();
    assert_eq!(plain_m, reference.distances_m[asked.1 * side + asked.0]);
    assert_eq!(focused_m, plain_m);
    assert!(focused_cells * 3 < plain_cells, "focused {focused_cells} cells, plain {plain_cells}");
}

/// A repair that would change most of the field (a wall cutting a 100 x 100 grid in two, with
/// the gap far from the goal) stops after a quarter of the cells and computes the field from
/// scratch: the answers are Dijkstra's, nothing is left pending, and the work is at most that
/// quarter plus one from-scratch field.
#[test]
fn a_repair_that_outgrows_a_quarter_of_the_grid_is_finished_from_scratch() {
    let side = 100;
    let goal = (50, 5);
    let mut costs = vec![1.0; side * side];
    let wall: Vec<(Cell, f64)> = (0..side - 2).map(|column| ((column, 10), f64::INFINITY)).collect();
    let mut field = IncrementalField::new(side, side, &costs, goal, 0.5).unwrap();
    field.update_deferred(&wall).unwrap();
    let before = field.repaired_cells();
    let found = field.distance_repaired((50, 90));
    let work = field.repaired_cells() - before;
    for ((column, row), cost) in &wall {
        costs[row * side + column] = *cost;
    }
    let reference = weighted_distance_field(side, side, &costs, goal, 0.5).unwrap();
    assert_eq!(found, reference.distances_m[90 * side + 50]);
    assert!(field.is_repaired(), "the from-scratch field leaves nothing pending");
    assert_eq!(field.field(), &reference.distances_m[..]);
    let cells = side * side;
    assert!(work > cells / 4 && work <= cells / 4 + cells, "{work} cells expanded");
}
