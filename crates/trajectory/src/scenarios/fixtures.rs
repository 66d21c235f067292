//! The fixtures behind the `fixtures` feature, re-exported by [`crate::scenarios`]: reference
//! planning problems shared by the tests, the benches and the `hybrid_astar` example's data
//! files: the well-known Python Hybrid A* demo, a parking lot, parallel parking, a blocked street
//! and seeded mazes for a tiny vehicle.
//!
//! Each [`Scenario`] bundles the grid, the start, the goal and the planner configuration; the
//! files in `examples/data/` are these grids written by [`crate::grid_csv::grid_to_csv`] (checked
//! by a test in `tests/hybrid_astar.rs`).

use crate::hybrid_astar::{Goal, HybridAStarConfig, VehicleConfig};
use common::geometry::{Pose2, Vec2};
use common::maps::OccupancyGrid;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A complete Hybrid A* problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Short name, also the data file's stem.
    pub name: &'static str,
    /// The map.
    pub grid: OccupancyGrid,
    /// Start (rear-axle) pose.
    pub start: Pose2,
    /// The goal.
    pub goal: Goal,
    /// Planner settings.
    pub config: HybridAStarConfig,
}

/// Marks every cell whose centre lies in the axis-aligned rectangle [x0, x1] x [y0, y1] (metres).
fn fill(grid: &mut OccupancyGrid, (x0, y0): (f64, f64), (x1, y1): (f64, f64)) {
    for row in 0..grid.rows() {
        for column in 0..grid.columns() {
            let c = grid.cell_center(column, row);
            if c.x >= x0 && c.x <= x1 && c.y >= y0 && c.y <= y1 {
                grid.set_occupied(column, row, true);
            }
        }
    }
}

/// The Python reference demo: a 60 m x 60 m square with walls at x = 20 m (y 0..40 m) and
/// x = 40 m (y 20..60 m), start (10, 10, 90 deg), goal (50, 50, -90 deg), 2 m cells, 15 degree
/// headings, the demo car (wheelbase 3.0 m, 3.3 m ahead of the rear axle, 1.0 m behind, 2.0 m
/// wide, 0.6 rad steering).
#[must_use]
pub fn reference_demo() -> Scenario {
    let mut grid = OccupancyGrid::new_free(30, 30, 2.0, Vec2::ZERO).expect("a valid grid size");
    grid.occupy_border();
    // Columns 10 and 20 cover x in [20, 22) and [40, 42).
    for row in 0..20 {
        grid.set_occupied(10, row, true);
    }
    for row in 10..30 {
        grid.set_occupied(20, row, true);
    }
    Scenario {
        name: "reference_demo",
        grid,
        start: Pose2::new(10.0, 10.0, 90f64.to_radians()),
        goal: Goal::pose(Pose2::new(50.0, 50.0, (-90f64).to_radians())),
        config: HybridAStarConfig::default(),
    }
}

/// A 30 m x 17.5 m parking lot at 0.25 m cells with two rows of perpendicular slots (2.6 m
/// pitch, parked cars 4.8 m x 2.0 m, a 6.7 m aisle); the demo car starts in the aisle heading
/// east and must back into the empty fifth slot of the lower row, x = 14.9 m (goal heading north,
/// out of the slot, 0.6 m to spare on each side). 72 heading bins, 1 m primitives.
#[must_use]
pub fn parking_lot() -> Scenario {
    let mut grid = OccupancyGrid::new_free(120, 70, 0.25, Vec2::ZERO).expect("a valid grid size");
    grid.occupy_border();
    let empty_slot_x_m = 4.5 + 2.6 * 4.0;
    for slot in 0..8 {
        let x = 4.5 + 2.6 * f64::from(slot);
        if (x - empty_slot_x_m).abs() > 1e-9 {
            fill(&mut grid, (x - 1.0, 0.5), (x + 1.0, 5.3));
        }
        fill(&mut grid, (x - 1.0, 12.0), (x + 1.0, 16.8));
    }
    let config = HybridAStarConfig {
        heading_bins: 72,
        step_m: 1.0,
        sample_step_m: 0.25,
        steer_samples: 5,
        ..HybridAStarConfig::default()
    };
    Scenario {
        name: "parking_lot",
        grid,
        start: Pose2::new(3.0, 8.6, 0.0),
        goal: Goal::pose(Pose2::new(empty_slot_x_m, 2.0, 90f64.to_radians())),
        config,
    }
}

/// Parallel parking at 0.25 m cells: a 30 m x 10 m street with a curb along y = 0, cars parked
/// along it (4.8 m x 2.0 m) and a 7.2 m gap between two of them; the demo car starts in the
/// lane heading east and must reverse into the gap. 72 heading bins, 1 m primitives.
#[must_use]
pub fn parallel_parking() -> Scenario {
    let mut grid = OccupancyGrid::new_free(120, 40, 0.25, Vec2::ZERO).expect("a valid grid size");
    grid.occupy_border();
    fill(&mut grid, (0.0, 0.0), (30.0, 0.5));
    for x0 in [-2.4, 3.0, 15.0, 21.0] {
        fill(&mut grid, (x0, 0.75), (x0 + 4.8, 2.75));
    }
    let config = parking_lot().config;
    Scenario {
        name: "parallel_parking",
        grid,
        start: Pose2::new(4.0, 5.5, 0.0),
        goal: Goal::pose(Pose2::new(9.6, 1.75, 0.0)),
        config,
    }
}

/// A blocked street, the U-turn of the discovery runs with the map already known: a 60 m x 30 m
/// block of streets 7 m wide at 0.25 m cells (a 40 m x 10 m building in the middle, walls round
/// the outside), a road block across the southern street at x = 38..40 m, and the demo car grown
/// by a 0.25 m margin (4.8 m x 2.5 m, as the discovery runs plan it) heading east at (22, 6.5),
/// 16 m short of the block. The goal (46, 6.5) lies just beyond it: the car must turn round in
/// a street too narrow to do it in one go and drive round the building. The discovery runs'
/// search settings (36 headings, 1 m primitives, 0.5 m state cells).
#[must_use]
pub fn blocked_street() -> Scenario {
    let mut grid = OccupancyGrid::new_free(240, 120, 0.25, Vec2::ZERO).expect("a valid grid size");
    fill(&mut grid, (0.0, 0.0), (60.0, 3.0));
    fill(&mut grid, (0.0, 27.0), (60.0, 30.0));
    fill(&mut grid, (0.0, 0.0), (3.0, 30.0));
    fill(&mut grid, (57.0, 0.0), (60.0, 30.0));
    fill(&mut grid, (10.0, 10.0), (50.0, 20.0));
    fill(&mut grid, (38.0, 3.0), (40.0, 10.0));
    let vehicle = VehicleConfig { length_m: 4.8, rear_overhang_m: 1.25, width_m: 2.5, ..VehicleConfig::default() };
    let config = HybridAStarConfig {
        vehicle,
        heading_bins: 36,
        step_m: 1.0,
        sample_step_m: 0.25,
        steer_samples: 5,
        state_cell_m: Some(0.5),
        ..HybridAStarConfig::default()
    };
    Scenario {
        name: "blocked_street",
        grid,
        start: Pose2::new(22.0, 6.5, 0.0),
        goal: Goal::position(46.0, 6.5),
        config,
    }
}

/// The tiny vehicle for the mazes: wheelbase 0.5 m, 0.8 m x 0.5 m, 0.15 m rear overhang.
#[must_use]
pub fn tiny_vehicle() -> VehicleConfig {
    VehicleConfig { wheelbase_m: 0.5, length_m: 0.8, rear_overhang_m: 0.15, width_m: 0.5, max_steer_rad: 0.6 }
}

/// Planner settings for the tiny vehicle on 1 m cells.
#[must_use]
pub fn tiny_vehicle_config() -> HybridAStarConfig {
    HybridAStarConfig {
        vehicle: tiny_vehicle(),
        heading_bins: 36,
        steer_samples: 7,
        step_m: 1.0,
        sample_step_m: 0.25,
        switch_penalty_m: 2.0,
        analytic_range_m: 4.0,
        ..HybridAStarConfig::default()
    }
}

/// A seeded perfect maze of `width` x `height` rooms of 2 x 2 one-metre cells separated by
/// one-cell walls (a grid of 3 * width + 1 by 3 * height + 1 cells), built by a randomised
/// depth-first search; `extra_openings` walls are then removed to create loops. The start is
/// the centre of room (0, 0) and the goal the centre of the opposite corner room.
#[must_use]
pub fn maze(seed: u64, width: usize, height: usize, extra_openings: usize) -> Scenario {
    let (width, height) = (width.max(1), height.max(1));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (columns, rows) = (3 * width + 1, 3 * height + 1);
    let mut grid = OccupancyGrid::new_free(columns, rows, 1.0, Vec2::ZERO).expect("a valid grid size");
    for row in 0..rows {
        for column in 0..columns {
            grid.set_occupied(column, row, column % 3 == 0 || row % 3 == 0);
        }
    }
    let room_center = |room: (usize, usize)| (3 * room.0 + 1, 3 * room.1 + 1);
    let open_between = |grid: &mut OccupancyGrid, a: (usize, usize), b: (usize, usize)| {
        let (ca, cb) = (room_center(a), room_center(b));
        if a.0 == b.0 {
            let wall_row = 3 * a.1.max(b.1);
            for dc in 0..2 {
                grid.set_occupied(ca.0 + dc, wall_row, false);
            }
        } else {
            let wall_column = 3 * a.0.max(b.0);
            for dr in 0..2 {
                grid.set_occupied(wall_column, cb.1 + dr, false);
            }
        }
    };
    let mut visited = vec![false; width * height];
    let mut stack = vec![(0usize, 0usize)];
    visited[0] = true;
    while let Some(&room) = stack.last() {
        let mut options = Vec::with_capacity(4);
        if room.0 > 0 && !visited[room.1 * width + room.0 - 1] {
            options.push((room.0 - 1, room.1));
        }
        if room.0 + 1 < width && !visited[room.1 * width + room.0 + 1] {
            options.push((room.0 + 1, room.1));
        }
        if room.1 > 0 && !visited[(room.1 - 1) * width + room.0] {
            options.push((room.0, room.1 - 1));
        }
        if room.1 + 1 < height && !visited[(room.1 + 1) * width + room.0] {
            options.push((room.0, room.1 + 1));
        }
        if options.is_empty() {
            stack.pop();
            continue;
        }
        let next = options[rng.random_range(0..options.len())];
        open_between(&mut grid, room, next);
        visited[next.1 * width + next.0] = true;
        stack.push(next);
    }
    for _ in 0..extra_openings {
        let room = (rng.random_range(0..width), rng.random_range(0..height));
        if rng.random::<bool>() && room.0 + 1 < width {
            open_between(&mut grid, room, (room.0 + 1, room.1));
        } else if room.1 + 1 < height {
            open_between(&mut grid, room, (room.0, room.1 + 1));
        }
    }
    let center_m = |room: (usize, usize)| {
        let (c, r) = room_center(room);
        (c as f64 + 1.0, r as f64 + 1.0)
    };
    let (sx, sy) = center_m((0, 0));
    let (gx, gy) = center_m((width - 1, height - 1));
    Scenario {
        name: "maze",
        grid,
        start: Pose2::new(sx, sy, 0.0),
        goal: Goal::pose(Pose2::new(gx, gy, std::f64::consts::FRAC_PI_2)),
        config: tiny_vehicle_config(),
    }
}

/// The maze shipped as example data: seed 7, 5 x 5 rooms, 3 extra openings.
#[must_use]
pub fn example_maze() -> Scenario {
    maze(7, 5, 5, 3)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid_csv::grid_to_csv;

    #[test]
    fn csv_round_trips() {
        let scenario = reference_demo();
        let text = grid_to_csv(&scenario.grid);
        let back = OccupancyGrid::parse_csv(&text, "demo.csv", 2.0, Vec2::ZERO).unwrap();
        assert_eq!(back, scenario.grid);
        assert!(scenario.grid.is_occupied(10, 5) && !scenario.grid.is_occupied(10, 25));
        assert!(scenario.grid.is_occupied(20, 25) && !scenario.grid.is_occupied(20, 5));
    }

    #[test]
    fn mazes_are_deterministic_and_connected() {
        let a = maze(3, 4, 4, 2);
        assert_eq!(a, maze(3, 4, 4, 2));
        let start = a.grid.cell_of(a.start.position()).unwrap();
        let goal = a.grid.cell_of(a.goal.position).unwrap();
        let path = crate::grid_search::astar(&a.grid, start, goal, crate::grid_search::Connectivity::Four).unwrap();
        assert!(path.is_some());
    }
}
