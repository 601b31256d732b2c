//! What a run trains, built from its configuration: the SHES hierarchy or
//! the flat S-ES baseline, on a scene's env; one generation at a time, the
//! evaluation protocol, and the checkpoint's states.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use rayon::prelude::*;
use serde::Serialize;

use super::config::{Method, TrainConfig};
use crate::env::{self, Env, Mode};
use crate::es::task::{Episode, EpisodeContext, EpisodeFailure, episode_seed, evaluate};
use crate::es::{EsState, NoiseTable, Strategy, Tally, Task};
use crate::hrl::shes::{Shes, ShesState};
use crate::hrl::{Hierarchy, Policies, PrimitiveObs, Scratch, run_episode};
use crate::physics::PhysicsConfig;
use crate::policy::{Init, Mlp, ObsStats};
use crate::robot::RobotModel;
use crate::scene::Scene;

/// Makes a training env of the run's scene.
pub type EnvFactory = Box<dyn Fn() -> Box<dyn Env> + Send + Sync>;

/// The scene, robot and physics a run's envs are made of.
#[derive(Clone)]
pub struct Scenario {
    pub scene: Scene,
    pub robot: RobotModel,
    pub physics: PhysicsConfig,
}

impl Scenario {
    /// The scene with the config's episode length.
    pub fn new(config: &TrainConfig, scene: Scene, robot: RobotModel) -> Scenario {
        Scenario {
            scene: scene.with_episode_steps(config.episode_steps),
            robot,
            physics: PhysicsConfig::default(),
        }
    }

    pub fn env(&self, mode: Mode) -> Box<dyn Env> {
        env::make(&self.scene, &self.robot, &self.physics, mode)
    }

    fn factory(&self, mode: Mode) -> EnvFactory {
        let world = self.clone();
        Box::new(move || world.env(mode))
    }

    /// An episode's evaluation score: Gather apples − bombs, Maze success,
    /// Flagrun the share of its flags reached.
    pub fn score(&self, last: &env::Info) -> f64 {
        match self.scene {
            Scene::Gather(_) => f64::from(last.apples) - f64::from(last.bombs),
            Scene::Maze(_) => f64::from(u8::from(last.success)),
            Scene::Flagrun(_) => f64::from(last.goals_reached) / f64::from(last.goals_set.max(1)),
        }
    }

    /// What [`Scenario::score`] measures, in words.
    pub fn score_meaning(&self) -> &'static str {
        match self.scene {
            Scene::Gather(_) => "apples - bombs",
            Scene::Maze(_) => "success rate at the evaluation target",
            Scene::Flagrun(_) => "share of flags reached",
        }
    }

    /// Gather: an episode's score as the authors' code reports it (Table 1),
    /// the best running total of apples − bombs. `None` for the others,
    /// whose score is the same either way.
    pub fn score_best(&self, last: &env::Info) -> Option<f64> {
        match self.scene {
            Scene::Gather(_) => Some(last.best_total as f64),
            Scene::Maze(_) | Scene::Flagrun(_) => None,
        }
    }
}

/// The flat baseline: one tanh MLP from the env observation to the torques.
pub struct FlatTask {
    pub policy: Mlp,
    pub init: Init,
    make_env: EnvFactory,
    cancel: Arc<AtomicBool>,
    /// Episodes finished in the generation under way (for progress).
    episodes_done: AtomicU64,
}

impl Task for FlatTask {
    fn num_params(&self) -> usize {
        self.policy.num_params()
    }
    fn obs_dim(&self) -> usize {
        self.policy.inputs()
    }
    fn initial_params(&self, seed: u64) -> Vec<f32> {
        self.policy.init(self.init, seed)
    }
    fn episode(
        &self,
        params: &[f32],
        ctx: &EpisodeContext,
        obs: Option<&mut ObsStats>,
    ) -> Result<Episode, EpisodeFailure> {
        if self.cancel.load(Ordering::Relaxed) {
            return Err(EpisodeFailure {
                steps: 0,
                reason: "cancelled".into(),
            });
        }
        let mut env = (self.make_env)();
        let out = flat_episode(&self.policy, env.as_mut(), params, ctx, obs, None);
        self.episodes_done.fetch_add(1, Ordering::Relaxed);
        if out.failed {
            return Err(EpisodeFailure {
                steps: out.steps,
                reason: "physics failure".into(),
            });
        }
        Ok(Episode {
            ret: out.ret,
            steps: out.steps,
            tally: out.tally(),
        })
    }
}

/// One episode of a flat policy.
struct FlatOutcome {
    ret: f64,
    steps: u64,
    /// The last step's info, and how the episode ended.
    last: env::Info,
    failed: bool,
    terminated: bool,
}

impl FlatOutcome {
    /// Its diagnostics (goals: Flagrun's flags).
    fn tally(&self) -> Tally {
        Tally {
            terminated: u64::from(self.terminated),
            goals_set: u64::from(self.last.goals_set),
            goals_reached: u64::from(self.last.goals_reached),
            goal_distance_sum: self.last.goal_distance,
            goal_progress_sum: self.last.goal_progress,
            ..Tally::default()
        }
    }
}

/// Runs one episode of a flat policy; pushes its observations into `obs`
/// and tells `moved` the torso at reset and after every step, when given.
fn flat_episode(
    policy: &Mlp,
    env: &mut dyn Env,
    params: &[f32],
    ctx: &EpisodeContext,
    mut obs: Option<&mut ObsStats>,
    mut moved: Option<&mut dyn FnMut([f64; 2])>,
) -> FlatOutcome {
    use rand::SeedableRng;
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(crate::es::noise::derive_seed(
        ctx.seed, 0xAC71,
    ));
    let mut scratch = policy.scratch();
    let mut input = vec![0.0f32; policy.inputs()];
    let mut raw = env.reset(ctx.seed).to_vec();
    let (start, _) = env.torso_pose();
    if let Some(m) = moved.as_mut() {
        m([start[0], start[1]]);
    }
    let mut torques = vec![0.0f32; policy.outputs()];
    let mut action = vec![0.0f64; policy.outputs()];
    let mut out = FlatOutcome {
        ret: 0.0,
        steps: 0,
        last: env::Info::default(),
        failed: false,
        terminated: false,
    };
    loop {
        if let Some(o) = obs.as_deref_mut() {
            o.push(&raw);
        }
        ctx.obs_norm.apply(&raw, &mut input);
        policy.forward(params, &input, &mut scratch, &mut torques);
        for (a, &t) in action.iter_mut().zip(&torques) {
            let noise = if ctx.action_noise > 0.0 {
                ctx.action_noise * crate::policy::mlp::standard_normal(&mut rng)
            } else {
                0.0
            };
            *a = f64::from(t + noise);
        }
        let step = env.step(&action);
        out.steps += 1;
        out.last = step.info;
        if let Some(m) = moved.as_mut() {
            m([step.info.torso[0], step.info.torso[1]]);
        }
        if step.info.failed {
            out.failed = true;
            return out;
        }
        out.ret += step.reward;
        if step.terminated || step.truncated {
            out.terminated = step.terminated;
            return out;
        }
        raw.copy_from_slice(step.obs);
    }
}

/// What is trained.
pub enum Learner {
    Shes(Shes<EnvFactory>),
    Flat { strategy: Strategy, task: FlatTask },
}

/// Its state; a checkpoint holds these ES states in order.
#[derive(Clone, Debug, PartialEq)]
pub enum LearnerState {
    Shes(ShesState),
    Flat(EsState),
}

impl LearnerState {
    pub fn generation(&self) -> u64 {
        match self {
            LearnerState::Shes(s) => s.generation(),
            LearnerState::Flat(s) => s.generation,
        }
    }

    pub fn env_steps(&self) -> u64 {
        match self {
            LearnerState::Shes(s) => s.env_steps(),
            LearnerState::Flat(s) => s.env_steps,
        }
    }

    pub fn es_states(&self) -> Vec<&EsState> {
        match self {
            LearnerState::Shes(s) => vec![&s.controller, &s.primitive],
            LearnerState::Flat(s) => vec![s],
        }
    }
}

/// One generation's figures (one metrics.jsonl line, with the run's
/// timing and evaluation added). Rates and means are `None` where nothing
/// was counted (no goals in a flat Maze run, say).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GenerationMetrics {
    pub generation: u64,
    pub env_steps: u64,
    pub generation_env_steps: u64,
    /// SHES: the controller's (env return); ES: the policy's.
    pub controller_fitness_mean: f64,
    pub controller_fitness_max: f64,
    /// SHES only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub primitive_fitness_mean: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub primitive_fitness_max: Option<f64>,
    pub failed_rollouts: u64,
    /// Over the episodes that finished: their mean length, and the share
    /// the env ended early (falls).
    pub mean_episode_steps: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub termination_rate: Option<f64>,
    /// Goals (SHES: the controller's; Flagrun: the flags) reached over goals
    /// set, the mean distance d_c a goal was set at, and the mean progress
    /// 1 − d/d_c at a goal's last step.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal_reach_rate: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_goal_distance: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_goal_progress: Option<f64>,
    /// SHES: the share of controller outputs with |tanh| > 0.99.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller_saturation: Option<f64>,
    /// ‖θ‖ after the update and ‖Δθ‖ of it (SHES: the controller's; ES: the
    /// policy's), and the primitive's.
    pub controller_theta_norm: f64,
    pub controller_step_norm: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub primitive_theta_norm: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub primitive_step_norm: Option<f64>,
}

impl GenerationMetrics {
    /// The diagnostics part from the generation's tally.
    #[allow(clippy::too_many_arguments)]
    fn new(
        generation: u64,
        env_steps: u64,
        generation_env_steps: u64,
        controller_fitness: (f64, f64),
        primitive_fitness: Option<(f64, f64)>,
        failed_rollouts: u64,
        tally: &Tally,
        norms: [(f64, f64); 2],
        hierarchy: bool,
    ) -> GenerationMetrics {
        let finished_steps = generation_env_steps as f64 / tally.episodes.max(1) as f64;
        GenerationMetrics {
            generation,
            env_steps,
            generation_env_steps,
            controller_fitness_mean: controller_fitness.0,
            controller_fitness_max: controller_fitness.1,
            primitive_fitness_mean: primitive_fitness.map(|f| f.0),
            primitive_fitness_max: primitive_fitness.map(|f| f.1),
            failed_rollouts,
            mean_episode_steps: finished_steps,
            termination_rate: tally.termination_rate(),
            goal_reach_rate: tally.goal_reach_rate(),
            mean_goal_distance: tally.mean_goal_distance(),
            mean_goal_progress: tally.mean_goal_progress(),
            controller_saturation: tally.controller_saturation(),
            controller_theta_norm: norms[0].0,
            controller_step_norm: norms[0].1,
            primitive_theta_norm: hierarchy.then_some(norms[1].0),
            primitive_step_norm: hierarchy.then_some(norms[1].1),
        }
    }
}

/// The evaluation protocol's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalReport {
    /// Mean episode score ([`Scenario::score`]) and its standard deviation
    /// over the episodes.
    pub score: f64,
    pub score_std: f64,
    pub scores: Vec<f64>,
    /// Gather: the mean episode score as the authors report it (Table 1),
    /// the best running total of apples − bombs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub score_best: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scores_best: Option<Vec<f64>>,
    /// SHES: the controller's goals; Flagrun: the flags. Goals reached over
    /// goals set in these episodes, and the mean progress per goal
    /// (1 − d at its last step / d when it was set).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal_reach_rate: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_progress: Option<f64>,
    /// Episodes the env ended early (falls).
    pub terminated: usize,
}

/// Mean and (population) standard deviation.
fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
    (mean, var.sqrt())
}

impl Learner {
    /// Drives one evaluation episode of the trained policies for a picture:
    /// the torso's path and, for SHES, every goal the controller set.
    pub fn drive(
        &self,
        state: &LearnerState,
        env: &mut dyn Env,
        seed: u64,
        record: &mut crate::render::EpisodeRecord,
    ) {
        use crate::hrl::Event;
        match (self, state) {
            (Learner::Shes(shes), LearnerState::Shes(s)) => {
                let mut watcher = |e: Event| match e {
                    Event::Goal { torso, target, .. } => record.goals.push((torso, target)),
                    Event::Moved { torso } => record.path.push(torso),
                };
                let out = shes_episode(&shes.hierarchy, s, env, seed, Some(&mut watcher));
                record.steps = out.steps;
                record.total_reward = out.env_return;
            }
            (Learner::Flat { task, .. }, LearnerState::Flat(s)) => {
                let norm = s.obs.normaliser();
                let ctx = EpisodeContext {
                    seed,
                    obs_norm: &norm,
                    action_noise: 0.0,
                };
                let mut moved = |torso| record.path.push(torso);
                let out = flat_episode(&task.policy, env, &s.theta, &ctx, None, Some(&mut moved));
                record.steps = out.steps;
                record.total_reward = out.ret;
            }
            _ => unreachable!("a learner and its own state"),
        }
    }

    pub fn new(
        config: &TrainConfig,
        world: &Scenario,
        cancel: Arc<AtomicBool>,
    ) -> Result<Learner, crate::es::strategy::ConfigError> {
        let probe = world.env(Mode::Training);
        let (obs, actions) = (probe.obs_size(), probe.action_size());
        let scale = world
            .robot
            .actuators
            .iter()
            .map(|a| a.ctrl_range[1].abs().max(a.ctrl_range[0].abs()))
            .fold(0.0, f64::max) as f32;
        let learner = match config.method {
            Method::Shes => {
                let directions = match (&world.scene, config.onehot_directions) {
                    (_, n) if n > 0 => n,
                    (Scene::Gather(g), _) => g.sensors.bins,
                    (Scene::Maze(_) | Scene::Flagrun(_), _) => 8,
                };
                let primitive_obs = match config.primitive_obs {
                    PrimitiveObs::Robot => probe.robot_obs(),
                    PrimitiveObs::Full => 0..obs,
                };
                let h = Hierarchy::new(
                    obs,
                    actions,
                    scale,
                    &config.hidden,
                    config.controller,
                    directions,
                    config.goal_encoding,
                    config.controller_interval,
                    config.controller_distance,
                )
                .with_init(config.init)
                .with_primitive_obs(primitive_obs);
                let shes = Shes::new(h, config.es(), world.factory(Mode::Training))?
                    .with_learning_rates(config.controller_lr(), config.primitive_lr())?;
                Learner::Shes(shes)
            }
            Method::Es => Learner::Flat {
                strategy: Strategy::new(config.es())?,
                task: FlatTask {
                    policy: Mlp::new(obs, &config.hidden, actions, scale),
                    init: config.init,
                    make_env: world.factory(Mode::Training),
                    cancel,
                    episodes_done: AtomicU64::new(0),
                },
            },
        };
        let largest = match &learner {
            Learner::Shes(s) => s
                .hierarchy
                .controller
                .num_params()
                .max(s.hierarchy.primitive.num_params()),
            Learner::Flat { task, .. } => task.policy.num_params(),
        };
        if config.noise_table_size < largest {
            return Err(crate::es::strategy::ConfigError {
                field: "noise_table_size",
                message: format!(
                    "{} values cannot perturb a network of {largest} parameters",
                    config.noise_table_size
                ),
            });
        }
        Ok(learner)
    }

    pub fn initial_state(&self, config: &TrainConfig) -> LearnerState {
        match self {
            Learner::Shes(s) => LearnerState::Shes(s.initial_state()),
            Learner::Flat { task, .. } => LearnerState::Flat(EsState::new(task, &config.es())),
        }
    }

    /// (parameters, inputs) of the primitive network: the SHES primitive,
    /// or the flat policy (a Flagrun walker seeds a primitive).
    pub fn primitive_shape(&self) -> (usize, usize) {
        match self {
            Learner::Shes(s) => (
                s.hierarchy.primitive.num_params(),
                s.hierarchy.primitive.inputs(),
            ),
            Learner::Flat { task, .. } => (task.policy.num_params(), task.policy.inputs()),
        }
    }

    /// Episodes finished in the generation under way: a progress counter,
    /// read while [`Learner::step`] runs.
    pub fn episodes_done(&self) -> u64 {
        match self {
            Learner::Shes(s) => s.episodes_done.load(Ordering::Relaxed),
            Learner::Flat { task, .. } => task.episodes_done.load(Ordering::Relaxed),
        }
    }

    /// Rebuilds a state from a checkpoint's ES states, checking their sizes.
    pub fn state_from(&self, states: Vec<EsState>) -> Result<LearnerState, String> {
        let sizes = |s: &EsState| (s.theta.len(), s.obs.dim());
        match (
            self,
            <[EsState; 2]>::try_from(states.clone()),
            <[EsState; 1]>::try_from(states),
        ) {
            (Learner::Shes(s), Ok([controller, primitive]), _) => {
                let want = [
                    (
                        s.hierarchy.controller.num_params(),
                        s.hierarchy.controller.inputs(),
                    ),
                    (
                        s.hierarchy.primitive.num_params(),
                        s.hierarchy.primitive.inputs(),
                    ),
                ];
                if [sizes(&controller), sizes(&primitive)] != want {
                    return Err(format!(
                        "the networks have (parameters, inputs) {:?} and {:?}, the config builds {want:?}",
                        sizes(&controller),
                        sizes(&primitive)
                    ));
                }
                Ok(LearnerState::Shes(ShesState {
                    controller,
                    primitive,
                }))
            }
            (Learner::Flat { task, .. }, _, Ok([policy])) => {
                let want = (task.policy.num_params(), task.policy.inputs());
                if sizes(&policy) != want {
                    return Err(format!(
                        "the policy has (parameters, inputs) {:?}, the config builds {want:?}",
                        sizes(&policy)
                    ));
                }
                Ok(LearnerState::Flat(policy))
            }
            (Learner::Shes(_), ..) => Err("a SHES checkpoint holds 2 networks".into()),
            (Learner::Flat { .. }, ..) => Err("an ES checkpoint holds 1 network".into()),
        }
    }

    /// One generation on the current rayon pool; `None` if `cancel` was
    /// raised before it finished.
    pub fn step(
        &self,
        state: &LearnerState,
        noise: &NoiseTable,
        cancel: &AtomicBool,
    ) -> Option<(LearnerState, GenerationMetrics)> {
        match (self, state) {
            (Learner::Shes(shes), LearnerState::Shes(s)) => {
                let (next, m) = shes.step(s, noise, cancel)?;
                let metrics = GenerationMetrics::new(
                    m.generation,
                    m.env_steps,
                    m.generation_env_steps,
                    (m.controller_fitness_mean, m.controller_fitness_max),
                    Some((m.primitive_fitness_mean, m.primitive_fitness_max)),
                    m.failed_rollouts,
                    &m.tally,
                    [
                        (m.theta_norms[0], m.step_norms[0]),
                        (m.theta_norms[1], m.step_norms[1]),
                    ],
                    true,
                );
                Some((LearnerState::Shes(next), metrics))
            }
            (Learner::Flat { strategy, task }, LearnerState::Flat(s)) => {
                let indices = strategy.ask(s, noise);
                task.episodes_done.store(0, Ordering::Relaxed);
                let rollouts = evaluate(task, &strategy.config, s, noise, &indices);
                if cancel.load(Ordering::Relaxed) {
                    return None;
                }
                let (next, m) = strategy.tell(s, noise, &indices, &rollouts);
                let metrics = GenerationMetrics::new(
                    m.generation,
                    m.env_steps,
                    m.generation_env_steps,
                    (m.fitness_mean, m.fitness_max),
                    None,
                    m.failed_rollouts,
                    &m.tally,
                    [(m.theta_norm, m.step_norm), (0.0, 0.0)],
                    false,
                );
                Some((LearnerState::Flat(next), metrics))
            }
            _ => unreachable!("a learner and its own state"),
        }
    }

    /// The evaluation protocol: `episodes` episodes of the unperturbed
    /// policies, no action noise, the scene's evaluation mode, in parallel,
    /// seeds apart from every training seed.
    pub fn evaluate(
        &self,
        world: &Scenario,
        state: &LearnerState,
        episodes: usize,
        seed: u64,
    ) -> EvalReport {
        let eval_seed = |e: usize| episode_seed(seed, u64::MAX, 0, e as u64);
        // (score, score_best, diagnostics) per episode.
        let results: Vec<(f64, Option<f64>, Tally)> = (0..episodes)
            .into_par_iter()
            .map(|e| {
                let mut env = world.env(Mode::Evaluation);
                let (last, tally) = match (self, state) {
                    (Learner::Shes(shes), LearnerState::Shes(s)) => {
                        let out =
                            shes_episode(&shes.hierarchy, s, env.as_mut(), eval_seed(e), None);
                        (out.last, out.tally)
                    }
                    (Learner::Flat { task, .. }, LearnerState::Flat(s)) => {
                        let norm = s.obs.normaliser();
                        let ctx = EpisodeContext {
                            seed: eval_seed(e),
                            obs_norm: &norm,
                            action_noise: 0.0,
                        };
                        let out =
                            flat_episode(&task.policy, env.as_mut(), &s.theta, &ctx, None, None);
                        (out.last, out.tally())
                    }
                    _ => unreachable!("a learner and its own state"),
                };
                (world.score(&last), world.score_best(&last), tally)
            })
            .collect();
        let scores: Vec<f64> = results.iter().map(|r| r.0).collect();
        let scores_best: Option<Vec<f64>> = results.iter().map(|r| r.1).collect();
        let mut tally = Tally::default();
        for r in &results {
            tally.add(&r.2);
        }
        let (score, score_std) = mean_std(&scores);
        EvalReport {
            score,
            score_std,
            scores,
            score_best: scores_best.as_deref().map(|v| mean_std(v).0),
            scores_best,
            goal_reach_rate: tally.goal_reach_rate(),
            mean_progress: tally.mean_goal_progress(),
            terminated: tally.terminated as usize,
        }
    }
}

/// One episode of the unperturbed hierarchy, no action noise.
fn shes_episode(
    h: &Hierarchy,
    s: &ShesState,
    env: &mut dyn Env,
    seed: u64,
    watcher: Option<crate::hrl::Watcher>,
) -> crate::hrl::EpisodeOutcome {
    let (cn, pn) = (s.controller.obs.normaliser(), s.primitive.obs.normaliser());
    let policies = Policies {
        controller: &s.controller.theta,
        primitive: &s.primitive.theta,
        controller_norm: &cn,
        primitive_norm: &pn,
    };
    let mut scratch = Scratch::new(h);
    run_episode(h, env, &policies, seed, 0.0, &mut scratch, None, watcher)
}
