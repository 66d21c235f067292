//! `Report::without_wall_clock`: it clears every wall-clock measurement and nothing else, so two
//! runs that differ only in timing compare equal and two that drove differently do not.

use output::metrics::StageStats;
use output::report::{Report, StagesReport};
use output::sections::{ExploreReport, IntersectionReport, ReplanEvent, ReplanReason};

/// A report of one drive with the given wall-clock measurements (`scale` multiplies them all).
fn timed_report(scale: f64) -> Report {
    let mut stats = StageStats::new(10.0);
    stats.record_step(1.0, 120.0 * scale);
    stats.record_step(4000.0, 300.0 * scale);
    let replan = |planning_ms: f64| ReplanEvent {
        time_s: 3.0,
        reason: ReplanReason::Blocked,
        expansions: 17,
        found: true,
        length_m: 42.0,
        planning_ms,
        search_ms: 0.5 * planning_ms,
        heuristic_repairs: 9,
    };
    let mut report = Report::new("timed", 7);
    report.wall_time_s = 2.5 * scale;
    report.startup_s = 0.04 * scale;
    report.realtime_factor = 80.0 / scale;
    report.peak_rss_mb = Some(15.0 * scale);
    report.distance_m = 1234.5;
    report.collisions = 1;
    report.stages =
        StagesReport { localization: Some(stats.report()), trajectory: Some(stats.report()), ..Default::default() };
    report.explore = Some(ExploreReport {
        replans: vec![replan(3.0 * scale), replan(7.0 * scale)],
        planning_ms_p50: 3.0 * scale,
        planning_ms_max: 7.0 * scale,
        search_ms_p50: 1.5 * scale,
        search_ms_max: 3.5 * scale,
        driven_m: 50.0,
        ..Default::default()
    });
    report.intersection =
        Some(IntersectionReport { training_wall_s: 1.2 * scale, clusters_learned: 12, ..Default::default() });
    report
}

#[test]
fn runs_that_differ_only_in_timing_compare_equal_without_the_wall_clock() {
    let (fast, slow) = (timed_report(1.0), timed_report(3.0));
    assert_ne!(fast, slow, "the timings differ");
    assert_eq!(fast.without_wall_clock(), slow.without_wall_clock());
}

#[test]
fn every_wall_clock_field_is_cleared() {
    let cleared = timed_report(2.0).without_wall_clock();
    assert_eq!((cleared.wall_time_s, cleared.startup_s, cleared.realtime_factor), (0.0, 0.0, 0.0));
    assert_eq!(cleared.peak_rss_mb, None);
    for stage in [&cleared.stages.localization, &cleared.stages.trajectory] {
        let stage = stage.as_ref().expect("the stage is kept");
        assert_eq!((stage.step_p50_us, stage.step_p99_us), (0.0, 0.0));
        assert!(stage.step_p99_by_hour_us.is_empty());
        assert_eq!((stage.steps, stage.rate_hz), (2, 10.0), "the step count is not a timing");
    }
    let explore = cleared.explore.expect("the section is kept");
    assert_eq!(
        (explore.planning_ms_p50, explore.planning_ms_max, explore.search_ms_p50, explore.search_ms_max),
        (0.0, 0.0, 0.0, 0.0)
    );
    assert!(explore.replans.iter().all(|replan| replan.planning_ms == 0.0 && replan.search_ms == 0.0));
    assert_eq!(explore.replans[1].expansions, 17, "the search's work is not a timing");
    assert_eq!(cleared.intersection.expect("the section is kept").training_wall_s, 0.0);
}

#[test]
fn runs_that_drove_differently_still_differ_without_the_wall_clock() {
    let mut other = timed_report(1.0);
    other.distance_m += 0.001;
    assert_ne!(timed_report(1.0).without_wall_clock(), other.without_wall_clock());
    let mut fewer_steps = timed_report(1.0);
    if let Some(stage) = fewer_steps.stages.localization.as_mut() {
        stage.steps -= 1;
    }
    assert_ne!(timed_report(1.0).without_wall_clock(), fewer_steps.without_wall_clock());
}
