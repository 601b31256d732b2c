//! Throughput measurements behind `shes bench`.
//!
//! Figures are medians over several runs on one thread, so that a noisy
//! shared machine moves them little; the criterion bench in
//! `benches/physics.rs` measures the same step.

use std::time::Instant;

use anyhow::{Context, Result};
use rand::{RngExt, SeedableRng, rngs::Xoshiro256PlusPlus};
use serde::Serialize;

use crate::physics::{Base, PhysicsConfig, World};
use crate::robot::RobotModel;

/// Result of `shes bench physics`.
#[derive(Debug, Serialize)]
pub struct PhysicsBench {
    /// Median env steps per second of the bare robot under random controls.
    pub physics_env_steps_per_s: f64,
    /// Each run's figure, in run order.
    pub runs_env_steps_per_s: Vec<f64>,
    pub env_steps_per_run: usize,
    pub solver_iterations: usize,
    /// MuJoCo's figure for the same model (tools/mujoco_bench.py), when
    /// `import mujoco` works.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mujoco_env_steps_per_s: Option<f64>,
    /// ours / MuJoCo's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ratio_to_mujoco: Option<f64>,
}

/// The control sequence of the physics bench: uniform in each actuator's
/// range, from a fixed seed, a new episode every `episode` steps.
pub fn random_controls(model: &RobotModel, steps: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    (0..steps)
        .map(|_| {
            model
                .actuators
                .iter()
                .map(|a| rng.random_range(a.ctrl_range[0]..a.ctrl_range[1]))
                .collect()
        })
        .collect()
}

/// Env steps per second of `steps` random-control steps, episodes of 500
/// steps from the reference start (a fresh world each episode, as an env
/// reset does).
pub fn time_physics(model: &RobotModel, config: &PhysicsConfig, controls: &[Vec<f64>]) -> f64 {
    let start = Instant::now();
    let mut world = World::new(model, config, Base::Free);
    for (k, c) in controls.iter().enumerate() {
        if k > 0 && k % 500 == 0 {
            world = World::new(model, config, Base::Free);
        }
        if world.step(c).is_err() {
            world = World::new(model, config, Base::Free);
        }
    }
    controls.len() as f64 / start.elapsed().as_secs_f64()
}

pub fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// Runs the physics bench: `runs` runs of `steps` env steps each.
pub fn physics(
    model: &RobotModel,
    config: &PhysicsConfig,
    runs: usize,
    steps: usize,
) -> Result<PhysicsBench> {
    let controls = random_controls(model, steps, 1);
    time_physics(model, config, &controls[..steps.min(200)]); // warm up
    let runs_env_steps_per_s: Vec<f64> = (0..runs)
        .map(|_| time_physics(model, config, &controls))
        .collect();
    let ours = median(&runs_env_steps_per_s);
    // SHES_NO_MUJOCO skips the comparison (tests need no Python).
    let mujoco = if std::env::var_os("SHES_NO_MUJOCO").is_some() {
        None
    } else {
        mujoco_bench(steps).ok()
    };
    Ok(PhysicsBench {
        physics_env_steps_per_s: ours,
        runs_env_steps_per_s,
        env_steps_per_run: steps,
        solver_iterations: config.solver_iterations,
        mujoco_env_steps_per_s: mujoco,
        ratio_to_mujoco: mujoco.map(|m| ours / m),
    })
}

/// MuJoCo's env steps/s on the same robot files, if Python and MuJoCo are
/// there (`tools/mujoco_bench.py`).
fn mujoco_bench(steps: usize) -> Result<f64> {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tools/mujoco_bench.py");
    let out = std::process::Command::new("python3")
        .args([script, "--steps", &steps.to_string(), "--json"])
        .output()
        .context("python3 not found")?;
    anyhow::ensure!(
        out.status.success(),
        "mujoco_bench.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).context("mujoco_bench.py printed no JSON")?;
    v["env_steps_per_s"]
        .as_f64()
        .context("mujoco_bench.py: no env_steps_per_s")
}
