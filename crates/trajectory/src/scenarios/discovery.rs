//! The discovered-map fixture behind the `fixtures` feature, re-exported by
//! [`crate::scenarios`]: a 100 m x 100 m box world at 0.25 m cells that the demo car discovers
//! with a range scanner ([`Scanner`], line of sight) while it replans with
//! [`HybridAStar::update_cells`](crate::hybrid_astar::HybridAStar::update_cells). Shared by the
//! `incremental` bench and the `discovered_replan` example.

use crate::hybrid_astar::{CellMap, Goal, HybridAStarConfig, UnknownCells};
use common::geometry::{Pose2, Vec2};
use common::maps::OccupancyGrid;
use common::scan::CellState;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A planning problem on a map that starts unknown.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscoveryScenario {
    /// The true map (what the scanner sees).
    pub truth: OccupancyGrid,
    /// Start (rear-axle) pose.
    pub start: Pose2,
    /// The goal.
    pub goal: Goal,
    /// Planner settings (unknown cells traversable at cost 1.5).
    pub config: HybridAStarConfig,
}

impl DiscoveryScenario {
    /// The map as the car knows it at the start: every cell unknown.
    #[must_use]
    pub fn unknown_map(&self) -> CellMap {
        CellMap {
            columns: self.truth.columns(),
            rows: self.truth.rows(),
            cell_size_m: self.truth.cell_size_m(),
            origin: self.truth.origin(),
            states: vec![CellState::Unknown; self.truth.columns() * self.truth.rows()],
        }
    }
}

/// 400 x 400 cells of 0.25 m with a border and up to 70 seeded boxes of 1 m to 6 m (none in the
/// start and goal corners); the demo car from (6, 6) heading north-east to (92, 92) heading
/// north; 5 degree headings, 2 m primitives, at most 20000 expansions.
#[must_use]
pub fn discovery_boxes() -> DiscoveryScenario {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut truth = OccupancyGrid::new_free(400, 400, 0.25, Vec2::ZERO).expect("a valid grid size");
    truth.occupy_border();
    for _ in 0..70 {
        let (x, y) = (rng.random_range(0.0..95.0), rng.random_range(0.0..95.0));
        let (w, h) = (rng.random_range(1.0..6.0), rng.random_range(1.0..6.0));
        if (x < 15.0 && y < 15.0) || (x > 80.0 && y > 80.0) {
            continue;
        }
        for row in (y / 0.25) as usize..((y + h) / 0.25) as usize {
            for column in (x / 0.25) as usize..((x + w) / 0.25) as usize {
                truth.set_occupied(column, row, true);
            }
        }
    }
    let config = HybridAStarConfig {
        heading_bins: 72,
        step_m: 2.0,
        sample_step_m: 0.25,
        unknown_cells: UnknownCells::Traversable { cost_factor: 1.5 },
        max_expansions: 20_000,
        ..HybridAStarConfig::default()
    };
    DiscoveryScenario {
        truth,
        start: Pose2::new(6.0, 6.0, std::f64::consts::FRAC_PI_4),
        goal: Goal::pose(Pose2::new(92.0, 92.0, std::f64::consts::FRAC_PI_2)),
        config,
    }
}

/// A seeded 8 x 8-room maze (`maze(4, 8, 8, 6)`) scaled to 400 x 400 cells of 0.25 m: 8 m
/// corridors between 4 m walls; the demo car from the centre of room (0, 0) heading east to the
/// centre of room (7, 7) heading north; the settings of [`discovery_boxes`].
#[must_use]
pub fn discovery_maze() -> DiscoveryScenario {
    let small = super::fixtures::maze(4, 8, 8, 6).grid;
    let mut truth = OccupancyGrid::new_free(400, 400, 0.25, Vec2::ZERO).expect("a valid grid size");
    for row in 0..400 {
        for column in 0..400 {
            truth.set_occupied(column, row, small.is_occupied(column / 16, row / 16));
        }
    }
    DiscoveryScenario {
        truth,
        start: Pose2::new(8.0, 8.0, 0.0),
        goal: Goal::pose(Pose2::new(92.0, 92.0, std::f64::consts::FRAC_PI_2)),
        config: discovery_boxes().config,
    }
}

/// A range scanner over a true map that remembers which cells it has reported.
#[derive(Debug, Clone)]
pub struct Scanner {
    /// Range, metres: cells farther than this are not seen.
    pub range_m: f64,
    /// Cells closer than this are seen even behind an obstacle (the ring the next metres of
    /// driving sweep; a real car has close-range sensors for it), metres.
    pub near_m: f64,
    known: Vec<bool>,
}

/// True when the straight line between the two cell centres, sampled at a quarter cell, meets
/// no occupied cell before `to`.
fn visible(truth: &OccupancyGrid, from: (usize, usize), to: (usize, usize)) -> bool {
    let (dx, dy) = (to.0 as f64 - from.0 as f64, to.1 as f64 - from.1 as f64);
    let samples = (4.0 * dx.hypot(dy)).ceil() as usize;
    (1..samples).all(|k| {
        let t = k as f64 / samples as f64;
        let cell = ((from.0 as f64 + 0.5 + t * dx) as usize, (from.1 as f64 + 0.5 + t * dy) as usize);
        cell == to || !truth.is_occupied(cell.0, cell.1)
    })
}

impl Scanner {
    /// A scanner that has seen nothing of `truth` yet.
    #[must_use]
    pub fn new(truth: &OccupancyGrid, range_m: f64, near_m: f64) -> Self {
        Self { range_m, near_m, known: vec![false; truth.columns() * truth.rows()] }
    }

    /// Which cells have been reported, row-major.
    #[must_use]
    pub fn known(&self) -> &[bool] {
        &self.known
    }

    /// The cells seen from `pose` for the first time, with their true states (the mapper's
    /// change list); nothing outside the grid.
    pub fn scan(&mut self, truth: &OccupancyGrid, pose: &Pose2) -> Vec<(usize, usize, CellState)> {
        let Some(car) = truth.cell_of(pose.position()) else { return Vec::new() };
        let reach = (self.range_m / truth.cell_size_m()) as usize;
        let near = (self.near_m / truth.cell_size_m()) as usize;
        let mut seen = Vec::new();
        for row in car.1.saturating_sub(reach)..(car.1 + reach + 1).min(truth.rows()) {
            for column in car.0.saturating_sub(reach)..(car.0 + reach + 1).min(truth.columns()) {
                let (dc, dr) = (column.abs_diff(car.0), row.abs_diff(car.1));
                let squared = dc * dc + dr * dr;
                let index = truth.index(column, row);
                if squared <= reach * reach
                    && !self.known[index]
                    && (squared <= near * near || visible(truth, car, (column, row)))
                {
                    self.known[index] = true;
                    let state = if truth.is_occupied(column, row) { CellState::Occupied } else { CellState::Free };
                    seen.push((column, row, state));
                }
            }
        }
        seen
    }
}
