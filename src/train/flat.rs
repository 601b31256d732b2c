//! The flat baseline: one tanh MLP from the env observation to the torques,
//! as a [`Task`] for [`crate::es::FlatEs`].

use crate::env::episode::{self, Agent, EpisodeEnd};
use crate::env::{Env, Scenario};
use crate::es::task::{Episode, EpisodeContext, EpisodeFailure};
use crate::es::{Tally, Task};
use crate::policy::{Init, Mlp, MlpScratch, ObsNorm, ObsStats, PackedParams};

/// The policy on a scenario's training env (a fresh env per episode).
pub struct FlatTask {
    pub policy: Mlp,
    pub init: Init,
    pub scenario: Scenario,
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
        let mut env = self.scenario.env(crate::env::Mode::Training);
        let params = self.policy.pack(params);
        let mut agent = FlatAgent::new(&self.policy, &params, ctx.obs_norm, obs);
        let end = episode::run(env.as_mut(), &mut agent, ctx.seed, ctx.action_noise, None);
        if end.failed {
            return Err(EpisodeFailure {
                steps: end.steps,
                reason: "physics failure".into(),
            });
        }
        Ok(Episode {
            ret: end.env_return,
            steps: end.steps,
            tally: tally(&end),
        })
    }
}

/// An episode's diagnostics (goals: Flagrun's flags).
pub fn tally(end: &EpisodeEnd) -> Tally {
    Tally {
        terminated: u64::from(end.terminated),
        goals_set: u64::from(end.last.goals_set),
        goals_reached: u64::from(end.last.goals_reached),
        goal_distance_sum: end.last.goal_distance,
        goal_progress_sum: end.last.goal_progress,
        ..Tally::default()
    }
}

/// The buffers of one normalise-then-forward pass, kept between steps.
pub struct FlatForward {
    scratch: MlpScratch,
    input: Vec<f32>,
}

impl FlatForward {
    pub fn new(policy: &Mlp) -> FlatForward {
        FlatForward {
            scratch: policy.scratch(),
            input: vec![0.0; policy.inputs()],
        }
    }

    /// `action` = the policy's output for `obs` normalised by `norm`.
    pub fn run(
        &mut self,
        policy: &Mlp,
        params: &PackedParams,
        norm: &ObsNorm,
        obs: &[f32],
        action: &mut [f32],
    ) {
        norm.apply(obs, &mut self.input);
        policy.forward(params, &self.input, &mut self.scratch, action);
    }
}

/// The flat policy acting: normalise, forward.
pub struct FlatAgent<'a> {
    policy: &'a Mlp,
    params: &'a PackedParams,
    norm: &'a ObsNorm,
    /// Receives every raw observation, when recording.
    sink: Option<&'a mut ObsStats>,
    forward: FlatForward,
}

impl<'a> FlatAgent<'a> {
    pub fn new(
        policy: &'a Mlp,
        params: &'a PackedParams,
        norm: &'a ObsNorm,
        sink: Option<&'a mut ObsStats>,
    ) -> Self {
        FlatAgent {
            policy,
            params,
            norm,
            sink,
            forward: FlatForward::new(policy),
        }
    }
}

impl Agent for FlatAgent<'_> {
    fn act(&mut self, obs: &[f32], _torso: [f64; 2], _yaw: f64, action: &mut [f32]) {
        if let Some(s) = self.sink.as_deref_mut() {
            s.push(obs);
        }
        self.forward
            .run(self.policy, self.params, self.norm, obs, action);
    }
}

/// One episode of `env` with no action noise (for the evaluation protocol
/// and pictures), recording the torso's path when given.
pub fn play(
    policy: &Mlp,
    params: &[f32],
    norm: &ObsNorm,
    env: &mut dyn Env,
    seed: u64,
    path: Option<&mut Vec<[f64; 2]>>,
) -> EpisodeEnd {
    let params = policy.pack(params);
    let mut agent = FlatAgent::new(policy, &params, norm, None);
    episode::run(env, &mut agent, seed, 0.0, path)
}
