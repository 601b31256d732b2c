//! What a run trains, built from its configuration: the SHES hierarchy or
//! the flat S-ES baseline on a scenario's env, as an ES [`Method`] that can
//! also play an episode of its trained policies (the evaluation protocol,
//! pictures). Its state is one [`EsState`] per network, as a checkpoint
//! holds them.

use rayon::prelude::*;
use serde::Serialize;

use super::config::{MethodKind, MethodSettings, Resolved};
use super::export;
use super::flat::{self, FlatTask};
use crate::env::episode::{Agent, EpisodeEnd};
use crate::env::{Env, Mode, Scenario};
use crate::es::method::{Metrics, evaluation_seed};
use crate::es::{EsState, FlatEs, Method, Tally};
use crate::field_error::FieldError;
use crate::hrl::shes::Shes;
use crate::hrl::{
    GoalSet, Hierarchy, HierarchyAgent, HierarchyEpisode, Policies, PrimitiveObs, Scratch,
    run_episode,
};
use crate::policy::{Mlp, ObsNorm, PackedParams};
use crate::sim::scene::Scene;

/// Makes a training env of the run's scene.
pub type EnvFactory = Box<dyn Fn() -> Box<dyn Env> + Send + Sync>;

/// What an episode picture records besides the env's own state.
#[derive(Default)]
pub struct Recording {
    /// Torso (x, y) at reset and after every step.
    pub path: Vec<[f64; 2]>,
    /// The controller's goals.
    pub goals: Vec<GoalSet>,
}

/// A method a run can train and then watch.
pub trait Learner: Method + Send {
    /// One episode of the unperturbed policies of `state`, no action noise:
    /// how it ended and its diagnostics; fills `recording` when given.
    fn play(
        &self,
        state: &[EsState],
        env: &mut dyn Env,
        seed: u64,
        recording: Option<&mut Recording>,
    ) -> (EpisodeEnd, Tally);

    /// Which of its networks a walker (a Flagrun policy or another run's
    /// primitive) can seed: the hierarchy's primitive, or the flat policy
    /// (fine-tuning a walker, e.g. under domain randomisation).
    fn primitive(&self) -> usize;

    /// The trained policies of `state` as an [`Actor`] that owns them.
    fn actor(&self, state: &[EsState]) -> Box<dyn Actor>;

    /// The trained policies of `state` (on `scene`) in the `shes export`
    /// schema ([`super::export`]).
    fn export(&self, scene: &str, state: &[EsState]) -> serde_json::Value;
}

/// Trained policies that own what they need and act one step at a time,
/// for callers outside the episode loop (Python's `act`). Given the same
/// observations and torso poses, its actions are those of
/// [`Learner::play`] (no action noise).
pub trait Actor: Send {
    /// Forgets the episode: the next `act` is an episode's first step.
    fn reset(&mut self);
    /// The action for `obs`, with the torso at `torso` (x, y) facing
    /// `yaw` (what the env's info reports).
    fn act(&mut self, obs: &[f32], torso: [f64; 2], yaw: f64, action: &mut [f32]);
}

/// The hierarchy, owned, with its episode's goal state.
struct HierarchyActor {
    hierarchy: Hierarchy,
    params: [PackedParams; 2],
    norms: [ObsNorm; 2],
    scratch: Scratch,
    episode: HierarchyEpisode,
}

impl Actor for HierarchyActor {
    fn reset(&mut self) {
        self.episode = HierarchyEpisode::default();
    }

    fn act(&mut self, obs: &[f32], torso: [f64; 2], yaw: f64, action: &mut [f32]) {
        let policies = Policies {
            controller: &self.params[0],
            primitive: &self.params[1],
            controller_norm: &self.norms[0],
            primitive_norm: &self.norms[1],
        };
        let episode = std::mem::take(&mut self.episode);
        let mut agent =
            HierarchyAgent::resume(&self.hierarchy, &policies, &mut self.scratch, episode);
        agent.act(obs, torso, yaw, action);
        self.episode = agent.pause();
    }
}

/// The flat policy, owned.
struct FlatActor {
    policy: Mlp,
    params: PackedParams,
    norm: ObsNorm,
    forward: flat::FlatForward,
}

impl Actor for FlatActor {
    fn reset(&mut self) {}

    fn act(&mut self, obs: &[f32], _torso: [f64; 2], _yaw: f64, action: &mut [f32]) {
        self.forward
            .run(&self.policy, &self.params, &self.norm, obs, action);
    }
}

impl Learner for Shes<EnvFactory> {
    fn play(
        &self,
        state: &[EsState],
        env: &mut dyn Env,
        seed: u64,
        recording: Option<&mut Recording>,
    ) -> (EpisodeEnd, Tally) {
        let (cn, pn) = (state[0].obs.normaliser(), state[1].obs.normaliser());
        let h = &self.hierarchy;
        let params = [
            h.controller.pack(&state[0].theta),
            h.primitive.pack(&state[1].theta),
        ];
        let policies = Policies {
            controller: &params[0],
            primitive: &params[1],
            controller_norm: &cn,
            primitive_norm: &pn,
        };
        let mut scratch = Scratch::new(&self.hierarchy);
        let (goals, path) = match recording {
            Some(r) => (Some(&mut r.goals), Some(&mut r.path)),
            None => (None, None),
        };
        let out = run_episode(
            &self.hierarchy,
            env,
            &policies,
            seed,
            0.0,
            &mut scratch,
            None,
            goals,
            path,
        );
        (out.end, out.tally)
    }

    fn primitive(&self) -> usize {
        1
    }

    fn actor(&self, state: &[EsState]) -> Box<dyn Actor> {
        Box::new(HierarchyActor {
            hierarchy: self.hierarchy.clone(),
            params: [
                self.hierarchy.controller.pack(&state[0].theta),
                self.hierarchy.primitive.pack(&state[1].theta),
            ],
            norms: [state[0].obs.normaliser(), state[1].obs.normaliser()],
            scratch: Scratch::new(&self.hierarchy),
            episode: HierarchyEpisode::default(),
        })
    }

    fn export(&self, scene: &str, state: &[EsState]) -> serde_json::Value {
        let h = &self.hierarchy;
        let r = &h.primitive_obs;
        let networks = vec![
            export::network("controller", &h.controller, &state[0], "observation"),
            export::network(
                "primitive",
                &h.primitive,
                &state[1],
                &format!("goal(3) + observation[{}:{}]", r.start, r.end),
            ),
        ];
        let sizes = (h.controller.inputs(), h.primitive.outputs());
        export::document(
            MethodKind::Shes.name(),
            scene,
            state,
            sizes,
            networks,
            Some(export::hierarchy(h)),
        )
    }
}

impl Learner for FlatEs<FlatTask> {
    fn play(
        &self,
        state: &[EsState],
        env: &mut dyn Env,
        seed: u64,
        recording: Option<&mut Recording>,
    ) -> (EpisodeEnd, Tally) {
        let norm = state[0].obs.normaliser();
        let path = recording.map(|r| &mut r.path);
        let end = flat::play(&self.task.policy, &state[0].theta, &norm, env, seed, path);
        (end, flat::tally(&end))
    }

    fn primitive(&self) -> usize {
        0
    }

    fn actor(&self, state: &[EsState]) -> Box<dyn Actor> {
        Box::new(FlatActor {
            policy: self.task.policy.clone(),
            params: self.task.policy.pack(&state[0].theta),
            norm: state[0].obs.normaliser(),
            forward: flat::FlatForward::new(&self.task.policy),
        })
    }

    fn export(&self, scene: &str, state: &[EsState]) -> serde_json::Value {
        let policy = &self.task.policy;
        let networks = vec![export::network("policy", policy, &state[0], "observation")];
        let sizes = (policy.inputs(), policy.outputs());
        export::document(MethodKind::Es.name(), scene, state, sizes, networks, None)
    }
}

/// The learner a resolved config describes, on `scenario`'s envs.
pub fn build(config: &Resolved, scenario: &Scenario) -> Result<Box<dyn Learner>, FieldError> {
    let world = crate::sim::physics::World::with_walls(
        &scenario.robot,
        &scenario.physics,
        crate::sim::physics::Base::Free,
        &scenario.scene.walls(),
    );
    if let Some(why) = world.unsupported() {
        return Err(FieldError {
            field: "solver",
            message: why.to_string(),
        });
    }
    let probe = scenario.env(Mode::Training);
    let (obs, actions) = (probe.obs_size(), probe.action_size());
    let scale = scenario
        .robot
        .actuators
        .iter()
        .map(|a| a.ctrl_range[1].abs().max(a.ctrl_range[0].abs()))
        .fold(0.0, f64::max) as f32;
    let learner: Box<dyn Learner> = match &config.method {
        MethodSettings::Shes(shes) => {
            let directions = match shes.onehot_directions {
                0 => (crate::env::scenes::of(&scenario.scene).directions)(&scenario.scene),
                n => n,
            };
            let primitive_obs = match shes.primitive_obs {
                PrimitiveObs::Robot => probe.robot_obs(),
                PrimitiveObs::Full => 0..obs,
            };
            let h = Hierarchy::new(
                obs,
                actions,
                scale,
                &config.hidden,
                shes.controller,
                directions,
                shes.goal_encoding,
                shes.controller_interval,
                shes.controller_distance,
            )
            .with_init(config.init)
            .with_primitive_obs(primitive_obs);
            let training = scenario.clone();
            let make_env: EnvFactory = Box::new(move || training.env(Mode::Training));
            Box::new(
                Shes::new(h, config.es.clone(), make_env)?
                    .with_learning_rates(shes.controller_lr, shes.primitive_lr)?,
            )
        }
        MethodSettings::Es => Box::new(FlatEs::new(
            config.es.clone(),
            FlatTask {
                policy: Mlp::new(obs, &config.hidden, actions, scale),
                init: config.init,
                scenario: scenario.clone(),
            },
        )?),
    };
    let largest = learner.shapes().iter().map(|s| s.0).max().unwrap_or(0);
    let table = config.es.noise_table_size;
    if table < largest {
        return Err(FieldError::new(
            "noise_table_size",
            format!("{table} values cannot perturb a network of {largest} parameters"),
        ));
    }
    Ok(learner)
}

/// `states` (a checkpoint's) as the state of `learner`, if their sizes fit.
pub fn state_from(learner: &dyn Learner, states: Vec<EsState>) -> Result<Vec<EsState>, String> {
    let want = learner.shapes();
    let have: Vec<(usize, usize)> = states
        .iter()
        .map(|s| (s.theta.len(), s.obs.dim()))
        .collect();
    if have.len() != want.len() {
        return Err(format!(
            "it holds {} networks, the config builds {} ({})",
            have.len(),
            want.len(),
            if want.len() == 2 {
                MethodKind::Shes.title()
            } else {
                MethodKind::Es.title()
            }
        ));
    }
    if have != want {
        return Err(format!(
            "the networks have (parameters, inputs) {have:?}, the config builds {want:?}"
        ));
    }
    Ok(states)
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
    /// A method's figures with the diagnostics derived from its tally.
    pub fn new(m: &Metrics) -> GenerationMetrics {
        let (controller, primitive) = (&m.networks[0], m.networks.get(1));
        let tally = &m.tally;
        GenerationMetrics {
            generation: m.generation,
            env_steps: m.env_steps,
            generation_env_steps: m.generation_env_steps,
            controller_fitness_mean: controller.fitness_mean,
            controller_fitness_max: controller.fitness_max,
            primitive_fitness_mean: primitive.map(|p| p.fitness_mean),
            primitive_fitness_max: primitive.map(|p| p.fitness_max),
            failed_rollouts: m.failed_rollouts,
            mean_episode_steps: m.generation_env_steps as f64 / tally.episodes.max(1) as f64,
            termination_rate: tally.termination_rate(),
            goal_reach_rate: tally.goal_reach_rate(),
            mean_goal_distance: tally.mean_goal_distance(),
            mean_goal_progress: tally.mean_goal_progress(),
            controller_saturation: tally.controller_saturation(),
            controller_theta_norm: controller.theta_norm,
            controller_step_norm: controller.step_norm,
            primitive_theta_norm: primitive.map(|p| p.theta_norm),
            primitive_step_norm: primitive.map(|p| p.step_norm),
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

/// Fixed Flagrun flags for evaluation: episode e walks to the torso +
/// `offsets[e % len][k]` for its k-th flag (so that two engines run the
/// same episodes).
pub type FixedFlags = [Vec<[f64; 2]>];

/// The evaluation protocol: `episodes` episodes of the unperturbed
/// policies, no action noise, the scene's evaluation mode, in parallel,
/// seeds apart from every training seed; on Flagrun with `flags`, when
/// given, instead of random ones.
pub fn evaluate(
    learner: &dyn Learner,
    scenario: &Scenario,
    state: &[EsState],
    episodes: usize,
    seed: u64,
    flags: Option<&FixedFlags>,
) -> EvalReport {
    let scenario_of = |e: usize| match (flags, &scenario.scene) {
        (Some(flags), Scene::Flagrun(f)) if !flags.is_empty() => {
            let mut f = f.clone();
            f.flags.offsets = Some(flags[e % flags.len()].clone());
            Scenario {
                scene: Scene::Flagrun(f),
                ..scenario.clone()
            }
        }
        _ => scenario.clone(),
    };
    // (score, score_best, diagnostics) per episode.
    let results: Vec<(f64, Option<f64>, Tally)> = (0..episodes)
        .into_par_iter()
        .map(|e| {
            let mut env = scenario_of(e).env(Mode::Evaluation);
            let (end, tally) = learner.play(state, env.as_mut(), evaluation_seed(seed, e), None);
            (
                scenario.score(&end.last),
                scenario.score_best(&end.last),
                tally,
            )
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
