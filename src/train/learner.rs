//! What a run trains, built from its configuration: the SHES hierarchy or
//! the flat S-ES baseline, on a scene's env; one generation at a time, the
//! evaluation protocol, and the checkpoint's states.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;
use serde::Serialize;

use super::config::{Method, TrainConfig};
use crate::env::{self, Env, Mode};
use crate::es::task::{Episode, EpisodeContext, EpisodeFailure, episode_seed, evaluate};
use crate::es::{EsState, NoiseTable, Strategy, Task};
use crate::hrl::shes::{Shes, ShesState};
use crate::hrl::{Hierarchy, Policies, Scratch, run_episode};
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
        let scene = match scene {
            Scene::Maze(mut m) => {
                m.episode_steps = config.episode_steps;
                Scene::Maze(m)
            }
            Scene::Gather(mut g) => {
                g.episode_steps = config.episode_steps;
                Scene::Gather(g)
            }
        };
        Scenario {
            scene,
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

    /// An episode's evaluation score: Gather apples − bombs, Maze success.
    pub fn score(&self, last: &env::Info) -> f64 {
        match self.scene {
            Scene::Gather(_) => f64::from(last.apples) - f64::from(last.bombs),
            Scene::Maze(_) => f64::from(u8::from(last.success)),
        }
    }

    /// Gather: an episode's score as the authors' code reports it (Table 1),
    /// the best running total of apples − bombs. `None` for Maze, whose
    /// score is the same either way.
    pub fn score_best(&self, last: &env::Info) -> Option<f64> {
        match self.scene {
            Scene::Gather(_) => Some(last.best_total as f64),
            Scene::Maze(_) => None,
        }
    }
}

/// The flat baseline: one tanh MLP from the env observation to the torques.
pub struct FlatTask {
    pub policy: Mlp,
    pub init: Init,
    make_env: EnvFactory,
    cancel: Arc<AtomicBool>,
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
        let (ret, steps, _, failed) = flat_episode(&self.policy, env.as_mut(), params, ctx, obs);
        if failed {
            return Err(EpisodeFailure {
                steps,
                reason: "physics failure".into(),
            });
        }
        Ok(Episode { ret, steps })
    }
}

/// One episode of a flat policy: (return, steps, last info, failed).
fn flat_episode(
    policy: &Mlp,
    env: &mut dyn Env,
    params: &[f32],
    ctx: &EpisodeContext,
    obs: Option<&mut ObsStats>,
) -> (f64, u64, env::Info, bool) {
    flat_episode_inner(policy, env, params, ctx, obs, &mut |_| {})
}

/// As [`flat_episode`], telling `moved` the torso at reset and after every
/// step.
fn flat_episode_watched(
    policy: &Mlp,
    env: &mut dyn Env,
    params: &[f32],
    ctx: &EpisodeContext,
    moved: &mut dyn FnMut([f64; 2]),
) -> (f64, u64, env::Info, bool) {
    flat_episode_inner(policy, env, params, ctx, None, moved)
}

fn flat_episode_inner(
    policy: &Mlp,
    env: &mut dyn Env,
    params: &[f32],
    ctx: &EpisodeContext,
    mut obs: Option<&mut ObsStats>,
    moved: &mut dyn FnMut([f64; 2]),
) -> (f64, u64, env::Info, bool) {
    use rand::SeedableRng;
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(crate::es::noise::derive_seed(
        ctx.seed, 0xAC71,
    ));
    let mut scratch = policy.scratch();
    let mut input = vec![0.0f32; policy.inputs()];
    let mut raw = env.reset(ctx.seed).to_vec();
    let (start, _) = env.torso_pose();
    moved([start[0], start[1]]);
    let mut torques = vec![0.0f32; policy.outputs()];
    let mut action = vec![0.0f64; policy.outputs()];
    let (mut ret, mut steps) = (0.0, 0);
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
        steps += 1;
        moved([step.info.torso[0], step.info.torso[1]]);
        if step.info.failed {
            return (ret, steps, step.info, true);
        }
        ret += step.reward;
        if step.terminated || step.truncated {
            return (ret, steps, step.info, false);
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
/// timing and evaluation added).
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
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal_reach_rate: Option<f64>,
}

/// The evaluation protocol's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalReport {
    /// Mean episode score: Gather apples − bombs, Maze success rate.
    pub score: f64,
    pub scores: Vec<f64>,
    /// Gather: the mean episode score as the authors report it (Table 1),
    /// the best running total of apples − bombs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub score_best: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scores_best: Option<Vec<f64>>,
    /// SHES: goals reached over goals set in these episodes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal_reach_rate: Option<f64>,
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
                let (cn, pn) = (s.controller.obs.normaliser(), s.primitive.obs.normaliser());
                let policies = Policies {
                    controller: &s.controller.theta,
                    primitive: &s.primitive.theta,
                    controller_norm: &cn,
                    primitive_norm: &pn,
                };
                let mut scratch = Scratch::new(&shes.hierarchy);
                let mut watcher = |e: Event| match e {
                    Event::Goal { torso, target, .. } => record.goals.push((torso, target)),
                    Event::Moved { torso } => record.path.push(torso),
                };
                let out = run_episode(
                    &shes.hierarchy,
                    env,
                    &policies,
                    seed,
                    0.0,
                    &mut scratch,
                    None,
                    Some(&mut watcher),
                );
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
                let (start, _) = {
                    env.reset(seed);
                    env.torso_pose()
                };
                record.path.push([start[0], start[1]]);
                let (ret, steps, _, _) =
                    flat_episode_watched(&task.policy, env, &s.theta, &ctx, &mut |torso| {
                        record.path.push(torso)
                    });
                record.steps = steps;
                record.total_reward = ret;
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
        Ok(match config.method {
            Method::Shes => {
                let directions = match (&world.scene, config.onehot_directions) {
                    (_, n) if n > 0 => n,
                    (Scene::Gather(g), _) => g.sensors.bins,
                    (Scene::Maze(_), _) => 8,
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
                .with_init(config.init);
                Learner::Shes(Shes::new(h, config.es(), world.factory(Mode::Training))?)
            }
            Method::Es => Learner::Flat {
                strategy: Strategy::new(config.es())?,
                task: FlatTask {
                    policy: Mlp::new(obs, &config.hidden, actions, scale),
                    init: config.init,
                    make_env: world.factory(Mode::Training),
                    cancel,
                },
            },
        })
    }

    pub fn initial_state(&self, config: &TrainConfig) -> LearnerState {
        match self {
            Learner::Shes(s) => LearnerState::Shes(s.initial_state()),
            Learner::Flat { task, .. } => LearnerState::Flat(EsState::new(task, &config.es())),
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
                let metrics = GenerationMetrics {
                    generation: m.generation,
                    env_steps: m.env_steps,
                    generation_env_steps: m.generation_env_steps,
                    controller_fitness_mean: m.controller_fitness_mean,
                    controller_fitness_max: m.controller_fitness_max,
                    primitive_fitness_mean: Some(m.primitive_fitness_mean),
                    primitive_fitness_max: Some(m.primitive_fitness_max),
                    failed_rollouts: m.failed_rollouts,
                    goal_reach_rate: Some(m.goal_reach_rate),
                };
                Some((LearnerState::Shes(next), metrics))
            }
            (Learner::Flat { strategy, task }, LearnerState::Flat(s)) => {
                let indices = strategy.ask(s, noise);
                let rollouts = evaluate(task, &strategy.config, s, noise, &indices);
                if cancel.load(Ordering::Relaxed) {
                    return None;
                }
                let (next, m) = strategy.tell(s, noise, &indices, &rollouts);
                let metrics = GenerationMetrics {
                    generation: m.generation,
                    env_steps: m.env_steps,
                    generation_env_steps: m.generation_env_steps,
                    controller_fitness_mean: m.fitness_mean,
                    controller_fitness_max: m.fitness_max,
                    primitive_fitness_mean: None,
                    primitive_fitness_max: None,
                    failed_rollouts: m.failed_rollouts,
                    goal_reach_rate: None,
                };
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
        // (score, score_best, goals set, goals reached) per episode.
        let results: Vec<(f64, Option<f64>, u32, u32)> = match (self, state) {
            (Learner::Shes(shes), LearnerState::Shes(s)) => {
                let (cn, pn) = (s.controller.obs.normaliser(), s.primitive.obs.normaliser());
                (0..episodes)
                    .into_par_iter()
                    .map(|e| {
                        let mut env = world.env(Mode::Evaluation);
                        let policies = Policies {
                            controller: &s.controller.theta,
                            primitive: &s.primitive.theta,
                            controller_norm: &cn,
                            primitive_norm: &pn,
                        };
                        let mut scratch = Scratch::new(&shes.hierarchy);
                        let out = run_episode(
                            &shes.hierarchy,
                            env.as_mut(),
                            &policies,
                            eval_seed(e),
                            0.0,
                            &mut scratch,
                            None,
                            None,
                        );
                        (
                            world.score(&out.last),
                            world.score_best(&out.last),
                            out.goals_set,
                            out.goals_reached,
                        )
                    })
                    .collect()
            }
            (Learner::Flat { task, .. }, LearnerState::Flat(s)) => {
                let norm = s.obs.normaliser();
                (0..episodes)
                    .into_par_iter()
                    .map(|e| {
                        let mut env = world.env(Mode::Evaluation);
                        let ctx = EpisodeContext {
                            seed: eval_seed(e),
                            obs_norm: &norm,
                            action_noise: 0.0,
                        };
                        let (_, _, last, _) =
                            flat_episode(&task.policy, env.as_mut(), &s.theta, &ctx, None);
                        (world.score(&last), world.score_best(&last), 0, 0)
                    })
                    .collect()
            }
            _ => unreachable!("a learner and its own state"),
        };
        let scores: Vec<f64> = results.iter().map(|r| r.0).collect();
        let scores_best: Option<Vec<f64>> = results.iter().map(|r| r.1).collect();
        let (set, reached) = results.iter().fold((0u64, 0u64), |(s, r), x| {
            (s + u64::from(x.2), r + u64::from(x.3))
        });
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        EvalReport {
            score: mean(&scores),
            scores,
            score_best: scores_best.as_deref().map(mean),
            scores_best,
            goal_reach_rate: matches!(self, Learner::Shes(_)).then(|| {
                if set == 0 {
                    0.0
                } else {
                    reached as f64 / set as f64
                }
            }),
        }
    }
}
