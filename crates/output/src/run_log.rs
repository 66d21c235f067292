//! What the runtime tells the outside world while it runs: the MCAP recording
//! ([`crate::recording`]) and the report streams ([`crate::replay`]).
//!
//! The simulation thread only collects events ([`RunLog`]: stage steps, stage outputs as `Arc`s,
//! ticks, frames as owned snapshots) into batches and sends each batch over a bounded channel;
//! a [`RunLogSink`] on its own thread (started by the runtime) serialises, compresses and writes
//! them. Serialising and compressing on the simulation thread made `--record` cost a third of
//! the run; off it, the cost is a few `Arc` clones per frame. The channel is bounded, so a slow
//! disk slows the run instead of growing memory; the files' content does not depend on timing.
//! Each writer stops (with one error in the log) on its first IO error, so a full disk never
//! ends a run.

use crate::recording::{Frame, Recorder, StaticMap, StepTiming};
use crate::replay::{ReplayHeader, ReplayWriter};
use behavior::planner::Explanation;
use common::geometry::{OrientedBox, Pose2, Vec2};
use common::maps::LandmarkMap;
use common::messages::{BehaviorDecision, PoseEstimate, Predictions, Trajectory};
use common::time::Stamp;
use crossbeam_channel::{Receiver, Sender};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// World ticks between recorded scene frames (10 Hz).
pub const RECORD_EVERY_TICKS: u64 = 5;
/// World ticks per batch sent to the sink (one wake-up of its thread per 0.4 s simulated).
const BATCH_TICKS: u64 = 20;
/// Batches in flight at most.
pub const QUEUE_BATCHES: usize = 8;

/// A frame the sink can own: the scene at one tick.
#[derive(Debug, Clone)]
pub struct OwnedFrame {
    stamp: Stamp,
    ego: OrientedBox,
    speed_mps: f64,
    vehicles: Vec<(u32, OrientedBox)>,
    plan: Option<Arc<Trajectory>>,
    predictions: Arc<Predictions>,
    estimate: Option<PoseEstimate>,
    particles: Arc<[Pose2]>,
}

impl OwnedFrame {
    /// A snapshot of the scene (the `Arc`s are shared, not copied).
    #[must_use]
    #[expect(clippy::too_many_arguments, reason = "one argument per part of the scene")]
    pub fn new(
        stamp: Stamp,
        ego: OrientedBox,
        speed_mps: f64,
        vehicles: Vec<(u32, OrientedBox)>,
        plan: Option<Arc<Trajectory>>,
        predictions: Arc<Predictions>,
        estimate: Option<PoseEstimate>,
        particles: Arc<[Pose2]>,
    ) -> Self {
        Self { stamp, ego, speed_mps, vehicles, plan, predictions, estimate, particles }
    }

    fn as_frame(&self) -> Frame<'_> {
        Frame {
            stamp: self.stamp,
            ego: self.ego,
            speed_mps: self.speed_mps,
            vehicles: &self.vehicles,
            plan: self.plan.as_deref(),
            predictions: Some(&self.predictions),
            estimate: self.estimate.as_ref(),
            particles: &self.particles,
        }
    }
}

/// One thing that happened in the run.
#[derive(Debug, Clone)]
enum Event {
    StageStep { index: usize, timing: StepTiming },
    Localization { now: Stamp, estimate: PoseEstimate, particles: usize, error: Option<(f64, f64)> },
    Prediction { now: Stamp, predictions: Arc<Predictions> },
    Decision { now: Stamp, decision: BehaviorDecision, explanation: Option<Arc<Explanation>> },
    Plan { now: Stamp, plan: Arc<Trajectory> },
    Tick { tick: u64, now: Stamp, position: Vec2, dt_s: f64, frame: Option<Box<OwnedFrame>> },
    MotionRestart,
    KnownMap { map: Arc<crate::known_map::KnownMap> },
    Replan { position: Vec2 },
}

/// Events sent together (the channel's message type; the runtime creates the channel).
#[derive(Debug)]
pub struct Batch(Vec<Event>);

/// The simulation thread's side: collects events and sends them in batches.
pub struct RunLog {
    sender: Option<Sender<Batch>>,
    batch: Vec<Event>,
    recording: bool,
    /// World ticks per replay frame, when the report streams are written.
    reporting: Option<u64>,
}

impl RunLog {
    /// A log that writes nothing.
    #[must_use]
    pub fn disabled() -> Self {
        Self { sender: None, batch: Vec::new(), recording: false, reporting: None }
    }

    /// A log feeding `sink`'s thread through `sender`.
    #[must_use]
    pub fn new(sender: Sender<Batch>, sink: &RunLogSink) -> Self {
        Self {
            sender: Some(sender),
            batch: Vec::with_capacity(64),
            recording: sink.recorder.is_some(),
            reporting: sink.replay.as_ref().map(ReplayWriter::replay_every_ticks),
        }
    }

    /// True when anything is written (the runtime skips the calls otherwise).
    #[must_use]
    pub fn is_active(&self) -> bool {
        self.sender.is_some()
    }

    /// Whether the tick's frame is wanted (recording at 10 Hz, replay at 5 Hz or thinned for a
    /// long run).
    #[must_use]
    pub fn wants_frame(&self, tick: u64) -> bool {
        (self.recording && tick.is_multiple_of(RECORD_EVERY_TICKS))
            || self.reporting.is_some_and(|every| tick.is_multiple_of(every))
    }

    fn push(&mut self, event: Event) {
        if self.sender.is_some() {
            self.batch.push(event);
        }
    }

    /// A step of stage `index` (in [`crate::replay::STAGE_NAMES`] order) was collected.
    pub fn stage_step(&mut self, index: usize, timing: StepTiming) {
        self.push(Event::StageStep { index, timing });
    }

    /// A localization output arrived: its `estimate` from `particles` particles (0 without a
    /// particle filter); `error` is its position and heading error against the ground truth,
    /// when known.
    pub fn localization(&mut self, now: Stamp, estimate: &PoseEstimate, particles: usize, error: Option<(f64, f64)>) {
        self.push(Event::Localization { now, estimate: estimate.clone(), particles, error });
    }

    /// A prediction output arrived.
    pub fn prediction(&mut self, now: Stamp, predictions: &Arc<Predictions>) {
        self.push(Event::Prediction { now, predictions: Arc::clone(predictions) });
    }

    /// A behavior output arrived: the decision and its cost breakdown, when the planner gave one.
    pub fn decision(&mut self, now: Stamp, decision: &BehaviorDecision, explanation: Option<&Arc<Explanation>>) {
        self.push(Event::Decision { now, decision: decision.clone(), explanation: explanation.cloned() });
    }

    /// A trajectory output arrived.
    pub fn plan(&mut self, now: Stamp, plan: &Arc<Trajectory>) {
        self.push(Event::Plan { now, plan: Arc::clone(plan) });
    }

    /// A snapshot of a discovery run's known map (the recording's `/map/known`, the report's
    /// `known-map.svg`).
    pub fn known_map(&mut self, map: Arc<crate::known_map::KnownMap>) {
        self.push(Event::KnownMap { map });
    }

    /// A discovery run replanned with the ego at `position`.
    pub fn replan(&mut self, position: Vec2) {
        self.push(Event::Replan { position });
    }

    /// The ego jumped (it starts again elsewhere): the report's speed, acceleration and jerk
    /// start afresh from the next tick instead of counting the jump.
    pub fn restart_motion(&mut self) {
        self.push(Event::MotionRestart);
    }

    /// The world ticked to `now` with the ego at `position`; `frame` is given when
    /// [`RunLog::wants_frame`] said so.
    pub fn tick(&mut self, tick: u64, now: Stamp, position: Vec2, dt_s: f64, frame: Option<OwnedFrame>) {
        self.push(Event::Tick { tick, now, position, dt_s, frame: frame.map(Box::new) });
        if tick.is_multiple_of(BATCH_TICKS) {
            self.flush();
        }
    }

    fn flush(&mut self) {
        if self.batch.is_empty() {
            return;
        }
        let batch = std::mem::replace(&mut self.batch, Vec::with_capacity(64));
        if let Some(sender) = &self.sender
            && sender.send(Batch(batch)).is_err()
        {
            // The sink's thread ended (it logs why): nothing more to write.
            self.sender = None;
        }
    }

    /// Sends the last batch and closes the channel, so the sink's thread finishes.
    pub fn close(mut self) {
        self.flush();
    }
}

/// The writing side: owns the recorder and the report streams, on its own thread.
pub struct RunLogSink {
    recorder: Option<Recorder>,
    replay: Option<ReplayWriter>,
    timings: [StepTiming; 4],
}

/// Why the run log could not start.
#[derive(Debug, thiserror::Error)]
pub enum RunLogError {
    /// The MCAP file could not be created.
    #[error("cannot create the recording {path}: {error}")]
    Recording {
        /// The file.
        path: String,
        /// What went wrong.
        error: mcap::McapError,
    },
    /// The report folder or its streams could not be created.
    #[error("cannot write the report streams into {path}: {error}")]
    Report {
        /// The folder.
        path: String,
        /// What went wrong.
        error: std::io::Error,
    },
}

impl RunLogSink {
    /// Starts the recording (when `record` is set) and the report streams (when `report_dir` is
    /// set), and writes the static map to both; `None` when neither is asked for.
    pub fn create(
        record: Option<&Path>,
        report_dir: Option<&Path>,
        header: &ReplayHeader<'_>,
        map: StaticMap<'_>,
        landmarks: &LandmarkMap,
    ) -> Result<Option<Self>, RunLogError> {
        if record.is_none() && report_dir.is_none() {
            return Ok(None);
        }
        let mut sink = Self { recorder: None, replay: None, timings: [StepTiming::default(); 4] };
        if let Some(path) = record {
            let recorder = Recorder::create(path)
                .map_err(|error| RunLogError::Recording { path: path.display().to_string(), error })?;
            sink.recorder = Some(recorder);
            sink.record(|recorder| recorder.record_map(Stamp::ZERO, map, landmarks));
        }
        if let Some(dir) = report_dir {
            let replay = ReplayWriter::create(dir, header, map, landmarks)
                .map_err(|error| RunLogError::Report { path: dir.display().to_string(), error })?;
            sink.replay = Some(replay);
        }
        Ok(Some(sink))
    }

    fn record(&mut self, write: impl FnOnce(&mut Recorder) -> Result<(), mcap::McapError>) {
        if let Some(recorder) = self.recorder.as_mut()
            && let Err(error) = write(recorder)
        {
            tracing::error!("recording stopped: {error}");
            self.recorder = None;
        }
    }

    fn stream(&mut self, write: impl FnOnce(&mut ReplayWriter) -> std::io::Result<()>) {
        if let Some(replay) = self.replay.as_mut()
            && let Err(error) = write(replay)
        {
            tracing::error!("report streams in {} stopped: {error}", replay.dir().display());
            self.replay = None;
        }
    }

    fn handle(&mut self, event: Event) {
        match event {
            Event::StageStep { index, timing } => {
                // The recording writes the timing with the stage's output (its status topic).
                self.timings[index] = timing;
                if let Some(replay) = self.replay.as_mut() {
                    replay.stage_step(index, timing);
                }
            }
            Event::Localization { now, estimate, particles, error } => {
                let timing = self.timings[0];
                self.record(|recorder| recorder.record_localization(now, &estimate, particles, error, timing));
                if let (Some(replay), Some((error_m, _))) = (self.replay.as_mut(), error) {
                    replay.localization_error(error_m);
                }
            }
            Event::Prediction { now, predictions } => {
                let timing = self.timings[1];
                self.record(|recorder| recorder.record_prediction(now, &predictions, timing));
            }
            Event::Decision { now, decision, explanation } => {
                let timing = self.timings[2];
                self.record(|recorder| recorder.record_decision(now, &decision, explanation.as_deref(), timing));
                if let Some(replay) = self.replay.as_mut() {
                    replay.decision(decision.state);
                }
            }
            Event::Plan { now, plan } => {
                let timing = self.timings[3];
                self.record(|recorder| recorder.record_plan(now, &plan, timing));
            }
            Event::Tick { tick, now, position, dt_s, frame } => {
                if let Some(frame) = frame {
                    let frame = frame.as_frame();
                    if tick.is_multiple_of(RECORD_EVERY_TICKS) {
                        self.record(|recorder| recorder.record_frame(&frame));
                    }
                    if self.replay.as_ref().is_some_and(|replay| tick.is_multiple_of(replay.replay_every_ticks())) {
                        self.stream(|replay| replay.frame(&frame));
                    }
                }
                self.stream(|replay| replay.tick(tick, now, position, dt_s));
            }
            Event::KnownMap { map } => {
                self.record(|recorder| recorder.record_known_map(&map));
                if let Some(replay) = self.replay.as_mut() {
                    replay.known_map(map);
                }
            }
            Event::Replan { position } => {
                if let Some(replay) = self.replay.as_mut() {
                    replay.replan(position);
                }
            }
            Event::MotionRestart => {
                if let Some(replay) = self.replay.as_mut() {
                    replay.restart_motion();
                }
            }
        }
    }

    /// Writes every batch until the channel closes, then finishes both writers; returns the
    /// recording's message counts per topic (empty without one).
    pub fn run(mut self, batches: &Receiver<Batch>) -> BTreeMap<&'static str, u64> {
        for Batch(events) in batches {
            for event in events {
                self.handle(event);
            }
        }
        if let Some(replay) = self.replay
            && let Err(error) = replay.finish()
        {
            tracing::error!("the report streams could not be finished: {error}");
        }
        match self.recorder.map(Recorder::finish) {
            Some(Ok(counts)) => counts,
            Some(Err(error)) => {
                tracing::error!("the recording could not be finished: {error}");
                BTreeMap::new()
            }
            None => BTreeMap::new(),
        }
    }
}
