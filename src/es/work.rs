//! A generation as a list of work items, and what running one gives.
//!
//! A [`WorkItem`] is one rollout: a perturbation of each network (a noise
//! index and a sign), its episodes' seeds, and whether it records
//! observation statistics. It is small and depends only on (seed,
//! generation), so every process can derive the whole list itself; only
//! [`Outcome`]s travel between processes, in the compact, bit-exact
//! encoding of [`Outcome::encode`].

use rand::{RngExt, SeedableRng, rngs::Xoshiro256PlusPlus};
use serde::{Deserialize, Serialize};

use super::checkpoint::{CheckpointError, Reader, Writer};
use super::noise::derive_seed;
use super::tally::Tally;
use crate::policy::ObsStats;

/// One network's perturbation: θ + sign·σ·ε with ε the table's values
/// from `index` on.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Perturbation {
    pub index: usize,
    /// +1 or −1.
    pub sign: f32,
}

/// One rollout of a generation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WorkItem {
    /// Its place in the generation (results are folded in this order).
    pub rollout: u64,
    /// One per network, in the state's order.
    pub perturbations: Vec<Perturbation>,
    pub episode_seeds: Vec<u64>,
    /// Whether its observations update the statistics.
    pub record_obs: bool,
}

impl WorkItem {
    /// Rollout `rollout` of `generation` with `episodes` episodes, run seed
    /// `seed`, recording observations with probability `obs_fraction`.
    pub fn new(
        seed: u64,
        generation: u64,
        rollout: u64,
        episodes: usize,
        obs_fraction: f64,
        perturbations: Vec<Perturbation>,
    ) -> WorkItem {
        WorkItem {
            rollout,
            perturbations,
            episode_seeds: (0..episodes as u64)
                .map(|e| episode_seed(seed, generation, rollout, e))
                .collect(),
            record_obs: records_obs(seed, obs_fraction, generation, rollout),
        }
    }
}

/// What a work item gave.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// One per network (its own return, mean over the episodes); NaN when
    /// the rollout failed.
    pub fitness: Vec<f64>,
    pub steps: u64,
    pub failed: bool,
    /// Its finished episodes' diagnostics.
    pub tally: Tally,
    /// One per network when it recorded observations and did not fail;
    /// empty otherwise.
    pub obs: Vec<ObsStats>,
}

impl Outcome {
    /// A failed rollout of `networks` networks after `steps` steps.
    pub fn failure(networks: usize, steps: u64, tally: Tally) -> Outcome {
        Outcome {
            fitness: vec![f64::NAN; networks],
            steps,
            failed: true,
            tally,
            obs: Vec::new(),
        }
    }

    /// Appends its bytes (little-endian, every float's bits as they are).
    pub fn encode(&self, w: &mut Writer) {
        w.f64s(&self.fitness);
        w.u64(self.steps);
        w.u64(u64::from(self.failed));
        let t = &self.tally;
        for v in [t.episodes, t.terminated, t.goals_set, t.goals_reached] {
            w.u64(v);
        }
        w.f64(t.goal_distance_sum);
        w.f64(t.goal_progress_sum);
        w.u64(t.controller_outputs);
        w.u64(t.controller_saturated);
        w.u64(self.obs.len() as u64);
        for s in &self.obs {
            w.f64s(&s.sum);
            w.f64s(&s.sumsq);
            w.f64(s.count);
        }
    }

    /// Reads what [`Outcome::encode`] wrote.
    pub fn decode(r: &mut Reader) -> Result<Outcome, CheckpointError> {
        let fitness = r.f64s("outcome.fitness")?;
        let steps = r.u64("outcome.steps")?;
        let failed = r.u64("outcome.failed")? != 0;
        let tally = Tally {
            episodes: r.u64("outcome.tally")?,
            terminated: r.u64("outcome.tally")?,
            goals_set: r.u64("outcome.tally")?,
            goals_reached: r.u64("outcome.tally")?,
            goal_distance_sum: r.f64("outcome.tally")?,
            goal_progress_sum: r.f64("outcome.tally")?,
            controller_outputs: r.u64("outcome.tally")?,
            controller_saturated: r.u64("outcome.tally")?,
        };
        let networks = r.u64("outcome.obs")?.min(16);
        let mut obs = Vec::new();
        for _ in 0..networks {
            let sum = r.f64s("outcome.obs.sum")?;
            let sumsq = r.f64s("outcome.obs.sumsq")?;
            let count = r.f64("outcome.obs.count")?;
            obs.push(ObsStats { sum, sumsq, count });
        }
        Ok(Outcome {
            fitness,
            steps,
            failed,
            tally,
            obs,
        })
    }
}

/// The seed of rollout `rollout`, episode `episode` of generation `generation`.
pub fn episode_seed(seed: u64, generation: u64, rollout: u64, episode: u64) -> u64 {
    derive_seed(derive_seed(derive_seed(seed, generation), rollout), episode)
}

/// Whether rollout `rollout` of `generation` contributes its observations.
pub fn records_obs(seed: u64, obs_fraction: f64, generation: u64, rollout: u64) -> bool {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(derive_seed(
        derive_seed(seed ^ 0x0B5E_57A7, generation),
        rollout,
    ));
    rng.random::<f64>() < obs_fraction
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outcomes_travel_bit_for_bit() {
        let mut stats = ObsStats::zeros(3);
        stats.push(&[1.5, -2.0, f32::MIN_POSITIVE]);
        let outcomes = [
            Outcome {
                fitness: vec![1.25, -0.0],
                steps: 500,
                failed: false,
                tally: Tally {
                    episodes: 5,
                    goals_set: 20,
                    goal_progress_sum: 0.1 + 0.2,
                    ..Tally::default()
                },
                obs: vec![stats.clone(), ObsStats::new(2)],
            },
            Outcome::failure(1, 7, Tally::default()),
        ];
        let mut w = Writer::default();
        for o in &outcomes {
            o.encode(&mut w);
        }
        let bytes = w.bytes;
        let mut r = Reader::new(&bytes, "test");
        for o in &outcomes {
            let back = Outcome::decode(&mut r).unwrap();
            assert_eq!(back.fitness.len(), o.fitness.len());
            for (a, b) in back.fitness.iter().zip(&o.fitness) {
                assert_eq!(a.to_bits(), b.to_bits(), "NaN and −0 keep their bits");
            }
            assert_eq!(
                (back.steps, back.failed, back.tally),
                (o.steps, o.failed, o.tally)
            );
            assert_eq!(back.obs, o.obs);
        }
        assert!(r.is_done());
        // Cut short anywhere: an error, never a panic.
        for cut in 0..bytes.len() {
            let mut r = Reader::new(&bytes[..cut], "test");
            let both = Outcome::decode(&mut r).and_then(|_| Outcome::decode(&mut r));
            assert!(both.is_err(), "cut at {cut}");
        }
    }
}
