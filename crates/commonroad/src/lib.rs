//! Reader and writer for CommonRoad motion-planning benchmarks: scenario XML of format versions
//! 2018b and 2020a ([`load_scenario`]), the solution XML ([`write_solution`],
//! [`load_solution`]) and the published vehicle parameters ([`vehicle`]).
//!
//! Pure data: the crate knows nothing of any planner. A loaded [`Scenario`] is validated: every
//! lanelet, traffic-sign and traffic-light reference resolves, bounds are paired point by point,
//! every number is finite, there is at least one planning problem. Every error names the file,
//! line, column and element ([`Error`]). Set-based content (occupancy sets, interval states,
//! `_S-` benchmarks) is [`Error::Unsupported`], never a panic.
//!
//! [`route`] finds a route through the lanelet network and its reference line.
//!
//! Read next: `model.rs` (the types), `read/` (the scenario reader), `solution.rs`.

mod error;
mod model;
mod read;
pub mod route;
mod solution;
pub mod vehicle;
mod xml;

use std::path::Path;

pub use error::{Error, Location, Result};
pub use model::{
    Adjacent, DynamicObstacle, EnvironmentObstacle, FormatVersion, GoalPosition, GoalState, Incoming, InitialState,
    Intersection, Interval, Lanelet, LaneletType, LineMarking, ObstacleType, PlanningProblem, Scenario, Shape, State,
    StaticObstacle, StopLine, TrafficLight, TrafficLightPhase, TrafficSign, TrafficSignElement, max_speed_sign_id,
};
pub use route::{Route, RouteError, plan_route, shape_contains};
pub use solution::{CostFunction, KsState, Solution, VehicleModel, load_solution, parse_solution, write_solution};
pub use vehicle::{VehicleParameters, VehicleType};

/// Reads a scenario file.
///
/// # Errors
/// [`Error::Io`] when the file cannot be read, otherwise as [`parse_scenario`].
pub fn load_scenario(path: impl AsRef<Path>) -> Result<Scenario> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io { file: file.clone(), source })?;
    parse_scenario(&text, &file)
}

/// Parses scenario XML; `file` names it in errors and becomes [`Scenario::source_file`].
///
/// # Errors
/// A located [`Error`]: malformed XML, a missing element or attribute, a bad or non-finite
/// number, an unknown reference, unpaired bounds, an empty planning-problem set, or content this
/// crate does not represent (other versions, set-based predictions).
pub fn parse_scenario(text: &str, file: &str) -> Result<Scenario> {
    read::parse(text, file)
}

/// The README's example, run as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
