//! Flat S-ES through the library on a task you write: a point mass on a
//! line that a linear policy must bring to the origin and hold there. Any
//! `Task` (parameters in, an episode's return out) trains the same way, on
//! every core, with the same bits for any thread count.
//!
//!     cargo run --release --example flat_es_own_env

use std::sync::atomic::AtomicBool;

use shes::es::task::{Episode, EpisodeContext, EpisodeFailure, Task};
use shes::es::{EsConfig, FlatEs, Method, Tally, Threads, evaluator};
use shes::policy::ObsStats;

/// A point mass at x, velocity v; the policy's force is w·(x, v) + b.
struct PointMass {
    steps: u64,
}

impl Task for PointMass {
    fn num_params(&self) -> usize {
        3
    }
    fn obs_dim(&self) -> usize {
        0 // no observation normalisation
    }
    fn initial_params(&self, _seed: u64) -> Vec<f32> {
        vec![0.0; 3]
    }
    fn episode(
        &self,
        params: &[f32],
        ctx: &EpisodeContext,
        _obs: Option<&mut ObsStats>,
    ) -> Result<Episode, EpisodeFailure> {
        // The start depends on the episode's seed only.
        let mut x = 1.0 + (ctx.seed % 7) as f64 * 0.25;
        let (mut v, mut ret) = (0.0f64, 0.0);
        for _ in 0..self.steps {
            let force =
                (params[0] as f64 * x + params[1] as f64 * v + params[2] as f64).clamp(-1.0, 1.0);
            v += 0.1 * force;
            x += 0.1 * v;
            ret -= x * x;
        }
        Ok(Episode {
            ret,
            steps: self.steps,
            tally: Tally::default(),
        })
    }
}

fn main() -> anyhow::Result<()> {
    let config = EsConfig {
        population: 32,
        episodes: 2,
        sigma: 0.1,
        lr: 0.05,
        noise_table_size: 100_000,
        seed: 1,
        ..EsConfig::default()
    };
    let method = FlatEs::new(config, PointMass { steps: 100 })?;
    let noise = method.strategy.noise_table();
    let mut state = method.initial_state();
    let never = AtomicBool::new(false);
    for generation in 1..=40 {
        let (next, metrics) = evaluator::step(&method, &Threads::default(), &state, &noise, &never)
            .expect("not cancelled");
        state = next;
        if generation % 10 == 0 {
            let m = &metrics.networks[0];
            println!(
                "generation {generation}: mean return {:.2}, best {:.2}",
                m.fitness_mean, m.fitness_max
            );
        }
    }
    println!("parameters (w_x, w_v, b): {:?}", state[0].theta);
    Ok(())
}
