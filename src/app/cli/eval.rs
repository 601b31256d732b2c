//! `shes eval`: the evaluation protocol on a checkpoint, as text or JSON;
//! the fixed-flags and physics files it reads.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::{RobotArgs, pool, read_physics};
use crate::train::Trained;

/// `shes eval`'s flags.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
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
    /// Evaluate on other physics: a TOML file of physics keys over the
    /// checkpoint's own (any subset of solver = "mujoco" | "rapier",
    /// timestep, frame_skip, gravity, solver_iterations, contact_frequency,
    /// contact_damping_ratio, friction_creep, explicit_coriolis,
    /// divergence_speed), to see how a policy fares off the physics it was
    /// trained on.
    #[arg(long, value_name = "FILE.toml")]
    physics: Option<PathBuf>,
    #[command(flatten)]
    robot: RobotArgs,
}

/// A fixed-flags file: a header `episode,dx,dy`, then one row per flag,
/// each episode's flags in order (offsets from the torso where the flag is
/// placed, m); the episodes numbered 0, 1, ... without gaps.
pub fn read_flags(path: &Path) -> Result<Vec<Vec<[f64; 2]>>> {
    let text = crate::fsutil::read_text(path)?;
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

/// `shes eval`: the evaluation protocol on a checkpoint, as text or JSON.
pub fn eval(args: EvalArgs) -> Result<()> {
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
        trained.world.physics = read_physics(&path, &trained.world.physics)?;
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
