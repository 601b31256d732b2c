//! Small problems for testing and benchmarking the optimiser without the
//! robot: a black-box quadratic and a cart-pole balance task.

use rand::{RngExt, SeedableRng, rngs::Xoshiro256PlusPlus};

use super::Tally;
use super::task::{Episode, EpisodeContext, EpisodeFailure, Task};
use crate::policy::mlp::standard_normal;
use crate::policy::{Mlp, ObsStats};

/// Maximise −‖x − x*‖²: one "episode" is one evaluation.
pub struct Sphere {
    pub target: Vec<f32>,
}

impl Sphere {
    /// x* = (1, −1, 1, −1, …) scaled by 0.5, in `dim` dimensions.
    pub fn new(dim: usize) -> Sphere {
        Sphere {
            target: (0..dim)
                .map(|i| if i % 2 == 0 { 0.5 } else { -0.5 })
                .collect(),
        }
    }

    pub fn distance(&self, x: &[f32]) -> f64 {
        x.iter()
            .zip(&self.target)
            .map(|(a, b)| f64::from(a - b).powi(2))
            .sum::<f64>()
            .sqrt()
    }
}

impl Task for Sphere {
    fn num_params(&self) -> usize {
        self.target.len()
    }
    fn obs_dim(&self) -> usize {
        0
    }
    fn initial_params(&self, _seed: u64) -> Vec<f32> {
        vec![0.0; self.target.len()]
    }
    fn episode(
        &self,
        params: &[f32],
        _ctx: &EpisodeContext,
        _obs: Option<&mut ObsStats>,
    ) -> Result<Episode, EpisodeFailure> {
        Ok(Episode {
            ret: -self.distance(params).powi(2),
            steps: 1,
            tally: Tally::default(),
        })
    }
}

/// Cart-pole balance (Barto, Sutton and Anderson's dynamics, continuous
/// force): +1 per step while |angle| < 12° and |x| < 2.4, up to
/// `max_steps`. The policy is a tanh MLP from the normalised 4-d state to a
/// force in ±10 N.
pub struct CartPole {
    pub policy: Mlp,
    pub max_steps: u64,
}

impl CartPole {
    pub fn new(hidden: &[usize], max_steps: u64) -> CartPole {
        CartPole {
            policy: Mlp::new(4, hidden, 1, 10.0),
            max_steps,
        }
    }
}

impl Task for CartPole {
    fn num_params(&self) -> usize {
        self.policy.num_params()
    }
    fn obs_dim(&self) -> usize {
        4
    }
    fn initial_params(&self, seed: u64) -> Vec<f32> {
        self.policy.init(crate::policy::Init::Normc, seed)
    }
    fn episode(
        &self,
        params: &[f32],
        ctx: &EpisodeContext,
        mut obs: Option<&mut ObsStats>,
    ) -> Result<Episode, EpisodeFailure> {
        const G: f32 = 9.8;
        const M_CART: f32 = 1.0;
        const M_POLE: f32 = 0.1;
        const HALF_LENGTH: f32 = 0.5;
        const DT: f32 = 0.02;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(ctx.seed);
        let mut s = [0.0f32; 4];
        for v in &mut s {
            *v = rng.random_range(-0.05..0.05);
        }
        let params = self.policy.pack(params);
        let mut scratch = self.policy.scratch();
        let mut input = [0.0f32; 4];
        let mut force = [0.0f32; 1];
        let mut steps = 0;
        while steps < self.max_steps {
            if let Some(o) = obs.as_deref_mut() {
                o.push(&s);
            }
            ctx.obs_norm.apply(&s, &mut input);
            self.policy
                .forward(&params, &input, &mut scratch, &mut force);
            let f = force[0] + ctx.action_noise * standard_normal(&mut rng);
            let [x, x_dot, th, th_dot] = s;
            let (sin, cos) = (libm::sinf(th), libm::cosf(th)); // portable: same bits everywhere
            let total = M_CART + M_POLE;
            let temp = (f + M_POLE * HALF_LENGTH * th_dot * th_dot * sin) / total;
            let th_acc =
                (G * sin - cos * temp) / (HALF_LENGTH * (4.0 / 3.0 - M_POLE * cos * cos / total));
            let x_acc = temp - M_POLE * HALF_LENGTH * th_acc * cos / total;
            s = [
                x + DT * x_dot,
                x_dot + DT * x_acc,
                th + DT * th_dot,
                th_dot + DT * th_acc,
            ];
            steps += 1;
            if s[0].abs() > 2.4 || s[2].abs() > 12f32.to_radians() {
                break;
            }
        }
        Ok(Episode {
            ret: steps as f64,
            steps,
            tally: Tally {
                terminated: u64::from(steps < self.max_steps),
                ..Tally::default()
            },
        })
    }
}
