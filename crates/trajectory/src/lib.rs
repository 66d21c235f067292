//! `trajectory`: the planners that turn a goal into a drivable path.
//!
//! Polynomial planning in Frenet coordinates:
//! - [`jmt`]: jerk-minimal trajectories (wrapping `common::polynomial`), the jerk integral and the
//!   polynomial held at constant velocity after its duration.
//! - [`ptg`]: the lesson's sampling-based polynomial trajectory generator with bounded costs.
//! - [`frenet_planner`]: the lattice planner the pipeline drives with (lateral quintics x
//!   longitudinal quartics/quintics, stitched, lazily checked on the Cartesian output).
//! - [`braking`]: the jerk-limited emergency braking profile the lattice falls back on.
//! - [`speed_profile`]: a jerk-limited 1-D speed profile along a path (speed limits, a leader,
//!   a stop target) and the comfortable-stop test before a stop line.
//!
//! Discrete search on [`common::maps::OccupancyGrid`]s:
//! - [`grid_search`]: A* and Dijkstra, 4- or 8-connected, with typed errors for bad requests, and
//!   the incremental distance-to-goal field over per-cell costs that Hybrid A* keeps as its
//!   heuristic on a map discovered on the way.
//! - [`dynamic_programming`]: the value function and optimal policy of the lesson, the
//!   stochastic variant solved by value iteration, and the lesson's left-turn policy.
//! - [`hybrid_astar`]: Hybrid A* for a car-like vehicle, built on [`reeds_shepp`] and [`dubins`]
//!   curves (heuristic and analytic expansion) and [`collision`] (footprint checks with a
//!   distance transform, updated locally when cells change), on a known grid or on a partly
//!   unknown map that a mapper's cell changes update between replans.
//! - [`grid_csv`]: a grid as the CSV text `OccupancyGrid::parse_csv` reads.
//! - [`scenarios`]: with the `fixtures` feature (off by default), the reference problems shared
//!   by the tests, the benches and the `hybrid_astar` example's data files.
//!
//! ```
//! use common::maps::OccupancyGrid;
//! use common::{Pose2, Vec2};
//! use trajectory::hybrid_astar::{Goal, HybridAStar, HybridAStarConfig};
//!
//! // The Python reference demo: 60 m x 60 m at 2 m cells, walls at x = 20 m (y 0..40 m) and
//! // x = 40 m (y 20..60 m).
//! let mut grid = OccupancyGrid::new_free(30, 30, 2.0, Vec2::ZERO).expect("a valid grid size");
//! for row in 0..20 {
//!     grid.set_occupied(10, row, true);
//! }
//! for row in 10..30 {
//!     grid.set_occupied(20, row, true);
//! }
//! let mut planner = HybridAStar::new(HybridAStarConfig::default(), grid).expect("a valid config");
//! let start = Pose2::new(10.0, 10.0, 90f64.to_radians());
//! let goal = Goal::pose(Pose2::new(50.0, 50.0, (-90f64).to_radians()));
//! let plan = planner.plan(&start, &goal).expect("a valid request");
//! let path = plan.path.expect("the demo is solvable");
//! assert!(path.length_m > 80.0);
//! // Constant-speed stamps for the pipeline; negative speeds mark reversing.
//! let trajectory = path.to_trajectory(common::Stamp::ZERO, 2.0);
//! assert_eq!(trajectory.points.len(), path.poses.len());
//! ```
//!
//! Following a plan:
//! - [`tracking`]: a kinematic bicycle with steering and acceleration limits, and the
//!   path-tracking controller (Stanley steering, feed-forward + PI + P on speed and position)
//!   that drives it along a timed [`common::messages::Trajectory`].
//!
//! Architecture invariant: no IO, no threads, no clocks, no unseeded randomness (the mazes of
//! [`scenarios`] come from a seed); bad requests are typed errors, "no path" is an ordinary
//! result; every planner output is finite.

pub mod braking;
pub mod collision;
pub mod dubins;
pub mod dynamic_programming;
pub mod frenet_planner;
pub mod grid_csv;
pub mod grid_search;
pub mod hybrid_astar;
pub mod jmt;
pub mod ptg;
pub mod reeds_shepp;
pub mod scenarios;
pub mod speed_profile;
pub mod tracking;
