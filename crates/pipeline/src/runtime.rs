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
use crate::recording::{StaticMap, StepTiming};
use crate::report::Report;
use crate::run_log::{Batch, OwnedFrame, QUEUE_BATCHES, RunLog, RunLogSink};
use crate::scenario::LoadedScenario;
use crate::stage_thread::{Stage, StageFault, StageThread};
use crate::world::{LocalizationInput, TICK_S, World, WorldError};
use behavior::planner::Explanation;
use common::geometry::{OrientedBox, Pose2};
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

/// Localization's output: the estimate and a small sample of the particles behind it (for the
/// recording and the report; empty for a localization without particles).
#[derive(Debug, Clone)]
pub struct LocalizationOutput {
    /// The estimate.
    pub estimate: PoseEstimate,
    /// At most [`PARTICLE_SAMPLE`] particles, evenly spaced through the filter's set.
    pub particles: Arc<[Pose2]>,
}

/// Particles kept in [`LocalizationOutput::particles`].
pub const PARTICLE_SAMPLE: usize = 100;

impl LocalizationOutput {
    /// The estimate with every `len / PARTICLE_SAMPLE`-th of `len` particles.
    pub fn with_particle_sample(estimate: PoseEstimate, particles: impl Iterator<Item = Pose2>, len: usize) -> Self {
        let stride = len.div_ceil(PARTICLE_SAMPLE).max(1);
        Self { estimate, particles: particles.step_by(stride).take(PARTICLE_SAMPLE).collect() }
    }
}

impl From<PoseEstimate> for LocalizationOutput {
    fn from(estimate: PoseEstimate) -> Self {
        Self { estimate, particles: Arc::from([]) }
    }
}

/// Behavior's output: the decision and, when the stage has one, why (every candidate's costs).
#[derive(Debug, Clone)]
pub struct BehaviorOutput {
    /// The decision.
    pub decision: BehaviorDecision,
    /// The cost breakdown behind it.
    pub explanation: Option<Arc<Explanation>>,
}

impl From<BehaviorDecision> for BehaviorOutput {
    fn from(decision: BehaviorDecision) -> Self {
        Self { decision, explanation: None }
    }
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
    /// Stream the report's replay and time series into this folder (see `replay.rs`).
    pub report_dir: Option<std::path::PathBuf>,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            stall_timeout: std::time::Duration::from_secs(5),
            stop: Arc::new(AtomicBool::new(false)),
            record: None,
            report_dir: None,
        }
    }
}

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
    particles: Arc<[Pose2]>,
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
    L: Stage<Input = LocalizationInput>,
    L::Output: Into<LocalizationOutput>,
    P: Stage<Input = common::messages::ObjectList, Output = Arc<Predictions>>,
    B: Stage<Input = BehaviorStageInput>,
    B::Output: Into<BehaviorOutput>,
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
        particles: Arc::from([]),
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
    let header = crate::replay::ReplayHeader {
        scenario: &scenario.name,
        seed: scenario.seed,
        speed_limit_mps: world.speed_limit_mps,
        max_accel_mps2: scenario.planner.max_accel_mps2.get(),
        max_jerk_mps3: scenario.planner.max_jerk_mps3.get(),
        behavior: true,
    };
    let (mut log, log_thread) = start_run_log(options, &header, StaticMap::Road(&world.road), &world.landmarks)?;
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
                let timing = StepTiming { step_us: $step_us, input_age_ms: last_input_age_ms[$index] };
                log.stage_step($index, timing);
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
        collect_due!(localization, 0, |output: L::Output| {
            let output: LocalizationOutput = output.into();
            let pose = &output.estimate;
            let error = truth_at_localization.map(|truth| {
                let error_m = (pose.pose.x_m - truth.x_m).hypot(pose.pose.y_m - truth.y_m);
                (error_m, angle_diff(pose.pose.heading_rad, truth.heading_rad).abs())
            });
            if let Some((error_m, heading_error_rad)) = error {
                report.record_localization(pose.stamp.as_secs_f64(), error_m, heading_error_rad);
            }
            log.localization(now, &output, error);
            latest.pose = Some(output.estimate);
            latest.pose_truth = truth_at_localization;
            latest.particles = output.particles;
        });
        collect_due!(prediction, 1, |predictions: Arc<Predictions>| {
            log.prediction(now, &predictions);
            latest.predictions = predictions;
        });
        collect_due!(behavior, 2, |output: B::Output| {
            let output: BehaviorOutput = output.into();
            report.record_decision(&output.decision);
            log.decision(now, &output);
            latest.decision = Some(output.decision);
        });
        collect_due!(trajectory, 3, |plan: Arc<Trajectory>| {
            log.plan(now, &plan);
            latest.plan = Some(plan);
        });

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
            if trajectory.is_tick(now) && !trajectory.is_busy() {
                world.note_plan_request(latest.plan.as_deref());
            }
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
        report.record_traffic_allowed_speed(world.traffic_allowed_speed_mps());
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
        if log.is_active() {
            let frame = log.wants_frame(tick).then(|| {
                let vehicles = world
                    .traffic
                    .vehicles
                    .iter()
                    .filter(|v| world.road.s_delta(world.ego.s_m, v.s_m).abs() < 150.0)
                    .map(|v| (v.id, world.vehicle_box(v)))
                    .collect();
                OwnedFrame::new(
                    world.now,
                    world.ego_box(),
                    world.ego.speed_mps,
                    vehicles,
                    latest.plan.clone(),
                    Arc::clone(&latest.predictions),
                    latest.pose.clone(),
                    Arc::clone(&latest.particles),
                )
            });
            log.tick(tick, world.now, world.ego.pose.position(), TICK_S, frame);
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
    finish_run_log(log, log_thread, &mut report);
    Ok(RunOutcome { report, ending })
}

/// The thread writing the recording and the report streams; it returns the recording's message
/// counts per topic.
type RunLogThread = std::thread::JoinHandle<std::collections::BTreeMap<&'static str, u64>>;

/// Starts the recording and the report streams that `options` ask for, with `map` and
/// `landmarks` as the static map, on their own thread (see run_log.rs); a disabled log when
/// neither is asked for.
fn start_run_log(
    options: &RunOptions,
    header: &crate::replay::ReplayHeader<'_>,
    map: StaticMap<'_>,
    landmarks: &common::maps::LandmarkMap,
) -> Result<(RunLog, Option<RunLogThread>), WorldError> {
    let sink = RunLogSink::create(options.record.as_deref(), options.report_dir.as_deref(), header, map, landmarks)
        .map_err(|error| WorldError::Road(error.to_string()))?;
    match sink {
        Some(sink) => {
            let (sender, receiver) = crossbeam_channel::bounded::<Batch>(QUEUE_BATCHES);
            let log = RunLog::new(sender, &sink);
            let thread = std::thread::Builder::new()
                .name("run-log".to_owned())
                .spawn(move || sink.run(&receiver))
                .map_err(|e| WorldError::Road(format!("cannot start the run-log thread: {e}")))?;
            Ok((log, Some(thread)))
        }
        None => Ok((RunLog::disabled(), None)),
    }
}

/// Closes the log, waits for its thread to write everything and notes the recording's message
/// count in the report.
fn finish_run_log(log: RunLog, thread: Option<RunLogThread>, report: &mut Report) {
    log.close();
    if let Some(thread) = thread {
        match thread.join() {
            Ok(counts) => report.recorded_messages = counts.values().sum(),
            Err(_) => tracing::error!("the recording thread panicked; the recording is incomplete"),
        }
    }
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

/// Takes a parking stage's output when it is due (blocking on the simulated clock, latest value
/// on the wall clock), as `run` does; `Err` only when the stage panicked.
fn collect_parking_stage<S: Stage>(
    stage: &mut StageThread<S>,
    stats: &mut StageStats,
    now: Stamp,
    wall_clock_mode: bool,
    stall_timeout: std::time::Duration,
) -> Result<Option<crate::stage_thread::Collected<S::Output>>, StageFault> {
    if let Some(collected) = stage.try_recover() {
        stats.step_us.record(collected.step_us);
        return Ok(Some(collected));
    }
    let collected = if wall_clock_mode && stage.due.is_some() {
        stage.try_collect()?
    } else if stage.due.is_some_and(|due| due <= now) {
        match stage.collect(stall_timeout) {
            Ok(collected) => Some(collected),
            Err(StageFault::Stalled(name)) => {
                stats.stalls += 1;
                tracing::warn!(stage = name, "stage stalled; continuing on its last output");
                None
            }
            Err(fault @ StageFault::Panicked(_)) => return Err(fault),
        }
    } else {
        None
    };
    if let Some(collected) = &collected {
        stats.step_us.record(collected.step_us);
    }
    Ok(collected)
}

/// Runs a parking scenario (see `parking.rs`): localization and the Hybrid A* trajectory stage on
/// their own threads, the ego following the plan in `world`, on the simulated clock (or the wall
/// clock) with the scenario's rates and latencies. Prediction and behavior do not run (no
/// traffic). The run ends when the ego stands in the slot within the tolerances at the end of
/// its plan (`reached`), when planning fails (no path: `reached: false` with the reason), at
/// `max_duration_s`, on Ctrl-C, or when a stage panics.
pub fn run_parking<L, T>(
    loaded: &LoadedScenario,
    mut world: crate::parking_world::ParkingWorld,
    localization: L,
    planner: T,
    options: &RunOptions,
) -> Result<RunOutcome, WorldError>
where
    L: Stage<Input = LocalizationInput>,
    L::Output: Into<LocalizationOutput>,
    T: Stage<Input = crate::parking_world::ParkingPlanInput, Output = Arc<crate::parking_world::ParkingPlan>>,
{
    let scenario = &loaded.scenario;
    let spec =
        scenario.parking.clone().ok_or_else(|| WorldError::Road("the scenario has no parking section".into()))?;
    let rates = scenario.rates;
    let latencies = scenario.latency;
    let spawn_error = |e: std::io::Error| WorldError::Road(format!("cannot start a stage thread: {e}"));
    let mut localization = StageThread::spawn(
        "localization",
        localization,
        rate_period(rates.localization_hz.get()),
        latency(latencies.localization_ms.get()),
    )
    .map_err(spawn_error)?;
    let mut trajectory = StageThread::spawn(
        "trajectory",
        planner,
        rate_period(rates.trajectory_hz.get()),
        latency(latencies.trajectory_ms.get()),
    )
    .map_err(spawn_error)?;
    let mut stats = [StageStats::new(rates.localization_hz.get()), StageStats::new(rates.trajectory_hz.get())];
    let mut motion = MotionMetrics::default();
    let mut report = Report::new(scenario);
    let mut parking = crate::parking::ParkingReport {
        reached: false,
        message: None,
        final_position_error_m: 0.0,
        final_heading_error_rad: 0.0,
        time_to_park_s: None,
        direction_switches: 0,
        plans: 0,
        path_length_m: 0.0,
        planning_expansions: 0,
        planning_ms: 0.0,
    };
    let slot = Pose2::new(spec.slot.x_m, spec.slot.y_m, spec.slot.heading_rad);
    // No lanes in a lot: one lane as wide as the world, so the lane metrics stay zero.
    let no_lanes = common::frenet::Lanes { count: 1, width_m: 1e9 };
    let speed_limit_mps = spec.speed_mps.get() * 1.01;
    let mut plan: Option<Arc<crate::parking_world::ParkingPlan>> = None;
    let mut truth_at_localization: Option<Pose2> = None;
    let (mut squared_error_sum, mut error_samples) = (0.0f64, 0u64);
    let mut in_collision = false;
    let max_ticks = (scenario.stop.max_duration_s.get() / TICK_S).round() as u64;
    // The recording and the report streams: the lot's outline and parked cars as the map, the
    // estimate and its particles, the plan (see run_log.rs).
    let header = crate::replay::ReplayHeader {
        scenario: &scenario.name,
        seed: scenario.seed,
        speed_limit_mps: spec.speed_mps.get(),
        max_accel_mps2: scenario.planner.max_accel_mps2.get(),
        max_jerk_mps3: scenario.planner.max_jerk_mps3.get(),
        behavior: false,
    };
    let map_lines = crate::parking::lot_lines(&world.lot);
    let (mut log, log_thread) = start_run_log(options, &header, StaticMap::Lines(&map_lines), &world.landmarks)?;
    let no_predictions =
        Arc::new(Predictions { health: Health::degraded("no prediction in a parking run"), ..Predictions::default() });
    let mut latest_estimate: Option<PoseEstimate> = None;
    let mut latest_particles: Arc<[Pose2]> = Arc::from([]);
    // The plan's trajectory as the log shares it (one copy per new plan).
    let mut plan_trajectory: Option<Arc<Trajectory>> = None;
    let wall_start = wall_clock();
    let wall_clock_mode = scenario.clock == crate::scenario::ClockMode::Wall;
    let mut ending = Ending::Completed;

    for tick in 0..max_ticks {
        if options.stop.load(Ordering::Relaxed) {
            ending = Ending::Interrupted;
            parking.message = Some("interrupted before the car parked".into());
            break;
        }
        let now = world.now;
        // 1. Outputs whose latency has passed become visible.
        match collect_parking_stage(&mut localization, &mut stats[0], now, wall_clock_mode, options.stall_timeout) {
            Ok(Some(collected)) => {
                let output: LocalizationOutput = collected.output.into();
                let estimate = &output.estimate;
                let error = truth_at_localization.map(|truth| {
                    let error_m = (estimate.pose.x_m - truth.x_m).hypot(estimate.pose.y_m - truth.y_m);
                    (error_m, angle_diff(estimate.pose.heading_rad, truth.heading_rad).abs())
                });
                if let Some((error_m, heading_error_rad)) = error {
                    squared_error_sum += error_m * error_m;
                    error_samples += 1;
                    report.record_localization(estimate.stamp.as_secs_f64(), error_m, heading_error_rad);
                }
                if log.is_active() {
                    log.stage_step(0, StepTiming { step_us: collected.step_us, input_age_ms: 0.0 });
                    log.localization(now, &output, error);
                    latest_estimate = Some(output.estimate);
                    latest_particles = output.particles;
                }
            }
            Ok(None) => {}
            Err(fault) => {
                ending = Ending::StageFailed(fault.to_string());
                break;
            }
        }
        match collect_parking_stage(&mut trajectory, &mut stats[1], now, wall_clock_mode, options.stall_timeout) {
            Ok(Some(collected)) => {
                let new_plan = collected.output;
                if plan.as_ref().is_none_or(|old| old.id != new_plan.id) {
                    parking.plans += 1;
                    parking.planning_expansions += new_plan.expansions;
                    parking.planning_ms += collected.step_us / 1000.0;
                    parking.path_length_m = new_plan.length_m;
                    if log.is_active() {
                        plan_trajectory = Some(Arc::new(new_plan.trajectory.clone()));
                    }
                }
                if log.is_active() {
                    log.stage_step(3, StepTiming { step_us: collected.step_us, input_age_ms: 0.0 });
                    if let Some(trajectory) = &plan_trajectory {
                        log.plan(now, trajectory);
                    }
                }
                if let Some(reason) = &new_plan.failure {
                    parking.message = Some(reason.clone());
                    break;
                }
                plan = Some(new_plan);
            }
            Ok(None) => {}
            Err(fault) => {
                ending = Ending::StageFailed(fault.to_string());
                break;
            }
        }

        // 2. Stages whose tick it is start on the latest data.
        if localization.is_tick(now) {
            if localization.is_busy() {
                stats[0].skipped_ticks += 1;
            } else {
                truth_at_localization = Some(world.pose);
                stats[0].input_age_ms.record(0.0);
                if let Err(fault) = localization.submit(now, world.localization_input()) {
                    ending = Ending::StageFailed(fault.to_string());
                    break;
                }
            }
        }
        if trajectory.is_tick(now) {
            if trajectory.is_busy() {
                stats[1].skipped_ticks += 1;
            } else {
                stats[1].input_age_ms.record(0.0);
                let input =
                    crate::parking_world::ParkingPlanInput { stamp: now, ego: world.pose, current: plan.clone() };
                if let Err(fault) = trajectory.submit(now, input) {
                    ending = Ending::StageFailed(fault.to_string());
                    break;
                }
            }
        }

        // 3. The world moves.
        world.step(plan.as_ref().map(|p| &p.trajectory));
        motion.record(world.pose.position(), TICK_S, speed_limit_mps, 0.5e9, no_lanes);
        let colliding = world.in_collision();
        if colliding && !in_collision {
            report.collisions += 1;
            if report.collision_events.len() < 10 {
                // The lot has no vehicle ids: 0 stands for the lot.
                report.collision_events.push((world.now.as_secs_f64(), 0));
            }
        }
        in_collision = colliding;
        if log.is_active() {
            let frame = log.wants_frame(tick).then(|| {
                OwnedFrame::new(
                    world.now,
                    world.footprint(),
                    world.speed_mps,
                    Vec::new(),
                    plan_trajectory.clone(),
                    Arc::clone(&no_predictions),
                    latest_estimate.clone(),
                    Arc::clone(&latest_particles),
                )
            });
            log.tick(tick, world.now, world.pose.position(), TICK_S, frame);
        }
        let plan_done =
            plan.as_ref().and_then(|p| p.trajectory.points.last()).is_some_and(|last| world.now >= last.stamp);
        let position_error_m = world.pose.position().distance(slot.position());
        let heading_error_rad = angle_diff(world.pose.heading_rad, slot.heading_rad).abs();
        if plan_done && position_error_m <= spec.tolerance_m.get() && heading_error_rad <= spec.tolerance_rad.get() {
            parking.reached = true;
            parking.time_to_park_s = Some(world.now.as_secs_f64());
            break;
        }
        if wall_clock_mode {
            let target = std::time::Duration::from_secs_f64(world.now.as_secs_f64());
            let elapsed = wall_start.elapsed();
            if target > elapsed {
                std::thread::sleep(target - elapsed);
            }
        }
    }
    if !parking.reached && parking.message.is_none() {
        parking.message = Some(match &ending {
            Ending::StageFailed(reason) => format!("the run ended early: {reason}"),
            _ => format!("not in the slot after {:.1} s (the time limit)", world.now.as_secs_f64()),
        });
    }
    parking.final_position_error_m = world.pose.position().distance(slot.position());
    parking.final_heading_error_rad = angle_diff(world.pose.heading_rad, slot.heading_rad).abs();
    parking.direction_switches = world.direction_switches;
    let wall_time_s = wall_seconds_since(wall_start);
    report.sim_time_s = world.now.as_secs_f64();
    report.wall_time_s = wall_time_s;
    report.realtime_factor = if wall_time_s > 0.0 { report.sim_time_s / wall_time_s } else { 0.0 };
    report.peak_rss_mb = crate::report::peak_rss_mb();
    report.distance_m = world.distance_m;
    report.mean_speed_mps = motion.mean_speed_mps();
    report.max_accel_mps2 = motion.max_accel_mps2;
    report.max_jerk_mps3 = motion.max_jerk_mps3;
    report.max_accel_at_s = motion.max_accel_tick as f64 * TICK_S;
    report.max_jerk_at_s = motion.max_jerk_tick as f64 * TICK_S;
    report.max_speed_mps = motion.max_speed_mps;
    report.speed_limit_exceeded_s = motion.speed_limit_exceeded_s;
    report.starved_ticks = world.starved_ticks;
    if error_samples > 0 {
        report.localization_rmse_m = (squared_error_sum / error_samples as f64).sqrt();
        report.localization_settled_rmse_m = report.localization_rmse_m;
    }
    report.stages = crate::report::StagesReport {
        localization: Some(stats[0].report()),
        prediction: None,
        behavior: None,
        trajectory: Some(stats[1].report()),
    };
    report.parking = Some(parking);
    finish_run_log(log, log_thread, &mut report);
    Ok(RunOutcome { report, ending })
}

/// The wall clock, for timing work outside the loop (an intersection run's training).
pub(crate) fn wall_clock_now() -> std::time::Instant {
    wall_clock()
}

/// Runs an intersection scenario (see `intersection.rs`): the clustering prediction and the
/// go/yield planner on their own threads at `rates.prediction_hz` and `rates.trajectory_hz` with
/// their latencies, the world's traffic and the ego following the latest plan, on the simulated
/// clock (or the wall clock). Localization does not run: the planner gets the ego's true state on
/// its route. The run ends when the ego completed its crossings, at `max_duration_s`, on Ctrl-C
/// or when a stage panics. `summary` carries the training figures into the report; `labels` name
/// each cluster's path for the manoeuvre accuracy.
pub fn run_intersection<P, T>(
    loaded: &LoadedScenario,
    mut world: crate::intersection_world::IntersectionWorld,
    prediction: P,
    planner: T,
    summary: crate::intersection::IntersectionReport,
    labels: Vec<crate::intersection::PathKind>,
    options: &RunOptions,
) -> Result<RunOutcome, WorldError>
where
    P: Stage<Input = common::messages::ObjectList, Output = Arc<Predictions>>,
    T: Stage<
            Input = crate::intersection_world::IntersectionPlanInput,
            Output = Arc<crate::intersection_world::IntersectionPlan>,
        >,
{
    use crate::intersection::CrossingDecision;
    let scenario = &loaded.scenario;
    let rates = scenario.rates;
    let latencies = scenario.latency;
    let spawn_error = |e: std::io::Error| WorldError::Road(format!("cannot start a stage thread: {e}"));
    let mut prediction = StageThread::spawn(
        "prediction",
        prediction,
        rate_period(rates.prediction_hz.get()),
        latency(latencies.prediction_ms.get()),
    )
    .map_err(spawn_error)?;
    let mut trajectory = StageThread::spawn(
        "trajectory",
        planner,
        rate_period(rates.trajectory_hz.get()),
        latency(latencies.trajectory_ms.get()),
    )
    .map_err(spawn_error)?;
    let mut stats = [StageStats::new(rates.prediction_hz.get()), StageStats::new(rates.trajectory_hz.get())];
    let mut motion = MotionMetrics::default();
    let mut report = Report::new(scenario);
    let mut intersection = summary;
    let mut scorer = crate::intersection_world::PredictionScorer::new(labels);
    let no_lanes = common::frenet::Lanes { count: 1, width_m: 1e9 };
    let speed_limit_mps = world.spec.speed_limit_mps.get() * 1.01;
    let mut predictions =
        Arc::new(Predictions { health: Health::degraded("no prediction yet"), ..Predictions::default() });
    let mut plan: Option<Arc<crate::intersection_world::IntersectionPlan>> = None;
    let mut in_collision = false;
    let max_ticks = (scenario.stop.max_duration_s.get() / TICK_S).round() as u64;
    // The recording and the report streams: the junction's kerbs and centre lines as the map,
    // the traffic, the predictions and the ego's plan along its route (see run_log.rs).
    let header = crate::replay::ReplayHeader {
        scenario: &scenario.name,
        seed: scenario.seed,
        speed_limit_mps: world.spec.speed_limit_mps.get(),
        max_accel_mps2: scenario.planner.max_accel_mps2.get(),
        max_jerk_mps3: scenario.planner.max_jerk_mps3.get(),
        behavior: false,
    };
    let map_lines = world.geometry.outline(world.spec.approach_length_m.get());
    let no_landmarks = common::maps::LandmarkMap::new(Vec::new());
    let (mut log, log_thread) = start_run_log(options, &header, StaticMap::Lines(&map_lines), &no_landmarks)?;
    // The latest plan as a trajectory on the map (for the log), and the age of the predictions
    // the planner's current step uses.
    let mut plan_trajectory: Option<Arc<Trajectory>> = None;
    let mut plan_input_age_ms = 0.0;
    let wall_start = wall_clock();
    let wall_clock_mode = scenario.clock == crate::scenario::ClockMode::Wall;
    let mut ending = Ending::Completed;

    for tick in 0..max_ticks {
        if options.stop.load(Ordering::Relaxed) {
            ending = Ending::Interrupted;
            break;
        }
        let now = world.now;
        // 1. Outputs whose latency has passed become visible.
        match collect_parking_stage(&mut prediction, &mut stats[0], now, wall_clock_mode, options.stall_timeout) {
            Ok(Some(collected)) => {
                scorer.on_predictions(&collected.output);
                if log.is_active() {
                    log.stage_step(1, StepTiming { step_us: collected.step_us, input_age_ms: 0.0 });
                    log.prediction(now, &collected.output);
                }
                predictions = collected.output;
            }
            Ok(None) => {}
            Err(fault) => {
                ending = Ending::StageFailed(fault.to_string());
                break;
            }
        }
        match collect_parking_stage(&mut trajectory, &mut stats[1], now, wall_clock_mode, options.stall_timeout) {
            Ok(Some(collected)) => {
                match collected.output.decision {
                    CrossingDecision::Go => intersection.go_decisions += 1,
                    CrossingDecision::Yield { .. } => intersection.yield_decisions += 1,
                }
                if log.is_active() {
                    log.stage_step(3, StepTiming { step_us: collected.step_us, input_age_ms: plan_input_age_ms });
                    let route = crate::intersection::route_of(&world.spec, collected.output.crossing);
                    let trajectory = Arc::new(collected.output.on_map(world.geometry.path(route)));
                    log.plan(now, &trajectory);
                    plan_trajectory = Some(trajectory);
                }
                plan = Some(collected.output);
            }
            Ok(None) => {}
            Err(fault) => {
                ending = Ending::StageFailed(fault.to_string());
                break;
            }
        }

        // 2. Stages whose tick it is start on the latest data.
        if prediction.is_tick(now) {
            if prediction.is_busy() {
                stats[0].skipped_ticks += 1;
            } else {
                stats[0].input_age_ms.record(0.0);
                if let Err(fault) = prediction.submit(now, world.object_list()) {
                    ending = Ending::StageFailed(fault.to_string());
                    break;
                }
            }
        }
        if trajectory.is_tick(now)
            && let Some(ego) = world.ego.filter(|e| e.active)
        {
            if trajectory.is_busy() {
                stats[1].skipped_ticks += 1;
            } else {
                plan_input_age_ms = now.since(predictions.stamp).as_secs_f64() * 1000.0;
                stats[1].input_age_ms.record(plan_input_age_ms);
                let input = crate::intersection_world::IntersectionPlanInput {
                    stamp: now,
                    crossing: ego.crossing,
                    route: ego.route,
                    s_m: ego.s_m,
                    speed_mps: ego.speed_mps,
                    accel_mps2: ego.accel_mps2,
                    predictions: Arc::clone(&predictions),
                };
                if let Err(fault) = trajectory.submit(now, input) {
                    ending = Ending::StageFailed(fault.to_string());
                    break;
                }
            }
        }

        // 3. The world moves.
        world.step(plan.as_deref());
        scorer.on_tick(&world);
        if world.teleported {
            motion.restart();
        }
        if let Some(ego) = world.ego.filter(|e| e.active) {
            motion.record(ego.pose.position(), TICK_S, speed_limit_mps, 0.5e9, no_lanes);
            let path = world.geometry.path(ego.route);
            if ego.speed_mps < 0.2 && ego.s_m + 0.5 * ego.length_m < path.stop_line_s_m {
                intersection.time_waited_s += TICK_S;
            }
        } else if let Some(ego) = world.ego {
            // Off the map between crossings: the tick still counts (so `max_*_at_s` stay
            // simulated times), the jump to the next start does not.
            motion.record(ego.pose.position(), TICK_S, speed_limit_mps, 0.5e9, no_lanes);
            motion.restart();
        }
        intersection.min_gap_m = intersection.min_gap_m.min(world.ego_min_gap_m());
        let colliding_with = world.ego_collisions();
        let colliding = !colliding_with.is_empty();
        if colliding && !in_collision {
            report.collisions += 1;
            if report.collision_events.len() < 10 {
                report.collision_events.push((world.now.as_secs_f64(), colliding_with[0]));
            }
        }
        in_collision = colliding;
        if log.is_active()
            && let Some(ego) = world.ego
        {
            if world.teleported {
                log.restart_motion();
            }
            let frame = log.wants_frame(tick).then(|| {
                // The plan only while the ego drives the crossing it is for.
                let current = plan.as_ref().is_some_and(|p| ego.active && p.crossing == ego.crossing);
                OwnedFrame::new(
                    world.now,
                    OrientedBox::new(ego.pose.position(), ego.pose.heading_rad, ego.length_m, ego.width_m),
                    ego.speed_mps,
                    world.cars.iter().map(|car| (car.id, world.car_box(car))).collect(),
                    plan_trajectory.clone().filter(|_| current),
                    Arc::clone(&predictions),
                    None,
                    Arc::from([]),
                )
            });
            log.tick(tick, world.now, ego.pose.position(), TICK_S, frame);
        }
        if world.crossing_times_s.len() >= intersection.crossings_required {
            intersection.completed = true;
            break;
        }
        if wall_clock_mode {
            let target = std::time::Duration::from_secs_f64(world.now.as_secs_f64());
            let elapsed = wall_start.elapsed();
            if target > elapsed {
                std::thread::sleep(target - elapsed);
            }
        }
    }
    intersection.crossings_completed = world.crossing_times_s.len();
    intersection.crossing_times_s = world.crossing_times_s.clone();
    intersection.traffic_vehicles = world.spawned;
    intersection.traffic_collisions = world.traffic_collisions;
    if !intersection.min_gap_m.is_finite() {
        intersection.min_gap_m = -1.0;
    }
    scorer.report_into(&mut intersection);
    if !intersection.completed {
        intersection.message = Some(match &ending {
            Ending::StageFailed(reason) => format!("the run ended early: {reason}"),
            Ending::Interrupted => "interrupted before the crossings were completed".into(),
            Ending::Completed => format!(
                "{} of {} crossings after {:.1} s (the time limit)",
                intersection.crossings_completed,
                intersection.crossings_required,
                world.now.as_secs_f64()
            ),
        });
    }
    let wall_time_s = wall_seconds_since(wall_start);
    report.sim_time_s = world.now.as_secs_f64();
    report.wall_time_s = wall_time_s;
    report.realtime_factor = if wall_time_s > 0.0 { report.sim_time_s / wall_time_s } else { 0.0 };
    report.peak_rss_mb = crate::report::peak_rss_mb();
    report.distance_m = world.distance_m;
    report.mean_speed_mps = motion.mean_speed_mps();
    report.max_accel_mps2 = motion.max_accel_mps2;
    report.max_jerk_mps3 = motion.max_jerk_mps3;
    report.max_accel_at_s = motion.max_accel_tick as f64 * TICK_S;
    report.max_jerk_at_s = motion.max_jerk_tick as f64 * TICK_S;
    report.max_speed_mps = motion.max_speed_mps;
    report.speed_limit_exceeded_s = motion.speed_limit_exceeded_s;
    report.starved_ticks = world.starved_ticks;
    report.stages = crate::report::StagesReport {
        localization: None,
        prediction: Some(stats[0].report()),
        behavior: None,
        trajectory: Some(stats[1].report()),
    };
    report.intersection = Some(intersection);
    finish_run_log(log, log_thread, &mut report);
    Ok(RunOutcome { report, ending })
}
