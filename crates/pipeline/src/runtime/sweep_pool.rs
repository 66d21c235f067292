//! The sweep's worker pool: whole runs, one seed each, on `jobs` named worker threads, with the
//! results handed back to the calling thread as they finish (the one other place besides the
//! stage threads where threads start, and it is here in `runtime/`).

use super::{Ending, RunOptions};
use crate::output::report::Report;
use crate::scenario::LoadedScenario;
use std::sync::atomic::{AtomicUsize, Ordering};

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
    let next = AtomicUsize::new(0);
    let (sender, receiver) = crossbeam_channel::bounded::<(u64, Result<Report, String>)>(jobs.max(1));
    std::thread::scope(|scope| {
        for worker in 0..jobs.min(seeds.len()) {
            let sender = sender.clone();
            let next = &next;
            let spawned = std::thread::Builder::new().name(format!("sweep-{worker}")).spawn_scoped(scope, move || {
                loop {
                    let index = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&seed) = seeds.get(index) else { break };
                    let mut scenario = loaded.clone();
                    scenario.scenario.seed = seed;
                    let result = super::stages::run_with_stack(&scenario, &RunOptions::default())
                        .map_err(|e| e.to_string())
                        .and_then(|outcome| match outcome.ending {
                            Ending::Completed => Ok(outcome.report),
                            other => Err(format!("{other:?}")),
                        });
                    if sender.send((seed, result)).is_err() {
                        break;
                    }
                }
            });
            if let Err(error) = spawned {
                eprintln!("error: cannot start a sweep worker: {error}");
            }
        }
        drop(sender);
        for (seed, result) in receiver {
            on_result(seed, result);
        }
    });
}
