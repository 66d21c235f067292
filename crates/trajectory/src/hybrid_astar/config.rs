//! Hybrid A*'s settings: the vehicle ([`VehicleConfig`]), the search ([`HybridAStarConfig`])
//! with their validation, how cells not yet seen are treated ([`UnknownCells`]), and the typed
//! errors of a request ([`HybridAStarError`]).
//!
//! Read next: `path.rs` (requests and results), then `planner.rs`.

use crate::collision::Footprint;
use serde::{Deserialize, Serialize};

/// The vehicle: kinematic bicycle about the rear axle with a rectangular body.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleConfig {
    /// Distance between the axles, metres.
    pub wheelbase_m: f64,
    /// Body length, metres.
    pub length_m: f64,
    /// Distance from the rear axle to the rear bumper, metres.
    pub rear_overhang_m: f64,
    /// Body width, metres.
    pub width_m: f64,
    /// Largest steering angle of the front wheels, radians.
    pub max_steer_rad: f64,
}

impl Default for VehicleConfig {
    /// The reference demo's car: wheelbase 3.0 m, 4.3 m long (3.3 m ahead of the rear axle,
    /// 1.0 m behind), 2.0 m wide, 0.6 rad maximum steering.
    fn default() -> Self {
        Self { wheelbase_m: 3.0, length_m: 4.3, rear_overhang_m: 1.0, width_m: 2.0, max_steer_rad: 0.6 }
    }
}

impl VehicleConfig {
    /// The footprint about the rear axle.
    #[must_use]
    pub fn footprint(&self) -> Footprint {
        Footprint { front_m: self.length_m - self.rear_overhang_m, rear_m: self.rear_overhang_m, width_m: self.width_m }
    }

    /// Curvature at full steering lock, 1/m.
    #[must_use]
    pub fn max_curvature_1pm(&self) -> f64 {
        self.max_steer_rad.tan() / self.wheelbase_m
    }

    /// Turning radius of the rear axle at full lock, metres.
    #[must_use]
    pub fn min_turning_radius_m(&self) -> f64 {
        1.0 / self.max_curvature_1pm()
    }
}

/// How a planner built from a partly unknown map ([`CellState::Unknown`](common::scan::CellState))
/// treats the cells nobody has seen. A planner built from an `OccupancyGrid` has none, so the
/// choice does not matter there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum UnknownCells {
    /// Pessimistic: unknown cells are obstacles (for collision checks and the heuristic).
    #[default]
    Blocked,
    /// Optimistic: unknown cells may be driven through, every metre over them costing
    /// `cost_factor` (>= 1) times a metre over free cells, in the node cost and in the holonomic
    /// heuristic alike.
    Traversable {
        /// Cost multiplier for driving over an unknown cell (>= 1; 1 is the free-space assumption).
        cost_factor: f64,
    },
}

impl UnknownCells {
    /// The holonomic cost factor of an unknown cell: infinity when blocked.
    #[must_use]
    pub fn cost_factor(self) -> f64 {
        match self {
            UnknownCells::Blocked => f64::INFINITY,
            UnknownCells::Traversable { cost_factor } => cost_factor,
        }
    }
}

/// Every parameter of the search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HybridAStarConfig {
    /// The vehicle.
    pub vehicle: VehicleConfig,
    /// Number of heading cells in a full turn (24 is 15 degrees).
    pub heading_bins: usize,
    /// Number of steering angles per direction, evenly spaced in [-max, max] (at least 2; an odd
    /// count includes straight ahead).
    pub steer_samples: usize,
    /// Length of one motion primitive, metres (more than a cell diagonal, so that successors
    /// leave their parent's cell).
    pub step_m: f64,
    /// Spacing of the collision checks along primitives and analytic expansions, and of the
    /// output poses, metres (capped at the cell size).
    pub sample_step_m: f64,
    /// Whether the vehicle may reverse (Reeds-Shepp) or only drive forward (Dubins).
    pub allow_reverse: bool,
    /// Multiplier on the distance driven in reverse (>= 1).
    pub reverse_penalty: f64,
    /// Cost added per change of driving direction, metres.
    pub switch_penalty_m: f64,
    /// Cost per metre driven per radian of steering.
    pub steer_penalty_per_rad: f64,
    /// Cost per radian of steering change between consecutive primitives, metres.
    pub steer_change_penalty_m_per_rad: f64,
    /// Weight on the heuristic (1 keeps it admissible for the distance part; larger is greedier
    /// and faster).
    pub heuristic_weight: f64,
    /// Analytic expansion is tried on every popped node whose holonomic heuristic to the goal is
    /// below this, and on every `ceil(distance / analytic_range_m)`-th popped node beyond, metres.
    pub analytic_range_m: f64,
    /// How many of the cheapest analytic candidates are collision-checked per attempt.
    pub analytic_candidates: usize,
    /// The search gives up (no path) after this many expansions.
    pub max_expansions: usize,
    /// How unknown cells of a tri-state map are treated (default [`UnknownCells::Blocked`]).
    #[serde(default)]
    pub unknown_cells: UnknownCells,
    /// Side of the search's position cells, metres: a node whose pose falls in a position cell
    /// and heading bin already closed is pruned. `None` uses the occupancy grid's cells (right
    /// for a small lot); on a large map a coarser state lattice (0.5 to 1 m) keeps a search
    /// that must back up, turn round or go a long way about from expanding near-duplicates of
    /// every pose, while collisions are still checked on the fine grid.
    #[serde(default)]
    pub state_cell_m: Option<f64>,
    /// A start pose whose footprint overlaps an obstacle, but is free once shrunk by this much on
    /// every side, metres, is planned from rather than refused: the moves out of it are checked
    /// with the shrunk footprint until a pose is free with the whole one (within about a car
    /// length), and the path says how many of its poses that took
    /// ([`HybridPath::escape_poses`](super::HybridPath::escape_poses)). 0 (the default) refuses
    /// every overlapping start. Meant for a footprint planned with a safety margin, with the
    /// margin as the slack: a car that drifted into its margin can still be led out of it.
    #[serde(default)]
    pub start_slack_m: f64,
}

impl Default for HybridAStarConfig {
    /// The reference demo's settings (2 m cells): 15 degree headings, 3 m primitives.
    fn default() -> Self {
        Self {
            vehicle: VehicleConfig::default(),
            heading_bins: 24,
            steer_samples: 5,
            step_m: 3.0,
            sample_step_m: 0.5,
            allow_reverse: true,
            reverse_penalty: 2.0,
            switch_penalty_m: 10.0,
            steer_penalty_per_rad: 0.5,
            steer_change_penalty_m_per_rad: 1.0,
            heuristic_weight: 1.5,
            analytic_range_m: 10.0,
            analytic_candidates: 4,
            max_expansions: 200_000,
            unknown_cells: UnknownCells::Blocked,
            state_cell_m: None,
            start_slack_m: 0.0,
        }
    }
}

impl HybridAStarConfig {
    /// Checks every parameter; the error names the first bad one.
    pub fn validate(&self) -> Result<(), HybridAStarError> {
        let bad = |what: &str| Err(HybridAStarError::InvalidConfig(what.to_owned()));
        let v = &self.vehicle;
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if !positive(v.wheelbase_m) {
            return bad("wheelbase_m must be positive and finite");
        }
        if !(positive(v.length_m) && v.rear_overhang_m.is_finite() && v.rear_overhang_m >= 0.0)
            || v.rear_overhang_m >= v.length_m
        {
            return bad("length_m must be positive and larger than rear_overhang_m >= 0");
        }
        if !positive(v.width_m) {
            return bad("width_m must be positive and finite");
        }
        if !(v.max_steer_rad > 0.0 && v.max_steer_rad < 1.5) {
            return bad("max_steer_rad must be in (0, 1.5)");
        }
        if !(2..=4096).contains(&self.heading_bins) {
            return bad("heading_bins must be in 2..=4096");
        }
        if !(2..=64).contains(&self.steer_samples) {
            return bad("steer_samples must be in 2..=64");
        }
        if !positive(self.step_m) || !positive(self.sample_step_m) {
            return bad("step_m and sample_step_m must be positive and finite");
        }
        if !(self.reverse_penalty.is_finite() && self.reverse_penalty >= 1.0) {
            return bad("reverse_penalty must be finite and >= 1");
        }
        let non_negative = |x: f64| x.is_finite() && x >= 0.0;
        if !(non_negative(self.switch_penalty_m)
            && non_negative(self.steer_penalty_per_rad)
            && non_negative(self.steer_change_penalty_m_per_rad))
        {
            return bad("penalties must be finite and >= 0");
        }
        if !(self.heuristic_weight.is_finite() && self.heuristic_weight >= 1.0) {
            return bad("heuristic_weight must be finite and >= 1");
        }
        if !positive(self.analytic_range_m) || self.analytic_candidates == 0 {
            return bad("analytic_range_m must be positive and analytic_candidates at least 1");
        }
        if !(non_negative(self.start_slack_m) && 2.0 * self.start_slack_m < v.width_m.min(v.length_m)) {
            return bad("start_slack_m must be finite, >= 0 and less than half the width and the length");
        }
        if self.state_cell_m.is_some_and(|cell_m| !positive(cell_m)) {
            return bad("state_cell_m must be positive and finite");
        }
        if let UnknownCells::Traversable { cost_factor } = self.unknown_cells
            && !(cost_factor.is_finite() && cost_factor >= 1.0)
        {
            return bad("unknown_cells cost_factor must be finite and >= 1");
        }
        Ok(())
    }
}

/// Why a plan could not be attempted (no path is not an error: see [`HybridPlan`](super::HybridPlan)).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HybridAStarError {
    /// A configuration parameter is out of range.
    #[error("invalid Hybrid A* configuration: {0}")]
    InvalidConfig(String),
    /// The start or goal has a NaN or infinite component.
    #[error("the {0} is not finite")]
    NotFinite(&'static str),
    /// The start pose is outside the grid.
    #[error("the start ({0:.3}, {1:.3}) is outside the grid")]
    StartOutside(f64, f64),
    /// The goal is outside the grid.
    #[error("the goal ({0:.3}, {1:.3}) is outside the grid")]
    GoalOutside(f64, f64),
    /// The vehicle at the start pose overlaps an obstacle or leaves the grid.
    #[error("the vehicle at the start ({0:.3}, {1:.3}) overlaps an obstacle or the grid border")]
    StartInCollision(f64, f64),
    /// The vehicle at the goal pose overlaps an obstacle or leaves the grid.
    #[error("the vehicle at the goal ({0:.3}, {1:.3}) overlaps an obstacle or the grid border")]
    GoalInCollision(f64, f64),
    /// A tri-state map is malformed (empty, a bad cell size or origin, or a cell count that is
    /// not `columns * rows`).
    #[error("invalid map: {0}")]
    InvalidMap(String),
    /// A cell update names a cell outside the grid (column, row).
    #[error("cell ({0}, {1}) is outside the grid")]
    CellOutside(usize, usize),
}
