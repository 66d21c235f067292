//! The command line's jobs: one run with its summary and report files ([`run`]), a sweep over
//! many seeds ([`sweep`]), a sweep over a folder of CommonRoad scenarios ([`commonroad_sweep`])
//! and the merge of a sweep's shards ([`sweep_merge`]). `main.rs` parses the arguments and calls
//! these.

pub mod commonroad_sweep;
pub mod run;
pub mod sweep;
pub mod sweep_merge;

pub use run::{Outputs, run_once, run_with_outputs};
