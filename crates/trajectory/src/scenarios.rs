//! Reference planning problems for tests, benches and example data (the lesson's fixture grids),
//! behind the `fixtures` cargo feature (off by default): library users do not compile them.
//! The crate's own tests, benches and examples always have it: `Cargo.toml` lists the crate as
//! its own dev-dependency with the feature on, so a plain `cargo test -p drive-stack-trajectory` (and
//! `cargo test --workspace`) runs the `hybrid_astar` tests and `cargo clippy --all-targets`
//! lints them. Other crates enable it with `features = ["fixtures"]`. The problems themselves
//! live in `scenarios/fixtures.rs`; `scenarios/discovery.rs` holds a map discovered on the way
//! ([`discovery_boxes`], [`discovery_maze`] and their [`Scanner`]).
//!
//! [`grid_to_csv`] is general library code ([`crate::grid_csv`]) and is re-exported here with or
//! without the feature, so the path `trajectory::scenarios::grid_to_csv` keeps working.

pub use crate::grid_csv::grid_to_csv;

#[cfg(feature = "fixtures")]
mod discovery;
#[cfg(feature = "fixtures")]
mod fixtures;

#[cfg(feature = "fixtures")]
pub use discovery::{DiscoveryScenario, Scanner, discovery_boxes, discovery_maze};
#[cfg(feature = "fixtures")]
pub use fixtures::{
    Scenario, blocked_street, example_maze, maze, parallel_parking, parking_lot, reference_demo, tiny_vehicle,
    tiny_vehicle_config,
};
