//! Seeded random streams every layer shares: sub-seeds derived from a seed
//! and an index, and portable normal draws (the same bits on every machine).

use rand::{RngExt, rngs::Xoshiro256PlusPlus};

/// A seed for sub-stream `index` of `seed` (SplitMix64 finaliser): distinct
/// inputs give well-spread, independent-looking seeds.
pub fn derive_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed ^ index.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One N(0, 1) draw (polar method, portable `libm::log`).
pub fn standard_normal(rng: &mut Xoshiro256PlusPlus) -> f32 {
    loop {
        let u: f64 = rng.random::<f64>() * 2.0 - 1.0;
        let v: f64 = rng.random::<f64>() * 2.0 - 1.0;
        let s = u * u + v * v;
        if s < 1.0 && s > 0.0 {
            return (u * (-2.0 * libm::log(s) / s).sqrt()) as f32;
        }
    }
}
