//! `shes sweep`: multi-seed experiments over the library's
//! [`crate::train::sweep`].

use std::io::Write as _;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Result;

use super::{Interrupted, pool, stop_on_signals};
use crate::train::NewBits;
use crate::train::sweep::{self, RunOptions, Sweep, SweepOutcome};

#[derive(clap::Subcommand, Debug)]
pub enum SweepCommand {
    /// Create or resume every run of a sweep file (DIR/SETTING/seed-S/,
    /// each a normal run folder), always advancing the run furthest behind
    /// (by share done) by one generation, until all reach their
    /// `generations`. Mark generations are kept as
    /// checkpoints/gen-NNNNNN.ckpt, latest.ckpt always.
    Run(RunArgs),
    /// Evaluate every mark checkpoint the runs reached (cached as
    /// RUN/eval-gen-NNNNNN.json) and write DIR/report.md (mean ± standard
    /// error over seeds, each seed, falls) and DIR/<metric>.svg.
    Report(ReportArgs),
}

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// The sweep file (TOML: name, generations, marks, seeds, eval_episodes,
    /// eval_seed, [setting.NAME] tables of config = FILE, set = { ... } and
    /// optionally the setting's own generations and marks).
    file: PathBuf,
    /// Where the runs go [default: runs/<name>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Stop at the first generation boundary after M minutes (decimals
    /// allowed); run again to go on.
    #[arg(long, value_name = "M")]
    minutes: Option<f64>,
    /// Worker threads [default: all cores]; the results are the same.
    #[arg(long)]
    threads: Option<usize>,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
    /// Resume runs trained on other bits (another physics or arithmetic)
    /// anyway, recording the switch in each run's provenance.toml and
    /// metrics.jsonl; without it such a run is an error and nothing runs.
    #[arg(long)]
    accept_new_bits: bool,
}

#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// The sweep file.
    file: PathBuf,
    /// Where the runs are [default: runs/<name>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads for the evaluations [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
}

pub fn run(command: SweepCommand) -> Result<()> {
    match command {
        SweepCommand::Run(args) => train(args),
        SweepCommand::Report(args) => report(args),
    }
}

fn train(args: RunArgs) -> Result<()> {
    if let Some(m) = args.minutes {
        anyhow::ensure!(
            m.is_finite() && m >= 0.0,
            "--minutes must be a number of minutes ≥ 0"
        );
    }
    let sweep = Sweep::load(&args.file)?;
    let out = args.out.unwrap_or_else(|| sweep.default_out());
    let pool = pool(args.threads)?;
    let cancel = Arc::new(AtomicBool::new(false));
    let terminated = Arc::new(AtomicBool::new(false));
    stop_on_signals(&cancel, &terminated)?;
    let options = RunOptions {
        minutes: args.minutes,
        quiet: args.quiet,
        new_bits: NewBits::accepted_if(args.accept_new_bits),
    };
    let outcome = pool.install(|| sweep::run(&sweep, &out, &options, cancel))?;
    let said = match outcome {
        SweepOutcome::Finished => "every run is at its last generation",
        SweepOutcome::OutOfTime => "time is up; run it again to go on",
        SweepOutcome::Interrupted => "interrupted; run it again to go on",
    };
    if !args.quiet {
        eprintln!("sweep {}: {said} ({})", sweep.name, out.display());
    }
    match outcome {
        SweepOutcome::Interrupted => Err(Interrupted {
            exit_code: if terminated.load(Ordering::SeqCst) {
                143
            } else {
                130
            },
        }
        .into()),
        _ => Ok(()),
    }
}

fn report(args: ReportArgs) -> Result<()> {
    let sweep = Sweep::load(&args.file)?;
    let out = args.out.unwrap_or_else(|| sweep.default_out());
    anyhow::ensure!(
        out.is_dir(),
        "{} holds no runs of {} (run `shes sweep run` first, or give --out)",
        out.display(),
        args.file.display()
    );
    let (text, _) = pool(args.threads)?.install(|| sweep::report(&sweep, &out))?;
    write!(std::io::stdout(), "{text}")?;
    eprintln!("wrote {}", out.join("report.md").display());
    Ok(())
}
