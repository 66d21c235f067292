//! The sweep's `index.html`: one table row per seed, worst seeds first, linking to full reports
//! of the worst few.
//!
//! Runs are bit-for-bit deterministic per seed, so the sweep itself runs without reports (memory
//! and disk stay proportional to `--jobs`) and only the [`REPORTED_SEEDS`] worst seeds are run
//! again afterwards with `--report DIR/seed-N` (by `cli::sweep`). "Worst" orders by: failed runs, collisions, time
//! outside the carriageway or above the speed limit, the larger of acceleration and jerk against
//! their limits, then the largest localization error.

use crate::report::Report;
use crate::svg::escape;
use std::cmp::Ordering;
use std::fmt::Write as _;
use std::path::Path;

/// The style of the sweeps' tables (inlined: the index needs no network).
pub const TABLE_STYLE: &str = "
body { font-family: system-ui, sans-serif; margin: 16px; color: #222; }
table { border-collapse: collapse; font-size: 13px; }
th, td { border: 1px solid #ddd; padding: 3px 8px; text-align: right; white-space: nowrap; }
th { background: #f3f3f3; }
td.bad { color: #b00; font-weight: bold; }
td.text { text-align: left; }
";

/// Seeds re-run with a full report.
pub const REPORTED_SEEDS: usize = 5;

/// What the index shows of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    /// The seed.
    pub seed: u64,
    /// Why the run failed, if it did.
    pub error: Option<String>,
    /// Collisions.
    pub collisions: u64,
    /// Time outside the carriageway, s.
    pub outside_lane_s: f64,
    /// Time above the speed limit, s.
    pub speed_limit_exceeded_s: f64,
    /// Largest acceleration, m/s^2.
    pub max_accel_mps2: f64,
    /// Largest jerk, m/s^3.
    pub max_jerk_mps3: f64,
    /// Largest localization error, m.
    pub localization_max_error_m: f64,
    /// Mean speed, m/s.
    pub mean_speed_mps: f64,
    /// Completed lane changes.
    pub lane_changes: u64,
    /// Distance driven, m.
    pub distance_m: f64,
}

impl SweepRow {
    /// The row of a finished run.
    #[must_use]
    pub fn from_report(seed: u64, report: &Report) -> Self {
        Self {
            seed,
            error: None,
            collisions: report.collisions,
            outside_lane_s: report.outside_lane_s,
            speed_limit_exceeded_s: report.speed_limit_exceeded_s,
            max_accel_mps2: report.max_accel_mps2,
            max_jerk_mps3: report.max_jerk_mps3,
            localization_max_error_m: report.localization_max_error_m,
            mean_speed_mps: report.mean_speed_mps,
            lane_changes: report.lane_changes,
            distance_m: report.distance_m,
        }
    }

    /// The row of a failed run.
    #[must_use]
    pub fn failed(seed: u64, error: String) -> Self {
        Self {
            seed,
            error: Some(error),
            collisions: 0,
            outside_lane_s: 0.0,
            speed_limit_exceeded_s: 0.0,
            max_accel_mps2: 0.0,
            max_jerk_mps3: 0.0,
            localization_max_error_m: 0.0,
            mean_speed_mps: 0.0,
            lane_changes: 0,
            distance_m: 0.0,
        }
    }

    fn limit_ratio(&self, limits: (f64, f64)) -> f64 {
        (self.max_accel_mps2 / limits.0).max(self.max_jerk_mps3 / limits.1)
    }

    /// Worse first (see the module docs); ties by seed.
    fn worse_first(&self, other: &Self, limits: (f64, f64)) -> Ordering {
        let key = |row: &Self| {
            [
                if row.error.is_some() { 1.0 } else { 0.0 },
                row.collisions as f64,
                row.outside_lane_s + row.speed_limit_exceeded_s,
                row.limit_ratio(limits),
                row.localization_max_error_m,
            ]
        };
        let (mine, theirs) = (key(self), key(other));
        for (a, b) in mine.iter().zip(theirs.iter()) {
            match b.total_cmp(a) {
                Ordering::Equal => {}
                unequal => return unequal,
            }
        }
        self.seed.cmp(&other.seed)
    }
}

/// Sorts `rows` worst first under the acceleration and jerk `limits`.
pub fn sort_worst_first(rows: &mut [SweepRow], limits: (f64, f64)) {
    rows.sort_by(|a, b| a.worse_first(b, limits));
}

/// Writes `dir/index.html` for `rows` (sorted worst first), linking the seeds in `linked` to
/// their full reports in `dir/seed-N`.
pub fn write_index(
    dir: &Path,
    scenario: &str,
    rows: &[SweepRow],
    linked: &[u64],
    limits: (f64, f64),
) -> std::io::Result<()> {
    std::fs::write(dir.join("index.html"), index_html(scenario, rows, linked, limits))
}

fn index_html(scenario: &str, rows: &[SweepRow], linked: &[u64], limits: (f64, f64)) -> String {
    let mut html = String::new();
    let _ = write!(
        html,
        r#"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>Sweep: {name}</title>
<style>{style}</style></head><body>
<h1>Sweep: {name}</h1>
<p>{runs} runs, worst first: failed runs, then collisions, time outside the road or above the speed limit, acceleration or jerk against their limits ({accel} m/s², {jerk} m/s³), largest localization error. The worst {reported} seeds were run again with a full report (runs are deterministic per seed).</p>
<table><tr><th>rank</th><th>seed</th><th>status</th><th>collisions</th><th>outside road, s</th><th>above limit, s</th><th>max accel, m/s²</th><th>max jerk, m/s³</th><th>max loc. error, m</th><th>mean speed, m/s</th><th>lane changes</th><th>distance, m</th><th>report</th></tr>
"#,
        style = TABLE_STYLE,
        name = escape(scenario),
        runs = rows.len(),
        accel = limits.0,
        jerk = limits.1,
        reported = REPORTED_SEEDS,
    );
    for (rank, row) in rows.iter().enumerate() {
        let bad = |is_bad: bool| if is_bad { " class=\"bad\"" } else { "" };
        let status = match &row.error {
            Some(error) => format!("<td class=\"text bad\">failed: {}</td>", escape(error)),
            None => "<td class=\"text\">completed</td>".to_owned(),
        };
        let link = if linked.contains(&row.seed) {
            format!("<a href=\"seed-{0}/report.html\">seed-{0}/report.html</a>", row.seed)
        } else {
            String::new()
        };
        let _ = writeln!(
            html,
            "<tr><td>{rank}</td><td>{seed}</td>{status}<td{c}>{collisions}</td><td{o}>{outside:.2}</td><td{s}>{above:.2}</td><td{a}>{accel:.2}</td><td{j}>{jerk:.2}</td><td>{loc:.3}</td><td>{speed:.2}</td><td>{changes}</td><td>{distance:.0}</td><td class=\"text\">{link}</td></tr>",
            rank = rank + 1,
            seed = row.seed,
            c = bad(row.collisions > 0),
            collisions = row.collisions,
            o = bad(row.outside_lane_s > 0.0),
            outside = row.outside_lane_s,
            s = bad(row.speed_limit_exceeded_s > 0.0),
            above = row.speed_limit_exceeded_s,
            a = bad(row.max_accel_mps2 > limits.0),
            accel = row.max_accel_mps2,
            j = bad(row.max_jerk_mps3 > limits.1),
            jerk = row.max_jerk_mps3,
            loc = row.localization_max_error_m,
            speed = row.mean_speed_mps,
            changes = row.lane_changes,
            distance = row.distance_m,
        );
    }
    html.push_str("</table></body></html>\n");
    html
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(seed: u64, collisions: u64, jerk: f64) -> SweepRow {
        SweepRow { collisions, max_jerk_mps3: jerk, ..SweepRow::failed(seed, String::new()) }
    }

    #[test]
    fn failures_then_collisions_then_limits_come_first() {
        let mut rows = vec![
            SweepRow { error: None, ..row(1, 0, 3.0) },
            SweepRow { error: None, ..row(2, 1, 3.0) },
            row(3, 0, 0.0),
            SweepRow { error: None, ..row(4, 0, 12.0) },
            SweepRow { error: None, ..row(5, 0, 3.0) },
        ];
        rows.sort_by(|a, b| a.worse_first(b, (10.0, 10.0)));
        let seeds: Vec<u64> = rows.iter().map(|r| r.seed).collect();
        assert_eq!(seeds, vec![3, 2, 4, 1, 5]);
        let html = index_html("highway <test>", &rows, &[3, 2], (10.0, 10.0));
        assert!(html.contains("highway &lt;test&gt;"));
        assert!(html.contains(r#"<a href="seed-2/report.html">"#));
        assert!(!html.contains(r#"<a href="seed-4/report.html">"#));
        assert_eq!(html.matches("<tr><td>").count(), 5, "one row per seed");
    }
}
