//! Running observation statistics and the normalisation they give.
//!
//! As in the reference S-ES (OpenAI's starter): a running sum starting at 0,
//! a sum of squares and a count each starting at 0.01, so that a fresh
//! normalisation is the identity (mean 0, std 1); mean = sum / count; std =
//! √max(sumsq / count − mean², 0.01); a normalised input is
//! clamp((x − mean) / std, −5, 5). (`reference-es.md` says all three start
//! at 0.01; the starter's code starts the sum at 0, and a sum of 0.01 would
//! make the first generation's mean 1 and std 0.1.) A generation
//! uses the statistics frozen at its start ([`ObsNorm`]); what its rollouts
//! saw is merged after the update.

/// Sums over observations, in f64 so that merging in a fixed order is exact
/// enough for hundreds of millions of samples.
#[derive(Clone, Debug, PartialEq)]
pub struct ObsStats {
    pub sum: Vec<f64>,
    pub sumsq: Vec<f64>,
    pub count: f64,
}

const START: f64 = 0.01;
const VARIANCE_FLOOR: f64 = 0.01;
const CLIP: f32 = 5.0;

impl ObsStats {
    /// The statistics a run starts from.
    pub fn new(dim: usize) -> ObsStats {
        ObsStats {
            sum: vec![0.0; dim],
            sumsq: vec![START; dim],
            count: START,
        }
    }

    /// An empty increment, to collect a rollout's observations.
    pub fn zeros(dim: usize) -> ObsStats {
        ObsStats {
            sum: vec![0.0; dim],
            sumsq: vec![0.0; dim],
            count: 0.0,
        }
    }

    pub fn dim(&self) -> usize {
        self.sum.len()
    }

    /// Adds one observation.
    pub fn push(&mut self, x: &[f32]) {
        for ((s, q), &v) in self.sum.iter_mut().zip(&mut self.sumsq).zip(x) {
            let v = f64::from(v);
            *s += v;
            *q += v * v;
        }
        self.count += 1.0;
    }

    /// Adds another set of sums (an increment) into these.
    pub fn merge(&mut self, other: &ObsStats) {
        for (a, b) in self.sum.iter_mut().zip(&other.sum) {
            *a += b;
        }
        for (a, b) in self.sumsq.iter_mut().zip(&other.sumsq) {
            *a += b;
        }
        self.count += other.count;
    }

    /// The normalisation these statistics give.
    pub fn normaliser(&self) -> ObsNorm {
        let mut mean = Vec::with_capacity(self.dim());
        let mut inv_std = Vec::with_capacity(self.dim());
        for (s, q) in self.sum.iter().zip(&self.sumsq) {
            let m = s / self.count;
            let var = (q / self.count - m * m).max(VARIANCE_FLOOR);
            mean.push(m as f32);
            inv_std.push((1.0 / var.sqrt()) as f32);
        }
        ObsNorm { mean, inv_std }
    }
}

/// A frozen normalisation: `clamp((x − mean) · inv_std, −5, 5)`.
#[derive(Clone, Debug, PartialEq)]
pub struct ObsNorm {
    pub mean: Vec<f32>,
    pub inv_std: Vec<f32>,
}

impl ObsNorm {
    /// The identity (for tasks without observations to normalise).
    pub fn identity(dim: usize) -> ObsNorm {
        ObsNorm {
            mean: vec![0.0; dim],
            inv_std: vec![1.0; dim],
        }
    }

    /// Normalises `x` into `out` (same length).
    pub fn apply(&self, x: &[f32], out: &mut [f32]) {
        for (((o, &v), &m), &s) in out.iter_mut().zip(x).zip(&self.mean).zip(&self.inv_std) {
            *o = ((v - m) * s).clamp(-CLIP, CLIP);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_of_known_data() {
        let mut s = ObsStats::zeros(2);
        for i in 0..1000 {
            let x = i as f32 / 999.0; // uniform on [0, 1]: mean 0.5, var ≈ 1/12
            s.push(&[x, 10.0]);
        }
        let mut total = ObsStats::new(2);
        total.merge(&s);
        let n = total.normaliser();
        assert!((n.mean[0] - 0.5).abs() < 1e-3);
        assert!((1.0 / n.inv_std[0] - (1.0f32 / 12.0).sqrt()).abs() < 2e-3);
        // A constant input hits the variance floor: std 0.1.
        assert!((n.inv_std[1] - 10.0).abs() < 1e-3);
        let mut out = [0.0; 2];
        n.apply(&[0.5, 20.0], &mut out);
        assert!(out[0].abs() < 1e-2);
        assert_eq!(out[1], 5.0, "clipped at +5");
    }

    #[test]
    fn fresh_statistics_match_the_reference_start() {
        let n = ObsStats::new(3).normaliser();
        // mean = 0 / 0.01, var = 0.01 / 0.01 - 0 = 1: the identity.
        assert_eq!(n.mean, vec![0.0; 3]);
        assert_eq!(n.inv_std, vec![1.0; 3]);
    }
}
