//! Tests of the bicycle ego through scenarios: the `motion` option's parsing and checks, replanning
//! from the measured state, the tracking report.
use common::geometry::Pose2;
use common::messages::Trajectory;
use common::time::Stamp;
use sim::bicycle::*;
use sim::spec::*;
use std::path::Path;
use trajectory::tracking::{BicycleParams, StanleyConfig};

const MINIMAL: &str = r#"Scenario(
    name: "test",
    stop: Stop(laps: Some(1.0), max_duration_s: 100.0),
    road: RoadSpec(
        reference: Segments(RoadGeometry(
            start: Pose2(x_m: 0.0, y_m: 0.0, heading_rad: 0.0),
            segments: [Straight(length_m: 500.0)],
            closed: false,
        )),
        lanes: 3,
        speed_limit_mps: 22.0,
    ),
    ego: EgoSpec(MOTION),
)"#;

fn parse(motion: &str) -> Result<EgoMotion, Vec<String>> {
    let text = MINIMAL.replace("MOTION", motion);
    pipeline::scenario::parse(&text, "s.ron", Path::new("."))
        .map(|loaded| loaded.scenario.ego.motion)
        .map_err(|errors| errors.iter().map(ToString::to_string).collect())
}

#[test]
fn the_motion_option_parses_with_defaults_and_is_checked() {
    assert_eq!(parse(""), Ok(EgoMotion::FollowPoints));
    assert_eq!(parse("motion: FollowPoints"), Ok(EgoMotion::FollowPoints));
    let bicycle = parse("motion: Bicycle()").unwrap();
    let (params, config) = bicycle.bicycle().unwrap();
    assert_eq!(params, BicycleParams::default());
    assert_eq!(config, StanleyConfig::default());
    assert_eq!(bicycle.replan_error_m(), Some(0.5));
    let tuned = parse(
        "motion: Bicycle(wheelbase_m: 3.0, max_steer_rate_radps: 0.3, controller: Stanley(cross_track_gain_1ps: 2.0))",
    )
    .unwrap();
    let (params, config) = tuned.bicycle().unwrap();
    assert!(params.wheelbase_m == 3.0 && params.max_steer_rate_radps == 0.3 && config.cross_track_gain_1ps == 2.0);
    let errors = parse("motion: Bicycle(wheelbase_m: -1.0)").unwrap_err();
    assert!(errors[0].starts_with("s.ron:13:") && errors[0].contains("positive"), "{errors:?}");
    let errors = parse("motion: Bicycle(max_steer_rad: 1.6)").unwrap_err();
    assert!(errors.len() == 1 && errors[0].contains("max_steer_rad must be below 1.5"), "{errors:?}");
    let errors = parse("motion: Bicycle(colour: 3)").unwrap_err();
    assert!(errors[0].contains("colour"), "{errors:?}");
    let errors = parse("driver: LaneFollow(speed_mps: 10.0), motion: Bicycle()").unwrap_err();
    assert!(errors.len() == 1 && errors[0].contains("needs ego driver Planner"), "{errors:?}");
}

/// `highway-bicycle.ron` for a tenth of a lap with edits applied.
fn short_bicycle_run(edits: &[(&str, &str)]) -> output::report::Report {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut text = std::fs::read_to_string(dir.join("highway-bicycle.ron")).expect("valid test input");
    for (from, to) in [("laps: Some(1.0)", "laps: Some(0.1)")].iter().chain(edits) {
        assert!(text.contains(from), "{from}");
        text = text.replace(from, to);
    }
    let loaded = pipeline::scenario::parse(&text, "bicycle.ron", &dir).expect("valid test input");
    let outcome = pipeline::runtime::stages::run_with_stack(&loaded, &pipeline::runtime::RunOptions::default())
        .expect("valid test input");
    assert_eq!(outcome.ending, pipeline::runtime::Ending::Completed);
    outcome.report
}

#[test]
fn a_bicycle_that_cannot_keep_up_is_replanned_from_its_state() {
    // At 1 m/s^2 the bicycle cannot follow the plan's start from standstill (the planner
    // ramps at 2.5 m/s^2). Stitching onto plans it no longer sits on, it fell 133 m behind
    // and then drove 7.5 s above the limit to catch up (seed 1); replanning from the
    // measured state past 0.5 m keeps it within 0.61 m of its plans and under the limit.
    let weak = ("max_accel_mps2: 3.0", "max_accel_mps2: 1.0");
    let replanned = short_bicycle_run(&[weak]);
    let tracking = replanned.tracking.unwrap();
    assert!(tracking.replans_off_plan > 0, "{tracking:?}");
    assert!(tracking.along_track_max_m < 0.7, "{tracking:?}");
    assert_eq!(replanned.speed_limit_exceeded_s, 0.0);
    assert_eq!(replanned.collisions, 0);
    let stitched = short_bicycle_run(&[weak, ("replan_error_m: 0.5", "replan_error_m: 10000.0")]);
    let tracking = stitched.tracking.unwrap();
    assert_eq!(tracking.replans_off_plan, 0);
    assert!(tracking.along_track_max_m > 3.0, "{tracking:?}");
    assert!(stitched.speed_limit_exceeded_s > 0.0);
}

#[test]
fn only_a_bicycle_run_reports_tracking() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let highway =
        pipeline::runtime::highway::world_of(&pipeline::scenario::load(&dir.join("highway.ron")).unwrap()).unwrap();
    assert!(highway.tracking_report().is_none());
    let report = short_bicycle_run(&[]);
    let tracking = report.tracking.unwrap();
    assert!(tracking.cross_track_max_m < 0.05 && tracking.ticks_without_plan == 0, "{tracking:?}");
    let json = serde_json::to_value(&report).unwrap();
    assert!(json["tracking"]["cross_track_p50_m"].is_number());
}

#[test]
fn the_driver_brakes_without_a_plan_and_counts_requests_off_the_plan() {
    let motion = parse("motion: Bicycle()").unwrap();
    let mut driver = BicycleDriver::new(&motion, Pose2::new(0.0, 0.0, 0.0), 10.0).unwrap();
    driver.drive(None, Stamp::ZERO, 0.02);
    assert!(driver.centre_speed_mps() < 10.0);
    assert!((driver.centre_pose().x_m - 0.2).abs() < 0.01);
    let point = |x_m: f64| common::messages::TrajectoryPoint {
        stamp: Stamp::from_secs_f64(0.02),
        x_m,
        y_m: 0.0,
        heading_rad: 0.0,
        speed_mps: 10.0,
        accel_mps2: 0.0,
        curvature_1pm: 0.0,
    };
    let near = Trajectory { points: vec![point(0.3)], ..Trajectory::default() };
    driver.note_plan_request(Some(&near), Stamp::from_secs_f64(0.02));
    assert_eq!(driver.report().replans_off_plan, 0);
    let far = Trajectory { points: vec![point(1.0)], ..Trajectory::default() };
    driver.note_plan_request(Some(&far), Stamp::from_secs_f64(0.02));
    assert_eq!(driver.report().replans_off_plan, 1);
}
