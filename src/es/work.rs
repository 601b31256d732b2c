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
    pub fn encode(&self, out: &mut Vec<u8>) {
        let u = |out: &mut Vec<u8>, v: u64| out.extend_from_slice(&v.to_le_bytes());
        let f = |out: &mut Vec<u8>, v: f64| out.extend_from_slice(&v.to_bits().to_le_bytes());
        u(out, self.fitness.len() as u64);
        for &x in &self.fitness {
            f(out, x);
        }
        u(out, self.steps);
        u(out, u64::from(self.failed));
        let t = &self.tally;
        for v in [t.episodes, t.terminated, t.goals_set, t.goals_reached] {
            u(out, v);
        }
        f(out, t.goal_distance_sum);
        f(out, t.goal_progress_sum);
        u(out, t.controller_outputs);
        u(out, t.controller_saturated);
        u(out, self.obs.len() as u64);
        for s in &self.obs {
            u(out, s.dim() as u64);
            f(out, s.count);
            for &x in s.sum.iter().chain(&s.sumsq) {
                f(out, x);
            }
        }
    }

    /// Reads one outcome from the front of `bytes`, advancing it.
    pub fn decode(bytes: &mut &[u8]) -> Result<Outcome, DecodeError> {
        let mut r = Reader(bytes);
        let n = r.len(1 << 10)?;
        let fitness = (0..n).map(|_| r.f64()).collect::<Result<_, _>>()?;
        let steps = r.u64()?;
        let failed = r.u64()? != 0;
        let tally = Tally {
            episodes: r.u64()?,
            terminated: r.u64()?,
            goals_set: r.u64()?,
            goals_reached: r.u64()?,
            goal_distance_sum: r.f64()?,
            goal_progress_sum: r.f64()?,
            controller_outputs: r.u64()?,
            controller_saturated: r.u64()?,
        };
        let networks = r.len(1 << 10)?;
        let mut obs = Vec::with_capacity(networks);
        for _ in 0..networks {
            let dim = r.len(1 << 24)?;
            let count = r.f64()?;
            let sum = (0..dim).map(|_| r.f64()).collect::<Result<_, _>>()?;
            let sumsq = (0..dim).map(|_| r.f64()).collect::<Result<_, _>>()?;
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

/// Bytes that are not an encoded [`Outcome`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("a work item's outcome is cut short or malformed")]
pub struct DecodeError;

struct Reader<'a, 'b>(&'a mut &'b [u8]);

impl Reader<'_, '_> {
    fn u64(&mut self) -> Result<u64, DecodeError> {
        let (head, rest) = self.0.split_first_chunk::<8>().ok_or(DecodeError)?;
        *self.0 = rest;
        Ok(u64::from_le_bytes(*head))
    }

    fn f64(&mut self) -> Result<f64, DecodeError> {
        self.u64().map(f64::from_bits)
    }

    /// A length of at most `max` (so that garbage cannot ask for all memory).
    fn len(&mut self, max: u64) -> Result<usize, DecodeError> {
        match self.u64()? {
            n if n <= max => Ok(n as usize),
            _ => Err(DecodeError),
        }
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
        let mut bytes = Vec::new();
        for o in &outcomes {
            o.encode(&mut bytes);
        }
        let mut rest = bytes.as_slice();
        for o in &outcomes {
            let back = Outcome::decode(&mut rest).unwrap();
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
        assert!(rest.is_empty());
        // Cut short anywhere: an error, never a panic.
        for cut in 0..bytes.len() {
            let mut short = &bytes[..cut];
            let first = Outcome::decode(&mut short);
            let second = first.and_then(|_| Outcome::decode(&mut short));
            assert!(second.is_err(), "cut at {cut}");
        }
    }
}
