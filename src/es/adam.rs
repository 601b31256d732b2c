//! Adam (Kingma and Ba, 2015) on a flat parameter vector, minimising the
//! vector it is given; [`super::strategy`] hands it `l2·θ − g` so that the
//! parameters climb the fitness gradient `g`.

use serde::{Deserialize, Serialize};

/// Adam's hyper-parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdamConfig {
    pub lr: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub epsilon: f32,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            lr: 0.01,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
        }
    }
}

/// Adam's moments and step count.
#[derive(Clone, Debug, PartialEq)]
pub struct AdamState {
    pub m: Vec<f32>,
    pub v: Vec<f32>,
    pub t: u64,
}

impl AdamState {
    pub fn new(n: usize) -> AdamState {
        AdamState {
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
        }
    }

    /// One step: `theta -= lr_t · m̂ / (√v̂ + ε)` along `grad` (a direction to
    /// descend). The bias correction uses `libm::pow`, so every machine
    /// computes the same step size.
    pub fn step(&mut self, config: &AdamConfig, theta: &mut [f32], grad: &[f32]) {
        self.t += 1;
        let t = self.t as f64;
        let (b1, b2) = (f64::from(config.beta1), f64::from(config.beta2));
        let lr_t = (f64::from(config.lr) * (1.0 - libm::pow(b2, t)).sqrt()
            / (1.0 - libm::pow(b1, t))) as f32;
        let (beta1, beta2, eps) = (config.beta1, config.beta2, config.epsilon);
        for (((th, m), v), &g) in theta.iter_mut().zip(&mut self.m).zip(&mut self.v).zip(grad) {
            *m = beta1 * *m + (1.0 - beta1) * g;
            *v = beta2 * *v + (1.0 - beta2) * g * g;
            *th -= lr_t * *m / (v.sqrt() + eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_each_parameter_by_lr_against_the_sign() {
        let mut s = AdamState::new(3);
        let mut theta = vec![1.0, 1.0, 1.0];
        s.step(&AdamConfig::default(), &mut theta, &[2.0, -0.5, 0.0]);
        // m̂ = g, v̂ = g²: the step is lr · sign(g) (0 for g = 0).
        assert!((theta[0] - 0.99).abs() < 1e-6);
        assert!((theta[1] - 1.01).abs() < 1e-6);
        assert_eq!(theta[2], 1.0);
    }

    #[test]
    fn minimises_a_quadratic() {
        let mut s = AdamState::new(2);
        let mut theta = vec![3.0f32, -2.0];
        let config = AdamConfig {
            lr: 0.05,
            ..AdamConfig::default()
        };
        for _ in 0..2000 {
            let grad: Vec<f32> = theta.iter().map(|x| 2.0 * x).collect();
            s.step(&config, &mut theta, &grad);
        }
        assert!(theta.iter().all(|x| x.abs() < 1e-2), "{theta:?}");
    }
}
