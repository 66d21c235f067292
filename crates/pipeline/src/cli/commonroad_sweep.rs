//! `pipeline commonroad-sweep FOLDER`: every `*.xml` of a folder run as `pipeline commonroad`
//! runs one (the built-in scenario of `scenario::commonroad::scenario_for` and the full stack),
//! `--jobs` at a time on the sweep's worker pool (`runtime::sweep_pool::run_each`). The files
//! are sorted by name and shard `I/N` takes those whose index modulo `N` is `I`, so the shards of
//! a folder are the same on every machine and `sweep-merge` joins them into the unsharded sweep.
//! The files it writes are `output::commonroad_sweep`'s.

use crate::runtime::{Ending, RunOptions};
use indicatif::{ProgressBar, ProgressStyle};
use output::commonroad_sweep::{self, CommonRoadRow};
use output::report::Report;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Which files to run, with which vehicle, how many at once.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CommonRoadSweepPlan {
    /// The files of this shard, in file-name order.
    pub files: Vec<PathBuf>,
    /// The KS vehicle type (1, 2 or 3).
    pub vehicle_type: u8,
    /// Parallel runs.
    pub jobs: usize,
}

impl CommonRoadSweepPlan {
    /// Lists `folder`'s `*.xml` files and keeps shard `shard` (`I/N`) of them.
    ///
    /// # Errors
    /// No such folder, a bad shard, vehicle type or job count.
    pub fn new(folder: &Path, shard: Option<&str>, vehicle_type: u8, jobs: usize) -> Result<Self, String> {
        let (index, count) = super::sweep::parse_shard(shard)?;
        if jobs == 0 {
            return Err("--jobs must be at least 1".into());
        }
        if !::commonroad::VehicleType::ALL.iter().any(|vehicle| vehicle.id() == vehicle_type) {
            return Err(format!("--vehicle: {vehicle_type} is not 1, 2 or 3"));
        }
        if !folder.is_dir() {
            return Err(format!("{}: no such folder", folder.display()));
        }
        let entries = std::fs::read_dir(folder).map_err(|e| format!("{}: {e}", folder.display()))?;
        let mut files: Vec<PathBuf> = entries
            .filter_map(|entry| entry.ok().map(|entry| entry.path()))
            .filter(|path| path.is_file() && path.extension().is_some_and(|ext| ext.eq_ignore_ascii_case("xml")))
            .collect();
        files.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
        let files = files.into_iter().zip(0_u64..).filter(|(_, i)| i % count == index).map(|(path, _)| path).collect();
        Ok(Self { files, vehicle_type, jobs })
    }
}

/// A file's name as its row names it.
fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(|| path.display().to_string(), |name| name.to_string_lossy().into_owned())
}

/// Runs one file: its report and why the run did not complete, if it did not; or why it could
/// not start.
fn run_file(path: &Path, vehicle_type: u8) -> Result<(Report, Option<String>), String> {
    let loaded = crate::scenario::commonroad::scenario_for(path, vehicle_type, None)
        .map_err(|errors| errors.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "))?;
    let outcome = crate::runtime::stages::run_with_stack(&loaded, &RunOptions::default()).map_err(|e| e.to_string())?;
    let ending = match outcome.ending {
        Ending::Completed => None,
        other => Some(format!("{other:?}")),
    };
    Ok((outcome.report, ending))
}

/// Writes `report`'s solution to `dir/solutions/<scenario id>.xml`.
fn write_solution(dir: &Path, report: &Report) -> Result<(), String> {
    let Some(solution) = &report.commonroad_solution else { return Ok(()) };
    let folder = dir.join("solutions");
    let path = folder.join(format!("{}.xml", solution.scenario_id));
    let text = commonroad::write_solution(solution).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(&folder)
        .and_then(|()| std::fs::write(&path, text))
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// Runs the sweep of `plan` and writes its files (and with `solutions` each solution) into
/// `dir`. Exit code 0 when every scenario reached its goal, 1 when some did not or could not be
/// run, 2 when `dir` cannot be written.
pub fn run_commonroad_sweep(plan: &CommonRoadSweepPlan, dir: &Path, solutions: bool) -> ExitCode {
    if let Err(error) = std::fs::create_dir_all(dir) {
        eprintln!("error: cannot create {}: {error}", dir.display());
        return ExitCode::from(2);
    }
    let progress = ProgressBar::new(plan.files.len() as u64);
    progress.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} scenarios, {elapsed} elapsed, eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut rows = Vec::with_capacity(plan.files.len());
    let mut write_errors = 0;
    let work = |path: &PathBuf| run_file(path, plan.vehicle_type);
    crate::runtime::sweep_pool::run_each(&plan.files, plan.jobs, work, |index, result| {
        progress.inc(1);
        let file = file_name(&plan.files[index]);
        rows.push(match result {
            Ok((report, ending)) => {
                if solutions && let Err(error) = write_solution(dir, &report) {
                    eprintln!("error: {file}: {error}");
                    write_errors += 1;
                }
                CommonRoadRow::from_report(&file, &report, ending)
            }
            Err(error) => CommonRoadRow::load_error(&file, error),
        });
    });
    progress.finish();
    let summary = match commonroad_sweep::write_files(dir, &mut rows) {
        Ok(summary) => summary,
        Err(error) => {
            eprintln!("error: cannot write the sweep's files into {}: {error}", dir.display());
            return ExitCode::from(2);
        }
    };
    print_rows(&rows);
    crate::outln!(
        "{} scenarios: {} reached the goal, {} failed, {} could not be run; index: {}",
        summary.scenarios,
        summary.goal_reached,
        summary.failed,
        summary.load_errors,
        dir.join("index.html").display()
    );
    if write_errors > 0 {
        ExitCode::from(2)
    } else if summary.all_succeeded() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

/// One line per scenario on stdout.
pub fn print_rows(rows: &[CommonRoadRow]) {
    for row in rows {
        let status = match (&row.error, &row.message) {
            (Some(error), _) => format!("NOT RUN: {error}"),
            (None, Some(message)) => format!("FAILED: {message}"),
            (None, None) => "GOAL REACHED".to_owned(),
        };
        let p99 = row.planning_p99_us.map_or_else(String::new, |p99| format!(", planning p99 {p99:.0} us"));
        crate::outln!("  {}: {status}{p99}", row.file);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_are_sorted_by_name_and_sharded_by_index() {
        let dir = std::env::temp_dir().join(format!("cr-sweep-plan-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("a temp folder");
        for name in ["c.xml", "a.xml", "b.XML", "notes.txt", "d.xml"] {
            std::fs::write(dir.join(name), "").expect("writes");
        }
        let names = |shard: Option<&str>| -> Vec<String> {
            CommonRoadSweepPlan::new(&dir, shard, 2, 1)
                .expect("a valid plan")
                .files
                .iter()
                .map(|p| file_name(p))
                .collect()
        };
        assert_eq!(names(None), ["a.xml", "b.XML", "c.xml", "d.xml"]);
        assert_eq!(names(Some("0/2")), ["a.xml", "c.xml"]);
        assert_eq!(names(Some("1/2")), ["b.XML", "d.xml"]);
        assert!(CommonRoadSweepPlan::new(&dir, Some("2/2"), 2, 1).is_err());
        assert!(CommonRoadSweepPlan::new(&dir, None, 4, 1).is_err());
        assert!(CommonRoadSweepPlan::new(&dir, None, 2, 0).is_err());
        assert!(CommonRoadSweepPlan::new(&dir.join("missing"), None, 2, 1).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
