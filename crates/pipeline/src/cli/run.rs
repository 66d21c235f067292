//! Running one scenario from the command line: Ctrl-C handling, the summary on stdout and the
//! report files.

use crate::runtime::{Ending, RunOptions};
use crate::scenario::LoadedScenario;
use output::report::Report;
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::Ordering;

/// Where a run writes its files.
#[derive(Debug, Clone, Copy, Default)]
pub struct Outputs<'a> {
    /// report.json, report.html and the plots go into this folder.
    pub report_dir: Option<&'a Path>,
    /// The MCAP recording.
    pub record: Option<&'a Path>,
    /// The CommonRoad solution XML (CommonRoad runs only).
    pub solution: Option<&'a Path>,
    /// Print the report as one JSON line.
    pub json: bool,
}

/// Runs one scenario with the full stack, prints a summary and writes the report.
pub fn run_once(loaded: &LoadedScenario, report_dir: Option<&Path>, record: Option<&Path>, json: bool) -> ExitCode {
    run_with_outputs(loaded, Outputs { report_dir, record, solution: None, json })
}

/// [`run_once`] with every output file, the CommonRoad solution included.
pub fn run_with_outputs(loaded: &LoadedScenario, outputs: Outputs<'_>) -> ExitCode {
    let Outputs { report_dir, record, solution, json } = outputs;
    let options = RunOptions {
        record: record.map(Path::to_path_buf),
        report_dir: report_dir.map(Path::to_path_buf),
        ..RunOptions::default()
    };
    let stop = options.stop.clone();
    if let Err(error) = ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed)) {
        tracing::warn!("cannot install the Ctrl-C handler: {error}");
    }
    let outcome = match crate::runtime::stages::run_with_stack(loaded, &options) {
        Ok(outcome) => outcome,
        Err(error) => {
            eprintln!("error: {error}");
            return ExitCode::from(2);
        }
    };
    print_summary(&outcome.report);
    if let Some(path) = solution {
        let Some(states) = &outcome.report.commonroad_solution else {
            eprintln!("error: --solution: this run is not a CommonRoad run");
            return ExitCode::from(2);
        };
        let written = commonroad::write_solution(states)
            .map_err(|e| e.to_string())
            .and_then(|text| std::fs::write(path, text).map_err(|e| e.to_string()));
        match written {
            Ok(()) => crate::outln!("solution: {} ({})", path.display(), states.benchmark_id()),
            Err(error) => {
                eprintln!("error: cannot write the solution to {}: {error}", path.display());
                return ExitCode::from(2);
            }
        }
    }
    if let Some(dir) = report_dir {
        match output::write_report(dir, &outcome.report) {
            Ok(true) => crate::outln!(
                "report: {} and {}",
                dir.join("report.json").display(),
                dir.join(output::html_report::REPORT_FILE).display()
            ),
            Ok(false) => {
                crate::outln!("report: {} (no replay streams: no report.html)", dir.join("report.json").display())
            }
            Err(error) => {
                eprintln!("error: cannot write the report into {}: {error}", dir.display());
                return ExitCode::from(2);
            }
        }
    }
    if let Some(path) = record {
        // A recording holds at least its map message; without one nothing was written.
        match std::fs::metadata(path) {
            Ok(metadata) if outcome.report.recorded_messages > 0 => crate::outln!(
                "recording: {} ({} messages, {:.1} MB)",
                path.display(),
                outcome.report.recorded_messages,
                metadata.len() as f64 / 1e6
            ),
            _ => eprintln!("warning: no recording was written to {}", path.display()),
        }
    }
    if json {
        match serde_json::to_string(&outcome.report) {
            Ok(line) => crate::outln!("{line}"),
            Err(error) => eprintln!("error: cannot serialise the report: {error}"),
        }
    }
    match outcome.ending {
        // For example a parking run that did not park (no path, time limit).
        Ending::Completed if outcome.report.task_failure().is_some() => ExitCode::from(1),
        Ending::Completed => ExitCode::SUCCESS,
        Ending::Interrupted => {
            eprintln!("interrupted: the report covers the run so far");
            ExitCode::from(1)
        }
        Ending::StageFailed(reason) => {
            eprintln!("error: {reason}; the report covers the run up to the failure");
            ExitCode::from(1)
        }
    }
}

/// The summary line naming every stage that missed its rate (ticks skipped while its previous
/// step was still running) or stalled past the timeout, with the oldest input it ran on; `None`
/// when every stage kept its rate. A stage that falls behind degrades as ARCHITECTURE.md says
/// (the others go on with its last output), and this line is where a run says so.
fn missed_deadlines_line(report: &Report) -> Option<String> {
    let stages = &report.stages;
    let named = [
        ("localization", &stages.localization),
        ("prediction", &stages.prediction),
        ("behavior", &stages.behavior),
        ("trajectory", &stages.trajectory),
    ];
    let missed: Vec<String> = named
        .iter()
        .filter_map(|(name, stage)| stage.as_ref().map(|s| (name, s)))
        .filter(|(_, s)| s.skipped_ticks > 0 || s.stalls > 0)
        .map(|(name, s)| {
            let stalls = if s.stalls > 0 { format!(", stalled {} time(s)", s.stalls) } else { String::new() };
            format!(
                "{name} skipped {} of its {:.0} Hz ticks{stalls} (oldest input {:.0} ms)",
                s.skipped_ticks, s.rate_hz, s.input_age_max_ms
            )
        })
        .collect();
    (!missed.is_empty()).then(|| format!("  missed deadlines: {}", missed.join("; ")))
}

fn print_summary(report: &Report) {
    crate::outln!("scenario {} (seed {})", report.scenario, report.seed);
    crate::outln!(
        "  drove {:.0} m in {:.1} s simulated ({:.2} s wall, {:.0}x real time, start-up {:.3} s), mean speed {:.1} m/s (traffic allowed {:.1})",
        report.distance_m,
        report.sim_time_s,
        report.wall_time_s,
        report.realtime_factor,
        report.startup_s,
        report.mean_speed_mps,
        report.traffic_allowed_speed_mps
    );
    crate::outln!(
        "  collisions {}, max accel {:.2} m/s^2 (at {:.2} s), max jerk {:.2} m/s^3 (at {:.2} s), above limit {:.2} s, lane changes {} (longest {:.2} s)",
        report.collisions,
        report.max_accel_mps2,
        report.max_accel_at_s,
        report.max_jerk_mps3,
        report.max_jerk_at_s,
        report.speed_limit_exceeded_s,
        report.lane_changes,
        report.longest_lane_change_s
    );
    crate::outln!(
        "  localization rmse {:.3} m, p99 {:.3} m, max {:.3} m ({:.3} m after 10 s)",
        report.localization_rmse_m,
        report.localization_p99_m,
        report.localization_max_error_m,
        report.localization_max_after_10s_m
    );
    if let Some(line) = missed_deadlines_line(report) {
        crate::outln!("{line}");
    }
    if !report.kidnaps.is_empty() {
        let recoveries: Vec<String> = report
            .kidnaps
            .iter()
            .map(|k| match k.recovery_s {
                Some(recovery_s) => format!("at {:.1} s found again after {recovery_s:.2} s", k.at_s),
                None => format!("at {:.1} s never found again", k.at_s),
            })
            .collect();
        crate::outln!("  kidnapped: {}", recoveries.join("; "));
        crate::outln!(
            "  localization while localized: rmse {:.3} m, max {:.3} m",
            report.localization_settled_rmse_m,
            report.localization_settled_max_error_m
        );
    }
    if let Some(section) = &report.intersection {
        print_intersection_summary(section);
    }
    if let Some(section) = &report.commonroad {
        let outcome = match (&section.message, section.goal_reached_step) {
            (None, Some(step)) => format!("GOAL REACHED at step {step}"),
            (Some(message), _) => format!("FAILED: {message}"),
            (None, None) => "FAILED".to_owned(),
        };
        crate::outln!(
            "  {}: {outcome}; route {:?}, {} lane(s) of {:.2} m ({:.2} to {:.2}), {} states",
            section.benchmark_id,
            section.route,
            section.lanes,
            section.lane_width_m,
            section.lane_width_range_m.0,
            section.lane_width_range_m.1,
            section.solution_states
        );
        for h in &section.prediction_errors {
            crate::outln!(
                "  prediction at {:.0} s over {} predictions: ADE/FDE {:.2}/{:.2} m (constant velocity {:.2}/{:.2} m)",
                h.horizon_s,
                h.samples,
                h.ade_m,
                h.fde_m,
                h.cv_ade_m,
                h.cv_fde_m
            );
        }
    }
    if let Some(parking) = &report.parking {
        match parking.time_to_park_s {
            Some(time_s) if parking.reached => crate::outln!(
                "  PARKED in {time_s:.1} s: {:.3} m and {:.2} deg from the slot, {} direction switches, {} plan(s), {:.0} ms planning",
                parking.final_position_error_m,
                parking.final_heading_error_rad.to_degrees(),
                parking.direction_switches,
                parking.plans,
                parking.planning_ms
            ),
            _ => crate::outln!(
                "  NOT PARKED: {} ({:.3} m and {:.2} deg from the slot)",
                parking.message.as_deref().unwrap_or("unknown reason"),
                parking.final_position_error_m,
                parking.final_heading_error_rad.to_degrees()
            ),
        }
    }
    if let Some(explore) = &report.explore {
        print_explore_summary(explore);
    }
}

fn print_explore_summary(explore: &output::sections::ExploreReport) {
    let replans = explore.replans.len();
    match explore.time_to_goal_s {
        Some(time_s) if explore.reached => crate::outln!(
            "  GOAL in {time_s:.1} s: drove {:.0} m, {} the known-map path ({}), {} direction switches, {replans} plan(s), search p50 {:.1} ms, max {:.1} ms (step with the map update: p50 {:.1} ms, max {:.1} ms)",
            explore.driven_m,
            explore.distance_ratio.map_or("-".to_owned(), |r| format!("{r:.2}x")),
            explore.shortest_known_m.map_or("none found".to_owned(), |m| format!("{m:.0} m")),
            explore.direction_switches,
            explore.search_ms_p50,
            explore.search_ms_max,
            explore.planning_ms_p50,
            explore.planning_ms_max
        ),
        _ => crate::outln!(
            "  GOAL NOT REACHED: {} ({:.1} m from it, {replans} plan(s))",
            explore.message.as_deref().unwrap_or("unknown reason"),
            explore.final_goal_distance_m
        ),
    }
}

fn print_intersection_summary(section: &output::sections::IntersectionReport) {
    let outcome = if section.completed { "CROSSED" } else { "NOT CROSSED" };
    crate::outln!(
        "  {outcome}: {} of {} crossings, waited {:.1} s, min gap {:.2} m, {} other vehicles ({} collisions among them)",
        section.crossings_completed,
        section.crossings_required,
        section.time_waited_s,
        section.min_gap_m,
        section.traffic_vehicles,
        section.traffic_collisions
    );
    if let Some(message) = &section.message {
        crate::outln!("  {message}");
    }
    crate::outln!(
        "  clustering: {} clusters from {} tracks (purity {:.3}); manoeuvre accuracy {:.3} over {} vehicles; ADE/FDE 1 s {:.2}/{:.2} m, 3 s {:.2}/{:.2} m",
        section.clusters_learned,
        section.training_tracks,
        section.cluster_purity,
        section.maneuver_accuracy,
        section.vehicles_scored,
        section.ade_1s_m,
        section.fde_1s_m,
        section.ade_3s_m,
        section.fde_3s_m
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use output::metrics::StageStats;

    #[test]
    fn a_stage_that_skipped_ticks_or_stalled_is_named_in_the_summary() {
        let mut report = Report::new("test", 1);
        let mut kept = StageStats::new(10.0);
        kept.record_step(0.1, 100.0);
        report.stages.localization = Some(kept.report());
        assert_eq!(missed_deadlines_line(&report), None, "every stage kept its rate");
        let mut late = StageStats::new(10.0);
        late.record_step(0.1, 150_000.0);
        late.input_age_ms.record(250.0);
        late.skipped_ticks = 3;
        late.stalls = 1;
        report.stages.trajectory = Some(late.report());
        let line = missed_deadlines_line(&report).expect("a line");
        assert!(line.contains("trajectory skipped 3 of its 10 Hz ticks, stalled 1 time(s)"), "{line}");
        assert!(line.contains("oldest input 25"), "{line}");
        assert!(!line.contains("localization"), "{line}");
    }
}
