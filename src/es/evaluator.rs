//! Evaluators map a generation's work items to their outcomes, in item
//! order, and can be cancelled. [`Threads`] runs them on the current rayon
//! pool; `crate::cluster` spreads them over MPI ranks.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use rayon::prelude::*;

use super::method::{Generation, Method, Metrics};
use super::noise::NoiseTable;
use super::strategy::EsState;
use super::work::{Outcome, WorkItem};

pub trait Evaluator {
    /// The outcome of every item, in order; `None` if `cancel` was raised
    /// meanwhile (here or, for a distributed evaluator, anywhere).
    fn evaluate(
        &self,
        method: &dyn Method,
        generation: &Generation,
        items: &[WorkItem],
        cancel: &AtomicBool,
    ) -> Option<Vec<Outcome>>;

    /// Counts the items of the generation under way finished so far (for
    /// progress, read from another thread while [`Evaluator::evaluate`]
    /// runs; a distributed evaluator counts its own share).
    fn items_done(&self) -> &AtomicU64;
}

/// A pool of `threads` worker threads (default: one per core), for
/// [`Threads`] to run on under `pool.install`.
pub fn thread_pool(threads: Option<usize>) -> anyhow::Result<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        anyhow::ensure!(n >= 1, "--threads must be at least 1");
        b = b.num_threads(n);
    }
    Ok(b.build()?)
}

/// The current rayon pool; each thread keeps one worker (its env, its
/// buffers) for the items it takes.
#[derive(Default)]
pub struct Threads {
    done: AtomicU64,
}

impl Evaluator for Threads {
    fn evaluate(
        &self,
        method: &dyn Method,
        generation: &Generation,
        items: &[WorkItem],
        cancel: &AtomicBool,
    ) -> Option<Vec<Outcome>> {
        self.done.store(0, Ordering::Relaxed);
        let outcomes: Vec<Option<Outcome>> = items
            .par_iter()
            .map_init(
                || method.worker(),
                |worker, item| {
                    if cancel.load(Ordering::Relaxed) {
                        return None;
                    }
                    let outcome = worker.run(generation, item, cancel);
                    self.done.fetch_add(1, Ordering::Relaxed);
                    outcome
                },
            )
            .collect();
        outcomes.into_iter().collect()
    }

    fn items_done(&self) -> &AtomicU64 {
        &self.done
    }
}

/// One generation: work, evaluate, fold; `None` if cancelled.
pub fn step(
    method: &dyn Method,
    evaluator: &dyn Evaluator,
    state: &[EsState],
    noise: &NoiseTable,
    cancel: &AtomicBool,
) -> Option<(Vec<EsState>, Metrics)> {
    let items = method.work(state, noise);
    let generation = Generation::new(state, noise);
    let outcomes = evaluator.evaluate(method, &generation, &items, cancel)?;
    Some(method.fold(state, noise, &items, &outcomes))
}
