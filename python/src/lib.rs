//! `shes._core`: the Rust side of the Python package. The Gymnasium
//! classes in `shes/` wrap these; every number comes from the `shes` crate.
//!
//! - [`Env`]: one env of a scenario (scene, robot, episode length).
//! - [`VecEnv`]: N of them stepped on Rust threads, with autoreset.
//! - [`Policy`]: a checkpoint's trained policies, one step at a time.
//! - `train`, `eval`: the trainer and the evaluation protocol.
//!
//! Long calls release the GIL; `train` watches for Ctrl-C.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyKeyboardInterrupt, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use shes::app::raster;
use shes::env::{Env as RustEnv, Info, Mode, Scenario};
use shes::rng::derive_seed;
use shes::sim::physics::{Solver, StaticBox};
use shes::sim::robot::RobotFiles;
use shes::train::session::{Session, Start};
use shes::train::{NewBits, TrainConfig, Trained};
use shes::train::{Outcome, learner::Actor};

/// An error for Python, with its whole chain.
fn value_error(e: impl Into<anyhow::Error>) -> PyErr {
    PyValueError::new_err(format!("{:#}", e.into()))
}

/// The robot: both files, or the built-in Ant.
fn robot_files(urdf: Option<PathBuf>, params: Option<PathBuf>) -> PyResult<RobotFiles> {
    match (urdf, params) {
        (None, None) => Ok(RobotFiles::ant()),
        (Some(u), Some(p)) => RobotFiles::read(&u, &p).map_err(value_error),
        _ => Err(PyValueError::new_err(
            "robot_urdf and robot_params go together: give both or neither",
        )),
    }
}

/// The robot's files when both are given (`None`: the caller's default).
fn given_robot(urdf: Option<PathBuf>, params: Option<PathBuf>) -> PyResult<Option<RobotFiles>> {
    match (&urdf, &params) {
        (None, None) => Ok(None),
        _ => robot_files(urdf, params).map(Some),
    }
}

/// A scenario from a built-in scene name or a scene file.
fn scenario(scene: &str, robot: RobotFiles, episode_steps: Option<u64>) -> PyResult<Scenario> {
    let (text, file) = shes::env::scenes::text(scene).map_err(value_error)?;
    let mut parsed = shes::env::scenes::parse(&text, &file).map_err(value_error)?;
    if let Some(n) = episode_steps {
        if n == 0 {
            return Err(PyValueError::new_err("episode_steps must be at least 1"));
        }
        parsed = parsed.with_episode_steps(n);
    }
    let model = robot.model().map_err(value_error)?;
    Ok(Scenario::new(parsed, model))
}

/// A solver by its config name.
fn solver_named(name: &str) -> PyResult<Solver> {
    match name {
        "rapier" => Ok(Solver::Rapier),
        "mujoco" => Ok(Solver::Mujoco),
        _ => Err(PyValueError::new_err(format!(
            "solver {name:?}: the solvers are \"rapier\" and \"mujoco\""
        ))),
    }
}

fn mode(evaluation: bool) -> Mode {
    if evaluation {
        Mode::Evaluation
    } else {
        Mode::Training
    }
}

/// An env's info as a dict (the same fields as the Rust `Info`).
fn info_dict<'py>(py: Python<'py>, info: &Info) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", info.t)?;
    d.set_item("torso", info.torso.to_vec())?;
    d.set_item("yaw", info.yaw)?;
    d.set_item("failed", info.failed)?;
    d.set_item("distance", info.distance)?;
    d.set_item("success", info.success)?;
    d.set_item("apples", info.apples)?;
    d.set_item("bombs", info.bombs)?;
    d.set_item("best_total", info.best_total)?;
    d.set_item("goals_set", info.goals_set)?;
    d.set_item("goals_reached", info.goals_reached)?;
    d.set_item("goal_distance", info.goal_distance)?;
    d.set_item("goal_progress", info.goal_progress)?;
    Ok(d)
}

/// The info after a reset: the torso where it stands, all else zero.
fn reset_info(env: &dyn RustEnv) -> Info {
    let (torso, yaw) = env.torso_pose();
    Info {
        torso,
        yaw,
        ..Info::default()
    }
}

/// One env: `Env(scene="maze", robot_urdf=None, robot_params=None,
/// episode_steps=None, evaluation=False)`.
#[pyclass(unsendable, module = "shes._core")]
struct Env {
    scenario: Scenario,
    walls: Vec<StaticBox>,
    env: Box<dyn RustEnv>,
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (scene = "maze", robot_urdf = None, robot_params = None, episode_steps = None, evaluation = false, solver = None))]
    fn new(
        scene: &str,
        robot_urdf: Option<PathBuf>,
        robot_params: Option<PathBuf>,
        episode_steps: Option<u64>,
        evaluation: bool,
        solver: Option<&str>,
    ) -> PyResult<Env> {
        let mut scenario = scenario(scene, robot_files(robot_urdf, robot_params)?, episode_steps)?;
        if let Some(name) = solver {
            scenario.physics.solver = solver_named(name)?;
        }
        let env = scenario.env(mode(evaluation));
        Ok(Env {
            walls: scenario.scene.walls(),
            scenario,
            env,
        })
    }

    #[getter]
    fn obs_size(&self) -> usize {
        self.env.obs_size()
    }

    #[getter]
    fn action_size(&self) -> usize {
        self.env.action_size()
    }

    /// Each actuator's (low, high) torque.
    #[getter]
    fn action_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let a = &self.scenario.robot.actuators;
        (
            a.iter().map(|a| a.ctrl_range[0]).collect(),
            a.iter().map(|a| a.ctrl_range[1]).collect(),
        )
    }

    /// Each observation value's (low, high).
    #[getter]
    fn obs_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        self.env.obs_bounds().into_iter().unzip()
    }

    /// Where the robot's qpos and qvel lie in the observation.
    #[getter]
    fn robot_obs(&self) -> (usize, usize) {
        let r = self.env.robot_obs();
        (r.start, r.end)
    }

    /// The episode limit in steps.
    #[getter]
    fn episode_steps(&self) -> u64 {
        self.scenario.scene.episode_steps()
    }

    /// Starts an episode from `seed`: (observation, info).
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        let obs = self.env.reset(seed).to_vec();
        let info = reset_info(self.env.as_ref());
        Ok((obs.into_pyarray(py), info_dict(py, &info)?))
    }

    /// One step: (observation, reward, terminated, truncated, info).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let action = action.as_slice().map_err(value_error)?;
        if action.len() != self.env.action_size() {
            return Err(PyValueError::new_err(format!(
                "an action has {} values, not {}",
                self.env.action_size(),
                action.len()
            )));
        }
        let step = self.env.step(action);
        let (reward, terminated, truncated, info) =
            (step.reward, step.terminated, step.truncated, step.info);
        let obs = step.obs.to_vec().into_pyarray(py);
        Ok((obs, reward, terminated, truncated, info_dict(py, &info)?))
    }

    /// The robot's state, MuJoCo's layout: `(qpos, qvel)`.
    fn state<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let s = self.env.state();
        (s.qpos.into_pyarray(py), s.qvel.into_pyarray(py))
    }

    /// Puts the robot in `qpos`, `qvel` (MuJoCo's layout); the episode's
    /// clock, objects and goals stay.
    fn set_state(
        &mut self,
        qpos: PyReadonlyArray1<'_, f64>,
        qvel: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<()> {
        let (qpos, qvel) = (
            qpos.as_slice().map_err(value_error)?,
            qvel.as_slice().map_err(value_error)?,
        );
        self.env.set_state(qpos, qvel).map_err(value_error)
    }

    /// Gather's apples and bombs of this episode: `(x, y, is_apple,
    /// eaten_at)` each, `eaten_at` the step it was eaten or `None`; empty
    /// in the other scenes.
    fn objects(&self) -> Vec<(f64, f64, bool, Option<u64>)> {
        self.env
            .objects()
            .iter()
            .map(|o| (o.position[0], o.position[1], o.apple, o.eaten_at))
            .collect()
    }

    /// A top-down RGB frame, `height` × `width` × 3 bytes.
    #[pyo3(signature = (width = 480, height = 480))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        width: usize,
        height: usize,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        if !(1..=8192).contains(&width) || !(1..=8192).contains(&height) {
            return Err(PyValueError::new_err(
                "width and height must be in 1..=8192",
            ));
        }
        let pixels = raster::top_down(self.env.as_ref(), &self.walls, width, height);
        pixels.into_pyarray(py).reshape([height, width, 3])
    }
}

/// N envs of one scenario stepped on Rust threads, with autoreset:
/// `VecEnv(n, scene=..., ..., threads=None)`. An env whose episode ended
/// is reset on its next step (Gymnasium's next-step autoreset), which then
/// returns the new episode's first observation, reward 0 and
/// terminated = truncated = False. Env i's k-th episode (k from 0) has seed
/// `derive_seed(derive_seed(seed, i), k)`, so the run is the same for any
/// thread count.
#[pyclass(unsendable, module = "shes._core")]
struct VecEnv {
    envs: Vec<Box<dyn RustEnv>>,
    obs: Vec<f32>,
    /// Per env: its episode count so far, and whether it ended last step.
    episodes: Vec<u64>,
    ended: Vec<bool>,
    seed: u64,
    pool: rayon::ThreadPool,
}

impl VecEnv {
    /// The seed of env `i`'s episode `k`.
    fn episode_seed(&self, i: usize, k: u64) -> u64 {
        derive_seed(derive_seed(self.seed, i as u64), k)
    }
}

#[pymethods]
impl VecEnv {
    #[new]
    #[pyo3(signature = (n, scene = "maze", robot_urdf = None, robot_params = None, episode_steps = None, evaluation = false, threads = None))]
    fn new(
        n: usize,
        scene: &str,
        robot_urdf: Option<PathBuf>,
        robot_params: Option<PathBuf>,
        episode_steps: Option<u64>,
        evaluation: bool,
        threads: Option<usize>,
    ) -> PyResult<VecEnv> {
        if !(1..=65_536).contains(&n) {
            return Err(PyValueError::new_err("n must be in 1..=65536"));
        }
        let scenario = scenario(scene, robot_files(robot_urdf, robot_params)?, episode_steps)?;
        let envs: Vec<_> = (0..n).map(|_| scenario.env(mode(evaluation))).collect();
        let mut builder = rayon::ThreadPoolBuilder::new();
        if let Some(t) = threads {
            if t == 0 {
                return Err(PyValueError::new_err("threads must be at least 1"));
            }
            builder = builder.num_threads(t);
        }
        let obs_size = envs[0].obs_size();
        Ok(VecEnv {
            obs: vec![0.0; n * obs_size],
            episodes: vec![0; n],
            ended: vec![false; n],
            seed: 0,
            pool: builder.build().map_err(value_error)?,
            envs,
        })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// Resets every env: env i starts its first episode from
    /// `derive_seed(seed, i)`'s stream. Returns the (n, obs) observations.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.seed = seed;
        self.episodes.iter_mut().for_each(|e| *e = 0);
        self.ended.iter_mut().for_each(|e| *e = false);
        let seeds: Vec<u64> = (0..self.envs.len())
            .map(|i| self.episode_seed(i, 0))
            .collect();
        let obs_size = self.envs[0].obs_size();
        let (envs, obs, pool) = (&mut self.envs, &mut self.obs, &self.pool);
        py.detach(|| {
            pool.install(|| {
                envs.par_iter_mut()
                    .zip(obs.par_chunks_mut(obs_size))
                    .zip(seeds)
                    .for_each(|((env, out), seed)| out.copy_from_slice(env.reset(seed)));
            })
        });
        self.obs
            .clone()
            .into_pyarray(py)
            .reshape([self.envs.len(), obs_size])
    }

    /// Steps every env with its row of `actions` (n, action_size): the
    /// (n, obs) observations, rewards, terminated and truncated flags.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let n = self.envs.len();
        let (obs_size, action_size) = (self.envs[0].obs_size(), self.envs[0].action_size());
        let shape = actions.shape().to_vec();
        if shape != [n, action_size] {
            return Err(PyValueError::new_err(format!(
                "actions have shape {shape:?}, not [{n}, {action_size}]"
            )));
        }
        let actions = actions.as_slice().map_err(value_error)?;
        let seeds: Vec<Option<u64>> = (0..n)
            .map(|i| self.ended[i].then(|| self.episode_seed(i, self.episodes[i] + 1)))
            .collect();
        let mut results = vec![(0.0f64, false, false); n];
        let (envs, obs, pool) = (&mut self.envs, &mut self.obs, &self.pool);
        py.detach(|| {
            pool.install(|| {
                envs.par_iter_mut()
                    .zip(obs.par_chunks_mut(obs_size))
                    .zip(actions.par_chunks(action_size))
                    .zip(seeds.par_iter())
                    .zip(results.par_iter_mut())
                    .for_each(|((((env, out), action), seed), result)| match seed {
                        Some(s) => {
                            out.copy_from_slice(env.reset(*s));
                            *result = (0.0, false, false);
                        }
                        None => {
                            let step = env.step(action);
                            *result = (step.reward, step.terminated, step.truncated);
                            out.copy_from_slice(step.obs);
                        }
                    });
            })
        });
        for ((ended, episodes), result) in
            self.ended.iter_mut().zip(&mut self.episodes).zip(&results)
        {
            if *ended {
                *episodes += 1;
            }
            *ended = result.1 || result.2;
        }
        let obs = self.obs.clone().into_pyarray(py).reshape([n, obs_size])?;
        let rewards: Vec<f64> = results.iter().map(|r| r.0).collect();
        let terminated: Vec<bool> = results.iter().map(|r| r.1).collect();
        let truncated: Vec<bool> = results.iter().map(|r| r.2).collect();
        Ok((
            obs,
            rewards.into_pyarray(py),
            terminated.into_pyarray(py),
            truncated.into_pyarray(py),
        ))
    }
}

/// A checkpoint's trained policies: `Policy(path, robot_urdf=None,
/// robot_params=None)`.
#[pyclass(unsendable, module = "shes._core")]
struct Policy {
    actor: Box<dyn Actor>,
    scene: String,
    method: String,
    generation: u64,
    solver: Solver,
    inputs: usize,
    outputs: usize,
}

#[pymethods]
impl Policy {
    #[new]
    #[pyo3(signature = (path, robot_urdf = None, robot_params = None))]
    fn new(
        py: Python<'_>,
        path: PathBuf,
        robot_urdf: Option<PathBuf>,
        robot_params: Option<PathBuf>,
    ) -> PyResult<Policy> {
        let robot = given_robot(robot_urdf, robot_params)?;
        let trained = Trained::open(&path, robot).map_err(value_error)?;
        // A checkpoint trained on other bits acts a little otherwise here
        // (a UserWarning, as `shes eval` warns); one from before checkpoints
        // recorded their bits loads quietly.
        if trained.bits.is_some()
            && let Some(warning) = trained.bits_warning(&path).map_err(value_error)?
        {
            let message = std::ffi::CString::new(warning).map_err(value_error)?;
            let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
            PyErr::warn(py, category.as_any(), &message, 1)?;
        }
        let Trained {
            config,
            world,
            learner,
            state,
            ..
        } = trained;
        let probe = world.env(Mode::Evaluation);
        Ok(Policy {
            actor: learner.actor(&state),
            scene: config.scene.clone(),
            method: config.method.name().to_string(),
            generation: state[0].generation,
            solver: world.physics.solver,
            inputs: probe.obs_size(),
            outputs: probe.action_size(),
        })
    }

    #[getter]
    fn scene(&self) -> String {
        self.scene.clone()
    }

    /// "shes" or "es".
    #[getter]
    fn method(&self) -> String {
        self.method.clone()
    }

    #[getter]
    fn generation(&self) -> u64 {
        self.generation
    }

    /// The solver it was trained on: "mujoco" or "rapier" (every run from
    /// before the mujoco solver). Play it in `ShesEnv(solver=...)` of it.
    #[getter]
    fn solver(&self) -> &'static str {
        self.solver.name()
    }

    /// Forgets the episode: call at every env reset.
    fn reset(&mut self) {
        self.actor.reset();
    }

    /// The torques for `obs`, with the torso at `torso` ([x, y, z] or
    /// [x, y]) facing `yaw`: the env info's "torso" and "yaw".
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        obs: PyReadonlyArray1<'py, f32>,
        torso: Vec<f64>,
        yaw: f64,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let obs = obs.as_slice().map_err(value_error)?;
        if obs.len() != self.inputs {
            return Err(PyValueError::new_err(format!(
                "an observation of this policy's scene has {} values, not {}",
                self.inputs,
                obs.len()
            )));
        }
        if torso.len() < 2 {
            return Err(PyValueError::new_err("torso needs at least x and y"));
        }
        let mut action = vec![0.0f32; self.outputs];
        self.actor.act(obs, [torso[0], torso[1]], yaw, &mut action);
        Ok(action.into_pyarray(py))
    }
}

/// Trains with the GIL released, as `shes train` does: a new run of the
/// config (the defaults, then `config_file`'s keys, then `config`'s, a TOML
/// table's text) in `out`, or the run `resume` names; Ctrl-C stops it
/// after the last completed generation is checkpointed and raises
/// KeyboardInterrupt. Returns the run folder.
#[pyfunction]
#[pyo3(signature = (config = None, config_file = None, out = None, resume = None, generations = None, threads = None, quiet = true))]
#[allow(clippy::too_many_arguments)]
fn train(
    py: Python<'_>,
    config: Option<String>,
    config_file: Option<PathBuf>,
    out: Option<PathBuf>,
    resume: Option<PathBuf>,
    generations: Option<u64>,
    threads: Option<usize>,
    quiet: bool,
) -> PyResult<String> {
    let start = match resume {
        Some(dir) => Start::Resume {
            dir,
            robot: None,
            new_bits: NewBits::Refuse,
        },
        None => Start::New {
            config: python_config(config.as_deref(), config_file.as_deref())
                .map_err(value_error)?,
            dir: out,
            robot: None,
        },
    };
    let session = Session {
        generations: generations.unwrap_or(shes::train::session::DEFAULT_GENERATIONS),
        threads,
        quiet,
    };
    let cancel = Arc::new(AtomicBool::new(false));
    let session = {
        let cancel = cancel.clone();
        std::thread::spawn(move || shes::train::session::train(start, &session, &cancel))
    };
    // Python sees signals only on its main thread, between bytecodes: poll.
    let mut interrupted = None;
    while !session.is_finished() {
        py.detach(|| std::thread::sleep(std::time::Duration::from_millis(50)));
        if let Err(e) = py.check_signals() {
            cancel.store(true, Ordering::SeqCst);
            interrupted.get_or_insert(e);
        }
    }
    let (outcome, dir) = session
        .join()
        .map_err(|_| PyValueError::new_err("the trainer panicked"))?
        .map_err(value_error)?;
    match (outcome, interrupted) {
        (Outcome::Interrupted, Some(e)) => Err(e),
        (Outcome::Interrupted, None) => Err(PyKeyboardInterrupt::new_err(format!(
            "interrupted: {} holds the last completed generation",
            dir.display()
        ))),
        (Outcome::Finished, _) => Ok(dir.display().to_string()),
    }
}

/// The defaults, then `file`'s keys, then those of the TOML table `text`
/// (each as `--set` would set it: an unknown key or a bad value is an
/// error naming it).
fn python_config(text: Option<&str>, file: Option<&Path>) -> anyhow::Result<TrainConfig> {
    let mut config = match file {
        Some(path) => {
            TrainConfig::from_file(&shes::fsutil::read_text(path)?, &path.display().to_string())?
        }
        None => TrainConfig::default(),
    };
    if let Some(text) = text {
        config.set_all(text, "config")?;
    }
    Ok(config)
}

/// The evaluation protocol on a checkpoint, as `shes eval --json` prints it
/// (a JSON text).
#[pyfunction]
#[pyo3(signature = (checkpoint, episodes = 10, seed = None, threads = None, robot_urdf = None, robot_params = None))]
fn eval(
    py: Python<'_>,
    checkpoint: PathBuf,
    episodes: usize,
    seed: Option<u64>,
    threads: Option<usize>,
    robot_urdf: Option<PathBuf>,
    robot_params: Option<PathBuf>,
) -> PyResult<String> {
    let robot = given_robot(robot_urdf, robot_params)?;
    py.detach(|| -> anyhow::Result<String> {
        let trained = Trained::open(Path::new(&checkpoint), robot)?;
        let pool = shes::es::evaluator::thread_pool(threads)?;
        let report = pool.install(|| trained.evaluate(episodes, seed, None))?;
        Ok(trained.eval_json(&report)?.to_string())
    })
    .map_err(value_error)
}

/// A checkpoint's policies in `shes export`'s schema (a JSON text).
#[pyfunction]
#[pyo3(signature = (checkpoint, robot_urdf = None, robot_params = None))]
fn export(
    checkpoint: PathBuf,
    robot_urdf: Option<PathBuf>,
    robot_params: Option<PathBuf>,
) -> PyResult<String> {
    let robot = given_robot(robot_urdf, robot_params)?;
    let trained = Trained::open(&checkpoint, robot).map_err(value_error)?;
    Ok(trained
        .learner
        .export(&trained.config.scene, &trained.state)
        .to_string())
}

/// The seed `shes eval` gives evaluation episode `episode` of run seed
/// `seed` (to replay one in Python).
#[pyfunction]
fn evaluation_seed(seed: u64, episode: usize) -> u64 {
    shes::es::method::evaluation_seed(seed, episode)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<VecEnv>()?;
    m.add_class::<Policy>()?;
    m.add_function(wrap_pyfunction!(train, m)?)?;
    m.add_function(wrap_pyfunction!(eval, m)?)?;
    m.add_function(wrap_pyfunction!(export, m)?)?;
    m.add_function(wrap_pyfunction!(evaluation_seed, m)?)?;
    m.add_function(wrap_pyfunction!(derive_seed_py, m)?)?;
    m.add_function(wrap_pyfunction!(scenes, m)?)?;
    Ok(())
}

/// `scenes()`: the built-in scenes as (Gymnasium id, scene name), from
/// the Rust registry (what `import shes` registers).
#[pyfunction]
fn scenes() -> Vec<(&'static str, &'static str)> {
    shes::env::scenes::SCENES
        .iter()
        .map(|e| (e.gym_id, e.name))
        .collect()
}

/// `derive_seed(seed, index)`: the sub-seeds the vectorised env uses.
#[pyfunction(name = "derive_seed")]
fn derive_seed_py(seed: u64, index: u64) -> u64 {
    derive_seed(seed, index)
}
