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
    /// What else it did, for the generation's diagnostics.
    pub tally: Tally,
}

/// What episodes did besides their return, summed over a generation for
/// its diagnostics (rates and means come from the sums). Fields a task does
/// not know stay 0.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Tally {
    /// Episodes counted (the rollout counts them; an episode's own is 0).
    pub episodes: u64,
    /// Episodes the env ended before their time limit (falls).
    pub terminated: u64,
    /// Goals (flags, controller goals) set and reached, and the sums of the
    /// distance each was set at and of its progress 1 − d/d_c.
    pub goals_set: u64,
    pub goals_reached: u64,
    pub goal_distance_sum: f64,
    pub goal_progress_sum: f64,
    /// Controller outputs, and those with |tanh| > 0.99.
    pub controller_outputs: u64,
    pub controller_saturated: u64,
}

impl Tally {
    pub fn add(&mut self, other: &Tally) {
        self.episodes += other.episodes;
        self.terminated += other.terminated;
        self.goals_set += other.goals_set;
        self.goals_reached += other.goals_reached;
        self.goal_distance_sum += other.goal_distance_sum;
        self.goal_progress_sum += other.goal_progress_sum;
        self.controller_outputs += other.controller_outputs;
        self.controller_saturated += other.controller_saturated;
    }

    /// `part / whole`, `None` when nothing was counted.
    fn ratio(part: f64, whole: u64) -> Option<f64> {
        (whole > 0).then(|| part / whole as f64)
    }

    pub fn termination_rate(&self) -> Option<f64> {
        Self::ratio(self.terminated as f64, self.episodes)
    }

    pub fn goal_reach_rate(&self) -> Option<f64> {
        Self::ratio(self.goals_reached as f64, self.goals_set)
    }

    pub fn mean_goal_distance(&self) -> Option<f64> {
        Self::ratio(self.goal_distance_sum, self.goals_set)
    }

    pub fn mean_goal_progress(&self) -> Option<f64> {
        Self::ratio(self.goal_progress_sum, self.goals_set)
    }

    pub fn controller_saturation(&self) -> Option<f64> {
        Self::ratio(self.controller_saturated as f64, self.controller_outputs)
    }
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
    /// Its episodes' diagnostics (those that finished).
    pub tally: Tally,
    /// The observations it saw, when it was chosen to contribute.
    pub obs: Option<ObsStats>,
}

/// The seed of rollout `rollout`, episode `episode` of generation `generation`.
pub fn episode_seed(seed: u64, generation: u64, rollout: u64, episode: u64) -> u64 {
    derive_seed(derive_seed(derive_seed(seed, generation), rollout), episode)
}

/// Whether rollout `rollout` of `generation` contributes its observations.
pub fn records_obs(config: &EsConfig, generation: u64, rollout: u64) -> bool {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(derive_seed(
        derive_seed(config.seed ^ 0x0B5E_57A7, generation),
        rollout,
    ));
    rng.random::<f64>() < config.obs_fraction
}

/// What every rollout of one generation shares.
pub struct Generation<'a> {
    pub config: &'a EsConfig,
    pub state: &'a EsState,
    pub noise: &'a NoiseTable,
    /// Noise index of each mirrored pair.
    pub indices: &'a [usize],
    /// The statistics frozen at the generation's start.
    pub obs_norm: ObsNorm,
}

impl Generation<'_> {
    /// Runs rollout `k`: parameters θ + σε for even k, θ − σε for odd k, of
    /// pair k / 2; `params` is a reusable buffer.
    pub fn rollout<T: Task>(&self, task: &T, k: usize, params: &mut Vec<f32>) -> Rollout {
        let (config, state) = (self.config, self.state);
        let eps = self.noise.slice(self.indices[k / 2], state.theta.len());
        let sign = if k.is_multiple_of(2) {
            config.sigma
        } else {
            -config.sigma
        };
        params.clear();
        params.extend(state.theta.iter().zip(eps).map(|(t, e)| t + sign * e));
        let mut obs = records_obs(config, state.generation, k as u64)
            .then(|| ObsStats::zeros(task.obs_dim()));
        let mut total = 0.0;
        let mut steps = 0;
        let mut failed = false;
        let mut tally = Tally::default();
        for e in 0..config.episodes {
            let ctx = EpisodeContext {
                seed: episode_seed(config.seed, state.generation, k as u64, e as u64),
                obs_norm: &self.obs_norm,
                action_noise: config.action_noise,
            };
            match task.episode(params, &ctx, obs.as_mut()) {
                Ok(ep) => {
                    steps += ep.steps;
                    if !ep.ret.is_finite() {
                        failed = true;
                        break;
                    }
                    tally.add(&ep.tally);
                    tally.episodes += 1;
                    total += ep.ret;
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
            tally,
            obs: if failed { None } else { obs },
        }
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
    let generation = Generation {
        config,
        state,
        noise,
        indices,
        obs_norm: state.obs.normaliser(),
    };
    (0..2 * indices.len())
        .into_par_iter()
        .map_init(Vec::new, |params, k| generation.rollout(task, k, params))
        .collect()
}

/// Returns of `episodes` episodes of the unperturbed parameters θ with no
/// action noise (the evaluation protocol), in parallel, in episode order.
/// Episode e uses seed `episode_seed(seed, u64::MAX, 0, e)`, apart from
/// every training seed of the same run seed.
pub fn evaluate_center<T: Task>(
    task: &T,
    state: &EsState,
    episodes: usize,
    seed: u64,
) -> Vec<Result<Episode, EpisodeFailure>> {
    let obs_norm = state.obs.normaliser();
    (0..episodes)
        .into_par_iter()
        .map(|e| {
            let ctx = EpisodeContext {
                seed: episode_seed(seed, u64::MAX, 0, e as u64),
                obs_norm: &obs_norm,
                action_noise: 0.0,
            };
            task.episode(&state.theta, &ctx, None)
        })
        .collect()
}
