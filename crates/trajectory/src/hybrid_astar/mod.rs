//! Hybrid A*: search over (x, y, heading) cells that remember the continuous pose that reached
//! them (Dolgov, Thrun, Montemerlo and Diebel, "Path planning for autonomous vehicles in unknown
//! semi-structured environments", IJRR 2010).
//!
//! - Successors: the kinematic bicycle ([`common::motion::arc`]) driven `step_m` forward and, when
//!   allowed, in reverse, at `steer_samples` steering angles in [-max, max].
//! - Collision: the footprint is checked at every `sample_step_m` along every primitive and every
//!   analytic expansion ([`crate::collision`]).
//! - Heuristic: the maximum of the obstacle-free Reeds-Shepp (or Dubins, without reverse) length
//!   and the holonomic-with-obstacles distance from an 8-connected Dijkstra from the goal cell
//!   ([`crate::grid_search::IncrementalField`]), which is cached per goal cell, reused across
//!   plans and repaired when cells change. The holonomic field blocks the cells within the
//!   footprint's rear-axle clearance of an obstacle (no collision-free pose has its rear axle
//!   there, so this removes no path) and adds the least cost of turning the heading onto the
//!   field's descent (`heuristic.rs`). The non-holonomic part is evaluated
//!   lazily: nodes are queued with the cheap holonomic value and re-queued once when popped if
//!   the full value is larger.
//! - Analytic expansion: a collision-free Reeds-Shepp (or Dubins) connection to the goal is tried
//!   as nodes are popped, more often as they get closer to the goal.
//! - Cost: distance, times `reverse_penalty` in reverse, plus penalties for direction switches,
//!   steering and steering changes (all in [`HybridAStarConfig`]); [`HybridAStar::plan_from`]
//!   charges the switch penalty for a first move against the car's current direction.
//! - A map discovered on the way: [`HybridAStar::from_cell_states`] plans on a tri-state
//!   [`CellMap`], unknown cells blocked or traversable at a cost factor ([`UnknownCells`], in
//!   the heuristic and the node costs), and [`HybridAStar::update_cells`] applies a mapper's
//!   changes (collision tables updated locally, the holonomic field repaired incrementally).
//!
//! The search resolution in x and y is the grid's cell size. The result is a sequence of poses
//! at most `sample_step_m` apart, each reached from its predecessor by one constant-curvature
//! piece, with its driving direction; [`HybridPath::to_trajectory`] stamps it at a constant
//! speed, [`retime()`] with a jerk-limited speed profile per driving direction.
//!
//! Files: `config.rs` ([`VehicleConfig`], [`HybridAStarConfig`] and their validation, and
//! [`HybridAStarError`]); `path.rs` (the request and result types: [`Goal`], [`HybridPath`],
//! [`HybridPlan`], and [`is_single_primitive`]); `planner.rs` ([`HybridAStar`]: the heuristics,
//! the analytic expansion and the search); `heuristic.rs` (the holonomic heuristic's blocked
//! cells and turning cost); `discovered.rs` (the tri-state map, cell updates,
//! [`HybridAStar::is_path_free`] and [`HybridAStar::path_cost`] for replanning); `retime.rs` ([`retime()`], [`SpeedProfile`]: the
//! parking retiming the pipeline drives with).

mod config;
mod discovered;
mod heuristic;
mod path;
mod planner;
mod retime;

pub use config::{HybridAStarConfig, HybridAStarError, UnknownCells, VehicleConfig};
pub use discovered::{CellMap, GridUpdate};
pub use path::{Direction, Goal, HybridPath, HybridPlan, PathPose, is_single_primitive};
pub use planner::HybridAStar;
pub use retime::{PARKING_MAX_JERK_MPS3, PARKING_STEP_JERK_MPS3, SpeedProfile, retime, retime_from};
