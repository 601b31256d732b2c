//! The `shes` command line: raw arguments (clap) in, one validated
//! configuration per verb, then the library call. One module per verb, each
//! its flags and its `run`; what they share is here.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Result;
use clap::{Parser, Subcommand};

use crate::sim::physics::PhysicsConfig;
use crate::sim::robot::{RobotFiles, RobotModel};

/// `println!` that hands a closed stdout (`shes eval --json | head -c 1`)
/// back as an error, where `println!` would panic; `main` exits quietly.
macro_rules! say {
    ($($arg:tt)*) => {
        writeln!(std::io::stdout(), $($arg)*)?
    };
}

mod bench;
mod compare;
mod eval;
mod export;
mod render;
mod sweep;
mod trace;
mod train;

/// The error an interrupted training run returns: `main` exits with its
/// code, 130 after Ctrl-C (SIGINT), 143 after SIGTERM (as shells report
/// them), the last completed generation checkpointed.
#[derive(Debug, thiserror::Error)]
#[error("interrupted")]
pub struct Interrupted {
    pub exit_code: u8,
}

/// SIGINT (Ctrl-C) and SIGTERM (what cluster schedulers send before a
/// kill) raise `cancel`: training stops after writing the last completed
/// generation's checkpoint. SIGTERM raises `terminated` too; a second
/// signal exits at once.
fn stop_on_signals(cancel: &Arc<AtomicBool>, terminated: &Arc<AtomicBool>) -> Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    use signal_hook::flag;
    for (signal, code) in [(SIGINT, 130), (SIGTERM, 143)] {
        // Registered first, so it sees the flag as the previous signal left it.
        flag::register_conditional_shutdown(signal, code, cancel.clone())?;
        flag::register(signal, cancel.clone())?;
    }
    flag::register(SIGTERM, terminated.clone())?;
    Ok(())
}

#[derive(Parser, Debug)]
#[command(
    name = "shes",
    version,
    about = "Scalable Hierarchical Evolution Strategies"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Where the robot comes from: the embedded Ant unless both files are given.
#[derive(clap::Args, Debug)]
struct RobotArgs {
    /// Robot URDF file (default: the built-in robots/ant.urdf).
    #[arg(long, requires = "robot_params")]
    robot_urdf: Option<PathBuf>,
    /// The robot's parameters file (default: the built-in robots/ant.toml).
    #[arg(long, requires = "robot_urdf")]
    robot_params: Option<PathBuf>,
}

impl RobotArgs {
    /// The files given, if any.
    fn given(&self) -> Result<Option<RobotFiles>> {
        Ok(match (&self.robot_urdf, &self.robot_params) {
            (Some(u), Some(p)) => Some(RobotFiles::read(u, p)?),
            _ => None,
        })
    }

    /// The robot given, or the built-in Ant.
    fn files(&self) -> Result<RobotFiles> {
        Ok(self.given()?.unwrap_or_else(RobotFiles::ant))
    }

    fn load(&self) -> Result<RobotModel> {
        Ok(self.files()?.model()?)
    }
}

use crate::train::session::DEFAULT_GENERATIONS;

#[derive(Subcommand, Debug)]
enum Command {
    /// Train SHES (or the flat S-ES baseline) into a run folder.
    Train(train::TrainArgs),
    /// Evaluate a checkpoint with the paper's protocol (no action noise).
    Eval(eval::EvalArgs),
    /// Draw a run's learning curve (RUN/learning_curve.svg).
    Plot { run: PathBuf },
    /// Draw one metric of several runs against env steps: each argument is
    /// a group of run folders joined by commas (seeds of one setting),
    /// drawn as their mean ± one standard deviation.
    Compare(compare::CompareArgs),
    /// Run open-loop controls and write the state trace (MuJoCo layout).
    Trace(trace::TraceArgs),
    /// Draw an episode top-down (SVG) or replay it in 3D (HTML): open-loop
    /// controls, or a trained checkpoint (with each goal its controller set).
    Render(render::RenderArgs),
    /// Multi-seed experiments: train every (setting, seed) of a sweep file,
    /// then report them over seeds.
    #[command(subcommand)]
    Sweep(sweep::SweepCommand),
    /// Measure throughput.
    Bench(bench::BenchArgs),
    /// Write a checkpoint's trained policies as JSON (schema `shes-policy`,
    /// version 1; `tools/run_exported.py` runs it with numpy alone).
    Export(export::ExportArgs),
}

/// `--scene`'s help: the registry's names.
fn scene_help(default: &str) -> String {
    format!(
        "A built-in scene ({}) or a scene file [default: {default}]",
        crate::env::scenes::names()
    )
}

fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    crate::es::evaluator::thread_pool(threads)
}

pub fn run() -> Result<()> {
    match Cli::parse().command {
        Command::Train(args) => train::train(args),
        Command::Eval(args) => eval::eval(args),
        Command::Plot { run } => {
            anyhow::ensure!(
                run.join("metrics.jsonl").exists(),
                "{} has no metrics.jsonl",
                run.display()
            );
            crate::train::plot::write(&run)?;
            eprintln!("wrote {}", run.join("learning_curve.svg").display());
            Ok(())
        }
        Command::Compare(args) => compare::compare(args),
        Command::Trace(args) => trace::trace_controls(args),
        Command::Render(args) => render::render_episode(args),
        Command::Bench(args) => bench::bench_verb(args),
        Command::Sweep(command) => sweep::run(command),
        Command::Export(args) => export::export(args),
    }
}

/// A physics file (`eval --physics`, `trace --physics`): [`PhysicsConfig`]
/// keys over `base`'s (the checkpoint's physics, or the default), validated;
/// errors name the file and the key.
fn read_physics(path: &Path, base: &PhysicsConfig) -> Result<PhysicsConfig> {
    let text = crate::fsutil::read_text(path)?;
    // The whole message: a type error names no key, but its snippet shows
    // the line that has it.
    let bad =
        |e: toml::de::Error| anyhow::anyhow!("{}: {}", path.display(), e.to_string().trim_end());
    let given: toml::Table = toml::from_str(&text).map_err(bad)?;
    anyhow::ensure!(
        !given.contains_key("randomize"),
        "{}: randomize: a physics file gives one physics, not a randomised one",
        path.display()
    );
    // The file's keys over `base`'s.
    let mut table = toml::Table::try_from(base).expect("a physics config serialises");
    table.extend(given);
    let config: PhysicsConfig = toml::Value::Table(table).try_into().map_err(bad)?;
    config
        .validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(config)
}
