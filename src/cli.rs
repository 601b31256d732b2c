//! The `shes` command line: raw arguments (clap) in, one validated
//! configuration per verb, then the library call.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use crate::env::Mode;
use crate::physics::{Base, PhysicsConfig};
use crate::robot::RobotModel;
use crate::scene::Scene;
use crate::{bench, render, trace};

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
    fn load(&self) -> Result<RobotModel> {
        Ok(match (&self.robot_urdf, &self.robot_params) {
            (Some(u), Some(p)) => RobotModel::load(u, p)?,
            _ => RobotModel::ant()?,
        })
    }
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run open-loop controls and write the state trace (MuJoCo layout).
    Trace {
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
    },
    /// Draw an episode top-down as SVG.
    Render {
        /// A built-in scene (maze, gather) or a scene file.
        #[arg(long, default_value = "gather")]
        scene: String,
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
        /// Output SVG file.
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        robot: RobotArgs,
    },
    /// Measure throughput.
    Bench {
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
        #[command(flatten)]
        robot: RobotArgs,
    },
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
    /// A generation's ask + tell, rollouts excluded.
    Es,
    /// All of the above.
    All,
}

/// Adds a bench result's fields to the JSON report.
fn extend(
    report: &mut serde_json::Map<String, serde_json::Value>,
    result: &impl serde::Serialize,
) -> Result<()> {
    if let serde_json::Value::Object(fields) = serde_json::to_value(result)? {
        report.extend(fields);
    }
    Ok(())
}

pub fn run() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Trace {
            controls,
            out,
            fixed_base,
            init_qpos,
            robot,
        } => {
            let model = robot.load()?;
            let text = std::fs::read_to_string(&controls)
                .with_context(|| format!("cannot read {}", controls.display()))?;
            let rows = trace::parse_controls(
                &text,
                &controls.display().to_string(),
                model.actuators.len(),
            )?;
            let qpos0 = match init_qpos {
                Some(q) => trace::parse_qpos(&q, model.nq())?,
                None => model.reference_qpos(),
            };
            let base = if fixed_base { Base::Fixed } else { Base::Free };
            let config = PhysicsConfig::default();
            let trace_rows = trace::run(&model, &config, base, &qpos0, &rows)?;
            trace::write_csv(&out, model.nq(), model.nv(), &trace_rows)?;
            eprintln!("wrote {} rows to {}", trace_rows.len(), out.display());
        }
        Command::Render {
            scene,
            seed,
            controls,
            training,
            out,
            robot,
        } => {
            let model = robot.load()?;
            let scene = Scene::load(&scene)?;
            let rows = match controls {
                Some(path) => {
                    let text = std::fs::read_to_string(&path)
                        .with_context(|| format!("cannot read {}", path.display()))?;
                    trace::parse_controls(
                        &text,
                        &path.display().to_string(),
                        model.actuators.len(),
                    )?
                }
                None => Vec::new(),
            };
            let mode = if training {
                Mode::Training
            } else {
                Mode::Evaluation
            };
            let record =
                render::run_episode(&scene, &model, &PhysicsConfig::default(), seed, mode, &rows);
            crate::fsutil::write_atomically(&out, render::svg(&record).as_bytes())
                .with_context(|| format!("cannot write {}", out.display()))?;
            eprintln!("{} -> {}", record.title, out.display());
        }
        Command::Bench {
            what,
            json,
            runs,
            steps,
            solver_iterations,
            robot,
        } => {
            let runs = runs.max(1);
            let wants = |w: BenchWhat| what == w || what == BenchWhat::All;
            let mut report = serde_json::Map::new();
            if wants(BenchWhat::Physics) {
                let model = robot.load()?;
                let mut config = PhysicsConfig::default();
                if let Some(n) = solver_iterations {
                    anyhow::ensure!(n >= 1, "--solver-iterations must be at least 1");
                    config.solver_iterations = n;
                }
                let b = bench::physics(&model, &config, runs, steps.max(1))?;
                if !json {
                    println!(
                        "physics (bare robot, random controls, 1 thread, {} solver iteration(s))",
                        b.solver_iterations
                    );
                    println!(
                        "  ours    {:>10.0} env steps/s  (median of {} runs of {} steps)",
                        b.physics_env_steps_per_s,
                        b.runs_env_steps_per_s.len(),
                        b.env_steps_per_run
                    );
                    match (b.mujoco_env_steps_per_s, b.ratio_to_mujoco) {
                        (Some(m), Some(r)) => {
                            println!("  MuJoCo  {m:>10.0} env steps/s  (ours/MuJoCo = {r:.2})")
                        }
                        _ => println!("  MuJoCo  not measured (python3 -c 'import mujoco' fails)"),
                    }
                }
                extend(&mut report, &b)?;
            }
            if wants(BenchWhat::Env) {
                let model = robot.load()?;
                let b = bench::env(
                    &model,
                    &PhysicsConfig::default(),
                    runs,
                    steps.clamp(1, 2000),
                );
                if !json {
                    println!("env (random controls, 1 thread, median of {runs} runs)");
                    println!("  bare robot   {:>8.0} env steps/s", b.bare_env_steps_per_s);
                    println!(
                        "  Ant Maze     {:>8.0} env steps/s  (its physics alone {:.0}; scene logic {:.2}% of a step)",
                        b.maze_env_steps_per_s,
                        b.maze_physics_env_steps_per_s,
                        100.0 * b.maze_logic_share
                    );
                    println!(
                        "  Ant Gather   {:>8.0} env steps/s  (its physics alone {:.0}; scene logic {:.2}% of a step)",
                        b.gather_env_steps_per_s,
                        b.gather_physics_env_steps_per_s,
                        100.0 * b.gather_logic_share
                    );
                }
                extend(&mut report, &b)?;
            }
            if wants(BenchWhat::Noise) {
                let b = bench::noise(crate::es::noise::DEFAULT_SIZE, runs.min(3));
                if !json {
                    println!(
                        "noise table: {} values built in {:.2} s on {} thread(s) (median of {})",
                        b.noise_table_values,
                        b.noise_table_build_s,
                        b.threads,
                        runs.min(3)
                    );
                }
                extend(&mut report, &b)?;
            }
            if wants(BenchWhat::Mlp) {
                let b = bench::mlp(runs);
                if !json {
                    println!(
                        "mlp forward 30-256-256-8: {:.2} µs (median of {runs} runs of 20,000 calls, 1 thread)",
                        b.mlp_forward_us
                    );
                }
                extend(&mut report, &b)?;
            }
            if wants(BenchWhat::Es) {
                let b = bench::es_overhead(runs.max(5));
                if !json {
                    println!(
                        "es ask+tell, {} rollouts, {} params: {:.2} ms on {} thread(s) (median)",
                        b.population, b.params, b.es_generation_overhead_ms, b.threads
                    );
                }
                extend(&mut report, &b)?;
            }
            if json {
                println!("{}", serde_json::Value::Object(report));
            }
        }
    }
    Ok(())
}
