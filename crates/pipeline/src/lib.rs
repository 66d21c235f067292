//! `pipeline`: the closed-loop driving simulation. Scenarios ([`scenario`]) describe a road,
//! traffic and sensors; the [`world`] simulates them; the runtime runs each stage on its own
//! thread at its own rate (work in progress: see the pipeline issue).
//!
//! This is the only crate with threads, clocks, files and a command line.

pub mod cli;
pub mod metrics;
pub mod parking;
pub mod parking_world;
pub mod recording;
pub mod report;
pub mod runtime;
pub mod scenario;
pub mod stage_thread;
pub mod stages;
pub mod sweep;
pub mod traffic;
pub mod units_de;
pub mod world;
