//! What ES knows of the world, and the parallel evaluation of a generation.
//!
//! A [`Task`] runs one episode of a parameter vector and returns its total
//! reward. [`evaluate`] runs a generation's rollouts (mirrored pairs
//! θ ± σε, `episodes` episodes each) on the rayon pool. Each rollout's
//! randomness derives only from (seed, generation, rollout index, episode),
//! and results are gathered in rollout order, so a generation's outcome is
//! the same for any thread count.

use rand::{RngExt, SeedableRng, rngs::Xoshiro256PlusPlus};
use rayon::prelude::*;

use super::noise::{NoiseTable, derive_seed};
use super::strategy::{EsConfig, EsState};
use crate::policy::{ObsNorm, ObsStats};

/// What an episode may use besides the parameters.
pub struct EpisodeContext<'a> {
    /// The seed of everything random in this episode (start state, targets,
    /// action noise).
    pub seed: u64,
    /// The normalisation frozen at the start of the generation.
    pub obs_norm: &'a ObsNorm,
    /// Standard deviation of the Gaussian noise added to actions (0 when
    /// evaluating).
    pub action_noise: f32,
}

/// One episode's outcome.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Episode {
    /// Total reward. Non-finite counts as a failure.
    pub ret: f64,
    /// Env steps taken.
    pub steps: u64,
}

/// Why an episode could not finish (a physics blow-up, say): the rollout
/// ranks lowest and is counted in the metrics.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeFailure {
    pub steps: u64,
    pub reason: String,
}

/// A problem ES can optimise.
pub trait Task: Sync {
    /// Length of the parameter vector.
    fn num_params(&self) -> usize;
    /// Length of the observation the task normalises (0: none).
    fn obs_dim(&self) -> usize;
    /// Parameters to start from.
    fn initial_params(&self, seed: u64) -> Vec<f32>;
    /// Runs one episode; pushes every raw observation into `obs` when given.
    fn episode(
        &self,
        params: &[f32],
        ctx: &EpisodeContext,
        obs: Option<&mut ObsStats>,
    ) -> Result<Episode, EpisodeFailure>;
}

/// One rollout of a generation.
#[derive(Clone, Debug)]
pub struct Rollout {
    /// Mean return over the episodes; NaN if any failed.
    pub fitness: f64,
    pub steps: u64,
    pub failed: bool,
    /// The observations it saw, when it was chosen to contribute.
    pub obs: Option<ObsStats>,
}

/// The seed of rollout `rollout`, episode `episode` of generation `generation`.
pub fn episode_seed(seed: u64, generation: u64, rollout: u64, episode: u64) -> u64 {
    derive_seed(derive_seed(derive_seed(seed, generation), rollout), episode)
}

/// Whether rollout `rollout` of `generation` contributes its observations.
fn records_obs(config: &EsConfig, generation: u64, rollout: u64) -> bool {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(derive_seed(
        derive_seed(config.seed ^ 0x0B5E_57A7, generation),
        rollout,
    ));
    rng.random::<f64>() < config.obs_fraction
}

/// Runs rollout `k` of a generation: parameters θ + sign·σ·ε.
pub fn rollout<T: Task>(
    task: &T,
    config: &EsConfig,
    state: &EsState,
    noise: &NoiseTable,
    indices: &[usize],
    obs_norm: &ObsNorm,
    k: usize,
    params: &mut Vec<f32>,
) -> Rollout {
    let n = state.theta.len();
    let eps = noise.slice(indices[k / 2], n);
    let sign = if k % 2 == 0 {
        config.sigma
    } else {
        -config.sigma
    };
    params.clear();
    params.extend(state.theta.iter().zip(eps).map(|(t, e)| t + sign * e));
    let mut obs =
        records_obs(config, state.generation, k as u64).then(|| ObsStats::zeros(task.obs_dim()));
    let mut total = 0.0;
    let mut steps = 0;
    let mut failed = false;
    for e in 0..config.episodes {
        let ctx = EpisodeContext {
            seed: episode_seed(config.seed, state.generation, k as u64, e as u64),
            obs_norm,
            action_noise: config.action_noise,
        };
        match task.episode(params, &ctx, obs.as_mut()) {
            Ok(ep) if ep.ret.is_finite() => {
                total += ep.ret;
                steps += ep.steps;
            }
            Ok(ep) => {
                steps += ep.steps;
                failed = true;
                break;
            }
            Err(f) => {
                steps += f.steps;
                failed = true;
                break;
            }
        }
    }
    Rollout {
        fitness: if failed {
            f64::NAN
        } else {
            total / config.episodes as f64
        },
        steps,
        failed,
        obs: if failed { None } else { obs },
    }
}

/// Evaluates a whole generation on the current rayon pool; results in
/// rollout order (even k: +σε, odd k: −σε of pair k / 2).
pub fn evaluate<T: Task>(
    task: &T,
    config: &EsConfig,
    state: &EsState,
    noise: &NoiseTable,
    indices: &[usize],
) -> Vec<Rollout> {
    let obs_norm = state.obs.normaliser();
    (0..2 * indices.len())
        .into_par_iter()
        .map_init(Vec::new, |params, k| {
            rollout(task, config, state, noise, indices, &obs_norm, k, params)
        })
        .collect()
}
