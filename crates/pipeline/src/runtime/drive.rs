//! The small trait each kind of run implements ([`Drive`]), the stages it hands the loop
//! ([`Stages`]) and what the loop lends its hooks: [`Inlets`] to submit stage inputs and
//! [`Sinks`] to write the report and the run log.

use super::Threads;
use super::stage_thread::{Stage, StageFault, StageThread};
use crate::ports::{BehaviorOutput, BehaviorStageInput, LocalizationOutput};
use common::maps::LandmarkMap;
use common::messages::{ObjectList, Predictions};
use common::time::{Duration, Stamp};
use output::metrics::StageStats;
use output::recording::StaticMap;
use output::report::Report;
use output::run_log::RunLog;
use sim::sensors::LocalizationInput;
use std::sync::Arc;

/// A stage behind a box, so one loop drives stages of any type.
pub type BoxedStage<I, O> = Box<dyn Stage<Input = I, Output = O>>;

/// Whether the run goes on after a hook.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Go on.
    Continue,
    /// The run is over (its task is done or cannot be done): end it now, as completed.
    Stop,
}

/// What a hook writes into: the report and the run log.
pub struct Sinks<'a> {
    /// The run's report.
    pub report: &'a mut Report,
    /// The recording and the report streams.
    pub log: &'a mut RunLog,
}

/// One kind of run: its world, what it gives each stage and what it makes of each output. The
/// loop (`runtime::run`) calls the output hooks in stage order when outputs become visible,
/// then [`Drive::submit`], then [`Drive::advance`]; a hook of a stage the run does not have is
/// never called.
pub trait Drive {
    /// The trajectory stage's input.
    type PlanInput: Send + 'static;
    /// The trajectory stage's output.
    type Plan: Send + 'static;

    /// The world's time.
    fn now(&self) -> Stamp;
    /// The speed limit the report's plots show.
    fn speed_limit_mps(&self) -> f64;
    /// The static map for the recording and the report.
    fn static_map(&self) -> (StaticMap<'_>, &LandmarkMap);

    /// A localization output became visible.
    fn on_localization(&mut self, _now: Stamp, _output: LocalizationOutput, _sinks: &mut Sinks<'_>) -> Flow {
        Flow::Continue
    }
    /// A prediction output became visible.
    fn on_predictions(&mut self, _now: Stamp, _predictions: Arc<Predictions>, _sinks: &mut Sinks<'_>) -> Flow {
        Flow::Continue
    }
    /// A behavior output became visible.
    fn on_decision(&mut self, _now: Stamp, _output: BehaviorOutput, _sinks: &mut Sinks<'_>) -> Flow {
        Flow::Continue
    }
    /// A plan became visible; `step_us` is the wall time its step took.
    fn on_plan(&mut self, now: Stamp, plan: Self::Plan, step_us: f64, sinks: &mut Sinks<'_>) -> Flow;

    /// Offers the stages their inputs (each `Inlets` method submits only on the stage's tick
    /// and when it is idle, and builds the input only then).
    fn submit(&mut self, now: Stamp, inlets: &mut Inlets<'_, Self::PlanInput, Self::Plan>);
    /// Moves the world one tick and records what happened.
    fn advance(&mut self, tick: u64, sinks: &mut Sinks<'_>) -> Flow;
    /// Fills in the kind's part of the report at the end of the run (the loop fills in the
    /// simulated and wall time and the stage statistics).
    fn finish(self, ending: &super::Ending, report: &mut Report);
}

/// The stages of a run; a kind of run leaves out those it does not use.
pub struct Stages<PI, PO> {
    /// Localization.
    pub localization: Option<BoxedStage<LocalizationInput, LocalizationOutput>>,
    /// Prediction.
    pub prediction: Option<BoxedStage<ObjectList, Arc<Predictions>>>,
    /// Behavior.
    pub behavior: Option<BoxedStage<BehaviorStageInput, BehaviorOutput>>,
    /// Trajectory (the planner of the kind of run).
    pub trajectory: Option<BoxedStage<PI, PO>>,
}

impl<PI: Send + 'static, PO: Send + 'static> Stages<PI, PO> {
    /// No stages yet.
    #[must_use]
    pub fn none() -> Self {
        Self { localization: None, prediction: None, behavior: None, trajectory: None }
    }

    /// With a localization stage whose output converts into the runtime's.
    #[must_use]
    pub fn localization<S>(mut self, stage: S) -> Self
    where
        S: Stage<Input = LocalizationInput>,
        S::Output: Into<LocalizationOutput>,
    {
        self.localization = Some(Box::new(Converted(stage, std::marker::PhantomData)));
        self
    }

    /// With a prediction stage.
    #[must_use]
    pub fn prediction<S: Stage<Input = ObjectList, Output = Arc<Predictions>>>(mut self, stage: S) -> Self {
        self.prediction = Some(Box::new(stage));
        self
    }

    /// With a behavior stage whose output converts into the runtime's.
    #[must_use]
    pub fn behavior<S>(mut self, stage: S) -> Self
    where
        S: Stage<Input = BehaviorStageInput>,
        S::Output: Into<BehaviorOutput>,
    {
        self.behavior = Some(Box::new(Converted(stage, std::marker::PhantomData)));
        self
    }

    /// With a trajectory stage.
    #[must_use]
    pub fn trajectory<S: Stage<Input = PI, Output = PO>>(mut self, stage: S) -> Self {
        self.trajectory = Some(Box::new(stage));
        self
    }
}

/// A stage whose output is converted into the runtime's type `O`.
struct Converted<S, O>(S, std::marker::PhantomData<fn() -> O>);

impl<S: Stage, O: Send + 'static> Stage for Converted<S, O>
where
    S::Output: Into<O>,
{
    type Input = S::Input;
    type Output = O;
    fn step(&mut self, input: S::Input) -> O {
        self.0.step(input).into()
    }
}

/// The stages' input side for one tick, lent to [`Drive::submit`].
pub struct Inlets<'a, PI: Send + 'static, PO: Send + 'static> {
    now: Stamp,
    threads: &'a mut Threads<PI, PO>,
    stats: &'a mut [StageStats; 4],
    ages_ms: &'a mut [f64; 4],
    fault: Option<StageFault>,
}

impl<'a, PI: Send + 'static, PO: Send + 'static> Inlets<'a, PI, PO> {
    pub(super) fn new(
        now: Stamp,
        threads: &'a mut Threads<PI, PO>,
        stats: &'a mut [StageStats; 4],
        ages_ms: &'a mut [f64; 4],
    ) -> Self {
        Self { now, threads, stats, ages_ms, fault: None }
    }

    /// The first fault of a submit this tick (the stage's thread is gone).
    pub(super) fn fault(&self) -> Option<&StageFault> {
        self.fault.as_ref()
    }

    /// Offers localization the input `make` builds; `age` is how old its newest data is.
    pub fn localization(&mut self, age: Duration, make: impl FnOnce() -> LocalizationInput) {
        offer(
            self.now,
            &mut self.threads.localization,
            &mut self.stats[0],
            &mut self.ages_ms[0],
            &mut self.fault,
            age,
            make,
        );
    }

    /// Offers prediction the object list `make` builds.
    pub fn prediction(&mut self, age: Duration, make: impl FnOnce() -> ObjectList) {
        offer(
            self.now,
            &mut self.threads.prediction,
            &mut self.stats[1],
            &mut self.ages_ms[1],
            &mut self.fault,
            age,
            make,
        );
    }

    /// Offers behavior the input `make` builds.
    pub fn behavior(&mut self, age: Duration, make: impl FnOnce() -> BehaviorStageInput) {
        offer(
            self.now,
            &mut self.threads.behavior,
            &mut self.stats[2],
            &mut self.ages_ms[2],
            &mut self.fault,
            age,
            make,
        );
    }

    /// Offers the trajectory stage the input `make` builds.
    pub fn trajectory(&mut self, age: Duration, make: impl FnOnce() -> PI) {
        offer(
            self.now,
            &mut self.threads.trajectory,
            &mut self.stats[3],
            &mut self.ages_ms[3],
            &mut self.fault,
            age,
            make,
        );
    }
}

/// Submits `make()` to `thread` if it is the stage's tick and the stage is idle (a busy stage
/// skips the tick, counted in `stats`); nothing after a fault.
fn offer<S: Stage>(
    now: Stamp,
    thread: &mut Option<StageThread<S>>,
    stats: &mut StageStats,
    age_ms: &mut f64,
    fault: &mut Option<StageFault>,
    age: Duration,
    make: impl FnOnce() -> S::Input,
) {
    let Some(thread) = thread.as_mut() else { return };
    if fault.is_some() || !thread.is_tick(now) {
        return;
    }
    if thread.is_busy() {
        stats.skipped_ticks += 1;
        return;
    }
    *age_ms = age.as_secs_f64() * 1000.0;
    stats.input_age_ms.record(*age_ms);
    if let Err(error) = thread.submit(now, make()) {
        *fault = Some(error);
    }
}
