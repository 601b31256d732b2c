//! `shes train`: the command line over [`crate::train`]'s runs.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Result, bail};

use super::{DEFAULT_GENERATIONS, Interrupted, RobotArgs, scene_help, stop_on_signals};
use crate::hrl::ControllerKind;
use crate::train::session::{Session, Start};
use crate::train::{MethodKind, NewBits, Outcome, TrainConfig};

/// `shes train`'s flags.
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    #[arg(long, help = scene_help("gather"))]
    scene: Option<String>,
    /// shes or es (the flat baseline) [default: shes].
    #[arg(long, value_enum)]
    method: Option<MethodKind>,
    /// direct (an (x, y) goal) or onehot (one output per direction) [default: direct].
    #[arg(long, value_enum)]
    controller: Option<ControllerKind>,
    /// A TOML file of config keys (any subset).
    #[arg(long)]
    config: Option<PathBuf>,
    /// key=value, repeatable (keys as in RUN/config.toml).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Start the primitive (SHES) or the policy (flat ES, to fine-tune a
    /// walker) from this checkpoint's walker (a Flagrun ES run's policy, or
    /// a SHES run's primitive), with its observation statistics.
    #[arg(long, value_name = "CKPT")]
    init_primitive: Option<PathBuf>,
    /// Generation to train up to (a total; with --resume, the total to
    /// reach). 0 on a new run writes its untrained start as
    /// checkpoints/latest.ckpt (to evaluate or draw a baseline).
    #[arg(long, default_value_t = DEFAULT_GENERATIONS)]
    generations: u64,
    /// Worker threads [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// The run's seed (initial parameters, noise indices, episodes) [default: 0].
    #[arg(long)]
    seed: Option<u64>,
    /// Run folder [default: runs/<scene>-<method>-<UTC time>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the run in this folder (its saved config).
    #[arg(long)]
    resume: Option<PathBuf>,
    /// With --resume: go on even if this build's bits fingerprint differs
    /// from the run's (its physics or arithmetic changed); the switch is
    /// recorded in RUN/provenance.toml and metrics.jsonl.
    #[arg(long, requires = "resume")]
    accept_new_bits: bool,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
    /// Spread each generation over the MPI ranks of `mpiexec -n R shes
    /// train --mpi ...` (R ranks x --threads each; the same bytes as one
    /// process). Needs a build with `--features mpi`.
    #[arg(long)]
    mpi: bool,
    #[command(flatten)]
    robot: RobotArgs,
}

pub fn train(args: TrainArgs) -> Result<()> {
    let cancel = Arc::new(AtomicBool::new(false));
    let terminated = Arc::new(AtomicBool::new(false));
    stop_on_signals(&cancel, &terminated)?;
    let session = Session {
        generations: args.generations,
        threads: args.threads,
        quiet: args.quiet,
    };
    let mpi = args.mpi;
    let start = start(args)?;
    let (outcome, _) = match mpi {
        true => over_mpi(start, &session, &cancel)?,
        false => crate::train::session::train(start, &session, &cancel)?,
    };
    match outcome {
        Outcome::Finished => Ok(()),
        Outcome::Interrupted => Err(Interrupted {
            exit_code: if terminated.load(Ordering::SeqCst) {
                143
            } else {
                130
            },
        }
        .into()),
    }
}

#[cfg(feature = "mpi")]
fn over_mpi(
    start: Start,
    session: &Session,
    cancel: &Arc<AtomicBool>,
) -> Result<(Outcome, PathBuf)> {
    crate::cluster::mpi::train(start, session, cancel)
}

#[cfg(not(feature = "mpi"))]
fn over_mpi(_: Start, _: &Session, _: &Arc<AtomicBool>) -> Result<(Outcome, PathBuf)> {
    bail!(
        "--mpi: this shes was built without MPI; build it with `cargo build --release --features mpi` \
         (needs an MPI library and libclang, see README)"
    )
}

/// Where `args` start: `--resume`'s folder, or a new run of the config the
/// flags resolve (config file, named flags, then each `--set`).
fn start(args: TrainArgs) -> Result<Start> {
    let TrainArgs {
        scene,
        method,
        controller,
        config: config_file,
        sets,
        init_primitive,
        seed,
        out,
        resume,
        accept_new_bits,
        robot,
        ..
    } = args;
    let robot = robot.given()?;
    if let Some(dir) = resume {
        let changed: Vec<&str> = [
            ("--scene", scene.is_some()),
            ("--method", method.is_some()),
            ("--controller", controller.is_some()),
            ("--config", config_file.is_some()),
            ("--set", !sets.is_empty()),
            ("--init-primitive", init_primitive.is_some()),
            ("--seed", seed.is_some()),
            ("--out", out.is_some()),
        ]
        .into_iter()
        .filter_map(|(flag, given)| given.then_some(flag))
        .collect();
        if !changed.is_empty() {
            bail!(
                "--resume continues a run with its saved config: {} cannot be given with it (only --generations, --threads, --quiet, --mpi, --accept-new-bits)",
                changed.join(", ")
            );
        }
        return Ok(Start::Resume {
            dir,
            robot,
            new_bits: NewBits::accepted_if(accept_new_bits),
        });
    }
    let mut config = match &config_file {
        Some(path) => {
            let text = crate::fsutil::read_text(path)?;
            TrainConfig::from_file(&text, &path.display().to_string())?
        }
        None => TrainConfig::default(),
    };
    if let Some(s) = scene {
        config.scene = s;
    }
    if let Some(m) = method {
        config.method = m;
    }
    if let Some(c) = controller {
        config.controller = c;
    }
    if let Some(s) = seed {
        config.seed = s;
    }
    for s in &sets {
        config.set(s)?;
    }
    if let Some(p) = init_primitive {
        config.init_primitive = Some(p.display().to_string());
    }
    Ok(Start::New {
        config,
        dir: out,
        robot,
    })
}
