//! Co-evolving the controller and the primitive (the paper's section 2).
//!
//! A generation is `population / 4` groups of four rollouts. Each group
//! draws a controller noise index and a primitive noise index independently
//! from the one table, and runs (c+, p+), (c+, p−), (c−, p+), (c−, p−), where
//! c± = θc ± σεc and p± = θp ± σεp. The controller's fitness is the env
//! return, the primitive's its own return (mean over `episodes` episodes);
//! each is centred-ranked separately over all rollouts, and each network
//! takes its own Adam step with weights r1 + r2 − r3 − r4 (controller) and
//! r1 + r3 − r2 − r4 (primitive), divided by the number of rollouts. The
//! controller's statistics come only from observations at its steps.
//! Randomness derives from (seed, generation, rollout, episode) and results
//! are gathered in rollout order, so any thread count gives the same bits.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use rand::{RngExt, SeedableRng, rngs::Xoshiro256PlusPlus};
use rayon::prelude::*;
use serde::Serialize;

use super::{EpisodeOutcome, Hierarchy, ObsSinks, Policies, Scratch, run_episode};
use crate::env::Env;
use crate::es::noise::{NoiseTable, derive_seed};
use crate::es::shaping::centred_ranks;
use crate::es::strategy::{fitness_summary, norm_and_distance};
use crate::es::task::{episode_seed, records_obs};
use crate::es::{EsConfig, EsState, Strategy, Tally};
use crate::policy::ObsStats;

/// Both networks' states.
#[derive(Clone, Debug, PartialEq)]
pub struct ShesState {
    pub controller: EsState,
    pub primitive: EsState,
}

impl ShesState {
    pub fn generation(&self) -> u64 {
        self.controller.generation
    }

    pub fn env_steps(&self) -> u64 {
        self.controller.env_steps
    }
}

/// One rollout of a generation.
#[derive(Clone, Debug)]
pub struct ShesRollout {
    pub controller_fitness: f64,
    pub primitive_fitness: f64,
    pub steps: u64,
    pub failed: bool,
    /// Its finished episodes' diagnostics.
    pub tally: Tally,
    pub controller_obs: Option<ObsStats>,
    pub primitive_obs: Option<ObsStats>,
}

/// What one generation did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ShesMetrics {
    pub generation: u64,
    pub env_steps: u64,
    pub generation_env_steps: u64,
    pub controller_fitness_mean: f64,
    pub controller_fitness_max: f64,
    pub primitive_fitness_mean: f64,
    pub primitive_fitness_max: f64,
    pub failed_rollouts: u64,
    /// The rollouts' diagnostics, summed (goals reached: torso within 1 m).
    pub tally: Tally,
    /// ‖θ‖ after the update and ‖Δθ‖ of it: controller, primitive.
    pub theta_norms: [f64; 2],
    pub step_norms: [f64; 2],
}

/// The co-evolution: the hierarchy's shape, the ES settings of each
/// network (the same but for the learning rate), and how to make an env.
pub struct Shes<F> {
    pub hierarchy: Hierarchy,
    pub strategy: Strategy,
    /// The primitive's settings; `None`: frozen (no updates, no statistics).
    pub primitive_strategy: Option<Strategy>,
    pub make_env: F,
    /// Episodes finished in the generation under way (for progress).
    pub episodes_done: Arc<AtomicU64>,
}

impl<F: Fn() -> Box<dyn Env> + Sync> Shes<F> {
    pub fn new(
        hierarchy: Hierarchy,
        config: EsConfig,
        make_env: F,
    ) -> Result<Self, crate::es::strategy::ConfigError> {
        if !config.population.is_multiple_of(4) {
            return Err(crate::es::strategy::ConfigError {
                field: "policies",
                message: "SHES runs groups of four rollouts: must be a multiple of 4".into(),
            });
        }
        Ok(Shes {
            hierarchy,
            primitive_strategy: Some(Strategy::new(config.clone())?),
            strategy: Strategy::new(config)?,
            make_env,
            episodes_done: Arc::new(AtomicU64::new(0)),
        })
    }

    /// The same co-evolution with its own learning rate per network; a rate
    /// of 0 freezes that network's parameters and statistics (the primitive
    /// only: a frozen controller would make the hierarchy a fixed policy).
    pub fn with_learning_rates(
        self,
        controller: f32,
        primitive: f32,
    ) -> Result<Self, crate::es::strategy::ConfigError> {
        let with_lr = |lr: f32| {
            Strategy::new(EsConfig {
                lr,
                ..self.strategy.config.clone()
            })
        };
        let rename = |field: &'static str| {
            move |e: crate::es::strategy::ConfigError| crate::es::strategy::ConfigError {
                field,
                message: e.message,
            }
        };
        Ok(Shes {
            strategy: with_lr(controller).map_err(rename("controller_lr"))?,
            primitive_strategy: if primitive == 0.0 {
                None
            } else {
                Some(with_lr(primitive).map_err(rename("primitive_lr"))?)
            },
            ..self
        })
    }

    fn config(&self) -> &EsConfig {
        &self.strategy.config
    }

    /// The start of a run.
    pub fn initial_state(&self) -> ShesState {
        let seed = self.config().seed;
        let h = &self.hierarchy;
        ShesState {
            controller: EsState::from_params(
                h.controller.init(h.init, derive_seed(seed, 0xC0)),
                h.controller.inputs(),
            ),
            primitive: EsState::from_params(
                h.primitive.init(h.init, derive_seed(seed, 0x9E)),
                h.primitive.inputs(),
            ),
        }
    }

    /// (controller, primitive) noise indices of each group of the next
    /// generation, drawn independently.
    pub fn ask(&self, state: &ShesState, noise: &NoiseTable) -> Vec<(usize, usize)> {
        let bound_c = noise.index_bound(state.controller.theta.len());
        let bound_p = noise.index_bound(state.primitive.theta.len());
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(derive_seed(
            self.config().seed ^ 0x5E5,
            state.generation(),
        ));
        (0..self.config().population / 4)
            .map(|_| (rng.random_range(0..bound_c), rng.random_range(0..bound_p)))
            .collect()
    }

    /// Runs every rollout of a generation on the current rayon pool, in
    /// rollout order; `None` if `cancel` was raised meanwhile.
    pub fn evaluate(
        &self,
        state: &ShesState,
        noise: &NoiseTable,
        groups: &[(usize, usize)],
        cancel: &AtomicBool,
    ) -> Option<Vec<ShesRollout>> {
        let controller_norm = state.controller.obs.normaliser();
        let primitive_norm = state.primitive.obs.normaliser();
        let rollouts: Vec<Option<ShesRollout>> = (0..4 * groups.len())
            .into_par_iter()
            .map_init(
                || {
                    (
                        (self.make_env)(),
                        Scratch::new(&self.hierarchy),
                        Vec::new(),
                        Vec::new(),
                    )
                },
                |(env, scratch, ctrl_params, prim_params), k| {
                    if cancel.load(Ordering::Relaxed) {
                        return None;
                    }
                    let (gc, gp) = groups[k / 4];
                    let sigma = self.config().sigma;
                    let (sc, sp) = match k % 4 {
                        0 => (sigma, sigma),
                        1 => (sigma, -sigma),
                        2 => (-sigma, sigma),
                        _ => (-sigma, -sigma),
                    };
                    perturb(
                        ctrl_params,
                        &state.controller.theta,
                        noise.slice(gc, state.controller.theta.len()),
                        sc,
                    );
                    perturb(
                        prim_params,
                        &state.primitive.theta,
                        noise.slice(gp, state.primitive.theta.len()),
                        sp,
                    );
                    let policies = Policies {
                        controller: ctrl_params,
                        primitive: prim_params,
                        controller_norm: &controller_norm,
                        primitive_norm: &primitive_norm,
                    };
                    self.rollout(state, env.as_mut(), &policies, scratch, k, cancel)
                },
            )
            .collect();
        rollouts.into_iter().collect()
    }

    fn rollout(
        &self,
        state: &ShesState,
        env: &mut dyn Env,
        policies: &Policies,
        scratch: &mut Scratch,
        k: usize,
        cancel: &AtomicBool,
    ) -> Option<ShesRollout> {
        let config = self.config();
        let generation = state.generation();
        let record = records_obs(config, generation, k as u64);
        let mut ctrl_obs = record.then(|| ObsStats::zeros(self.hierarchy.controller.inputs()));
        let mut prim_obs = record.then(|| ObsStats::zeros(self.hierarchy.primitive.inputs()));
        let mut totals = EpisodeOutcome::default();
        let mut tally = Tally::default();
        for e in 0..config.episodes {
            if cancel.load(Ordering::Relaxed) {
                return None;
            }
            let sinks = match (ctrl_obs.as_mut(), prim_obs.as_mut()) {
                (Some(controller), Some(primitive)) => Some(ObsSinks {
                    controller,
                    primitive,
                }),
                _ => None,
            };
            let seed = episode_seed(config.seed, generation, k as u64, e as u64);
            let ep = run_episode(
                &self.hierarchy,
                env,
                policies,
                seed,
                config.action_noise,
                scratch,
                sinks,
                None,
            );
            self.episodes_done.fetch_add(1, Ordering::Relaxed);
            totals.steps += ep.steps;
            if ep.failed || !ep.env_return.is_finite() || !ep.primitive_return.is_finite() {
                totals.failed = true;
                break;
            }
            tally.add(&ep.tally);
            tally.episodes += 1;
            totals.env_return += ep.env_return;
            totals.primitive_return += ep.primitive_return;
        }
        let n = config.episodes as f64;
        Some(ShesRollout {
            controller_fitness: if totals.failed {
                f64::NAN
            } else {
                totals.env_return / n
            },
            primitive_fitness: if totals.failed {
                f64::NAN
            } else {
                totals.primitive_return / n
            },
            steps: totals.steps,
            failed: totals.failed,
            tally,
            controller_obs: if totals.failed { None } else { ctrl_obs },
            primitive_obs: if totals.failed { None } else { prim_obs },
        })
    }

    /// The state after a generation whose rollouts gave `rollouts`.
    pub fn tell(
        &self,
        state: &ShesState,
        noise: &NoiseTable,
        groups: &[(usize, usize)],
        rollouts: &[ShesRollout],
    ) -> (ShesState, ShesMetrics) {
        assert_eq!(rollouts.len(), 4 * groups.len(), "four rollouts per group");
        let fc: Vec<f64> = rollouts.iter().map(|r| r.controller_fitness).collect();
        let fp: Vec<f64> = rollouts.iter().map(|r| r.primitive_fitness).collect();
        let (rc, rp) = (centred_ranks(&fc), centred_ranks(&fp));
        let scale = 1.0 / rollouts.len() as f32;
        let mut wc = Vec::with_capacity(groups.len());
        let mut wp = Vec::with_capacity(groups.len());
        for (g, &(ic, ip)) in groups.iter().enumerate() {
            let [c1, c2, c3, c4] = [rc[4 * g], rc[4 * g + 1], rc[4 * g + 2], rc[4 * g + 3]];
            let [p1, p2, p3, p4] = [rp[4 * g], rp[4 * g + 1], rp[4 * g + 2], rp[4 * g + 3]];
            wc.push((ic, (c1 + c2 - c3 - c4) as f32 * scale));
            wp.push((ip, (p1 + p3 - p2 - p4) as f32 * scale));
        }
        let mut next = state.clone();
        self.strategy
            .apply_gradient(&mut next.controller, noise, &wc);
        if let Some(p) = &self.primitive_strategy {
            p.apply_gradient(&mut next.primitive, noise, &wp);
        }
        for r in rollouts {
            if let Some(o) = &r.controller_obs {
                next.controller.obs.merge(o);
            }
            if let (Some(o), Some(_)) = (&r.primitive_obs, &self.primitive_strategy) {
                next.primitive.obs.merge(o);
            }
        }
        let steps: u64 = rollouts.iter().map(|r| r.steps).sum();
        let failed = rollouts.iter().filter(|r| r.failed).count() as u64;
        for s in [&mut next.controller, &mut next.primitive] {
            s.generation += 1;
            s.env_steps += steps;
            s.failed_rollouts += failed;
        }
        let mut tally = Tally::default();
        for r in rollouts {
            tally.add(&r.tally);
        }
        let (c_norm, c_step) = norm_and_distance(&next.controller.theta, &state.controller.theta);
        let (p_norm, p_step) = norm_and_distance(&next.primitive.theta, &state.primitive.theta);
        let (c_mean, c_max, _) = fitness_summary(&fc);
        let (p_mean, p_max, _) = fitness_summary(&fp);
        let metrics = ShesMetrics {
            generation: next.generation(),
            env_steps: next.env_steps(),
            generation_env_steps: steps,
            controller_fitness_mean: c_mean,
            controller_fitness_max: c_max,
            primitive_fitness_mean: p_mean,
            primitive_fitness_max: p_max,
            failed_rollouts: failed,
            tally,
            theta_norms: [c_norm, p_norm],
            step_norms: [c_step, p_step],
        };
        (next, metrics)
    }

    /// ask, evaluate, tell; `None` if cancelled.
    pub fn step(
        &self,
        state: &ShesState,
        noise: &NoiseTable,
        cancel: &AtomicBool,
    ) -> Option<(ShesState, ShesMetrics)> {
        let groups = self.ask(state, noise);
        self.episodes_done.store(0, Ordering::Relaxed);
        let rollouts = self.evaluate(state, noise, &groups, cancel)?;
        Some(self.tell(state, noise, &groups, &rollouts))
    }
}

/// `out = theta + scale · eps`, reusing `out`'s allocation.
fn perturb(out: &mut Vec<f32>, theta: &[f32], eps: &[f32], scale: f32) {
    out.clear();
    out.extend(theta.iter().zip(eps).map(|(t, e)| t + scale * e));
}
