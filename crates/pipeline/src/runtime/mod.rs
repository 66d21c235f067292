//! The wiring: the one place that creates the stage threads and their channels, and the one
//! closed loop that drives every kind of run (see ARCHITECTURE.md, "Data flow").
//!
//! A kind of run (the highway, a parking lot, an intersection) implements [`Drive`]: what its
//! world hands each stage, what it does with each output and how its world moves. The loop here
//! owns everything the kinds share: the stage threads, the simulated (or wall) clock, the stage
//! statistics, the run log and the end of the run.
//!
//! Each tick of 0.02 s: outputs whose modelled latency has passed are collected (blocking, so the
//! run is deterministic whatever the real scheduling) in the order localization, prediction,
//! behavior, trajectory; stages whose tick it is get their inputs (a busy stage skips the tick);
//! then the world advances. Every consumer records the age of what it used.
//!
//! With `clock: Wall` the same loop runs in real time: the world sleeps to each tick's wall time
//! and takes whatever output is ready (latest value, never blocking), so latencies are real and
//! the run is not reproducible.

pub mod commonroad;
mod drive;
pub mod explore;
pub mod highway;
pub mod intersection;
pub mod parking;
pub mod stage_thread;
pub mod stages;
pub mod sweep_pool;

pub use drive::{BoxedStage, Drive, Flow, Inlets, Sinks, Stages};

use crate::ports::{BehaviorOutput, LocalizationOutput};
use crate::scenario::LoadedScenario;
use common::messages::{ObjectList, Predictions};
use common::time::{Duration, Stamp};
use output::metrics::StageStats;
use output::recording::StepTiming;
use output::report::{Report, StagesReport};
use output::run_log::{Batch, QUEUE_BATCHES, RunLog, RunLogSink};
use sim::{TICK_S, WorldError};
use stage_thread::{Collected, Stage, StageFault, StageThread};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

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
    /// When building the run began, for the report's `startup_s` (`stages::run_with_stack`
    /// sets it; `None`: the start-up is not measured and reported as 0).
    pub build_started: Option<std::time::Instant>,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            stall_timeout: std::time::Duration::from_secs(5),
            stop: Arc::new(AtomicBool::new(false)),
            record: None,
            report_dir: None,
            build_started: None,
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

/// The stage threads of a run, in the stage order of the log and the report.
struct Threads<PI: Send + 'static, PO: Send + 'static> {
    localization: Option<StageThread<BoxedStage<sim::sensors::LocalizationInput, LocalizationOutput>>>,
    prediction: Option<StageThread<BoxedStage<ObjectList, Arc<Predictions>>>>,
    behavior: Option<StageThread<BoxedStage<crate::ports::BehaviorStageInput, BehaviorOutput>>>,
    trajectory: Option<StageThread<BoxedStage<PI, PO>>>,
}

fn rate_period(rate_hz: f64) -> Duration {
    // Round to whole ticks so stage ticks land on world ticks.
    let ticks = (1.0 / (rate_hz * TICK_S)).round().max(1.0);
    Duration::from_secs_f64(ticks * TICK_S)
}

fn latency(ms: f64) -> Duration {
    Duration::from_secs_f64(ms / 1000.0)
}

fn spawn<S: Stage>(
    name: &'static str,
    stage: Option<S>,
    rate_hz: f64,
    latency_ms: f64,
) -> Result<Option<StageThread<S>>, WorldError> {
    stage
        .map(|stage| StageThread::spawn(name, stage, rate_period(rate_hz), latency(latency_ms)))
        .transpose()
        .map_err(|e| WorldError::Road(format!("cannot start a stage thread: {e}")))
}

/// Runs one scenario: `drive` is the kind of run (its world and its bookkeeping), `stages` the
/// stages it uses, each on its own thread at the scenario's rate and latency.
pub fn run<D: Drive>(
    loaded: &LoadedScenario,
    mut drive: D,
    stages: Stages<D::PlanInput, D::Plan>,
    options: &RunOptions,
) -> Result<RunOutcome, WorldError> {
    let scenario = &loaded.scenario;
    let (rates, latencies) = (scenario.rates, scenario.latency);
    let has_behavior = stages.behavior.is_some();
    let mut threads = Threads {
        localization: spawn(
            "localization",
            stages.localization,
            rates.localization_hz.get(),
            latencies.localization_ms.get(),
        )?,
        prediction: spawn("prediction", stages.prediction, rates.prediction_hz.get(), latencies.prediction_ms.get())?,
        behavior: spawn("behavior", stages.behavior, rates.behavior_hz.get(), latencies.behavior_ms.get())?,
        trajectory: spawn("trajectory", stages.trajectory, rates.trajectory_hz.get(), latencies.trajectory_ms.get())?,
    };
    let mut stats = [
        StageStats::new(rates.localization_hz.get()),
        StageStats::new(rates.prediction_hz.get()),
        StageStats::new(rates.behavior_hz.get()),
        StageStats::new(rates.trajectory_hz.get()),
    ];
    let mut report = Report::new(&scenario.name, scenario.seed);
    // Age of the input each stage is working on, for the recording's timing topic.
    let mut input_ages_ms = [0.0f64; 4];
    let max_ticks = (scenario.stop.max_duration_s.get() / TICK_S).round() as u64;
    let header = output::replay::ReplayHeader {
        scenario: &scenario.name,
        seed: scenario.seed,
        speed_limit_mps: drive.speed_limit_mps(),
        max_accel_mps2: scenario.planner.max_accel_mps2,
        max_jerk_mps3: scenario.planner.max_jerk_mps3,
        behavior: has_behavior,
        planned_duration_s: scenario.stop.max_duration_s.get(),
    };
    let (mut log, log_thread) = {
        let (map, landmarks) = drive.static_map();
        start_run_log(options, &header, map, landmarks)?
    };
    let wall_start = wall_clock();
    report.startup_s = options.build_started.map_or(0.0, |started| wall_start.duration_since(started).as_secs_f64());
    let wall_clock_mode = scenario.clock == crate::scenario::ClockMode::Wall;
    let collector = Collector { wall_clock_mode, stall_timeout: options.stall_timeout };
    let mut ending = Ending::Completed;

    'ticks: for tick in 0..max_ticks {
        if options.stop.load(Ordering::Relaxed) {
            ending = Ending::Interrupted;
            break;
        }
        let now = drive.now();
        // 1. Outputs whose latency has passed become visible.
        macro_rules! collect {
            ($thread:expr, $index:expr, $hook:ident $(, $step_us:ident)?) => {
                match collector.due(&mut $thread, &mut stats[$index], now) {
                    Ok(outputs) => {
                        for collected in outputs.into_iter().flatten() {
                            stats[$index].record_step(now.as_secs_f64(), collected.step_us);
                            let timing = StepTiming { step_us: collected.step_us, input_age_ms: input_ages_ms[$index] };
                            log.stage_step($index, timing);
                            let mut sinks = Sinks { report: &mut report, log: &mut log };
                            if drive.$hook(now, collected.output, $(collected.$step_us,)? &mut sinks) == Flow::Stop {
                                break 'ticks;
                            }
                        }
                    }
                    Err(fault) => {
                        ending = Ending::StageFailed(fault.to_string());
                        break 'ticks;
                    }
                }
            };
        }
        collect!(threads.localization, 0, on_localization);
        collect!(threads.prediction, 1, on_predictions);
        collect!(threads.behavior, 2, on_decision);
        collect!(threads.trajectory, 3, on_plan, step_us);

        // 2. Stages whose tick it is start on the latest data.
        let mut inlets = Inlets::new(now, &mut threads, &mut stats, &mut input_ages_ms);
        drive.submit(now, &mut inlets);
        if let Some(fault) = inlets.fault() {
            ending = Ending::StageFailed(fault.to_string());
            break;
        }

        // 3. The world moves.
        let mut sinks = Sinks { report: &mut report, log: &mut log };
        if drive.advance(tick, &mut sinks) == Flow::Stop {
            break;
        }
        if wall_clock_mode {
            // Real time: sleep until this tick's end on the wall clock.
            let target = std::time::Duration::from_secs_f64(drive.now().as_secs_f64());
            let elapsed = wall_start.elapsed();
            if target > elapsed {
                std::thread::sleep(target - elapsed);
            }
        }
    }
    report.sim_time_s = drive.now().as_secs_f64();
    drive.finish(&ending, &mut report);
    let wall_time_s = wall_seconds_since(wall_start);
    report.wall_time_s = wall_time_s;
    report.realtime_factor = if wall_time_s > 0.0 { report.sim_time_s / wall_time_s } else { 0.0 };
    report.peak_rss_mb = output::report::peak_rss_mb();
    report.stages = StagesReport {
        localization: threads.localization.as_ref().map(|_| stats[0].report()),
        prediction: threads.prediction.as_ref().map(|_| stats[1].report()),
        behavior: threads.behavior.as_ref().map(|_| stats[2].report()),
        trajectory: threads.trajectory.as_ref().map(|_| stats[3].report()),
    };
    finish_run_log(log, log_thread, &mut report);
    Ok(RunOutcome { report, ending })
}

/// How outputs are taken off the stage threads.
struct Collector {
    wall_clock_mode: bool,
    stall_timeout: std::time::Duration,
}

impl Collector {
    /// The outputs of `thread` visible at `now`: a late answer of a stage that had stalled, then
    /// the output due now (blocking on the simulated clock, whatever is ready on the wall clock).
    /// A stall is logged and counted by the caller's statistics as none; `Err` only when the
    /// stage panicked.
    fn due<S: Stage>(
        &self,
        thread: &mut Option<StageThread<S>>,
        stats: &mut StageStats,
        now: Stamp,
    ) -> Result<[Option<Collected<S::Output>>; 2], StageFault> {
        let Some(thread) = thread.as_mut() else { return Ok([None, None]) };
        let recovered = thread.try_recover();
        let due = if self.wall_clock_mode && thread.due.is_some() {
            thread.try_collect()?
        } else if thread.due.is_some_and(|due| due <= now) {
            match thread.collect(self.stall_timeout) {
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
        Ok([recovered, due])
    }
}

/// The thread writing the recording and the report streams; it returns the recording's message
/// counts per topic.
type RunLogThread = std::thread::JoinHandle<std::collections::BTreeMap<&'static str, u64>>;

/// Starts the recording and the report streams that `options` ask for, with `map` and
/// `landmarks` as the static map, on their own thread (see run_log.rs); a disabled log when
/// neither is asked for.
fn start_run_log(
    options: &RunOptions,
    header: &output::replay::ReplayHeader<'_>,
    map: output::recording::StaticMap<'_>,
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

#[expect(clippy::disallowed_methods, reason = "the runtime measures the real-time factor")]
fn wall_clock() -> std::time::Instant {
    std::time::Instant::now()
}

fn wall_seconds_since(start: std::time::Instant) -> f64 {
    start.elapsed().as_secs_f64()
}

/// The wall clock, for timing work outside the loop (an intersection run's training).
pub(crate) fn wall_clock_now() -> std::time::Instant {
    wall_clock()
}

/// The stamp of a world tick, for tests and adapters.
#[must_use]
pub fn tick_stamp(tick: u64) -> Stamp {
    Stamp::from_secs_f64(tick as f64 * TICK_S)
}
