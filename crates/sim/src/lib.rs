//! `sim`: the simulated worlds the stack drives in: the highway (a Frenet road with IDM/MOBIL
//! traffic and scripted events), with the ego following its plan point by point or as a
//! kinematic bicycle under a tracking controller, and the sensor models that produce the
//! stages' inputs (odometry, landmark observations, GPS, the object list); and [`ks`], the
//! kinematic single-track model as the CommonRoad solution checker integrates it.
//!
//! Architecture invariant: like the stage crates, no threads, no clocks and no file reading
//! (the scenario loader in `pipeline` hands the worlds parsed data, roads and maps); every
//! random number comes from a ChaCha stream seeded by the scenario, drawn in a fixed order each
//! tick, so a run is reproducible.

pub mod bicycle;
pub mod commonroad;
pub mod explore;
pub mod grid_bicycle;
pub mod highway;
pub mod intersection;
pub mod ks;
pub mod parking;
pub mod scanner;
pub mod sensors;
pub mod spec;
pub mod traffic;

/// The world tick, seconds (the Udacity simulator's point spacing).
pub const TICK_S: f64 = 0.02;

/// Errors building the world from a scenario.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// A data file failed to load.
    #[error(transparent)]
    Data(#[from] common::DataError),
    /// The road geometry is invalid.
    #[error("road: {0}")]
    Road(String),
}
