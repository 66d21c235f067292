//! `pipeline sweep-merge OUT_DIR SHARD_DIR...`: joins the `runs.jsonl` of the shards of one
//! sweep (a seed sweep or a CommonRoad folder sweep, told apart by the rows' fields: a `file`
//! is a CommonRoad row, a `seed` a seed run) into `OUT_DIR/runs.jsonl`, sorted by file or seed
//! (a seed run's line kept byte for byte, CommonRoad rows written by the sweep's own writer),
//! and recomputes `summary.json` and `index.html` with the same code the sweeps use. Bad input
//! is a [`MergeError`] naming the file and line; nothing is written then.

use output::commonroad_sweep::{self, CommonRoadRow};
use output::report::Report;
use output::sweep_report;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Why the shards could not be merged.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// A shard folder that does not exist.
    #[error("{0}: no such folder")]
    NoFolder(PathBuf),
    /// A file that cannot be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
    /// A line that is not a row of either kind of sweep.
    #[error("{file}:{line}: {message}")]
    Malformed {
        /// The `runs.jsonl`.
        file: PathBuf,
        /// The line, from 1.
        line: usize,
        /// What is wrong with it.
        message: String,
    },
    /// The same seed or file in two rows.
    #[error("{file}:{line}: {key} is also in {first}")]
    Duplicate {
        /// The `runs.jsonl` of the second row.
        file: PathBuf,
        /// Its line, from 1.
        line: usize,
        /// The seed or file.
        key: String,
        /// Where the first row is (`file:line`).
        first: String,
    },
    /// Rows of a seed sweep and of a CommonRoad sweep together.
    #[error("{file}:{line}: a {found} row, but the rows before are from a {expected}")]
    MixedKinds {
        /// The `runs.jsonl`.
        file: PathBuf,
        /// The line, from 1.
        line: usize,
        /// This row's kind.
        found: &'static str,
        /// The earlier rows' kind.
        expected: &'static str,
    },
}

/// The sort key of a row: a seed or a file name.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
enum Key {
    Seed(u64),
    File(String),
}

impl Key {
    fn kind(&self) -> &'static str {
        match self {
            Self::Seed(_) => "seed sweep",
            Self::File(_) => "CommonRoad sweep",
        }
    }
}

/// One parsed row.
enum Row {
    /// A seed run: its report, or why it did not complete.
    Seed(u64, Result<Box<Report>, String>),
    /// A CommonRoad sweep's row.
    CommonRoad(CommonRoadRow),
}

/// Reads one line of a `runs.jsonl`.
fn parse_row(text: &str) -> Result<(Key, Row), String> {
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
    let object = value.as_object().ok_or("not a JSON object")?;
    if object.contains_key("file") {
        let row: CommonRoadRow =
            serde_json::from_value(value).map_err(|e| format!("not a CommonRoad sweep row: {e}"))?;
        return Ok((Key::File(row.file.clone()), Row::CommonRoad(row)));
    }
    let seed = object
        .get("seed")
        .and_then(serde_json::Value::as_u64)
        .ok_or("neither a CommonRoad row (no `file`) nor a seed run (no numeric `seed`)")?;
    if !object.contains_key("scenario")
        && let Some(error) = object.get("error").and_then(serde_json::Value::as_str)
    {
        return Ok((Key::Seed(seed), Row::Seed(seed, Err(error.to_owned()))));
    }
    let report: Report = serde_json::from_value(value).map_err(|e| format!("not a seed run's report: {e}"))?;
    Ok((Key::Seed(seed), Row::Seed(seed, Ok(Box::new(report)))))
}

/// The rows of every shard, by key, each with its line and where it came from.
type Rows = BTreeMap<Key, (String, Row, String)>;

fn read_shard(dir: &Path, rows: &mut Rows) -> Result<(), MergeError> {
    if !dir.is_dir() {
        return Err(MergeError::NoFolder(dir.to_path_buf()));
    }
    let file = dir.join("runs.jsonl");
    let text = std::fs::read_to_string(&file).map_err(|source| MergeError::Io { path: file.clone(), source })?;
    for (index, line) in text.lines().enumerate().filter(|(_, line)| !line.trim().is_empty()) {
        let line_number = index + 1;
        let (key, row) = parse_row(line).map_err(|message| MergeError::Malformed {
            file: file.clone(),
            line: line_number,
            message,
        })?;
        if let Some(expected) = rows.keys().next().map(Key::kind).filter(|kind| *kind != key.kind()) {
            return Err(MergeError::MixedKinds { file, line: line_number, found: key.kind(), expected });
        }
        let place = format!("{}:{line_number}", file.display());
        if let Some((_, _, first)) = rows.get(&key) {
            let key = match &key {
                Key::Seed(seed) => format!("seed {seed}"),
                Key::File(name) => name.clone(),
            };
            return Err(MergeError::Duplicate { file, line: line_number, key, first: first.clone() });
        }
        rows.insert(key, (line.to_owned(), row, place));
    }
    Ok(())
}

/// The scenario name and the limits a seed sweep's `summary.json` records (the first shard's
/// that has them; else the planner's default limits).
fn seed_sweep_context(shards: &[PathBuf]) -> (String, (f64, f64)) {
    let defaults = trajectory::frenet_planner::FrenetPlannerConfig::default();
    let recorded = shards.iter().find_map(|dir| {
        let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
        let summary: serde_json::Value = serde_json::from_str(&text).ok()?;
        let limits = &summary["limits"];
        Some((
            summary["scenario"].as_str()?.to_owned(),
            (limits["max_accel_mps2"].as_f64()?, limits["max_jerk_mps3"].as_f64()?),
        ))
    });
    recorded.unwrap_or_else(|| ("merged sweep".to_owned(), (defaults.max_accel_mps2, defaults.max_jerk_mps3)))
}

/// Merges `shards` into `out`; returns whether every merged run succeeded.
///
/// # Errors
/// See [`MergeError`].
pub fn merge(out: &Path, shards: &[PathBuf]) -> Result<bool, MergeError> {
    let mut rows = Rows::new();
    for dir in shards {
        read_shard(dir, &mut rows)?;
    }
    let io = |path: PathBuf| move |source| MergeError::Io { path, source };
    std::fs::create_dir_all(out).map_err(io(out.to_path_buf()))?;
    let is_commonroad = matches!(rows.keys().next(), Some(Key::File(_)));
    if is_commonroad {
        let mut parsed: Vec<CommonRoadRow> = rows
            .into_values()
            .filter_map(|(_, row, _)| match row {
                Row::CommonRoad(row) => Some(row),
                Row::Seed(..) => None,
            })
            .collect();
        // The rows were read whole and are written back in the same (file) order.
        let summary = commonroad_sweep::write_files(out, &mut parsed).map_err(io(out.to_path_buf()))?;
        super::commonroad_sweep::print_rows(&parsed);
        crate::outln!(
            "merged {} scenarios: {} reached the goal, {} failed, {} could not be run",
            summary.scenarios,
            summary.goal_reached,
            summary.failed,
            summary.load_errors
        );
        return Ok(summary.all_succeeded());
    }
    let mut lines = String::new();
    let mut tally = super::sweep::SeedTally::default();
    for (line, row, _) in rows.into_values() {
        lines.push_str(&line);
        lines.push('\n');
        if let Row::Seed(seed, result) = row {
            tally.add(seed, result.map(|report| *report));
        }
    }
    std::fs::write(out.join("runs.jsonl"), lines).map_err(io(out.join("runs.jsonl")))?;
    let (scenario, limits) = seed_sweep_context(shards);
    tally.print_worst();
    let summary = tally.summary(&scenario, limits);
    std::fs::write(out.join("summary.json"), summary.to_string() + "\n").map_err(io(out.join("summary.json")))?;
    sweep_report::sort_worst_first(&mut tally.rows, limits);
    // The shards' full reports of their worst seeds stay in the shard folders.
    sweep_report::write_index(out, &scenario, &tally.rows, &[], limits).map_err(io(out.join("index.html")))?;
    crate::outln!("merged {} runs, {} failed", tally.rows.len(), tally.failures);
    Ok(tally.failures == 0)
}

/// `pipeline sweep-merge`: exit code 0 when every merged run succeeded, 1 when some did not,
/// 2 for bad input.
pub fn run_merge(out: &Path, shards: &[PathBuf]) -> ExitCode {
    match merge(out, shards) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(error) => {
            eprintln!("error: {error}");
            ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::sweep::{SweepPlan, run_sweep};

    fn seeds_of(dir: &Path) -> Vec<u64> {
        let text = std::fs::read_to_string(dir.join("runs.jsonl")).expect("runs.jsonl");
        text.lines()
            .map(|line| parse_row(line).map(|(key, _)| key))
            .map(|key| match key {
                Ok(Key::Seed(seed)) => seed,
                other => panic!("not a seed row: {other:?}"),
            })
            .collect()
    }

    #[test]
    fn a_seed_sweeps_shards_merge_into_the_unsharded_sweep() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/parking.ron");
        let mut loaded = crate::scenario::load(&path).expect("the shipped scenario is valid");
        // Short runs: every seed ends unparked at its time limit, a failure with its report kept.
        loaded.scenario.stop.max_duration_s = common::checked::Positive::new(1.0).expect("positive");
        let root = std::env::temp_dir().join(format!("seed-merge-{}", std::process::id()));
        let whole = root.join("whole");
        let _ = run_sweep(&loaded, &SweepPlan::parse("1..=3", None, 2).expect("a plan"), &whole);
        let shards = [root.join("shard-0"), root.join("shard-1")];
        for (i, shard) in shards.iter().enumerate() {
            let plan = SweepPlan::parse("1..=3", Some(&format!("{i}/2")), 2).expect("a plan");
            let _ = run_sweep(&loaded, &plan, shard);
        }
        let merged = root.join("merged");
        assert!(!merge(&merged, &shards).expect("merges"), "no seed parked");
        assert_eq!(seeds_of(&merged), [1, 2, 3]);
        let read = |dir: &Path| -> serde_json::Value {
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("written")).expect("JSON")
        };
        let (expected, found) = (read(&whole), read(&merged));
        for field in ["runs", "failures", "scenario", "limits"] {
            assert_eq!(found[field], expected[field], "{field}: {found}");
        }
        let html = std::fs::read_to_string(merged.join("index.html")).expect("index.html");
        assert_eq!(html.matches("<tr><td>").count(), 3, "one row per seed");
        let _ = std::fs::remove_dir_all(&root);
    }
}
