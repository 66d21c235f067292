//! The sweep's worker pool: whole runs on `jobs` named worker threads, with the results handed
//! back to the calling thread as they finish (the one other place besides the stage threads
//! where threads start, and it is here in `runtime/`). [`run_each`] is the pool over any list of
//! jobs (a CommonRoad folder sweep runs one file each); [`run_seeds`] is the seed sweep on it.

use super::{Ending, RunOptions};
use crate::scenario::LoadedScenario;
use output::report::Report;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Runs `work` on every item of `items` on `jobs` workers (named `sweep-N`) and calls
/// `on_result` on the calling thread with each item's index and result, in the order the jobs
/// finish.
pub fn run_each<T: Sync, R: Send>(
    items: &[T],
    jobs: usize,
    work: impl Fn(&T) -> R + Sync,
    mut on_result: impl FnMut(usize, R),
) {
    let next = AtomicUsize::new(0);
    let (sender, receiver) = crossbeam_channel::bounded::<(usize, R)>(jobs.max(1));
    std::thread::scope(|scope| {
        for worker in 0..jobs.max(1).min(items.len()) {
            let sender = sender.clone();
            let (next, work) = (&next, &work);
            let spawned = std::thread::Builder::new().name(format!("sweep-{worker}")).spawn_scoped(scope, move || {
                loop {
                    let index = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = items.get(index) else { break };
                    if sender.send((index, work(item))).is_err() {
                        break;
                    }
                }
            });
            if let Err(error) = spawned {
                eprintln!("error: cannot start a sweep worker: {error}");
            }
        }
        drop(sender);
        for (index, result) in receiver {
            on_result(index, result);
        }
    });
}

/// Runs `loaded` once per seed of `seeds` with the full stack on `jobs` workers and calls
/// `on_result` on the calling thread with each seed's report, in the order the runs finish; a
/// run that did not complete (it could not start, a stage failed, it was interrupted) gives
/// the reason instead.
pub fn run_seeds(
    loaded: &LoadedScenario,
    seeds: &[u64],
    jobs: usize,
    mut on_result: impl FnMut(u64, Result<Report, String>),
) {
    let work = |&seed: &u64| {
        let mut scenario = loaded.clone();
        scenario.scenario.seed = seed;
        super::stages::run_with_stack(&scenario, &RunOptions::default()).map_err(|e| e.to_string()).and_then(
            |outcome| match outcome.ending {
                Ending::Completed => Ok(outcome.report),
                other => Err(format!("{other:?}")),
            },
        )
    };
    run_each(seeds, jobs, work, |index, result| on_result(seeds[index], result));
}
