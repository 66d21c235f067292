//! A CommonRoad folder sweep's files: one [`CommonRoadRow`] per scenario in `runs.jsonl`, the
//! counts in `summary.json` ([`CommonRoadSummary`]) and a table in `index.html`. Written by
//! `cli::commonroad_sweep` after a sweep and by `cli::sweep_merge` after joining shards, from
//! the same rows, so a merged folder reads exactly like an unsharded one.
//!
//! The planning-cycle times and the wall time are wall-clock measurements (they differ between
//! runs); every other field is a deterministic function of the file, the vehicle and the seed.

use crate::report::Report;
use crate::svg::escape;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// One scenario of a CommonRoad sweep: a line of `runs.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommonRoadRow {
    /// The file's name inside the swept folder (the sort key of `runs.jsonl`).
    pub file: String,
    /// Why the scenario could not be run (it did not load, no route to its goal); the other
    /// fields are then empty.
    pub error: Option<String>,
    /// The CommonRoad scenario id, e.g. "USA_US101-3_3_T-1".
    pub scenario_id: Option<String>,
    /// The solution's benchmark id, e.g. "KS2:SM1:USA_US101-3_3_T-1:2018b".
    pub benchmark_id: Option<String>,
    /// True when a goal state held at some step.
    pub goal_reached: bool,
    /// Why the run failed its task (goal not reached, a collision, off road, a stage failure).
    pub message: Option<String>,
    /// Collisions (entries into an overlap with an obstacle).
    pub collisions: u64,
    /// States in the solution.
    pub solution_states: usize,
    /// Median planning-cycle time (the trajectory stage's step), microseconds (wall clock).
    pub planning_p50_us: Option<f64>,
    /// 99th-percentile planning-cycle time, microseconds (wall clock).
    pub planning_p99_us: Option<f64>,
    /// The run's wall time, seconds (wall clock).
    pub wall_time_s: f64,
}

impl CommonRoadRow {
    /// The row of a run that started; `ending` is why it did not complete, if it did not.
    #[must_use]
    pub fn from_report(file: &str, report: &Report, ending: Option<String>) -> Self {
        let section = report.commonroad.as_ref();
        let message = match (ending, section.and_then(|s| s.message.clone())) {
            (Some(ending), Some(message)) => Some(format!("{ending}; {message}")),
            (Some(ending), None) => Some(ending),
            (None, None) if section.is_none() => Some("not a CommonRoad run".to_owned()),
            (None, message) => message,
        };
        let planning = report.stages.trajectory.as_ref();
        Self {
            file: file.to_owned(),
            error: None,
            scenario_id: report.commonroad_solution.as_ref().map(|s| s.scenario_id.clone()),
            benchmark_id: section.map(|s| s.benchmark_id.clone()),
            goal_reached: section.is_some_and(|s| s.goal_reached),
            message,
            collisions: report.collisions,
            solution_states: section.map_or(0, |s| s.solution_states),
            planning_p50_us: planning.map(|p| p.step_p50_us),
            planning_p99_us: planning.map(|p| p.step_p99_us),
            wall_time_s: report.wall_time_s,
        }
    }

    /// The row of a scenario that could not be run.
    #[must_use]
    pub fn load_error(file: &str, error: String) -> Self {
        Self {
            file: file.to_owned(),
            error: Some(error),
            scenario_id: None,
            benchmark_id: None,
            goal_reached: false,
            message: None,
            collisions: 0,
            solution_states: 0,
            planning_p50_us: None,
            planning_p99_us: None,
            wall_time_s: 0.0,
        }
    }

    /// True when the scenario ran, reached its goal and kept every rule (no message).
    #[must_use]
    pub fn succeeded(&self) -> bool {
        self.error.is_none() && self.message.is_none() && self.goal_reached
    }
}

/// The slowest planning cycle of a sweep and its file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorstPlanning {
    /// 99th-percentile planning-cycle time, microseconds.
    pub planning_p99_us: f64,
    /// The file.
    pub file: String,
}

/// `summary.json` of a CommonRoad sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommonRoadSummary {
    /// Scenarios (rows).
    pub scenarios: usize,
    /// Scenarios whose goal was reached (with or without a broken rule).
    pub goal_reached: usize,
    /// Scenarios that ran and failed their task (a message: goal not reached, a collision, off
    /// road, a stage failure).
    pub failed: usize,
    /// Scenarios that could not be run.
    pub load_errors: usize,
    /// The largest planning p99 and its file (`None` when nothing ran).
    pub worst_planning_p99: Option<WorstPlanning>,
}

impl CommonRoadSummary {
    /// The counts over `rows`.
    #[must_use]
    pub fn of(rows: &[CommonRoadRow]) -> Self {
        let worst_planning_p99 = rows
            .iter()
            .filter_map(|row| row.planning_p99_us.map(|p99| (p99, &row.file)))
            // Ties go to the first file by name, so the summary does not depend on the order.
            .fold(None::<(f64, &String)>, |worst, (p99, file)| match worst {
                Some((value, name)) if value > p99 || (value == p99 && name <= file) => Some((value, name)),
                _ => Some((p99, file)),
            })
            .map(|(planning_p99_us, file)| WorstPlanning { planning_p99_us, file: file.clone() });
        Self {
            scenarios: rows.len(),
            goal_reached: rows.iter().filter(|row| row.goal_reached).count(),
            failed: rows.iter().filter(|row| row.error.is_none() && !row.succeeded()).count(),
            load_errors: rows.iter().filter(|row| row.error.is_some()).count(),
            worst_planning_p99,
        }
    }

    /// True when every scenario ran and reached its goal.
    #[must_use]
    pub fn all_succeeded(&self) -> bool {
        self.failed == 0 && self.load_errors == 0
    }
}

/// Sorts `rows` by file name and writes `runs.jsonl`, `summary.json` and `index.html` into `dir`
/// (which must exist); returns the summary.
///
/// # Errors
/// Writing a file.
pub fn write_files(dir: &Path, rows: &mut [CommonRoadRow]) -> std::io::Result<CommonRoadSummary> {
    rows.sort_by(|a, b| a.file.cmp(&b.file));
    let mut runs = String::new();
    for row in rows.iter() {
        runs.push_str(&serde_json::to_string(row).map_err(std::io::Error::other)?);
        runs.push('\n');
    }
    std::fs::write(dir.join("runs.jsonl"), runs)?;
    let summary = CommonRoadSummary::of(rows);
    let text = serde_json::to_string_pretty(&summary).map_err(std::io::Error::other)?;
    std::fs::write(dir.join("summary.json"), text + "\n")?;
    std::fs::write(dir.join("index.html"), index_html(rows, &summary))?;
    Ok(summary)
}

/// The sweep's `index.html`: the counts and one table row per scenario, in file order.
#[must_use]
pub fn index_html(rows: &[CommonRoadRow], summary: &CommonRoadSummary) -> String {
    let mut html = String::new();
    let _ = write!(
        html,
        r#"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>CommonRoad sweep</title>
<style>{style}</style></head><body>
<h1>CommonRoad sweep</h1>
<p>{scenarios} scenarios: {goal} reached the goal, {failed} failed, {errors} could not be run. Planning times are wall clock.</p>
<table><tr><th>file</th><th>benchmark</th><th>status</th><th>collisions</th><th>states</th><th>planning p50, µs</th><th>planning p99, µs</th><th>wall, s</th></tr>
"#,
        style = crate::sweep_report::TABLE_STYLE,
        scenarios = summary.scenarios,
        goal = summary.goal_reached,
        failed = summary.failed,
        errors = summary.load_errors,
    );
    let micros = |value: Option<f64>| value.map_or_else(String::new, |v| format!("{v:.0}"));
    for row in rows {
        let status = match (&row.error, &row.message) {
            (Some(error), _) => format!("<td class=\"text bad\">not run: {}</td>", escape(error)),
            (None, Some(message)) => format!("<td class=\"text bad\">{}</td>", escape(message)),
            (None, None) => "<td class=\"text\">goal reached</td>".to_owned(),
        };
        let _ = writeln!(
            html,
            "<tr><td class=\"text\">{file}</td><td class=\"text\">{benchmark}</td>{status}<td{c}>{collisions}</td><td>{states}</td><td>{p50}</td><td>{p99}</td><td>{wall:.2}</td></tr>",
            file = escape(&row.file),
            benchmark = escape(row.benchmark_id.as_deref().unwrap_or("")),
            c = if row.collisions > 0 { " class=\"bad\"" } else { "" },
            collisions = row.collisions,
            states = row.solution_states,
            p50 = micros(row.planning_p50_us),
            p99 = micros(row.planning_p99_us),
            wall = row.wall_time_s,
        );
    }
    html.push_str("</table></body></html>\n");
    html
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ran(file: &str, message: Option<&str>, p99: f64) -> CommonRoadRow {
        let mut row = CommonRoadRow {
            goal_reached: message.is_none(),
            message: message.map(str::to_owned),
            planning_p99_us: Some(p99),
            ..CommonRoadRow::load_error(file, String::new())
        };
        row.error = None;
        row
    }

    #[test]
    fn the_summary_counts_each_kind_of_row_and_names_the_slowest_planner() {
        let rows = [
            ran("b.xml", None, 900.0),
            ran("a.xml", Some("collision at step 3 with obstacle [7]"), 1200.0),
            CommonRoadRow::load_error("c.xml", "c.xml:1:1: not XML".into()),
            ran("d.xml", None, 1200.0),
        ];
        let summary = CommonRoadSummary::of(&rows);
        assert_eq!((summary.scenarios, summary.goal_reached, summary.failed, summary.load_errors), (4, 2, 1, 1));
        let worst = summary.worst_planning_p99.clone().expect("rows ran");
        assert_eq!((worst.planning_p99_us, worst.file.as_str()), (1200.0, "a.xml"), "ties go to the first file");
        assert!(!summary.all_succeeded());
        let html = index_html(&rows, &summary);
        assert_eq!(html.matches("<tr><td class=\"text\">").count(), 4, "one row per scenario");
        assert!(html.contains("not run: c.xml:1:1: not XML"));
    }

    #[test]
    fn a_row_reads_back_from_its_line() {
        let row = ran("a.xml", Some("goal not reached"), 10.5);
        let line = serde_json::to_string(&row).expect("serialises");
        assert_eq!(serde_json::from_str::<CommonRoadRow>(&line).expect("reads back"), row);
    }
}
