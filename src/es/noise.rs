//! The shared Gaussian noise table.
//!
//! Every perturbation is a contiguous slice of one table of f32 N(0, 1)
//! values built from a seed, so workers exchange only slice indices. The
//! table is built in fixed chunks, each from its own generator seeded by
//! (seed, chunk index), so the values do not depend on how many threads
//! build it. Normals come from the Marsaglia polar method with `libm`'s
//! portable `log`: the same bits on every machine.

use rand::{RngExt, SeedableRng, rngs::Xoshiro256PlusPlus};
use rayon::prelude::*;

pub use crate::rng::derive_seed;

/// Values per independently seeded chunk (4 MiB of f32).
const CHUNK: usize = 1 << 20;

/// The paper's table size: 250 M values, 1 GB.
pub const DEFAULT_SIZE: usize = 250_000_000;

/// A table of N(0, 1) values; a perturbation of `n` parameters at index `i`
/// is `table[i..i + n]`.
pub struct NoiseTable {
    values: Vec<f32>,
    seed: u64,
}

fn fill_chunk(seed: u64, chunk_index: usize, out: &mut [f32]) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(derive_seed(seed, chunk_index as u64));
    // 24-bit uniforms on (-1, 1), two from each 64-bit draw.
    const SCALE: f32 = 1.0 / (1u32 << 23) as f32;
    let mut i = 0;
    while i < out.len() {
        // Marsaglia polar: a point in the unit disc gives two normals.
        let bits: u64 = rng.random();
        let u = ((bits >> 40) as f32) * SCALE - 1.0;
        let v = (((bits >> 8) & 0xFF_FFFF) as f32) * SCALE - 1.0;
        let s = u * u + v * v;
        if s >= 1.0 || s == 0.0 {
            continue;
        }
        let factor = (-2.0 * libm::logf(s) / s).sqrt();
        out[i] = u * factor;
        if i + 1 < out.len() {
            out[i + 1] = v * factor;
        }
        i += 2;
    }
}

impl NoiseTable {
    /// Builds a table of `size` values from `seed`, in parallel on the
    /// current rayon pool; the result is the same for any pool size.
    pub fn new(size: usize, seed: u64) -> NoiseTable {
        let mut values = vec![0.0f32; size];
        values
            .par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(i, chunk)| fill_chunk(seed, i, chunk));
        NoiseTable { values, seed }
    }

    /// The same table as [`NoiseTable::new`], built on the calling thread
    /// alone (a small one, where starting rayon's pool is not ours to do).
    pub fn new_on_this_thread(size: usize, seed: u64) -> NoiseTable {
        let mut values = vec![0.0f32; size];
        for (i, chunk) in values.chunks_mut(CHUNK).enumerate() {
            fill_chunk(seed, i, chunk);
        }
        NoiseTable { values, seed }
    }

    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The perturbation of `n` parameters at `index`.
    pub fn slice(&self, index: usize, n: usize) -> &[f32] {
        &self.values[index..index + n]
    }

    /// Largest valid index for a perturbation of `n` parameters, plus one.
    pub fn index_bound(&self, n: usize) -> usize {
        self.values.len().saturating_sub(n) + 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_for_any_thread_count() {
        let build = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| NoiseTable::new(3 * CHUNK + 123, 42).values)
        };
        assert!(build(1) == build(3));
    }

    #[test]
    fn looks_standard_normal() {
        let t = NoiseTable::new(2_000_000, 7);
        let n = t.len() as f64;
        let mean = t.values.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
        let var = t
            .values
            .iter()
            .map(|&x| (f64::from(x) - mean).powi(2))
            .sum::<f64>()
            / n;
        let beyond_2 = t.values.iter().filter(|x| x.abs() > 2.0).count() as f64 / n;
        assert!(mean.abs() < 3e-3, "mean {mean}");
        assert!((var - 1.0).abs() < 5e-3, "variance {var}");
        assert!((beyond_2 - 0.0455).abs() < 1e-3, "P(|x| > 2) = {beyond_2}");
        assert_ne!(
            NoiseTable::new(1000, 8).values,
            NoiseTable::new(1000, 7).values
        );
    }

    #[test]
    fn slices_are_bounded() {
        let t = NoiseTable::new(100, 1);
        assert_eq!(t.index_bound(10), 91);
        assert_eq!(t.slice(90, 10).len(), 10);
    }
}
