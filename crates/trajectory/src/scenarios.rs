//! Reference planning problems for tests, benches and example data (the lesson's fixture grids),
//! behind the `fixtures` cargo feature (off by default): library users do not compile them.
//! Enable it with `--features fixtures` (the crate's `hybrid_astar` test and `search` bench
//! require it). The problems themselves live in `scenarios/fixtures.rs`.
//!
//! [`grid_to_csv`] is general library code ([`crate::grid_csv`]) and is re-exported here with or
//! without the feature, so the path `trajectory::scenarios::grid_to_csv` keeps working.

pub use crate::grid_csv::grid_to_csv;

#[cfg(feature = "fixtures")]
mod fixtures;

#[cfg(feature = "fixtures")]
pub use fixtures::{
    Scenario, example_maze, maze, parallel_parking, parking_lot, reference_demo, tiny_vehicle, tiny_vehicle_config,
};
