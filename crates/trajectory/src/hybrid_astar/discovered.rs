//! Hybrid A* on a map discovered on the way: a planner built from a tri-state map
//! ([`CellMap`] of [`CellState`]s), [`HybridAStar::update_cells`] that applies a mapper's changes
//! to the collision tables and to the cached holonomic field
//! ([`crate::grid_search::IncrementalField`]), whose repair is deferred: the next plan repairs
//! the cells it looks at on demand ([`crate::grid_search::IncrementalField::distance_repaired`]),
//! so the cells far behind the car whose distance the new cells changed cost nothing unless a
//! search reaches them. The checks a caller replans on:
//! [`HybridAStar::is_path_free`] and [`HybridAStar::path_cost`] against
//! [`HybridAStar::heuristic_m`].
//!
//! Unknown cells follow [`UnknownCells`](super::UnknownCells): blocked (they are obstacles for
//! the collision checks and the heuristic) or traversable at a cost factor (free for the
//! collision checks; the heuristic and the node costs charge the factor per metre over them).
//!
//! Read next: `planner.rs` (the search these feed).

use super::{Direction, Goal, HybridAStar, HybridAStarConfig, HybridAStarError, HybridPath, UnknownCells};
use common::geometry::{Pose2, Vec2};
use common::maps::OccupancyGrid;
use common::scan::CellState;

/// A tri-state map: `columns` x `rows` cells of `cell_size_m`, cell (0, 0) with its corner at
/// `origin`, states row-major from row 0 (as [`OccupancyGrid`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CellMap {
    /// Number of columns (cells along x).
    pub columns: usize,
    /// Number of rows (cells along y).
    pub rows: usize,
    /// Edge length of a cell, metres.
    pub cell_size_m: f64,
    /// The map position of the corner of cell (0, 0).
    pub origin: Vec2,
    /// Every cell's state, row-major.
    pub states: Vec<CellState>,
}

/// What one [`HybridAStar::update_cells`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GridUpdate {
    /// Cells whose state changed.
    pub changed_cells: usize,
    /// Cells whose collision occupancy flipped (the collision tables were updated around them).
    pub occupancy_changed_cells: usize,
    /// Cells whose holonomic cost factor changed, the cells near a flipped one whose blocking
    /// for the heuristic changed with it included (see `heuristic.rs`; their repair is queued for the next plan;
    /// [`HybridAStar::last_heuristic_repairs`] then says how many cells it expanded).
    pub heuristic_changed_cells: usize,
}

/// True when a cell in `state` is an obstacle for the collision checks under `unknown`.
fn blocks(state: CellState, unknown: UnknownCells) -> bool {
    match state {
        CellState::Free => false,
        CellState::Occupied => true,
        CellState::Unknown => unknown == UnknownCells::Blocked,
    }
}

impl HybridAStar {
    /// A planner for a partly known map; unknown cells are treated as `config.unknown_cells`
    /// says. Fails on an invalid configuration or a malformed map.
    pub fn from_cell_states(config: HybridAStarConfig, map: CellMap) -> Result<Self, HybridAStarError> {
        let invalid = |what: String| Err(HybridAStarError::InvalidMap(what));
        let Some(mut grid) = OccupancyGrid::new_free(map.columns, map.rows, map.cell_size_m, map.origin) else {
            return invalid(format!(
                "{} x {} cells of {} m at {:?}: sizes must be positive and finite",
                map.columns, map.rows, map.cell_size_m, map.origin
            ));
        };
        if map.states.len() != map.columns * map.rows {
            return invalid(format!("{} cell states for {} x {} cells", map.states.len(), map.columns, map.rows));
        }
        config.validate()?;
        for (index, &state) in map.states.iter().enumerate() {
            grid.set_occupied(index % map.columns, index / map.columns, blocks(state, config.unknown_cells));
        }
        let mut planner = Self::new(config, grid)?;
        planner.unknown_count = map.states.iter().filter(|&&s| s == CellState::Unknown).count();
        planner.states = map.states;
        Ok(planner)
    }

    /// The state of a cell (`None` outside the grid).
    #[must_use]
    pub fn cell_state(&self, column: usize, row: usize) -> Option<CellState> {
        (column < self.grid.columns() && row < self.grid.rows()).then(|| self.states[self.grid.index(column, row)])
    }

    /// Applies a mapper's changes (column, row, new state; a later entry for a cell wins): the
    /// collision occupancy and tables around the cells that flipped, and the cached holonomic
    /// field, whose repair is queued for the next plan to the same goal cell (a plan to another
    /// goal cell recomputes it from scratch). Afterwards a plan is the one a planner freshly built from the
    /// updated map would make. A cell outside the grid is an error and nothing is applied.
    pub fn update_cells(&mut self, changes: &[(usize, usize, CellState)]) -> Result<GridUpdate, HybridAStarError> {
        let (columns, rows) = (self.grid.columns(), self.grid.rows());
        if let Some(&(column, row, _)) = changes.iter().find(|&&(c, r, _)| c >= columns || r >= rows) {
            return Err(HybridAStarError::CellOutside(column, row));
        }
        let unknown = self.config.unknown_cells;
        let mut update = GridUpdate::default();
        let mut flipped = Vec::new();
        let mut touched = Vec::new();
        for &(column, row, state) in changes {
            let index = self.grid.index(column, row);
            let old = self.states[index];
            if old == state {
                continue;
            }
            update.changed_cells += 1;
            self.unknown_count =
                self.unknown_count + usize::from(state == CellState::Unknown) - usize::from(old == CellState::Unknown);
            self.states[index] = state;
            let blocked = blocks(state, unknown);
            if blocked != self.grid.is_occupied(column, row) {
                self.grid.set_occupied(column, row, blocked);
                self.inflation.set(column, row, blocked, |i| touched.push(i));
                flipped.push((column, row));
            }
            touched.push(index);
        }
        let columns = self.grid.columns();
        let cost_changes: Vec<_> =
            touched.iter().map(|&i| ((i % columns, i / columns), self.heuristic_factor(i))).collect();
        flipped.sort_unstable();
        flipped.dedup();
        update.occupancy_changed_cells = flipped.len();
        self.checker.update_cells(&self.grid, &flipped);
        if let Some(field) = self.holonomic.as_mut() {
            let stats = field.update_deferred(&cost_changes).expect("cells are inside the grid and factors are >= 1");
            update.heuristic_changed_cells = stats.changed_cells;
        }
        Ok(update)
    }

    /// Computes the holonomic field for `goal`'s cell now (from scratch, unless it is cached),
    /// so that the first plan to it does not pay for it: a 400 x 400 field takes about as long
    /// as a `distance_field` of that size. Fails as a plan would on a goal outside the grid or
    /// in an obstacle.
    pub fn prepare_heuristic(&mut self, goal: &Goal) -> Result<(), HybridAStarError> {
        if !goal.position.is_finite() {
            return Err(HybridAStarError::NotFinite("goal"));
        }
        let Some(goal_cell) = self.grid.cell_of(goal.position) else {
            return Err(HybridAStarError::GoalOutside(goal.position.x, goal.position.y));
        };
        self.holonomic_for(goal_cell)
    }

    /// Cells the cached holonomic field's repair expanded during the last plan (0 for a plan
    /// that computed the field from scratch or found nothing to repair).
    #[must_use]
    pub fn last_heuristic_repairs(&self) -> usize {
        self.last_heuristic_repairs
    }

    /// True when the vehicle is collision-free at every pose of `path` on the current map (with
    /// unknown cells blocked or not as configured): false once newly seen cells block it.
    #[must_use]
    pub fn is_path_free(&self, path: &HybridPath) -> bool {
        path.poses.iter().enumerate().all(|(index, p)| self.is_free_on(path, index, &p.pose))
    }

    /// The check a path's pose `index` is held to: within the start slack for its escape poses,
    /// the whole footprint for the rest.
    fn is_free_on(&self, path: &HybridPath, index: usize, pose: &Pose2) -> bool {
        self.checker.is_free(pose) || (index < path.escape_poses && self.is_free_within_slack(pose))
    }

    /// The cost on the current map of driving `path` from pose `from_index` on, in the search's
    /// units: the distance (times `reverse_penalty` in reverse, plus the unknown-cell extra over
    /// unknown cells), the steering penalty and one `switch_penalty_m` per change of direction
    /// after `from_index`; steering-change penalties are left out, so for a fresh plan it is at
    /// most its `cost`. `None` when a pose from `from_index` on collides or `from_index` is past
    /// the last pose.
    ///
    /// To tell whether a cheaper way may have opened, compare it with [`Self::heuristic_m`] at
    /// the pose: the heuristic is (up to the grid's 8-connected rounding) a lower bound on any
    /// path's cost, so a remaining cost close to it leaves nothing to gain from a replan.
    #[must_use]
    pub fn path_cost(&self, path: &HybridPath, from_index: usize) -> Option<f64> {
        if from_index >= path.poses.len() {
            return None;
        }
        let poses = &path.poses[from_index..];
        if !poses.iter().enumerate().all(|(i, p)| self.is_free_on(path, from_index + i, &p.pose)) {
            return None;
        }
        let c = &self.config;
        let extra_per_m = self.unknown_extra_per_m();
        let mut cost = 0.0;
        for pair in poses.windows(2) {
            let piece_m = pair[0].pose.position().distance(pair[1].pose.position());
            let penalty = if pair[1].direction == Direction::Reverse { c.reverse_penalty } else { 1.0 };
            cost += penalty * piece_m;
            if extra_per_m > 0.0 && self.over_unknown(&pair[1].pose) {
                cost += extra_per_m * penalty * piece_m;
            }
            let steer_rad = (pair[1].curvature_1pm * c.vehicle.wheelbase_m).atan();
            cost += c.steer_penalty_per_rad * steer_rad.abs() * piece_m;
            if pair[0].direction != pair[1].direction {
                cost += c.switch_penalty_m;
            }
        }
        Some(cost)
    }

    /// The cached holonomic distance (metres, weighted over unknown cells) from `pose` to the goal
    /// cell of the last plan, on the current map (repairing the field as far as it needs); `None`
    /// before a plan or outside the grid, infinity when unreachable.
    pub fn heuristic_m(&mut self, pose: &Pose2) -> Option<f64> {
        let cell = self.grid.cell_of(pose.position())?;
        Some(self.holonomic.as_mut()?.distance_repaired(cell))
    }
}
