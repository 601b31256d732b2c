//! The seam between an ES method and whatever runs its rollouts.
//!
//! A [`Method`] turns a state (one [`EsState`] per network) into a
//! generation's [`WorkItem`]s, runs one item in a [`Worker`] to an
//! [`Outcome`], and folds the outcomes, in work-item order, into the next
//! state and the generation's [`Metrics`]. An
//! [`Evaluator`](super::evaluator::Evaluator) maps items to outcomes: the
//! rayon pool, or MPI ranks. Because the items depend only on (seed,
//! generation) and the fold only on the outcomes in order, every evaluator
//! gives the same bits.
//!
//! [`FlatEs`] is S-ES over any [`Task`] (mirrored pairs θ ± σε); the
//! hierarchy's co-evolution is [`crate::hrl::shes::Shes`].

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;
use serde::Serialize;

use super::noise::{NoiseTable, derive_seed};
use super::shaping::centred_ranks;
use super::strategy::{EsConfig, EsState, Strategy};
use super::tally::Tally;
use super::task::{Episode, EpisodeContext, EpisodeFailure, Task};
use super::work::{Outcome, Perturbation, WorkItem, episode_seed};
use crate::field_error::FieldError;
use crate::policy::{ObsNorm, ObsStats};

/// An ES method, as evaluators see it.
pub trait Method: Sync {
    /// (parameters, inputs) of each network, in the state's order.
    fn shapes(&self) -> Vec<(usize, usize)>;
    /// The networks' states at the start of a run.
    fn initial_state(&self) -> Vec<EsState>;
    /// The next generation's rollouts, in order.
    fn work(&self, state: &[EsState], noise: &NoiseTable) -> Vec<WorkItem>;
    /// What one thread reuses from one item to the next (an env, buffers).
    fn worker(&self) -> Box<dyn Worker + '_>;
    /// The state after a generation whose items gave `outcomes` (same order).
    fn fold(
        &self,
        state: &[EsState],
        noise: &NoiseTable,
        items: &[WorkItem],
        outcomes: &[Outcome],
    ) -> (Vec<EsState>, Metrics);
    /// Episodes per work item (for progress).
    fn episodes_per_item(&self) -> usize;
}

/// Runs work items, one at a time.
pub trait Worker {
    /// The item's outcome; `None` if `cancel` was raised meanwhile.
    fn run(
        &mut self,
        generation: &Generation,
        item: &WorkItem,
        cancel: &AtomicBool,
    ) -> Option<Outcome>;
}

/// What every work item of a generation shares.
pub struct Generation<'a> {
    pub state: &'a [EsState],
    pub noise: &'a NoiseTable,
    /// Each network's normalisation, frozen at the generation's start.
    pub norms: Vec<ObsNorm>,
}

impl<'a> Generation<'a> {
    pub fn new(state: &'a [EsState], noise: &'a NoiseTable) -> Generation<'a> {
        Generation {
            state,
            noise,
            norms: state.iter().map(|s| s.obs.normaliser()).collect(),
        }
    }

    /// Network `network`'s parameters θ + sign·σ·ε into `out` (its
    /// allocation reused).
    pub fn perturbed(&self, network: usize, p: Perturbation, sigma: f32, out: &mut Vec<f32>) {
        let theta = &self.state[network].theta;
        let eps = self.noise.slice(p.index, theta.len());
        let scale = p.sign * sigma;
        out.clear();
        out.extend(theta.iter().zip(eps).map(|(t, e)| t + scale * e));
    }
}

/// One network's part of a generation's figures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NetworkMetrics {
    /// Over the rollouts that did not fail (NaN if all failed).
    pub fitness_mean: f64,
    pub fitness_max: f64,
    pub fitness_min: f64,
    /// |l2·θ − g| of its update (0 when frozen).
    pub grad_norm: f64,
    /// ‖θ‖ after the update, and ‖Δθ‖ of the update.
    pub theta_norm: f64,
    pub step_norm: f64,
}

/// What one generation did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// The generation just completed (1 for the first).
    pub generation: u64,
    pub env_steps: u64,
    pub generation_env_steps: u64,
    pub failed_rollouts: u64,
    /// One per network, in the state's order.
    pub networks: Vec<NetworkMetrics>,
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

/// Network `network`'s fitness in each outcome.
pub fn fitness_of(outcomes: &[Outcome], network: usize) -> Vec<f64> {
    outcomes.iter().map(|o| o.fitness[network]).collect()
}

/// Centred ranks of network `network`'s fitness over all outcomes.
pub fn ranks_of(outcomes: &[Outcome], network: usize) -> Vec<f64> {
    centred_ranks(&fitness_of(outcomes, network))
}

/// The part of a fold every method shares, after the parameter updates
/// (`next` holds them, `grad_norms` their sizes): each network's recorded
/// observations merged in work-item order (unless `frozen`), the counters
/// advanced, and the generation measured.
pub fn finish_generation(
    before: &[EsState],
    mut next: Vec<EsState>,
    outcomes: &[Outcome],
    frozen: &[bool],
    grad_norms: &[f64],
) -> (Vec<EsState>, Metrics) {
    for o in outcomes {
        for ((s, stats), &frozen) in next.iter_mut().zip(&o.obs).zip(frozen) {
            if !frozen {
                s.obs.merge(stats);
            }
        }
    }
    let steps: u64 = outcomes.iter().map(|o| o.steps).sum();
    let failed = outcomes.iter().filter(|o| o.failed).count() as u64;
    for s in &mut next {
        s.generation += 1;
        s.env_steps += steps;
        s.failed_rollouts += failed;
    }
    let mut tally = Tally::default();
    for o in outcomes {
        tally.add(&o.tally);
    }
    let networks = (0..next.len())
        .map(|n| {
            let (mean, max, min) = fitness_summary(&fitness_of(outcomes, n));
            let (theta_norm, step_norm) = norm_and_distance(&next[n].theta, &before[n].theta);
            NetworkMetrics {
                fitness_mean: mean,
                fitness_max: max,
                fitness_min: min,
                grad_norm: grad_norms[n],
                theta_norm,
                step_norm,
            }
        })
        .collect();
    let metrics = Metrics {
        generation: next[0].generation,
        env_steps: next[0].env_steps,
        generation_env_steps: steps,
        failed_rollouts: failed,
        networks,
        tally,
    };
    (next, metrics)
}

/// S-ES on one parameter vector: `population / 2` mirrored pairs θ ± σε
/// per generation, `episodes` episodes of `task` each, the pair's rank
/// difference weighting ε.
pub struct FlatEs<T> {
    pub strategy: Strategy,
    pub task: T,
}

impl<T: Task> FlatEs<T> {
    pub fn new(config: EsConfig, task: T) -> Result<FlatEs<T>, FieldError> {
        Ok(FlatEs {
            strategy: Strategy::new(config)?,
            task,
        })
    }

    fn config(&self) -> &EsConfig {
        &self.strategy.config
    }
}

impl<T: Task> Method for FlatEs<T> {
    fn shapes(&self) -> Vec<(usize, usize)> {
        vec![(self.task.num_params(), self.task.obs_dim())]
    }

    fn initial_state(&self) -> Vec<EsState> {
        let theta = self
            .task
            .initial_params(derive_seed(self.config().seed, 0x1417));
        assert_eq!(
            theta.len(),
            self.task.num_params(),
            "a task's initial_params must have num_params values"
        );
        vec![EsState::from_params(theta, self.task.obs_dim())]
    }

    fn work(&self, state: &[EsState], noise: &NoiseTable) -> Vec<WorkItem> {
        let c = self.config();
        let generation = state[0].generation;
        let indices = self.strategy.ask(&state[0], noise);
        (0..2 * indices.len())
            .map(|k| {
                let sign = if k.is_multiple_of(2) { 1.0 } else { -1.0 };
                WorkItem::new(
                    c.seed,
                    generation,
                    k as u64,
                    c.episodes,
                    c.obs_fraction,
                    vec![Perturbation {
                        index: indices[k / 2],
                        sign,
                    }],
                )
            })
            .collect()
    }

    fn worker(&self) -> Box<dyn Worker + '_> {
        Box::new(FlatWorker {
            method: self,
            params: Vec::new(),
        })
    }

    fn fold(
        &self,
        state: &[EsState],
        noise: &NoiseTable,
        items: &[WorkItem],
        outcomes: &[Outcome],
    ) -> (Vec<EsState>, Metrics) {
        assert_eq!(items.len(), outcomes.len(), "one outcome per item");
        let ranks = ranks_of(outcomes, 0);
        let scale = 1.0 / outcomes.len() as f32;
        let weighted: Vec<(usize, f32)> = (0..items.len() / 2)
            .map(|p| {
                let w = (ranks[2 * p] - ranks[2 * p + 1]) as f32 * scale;
                (items[2 * p].perturbations[0].index, w)
            })
            .collect();
        let mut next = state.to_vec();
        let grad_norm = self.strategy.apply_gradient(&mut next[0], noise, &weighted);
        finish_generation(state, next, outcomes, &[false], &[grad_norm])
    }

    fn episodes_per_item(&self) -> usize {
        self.config().episodes
    }
}

struct FlatWorker<'a, T> {
    method: &'a FlatEs<T>,
    params: Vec<f32>,
}

impl<T: Task> Worker for FlatWorker<'_, T> {
    fn run(
        &mut self,
        generation: &Generation,
        item: &WorkItem,
        cancel: &AtomicBool,
    ) -> Option<Outcome> {
        let (config, task) = (self.method.config(), &self.method.task);
        generation.perturbed(0, item.perturbations[0], config.sigma, &mut self.params);
        let mut obs = item.record_obs.then(|| ObsStats::zeros(task.obs_dim()));
        let mut outcome = run_rollout(item, 1, cancel, |seed| {
            let ctx = EpisodeContext {
                seed,
                obs_norm: &generation.norms[0],
                action_noise: config.action_noise,
            };
            match task.episode(&self.params, &ctx, obs.as_mut()) {
                Ok(ep) => Played {
                    returns: vec![ep.ret],
                    steps: ep.steps,
                    failed: false,
                    tally: ep.tally,
                },
                Err(f) => Played {
                    returns: vec![f64::NAN],
                    steps: f.steps,
                    failed: true,
                    tally: Tally::default(),
                },
            }
        })?;
        if !outcome.failed {
            outcome.obs = obs.into_iter().collect();
        }
        Some(outcome)
    }
}

/// One episode of a rollout: each network's return, its steps, whether
/// the physics failed, its diagnostics.
pub struct Played {
    pub returns: Vec<f64>,
    pub steps: u64,
    pub failed: bool,
    pub tally: Tally,
}

/// Runs `item`'s episodes, `episode` given each seed, into an outcome of
/// `networks` fitnesses, each its mean return. The first failure (or
/// non-finite return) ends it and ranks it lowest. The caller adds the
/// recorded statistics. `None` if `cancel` is raised between episodes.
pub fn run_rollout(
    item: &WorkItem,
    networks: usize,
    cancel: &AtomicBool,
    mut episode: impl FnMut(u64) -> Played,
) -> Option<Outcome> {
    let mut totals = vec![0.0; networks];
    let (mut steps, mut tally) = (0, Tally::default());
    for &seed in &item.episode_seeds {
        if cancel.load(Ordering::Relaxed) {
            return None;
        }
        let played = episode(seed);
        steps += played.steps;
        if played.failed || played.returns.iter().any(|r| !r.is_finite()) {
            return Some(Outcome::failure(networks, steps, tally));
        }
        tally.add(&played.tally);
        tally.episodes += 1;
        for (total, r) in totals.iter_mut().zip(&played.returns) {
            *total += r;
        }
    }
    let n = item.episode_seeds.len() as f64;
    Some(Outcome {
        fitness: totals.iter().map(|t| t / n).collect(),
        steps,
        failed: false,
        tally,
        obs: Vec::new(),
    })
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
                seed: evaluation_seed(seed, e),
                obs_norm: &obs_norm,
                action_noise: 0.0,
            };
            task.episode(&state.theta, &ctx, None)
        })
        .collect()
}

/// The seed of evaluation episode `episode` of run seed `seed`.
pub fn evaluation_seed(seed: u64, episode: usize) -> u64 {
    episode_seed(seed, u64::MAX, 0, episode as u64)
}
