//! The `shes` command line: raw arguments (clap) in, one validated
//! configuration per verb, then the library call.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};

mod sweep;

use super::{bench, episode, render, replay, trace};
use crate::env::{Mode, Scenario};
use crate::hrl::ControllerKind;
use crate::sim::physics::{Base, PhysicsConfig};
use crate::sim::robot::{RobotFiles, RobotModel};
use crate::train::{Method, NewBits, Outcome, Run, TrainConfig, Trained, learner};

/// `println!` that hands a closed stdout (`shes eval --json | head -c 1`)
/// back as an error, where `println!` would panic; `main` exits quietly.
macro_rules! say {
    ($($arg:tt)*) => {
        writeln!(std::io::stdout(), $($arg)*)?
    };
}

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

/// The paper's 600 M env steps at 256 rollouts × 5 episodes × 500 steps.
const DEFAULT_GENERATIONS: u64 = 938;

#[derive(Subcommand, Debug)]
enum Command {
    /// Train SHES (or the flat S-ES baseline) into a run folder.
    Train(TrainArgs),
    /// Evaluate a checkpoint with the paper's protocol (no action noise).
    Eval(EvalArgs),
    /// Draw a run's learning curve (RUN/learning_curve.svg).
    Plot { run: PathBuf },
    /// Draw one metric of several runs against env steps: each argument is
    /// a group of run folders joined by commas (seeds of one setting),
    /// drawn as their mean ± one standard deviation.
    Compare(CompareArgs),
    /// Run open-loop controls and write the state trace (MuJoCo layout).
    Trace(TraceArgs),
    /// Draw an episode top-down (SVG) or replay it in 3D (HTML): open-loop
    /// controls, or a trained checkpoint (with each goal its controller set).
    Render(RenderArgs),
    /// Multi-seed experiments: train every (setting, seed) of a sweep file,
    /// then report them over seeds.
    #[command(subcommand)]
    Sweep(sweep::SweepCommand),
    /// Measure throughput.
    Bench(BenchArgs),
    /// Write a checkpoint's trained policies as JSON (schema `shes-policy`,
    /// version 1; `tools/run_exported.py` runs it with numpy alone).
    Export(ExportArgs),
}

/// `shes export`'s flags.
#[derive(clap::Args, Debug)]
struct ExportArgs {
    /// A checkpoint: RUN/checkpoints/latest.ckpt or gen-NNNNNN.ckpt.
    #[arg(long)]
    checkpoint: PathBuf,
    /// Output JSON file.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    robot: RobotArgs,
}

/// `shes eval`'s flags.
#[derive(clap::Args, Debug)]
struct EvalArgs {
    /// A checkpoint: RUN/checkpoints/latest.ckpt or gen-NNNNNN.ckpt.
    #[arg(long)]
    checkpoint: PathBuf,
    /// Evaluation episodes.
    #[arg(long, default_value_t = 10)]
    episodes: usize,
    /// Seed of the evaluation episodes [default: the run's seed].
    #[arg(long)]
    seed: Option<u64>,
    /// Print one JSON object (scores per episode, goal-reach rate, mean
    /// progress, generation, env steps, scene).
    #[arg(long)]
    json: bool,
    /// Worker threads [default: all cores]; the result is the same.
    #[arg(long)]
    threads: Option<usize>,
    /// Flagrun: fixed flags instead of random ones, a CSV `episode,dx,dy`
    /// of offsets from the torso where each flag is placed (episode e of
    /// the evaluation uses the file's episode e mod their count); what
    /// `tools/mujoco_rollout.py` reads too.
    #[arg(long)]
    flags: Option<PathBuf>,
    /// Evaluate on other physics: a TOML file of physics keys (any subset
    /// of timestep, frame_skip, gravity, solver_iterations,
    /// contact_frequency, contact_damping_ratio, friction_creep,
    /// explicit_coriolis, divergence_speed), to see how a policy fares off
    /// the physics it was trained on.
    #[arg(long, value_name = "FILE.toml")]
    physics: Option<PathBuf>,
    #[command(flatten)]
    robot: RobotArgs,
}

/// `shes compare`'s arguments.
#[derive(clap::Args, Debug)]
struct CompareArgs {
    /// Groups of runs: `a-seed1,a-seed2 b-seed1,b-seed2` (a folder alone
    /// is a group of one).
    #[arg(required = true, value_name = "RUN[,RUN...]")]
    groups: Vec<String>,
    /// The metrics.jsonl key to draw (eval_score, eval_score_best,
    /// controller_fitness_mean, primitive_fitness_mean, goal_reach_rate,
    /// eval_goal_reach_rate, eval_mean_progress, ...).
    #[arg(long, default_value = "eval_score")]
    metric: String,
    /// Output SVG file.
    #[arg(long)]
    out: PathBuf,
}

/// `shes trace`'s flags.
#[derive(clap::Args, Debug)]
struct TraceArgs {
    /// Controls CSV: one row per env step, one column per actuator.
    #[arg(long)]
    controls: PathBuf,
    /// Output trace CSV.
    #[arg(long)]
    out: PathBuf,
    /// Weld the root at its start pose.
    #[arg(long)]
    fixed_base: bool,
    /// Start qpos: nq comma-separated numbers (default: the reference reset).
    #[arg(long, allow_hyphen_values = true)]
    init_qpos: Option<String>,
    #[command(flatten)]
    robot: RobotArgs,
}

/// `--scene`'s help: the registry's names.
fn scene_help(default: &str) -> String {
    format!(
        "A built-in scene ({}) or a scene file [default: {default}]",
        crate::env::scenes::names()
    )
}

/// `shes render`'s flags.
#[derive(clap::Args, Debug)]
struct RenderArgs {
    #[arg(long, help = scene_help("gather, or the checkpoint's"))]
    scene: Option<String>,
    /// A trained checkpoint to run.
    #[arg(long, conflicts_with = "controls")]
    checkpoint: Option<PathBuf>,
    /// Episode seed (targets, objects).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Open-loop controls CSV (as for trace); zeros after its last row.
    #[arg(long)]
    controls: Option<PathBuf>,
    /// Draw a training episode (the maze's random target) instead of the
    /// evaluation protocol.
    #[arg(long)]
    training: bool,
    /// Output file: .svg draws the episode top-down, .html writes a
    /// self-contained 3D replay (open it in a browser; works offline).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    robot: RobotArgs,
}

/// `shes bench`'s arguments.
#[derive(clap::Args, Debug)]
struct BenchArgs {
    /// What to measure.
    #[arg(value_enum, default_value = "physics")]
    what: BenchWhat,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Runs to take the median over.
    #[arg(long, default_value_t = 5)]
    runs: usize,
    /// Env steps per run.
    #[arg(long, default_value_t = 5000)]
    steps: usize,
    /// Rapier solver iterations (default: the validated setting).
    #[arg(long)]
    solver_iterations: Option<usize>,
    /// Rapier's semi-implicit Coriolis forces instead of the default
    /// explicit ones (MuJoCo Euler's), for comparison.
    #[arg(long)]
    semi_implicit_coriolis: bool,
    #[command(flatten)]
    robot: RobotArgs,
}

/// `shes train`'s flags.
#[derive(clap::Args, Debug)]
struct TrainArgs {
    #[arg(long, help = scene_help("gather"))]
    scene: Option<String>,
    /// shes or es (the flat baseline) [default: shes].
    #[arg(long, value_enum)]
    method: Option<Method>,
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

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq)]
enum BenchWhat {
    /// The bare robot's env steps/s (and MuJoCo's, when importable).
    Physics,
    /// Env steps/s of both scenes next to the bare robot.
    Env,
    /// Building the full noise table.
    Noise,
    /// The policy forward pass.
    Mlp,
    /// A generation's work items and their fold (the update), rollouts excluded.
    Es,
    /// Whole SHES generations on Gather, 1 and 2 threads.
    Rollout,
    /// All of the above.
    All,
}

/// `shes bench --json`'s object.
type Report = serde_json::Map<String, serde_json::Value>;

/// Adds a bench result's fields to the JSON report.
fn extend(report: &mut Report, result: &impl serde::Serialize) -> Result<()> {
    if let serde_json::Value::Object(fields) = serde_json::to_value(result)? {
        report.extend(fields);
    }
    Ok(())
}

fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    crate::es::evaluator::thread_pool(threads)
}

fn read_controls(path: &Path, model: &RobotModel) -> Result<Vec<Vec<f64>>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    trace::parse_controls(&text, &path.display().to_string(), model.actuators.len())
}

fn train(args: TrainArgs) -> Result<()> {
    let cancel = Arc::new(AtomicBool::new(false));
    let terminated = Arc::new(AtomicBool::new(false));
    stop_on_signals(&cancel, &terminated)?;
    match train_session(args, &cancel)?.0 {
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

/// Trains as `shes train ARGS` does (`args`: what follows `train`), until
/// done or until `cancel` is raised (no signal handlers of its own: the
/// caller's, Python's say, raise it); how it ended and the run folder.
pub fn train_with(args: &[String], cancel: &Arc<AtomicBool>) -> Result<(Outcome, PathBuf)> {
    #[derive(Parser)]
    struct Train {
        #[command(flatten)]
        args: TrainArgs,
    }
    let parsed =
        Train::try_parse_from(std::iter::once("train".to_string()).chain(args.iter().cloned()))?;
    train_session(parsed.args, cancel)
}

/// One training session of `args`, stopped by `cancel`.
fn train_session(args: TrainArgs, cancel: &Arc<AtomicBool>) -> Result<(Outcome, PathBuf)> {
    // Checked before a run folder is made.
    let pool = pool(args.threads)?;
    let (generations, quiet) = (args.generations, args.quiet);
    if args.mpi {
        return train_over_mpi(args, pool, cancel);
    }
    let mut run = open_or_create(args, cancel)?;
    announce(&run, pool.current_num_threads(), None, quiet);
    let outcome = pool.install(|| {
        let noise = build_noise(&run, quiet);
        run.train_until(generations, &noise, &crate::es::Threads::default(), quiet)
    })?;
    Ok((outcome, run.dir))
}

/// Every rank: rank 0 opens or creates the run and shares it; each rank
/// trains its share of every generation on `pool`'s thread count.
#[cfg(feature = "mpi")]
fn train_over_mpi(
    args: TrainArgs,
    pool: rayon::ThreadPool,
    cancel: &Arc<AtomicBool>,
) -> Result<(Outcome, PathBuf)> {
    let mpi = crate::cluster::mpi::Mpi::init()?;
    let (generations, quiet) = (args.generations, args.quiet);
    // Before rank 0 writes anything.
    // (A rank whose fingerprint override is malformed takes part as 0.)
    let bits = crate::train::bits::current();
    mpi.agree_on_bits(bits.as_ref().map_or(crate::hash::Fingerprint(0), |b| *b))?;
    bits?;
    let made = (mpi.rank() == 0).then(|| open_or_create(args, cancel));
    let mut run = mpi.share_run(made, cancel.clone())?;
    // MPI is called from this (the main) thread only: the rank's threads
    // are the global pool, which every parallel loop of the step uses.
    let threads = pool.current_num_threads();
    drop(pool);
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .context("cannot start the rank's threads")?;
    announce(&run, threads, Some(mpi.ranks()), quiet || mpi.rank() != 0);
    let noise = build_noise(&run, quiet || mpi.rank() != 0);
    let evaluator = mpi.evaluator();
    let outcome = run.train_until(generations, &noise, &evaluator, quiet)?;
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

#[cfg(not(feature = "mpi"))]
fn train_over_mpi(
    _: TrainArgs,
    _: rayon::ThreadPool,
    _: &Arc<AtomicBool>,
) -> Result<(Outcome, PathBuf)> {
    bail!(
        "--mpi: this shes was built without MPI; build it with `cargo build --release --features mpi` \
         (needs an MPI library and libclang, see README)"
    )
}

/// The run `args` name: the one in `--resume`'s folder, or a new one.
fn open_or_create(args: TrainArgs, cancel: &Arc<AtomicBool>) -> Result<Run> {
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
        let new_bits = match accept_new_bits {
            true => NewBits::Accept,
            false => NewBits::Refuse,
        };
        return Run::open(&dir, robot.as_ref(), cancel.clone(), new_bits);
    }
    let mut config = match &config_file {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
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
    let dir = out.unwrap_or_else(|| crate::train::default_run_dir(&config));
    Run::create(
        &dir,
        config,
        &robot.unwrap_or_else(RobotFiles::ant),
        cancel.clone(),
    )
}

/// One line on what is about to train, on `threads` threads (per MPI
/// rank, with `ranks`).
fn announce(run: &Run, threads: usize, ranks: Option<usize>, quiet: bool) {
    if quiet {
        return;
    }
    if let Some(notice) = &run.notice {
        eprintln!("{notice}");
    }
    let c = &run.config;
    let threads = episode::plural(threads, "thread");
    let workers = match ranks {
        None => threads,
        Some(r) => format!("{} x {threads}", episode::plural(r, "MPI rank")),
    };
    eprintln!(
        "run {}: {} on {}, {} policies x {} episodes x {} steps, on {workers}; building the noise table ({} values, {:.1} GB)",
        run.dir.display(),
        match c.method {
            Method::Shes => "SHES",
            Method::Es => "S-ES",
        },
        c.scene,
        c.policies,
        c.episodes,
        c.episode_steps,
        c.noise_table_size,
        c.noise_table_size as f64 * 4e-9,
    );
}

/// The run's noise table, its build time reported.
fn build_noise(run: &Run, quiet: bool) -> crate::es::NoiseTable {
    let built = std::time::Instant::now();
    let noise = crate::es::NoiseTable::new(run.config.noise_table_size, run.config.noise_seed);
    if !quiet {
        eprintln!(
            "noise table built in {:.1} s; generation {} starts",
            built.elapsed().as_secs_f64(),
            run.generation() + 1
        );
    }
    noise
}

pub fn run() -> Result<()> {
    match Cli::parse().command {
        Command::Train(args) => train(args),
        Command::Eval(args) => eval(args),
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
        Command::Compare(args) => compare(args),
        Command::Trace(args) => trace_controls(args),
        Command::Render(args) => render_episode(args),
        Command::Bench(args) => bench_verb(args),
        Command::Sweep(command) => sweep::run(command),
        Command::Export(args) => export(args),
    }
}

/// A fixed-flags file: a header `episode,dx,dy`, then one row per flag,
/// each episode's flags in order (offsets from the torso where the flag is
/// placed, m); the episodes numbered 0, 1, ... without gaps.
pub fn read_flags(path: &Path) -> Result<Vec<Vec<[f64; 2]>>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut episodes: Vec<Vec<[f64; 2]>> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with("episode") {
            continue;
        }
        let at = || format!("{}:{}", path.display(), n + 1);
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let [e, dx, dy] = fields[..] else {
            bail!("{}: expected episode,dx,dy", at());
        };
        let e: usize = e.parse().with_context(|| format!("{}: episode", at()))?;
        let offset = [dx, dy].map(|v| v.parse::<f64>());
        let [Ok(dx), Ok(dy)] = offset else {
            bail!("{}: dx and dy must be numbers", at());
        };
        if !(dx.is_finite() && dy.is_finite() && dx.hypot(dy) > 1e-6) {
            bail!("{}: an offset must be finite and not zero", at());
        }
        if e == episodes.len() {
            episodes.push(Vec::new());
        }
        anyhow::ensure!(
            e + 1 == episodes.len(),
            "{}: episodes must come in order 0, 1, 2, ...",
            at()
        );
        episodes[e].push([dx, dy]);
    }
    anyhow::ensure!(!episodes.is_empty(), "{}: no flags", path.display());
    Ok(episodes)
}

/// A physics file: [`PhysicsConfig`] keys, validated; errors name the file
/// and the key.
fn read_physics(path: &Path) -> Result<PhysicsConfig> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let is_randomised =
        toml::from_str::<toml::Table>(&text).is_ok_and(|t| t.contains_key("randomize"));
    anyhow::ensure!(
        !is_randomised,
        "{}: randomize: evaluation runs on one physics, not a randomised one",
        path.display()
    );
    let config: PhysicsConfig = toml::from_str(&text)
        .map_err(|e| anyhow::anyhow!("{}: {}", path.display(), e.message()))?;
    config
        .validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(config)
}

/// `shes eval`: the evaluation protocol on a checkpoint, as text or JSON.
fn eval(args: EvalArgs) -> Result<()> {
    let EvalArgs {
        checkpoint,
        episodes,
        seed,
        json,
        threads,
        flags,
        physics,
        robot,
    } = args;
    let mut trained = Trained::open(&checkpoint, robot.given()?)?;
    if let Some(warning) = trained.bits_warning(&checkpoint)? {
        eprintln!("{warning}");
    }
    if let Some(path) = physics {
        trained.world.physics = read_physics(&path)?;
    }
    let flags = flags.as_deref().map(read_flags).transpose()?;
    let report = pool(threads)?.install(|| trained.evaluate(episodes, seed, flags.as_deref()))?;
    let Trained { world, state, .. } = &trained;
    if json {
        say!("{}", trained.eval_json(&report)?);
    } else {
        let what = world.score_meaning();
        say!(
            "{}: generation {}, {:.2} M env steps",
            checkpoint.display(),
            state[0].generation,
            state[0].env_steps as f64 / 1e6
        );
        say!(
            "  score ({what}) over {episodes} episodes: {:.3} ± {:.3} (std)",
            report.score,
            report.score_std
        );
        say!("  per episode: {:?}", report.scores);
        if let (Some(best), Some(per_episode)) = (report.score_best, &report.scores_best) {
            say!(
                "  score as the authors report it (best running total): {best:.3}, per episode {per_episode:?}"
            );
        }
        if let Some(r) = report.goal_reach_rate {
            say!("  goal-reach rate: {r:.3}");
        }
        if let Some(p) = report.mean_progress {
            say!("  mean progress per goal (1 - d_last/d_set): {p:.3}");
        }
        say!("  episodes ended early (falls): {}", report.terminated);
    }
    Ok(())
}

/// `shes export`: a checkpoint's policies as a `shes-policy` JSON file.
fn export(args: ExportArgs) -> Result<()> {
    let trained = Trained::open(&args.checkpoint, args.robot.given()?)?;
    let doc = trained
        .learner
        .export(&trained.config.scene, &trained.state);
    crate::fsutil::write_atomically(&args.out, doc.to_string().as_bytes())
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    eprintln!(
        "{} (generation {}) -> {}",
        args.checkpoint.display(),
        trained.state[0].generation,
        args.out.display()
    );
    Ok(())
}

/// `shes compare`: one metric of groups of runs in one picture.
fn compare(args: CompareArgs) -> Result<()> {
    let CompareArgs {
        groups,
        metric,
        out,
    } = args;
    let groups: Vec<Vec<PathBuf>> = groups
        .iter()
        .map(|g| {
            g.split(',')
                .filter(|r| !r.is_empty())
                .map(PathBuf::from)
                .collect()
        })
        .collect();
    anyhow::ensure!(
        groups.iter().all(|g| !g.is_empty()),
        "every group needs a run folder"
    );
    crate::train::plot::compare(&groups, &metric, &out)?;
    eprintln!("wrote {}", out.display());
    Ok(())
}

/// `shes trace`: open-loop controls in, the MuJoCo-layout state trace out.
fn trace_controls(args: TraceArgs) -> Result<()> {
    let TraceArgs {
        controls,
        out,
        fixed_base,
        init_qpos,
        robot,
    } = args;
    let model = robot.load()?;
    let rows = read_controls(&controls, &model)?;
    let qpos0 = match init_qpos {
        Some(q) => trace::parse_qpos(&q, model.nq())?,
        None => model.reference_qpos(),
    };
    let base = if fixed_base { Base::Fixed } else { Base::Free };
    let trace_rows = trace::run(&model, &PhysicsConfig::default(), base, &qpos0, &rows)?;
    trace::write_csv(&out, model.nq(), model.nv(), &trace_rows)?;
    eprintln!(
        "wrote {} to {}",
        episode::plural(trace_rows.len(), "row"),
        out.display()
    );
    Ok(())
}

/// What `shes render` writes, by the output's extension.
enum Picture {
    /// A top-down SVG.
    Svg,
    /// A 3D replay page.
    Html,
}

impl Picture {
    fn of(out: &Path) -> Result<Picture> {
        let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("");
        match ext.to_ascii_lowercase().as_str() {
            "svg" => Ok(Picture::Svg),
            "html" | "htm" => Ok(Picture::Html),
            _ => anyhow::bail!(
                "--out {}: the extension chooses the picture, .svg (top-down) or .html (3D replay)",
                out.display()
            ),
        }
    }
}

/// `shes render`: one episode, drawn top-down (SVG) or replayed in 3D
/// (HTML).
fn render_episode(args: RenderArgs) -> Result<()> {
    let RenderArgs {
        scene,
        checkpoint,
        seed,
        controls,
        training,
        out,
        robot,
    } = args;
    let picture = Picture::of(&out)?;
    let mode = if training {
        Mode::Training
    } else {
        Mode::Evaluation
    };
    let record = match checkpoint {
        Some(path) => {
            let Trained {
                config,
                mut world,
                mut learner,
                mut state,
                ..
            } = Trained::open(&path, robot.given()?)?;
            if let Some(s) = scene {
                // Another scene: its networks must fit the checkpoint's.
                world = config.scenario(crate::env::scenes::load(&s)?, world.robot);
                learner = learner::build(&config, &world)?;
                state = learner::state_from(learner.as_ref(), state).map_err(|m| {
                    anyhow::anyhow!("{} does not fit --scene {s}: {m}", path.display())
                })?;
            }
            episode::record_episode(
                &world,
                seed,
                mode,
                episode::trained(learner.as_ref(), &state),
            )
        }
        None => {
            let model = robot.load()?;
            let scene = crate::env::scenes::load(scene.as_deref().unwrap_or("gather"))?;
            let rows = match controls {
                Some(path) => read_controls(&path, &model)?,
                None => Vec::new(),
            };
            episode::record_episode(
                &Scenario::new(scene, model),
                seed,
                mode,
                episode::open_loop(&rows),
            )
        }
    };
    let page = match picture {
        Picture::Svg => render::svg(&record),
        Picture::Html => replay::html(&record),
    };
    crate::fsutil::write_atomically(&out, page.as_bytes())
        .with_context(|| format!("cannot write {}", out.display()))?;
    eprintln!(
        "{} -> {} ({} bytes)",
        record.title,
        out.display(),
        page.len()
    );
    Ok(())
}

/// `shes bench`: the throughput figures asked for, as text or JSON.
fn bench_verb(args: BenchArgs) -> Result<()> {
    anyhow::ensure!(args.runs >= 1, "--runs must be at least 1");
    let wants = |w: BenchWhat| args.what == w || args.what == BenchWhat::All;
    let mut report = serde_json::Map::new();
    if wants(BenchWhat::Physics) {
        bench_physics(&args, &mut report)?;
    }
    if wants(BenchWhat::Env) {
        bench_env(&args, &mut report)?;
    }
    if wants(BenchWhat::Noise) {
        bench_noise(&args, &mut report)?;
    }
    if wants(BenchWhat::Mlp) {
        bench_mlp(&args, &mut report)?;
    }
    if wants(BenchWhat::Es) {
        bench_es(&args, &mut report)?;
    }
    if wants(BenchWhat::Rollout) {
        bench_rollout(&args, &mut report)?;
    }
    if args.json {
        say!("{}", serde_json::Value::Object(report));
    }
    Ok(())
}

/// `shes bench physics`'s figures into `report` (printed unless --json).
fn bench_physics(args: &BenchArgs, report: &mut Report) -> Result<()> {
    let (json, runs, steps) = (args.json, args.runs, args.steps);
    let model = args.robot.load()?;
    let mut config = PhysicsConfig::default();
    if let Some(n) = args.solver_iterations {
        anyhow::ensure!(n >= 1, "--solver-iterations must be at least 1");
        config.solver_iterations = n;
    }
    config.explicit_coriolis = !args.semi_implicit_coriolis;
    let b = bench::physics(&model, &config, runs, steps.max(1))?;
    if !json {
        say!(
            "physics (bare robot, random controls, 1 thread, {} solver iteration(s), {} Coriolis)",
            b.solver_iterations,
            if b.explicit_coriolis {
                "explicit"
            } else {
                "semi-implicit"
            }
        );
        say!(
            "  ours    {:>10.0} env steps/s  (median of {} runs of {} steps)",
            b.physics_env_steps_per_s,
            b.runs_env_steps_per_s.len(),
            b.env_steps_per_run
        );
        match (b.mujoco_env_steps_per_s, b.ratio_to_mujoco) {
            (Some(m), Some(r)) => {
                say!("  MuJoCo  {m:>10.0} env steps/s  (ours/MuJoCo = {r:.2})")
            }
            _ => say!("  MuJoCo  not measured (python3 -c 'import mujoco' fails)"),
        }
    }
    extend(report, &b)?;
    // What the bits fingerprint costs each process, and its value here.
    let start = std::time::Instant::now();
    let bits = crate::train::bits::compute();
    let ms = start.elapsed().as_secs_f64() * 1e3;
    if !json {
        say!("  bits fingerprint {bits} (computed in {ms:.1} ms)");
    }
    report.insert("bits_fingerprint".into(), bits.to_string().into());
    report.insert("bits_fingerprint_ms".into(), ms.into());
    Ok(())
}

/// `shes bench env`'s figures into `report` (printed unless --json).
fn bench_env(args: &BenchArgs, report: &mut Report) -> Result<()> {
    let (json, runs, steps) = (args.json, args.runs, args.steps);
    let model = args.robot.load()?;
    let b = bench::env(
        &model,
        &PhysicsConfig::default(),
        runs,
        steps.clamp(1, 2000),
    );
    if !json {
        say!("env (random controls, 1 thread, median of {runs} runs)");
        say!("  bare robot   {:>8.0} env steps/s", b.bare_env_steps_per_s);
        say!(
            "  Ant Maze     {:>8.0} env steps/s  (its physics alone {:.0}; scene logic {:.2}% of a step)",
            b.maze_env_steps_per_s,
            b.maze_physics_env_steps_per_s,
            100.0 * b.maze_logic_share
        );
        say!(
            "  Ant Gather   {:>8.0} env steps/s  (its physics alone {:.0}; scene logic {:.2}% of a step)",
            b.gather_env_steps_per_s,
            b.gather_physics_env_steps_per_s,
            100.0 * b.gather_logic_share
        );
    }
    extend(report, &b)?;
    Ok(())
}

/// `shes bench noise`'s figures into `report` (printed unless --json).
fn bench_noise(args: &BenchArgs, report: &mut Report) -> Result<()> {
    let (json, runs) = (args.json, args.runs);
    let b = bench::noise(crate::es::noise::DEFAULT_SIZE, runs.min(3));
    if !json {
        say!(
            "noise table: {} values built in {:.2} s on {} thread(s) (median of {})",
            b.noise_table_values,
            b.noise_table_build_s,
            b.threads,
            runs.min(3)
        );
    }
    extend(report, &b)?;
    Ok(())
}

/// `shes bench mlp`'s figures into `report` (printed unless --json).
fn bench_mlp(args: &BenchArgs, report: &mut Report) -> Result<()> {
    let (json, runs) = (args.json, args.runs);
    let b = bench::mlp(runs);
    if !json {
        say!(
            "mlp forward 30-256-256-8: {:.2} µs (median of {runs} runs of 20,000 calls, 1 thread)",
            b.mlp_forward_us
        );
    }
    extend(report, &b)?;
    Ok(())
}

/// `shes bench es`'s figures into `report` (printed unless --json).
fn bench_es(args: &BenchArgs, report: &mut Report) -> Result<()> {
    let (json, runs) = (args.json, args.runs);
    let b = bench::es_overhead(runs.max(5));
    if !json {
        say!(
            "es work items + fold, {} rollouts, {} params: {:.2} ms on {} thread(s) (median)",
            b.population,
            b.params,
            b.es_generation_overhead_ms,
            b.threads
        );
    }
    extend(report, &b)?;
    Ok(())
}

/// `shes bench rollout`'s figures into `report` (printed unless --json).
fn bench_rollout(args: &BenchArgs, report: &mut Report) -> Result<()> {
    let (json, runs) = (args.json, args.runs);
    let b = bench::rollout(&args.robot.load()?, runs.min(3))?;
    if !json {
        say!(
            "SHES rollouts on Ant Gather ({} policies x {} steps a generation): 1 thread {:.0}, 2 threads {:.0} env steps/s ({:.2}x)",
            b.rollout_policies,
            b.rollout_episode_steps,
            b.rollout_1thread_env_steps_per_s,
            b.rollout_2threads_env_steps_per_s,
            b.rollout_thread_scaling
        );
    }
    extend(report, &b)?;
    Ok(())
}
