//! The wiring: the one place that creates the stage threads and their channels and runs the
//! closed loop on the simulated clock (see ARCHITECTURE.md, "Data flow").
//!
//! Each tick of 0.02 s: outputs whose modelled latency has passed are collected (blocking, so the
//! run is deterministic whatever the real scheduling), stages whose tick it is get their inputs
//! (a busy stage skips the tick), then the world advances with the latest trajectory. Behavior and
//! trajectory read the latest predictions, however old; every consumer records the age of what it
//! used.
//!
//! With `clock: Wall` the same loop runs in real time: the world sleeps to each tick's wall time
//! and takes whatever output is ready (latest value, never blocking), so latencies are real and
//! the run is not reproducible.

use crate::metrics::{MotionMetrics, StageStats};
use crate::recording::{Frame, Recorder};
use crate::report::Report;
use crate::scenario::LoadedScenario;
use crate::stage_thread::{Stage, StageFault, StageThread};
use crate::world::{LocalizationInput, TICK_S, World, WorldError};
use common::geometry::Pose2;
use common::messages::{BehaviorDecision, EgoState, Health, PoseEstimate, Predictions, Trajectory};
use common::time::{Duration, Stamp};
use common::units::angle_diff;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Behavior's input: the ego and the latest predictions (possibly stale).
#[derive(Debug, Clone)]
pub struct BehaviorStageInput {
    /// The ego's state now.
    pub ego: EgoState,
    /// The latest predictions.
    pub predictions: Arc<Predictions>,
}

/// Trajectory's input: the ego, the latest decision and the latest predictions.
#[derive(Debug, Clone)]
pub struct TrajectoryStageInput {
    /// The ego's state now.
    pub ego: EgoState,
    /// The latest behavior decision.
    pub decision: BehaviorDecision,
    /// The latest predictions.
    pub predictions: Arc<Predictions>,
}

/// The four stages, as the runtime sees them.
pub struct Stages<L, P, B, T> {
    /// Localization.
    pub localization: L,
    /// Prediction.
    pub prediction: P,
    /// Behavior.
    pub behavior: B,
    /// Trajectory.
    pub trajectory: T,
}

/// Options that are not part of the scenario.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Wall time after which a stage that has not answered is declared stalled.
    pub stall_timeout: std::time::Duration,
    /// Set (e.g. by Ctrl-C) to stop the run cleanly after the current tick.
    pub stop: Arc<AtomicBool>,
    /// Write an MCAP recording here (scene at 10 Hz, every decision and stage step).
    pub record: Option<std::path::PathBuf>,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self { stall_timeout: std::time::Duration::from_secs(5), stop: Arc::new(AtomicBool::new(false)), record: None }
    }
}

/// Ticks between recorded scene frames (10 Hz).
const RECORD_EVERY_TICKS: u64 = 5;

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Ending {
    /// The stop condition of the scenario was met.
    Completed,
    /// Stopped from outside (Ctrl-C).
    Interrupted,
    /// A stage panicked.
    StageFailed(String),
}

/// The outcome of a run: its report and how it ended.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// The report, complete up to the end of the run.
    pub report: Report,
    /// How the run ended.
    pub ending: Ending,
}

struct Latest {
    pose: Option<PoseEstimate>,
    /// The true pose at the input of `pose`, for carrying the estimate forward by odometry.
    pose_truth: Option<Pose2>,
    predictions: Arc<Predictions>,
    decision: Option<BehaviorDecision>,
    plan: Option<Arc<Trajectory>>,
}

fn rate_period(rate_hz: f64) -> Duration {
    // Round to whole ticks so stage ticks land on world ticks.
    let ticks = (1.0 / (rate_hz * TICK_S)).round().max(1.0);
    Duration::from_secs_f64(ticks * TICK_S)
}

fn latency(ms: f64) -> Duration {
    Duration::from_secs_f64(ms / 1000.0)
}

/// Runs a scenario with the given stages on the simulated clock.
pub fn run<L, P, B, T>(
    loaded: &LoadedScenario,
    stages: Stages<L, P, B, T>,
    options: &RunOptions,
) -> Result<RunOutcome, WorldError>
where
    L: Stage<Input = LocalizationInput, Output = PoseEstimate>,
    P: Stage<Input = common::messages::ObjectList, Output = Arc<Predictions>>,
    B: Stage<Input = BehaviorStageInput, Output = BehaviorDecision>,
    T: Stage<Input = TrajectoryStageInput, Output = Arc<Trajectory>>,
{
    let scenario = &loaded.scenario;
    let mut world = World::new(loaded)?;
    let rates = scenario.rates;
    let latencies = scenario.latency;
    let spawn_error = |e: std::io::Error| WorldError::Road(format!("cannot start a stage thread: {e}"));
    let mut localization = StageThread::spawn(
        "localization",
        stages.localization,
        rate_period(rates.localization_hz.get()),
        latency(latencies.localization_ms.get()),
    )
    .map_err(spawn_error)?;
    let mut prediction = StageThread::spawn(
        "prediction",
        stages.prediction,
        rate_period(rates.prediction_hz.get()),
        latency(latencies.prediction_ms.get()),
    )
    .map_err(spawn_error)?;
    let mut behavior = StageThread::spawn(
        "behavior",
        stages.behavior,
        rate_period(rates.behavior_hz.get()),
        latency(latencies.behavior_ms.get()),
    )
    .map_err(spawn_error)?;
    let mut trajectory = StageThread::spawn(
        "trajectory",
        stages.trajectory,
        rate_period(rates.trajectory_hz.get()),
        latency(latencies.trajectory_ms.get()),
    )
    .map_err(spawn_error)?;

    let mut stats = [
        StageStats::new(rates.localization_hz.get()),
        StageStats::new(rates.prediction_hz.get()),
        StageStats::new(rates.behavior_hz.get()),
        StageStats::new(rates.trajectory_hz.get()),
    ];
    let mut motion = MotionMetrics::default();
    let mut report = Report::new(scenario);
    let mut latest = Latest {
        pose: None,
        pose_truth: None,
        predictions: Arc::new(Predictions { health: Health::degraded("no prediction yet"), ..Predictions::default() }),
        decision: None,
        plan: None,
    };
    // Ground truth at each localization input, to score the estimate when it arrives.
    let mut truth_at_localization: Option<Pose2> = None;
    let mut in_collision = false;
    // Age of the input each stage is working on, for the recording's timing topic.
    let mut last_input_age_ms = [0.0f64; 4];
    let stop_distance_m = scenario.stop.laps.map(|laps| laps.get() * world.road.length_m());
    let max_ticks = (scenario.stop.max_duration_s.get() / TICK_S).round() as u64;
    let mut recorder = match &options.record {
        Some(path) => match Recorder::create(path) {
            Ok(mut recorder) => match recorder.record_map(Stamp::ZERO, &world.road, &world.landmarks) {
                Ok(()) => Some(recorder),
                Err(error) => {
                    tracing::error!("recording stopped: {error}");
                    None
                }
            },
            Err(error) => return Err(WorldError::Road(format!("cannot create {}: {error}", path.display()))),
        },
        None => None,
    };
    let planning = scenario.ego.driver == crate::scenario::EgoDriver::Planner;
    let wall_start = wall_clock();
    let wall_clock_mode = scenario.clock == crate::scenario::ClockMode::Wall;
    let mut ending = Ending::Completed;

    'ticks: for tick in 0..max_ticks {
        if options.stop.load(Ordering::Relaxed) {
            ending = Ending::Interrupted;
            break;
        }
        let now = world.now;
        // 1. Outputs whose latency has passed become visible.
        macro_rules! record_timing {
            ($stage:expr, $index:expr, $step_us:expr) => {
                if let Some(active) = recorder.as_mut()
                    && let Err(error) = active.record_timing(now, $stage.name(), $step_us, last_input_age_ms[$index])
                {
                    tracing::error!("recording stopped: {error}");
                    recorder = None;
                }
            };
        }
        macro_rules! collect_due {
            ($stage:expr, $index:expr, $on_output:expr) => {
                if let Some(collected) = $stage.try_recover() {
                    stats[$index].step_us.record(collected.step_us);
                    record_timing!($stage, $index, collected.step_us);
                    $on_output(collected.output);
                }
                if wall_clock_mode && $stage.due.is_some() {
                    match $stage.try_collect() {
                        Ok(Some(collected)) => {
                            stats[$index].step_us.record(collected.step_us);
                            record_timing!($stage, $index, collected.step_us);
                            $on_output(collected.output);
                        }
                        Ok(None) => {}
                        Err(fault) => {
                            ending = Ending::StageFailed(fault.to_string());
                            break 'ticks;
                        }
                    }
                } else if $stage.due.is_some_and(|due| due <= now) {
                    match $stage.collect(options.stall_timeout) {
                        Ok(collected) => {
                            stats[$index].step_us.record(collected.step_us);
                            record_timing!($stage, $index, collected.step_us);
                            $on_output(collected.output);
                        }
                        Err(StageFault::Stalled(name)) => {
                            stats[$index].stalls += 1;
                            tracing::warn!(stage = name, "stage stalled; continuing on its last output");
                        }
                        Err(fault @ StageFault::Panicked(_)) => {
                            ending = Ending::StageFailed(fault.to_string());
                            break 'ticks;
                        }
                    }
                }
            };
        }
        collect_due!(localization, 0, |pose: PoseEstimate| {
            if let Some(truth) = truth_at_localization {
                let error_m = (pose.pose.x_m - truth.x_m).hypot(pose.pose.y_m - truth.y_m);
                report.record_localization(
                    pose.stamp.as_secs_f64(),
                    error_m,
                    angle_diff(pose.pose.heading_rad, truth.heading_rad).abs(),
                );
            }
            latest.pose = Some(pose);
            latest.pose_truth = truth_at_localization;
        });
        collect_due!(prediction, 1, |predictions: Arc<Predictions>| latest.predictions = predictions);
        collect_due!(behavior, 2, |decision: BehaviorDecision| {
            report.record_decision(&decision);
            if let Some(active) = recorder.as_mut()
                && let Err(error) = active.record_decision(now, &decision)
            {
                tracing::error!("recording stopped: {error}");
                recorder = None;
            }
            latest.decision = Some(decision);
        });
        collect_due!(trajectory, 3, |plan: Arc<Trajectory>| latest.plan = Some(plan));

        // 2. Stages whose tick it is start on the latest data.
        macro_rules! submit {
            ($stage:expr, $index:expr, $input:expr, $age:expr) => {
                if $stage.is_tick(now) {
                    if $stage.is_busy() {
                        stats[$index].skipped_ticks += 1;
                    } else {
                        let age: Duration = $age;
                        last_input_age_ms[$index] = age.as_secs_f64() * 1000.0;
                        stats[$index].input_age_ms.record(last_input_age_ms[$index]);
                        if let Err(fault) = $stage.submit(now, $input) {
                            ending = Ending::StageFailed(fault.to_string());
                            break 'ticks;
                        }
                    }
                }
            };
        }
        if localization.is_tick(now) && !localization.is_busy() {
            truth_at_localization = Some(world.ego.pose);
        }
        submit!(localization, 0, world.localization_input(), Duration::ZERO);
        if planning {
            submit!(prediction, 1, world.object_list(), Duration::ZERO);
        }
        // Behavior decides on where localization says the ego is (nothing before the first
        // estimate): the estimate carried forward to now by the motion since its input. The
        // trajectory planner starts from the state the ego tracks: the point-following world is
        // a perfect controller, and a plan started from an estimate would teleport the ego by
        // the estimate's error (see ARCHITECTURE.md, "Frames").
        let estimated_ego = match (&latest.pose, latest.pose_truth) {
            (Some(estimate), Some(then)) if planning => {
                world.ego_state_at(dead_reckon(estimate.pose, then, world.ego.pose))
            }
            _ => None,
        };
        let predictions_age = now.since(latest.predictions.stamp);
        if let Some(ego) = estimated_ego {
            submit!(
                behavior,
                2,
                BehaviorStageInput { ego, predictions: Arc::clone(&latest.predictions) },
                predictions_age
            );
        }
        if planning && let Some(decision) = latest.decision.clone() {
            let decision_age = now.since(decision.stamp);
            submit!(
                trajectory,
                3,
                TrajectoryStageInput { ego: world.ego_state(), decision, predictions: Arc::clone(&latest.predictions) },
                decision_age.max(predictions_age)
            );
        }

        // 3. The world moves.
        let kidnaps_before = world.kidnap_times_s.len();
        world.step(latest.plan.as_deref());
        if world.kidnap_times_s.len() > kidnaps_before {
            motion.restart();
        }
        motion.record(world.ego.pose.position(), TICK_S, world.speed_limit_mps, world.ego.d_m, world.road.lanes());
        let colliding_with = world.collisions();
        let colliding = !colliding_with.is_empty();
        if colliding && !in_collision {
            report.collisions += 1;
            if report.collision_events.len() < 10 {
                report.collision_events.push((world.now.as_secs_f64(), colliding_with[0]));
            }
        }
        in_collision = colliding;
        for &at_s in &world.kidnap_times_s[report.kidnaps.len()..] {
            report.record_kidnap(at_s);
        }
        if tick % RECORD_EVERY_TICKS == 0
            && let Some(active) = recorder.as_mut()
        {
            let vehicles: Vec<(u32, common::OrientedBox)> = world
                .traffic
                .vehicles
                .iter()
                .filter(|v| world.road.s_delta(world.ego.s_m, v.s_m).abs() < 150.0)
                .map(|v| (v.id, world.vehicle_box(v)))
                .collect();
            let frame = Frame {
                stamp: world.now,
                ego: world.ego_box(),
                vehicles: &vehicles,
                plan: latest.plan.as_deref(),
                predictions: Some(&latest.predictions),
                estimate: latest.pose.as_ref(),
            };
            if let Err(error) = active.record_frame(&frame) {
                tracing::error!("recording stopped: {error}");
                recorder = None;
            }
        }
        if stop_distance_m.is_some_and(|stop| world.distance_m >= stop) {
            break;
        }
        if wall_clock_mode {
            // Real time: sleep until this tick's end on the wall clock.
            let target = std::time::Duration::from_secs_f64(world.now.as_secs_f64());
            let elapsed = wall_start.elapsed();
            if target > elapsed {
                std::thread::sleep(target - elapsed);
            }
        }
    }
    report.finish(&world, &motion, &stats, wall_seconds_since(wall_start));
    if let Some(active) = recorder {
        match active.finish() {
            Ok(counts) => report.recorded_messages = counts.values().sum(),
            Err(error) => tracing::error!("the recording could not be finished: {error}"),
        }
    }
    Ok(RunOutcome { report, ending })
}

/// `now` as seen from `estimate`: the motion from `then` to `now` (what odometry measures over
/// the estimate's age) applied to the estimate, i.e. the map -> odometry -> vehicle chain.
fn dead_reckon(estimate: Pose2, then: Pose2, now: Pose2) -> Pose2 {
    let moved = then.to_transform().inverse().transform_pose(&now);
    estimate.to_transform().transform_pose(&moved)
}

#[expect(clippy::disallowed_methods, reason = "the runtime measures the real-time factor")]
fn wall_clock() -> std::time::Instant {
    std::time::Instant::now()
}

fn wall_seconds_since(start: std::time::Instant) -> f64 {
    start.elapsed().as_secs_f64()
}

/// The stamp of a world tick, for tests and adapters.
#[must_use]
pub fn tick_stamp(tick: u64) -> Stamp {
    Stamp::from_secs_f64(tick as f64 * TICK_S)
}

#[cfg(test)]
#[path = "runtime_tests.rs"]
mod tests;
