//! Tests of the parking run: the planner stage's retiming and replanning, a walled-off slot, the
//! expansion limit, the recording and a panicking planner.

mod support;

use common::geometry::Pose2;
use common::geometry::Vec2;
use common::messages::Trajectory;
use common::time::Stamp;
use pipeline::ports::{ParkingPlan, ParkingPlanInput};
use pipeline::runtime::Ending;
use pipeline::runtime::parking::*;
use pipeline::runtime::stage_thread::Stage;
use pipeline::runtime::stages::parking::build_parking_stack;
use pipeline::runtime::{RunOptions, Stages, run};
use pipeline::scenario::LoadedScenario;
use pipeline::scenario::parking::{build_lot, world_of};
use sim::TICK_S;
use std::path::Path;
use std::sync::Arc;

fn shipped_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/parking.ron"))
        .expect("valid test input")
}

fn load(text: &str, base_dir: &Path) -> LoadedScenario {
    pipeline::scenario::parse(text, "parking-test.ron", base_dir).expect("valid test input")
}

/// The shipped scenario with its generated lot replaced by `lot` (RON).
fn with_lot(lot: &str) -> String {
    let text = shipped_text();
    let start = text.find("lot: Generated(").expect("valid test input");
    let end = start + text[start..].find("\n        ),\n").expect("valid test input") + "\n        ),\n".len();
    format!("{}lot: {lot},\n{}", &text[..start], &text[end..])
}

#[test]
fn retimed_paths_start_and_end_at_rest_and_respect_the_profile() {
    let loaded = load(&shipped_text(), Path::new("."));
    let world = world_of(&loaded).unwrap();
    let (_, mut planner) = build_parking_stack(&loaded, &world).unwrap();
    let plan = planner.step(ParkingPlanInput { stamp: Stamp::ZERO, ego: world.pose, current: None });
    assert!(plan.failure.is_none(), "{plan:?}");
    let points = &plan.trajectory.points;
    assert_eq!(points[0].stamp, Stamp::from_secs_f64(0.02), "the plan takes over after the latency");
    assert!(points[0].pose().position().distance(world.pose.position()) < 1e-9);
    let last = points.last().unwrap();
    assert!(last.pose().position().distance(Vec2::new(14.7, 2.0)) < 1e-6 && last.speed_mps == 0.0);
    assert!(points.windows(2).all(|w| w[0].stamp <= w[1].stamp));
    assert!(points.iter().all(|p| p.speed_mps.abs() <= 1.5 + 1e-9 && p.accel_mps2.abs() <= 0.5 + 1e-9));
    assert!(points.iter().any(|p| p.speed_mps < -0.3), "it backs into the slot");
    // A step in curvature between arcs steps the lateral acceleration within one tick: the
    // speed there keeps that jerk within the bound (13.7 m/s^3 in the report before).
    for w in points.windows(2) {
        let speed_mps = w[0].speed_mps.abs().max(w[1].speed_mps.abs());
        let step_jerk_mps3 = speed_mps * speed_mps * (w[1].curvature_1pm - w[0].curvature_1pm).abs() / TICK_S;
        assert!(
            step_jerk_mps3 <= trajectory::hybrid_astar::PARKING_STEP_JERK_MPS3 + 1e-6,
            "{step_jerk_mps3} m/s^3 at {:?}",
            w[1].stamp
        );
    }
    // Consecutive points are at most one tick of cruise apart along the path.
    for w in points.windows(2) {
        let dt_s = w[1].stamp.since(w[0].stamp).as_secs_f64();
        let step_m = w[0].pose().position().distance(w[1].pose().position());
        assert!(step_m <= 1.5 * dt_s + 1e-6, "{step_m} m in {dt_s} s");
    }
    // On the plan the stage keeps it instead of planning again.
    let again = planner.step(ParkingPlanInput {
        stamp: Stamp::from_secs_f64(1.0),
        ego: Trajectory::sample_at(&plan.trajectory, Stamp::from_secs_f64(1.0)).unwrap().0,
        current: Some(Arc::clone(&plan)),
    });
    assert!(Arc::ptr_eq(&plan, &again));
    // Behind the plan's clock but on its path (a bicycle waiting for its wheels) it keeps it too.
    let behind = planner.step(ParkingPlanInput {
        stamp: Stamp::from_secs_f64(3.0),
        ego: world.pose,
        current: Some(Arc::clone(&plan)),
    });
    assert!(Arc::ptr_eq(&plan, &behind));
    // Off the path it replans from where the ego is.
    let moved = Pose2::new(world.pose.x_m, world.pose.y_m + 1.0, 0.0);
    let replanned = planner.step(ParkingPlanInput { stamp: Stamp::ZERO, ego: moved, current: Some(plan) });
    assert_eq!(replanned.id, 2);
    assert!(replanned.trajectory.points[0].pose().position().distance(moved.position()) < 1e-9);
}

// Bad input: a slot no path reaches must end the run cleanly with `reached: false`.
#[test]
fn a_walled_off_slot_ends_the_run_without_parking() {
    let dir = std::env::temp_dir().join(format!("parking-walled-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let generated = load(&shipped_text(), Path::new("."));
    let spec = generated.scenario.parking.clone().unwrap();
    let mut grid = build_lot(&spec.lot, &generated).unwrap();
    // A wall across the free slot's mouth, between its neighbours: the slot is still reachable
    // holonomically (behind the parked cars), so Hybrid A* searches until its expansion limit.
    for column in 0..grid.columns() {
        for row in 0..grid.rows() {
            let centre = grid.cell_center(column, row);
            if (centre.x - 14.7).abs() <= 1.7 && (5.8..=6.1).contains(&centre.y) {
                grid.set_occupied(column, row, true);
            }
        }
    }
    std::fs::write(dir.join("walled.csv"), trajectory::scenarios::grid_to_csv(&grid)).unwrap();
    let loaded = load(&with_lot(r#"File(path: "walled.csv", cell_size_m: 0.25)"#), &dir);
    // The search runs to its 100 000 expansions (seconds in a debug build on a loaded machine):
    // the stall guard must not take that for a hung stage, or the run goes on without the plan.
    let options = RunOptions { stall_timeout: std::time::Duration::from_secs(600), ..RunOptions::default() };
    let outcome = run_parking_with_stack(&loaded, &options).unwrap();
    let parking = outcome.report.parking.as_ref().unwrap();
    assert_eq!(outcome.ending, Ending::Completed);
    assert!(!parking.reached && parking.time_to_park_s.is_none());
    assert!(parking.message.as_deref().unwrap().contains("found no path"), "{parking:?}");
    assert!(outcome.report.sim_time_s < 1.0, "it ends at the failed plan: {}", outcome.report.sim_time_s);
    assert_eq!(outcome.report.distance_m, 0.0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_expansion_limit_ends_the_run_without_parking() {
    let text = shipped_text().replace("max_expansions: 100000", "max_expansions: 3");
    let outcome = run_parking_with_stack(&load(&text, Path::new(".")), &RunOptions::default()).unwrap();
    let parking = outcome.report.parking.as_ref().unwrap();
    assert!(!parking.reached);
    assert!(parking.message.as_deref().unwrap().contains("after 3 expansions"), "{parking:?}");
}

#[test]
fn a_recorded_run_writes_every_message_it_counts_and_the_report_streams() {
    let (dir, options) = support::recording_options("parking-record");
    let outcome = run_parking_with_stack(&load(&shipped_text(), Path::new(".")), &options).unwrap();
    assert!(outcome.report.parking.as_ref().unwrap().reached);
    let (messages, topics) = output::recording::recorded_topics(&dir.join("run.mcap")).expect("a readable recording");
    assert!(messages > 0);
    assert_eq!(messages, outcome.report.recorded_messages, "the count printed is the count written");
    for topic in [
        "/map",
        "/scene",
        "/ego/pose",
        "/localization/estimate",
        "/localization/particles",
        "/localization/status",
        "/trajectory/status",
    ] {
        assert!(topics.contains(topic), "{topic} in {topics:?}");
    }
    // Stages that do not run in a lot have no topic.
    assert!(!topics.contains("/prediction/status") && !topics.contains("/behavior/decision"), "{topics:?}");
    assert!(dir.join("report").join(output::replay::REPLAY_FILE).is_file());
    assert!(dir.join("report").join(output::replay::SERIES_FILE).is_file());
    std::fs::remove_dir_all(&dir).ok();
}

/// A planner that panics: the run ends with an error naming the stage, and a report.
struct PanickingPlanner;
impl Stage for PanickingPlanner {
    type Input = ParkingPlanInput;
    type Output = Arc<ParkingPlan>;
    fn step(&mut self, _: ParkingPlanInput) -> Arc<ParkingPlan> {
        panic!("deliberate test panic")
    }
}

#[test]
fn a_panicking_planner_is_named_and_the_report_kept() {
    let loaded = load(&shipped_text(), Path::new("."));
    let world = world_of(&loaded).unwrap();
    let (localization, _) = build_parking_stack(&loaded, &world).unwrap();
    let parking = Parking::new(&loaded, world).unwrap();
    let stages = Stages::none().localization(localization).trajectory(PanickingPlanner);
    let outcome = run(&loaded, parking, stages, &RunOptions::default()).unwrap();
    assert_eq!(outcome.ending, Ending::StageFailed("stage 'trajectory' panicked".into()));
    let parking = outcome.report.parking.unwrap();
    assert!(!parking.reached && parking.message.unwrap().contains("panicked"));
}
