//! End-to-end runs of the shipped scenarios with the whole stack, each against its own pass
//! criteria (the pipeline issue's limits: no collision, total acceleration and jerk within
//! 10 m/s^2 and 10 m/s^3 over 0.02 s, never above the limit, lane changes under 3 s, a full lap).

use pipeline::runtime::{Ending, RunOptions};
use std::path::Path;

fn scenario_path(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios").join(format!("{name}.ron"))
}

fn run(name: &str) -> pipeline::output::report::Report {
    let loaded = pipeline::scenario::load(&scenario_path(name)).expect("the shipped scenario is valid");
    let outcome = pipeline::runtime::stages::run_with_stack(&loaded, &RunOptions::default()).expect("the stack builds");
    assert_eq!(outcome.ending, Ending::Completed, "{name}");
    outcome.report
}

fn assert_drives_within_limits(name: &str, report: &pipeline::output::report::Report, lap_m: f64) {
    assert_eq!(report.collisions, 0, "{name}: collisions");
    assert!(report.max_accel_mps2 <= 10.0, "{name}: accel {} at {} s", report.max_accel_mps2, report.max_accel_at_s);
    assert!(report.max_jerk_mps3 <= 10.0, "{name}: jerk {} at {} s", report.max_jerk_mps3, report.max_jerk_at_s);
    assert_eq!(report.speed_limit_exceeded_s, 0.0, "{name}: above the limit");
    assert!(report.longest_lane_change_s <= 3.0, "{name}: lane change of {} s", report.longest_lane_change_s);
    assert_eq!(report.outside_lane_s, 0.0, "{name}: off the carriageway");
    assert!(report.distance_m >= lap_m, "{name}: drove {} of {lap_m} m", report.distance_m);
    assert!(report.localization_max_error_m < 0.5, "{name}: localization error {}", report.localization_max_error_m);
}

#[test]
fn highway_default_scenario_drives_a_clean_lap() {
    let report = run("highway");
    assert_drives_within_limits("highway", &report, 4400.0);
    assert!(report.mean_speed_mps > 0.85 * 22.35, "mean speed {}", report.mean_speed_mps);
}

#[test]
fn the_bicycle_ego_tracks_its_plans_through_clean_laps() {
    // highway-bicycle.ron: the ego is a kinematic bicycle under the Stanley controller, and the
    // motion metrics are measured on its own motion. Over seeds 1..=50 the worst figures were
    // 0.030 m of cross-track error (seed 4), 0.0066 rad of heading error, 3.84 m/s^3 of jerk
    // and 2.99 m/s^2 of acceleration, with no collision and no time off the carriageway or
    // above the limit; the bounds below leave room above those.
    for seed in 1..=3 {
        let mut loaded =
            pipeline::scenario::load(&scenario_path("highway-bicycle")).expect("the shipped scenario is valid");
        loaded.scenario.seed = seed;
        let outcome =
            pipeline::runtime::stages::run_with_stack(&loaded, &RunOptions::default()).expect("the stack builds");
        assert_eq!(outcome.ending, Ending::Completed, "seed {seed}");
        let report = outcome.report;
        let name = format!("highway-bicycle seed {seed}");
        assert_drives_within_limits(&name, &report, 4400.0);
        assert!(report.mean_speed_mps > 0.85 * 22.35, "{name}: mean speed {}", report.mean_speed_mps);
        let tracking = report.tracking.expect("a bicycle run reports its tracking");
        assert!(tracking.cross_track_max_m <= 0.1, "{name}: {tracking:?}");
        assert!(tracking.cross_track_p50_m <= 0.01, "{name}: {tracking:?}");
        assert!(tracking.heading_error_max_rad <= 0.02, "{name}: {tracking:?}");
        assert_eq!(tracking.ticks_without_plan, 0, "{name}");
    }
}

#[test]
fn udacity_highway_drives_a_clean_lap() {
    if common::testdata::data_path("highway/highway_map.csv").is_none() {
        return;
    }
    let report = run("udacity-highway");
    assert_drives_within_limits("udacity-highway", &report, 6945.0);
    assert!(report.mean_speed_mps > 0.85 * 22.352, "mean speed {}", report.mean_speed_mps);
}

#[test]
fn dense_traffic_is_driven_through_cleanly() {
    let report = run("highway-dense");
    assert_drives_within_limits("highway-dense", &report, 4400.0);
    // 90 vehicles at 14-21 m/s on three lanes: the ego still keeps up with the fast ones.
    assert!(report.mean_speed_mps > 0.8 * 22.35, "mean speed {}", report.mean_speed_mps);
    assert!(report.lane_changes >= 1, "it overtakes");
}

#[test]
fn a_stopped_vehicle_is_passed() {
    let report = run("stopped-vehicle");
    assert_drives_within_limits("stopped-vehicle", &report, 4400.0);
    assert!(report.lane_changes >= 1);
}

#[test]
fn a_slow_truck_is_overtaken() {
    let report = run("slow-truck");
    assert_drives_within_limits("slow-truck", &report, 4400.0);
    // Stuck behind the 8 m/s truck the lap would average well under 10 m/s.
    assert!(report.mean_speed_mps > 18.0, "mean speed {}", report.mean_speed_mps);
}

#[test]
fn stale_predictions_are_used_and_the_run_stays_clean() {
    let report = run("stale-prediction");
    assert_drives_within_limits("stale-prediction", &report, 4400.0);
    let behavior = report.stages.behavior.as_ref().expect("behavior ran");
    // Prediction runs at 1 Hz with 0.8 s latency: behavior decides on predictions up to 1.8 s old.
    assert!(behavior.input_age_max_ms > 1000.0, "{behavior:?}");
}

#[test]
fn a_cut_in_is_met_within_the_limits() {
    // The cutter appears 12 m ahead 6.7 m/s slower, inside the hard headway: the planner brakes
    // with its jerk-limited emergency profile. Over seeds 1..=20 the worst were 6.6 m/s^2,
    // 8.9 m/s^3 and a 2.4 s lane change (before that profile: 28.9 m/s^3 and a 3.2 s swerve).
    for seed in 1..=3 {
        let mut loaded = pipeline::scenario::load(&scenario_path("cut-in")).expect("the shipped scenario is valid");
        loaded.scenario.seed = seed;
        let outcome =
            pipeline::runtime::stages::run_with_stack(&loaded, &RunOptions::default()).expect("the stack builds");
        assert_eq!(outcome.ending, Ending::Completed);
        assert_drives_within_limits(&format!("cut-in seed {seed}"), &outcome.report, 4400.0);
    }
}

#[test]
fn a_kidnapped_car_is_found_again_without_gps() {
    let report = run("kidnapped");
    // Localization only: the world drives the ego; GPS is out from 5 s on; two kidnappings.
    assert_eq!(report.kidnaps.len(), 2, "{:?}", report.kidnaps);
    for kidnap in &report.kidnaps {
        let recovery_s = kidnap.recovery_s.unwrap_or(f64::INFINITY);
        // The localization issue's bound: within 50 filter steps (10 Hz).
        assert!(recovery_s <= 5.0, "kidnapped at {} s: recovered after {recovery_s} s", kidnap.at_s);
    }
    assert!(
        report.localization_max_error_m > 100.0,
        "the kidnappings moved the car: {}",
        report.localization_max_error_m
    );
    // Once found, never lost again (the error right after a recovery is up to ~0.6 m while the
    // injected hypothesis is refined; see the localization issue for the filter's own bounds).
    assert!(report.localization_settled_max_error_m < 1.0, "settled error {}", report.localization_settled_max_error_m);
    assert!(report.localization_settled_rmse_m < 0.1, "settled RMSE {}", report.localization_settled_rmse_m);
    assert!(report.distance_m > 2500.0, "drove {} m", report.distance_m);
    assert!(report.max_jerk_mps3 <= 10.0, "the jumps are not counted as motion: {}", report.max_jerk_mps3);
}

#[test]
fn a_run_is_reproducible_apart_from_wall_clock_fields() {
    assert_eq!(strip_wall_clock(&run("highway")), strip_wall_clock(&run("highway")));
}

#[test]
fn the_car_backs_into_the_parking_slot() {
    let report = run("parking");
    let parking = report.parking.as_ref().expect("a parking run reports its parking section");
    // parking.ron's own pass criteria: in the slot within 0.3 m and 5 degrees, no collision with
    // the parked cars or the lot's edge, within the 90 s limit, localization error bounded.
    assert!(parking.reached, "{parking:?}");
    assert!(parking.final_position_error_m <= 0.3, "{parking:?}");
    assert!(parking.final_heading_error_rad <= 5f64.to_radians(), "{parking:?}");
    assert_eq!(report.collisions, 0, "{:?}", report.collision_events);
    let time_to_park_s = parking.time_to_park_s.expect("parked");
    assert!(time_to_park_s < 90.0 && report.sim_time_s < 90.0, "{time_to_park_s} s");
    assert!(parking.direction_switches >= 1, "it backs in: {parking:?}");
    assert_eq!(parking.plans, 1, "planned once and followed to the end");
    assert!(report.localization_max_error_m < 0.3, "localization error {}", report.localization_max_error_m);
    assert!(report.localization_rmse_m < 0.1, "localization RMSE {}", report.localization_rmse_m);
    assert!(report.max_speed_mps <= 1.5 + 1e-6 && report.speed_limit_exceeded_s == 0.0, "{}", report.max_speed_mps);
    assert!(report.max_accel_mps2 <= 2.0, "accel {} at {} s", report.max_accel_mps2, report.max_accel_at_s);
    // Over 0.02 s windows, as on the highway: the steps in curvature between Hybrid A*'s arcs
    // cap the speed (13.7 m/s^3 before the cap).
    assert!(report.max_jerk_mps3 <= 10.0, "jerk {} at {} s", report.max_jerk_mps3, report.max_jerk_at_s);
    assert!((report.distance_m - parking.path_length_m).abs() < 0.1, "drove the plan: {} m", report.distance_m);
}

/// What every discovery run must show: the goal within the time limit, no collision, the
/// driven distance against the known-map path, localization bounded.
fn assert_explores(name: &str, report: &pipeline::output::report::Report) -> pipeline::output::sections::ExploreReport {
    let explore = report.explore.clone().expect("a discovery run reports its explore section");
    assert!(explore.reached, "{name}: {explore:?}");
    assert_eq!(report.collisions, 0, "{name}: collisions");
    assert!(explore.replans.first().is_some_and(|r| r.found), "{name}: {:?}", explore.replans.first());
    let ratio = explore.distance_ratio.expect("reached, with a known-map path");
    assert!((0.9..3.0).contains(&ratio), "{name}: drove {ratio} times the known-map path");
    assert!(report.localization_max_error_m < 0.5, "{name}: localization error {}", report.localization_max_error_m);
    explore
}

#[test]
fn the_car_finds_its_way_through_a_maze_it_does_not_know() {
    let report = run("maze");
    let explore = assert_explores("maze", &report);
    assert!(explore.replans.len() >= 3, "walls appear and the plan changes: {:?}", explore.replans);
    assert!(explore.known_cells.0 < explore.known_cells.1, "the car saw part of the maze, not all of it");
    // Range noise at wall faces misplaces a few cells; a thousandth of what is known at most.
    let (known, _) = explore.known_cells;
    assert!(explore.wrong_cells.0 * 1000 <= known, "cells known free that are occupied: {:?}", explore.wrong_cells);
    assert!(explore.wrong_cells.1 * 1000 <= known, "cells known occupied that are free: {:?}", explore.wrong_cells);
}

#[test]
fn the_car_turns_round_at_a_road_block_and_takes_another_way() {
    let report = run("blocked-road");
    let explore = assert_explores("blocked-road", &report);
    assert!(
        explore.replans.iter().any(|r| r.reason == pipeline::output::sections::ReplanReason::Blocked),
        "the block is discovered and blocks the plan: {:?}",
        explore.replans
    );
    assert!(explore.direction_switches >= 1, "a multi-point turn: {explore:?}");
    // The streets are known from the start, the block is not: no scan sees into it, so its
    // inside (8 x 28 cells of 0.25 m) stays known free; its face must have been seen.
    assert!(explore.wrong_cells.0 < 8 * 28, "the block's face was mapped: {:?}", explore.wrong_cells);
}

#[test]
fn a_discovery_run_is_reproducible_apart_from_wall_clock_fields() {
    assert_eq!(strip_wall_clock(&run("blocked-road")), strip_wall_clock(&run("blocked-road")));
}

#[test]
fn a_parking_run_is_reproducible_apart_from_wall_clock_fields() {
    assert_eq!(strip_wall_clock(&run("parking")), strip_wall_clock(&run("parking")));
}

fn run_seed(name: &str, seed: u64) -> pipeline::output::report::Report {
    let mut loaded = pipeline::scenario::load(&scenario_path(name)).expect("the shipped scenario is valid");
    loaded.scenario.seed = seed;
    let outcome = pipeline::runtime::stages::run_with_stack(&loaded, &RunOptions::default()).expect("the stack builds");
    assert_eq!(outcome.ending, Ending::Completed, "{name} seed {seed}");
    outcome.report
}

#[test]
fn the_ego_crosses_the_junction_among_turning_traffic() {
    for seed in 1..=3 {
        let report = run_seed("intersection", seed);
        let section = report.intersection.as_ref().expect("an intersection run reports its section");
        // intersection.ron's own pass criteria: every crossing completed, no collision, total
        // acceleration and jerk within 10 m/s^2 and 10 m/s^3 over 0.02 s.
        assert!(section.completed, "seed {seed}: {section:?}");
        assert_eq!(section.crossings_completed, 3, "seed {seed}");
        assert_eq!(report.collisions, 0, "seed {seed}: {:?}", report.collision_events);
        assert!(
            report.max_accel_mps2 <= 10.0,
            "seed {seed}: accel {} at {} s",
            report.max_accel_mps2,
            report.max_accel_at_s
        );
        assert!(
            report.max_jerk_mps3 <= 10.0,
            "seed {seed}: jerk {} at {} s",
            report.max_jerk_mps3,
            report.max_jerk_at_s
        );
        assert_eq!(report.speed_limit_exceeded_s, 0.0, "seed {seed}: above the limit");
        // The learned clustering: one cluster per approach and manoeuvre, and the manoeuvre read
        // correctly from the track before the vehicle enters (1.0 on every seed of 1..=20 when
        // this was written; the bound leaves room for one miss in twenty).
        assert_eq!(section.clusters_learned, 12, "seed {seed}");
        assert!(section.maneuver_accuracy >= 0.95, "seed {seed}: accuracy {}", section.maneuver_accuracy);
        assert!(section.vehicles_scored >= 5, "seed {seed}: {} vehicles", section.vehicles_scored);
        assert!(section.fde_1s_m < 1.0 && section.fde_3s_m < 6.0, "seed {seed}: {section:?}");
        assert_eq!(section.traffic_collisions, 0, "seed {seed}: the traffic's own yield rule");
        assert!(section.min_gap_m > 0.0, "seed {seed}");
    }
}

#[test]
fn an_intersection_run_is_reproducible_apart_from_wall_clock_fields() {
    assert_eq!(strip_wall_clock(&run_seed("intersection", 2)), strip_wall_clock(&run_seed("intersection", 2)));
}

/// The report without its wall-clock fields (`Report::without_wall_clock`) and without
/// `recorded_messages` (which depends on whether the run was recorded), as JSON, for comparing
/// runs.
fn strip_wall_clock(report: &pipeline::output::report::Report) -> String {
    let mut report = report.without_wall_clock();
    report.recorded_messages = 0;
    serde_json::to_string(&report).expect("reports serialise")
}

/// Runs a shipped scenario with `--record` and `--report` into a fresh folder under the test
/// target's temporary folder, writes the report files and checks what every such run must have:
/// a non-empty MCAP recording with messages, `report.json`, and `report.html` naming the
/// scenario with its speed, acceleration, jerk and stage plots. Returns the report and the folder.
fn recorded_run(name: &str) -> (pipeline::output::report::Report, std::path::PathBuf) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("recorded-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    let record = dir.join(format!("{name}.mcap"));
    let report_dir = dir.join("report");
    std::fs::create_dir_all(&dir).expect("a fresh folder");
    let loaded = pipeline::scenario::load(&scenario_path(name)).expect("the shipped scenario is valid");
    let options =
        RunOptions { record: Some(record.clone()), report_dir: Some(report_dir.clone()), ..RunOptions::default() };
    let outcome = pipeline::runtime::stages::run_with_stack(&loaded, &options).expect("the stack builds");
    assert_eq!(outcome.ending, Ending::Completed, "{name}");
    let html_written = pipeline::output::write_report(&report_dir, &outcome.report).expect("the report is written");
    assert!(html_written, "{name}: the run streamed its replay, so report.html is written");

    let report = outcome.report;
    assert!(report.startup_s > 0.0, "{name}: the start-up is measured: {}", report.startup_s);
    assert!(report.recorded_messages > 0, "{name}: {} messages recorded", report.recorded_messages);
    let bytes = std::fs::read(&record).expect("the recording exists");
    assert!(bytes.len() > 1000, "{name}: the recording has {} bytes", bytes.len());
    assert!(bytes.starts_with(b"\x89MCAP0\r\n"), "{name}: the recording is an MCAP file");
    assert!(bytes.ends_with(b"\x89MCAP0\r\n"), "{name}: the recording was finished");

    assert!(report_dir.join("report.json").is_file(), "{name}: report.json");
    let html = std::fs::read_to_string(report_dir.join("report.html")).expect("report.html exists");
    assert!(html.contains(&format!("Run report: {name} (seed {})", report.seed)), "{name}: the page names its run");
    for plot in ["speed", "acceleration", "jerk", "step-times", "input-ages"] {
        let svg = std::fs::read_to_string(report_dir.join(format!("{plot}.svg"))).expect("the plot exists");
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"), "{name}: {plot}.svg");
        assert!(html.contains(&format!("id=\"plot-{plot}\"")), "{name}: {plot} is on the page");
    }
    // The replay: a map to draw (no lanes here, the map's own lines) and frames of the run.
    let replay = std::fs::read_to_string(report_dir.join("replay.jsonl")).expect("the replay stream exists");
    let mut lines = replay.lines();
    let header: serde_json::Value = serde_json::from_str(lines.next().expect("a header")).expect("a JSON header");
    assert_eq!(header["scenario"], name);
    let map_lines = header["lanes"].as_array().expect("map lines");
    assert!(map_lines.len() >= 3, "{name}: {} map lines", map_lines.len());
    assert!(
        map_lines.iter().all(|line| line.as_array().is_some_and(|points| points.len() >= 4)),
        "{name}: every map line has at least two points"
    );
    let frames = lines.count() as f64;
    // A frame every 0.2 s.
    assert!((frames - report.sim_time_s / 0.2).abs() <= 2.0, "{name}: {frames} frames in {} s", report.sim_time_s);
    (report, dir)
}

#[test]
fn a_recorded_parking_run_writes_its_recording_and_html_report() {
    let (report, dir) = recorded_run("parking");
    let report_dir = dir.join("report");
    // Localization runs (its error is plotted), behavior does not (no state plot).
    assert!(report_dir.join("localization.svg").is_file());
    assert!(!report_dir.join("behavior.svg").exists(), "a parking run has no behavior state to plot");
    let html = std::fs::read_to_string(report_dir.join("report.html")).expect("report.html exists");
    assert!(html.contains("localization RMSE"));
    // Recording and reporting do not change the run.
    assert_eq!(strip_wall_clock(&report), strip_wall_clock(&run("parking")));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_recorded_intersection_run_writes_its_recording_and_html_report() {
    let (report, dir) = recorded_run("intersection");
    let report_dir = dir.join("report");
    // Neither localization nor behavior runs at the junction: neither is plotted.
    assert!(!report_dir.join("localization.svg").exists(), "no localization error to plot");
    assert!(!report_dir.join("behavior.svg").exists(), "no behavior state to plot");
    let html = std::fs::read_to_string(report_dir.join("report.html")).expect("report.html exists");
    assert!(!html.contains("localization RMSE"), "no localization figure for a run without localization");
    // The traffic is in the replay.
    let replay = std::fs::read_to_string(report_dir.join("replay.jsonl")).expect("the replay stream exists");
    assert!(replay.lines().skip(1).any(|line| !line.contains(r#""v":[]"#)), "the other vehicles are drawn");
    assert_eq!(strip_wall_clock(&report), strip_wall_clock(&run_seed("intersection", report.seed)));
    std::fs::remove_dir_all(&dir).ok();
}
