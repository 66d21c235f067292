//! A stage running on its own named thread, driven on the simulated clock: the runtime submits an
//! input at the stage's tick and collects the output when its modelled latency has passed.
//!
//! Channels are bounded (capacity 1): the runtime never submits while an output is pending, so a
//! slow stage skips ticks instead of queueing work. A stage that panics disconnects its channel,
//! which [`StageThread::collect`] reports with the stage's name; a stage that takes longer than
//! the stall timeout is reported as stalled and the run goes on with its last output.

use common::time::{Duration, Stamp};
use crossbeam_channel::{Receiver, RecvTimeoutError, Sender, bounded};
use std::thread::JoinHandle;

/// A pure stage step, as every stage crate exposes it.
pub trait Stage: Send + 'static {
    /// What one step consumes.
    type Input: Send + 'static;
    /// What one step produces.
    type Output: Send + 'static;
    /// One step.
    fn step(&mut self, input: Self::Input) -> Self::Output;
}

impl<S: Stage + ?Sized> Stage for Box<S> {
    type Input = S::Input;
    type Output = S::Output;
    fn step(&mut self, input: S::Input) -> S::Output {
        (**self).step(input)
    }
}

/// How a collect ended when it did not produce an output.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum StageFault {
    /// The stage's thread panicked (its channel disconnected).
    #[error("stage '{0}' panicked")]
    Panicked(&'static str),
    /// The stage did not answer within the stall timeout.
    #[error("stage '{0}' stalled")]
    Stalled(&'static str),
}

/// One output with the wall time its step took.
#[derive(Debug)]
pub struct Collected<O> {
    /// The stage's output.
    pub output: O,
    /// Wall-clock compute time of the step, microseconds.
    pub step_us: f64,
}

/// A stage thread and its two channels.
pub struct StageThread<S: Stage> {
    name: &'static str,
    inputs: Option<Sender<S::Input>>,
    outputs: Receiver<Collected<S::Output>>,
    handle: Option<JoinHandle<()>>,
    /// Period between ticks.
    pub period: Duration,
    /// Modelled latency before an output becomes visible.
    pub latency: Duration,
    /// When the output of the submitted input is due, if one is pending.
    pub due: Option<Stamp>,
    stalled: bool,
}

impl<S: Stage> StageThread<S> {
    /// Starts the stage on a thread named after it.
    pub fn spawn(name: &'static str, mut stage: S, period: Duration, latency: Duration) -> std::io::Result<Self> {
        let (input_tx, input_rx) = bounded::<S::Input>(1);
        let (output_tx, output_rx) = bounded::<Collected<S::Output>>(1);
        let handle = std::thread::Builder::new().name(name.to_owned()).spawn(move || {
            while let Ok(input) = input_rx.recv() {
                let _span = tracing::debug_span!("step", stage = name).entered();
                let (output, step_us) = timed(|| stage.step(input));
                if output_tx.send(Collected { output, step_us }).is_err() {
                    break;
                }
            }
        })?;
        Ok(Self {
            name,
            inputs: Some(input_tx),
            outputs: output_rx,
            handle: Some(handle),
            period,
            latency,
            due: None,
            stalled: false,
        })
    }

    /// The stage's name.
    #[must_use]
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// True when `now` is one of the stage's ticks.
    #[must_use]
    pub fn is_tick(&self, now: Stamp) -> bool {
        self.period.nanos > 0 && now.nanos % self.period.nanos == 0
    }

    /// True when an output is pending (the stage is busy) or the stage stalled.
    #[must_use]
    pub fn is_busy(&self) -> bool {
        self.due.is_some() || self.stalled
    }

    /// Sends an input stamped `now`; its output is due at `now + latency`.
    pub fn submit(&mut self, now: Stamp, input: S::Input) -> Result<(), StageFault> {
        let sender = self.inputs.as_ref().ok_or(StageFault::Panicked(self.name))?;
        sender.send(input).map_err(|_| StageFault::Panicked(self.name))?;
        self.due = Some(now + self.latency);
        Ok(())
    }

    /// Blocks for the pending output (up to `stall_timeout` of wall time).
    pub fn collect(&mut self, stall_timeout: std::time::Duration) -> Result<Collected<S::Output>, StageFault> {
        match self.outputs.recv_timeout(stall_timeout) {
            Ok(collected) => {
                self.due = None;
                self.stalled = false;
                Ok(collected)
            }
            Err(RecvTimeoutError::Timeout) => {
                self.due = None;
                self.stalled = true;
                Err(StageFault::Stalled(self.name))
            }
            Err(RecvTimeoutError::Disconnected) => Err(StageFault::Panicked(self.name)),
        }
    }

    /// Takes the output if it is ready, without blocking (the wall-clock mode's latest-value read).
    pub fn try_collect(&mut self) -> Result<Option<Collected<S::Output>>, StageFault> {
        match self.outputs.try_recv() {
            Ok(collected) => {
                self.due = None;
                self.stalled = false;
                Ok(Some(collected))
            }
            Err(crossbeam_channel::TryRecvError::Empty) => Ok(None),
            Err(crossbeam_channel::TryRecvError::Disconnected) => Err(StageFault::Panicked(self.name)),
        }
    }

    /// Picks up the output of a stalled stage if it has arrived since (without blocking).
    pub fn try_recover(&mut self) -> Option<Collected<S::Output>> {
        if !self.stalled {
            return None;
        }
        let collected = self.outputs.try_recv().ok()?;
        self.stalled = false;
        Some(collected)
    }
}

impl<S: Stage> Drop for StageThread<S> {
    fn drop(&mut self) {
        // Closing the input channel ends the thread's loop. A stalled thread is left to finish on
        // its own rather than blocking shutdown.
        self.inputs.take();
        if let Some(handle) = self.handle.take()
            && !self.stalled
        {
            let _ = handle.join();
        }
    }
}

#[expect(clippy::disallowed_methods, reason = "the pipeline measures real step times")]
fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let start = std::time::Instant::now();
    let value = f();
    (value, start.elapsed().as_secs_f64() * 1e6)
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Doubler;
    impl Stage for Doubler {
        type Input = u64;
        type Output = u64;
        fn step(&mut self, input: u64) -> u64 {
            input * 2
        }
    }

    struct Panicker;
    impl Stage for Panicker {
        type Input = u64;
        type Output = u64;
        fn step(&mut self, input: u64) -> u64 {
            assert!(input < 3, "deliberate test panic");
            input
        }
    }

    struct Sleeper;
    impl Stage for Sleeper {
        type Input = u64;
        type Output = u64;
        fn step(&mut self, input: u64) -> u64 {
            std::thread::sleep(std::time::Duration::from_millis(300));
            input
        }
    }

    const TIMEOUT: std::time::Duration = std::time::Duration::from_secs(5);

    #[test]
    fn outputs_come_back_in_order_with_their_due_time() {
        let mut stage =
            StageThread::spawn("doubler", Doubler, Duration::from_millis(100), Duration::from_millis(40)).unwrap();
        assert!(stage.is_tick(Stamp::from_nanos(200_000_000)) && !stage.is_tick(Stamp::from_nanos(20_000_000)));
        for i in 0..5 {
            let now = Stamp::from_nanos(i * 100_000_000);
            stage.submit(now, i as u64).unwrap();
            assert_eq!(stage.due, Some(now + Duration::from_millis(40)));
            assert!(stage.is_busy());
            assert_eq!(stage.collect(TIMEOUT).unwrap().output, 2 * i as u64);
        }
    }

    #[test]
    fn a_panicking_stage_is_named() {
        let mut stage = StageThread::spawn("panicker", Panicker, Duration::from_millis(100), Duration::ZERO).unwrap();
        stage.submit(Stamp::ZERO, 1).unwrap();
        assert!(stage.collect(TIMEOUT).is_ok());
        stage.submit(Stamp::ZERO, 5).unwrap();
        assert_eq!(stage.collect(TIMEOUT).unwrap_err(), StageFault::Panicked("panicker"));
        assert!(stage.submit(Stamp::ZERO, 1).is_err());
    }

    #[test]
    fn a_stalled_stage_is_reported_and_recovers() {
        let mut stage = StageThread::spawn("sleeper", Sleeper, Duration::from_millis(100), Duration::ZERO).unwrap();
        stage.submit(Stamp::ZERO, 7).unwrap();
        assert_eq!(stage.collect(std::time::Duration::from_millis(10)).unwrap_err(), StageFault::Stalled("sleeper"));
        assert!(stage.is_busy());
        std::thread::sleep(std::time::Duration::from_millis(600));
        assert_eq!(stage.try_recover().map(|c| c.output), Some(7));
        assert!(!stage.is_busy());
    }
}
