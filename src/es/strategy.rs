//! The S-ES strategy: configuration apart from state, drawing noise
//! indices and taking the update.
//!
//! One generation of flat S-ES ([`super::method::FlatEs`]): [`Strategy::ask`]
//! draws `population / 2` noise indices; the rollouts θ + σε and θ − σε of
//! each are run; all returns are ranked jointly (centred ranks), g =
//! Σ_pairs (r⁺ − r⁻) ε / N with N the number of rollouts, and
//! [`Strategy::apply_gradient`] takes an Adam step on (l2·θ − g), so θ
//! climbs the fitness. Observation statistics seen by the generation are
//! merged after the update. Randomness is a function of (seed, generation):
//! the state needs no generator, and a resumed run draws what an unbroken
//! one would.

use rand::{RngExt, SeedableRng, rngs::Xoshiro256PlusPlus};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::adam::{AdamConfig, AdamState};
use super::noise::{self, NoiseTable, derive_seed};
use crate::field_error::FieldError;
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

impl EsConfig {
    /// Checks every field; the error names it.
    pub fn validate(&self) -> Result<(), FieldError> {
        let bad = |field, message: &str| {
            Err(FieldError {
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
    pub fn new(config: EsConfig) -> Result<Strategy, FieldError> {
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

    /// The Adam step on l2·θ − g with g = Σ wᵢ εᵢ over `weighted` (noise
    /// index, weight) pairs, weights already divided by the number of
    /// rollouts; returns |l2·θ − g|. Flat S-ES's mirrored pairs and the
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
}
