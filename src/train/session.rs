//! One training session as a library call: a run to start or resume, the
//! generation to reach, threads, and a cancel flag. `shes train`, Python's
//! `shes.train` and MPI ranks all train through [`train`] (or, per rank,
//! [`open`] and [`announce`]).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Result;

use super::{NewBits, Outcome, Run, TrainConfig};
use crate::es::NoiseTable;
use crate::sim::robot::RobotFiles;

/// The generations a session trains to unless told: the paper's 600 M env
/// steps at 256 rollouts × 5 episodes × 500 steps.
pub const DEFAULT_GENERATIONS: u64 = 938;

/// Where a session starts.
#[allow(clippy::large_enum_variant)] // made once a session
pub enum Start {
    /// A new run of `config` in `dir` (default: [`super::default_run_dir`])
    /// with `robot` (default: the built-in Ant).
    New {
        config: TrainConfig,
        dir: Option<PathBuf>,
        robot: Option<RobotFiles>,
    },
    /// The run in `dir`, on its saved config; `robot` must be the run's if
    /// given (runs made before runs recorded their robot take it).
    Resume {
        dir: PathBuf,
        robot: Option<RobotFiles>,
        new_bits: NewBits,
    },
}

/// How far a session goes, and how it shows it.
#[derive(Clone, Debug)]
pub struct Session {
    /// The generation to reach (a total, not a count).
    pub generations: u64,
    /// Worker threads (default: one per core).
    pub threads: Option<usize>,
    /// No progress output.
    pub quiet: bool,
}

/// The run `start` names: created (nothing is written unless every check
/// passes) or opened at its latest checkpoint.
pub fn open(start: Start, cancel: &Arc<AtomicBool>) -> Result<Run> {
    match start {
        Start::New { config, dir, robot } => {
            let dir = dir.unwrap_or_else(|| super::default_run_dir(&config));
            Run::create(
                &dir,
                config,
                &robot.unwrap_or_else(RobotFiles::ant),
                cancel.clone(),
            )
        }
        Start::Resume {
            dir,
            robot,
            new_bits,
        } => Run::open(&dir, robot.as_ref(), cancel.clone(), new_bits),
    }
}

/// Trains the run `start` names until `session.generations`, or until
/// `cancel` is raised (no signal handlers of its own: the caller's raise
/// it); how it ended and the run folder.
pub fn train(
    start: Start,
    session: &Session,
    cancel: &Arc<AtomicBool>,
) -> Result<(Outcome, PathBuf)> {
    // Checked before a run folder is made.
    let pool = crate::es::evaluator::thread_pool(session.threads)?;
    let mut run = open(start, cancel)?;
    announce(&run, pool.current_num_threads(), None, session.quiet);
    let outcome = pool.install(|| {
        let noise = noise_table(&run, session.quiet);
        run.train_until(
            session.generations,
            &noise,
            &crate::es::Threads::default(),
            session.quiet,
        )
    })?;
    Ok((outcome, run.dir))
}

/// One line on what is about to train, on `threads` threads (per MPI rank,
/// with `ranks`), after what opening the run found worth saying.
pub fn announce(run: &Run, threads: usize, ranks: Option<usize>, quiet: bool) {
    if quiet {
        return;
    }
    if let Some(notice) = &run.notice {
        eprintln!("{notice}");
    }
    let (c, es) = (&run.config, &run.resolved.es);
    let plural = crate::env::scenes::plural;
    let threads = plural(threads, "thread");
    let workers = match ranks {
        None => threads,
        Some(r) => format!("{} x {threads}", plural(r, "MPI rank")),
    };
    eprintln!(
        "run {}: {} on {}, {} policies x {} episodes x {} steps, on {workers}; building the noise table ({} values, {:.1} GB)",
        run.dir.display(),
        c.method.title(),
        c.scene,
        es.population,
        es.episodes,
        run.resolved.episode_steps,
        es.noise_table_size,
        es.noise_table_size as f64 * 4e-9,
    );
}

/// The run's noise table, its build time reported.
pub fn noise_table(run: &Run, quiet: bool) -> NoiseTable {
    let built = std::time::Instant::now();
    let noise = NoiseTable::new(run.resolved.es.noise_table_size, run.resolved.es.noise_seed);
    if !quiet {
        eprintln!(
            "noise table built in {:.1} s; generation {} starts",
            built.elapsed().as_secs_f64(),
            run.generation() + 1
        );
    }
    noise
}
