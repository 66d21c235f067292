//! `pipeline`: the closed-loop driving simulation, as wiring, scenario loading, output and the
//! command line.
//!
//! - [`scenario`]: the RON format, located errors, the checks per kind of run.
//! - [`ports`]: what flows between the stages and the runtime.
//! - [`runtime`]: the stage threads, the one closed loop over [`runtime::Drive`] (one
//!   implementation per kind of run), the stage adapters and the sweep's worker pool; the only
//!   module that creates threads and channels.
//! - [`output`] (the `drive-stack-output` crate, re-exported): the report, metrics, run log, MCAP
//!   recording, replay, HTML and SVG; it knows no runtime, scenario or command line.
//! - [`cli`]: one run or a sweep from the command line.
//!
//! The simulated worlds (highway, parking lot, junction) are the `sim` crate's; every decision
//! is a stage crate's.
//!
//! This is the only crate with threads, clocks, files and a command line.

pub mod cli;
pub use output;
pub mod ports;
pub mod runtime;
pub mod scenario;
