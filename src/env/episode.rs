//! The one episode loop: an [`Agent`] chooses each action, the env steps,
//! Gaussian noise is added to the actions in training. The flat policy and
//! the hierarchy both run through [`run`], in training and in evaluation.

use rand::{SeedableRng, rngs::Xoshiro256PlusPlus};

use super::{Env, Info};
use crate::rng::{derive_seed, standard_normal};

/// Chooses actions.
pub trait Agent {
    /// The action for observation `obs`, with the torso at `torso` (x, y)
    /// facing `yaw`, written into `action`.
    fn act(&mut self, obs: &[f32], torso: [f64; 2], yaw: f64, action: &mut [f32]);
    /// The torso after the step the last action took (not called after a
    /// physics failure).
    fn moved(&mut self, _torso: [f64; 2]) {}
}

/// How an episode went, as the env saw it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EpisodeEnd {
    /// The env's return.
    pub env_return: f64,
    pub steps: u64,
    /// The physics failed: the rollout ranks lowest.
    pub failed: bool,
    /// The env ended it before its time limit (a fall).
    pub terminated: bool,
    /// The last step's info (the evaluation score reads it).
    pub last: Info,
}

/// Runs one episode of `agent` in `env` from `seed`, adding noise of
/// standard deviation `action_noise` to each action; pushes the torso (x,
/// y) at reset and after every step into `path`, when given.
pub fn run(
    env: &mut dyn Env,
    agent: &mut dyn Agent,
    seed: u64,
    action_noise: f32,
    mut path: Option<&mut Vec<[f64; 2]>>,
) -> EpisodeEnd {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(derive_seed(seed, 0xAC71));
    let mut obs = env.reset(seed).to_vec();
    let (torso, mut yaw) = env.torso_pose();
    let mut torso = [torso[0], torso[1]];
    if let Some(p) = path.as_mut() {
        p.push(torso);
    }
    let mut torques = vec![0.0f32; env.action_size()];
    let mut action = vec![0.0f64; env.action_size()];
    let mut end = EpisodeEnd::default();
    loop {
        agent.act(&obs, torso, yaw, &mut torques);
        for (a, &t) in action.iter_mut().zip(&torques) {
            let noise = if action_noise > 0.0 {
                action_noise * standard_normal(&mut rng)
            } else {
                0.0
            };
            *a = f64::from(t + noise);
        }
        let step = env.step(&action);
        end.steps += 1;
        end.last = step.info;
        if step.info.failed {
            end.failed = true;
            return end;
        }
        end.env_return += step.reward;
        torso = [step.info.torso[0], step.info.torso[1]];
        yaw = step.info.yaw;
        if let Some(p) = path.as_mut() {
            p.push(torso);
        }
        agent.moved(torso);
        if step.terminated || step.truncated {
            end.terminated = step.terminated;
            return end;
        }
        obs.copy_from_slice(step.obs);
    }
}
