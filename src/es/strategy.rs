//! The S-ES strategy: configuration apart from state, `ask` and `tell`.
//!
//! One generation: [`Strategy::ask`] draws `population / 2` noise indices;
//! the rollouts θ + σε and θ − σε of each are evaluated
//! ([`super::task::evaluate`]); [`Strategy::tell`] ranks all returns
//! jointly (centred ranks), estimates g = Σ_pairs (r⁺ − r⁻) ε / N with N the
//! number of rollouts, and takes an Adam step on (l2·θ − g), so θ climbs the
//! fitness. Observation statistics seen by the generation are merged after
//! the update. Randomness is a function of (seed, generation): the state
//! needs no generator, and a resumed run draws what an unbroken one would.

use rand::{RngExt, SeedableRng, rngs::Xoshiro256PlusPlus};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::adam::{AdamConfig, AdamState};
use super::noise::{self, NoiseTable, derive_seed};
use super::shaping::centred_ranks;
use super::task::{Rollout, Tally, Task, evaluate};
use crate::policy::ObsStats;

/// S-ES hyper-parameters; defaults are the paper's (appendix A.2.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EsConfig {
    /// Rollouts per generation (mirrored pairs: even).
    pub population: usize,
    /// Episodes per rollout; its fitness is their mean return.
    pub episodes: usize,
    /// Perturbation scale σ.
    pub sigma: f32,
    pub lr: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub adam_epsilon: f32,
    /// L2 coefficient, folded into the gradient (not decoupled).
    pub l2: f32,
    /// Standard deviation of the noise added to actions in training.
    pub action_noise: f32,
    /// Fraction of rollouts whose observations update the statistics.
    pub obs_fraction: f64,
    pub noise_table_size: usize,
    pub noise_seed: u64,
    /// Seed of the initial parameters and of every generation's draws.
    pub seed: u64,
}

impl Default for EsConfig {
    fn default() -> Self {
        EsConfig {
            population: 256,
            episodes: 5,
            sigma: 0.02,
            lr: 0.01,
            beta1: 0.9,
            beta2: 0.999,
            adam_epsilon: 1e-8,
            l2: 0.005,
            action_noise: 0.01,
            obs_fraction: 0.01,
            noise_table_size: noise::DEFAULT_SIZE,
            noise_seed: 123,
            seed: 0,
        }
    }
}

/// A config field with a value out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct ConfigError {
    pub field: &'static str,
    pub message: String,
}

impl EsConfig {
    /// Checks every field; the error names it.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |field, message: &str| {
            Err(ConfigError {
                field,
                message: message.into(),
            })
        };
        if self.population < 2 || !self.population.is_multiple_of(2) {
            return bad("population", "must be even and at least 2 (mirrored pairs)");
        }
        if self.episodes == 0 {
            return bad("episodes", "must be at least 1");
        }
        for (field, v) in [
            ("sigma", self.sigma),
            ("lr", self.lr),
            ("adam_epsilon", self.adam_epsilon),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, "must be a finite number > 0");
            }
        }
        for (field, v) in [("beta1", self.beta1), ("beta2", self.beta2)] {
            if !(0.0..1.0).contains(&v) {
                return bad(field, "must be in [0, 1)");
            }
        }
        for (field, v) in [("l2", self.l2), ("action_noise", self.action_noise)] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, "must be a finite number >= 0");
            }
        }
        if !(0.0..=1.0).contains(&self.obs_fraction) {
            return bad("obs_fraction", "must be in [0, 1]");
        }
        if self.noise_table_size == 0 {
            return bad("noise_table_size", "must be at least 1");
        }
        Ok(())
    }

    fn adam(&self) -> AdamConfig {
        AdamConfig {
            lr: self.lr,
            beta1: self.beta1,
            beta2: self.beta2,
            epsilon: self.adam_epsilon,
        }
    }
}

/// Everything that evolves during a run; with the config, a checkpoint.
#[derive(Clone, Debug, PartialEq)]
pub struct EsState {
    pub theta: Vec<f32>,
    pub adam: AdamState,
    pub obs: ObsStats,
    /// Generations completed.
    pub generation: u64,
    /// Env steps summed over all rollouts so far.
    pub env_steps: u64,
    /// Rollouts that failed so far.
    pub failed_rollouts: u64,
}

impl EsState {
    /// The start of a run from `theta`, normalising `obs_dim` inputs.
    pub fn from_params(theta: Vec<f32>, obs_dim: usize) -> EsState {
        EsState {
            adam: AdamState::new(theta.len()),
            theta,
            obs: ObsStats::new(obs_dim),
            generation: 0,
            env_steps: 0,
            failed_rollouts: 0,
        }
    }

    /// The start of a run on `task`.
    pub fn new<T: Task>(task: &T, config: &EsConfig) -> EsState {
        let theta = task.initial_params(derive_seed(config.seed, 0x1417));
        assert_eq!(
            theta.len(),
            task.num_params(),
            "a task's initial_params must have num_params values"
        );
        EsState {
            adam: AdamState::new(theta.len()),
            theta,
            obs: ObsStats::new(task.obs_dim()),
            generation: 0,
            env_steps: 0,
            failed_rollouts: 0,
        }
    }
}

/// What one generation did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// The generation just completed (1 for the first).
    pub generation: u64,
    pub env_steps: u64,
    pub generation_env_steps: u64,
    /// Over the rollouts that did not fail (NaN if all failed).
    pub fitness_mean: f64,
    pub fitness_max: f64,
    pub fitness_min: f64,
    pub failed_rollouts: u64,
    pub grad_norm: f64,
    /// ‖θ‖ after the update, and ‖Δθ‖ of the update.
    pub theta_norm: f64,
    pub step_norm: f64,
    /// The rollouts' diagnostics, summed.
    pub tally: Tally,
}

/// ‖a‖ and ‖a − b‖ (in f64).
pub fn norm_and_distance(a: &[f32], b: &[f32]) -> (f64, f64) {
    let (mut norm, mut distance) = (0.0, 0.0);
    for (&x, &y) in a.iter().zip(b) {
        let (x, y) = (f64::from(x), f64::from(y));
        norm += x * x;
        distance += (x - y) * (x - y);
    }
    (norm.sqrt(), distance.sqrt())
}

/// Mean, max and min of the finite values (NaN for all three if none).
pub fn fitness_summary(fitness: &[f64]) -> (f64, f64, f64) {
    let ok: Vec<f64> = fitness.iter().copied().filter(|f| f.is_finite()).collect();
    if ok.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    (
        ok.iter().sum::<f64>() / ok.len() as f64,
        ok.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        ok.iter().copied().fold(f64::INFINITY, f64::min),
    )
}

/// The strategy: an immutable configuration.
#[derive(Clone, Debug)]
pub struct Strategy {
    pub config: EsConfig,
}

/// Parameters per chunk of the parallel gradient (a fixed split, so the sums
/// are the same for any thread count).
const GRAD_CHUNK: usize = 4096;

impl Strategy {
    pub fn new(config: EsConfig) -> Result<Strategy, ConfigError> {
        config.validate()?;
        Ok(Strategy { config })
    }

    /// The noise table this configuration names.
    pub fn noise_table(&self) -> NoiseTable {
        NoiseTable::new(self.config.noise_table_size, self.config.noise_seed)
    }

    /// Noise indices of the next generation's `population / 2` pairs.
    pub fn ask(&self, state: &EsState, noise: &NoiseTable) -> Vec<usize> {
        let bound = noise.index_bound(state.theta.len());
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(derive_seed(
            self.config.seed ^ 0xA5C0,
            state.generation,
        ));
        (0..self.config.population / 2)
            .map(|_| rng.random_range(0..bound))
            .collect()
    }

    /// The state after a generation whose rollouts (in rollout order: +, −
    /// of each pair) gave `rollouts`.
    pub fn tell(
        &self,
        state: &EsState,
        noise: &NoiseTable,
        indices: &[usize],
        rollouts: &[Rollout],
    ) -> (EsState, Metrics) {
        assert_eq!(rollouts.len(), 2 * indices.len(), "two rollouts per pair");
        let fitness: Vec<f64> = rollouts.iter().map(|r| r.fitness).collect();
        let ranks = centred_ranks(&fitness);
        let scale = 1.0 / rollouts.len() as f32;
        let weighted: Vec<(usize, f32)> = indices
            .iter()
            .enumerate()
            .map(|(p, &index)| (index, (ranks[2 * p] - ranks[2 * p + 1]) as f32 * scale))
            .collect();
        let mut next = state.clone();
        let grad_norm = self.apply_gradient(&mut next, noise, &weighted);
        for r in rollouts {
            if let Some(obs) = &r.obs {
                next.obs.merge(obs);
            }
        }
        let generation_env_steps: u64 = rollouts.iter().map(|r| r.steps).sum();
        let failed = rollouts.iter().filter(|r| r.failed).count() as u64;
        next.generation += 1;
        next.env_steps += generation_env_steps;
        next.failed_rollouts += failed;

        let (mean, max, min) = fitness_summary(&fitness);
        let (theta_norm, step_norm) = norm_and_distance(&next.theta, &state.theta);
        let mut tally = Tally::default();
        for r in rollouts {
            tally.add(&r.tally);
        }
        let metrics = Metrics {
            generation: next.generation,
            env_steps: next.env_steps,
            generation_env_steps,
            fitness_mean: mean,
            fitness_max: max,
            fitness_min: min,
            failed_rollouts: failed,
            grad_norm,
            theta_norm,
            step_norm,
            tally,
        };
        (next, metrics)
    }

    /// The Adam step on l2·θ − g with g = Σ wᵢ εᵢ over `weighted` (noise
    /// index, weight) pairs, weights already divided by the number of
    /// rollouts; returns |l2·θ − g|. The mirrored [`Strategy::tell`] and the
    /// hierarchy's groups of four both update through here.
    pub fn apply_gradient(
        &self,
        state: &mut EsState,
        noise: &NoiseTable,
        weighted: &[(usize, f32)],
    ) -> f64 {
        let n = state.theta.len();
        let mut direction = vec![0.0f32; n];
        let theta = &state.theta;
        direction
            .par_chunks_mut(GRAD_CHUNK)
            .enumerate()
            .for_each(|(c, out)| {
                let start = c * GRAD_CHUNK;
                for &(index, w) in weighted {
                    let eps = noise.slice(index + start, out.len());
                    for (o, e) in out.iter_mut().zip(eps) {
                        *o += w * e;
                    }
                }
                for (o, t) in out.iter_mut().zip(&theta[start..]) {
                    *o = self.config.l2 * t - *o;
                }
            });
        let grad_norm = direction
            .iter()
            .map(|&d| f64::from(d) * f64::from(d))
            .sum::<f64>()
            .sqrt();
        state
            .adam
            .step(&self.config.adam(), &mut state.theta, &direction);
        grad_norm
    }

    /// ask, evaluate on the current rayon pool, tell.
    pub fn step<T: Task>(
        &self,
        task: &T,
        state: &EsState,
        noise: &NoiseTable,
    ) -> (EsState, Metrics) {
        let indices = self.ask(state, noise);
        let rollouts = evaluate(task, &self.config, state, noise, &indices);
        self.tell(state, noise, &indices, &rollouts)
    }
}
