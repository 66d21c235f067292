//! `pipeline sweep`: many seeds of one scenario, `--jobs` at a time on worker threads, one JSON
//! line per run in `runs.jsonl`, and a summary naming the worst seed per metric.
//!
//! Memory grows with `--jobs`, not with the number of seeds: each run's report is written out as
//! soon as it finishes and only the per-metric worst values are kept (and one small row per seed
//! for `index.html`, see `sweep_report.rs`, which re-runs the worst seeds with full reports).

use crate::runtime::RunOptions;
use crate::scenario::LoadedScenario;
use indicatif::{ProgressBar, ProgressStyle};
use output::report::Report;
use output::sweep_report::{self, REPORTED_SEEDS, SweepRow};
use serde::Serialize;
use std::io::Write;
use std::path::Path;
use std::process::ExitCode;

/// Which seeds to run and how many at once.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SweepPlan {
    /// The seeds of this shard.
    pub seeds: Vec<u64>,
    /// Parallel runs.
    pub jobs: usize,
}

impl SweepPlan {
    /// Parses `A..=B`, an optional shard `I/N` and the job count.
    pub fn parse(seeds: &str, shard: Option<&str>, jobs: usize) -> Result<Self, String> {
        let (start, end) =
            seeds.split_once("..=").ok_or_else(|| format!("--seeds: expected A..=B, found '{seeds}'"))?;
        let parse = |text: &str| text.trim().parse::<u64>().map_err(|_| format!("--seeds: '{text}' is not a seed"));
        let (start, end) = (parse(start)?, parse(end)?);
        if start > end {
            return Err(format!("--seeds: {start}..={end} is empty"));
        }
        if jobs == 0 {
            return Err("--jobs must be at least 1".into());
        }
        let (index, count) = parse_shard(shard)?;
        let seeds = (start..=end).filter(|seed| (seed - start) % count == index).collect();
        Ok(Self { seeds, jobs })
    }
}

/// Parses a shard `I/N` (`None`: everything, `0/1`).
///
/// # Errors
/// Not `I/N` with `0 <= I < N`.
pub fn parse_shard(shard: Option<&str>) -> Result<(u64, u64), String> {
    let Some(text) = shard else { return Ok((0, 1)) };
    let (i, n) = text.split_once('/').ok_or_else(|| format!("--shard: expected I/N, found '{text}'"))?;
    let i: u64 = i.parse().map_err(|_| format!("--shard: '{i}' is not a number"))?;
    let n: u64 = n.parse().map_err(|_| format!("--shard: '{n}' is not a number"))?;
    if n == 0 || i >= n {
        return Err(format!("--shard: need 0 <= I < N, found {i}/{n}"));
    }
    Ok((i, n))
}

/// The worst value of one metric and its seed.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Worst {
    /// The metric.
    pub metric: &'static str,
    /// Its worst value over the sweep.
    pub value: f64,
    /// The seed that produced it.
    pub seed: u64,
}

/// A metric's name and how to read it from a report.
type Metric = (&'static str, fn(&Report) -> f64);

/// Metrics summarised by their maximum (worse is larger) or minimum (worse is smaller).
const MAXIMISED: [Metric; 7] = [
    ("collisions", |r| r.collisions as f64),
    ("max_accel_mps2", |r| r.max_accel_mps2),
    ("max_jerk_mps3", |r| r.max_jerk_mps3),
    ("speed_limit_exceeded_s", |r| r.speed_limit_exceeded_s),
    ("longest_lane_change_s", |r| r.longest_lane_change_s),
    ("localization_max_error_m", |r| r.localization_max_error_m),
    // 0 in runs without a bicycle ego.
    ("tracking_cross_track_max_m", |r| r.tracking.as_ref().map_or(0.0, |t| t.cross_track_max_m)),
];
const MINIMISED: [Metric; 3] = [
    ("mean_speed_mps", |r| r.mean_speed_mps),
    ("speed_of_traffic_allowed", |r| {
        if r.traffic_allowed_speed_mps > 0.0 { r.mean_speed_mps / r.traffic_allowed_speed_mps } else { 1.0 }
    }),
    ("distance_m", |r| r.distance_m),
];

/// Runs the sweep and writes `runs.jsonl` and `summary.json` into `dir`.
pub fn run_sweep(loaded: &LoadedScenario, plan: &SweepPlan, dir: &Path) -> ExitCode {
    if let Err(error) = std::fs::create_dir_all(dir) {
        eprintln!("error: cannot create {}: {error}", dir.display());
        return ExitCode::from(2);
    }
    let runs_path = dir.join("runs.jsonl");
    let mut runs_file = match std::fs::File::create(&runs_path) {
        Ok(file) => std::io::BufWriter::new(file),
        Err(error) => {
            eprintln!("error: cannot create {}: {error}", runs_path.display());
            return ExitCode::from(2);
        }
    };
    let progress = ProgressBar::new(plan.seeds.len() as u64);
    progress.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} seeds, {elapsed} elapsed, eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut tally = SeedTally::default();
    crate::runtime::sweep_pool::run_seeds(loaded, &plan.seeds, plan.jobs, |seed, result| {
        progress.inc(1);
        let line = match &result {
            Ok(report) => serde_json::to_string(report).ok(),
            Err(reason) => Some(serde_json::json!({ "seed": seed, "error": reason }).to_string()),
        };
        if let Some(line) = line {
            let _ = writeln!(runs_file, "{line}");
        }
        tally.add(seed, result);
    });
    progress.finish();
    let _ = runs_file.flush();
    tally.print_worst();
    let summary = tally.summary(&loaded.scenario.name, scenario_limits(loaded));
    if let Err(error) = std::fs::write(dir.join("summary.json"), summary.to_string() + "\n") {
        eprintln!("error: cannot write summary.json: {error}");
        return ExitCode::from(2);
    }
    match write_index(loaded, dir, &mut tally.rows) {
        Ok(()) => crate::outln!("index: {}", dir.join("index.html").display()),
        Err(error) => {
            eprintln!("error: cannot write index.html: {error}");
            return ExitCode::from(2);
        }
    }
    if tally.failures > 0 { ExitCode::from(1) } else { ExitCode::SUCCESS }
}

/// Sorts `rows` worst first, re-runs the worst [`REPORTED_SEEDS`] with a full report in
/// `dir/seed-N`, and writes `dir/index.html`.
fn write_index(loaded: &LoadedScenario, dir: &Path, rows: &mut [SweepRow]) -> std::io::Result<()> {
    let limits = scenario_limits(loaded);
    sweep_report::sort_worst_first(rows, limits);
    let mut linked = Vec::new();
    for row in rows.iter().take(REPORTED_SEEDS) {
        let mut scenario = loaded.clone();
        scenario.scenario.seed = row.seed;
        let report_dir = dir.join(format!("seed-{}", row.seed));
        let options = RunOptions { report_dir: Some(report_dir.clone()), ..RunOptions::default() };
        match crate::runtime::stages::run_with_stack(&scenario, &options) {
            Ok(outcome) => {
                output::write_report(&report_dir, &outcome.report)?;
                linked.push(row.seed);
            }
            Err(error) => tracing::error!("seed {}: cannot re-run for its report: {error}", row.seed),
        }
    }
    sweep_report::write_index(dir, &loaded.scenario.name, rows, &linked, limits)
}

/// What a seed sweep's summary and index are made of, gathered one run at a time (by the
/// sweep, and by `sweep-merge` from the shards' `runs.jsonl`).
#[derive(Debug, Default)]
pub struct SeedTally {
    /// The worst value per metric.
    pub worst: Vec<Worst>,
    /// One row per run for `index.html`.
    pub rows: Vec<SweepRow>,
    /// Runs that did not complete or failed their task.
    pub failures: usize,
}

impl SeedTally {
    /// Adds the run of `seed`: its report, or why it did not complete.
    pub fn add(&mut self, seed: u64, result: Result<Report, String>) {
        match result {
            Ok(report) => {
                update_worst(&mut self.worst, &report, seed);
                let mut row = SweepRow::from_report(seed, &report);
                // A run that completed but failed its task (did not park, did not complete
                // its crossings) is a failure too; its report line is kept.
                if let Some(reason) = report.task_failure() {
                    self.failures += 1;
                    row.error = Some(reason);
                }
                self.rows.push(row);
            }
            Err(reason) => {
                self.failures += 1;
                self.rows.push(SweepRow::failed(seed, reason));
            }
        }
    }

    /// Prints the worst value per metric.
    pub fn print_worst(&self) {
        crate::outln!("{:<28} {:>12} {:>6}", "metric", "worst", "seed");
        for w in &self.worst {
            crate::outln!("{:<28} {:>12.3} {:>6}", w.metric, w.value, w.seed);
        }
    }

    /// `summary.json`: the runs, the failures, the worst value per metric, and the scenario's
    /// name and acceleration and jerk limits (which `sweep-merge` needs for the index).
    #[must_use]
    pub fn summary(&self, scenario: &str, limits: (f64, f64)) -> serde_json::Value {
        serde_json::json!({
            "runs": self.rows.len(),
            "failures": self.failures,
            "worst": self.worst,
            "scenario": scenario,
            "limits": { "max_accel_mps2": limits.0, "max_jerk_mps3": limits.1 },
        })
    }
}

fn update_worst(worst: &mut Vec<Worst>, report: &Report, seed: u64) {
    let candidates = MAXIMISED
        .iter()
        .map(|(m, f)| (*m, f(report), true))
        .chain(MINIMISED.iter().map(|(m, f)| (*m, f(report), false)));
    for (metric, value, larger_is_worse) in candidates {
        match worst.iter_mut().find(|w| w.metric == metric) {
            Some(entry) => {
                let worse = if larger_is_worse { value > entry.value } else { value < entry.value };
                // Ties go to the lower seed so the summary does not depend on completion order.
                if worse || (value == entry.value && seed < entry.seed) {
                    *entry = Worst { metric, value, seed };
                }
            }
            None => worst.push(Worst { metric, value, seed }),
        }
    }
}

/// The scenario's acceleration and jerk limits (its planner's), m/s^2 and m/s^3: what the sweep's
/// index judges a seed's peaks against.
fn scenario_limits(loaded: &LoadedScenario) -> (f64, f64) {
    (loaded.scenario.planner.max_accel_mps2, loaded.scenario.planner.max_jerk_mps3)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_ranges_and_shards() {
        assert_eq!(SweepPlan::parse("1..=5", None, 2).unwrap().seeds, vec![1, 2, 3, 4, 5]);
        assert_eq!(SweepPlan::parse("1..=10", Some("1/3"), 2).unwrap().seeds, vec![2, 5, 8]);
        let all: Vec<u64> =
            (0..3).flat_map(|i| SweepPlan::parse("1..=10", Some(&format!("{i}/3")), 1).unwrap().seeds).collect();
        assert_eq!(all.len(), 10);
        assert!(SweepPlan::parse("5..=1", None, 1).is_err());
        assert!(SweepPlan::parse("1-5", None, 1).is_err());
        assert!(SweepPlan::parse("1..=5", Some("3/3"), 1).is_err());
        assert!(SweepPlan::parse("1..=5", None, 0).is_err());
    }

    #[test]
    fn a_parking_run_that_does_not_park_counts_as_failed() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/parking.ron");
        let mut loaded = crate::scenario::load(&path).expect("the shipped scenario is valid");
        // Far too short to park: every run ends at its time limit with `reached: false`.
        loaded.scenario.stop.max_duration_s = common::checked::Positive::new(1.0).expect("positive");
        let dir = std::env::temp_dir().join(format!("sweep-unparked-{}", std::process::id()));
        let plan = SweepPlan::parse("1..=2", None, 2).expect("a valid plan");
        let _ = run_sweep(&loaded, &plan, &dir);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("written")).expect("JSON");
        assert_eq!(summary["failures"], 2, "{summary}");
        let runs = std::fs::read_to_string(dir.join("runs.jsonl")).expect("written");
        assert_eq!(runs.lines().filter(|line| line.contains("\"parking\"")).count(), 2, "reports kept: {runs}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
