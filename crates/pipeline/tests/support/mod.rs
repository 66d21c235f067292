//! Helpers the runtime tests share: a fresh temp folder with run options that record and report.

use pipeline::runtime::RunOptions;
use std::path::PathBuf;

/// Run options that record `run.mcap` and report into `report` inside a fresh temp folder named
/// after `name`; returns the folder and the options.
pub fn recording_options(name: &str) -> (PathBuf, RunOptions) {
    let dir = std::env::temp_dir().join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("a temp folder");
    let options = RunOptions {
        record: Some(dir.join("run.mcap")),
        report_dir: Some(dir.join("report")),
        ..RunOptions::default()
    };
    (dir, options)
}
