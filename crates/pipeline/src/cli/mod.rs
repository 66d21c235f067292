//! The command line's jobs: one run with its summary and report files ([`run`]), and a sweep
//! over many seeds ([`sweep`]). `main.rs` parses the arguments and calls these.

pub mod run;
pub mod sweep;

pub use run::{Outputs, run_once, run_with_outputs};
