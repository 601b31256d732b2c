//! Throughput measurements behind `shes bench`.
//!
//! Figures are medians over several runs on one thread, so that a noisy
//! shared machine moves them little; `benches/physics.rs` (`cargo bench`,
//! a plain harness) measures the same step.

use std::time::Instant;

use anyhow::{Context, Result};
use serde::Serialize;

use crate::sim::physics::{Base, PhysicsConfig, World};
use crate::sim::reference::random_controls;
use crate::sim::robot::RobotModel;

/// Result of `shes bench physics`.
#[derive(Debug, Serialize)]
pub struct PhysicsBench {
    /// Median env steps per second of the bare robot under random controls.
    pub physics_env_steps_per_s: f64,
    /// Each run's figure, in run order.
    pub runs_env_steps_per_s: Vec<f64>,
    pub env_steps_per_run: usize,
    pub solver_iterations: usize,
    pub explicit_coriolis: bool,
    /// MuJoCo's median for the same model (tools/mujoco_bench.py), when
    /// `import mujoco` works.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mujoco_env_steps_per_s: Option<f64>,
    /// The MuJoCo that gave those figures: `python3` is whichever comes
    /// first on PATH, so the version belongs with the figures.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mujoco_version: Option<String>,
    /// MuJoCo's run right after each of ours, in run order.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub mujoco_runs_env_steps_per_s: Vec<f64>,
    /// ours / MuJoCo's: the median over the runs of each run's ratio to the
    /// MuJoCo run taken right after it, so that the load of a shared machine,
    /// which drifts over seconds, weighs on both sides alike.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ratio_to_mujoco: Option<f64>,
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

/// The `cargo bench` harness (no criterion: it builds C): times `f` in
/// `samples` samples of enough calls to take about 50 ms each, after a
/// warm-up, and prints the median, minimum and maximum time per call.
pub fn time_per_call(name: &str, samples: usize, mut f: impl FnMut()) -> f64 {
    let start = Instant::now();
    let mut calls = 0u64;
    while start.elapsed().as_secs_f64() < 0.05 || calls == 0 {
        f();
        calls += 1;
    }
    let per_sample = calls.max(1);
    let times: Vec<f64> = (0..samples.max(1))
        .map(|_| {
            let t = Instant::now();
            for _ in 0..per_sample {
                f();
            }
            t.elapsed().as_secs_f64() / per_sample as f64
        })
        .collect();
    let lo = times.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = times.iter().copied().fold(0.0, f64::max);
    let m = median(&times);
    println!(
        "{name:<40} {:>12.3} µs/call (median of {}; {:.3}-{:.3})",
        m * 1e6,
        times.len(),
        lo * 1e6,
        hi * 1e6
    );
    m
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
    let mujoco_version = mujoco_version();
    let with_mujoco = mujoco_version.is_some();
    let mut runs_env_steps_per_s = Vec::with_capacity(runs);
    let mut mujoco_runs = Vec::with_capacity(runs);
    for _ in 0..runs {
        // Warm up again: a run right after the MuJoCo process starts cold
        // (measured: up to 30% slower); tools/mujoco_bench.py warms up too.
        time_physics(model, config, &controls[..steps.min(500)]);
        runs_env_steps_per_s.push(time_physics(model, config, &controls));
        if with_mujoco && let Ok(m) = mujoco_bench(steps) {
            mujoco_runs.push(m.env_steps_per_s);
        }
    }
    let ratio_to_mujoco = paired_ratio(&runs_env_steps_per_s, &mujoco_runs);
    let paired = ratio_to_mujoco.is_some();
    Ok(PhysicsBench {
        physics_env_steps_per_s: median(&runs_env_steps_per_s),
        runs_env_steps_per_s,
        env_steps_per_run: steps,
        solver_iterations: config.solver_iterations,
        explicit_coriolis: config.explicit_coriolis,
        mujoco_env_steps_per_s: paired.then(|| median(&mujoco_runs)),
        mujoco_version: mujoco_version.filter(|_| paired),
        mujoco_runs_env_steps_per_s: if paired { mujoco_runs } else { Vec::new() },
        ratio_to_mujoco,
    })
}

/// Which MuJoCo the benches compare with: `None` when `SHES_NO_MUJOCO` is
/// set (tests need no Python) or `tools/mujoco_bench.py` cannot run. The
/// short first run that finds out also warms MuJoCo up.
fn mujoco_version() -> Option<String> {
    match std::env::var_os("SHES_NO_MUJOCO") {
        None => mujoco_bench(200).ok().map(|m| m.version),
        Some(_) => None,
    }
}

/// The median of ours / MuJoCo's, run by run, each of ours paired with the
/// MuJoCo run taken right after it, so that the load of a shared machine,
/// which drifts over seconds, weighs on both sides alike. `None` unless
/// every run has its pair.
fn paired_ratio(ours: &[f64], theirs: &[f64]) -> Option<f64> {
    (!ours.is_empty() && ours.len() == theirs.len()).then(|| {
        let ratios: Vec<f64> = ours.iter().zip(theirs).map(|(a, b)| a / b).collect();
        median(&ratios)
    })
}

/// One run of `tools/mujoco_bench.py`.
struct MujocoRun {
    env_steps_per_s: f64,
    version: String,
}

/// MuJoCo's env steps/s for one run of `steps` on the same robot files, if
/// Python and MuJoCo are there (`tools/mujoco_bench.py`).
fn mujoco_bench(steps: usize) -> Result<MujocoRun> {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tools/mujoco_bench.py");
    let out = std::process::Command::new("python3")
        .args([
            script,
            "--steps",
            &steps.to_string(),
            "--runs",
            "1",
            "--json",
        ])
        .output()
        .context("python3 not found")?;
    anyhow::ensure!(
        out.status.success(),
        "mujoco_bench.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).context("mujoco_bench.py printed no JSON")?;
    Ok(MujocoRun {
        env_steps_per_s: v["env_steps_per_s"]
            .as_f64()
            .context("mujoco_bench.py: no env_steps_per_s")?,
        version: v["mujoco"].as_str().unwrap_or("unknown").to_owned(),
    })
}

/// Result of `shes bench noise`.
#[derive(Debug, Serialize)]
pub struct NoiseBench {
    pub noise_table_values: usize,
    /// Seconds to build the full table (median).
    pub noise_table_build_s: f64,
    pub threads: usize,
}

/// Builds the noise table `runs` times on the current rayon pool.
pub fn noise(size: usize, runs: usize) -> NoiseBench {
    let times: Vec<f64> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            let table = crate::es::NoiseTable::new(size, 123);
            let t = start.elapsed().as_secs_f64();
            std::hint::black_box(table.len());
            t
        })
        .collect();
    NoiseBench {
        noise_table_values: size,
        noise_table_build_s: median(&times),
        threads: rayon::current_num_threads(),
    }
}

/// Result of `shes bench mlp`.
#[derive(Debug, Serialize)]
pub struct MlpBench {
    pub mlp_shape: Vec<usize>,
    /// Microseconds per forward pass (median of the runs), one thread.
    pub mlp_forward_us: f64,
    /// The default primitive's shape (its inputs with the robot-only
    /// observation, [`crate::policy::DEFAULT_HIDDEN`]), whose weights
    /// (555 KiB) outgrow a 512 KiB L2 cache, where the shape above (296 KiB)
    /// fits.
    pub primitive_shape: Vec<usize>,
    pub primitive_forward_us: f64,
}

/// The policy of the benches: 30 inputs, 256 × 256 (OpenAI's S-ES shape, the
/// one the README's figures were measured on), 8 torques; its parameters and
/// an input.
pub fn mlp_fixture() -> (crate::policy::Mlp, Vec<f32>, Vec<f32>) {
    mlp_fixture_shaped(30, &[256, 256])
}

fn mlp_fixture_shaped(inputs: usize, hidden: &[usize]) -> (crate::policy::Mlp, Vec<f32>, Vec<f32>) {
    let mlp = crate::policy::Mlp::new(inputs, hidden, 8, 30.0);
    let params = mlp.init(crate::policy::Init::Normc, 1);
    let input = (0..inputs).map(|i| (i as f32 * 0.1).sin()).collect();
    (mlp, params, input)
}

/// Times the 30 → 256 → 256 → 8 forward pass, and the default primitive's
/// (3 + 29 robot values → 256 × 3 → 8).
pub fn mlp(runs: usize) -> MlpBench {
    let time = |(mlp, params, input): (crate::policy::Mlp, Vec<f32>, Vec<f32>)| {
        let params = mlp.pack(&params);
        let mut scratch = mlp.scratch();
        let mut out = [0.0f32; 8];
        let calls = 20_000;
        let per_call: Vec<f64> = (0..runs)
            .map(|_| {
                let start = Instant::now();
                for _ in 0..calls {
                    mlp.forward(
                        std::hint::black_box(&params),
                        std::hint::black_box(&input),
                        &mut scratch,
                        &mut out,
                    );
                    std::hint::black_box(&out);
                }
                start.elapsed().as_secs_f64() * 1e6 / calls as f64
            })
            .collect();
        (mlp.sizes().to_vec(), median(&per_call))
    };
    let (mlp_shape, mlp_forward_us) = time(mlp_fixture());
    let (primitive_shape, primitive_forward_us) =
        time(mlp_fixture_shaped(3 + 29, &crate::policy::DEFAULT_HIDDEN));
    MlpBench {
        mlp_shape,
        mlp_forward_us,
        primitive_shape,
        primitive_forward_us,
    }
}

/// Result of `shes bench es`.
#[derive(Debug, Serialize)]
pub struct EsBench {
    pub population: usize,
    pub params: usize,
    /// Milliseconds of work items + fold per generation, rollouts excluded
    /// (median).
    pub es_generation_overhead_ms: f64,
    pub threads: usize,
}

/// A generation's update without its rollouts: the paper's 256 rollouts on
/// a 30 → 256 → 256 → 8 parameter vector, with made-up returns.
pub struct EsFixture {
    pub method: crate::es::FlatEs<crate::es::toy::Sphere>,
    pub noise: crate::es::NoiseTable,
    pub state: Vec<crate::es::EsState>,
    pub outcomes: Vec<crate::es::work::Outcome>,
}

impl EsFixture {
    pub fn new() -> EsFixture {
        use crate::es::{EsConfig, FlatEs, Method, work::Outcome};
        let task = crate::es::toy::Sphere::new(mlp_fixture().0.num_params());
        let config = EsConfig {
            noise_table_size: 20_000_000,
            ..EsConfig::default()
        };
        let noise = crate::es::NoiseTable::new(config.noise_table_size, 1);
        let outcomes = (0..config.population)
            .map(|k| Outcome {
                fitness: vec![((k * 7919) % 256) as f64],
                steps: 500,
                failed: false,
                tally: Default::default(),
                obs: Vec::new(),
            })
            .collect();
        let method = FlatEs::new(config, task).expect("valid defaults");
        EsFixture {
            state: method.initial_state(),
            method,
            noise,
            outcomes,
        }
    }

    /// The work items and their fold; returns the gradient norm (to keep
    /// the work alive).
    pub fn update(&self) -> f64 {
        use crate::es::Method;
        let items = self.method.work(&self.state, &self.noise);
        let (_, metrics) = self
            .method
            .fold(&self.state, &self.noise, &items, &self.outcomes);
        metrics.networks[0].grad_norm
    }
}

impl Default for EsFixture {
    fn default() -> Self {
        Self::new()
    }
}

/// Times [`EsFixture::update`].
pub fn es_overhead(runs: usize) -> EsBench {
    let fixture = EsFixture::new();
    let times: Vec<f64> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            std::hint::black_box(fixture.update());
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    EsBench {
        population: fixture.method.strategy.config.population,
        params: fixture.state[0].theta.len(),
        es_generation_overhead_ms: median(&times),
        threads: rayon::current_num_threads(),
    }
}

/// Result of `shes bench env`.
#[derive(Debug, Serialize)]
pub struct EnvBench {
    /// The bare robot on a floor, for reference (env steps/s, 1 thread).
    pub bare_env_steps_per_s: f64,
    pub maze_env_steps_per_s: f64,
    pub gather_env_steps_per_s: f64,
    /// The scene's physics alone (robot + walls, no env logic).
    pub maze_physics_env_steps_per_s: f64,
    pub gather_physics_env_steps_per_s: f64,
    /// Time of the scene logic (observation, sensors) per step over the
    /// time of a whole env step, from timing `observe` on its own.
    pub maze_logic_share: f64,
    pub gather_logic_share: f64,
}

/// Env steps/s of a scene's env under `controls`, resetting every 500 steps.
fn time_env(env: &mut dyn crate::env::Env, controls: &[Vec<f64>]) -> f64 {
    let start = Instant::now();
    env.reset(0);
    for (k, c) in controls.iter().enumerate() {
        let s = env.step(c);
        if s.terminated || s.truncated || (k + 1) % 500 == 0 {
            env.reset(k as u64);
        }
    }
    controls.len() as f64 / start.elapsed().as_secs_f64()
}

/// Env steps/s of the robot among `walls` alone.
fn time_walls(
    model: &RobotModel,
    config: &PhysicsConfig,
    walls: &[crate::sim::physics::StaticBox],
    controls: &[Vec<f64>],
) -> f64 {
    let fresh = || World::with_walls(model, config, Base::Free, walls);
    let start = Instant::now();
    let mut world = fresh();
    for (k, c) in controls.iter().enumerate() {
        if world.step(c).is_err() || (k + 1) % 500 == 0 {
            world = fresh();
        }
    }
    controls.len() as f64 / start.elapsed().as_secs_f64()
}

/// Microseconds per call of `observe`.
fn time_observe(mut observe: impl FnMut(), calls: usize) -> f64 {
    let start = Instant::now();
    for _ in 0..calls {
        observe();
    }
    start.elapsed().as_secs_f64() * 1e6 / calls as f64
}

/// Runs the env bench: `runs` runs of `steps` random-control steps per
/// scene, medians.
pub fn env(model: &RobotModel, config: &PhysicsConfig, runs: usize, steps: usize) -> EnvBench {
    use crate::env::gather::AntGather;
    use crate::env::maze::AntMaze;
    use crate::env::{Env, Mode};
    use crate::sim::scene::Scene;
    let controls = random_controls(model, steps, 1);
    let Ok(Scene::Maze(maze)) = crate::env::scenes::load("maze") else {
        unreachable!("built-in maze")
    };
    let Ok(Scene::Gather(gather)) = crate::env::scenes::load("gather") else {
        unreachable!("built-in gather")
    };
    let mut maze_env = AntMaze::new(maze.clone(), model.clone(), config.clone(), Mode::Training);
    let mut gather_env = AntGather::new(gather.clone(), model.clone(), config.clone());
    let (maze_walls, gather_walls) = (maze.walls(), gather.arena.walls());
    let mut rates = [const { Vec::new() }; 5];
    for _ in 0..runs {
        rates[0].push(time_physics(model, config, &controls));
        rates[1].push(time_env(&mut maze_env, &controls));
        rates[2].push(time_env(&mut gather_env, &controls));
        rates[3].push(time_walls(model, config, &maze_walls, &controls));
        rates[4].push(time_walls(model, config, &gather_walls, &controls));
    }
    let [bare, maze_rate, gather_rate, maze_physics, gather_physics] = rates.map(|r| median(&r));
    // Logic alone, on a mid-episode state.
    maze_env.reset(1);
    gather_env.reset(1);
    for c in controls.iter().take(100) {
        maze_env.step(c);
        gather_env.step(c);
    }
    let maze_observe_us = time_observe(|| maze_env.observe(), 20_000);
    let gather_observe_us = time_observe(|| gather_env.observe(), 20_000);
    EnvBench {
        bare_env_steps_per_s: bare,
        maze_env_steps_per_s: maze_rate,
        gather_env_steps_per_s: gather_rate,
        maze_physics_env_steps_per_s: maze_physics,
        gather_physics_env_steps_per_s: gather_physics,
        maze_logic_share: maze_observe_us * 1e-6 * maze_rate,
        gather_logic_share: gather_observe_us * 1e-6 * gather_rate,
    }
}

/// Result of `shes bench rollout`.
#[derive(Debug, Serialize)]
pub struct RolloutBench {
    /// Whole SHES generations on Ant Gather (physics, sensors, both
    /// networks, ES bookkeeping), env steps/s, median per generation.
    pub rollout_1thread_env_steps_per_s: f64,
    pub rollout_2threads_env_steps_per_s: f64,
    /// 2 threads over 1.
    pub rollout_thread_scaling: f64,
    pub rollout_policies: usize,
    pub rollout_episode_steps: u64,
    /// MuJoCo's bare physics (tools/mujoco_bench.py, 5,000 env steps) run
    /// right after each one-thread generation, in run order, when `import
    /// mujoco` works; kept only when every generation got its run. Named
    /// apart from [`PhysicsBench`]'s, since `bench all --json` prints both
    /// in one object.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub rollout_mujoco_runs_env_steps_per_s: Vec<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rollout_mujoco_version: Option<String>,
    /// One thread's generations over MuJoCo's bare physics, paired run by
    /// run (see [`PhysicsBench::ratio_to_mujoco`]): the bar of a whole
    /// rollout, networks and scene included, against MuJoCo stepping the
    /// robot alone.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rollout_1thread_to_mujoco: Option<f64>,
}

/// Times `runs` SHES generations on 1 and on 2 threads: 32 rollouts of one
/// 200-step Gather episode each, the paper's networks, a 10 M-value table;
/// and, when MuJoCo is there, a MuJoCo run after each one-thread generation
/// to pair it with.
pub fn rollout(model: &RobotModel, runs: usize) -> Result<RolloutBench> {
    use crate::es::evaluator::{Threads, step};
    use crate::train::TrainConfig;
    use std::sync::atomic::AtomicBool;
    let config = TrainConfig {
        policies: 32,
        episodes: 1,
        episode_steps: 200,
        noise_table_size: 10_000_000,
        ..TrainConfig::default()
    };
    let scene = crate::env::scenes::load("gather")?;
    let resolved = config.resolve()?;
    let world = resolved.scenario(scene, model.clone());
    let cancel = AtomicBool::new(false);
    let learner = crate::train::learner::build(&resolved, &world)?;
    let noise = crate::es::NoiseTable::new(resolved.es.noise_table_size, resolved.es.noise_seed);
    // Each generation's env steps/s on `threads` threads, `after_each` run
    // after each generation.
    let rates = |threads: usize, after_each: &mut dyn FnMut()| -> Result<Vec<f64>> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        let mut state = learner.initial_state();
        let mut rates = Vec::with_capacity(runs);
        for _ in 0..runs {
            let start = Instant::now();
            let (next, m) = pool
                .install(|| {
                    step(
                        learner.as_ref(),
                        &Threads::default(),
                        &state,
                        &noise,
                        &cancel,
                    )
                })
                .expect("not cancelled");
            rates.push(m.generation_env_steps as f64 / start.elapsed().as_secs_f64());
            state = next;
            after_each();
        }
        Ok(rates)
    };
    let mujoco_version = mujoco_version();
    let mut mujoco_runs = Vec::with_capacity(runs);
    let warm_up = random_controls(model, 500, 1);
    // As in `physics`: a run right after a MuJoCo process starts cold.
    let warm = || time_physics(model, &PhysicsConfig::default(), &warm_up);
    warm();
    let one = rates(1, &mut || {
        if mujoco_version.is_some()
            && let Ok(m) = mujoco_bench(5000)
        {
            mujoco_runs.push(m.env_steps_per_s);
            warm();
        }
    })?;
    let two = median(&rates(2, &mut || {})?);
    let rollout_1thread_to_mujoco = paired_ratio(&one, &mujoco_runs);
    let paired = rollout_1thread_to_mujoco.is_some();
    let one = median(&one);
    Ok(RolloutBench {
        rollout_1thread_env_steps_per_s: one,
        rollout_2threads_env_steps_per_s: two,
        rollout_thread_scaling: two / one,
        rollout_policies: config.policies,
        rollout_episode_steps: config.episode_steps,
        rollout_mujoco_runs_env_steps_per_s: if paired { mujoco_runs } else { Vec::new() },
        rollout_mujoco_version: mujoco_version.filter(|_| paired),
        rollout_1thread_to_mujoco,
    })
}

#[cfg(test)]
mod tests {
    use super::paired_ratio;

    #[test]
    fn a_ratio_needs_every_run_paired() {
        // Ratios 2.0, 1.0 and 0.5: their median.
        assert_eq!(paired_ratio(&[4.0, 2.0, 1.0], &[2.0, 2.0, 2.0]), Some(1.0));
        // Ratios 3.0, 3.0 and 0.5: their median, not the ratio of the
        // medians (3.0 / 2.0).
        assert_eq!(paired_ratio(&[3.0, 9.0, 1.0], &[1.0, 3.0, 2.0]), Some(3.0));
        // A MuJoCo run that failed, or none at all: no ratio.
        assert_eq!(paired_ratio(&[4.0, 2.0], &[2.0]), None);
        assert_eq!(paired_ratio(&[4.0], &[]), None);
        assert_eq!(paired_ratio(&[], &[]), None);
    }
}
