//! MPI ranks as an [`Evaluator`], and a run shared by every rank (the
//! `mpi` feature: rsmpi over the system's MPI library).
//!
//! Only the main thread of each rank calls MPI (`MPI_THREAD_FUNNELED`); the
//! rank's rayon pool runs its share of the work items. Per generation the
//! ranks exchange one byte each (whether any was cancelled, an allreduce)
//! and then every rank's encoded outcomes (an allgather). A rank that dies
//! makes the MPI library end the job (its default error handler aborts the
//! others, and `mpiexec` reports which rank failed); `--resume` continues
//! from the last checkpoint with any number of ranks.

use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use anyhow::{Result, bail};
use mpi::collective::SystemOperation;
use mpi::datatype::PartitionMut;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::{Count, Threading};

use super::{Bundle, share};
use crate::es::checkpoint::{Reader, Writer};
use crate::es::evaluator::{Evaluator, Threads};
use crate::es::method::{Generation, Method};
use crate::es::work::{Outcome, WorkItem};
use crate::hash::Fingerprint;
use crate::train::Run;

/// `shes train --mpi` on every rank: rank 0 opens or creates the run of
/// `start` and shares it (after the ranks agree on the bits, so nothing is
/// written on a mismatch); each rank trains its share of every generation
/// on `session.threads` threads.
pub fn train(
    start: crate::train::session::Start,
    session: &crate::train::session::Session,
    cancel: &Arc<AtomicBool>,
) -> Result<(crate::train::Outcome, std::path::PathBuf)> {
    use crate::train::session;
    // Checked before a run folder is made.
    let threads = crate::es::evaluator::thread_pool(session.threads)?.current_num_threads();
    let mpi = Mpi::init()?;
    let quiet = session.quiet;
    // Before rank 0 writes anything.
    // (A rank whose fingerprint override is malformed takes part as 0.)
    let bits = crate::train::bits::both();
    mpi.agree_on_bits(bits.as_ref().map_or(Fingerprint(0), |b| *b))?;
    bits?;
    let made = (mpi.rank() == 0).then(|| session::open(start, cancel));
    let mut run = mpi.share_run(made, cancel.clone())?;
    // MPI is called from this (the main) thread only: the rank's threads
    // are the global pool, which every parallel loop of the step uses.
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .map_err(|e| anyhow::anyhow!("cannot start the rank's threads: {e}"))?;
    let rank_quiet = quiet || mpi.rank() != 0;
    session::announce(&run, threads, Some(mpi.ranks()), rank_quiet);
    let noise = session::noise_table(&run, rank_quiet);
    let evaluator = mpi.evaluator();
    let outcome = run.train_until(session.generations, &noise, &evaluator, quiet)?;
    let t = evaluator.traffic();
    if !quiet && mpi.rank() == 0 && t.generations > 0 {
        let per = |x: f64| x / t.generations as f64;
        eprintln!(
            "MPI, per generation: {:.1} kB of outcomes gathered to every rank ({:.1} kB from rank 0), \
             {:.2} ms in the gather, {:.0} ms waiting for the slowest rank",
            per(t.bytes_gathered as f64) / 1e3,
            per(t.bytes_sent as f64) / 1e3,
            per(t.gather_s) * 1e3,
            per(t.wait_s) * 1e3
        );
    }
    Ok((outcome, run.dir))
}

/// MPI, initialised; finalised when dropped.
pub struct Mpi {
    _universe: mpi::environment::Universe,
    world: SimpleCommunicator,
}

impl Mpi {
    pub fn init() -> Result<Mpi> {
        let Some((universe, threading)) = mpi::initialize_with_threading(Threading::Funneled)
        else {
            bail!("MPI is already initialised");
        };
        if threading < Threading::Funneled {
            bail!("the MPI library offers {threading:?} threading; shes needs Funneled");
        }
        let world = universe.world();
        Ok(Mpi {
            _universe: universe,
            world,
        })
    }

    pub fn rank(&self) -> usize {
        self.world.rank() as usize
    }

    pub fn ranks(&self) -> usize {
        self.world.size() as usize
    }

    /// Checks that every rank computes `bits` (the same build on the same
    /// kind of machine) before rank 0 opens or makes the run: otherwise
    /// every rank stops, naming the smallest and largest fingerprints.
    pub fn agree_on_bits(&self, bits: Fingerprint) -> Result<()> {
        let (mut low, mut high) = (0u64, 0u64);
        self.world
            .all_reduce_into(&bits.0, &mut low, SystemOperation::min());
        self.world
            .all_reduce_into(&bits.0, &mut high, SystemOperation::max());
        if low != high {
            bail!(
                "the ranks compute different bits fingerprints ({} and {}, this one {bits}): \
                 run every rank with the same build on the same kind of machine",
                Fingerprint(low),
                Fingerprint(high)
            );
        }
        Ok(())
    }

    /// Every rank's copy of the run rank 0 made (`made` on rank 0; ignored
    /// elsewhere). If rank 0 failed, every rank returns an error (rank 0's
    /// own).
    pub fn share_run(&self, made: Option<Result<Run>>, cancel: Arc<AtomicBool>) -> Result<Run> {
        let root = self.world.process_at_rank(0);
        if self.rank() == 0 {
            let run = made.expect("rank 0 makes the run");
            let bytes = run
                .as_ref()
                .map_or_else(|_| Vec::new(), |r| Bundle::of(r).encode());
            let mut len = bytes.len() as u64;
            root.broadcast_into(&mut len);
            let mut bytes = bytes;
            if len > 0 {
                root.broadcast_into(&mut bytes[..]);
            } else {
                return run;
            }
            let run = run?;
            self.all_followed(true)?;
            return Ok(run);
        }
        let mut len = 0u64;
        root.broadcast_into(&mut len);
        if len == 0 {
            bail!("rank 0 could not start the run (its error is above)");
        }
        let mut bytes = vec![0u8; len as usize];
        root.broadcast_into(&mut bytes[..]);
        let run = Bundle::decode(&bytes)
            .map_err(anyhow::Error::from)
            .and_then(|b| b.into_run(cancel));
        self.all_followed(run.is_ok())?;
        run
    }

    /// Whether every rank could build the run rank 0 shared (a rank on
    /// other bits cannot): all ranks learn it together, so that none waits
    /// in a generation for a rank that has stopped.
    fn all_followed(&self, ok: bool) -> Result<()> {
        let mut all = 0u8;
        self.world
            .all_reduce_into(&u8::from(ok), &mut all, SystemOperation::min());
        if all == 0 && ok {
            bail!("a rank could not follow the run (its error is above); every rank stops");
        }
        Ok(())
    }

    /// The evaluator over every rank, each on its current rayon pool.
    pub fn evaluator(&self) -> MpiEvaluator<'_> {
        MpiEvaluator {
            world: &self.world,
            local: Threads::default(),
            traffic: Mutex::new(Traffic::default()),
        }
    }
}

/// Each rank runs its [`share`] of the items on its threads; the outcomes
/// are gathered in rank order, which is item order.
pub struct MpiEvaluator<'a> {
    world: &'a SimpleCommunicator,
    local: Threads,
    traffic: Mutex<Traffic>,
}

/// What this rank's exchanges cost so far.
#[derive(Clone, Copy, Debug, Default)]
pub struct Traffic {
    pub generations: u64,
    /// Bytes of encoded outcomes this rank sent, and all ranks' together
    /// (what every rank received).
    pub bytes_sent: u64,
    pub bytes_gathered: u64,
    /// Seconds in the cancellation allreduce, which waits for the slowest
    /// rank to finish its share, and in the outcome allgather after it
    /// (the ranks in step: the exchange itself).
    pub wait_s: f64,
    pub gather_s: f64,
}

impl MpiEvaluator<'_> {
    pub fn traffic(&self) -> Traffic {
        *self.traffic.lock().expect("not poisoned")
    }
}

impl Evaluator for MpiEvaluator<'_> {
    fn evaluate(
        &self,
        method: &dyn Method,
        generation: &Generation,
        items: &[WorkItem],
        cancel: &AtomicBool,
    ) -> Option<Vec<Outcome>> {
        let (rank, ranks) = (self.world.rank() as usize, self.world.size() as usize);
        let mine = share(items.len(), ranks, rank);
        let local = self
            .local
            .evaluate(method, generation, &items[mine], cancel);
        // Every rank learns whether any was cancelled (a signal reaches the
        // ranks at different moments), so that all stop at the same
        // generation.
        let stopped = u8::from(local.is_none() || cancel.load(Ordering::Relaxed));
        let mut any_stopped = 0u8;
        let waited = Instant::now();
        self.world
            .all_reduce_into(&stopped, &mut any_stopped, SystemOperation::max());
        let wait_s = waited.elapsed().as_secs_f64();
        if any_stopped != 0 {
            cancel.store(true, Ordering::Relaxed);
            return None;
        }
        let mut w = Writer::default();
        for o in local.expect("not cancelled") {
            o.encode(&mut w);
        }
        let send = w.bytes;
        let gathered = Instant::now();
        let mut counts: Vec<Count> = vec![0; ranks];
        self.world
            .all_gather_into(&(send.len() as Count), &mut counts[..]);
        let displs: Vec<Count> = counts
            .iter()
            .scan(0, |at, &n| {
                let start = *at;
                *at += n;
                Some(start)
            })
            .collect();
        let total = counts.iter().map(|&n| n as usize).sum();
        let mut received = vec![0u8; total];
        {
            let mut partition = PartitionMut::new(&mut received[..], &counts[..], &displs[..]);
            self.world
                .all_gather_varcount_into(&send[..], &mut partition);
        }
        let mut t = self.traffic.lock().expect("not poisoned");
        t.generations += 1;
        t.bytes_sent += send.len() as u64;
        t.bytes_gathered += total as u64;
        t.wait_s += wait_s;
        t.gather_s += gathered.elapsed().as_secs_f64();
        drop(t);
        let mut r = Reader::new(&received, "outcomes gathered from the ranks");
        let outcomes: Result<Vec<Outcome>, _> =
            (0..items.len()).map(|_| Outcome::decode(&mut r)).collect();
        match outcomes {
            Ok(o) if r.is_done() => Some(o),
            // Every rank runs the same build: garbage here is a bug, and
            // ranks that disagreed on the state would diverge silently.
            _ => self.world.abort(70),
        }
    }

    fn items_done(&self) -> &AtomicU64 {
        self.local.items_done()
    }
}
