//! `shes bench`: throughput measurements, as a table or one JSON object.

use std::io::Write as _;

use anyhow::Result;

use super::RobotArgs;
use crate::sim::physics::{PhysicsConfig, Solver};

/// `shes bench`'s arguments.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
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
    /// The contact and limit model (default: the default physics').
    #[arg(long, value_parser = ["rapier", "mujoco"])]
    solver: Option<String>,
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

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq)]
pub enum BenchWhat {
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

/// `shes bench`: the throughput figures asked for, as text or JSON.
pub fn bench_verb(args: BenchArgs) -> Result<()> {
    anyhow::ensure!(args.runs >= 1, "--runs must be at least 1");
    let wants = |w: BenchWhat| args.what == w || args.what == BenchWhat::All;
    let mut report = serde_json::Map::new();
    // Figures from the two builds differ (README's x86-64-v3 build has the
    // same bits, not the same speed): say which one this is.
    // Keyed as the forward pass's kernel is (`policy::mlp`).
    let build = if cfg!(all(target_arch = "x86_64", target_feature = "avx")) {
        "AVX (x86-64-v3 or similar)"
    } else {
        "baseline"
    };
    if !args.json {
        say!("build: {build}");
    }
    report.insert("build_cpu_features".into(), build.into());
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
    match args.solver.as_deref() {
        Some("rapier") => config.solver = Solver::Rapier,
        Some("mujoco") => config.solver = Solver::Mujoco,
        _ => {}
    }
    if let Some(n) = args.solver_iterations {
        anyhow::ensure!(n >= 1, "--solver-iterations must be at least 1");
        config.solver_iterations = n;
    }
    config.explicit_coriolis = !args.semi_implicit_coriolis;
    let b = crate::app::bench::physics(&model, &config, runs, steps.max(1))?;
    if !json {
        say!(
            "physics (bare robot, random controls, 1 thread, {} solver, {} iteration(s), {} Coriolis)",
            config.solver.name(),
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
                let version = b.mujoco_version.as_deref().unwrap_or("?");
                say!("  MuJoCo  {m:>10.0} env steps/s  (ours/MuJoCo = {r:.2}; MuJoCo {version})")
            }
            _ => say!("  MuJoCo  not measured (python3 -c 'import mujoco' fails)"),
        }
    }
    extend(report, &b)?;
    // What the bits fingerprint costs each process, and its value here.
    let start = std::time::Instant::now();
    let bits = crate::train::bits::compute(config.solver);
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
    let b = crate::app::bench::env(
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
    let b = crate::app::bench::noise(crate::es::noise::DEFAULT_SIZE, runs.min(3));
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
    let b = crate::app::bench::mlp(runs);
    if !json {
        let shape = |s: &[usize]| s.iter().map(usize::to_string).collect::<Vec<_>>().join("-");
        say!(
            "mlp forward {}: {:.2} µs (median of {runs} runs of 20,000 calls, 1 thread)",
            shape(&b.mlp_shape),
            b.mlp_forward_us
        );
        say!(
            "mlp forward {} (the default primitive): {:.2} µs",
            shape(&b.primitive_shape),
            b.primitive_forward_us
        );
    }
    extend(report, &b)?;
    Ok(())
}

/// `shes bench es`'s figures into `report` (printed unless --json).
fn bench_es(args: &BenchArgs, report: &mut Report) -> Result<()> {
    let (json, runs) = (args.json, args.runs);
    let b = crate::app::bench::es_overhead(runs.max(5));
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
    let b = crate::app::bench::rollout(&args.robot.load()?, runs.min(3))?;
    if !json {
        say!(
            "SHES rollouts on Ant Gather ({} policies x {} steps a generation): 1 thread {:.0}, 2 threads {:.0} env steps/s ({:.2}x)",
            b.rollout_policies,
            b.rollout_episode_steps,
            b.rollout_1thread_env_steps_per_s,
            b.rollout_2threads_env_steps_per_s,
            b.rollout_thread_scaling
        );
        if let (Some(ratio), Some(version)) =
            (b.rollout_1thread_to_mujoco, &b.rollout_mujoco_version)
        {
            say!(
                "  1 thread / MuJoCo's bare physics = {ratio:.2} (MuJoCo {version}, each generation paired with a run of its own)"
            );
        }
    }
    extend(report, &b)?;
    Ok(())
}
