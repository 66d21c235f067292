//! What a run leaves behind: the report (`report.json`) and the metrics behind it, the run log
//! that streams a run's events to the MCAP recording and the report's replay files (on a thread
//! its caller starts), `report.html` with its SVG plots, and the sweeps' files (a seed sweep's
//! `index.html`; a CommonRoad folder sweep's rows, summary and index).
//!
//! The crate takes plain values (a run's name and seed, an estimate, a decision and its
//! explanation) and knows no runtime, scenario format or command line: drive-stack's `pipeline`
//! fills these files, and any tool can read them.

pub mod commonroad_sweep;
pub mod deadlock;
pub mod html_report;
pub mod json_text;
pub mod known_map;
pub mod metrics;
pub mod recording;
pub mod replay;
pub mod report;
pub mod run_log;
pub mod sections;
pub mod svg;
pub mod sweep_report;

use report::Report;
use std::path::Path;

/// Writes `report.json` into `dir` (created if needed), and `report.html` with its SVG plots when
/// the run streamed its replay there (`RunOptions::report_dir`); returns whether `report.html`
/// was written.
pub fn write_report(dir: &Path, report: &Report) -> std::io::Result<bool> {
    std::fs::create_dir_all(dir)?;
    let text = serde_json::to_string_pretty(report).map_err(std::io::Error::other)?;
    std::fs::write(dir.join("report.json"), text + "\n")?;
    if dir.join(replay::REPLAY_FILE).exists() {
        html_report::write(dir, report)?;
        return Ok(true);
    }
    Ok(false)
}

/// The README's example, run as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
