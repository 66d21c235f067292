//! Tests of the runtime with test-double stages: latency and staleness, determinism, and faults.

use common::geometry::Pose2;
use common::messages::{
    BehaviorDecision, BehaviorState, Health, PoseEstimate, Trajectory, TrajectoryPoint, TurnSignal,
};
use common::messages::{ObjectList, Predictions};
use common::time::Duration;
use output::report::Report;
use pipeline::ports::{BehaviorStageInput, TrajectoryStageInput};
use pipeline::runtime::stage_thread::Stage;
use pipeline::runtime::*;
use pipeline::scenario::LoadedScenario;
use sim::sensors::LocalizationInput;
use sim::{TICK_S, WorldError};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::Ordering;

const SCENARIO: &str = r#"Scenario(
    name: "runtime-test",
    seed: 7,
    stop: Stop(max_duration_s: 20.0),
    road: RoadSpec(
        reference: Segments(RoadGeometry(
            start: Pose2(x_m: 0.0, y_m: 0.0, heading_rad: 0.0),
            segments: [Straight(length_m: 300.0), Arc(radius_m: 100.0, turn_deg: 180.0),
                       Straight(length_m: 300.0), Arc(radius_m: 100.0, turn_deg: 180.0)],
            closed: true,
        )),
        lanes: 3,
        speed_limit_mps: 20.0,
    ),
    ego: EgoSpec(start_lane: 1, start_speed_mps: 10.0),
    traffic: TrafficSpec(vehicles: 6),
    rates: RateSpec(prediction_hz: 1.0),
    latency: LatencySpec(prediction_ms: 700.0),
)"#;

/// Localization double: reports the GPS fix (or the previous estimate during an outage).
struct GpsEcho(Pose2);
impl Stage for GpsEcho {
    type Input = LocalizationInput;
    type Output = PoseEstimate;
    fn step(&mut self, input: LocalizationInput) -> PoseEstimate {
        if let Some(fix) = input.gps {
            self.0 = fix;
        }
        PoseEstimate { stamp: input.stamp, pose: self.0, covariance: [[0.0; 3]; 3], health: Health::Nominal }
    }
}

/// Prediction double: no hypotheses, just the stamp (so ages can be checked).
struct EmptyPredictor {
    panic_after: Option<u32>,
    steps: u32,
}
impl Stage for EmptyPredictor {
    type Input = ObjectList;
    type Output = Arc<Predictions>;
    fn step(&mut self, input: ObjectList) -> Arc<Predictions> {
        self.steps += 1;
        assert!(self.panic_after.is_none_or(|limit| self.steps <= limit), "deliberate test panic");
        Arc::new(Predictions { stamp: input.stamp, objects: Vec::new(), health: Health::Nominal })
    }
}

/// Behavior double: keep lane at 15 m/s.
struct KeepLane;
impl Stage for KeepLane {
    type Input = BehaviorStageInput;
    type Output = BehaviorDecision;
    fn step(&mut self, input: BehaviorStageInput) -> BehaviorDecision {
        BehaviorDecision {
            stamp: input.ego.stamp,
            state: BehaviorState::KeepLane,
            target_lane: 1,
            target_speed_mps: 15.0,
            follow: None,
            horizon_s: 2.0,
            turn_signal: TurnSignal::Off,
            health: Health::Nominal,
        }
    }
}

/// Trajectory double: 2 s along the lane centre at the ego's speed (no limits checked).
struct LaneFollower(Arc<common::frenet::FrenetRoad>);
impl Stage for LaneFollower {
    type Input = TrajectoryStageInput;
    type Output = Arc<Trajectory>;
    fn step(&mut self, input: TrajectoryStageInput) -> Arc<Trajectory> {
        let road = &self.0;
        let speed = input.ego.speed_mps;
        let d = road.lanes().center_d(input.decision.target_lane);
        let points = (1..=100)
            .map(|k| {
                let t = f64::from(k) * TICK_S;
                let s = input.ego.s_m + speed * t;
                let p = road.to_cartesian(s, d);
                TrajectoryPoint {
                    stamp: input.ego.stamp + Duration::from_secs_f64(t),
                    x_m: p.x,
                    y_m: p.y,
                    heading_rad: road.heading_at(s),
                    speed_mps: speed,
                    accel_mps2: 0.0,
                    curvature_1pm: road.curvature_at(s),
                }
            })
            .collect();
        Arc::new(Trajectory { stamp: input.ego.stamp, points, health: Health::Nominal })
    }
}

fn loaded() -> LoadedScenario {
    pipeline::scenario::parse(SCENARIO, "runtime-test.ron", Path::new(".")).expect("valid test input")
}

fn stages(loaded: &LoadedScenario, panic_after: Option<u32>) -> Stages<TrajectoryStageInput, Arc<Trajectory>> {
    let world = pipeline::runtime::highway::world_of(loaded).expect("valid test input");
    Stages::none()
        .localization(GpsEcho(world.ego.pose))
        .prediction(EmptyPredictor { panic_after, steps: 0 })
        .behavior(KeepLane)
        .trajectory(LaneFollower(Arc::new(world.road.clone())))
}

/// Runs the highway kind of `loaded` with `stages`.
fn run(
    loaded: &LoadedScenario,
    stages: Stages<TrajectoryStageInput, Arc<Trajectory>>,
    options: &RunOptions,
) -> Result<RunOutcome, WorldError> {
    pipeline::runtime::run(loaded, pipeline::runtime::highway::Highway::new(loaded)?, stages, options)
}

fn deterministic_json(report: &Report) -> String {
    // Peak memory is the whole test process's, which parallel tests raise: one of the fields
    // `without_wall_clock` clears.
    serde_json::to_string(&report.without_wall_clock()).expect("valid test input")
}

#[test]
fn a_run_completes_with_stale_predictions_and_records_their_age() {
    let loaded = loaded();
    let outcome = run(&loaded, stages(&loaded, None), &RunOptions::default()).unwrap();
    assert_eq!(outcome.ending, Ending::Completed);
    let report = &outcome.report;
    assert!((report.sim_time_s - 20.0).abs() < 1e-9, "{}", report.sim_time_s);
    assert!(report.distance_m > 150.0, "{}", report.distance_m);
    let behavior = report.stages.behavior.as_ref().unwrap();
    // Predictions come at 1 Hz with 0.7 s latency: behavior sees them up to 1.7 s old.
    assert!(behavior.input_age_max_ms > 1000.0 && behavior.input_age_max_ms < 1800.0, "{behavior:?}");
    let prediction = report.stages.prediction.as_ref().unwrap();
    assert_eq!(prediction.steps, 20);
    assert!(report.localization_max_error_m < 2.0, "{}", report.localization_max_error_m);
    // Behavior waits for localization: the first estimate is visible at 20 ms, behavior's next
    // tick (2 Hz) is at 500 ms and its decision visible at 520 ms, trajectory's next tick is at
    // 600 ms and its plan visible at 620 ms: the ego coasts for the 31 ticks before that.
    assert_eq!(report.starved_ticks, 31, "the ego coasts until the first plan is visible");
}

#[test]
fn the_same_seed_gives_the_same_report() {
    let loaded = loaded();
    let first = run(&loaded, stages(&loaded, None), &RunOptions::default()).unwrap();
    let second = run(&loaded, stages(&loaded, None), &RunOptions::default()).unwrap();
    assert_eq!(deterministic_json(&first.report), deterministic_json(&second.report));
}

#[test]
fn a_panicking_stage_ends_the_run_with_its_name_and_a_report() {
    let loaded = loaded();
    let outcome = run(&loaded, stages(&loaded, Some(3)), &RunOptions::default()).unwrap();
    assert_eq!(outcome.ending, Ending::StageFailed("stage 'prediction' panicked".into()));
    assert!(outcome.report.sim_time_s > 2.0 && outcome.report.sim_time_s < 5.0, "{}", outcome.report.sim_time_s);
}

#[test]
fn a_stop_request_ends_the_run_cleanly() {
    let loaded = loaded();
    let options = RunOptions::default();
    options.stop.store(true, Ordering::Relaxed);
    let outcome = run(&loaded, stages(&loaded, None), &options).unwrap();
    assert_eq!(outcome.ending, Ending::Interrupted);
    assert_eq!(outcome.report.sim_time_s, 0.0);
}

#[test]
fn the_wall_clock_runs_in_real_time_without_blocking_on_stages() {
    let text =
        SCENARIO.replace("stop: Stop(max_duration_s: 20.0),", "stop: Stop(max_duration_s: 1.0),\n    clock: Wall,");
    let loaded = pipeline::scenario::parse(&text, "wall.ron", Path::new(".")).unwrap();
    let outcome = run(&loaded, stages(&loaded, None), &RunOptions::default()).unwrap();
    assert_eq!(outcome.ending, Ending::Completed);
    assert!(outcome.report.wall_time_s >= 0.99, "{}", outcome.report.wall_time_s);
    assert!(outcome.report.realtime_factor <= 1.01);
    // Trajectory ticks at 0.6, 0.7, 0.8 and 0.9 s, once behavior has decided on the first
    // estimate (see the test above).
    assert!(outcome.report.stages.trajectory.as_ref().unwrap().steps >= 3);
}

#[test]
fn a_recorded_run_has_every_channel_with_a_schema_and_simulated_log_times() {
    let loaded = loaded();
    let path = std::env::temp_dir().join(format!("runtime-record-{}.mcap", std::process::id()));
    let options = RunOptions { record: Some(path.clone()), ..RunOptions::default() };
    let outcome = run(&loaded, stages(&loaded, None), &options).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    assert_eq!(summary.channels.len(), output::recording::TOPICS.len());
    assert!(summary.channels.values().all(|c| c.schema.is_some()));
    let stats = summary.stats.expect("statistics");
    assert_eq!(stats.message_count, outcome.report.recorded_messages);
    // Log time is simulated time: the map at 0, the last message within the 20 s run's last tick.
    assert_eq!(stats.message_start_time, 0);
    assert!(stats.message_end_time <= 20_000_000_000, "{}", stats.message_end_time);
    assert!(stats.message_end_time >= 19_900_000_000, "{}", stats.message_end_time);
    let scene_channel = summary.channels.values().find(|c| c.topic == "/scene").unwrap().id;
    // 20 s at 10 Hz.
    assert_eq!(stats.channel_message_counts.get(&scene_channel), Some(&200));
    // One status message per stage step, on each stage's topic.
    let count = |topic: &str| {
        let channel = summary.channels.values().find(|c| c.topic == topic).unwrap().id;
        stats.channel_message_counts.get(&channel).copied().unwrap_or(0)
    };
    let stages = &outcome.report.stages;
    for (topic, stage) in [
        ("/localization/status", &stages.localization),
        ("/prediction/status", &stages.prediction),
        ("/behavior/decision", &stages.behavior),
        ("/trajectory/status", &stages.trajectory),
    ] {
        assert_eq!(count(topic), stage.as_ref().unwrap().steps, "{topic}");
    }
    // The particle cloud goes with every second scene once there is an estimate (from 0.1 s on).
    assert!((198..=200).contains(&count("/localization/estimate")), "{}", count("/localization/estimate"));
    assert_eq!(count("/localization/particles"), count("/localization/estimate").div_ceil(2));
    assert_eq!(count("/map"), 1);
    // Every message's log time is within the run.
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        assert!(message.log_time <= 20_000_000_000, "{} at {}", message.channel.topic, message.log_time);
    }
    std::fs::remove_file(&path).ok();
}
