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

use std::sync::atomic::AtomicBool;

use rand::{RngExt, SeedableRng, rngs::Xoshiro256PlusPlus};

use super::{Hierarchy, ObsSinks, Policies, Scratch, run_episode};
use crate::env::Env;
use crate::es::method::{
    Generation, Method, Metrics, Played, Worker, finish_generation, ranks_of, run_rollout,
};
use crate::es::noise::{NoiseTable, derive_seed};
use crate::es::work::{Outcome, Perturbation, WorkItem};
use crate::es::{EsConfig, EsState, Strategy};
use crate::field_error::FieldError;
use crate::policy::{ObsStats, PackedParams};

/// The co-evolution: the hierarchy's shape, the ES settings of each
/// network (the same but for the learning rate), and how to make an env.
pub struct Shes<F> {
    pub hierarchy: Hierarchy,
    pub strategy: Strategy,
    /// The primitive's settings; `None`: frozen (no updates, no statistics).
    pub primitive_strategy: Option<Strategy>,
    pub make_env: F,
}

impl<F: Fn() -> Box<dyn Env> + Sync> Shes<F> {
    pub fn new(hierarchy: Hierarchy, config: EsConfig, make_env: F) -> Result<Self, FieldError> {
        if !config.population.is_multiple_of(4) {
            return Err(FieldError {
                field: "policies",
                message: "SHES runs groups of four rollouts: must be a multiple of 4".into(),
            });
        }
        Ok(Shes {
            hierarchy,
            primitive_strategy: Some(Strategy::new(config.clone())?),
            strategy: Strategy::new(config)?,
            make_env,
        })
    }

    /// The same co-evolution with its own learning rate per network; a rate
    /// of 0 freezes that network's parameters and statistics (the primitive
    /// only: a frozen controller would make the hierarchy a fixed policy).
    pub fn with_learning_rates(self, controller: f32, primitive: f32) -> Result<Self, FieldError> {
        let with_lr = |lr: f32| {
            Strategy::new(EsConfig {
                lr,
                ..self.strategy.config.clone()
            })
        };
        let rename = |field: &'static str| {
            move |e: FieldError| FieldError {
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

    /// (controller, primitive) noise indices of each group of the next
    /// generation, drawn independently.
    fn ask(&self, state: &[EsState], noise: &NoiseTable) -> Vec<(usize, usize)> {
        let bound_c = noise.index_bound(state[0].theta.len());
        let bound_p = noise.index_bound(state[1].theta.len());
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(derive_seed(
            self.config().seed ^ 0x5E5,
            state[0].generation,
        ));
        (0..self.config().population / 4)
            .map(|_| (rng.random_range(0..bound_c), rng.random_range(0..bound_p)))
            .collect()
    }
}

/// The state is [controller, primitive].
impl<F: Fn() -> Box<dyn Env> + Sync> Method for Shes<F> {
    fn shapes(&self) -> Vec<(usize, usize)> {
        let h = &self.hierarchy;
        vec![
            (h.controller.num_params(), h.controller.inputs()),
            (h.primitive.num_params(), h.primitive.inputs()),
        ]
    }

    fn initial_state(&self) -> Vec<EsState> {
        let seed = self.config().seed;
        let h = &self.hierarchy;
        vec![
            EsState::from_params(
                h.controller.init(h.init, derive_seed(seed, 0xC0)),
                h.controller.inputs(),
            ),
            EsState::from_params(
                h.primitive.init(h.init, derive_seed(seed, 0x9E)),
                h.primitive.inputs(),
            ),
        ]
    }

    /// Groups of four: (c+, p+), (c+, p−), (c−, p+), (c−, p−).
    fn work(&self, state: &[EsState], noise: &NoiseTable) -> Vec<WorkItem> {
        let c = self.config();
        let generation = state[0].generation;
        let groups = self.ask(state, noise);
        (0..4 * groups.len())
            .map(|k| {
                let (gc, gp) = groups[k / 4];
                let (sc, sp) = match k % 4 {
                    0 => (1.0, 1.0),
                    1 => (1.0, -1.0),
                    2 => (-1.0, 1.0),
                    _ => (-1.0, -1.0),
                };
                let perturbations = vec![
                    Perturbation {
                        index: gc,
                        sign: sc,
                    },
                    Perturbation {
                        index: gp,
                        sign: sp,
                    },
                ];
                WorkItem::new(
                    c.seed,
                    generation,
                    k as u64,
                    c.episodes,
                    c.obs_fraction,
                    perturbations,
                )
            })
            .collect()
    }

    fn worker(&self) -> Box<dyn Worker + '_> {
        Box::new(ShesWorker {
            shes: self,
            env: (self.make_env)(),
            scratch: Scratch::new(&self.hierarchy),
            params: [Vec::new(), Vec::new()],
            packed: Default::default(),
        })
    }

    /// Each network ranked on its own fitness over all rollouts, weights
    /// r1 + r2 − r3 − r4 (controller) and r1 + r3 − r2 − r4 (primitive).
    fn fold(
        &self,
        state: &[EsState],
        noise: &NoiseTable,
        items: &[WorkItem],
        outcomes: &[Outcome],
    ) -> (Vec<EsState>, Metrics) {
        assert_eq!(items.len(), outcomes.len(), "one outcome per item");
        let (rc, rp) = (ranks_of(outcomes, 0), ranks_of(outcomes, 1));
        let scale = 1.0 / outcomes.len() as f32;
        let mut wc = Vec::with_capacity(items.len() / 4);
        let mut wp = Vec::with_capacity(items.len() / 4);
        for g in 0..items.len() / 4 {
            let [c1, c2, c3, c4] = [rc[4 * g], rc[4 * g + 1], rc[4 * g + 2], rc[4 * g + 3]];
            let [p1, p2, p3, p4] = [rp[4 * g], rp[4 * g + 1], rp[4 * g + 2], rp[4 * g + 3]];
            let first = &items[4 * g].perturbations;
            wc.push((first[0].index, (c1 + c2 - c3 - c4) as f32 * scale));
            wp.push((first[1].index, (p1 + p3 - p2 - p4) as f32 * scale));
        }
        let mut next = state.to_vec();
        let grad_c = self.strategy.apply_gradient(&mut next[0], noise, &wc);
        let grad_p = match &self.primitive_strategy {
            Some(p) => p.apply_gradient(&mut next[1], noise, &wp),
            None => 0.0,
        };
        let frozen = [false, self.primitive_strategy.is_none()];
        finish_generation(state, next, outcomes, &frozen, &[grad_c, grad_p])
    }

    fn episodes_per_item(&self) -> usize {
        self.config().episodes
    }
}

/// A thread's env, buffers and perturbed parameters (flat, then packed for
/// the forward pass).
struct ShesWorker<'a, F> {
    shes: &'a Shes<F>,
    env: Box<dyn Env>,
    scratch: Scratch,
    params: [Vec<f32>; 2],
    packed: [PackedParams; 2],
}

impl<F: Fn() -> Box<dyn Env> + Sync> Worker for ShesWorker<'_, F> {
    fn run(
        &mut self,
        generation: &Generation,
        item: &WorkItem,
        cancel: &AtomicBool,
    ) -> Option<Outcome> {
        let (h, config) = (&self.shes.hierarchy, self.shes.config());
        let networks = [&h.controller, &h.primitive];
        for (n, params) in self.params.iter_mut().enumerate() {
            generation.perturbed(n, item.perturbations[n], config.sigma, params);
            networks[n].pack_into(params, &mut self.packed[n]);
        }
        let policies = Policies {
            controller: &self.packed[0],
            primitive: &self.packed[1],
            controller_norm: &generation.norms[0],
            primitive_norm: &generation.norms[1],
        };
        let mut obs = item.record_obs.then(|| {
            [
                ObsStats::zeros(h.controller.inputs()),
                ObsStats::zeros(h.primitive.inputs()),
            ]
        });
        let (env, scratch) = (&mut self.env, &mut self.scratch);
        let mut outcome = run_rollout(item, 2, cancel, |seed| {
            let sinks = obs.as_mut().map(|[controller, primitive]| ObsSinks {
                controller,
                primitive,
            });
            let ep = run_episode(
                h,
                env.as_mut(),
                &policies,
                seed,
                config.action_noise,
                scratch,
                sinks,
                None,
                None,
            );
            Played {
                returns: vec![ep.end.env_return, ep.primitive_return],
                steps: ep.end.steps,
                failed: ep.end.failed,
                tally: ep.tally,
            }
        })?;
        if !outcome.failed {
            outcome.obs = obs.into_iter().flatten().collect();
        }
        Some(outcome)
    }
}
