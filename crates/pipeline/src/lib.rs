//! `pipeline`: the closed-loop driving simulation. Scenarios ([`scenario`]) describe a road,
//! traffic and sensors; the [`world`] simulates them; the runtime runs each stage on its own
//! thread at its own rate, connected by bounded latest-value channels ([`runtime`], the one file
//! that wires them); reports, recordings and sweeps come out of [`report`], [`html_report`],
//! [`recording`] and [`sweep`].
//!
//! This is the only crate with threads, clocks, files and a command line.

pub mod bicycle;
pub mod cli;
pub mod html_report;
pub mod intersection;
pub mod intersection_world;
pub mod json_text;
pub mod metrics;
pub mod parking;
pub mod parking_world;
pub mod recording;
pub mod replay;
pub mod report;
pub mod run_log;
pub mod runtime;
pub mod scenario;
pub mod stage_thread;
pub mod stages;
pub mod svg;
pub mod sweep;
pub mod sweep_report;
pub mod traffic;
pub mod units_de;
pub mod world;
