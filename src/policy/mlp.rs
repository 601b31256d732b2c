//! A tanh multi-layer perceptron over a flat parameter vector.
//!
//! Parameters, layer after layer: the weights as `inputs` rows of `outputs`
//! values (row i holds input i's weights to every output), then the
//! `outputs` biases. Every layer, the output one too, ends in tanh; the
//! output is then multiplied by `output_scale` (the action range, ±30 for
//! the Ant's torques).
//!
//! The forward pass reads the parameters repacked ([`Mlp::pack`]): each
//! layer's outputs in blocks of 32, a block's weights input after
//! input, contiguous, so that a block's sums stay in registers while its
//! weights stream through once. Each output is still accumulated from its
//! bias in input order (`y = (b + x₀w₀) + x₁w₁ + …`), the order of one input
//! at a time, so the bits depend neither on the vector width nor on the
//! layout; and the pass allocates nothing.

use rand::{SeedableRng, rngs::Xoshiro256PlusPlus};
use serde::{Deserialize, Serialize};

use super::tanh::tanh_in_place;
pub use crate::rng::standard_normal;

/// The shape of an MLP: input size, hidden sizes, output size, output scale.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    sizes: Vec<usize>,
    output_scale: f32,
}

/// How [`Mlp::init`] draws a network's first parameters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Init {
    /// Glorot-normal weights and biases, as the authors' code (Flux 0.11):
    /// weight std √(2 / (n_in + n_out)), bias std √(2 / (1 + n_out)). The
    /// outputs start spread over their whole range.
    #[default]
    Glorot,
    /// OpenAI's starter: every output's incoming weights N(0, 1) scaled to
    /// norm 1 (0.01 on the output layer), biases 0. The outputs start near 0.
    Normc,
}

/// Outputs a block of the packed layout holds: its sums in eight SSE2
/// registers, or in four AVX ones in a build for CPUs that have AVX
/// (`-C target-cpu=x86-64-v3`: chosen when compiling, never at run time).
/// The bits are the same either way, each sum keeping its order; and the
/// bits fingerprint's 32-wide layers run the block kernel of either build.
const BLOCK: usize = 32;

/// A network's parameters in the forward pass's layout, from [`Mlp::pack`]:
/// the same values as the flat vector, each layer's weights reordered block
/// by block (its biases as they were).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PackedParams {
    values: Vec<f32>,
}

/// Reusable buffers for [`Mlp::forward`].
#[derive(Clone, Debug)]
pub struct MlpScratch {
    a: Vec<f32>,
    b: Vec<f32>,
}

impl Mlp {
    pub fn new(inputs: usize, hidden: &[usize], outputs: usize, output_scale: f32) -> Mlp {
        let mut sizes = Vec::with_capacity(hidden.len() + 2);
        sizes.push(inputs);
        sizes.extend_from_slice(hidden);
        sizes.push(outputs);
        Mlp {
            sizes,
            output_scale,
        }
    }

    pub fn inputs(&self) -> usize {
        self.sizes[0]
    }

    /// Layer widths, inputs first, outputs last.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// What the output layer's tanh is multiplied by.
    pub fn output_scale(&self) -> f32 {
        self.output_scale
    }

    /// The same network reading `inputs` inputs.
    pub fn with_inputs(&self, inputs: usize) -> Mlp {
        let mut sizes = self.sizes.clone();
        sizes[0] = inputs;
        Mlp {
            sizes,
            output_scale: self.output_scale,
        }
    }

    pub fn outputs(&self) -> usize {
        *self.sizes.last().expect("an MLP has an output layer")
    }

    /// Length of the flat parameter vector.
    pub fn num_params(&self) -> usize {
        self.sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
    }

    pub fn scratch(&self) -> MlpScratch {
        let widest = *self.sizes.iter().max().expect("non-empty");
        MlpScratch {
            a: vec![0.0; widest],
            b: vec![0.0; widest],
        }
    }

    /// Initial parameters drawn by `scheme` from `seed`, layer after layer.
    pub fn init(&self, scheme: Init, seed: u64) -> Vec<f32> {
        match scheme {
            Init::Glorot => self.init_glorot(seed),
            Init::Normc => self.init_normc(seed),
        }
    }

    fn init_glorot(&self, seed: u64) -> Vec<f32> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut params = Vec::with_capacity(self.num_params());
        for w in self.sizes.windows(2) {
            let (n_in, n_out) = (w[0], w[1]);
            let weight_std = (2.0 / (n_in + n_out) as f64).sqrt() as f32;
            let bias_std = (2.0 / (1 + n_out) as f64).sqrt() as f32;
            for _ in 0..n_in * n_out {
                params.push(weight_std * standard_normal(&mut rng));
            }
            for _ in 0..n_out {
                params.push(bias_std * standard_normal(&mut rng));
            }
        }
        params
    }

    fn init_normc(&self, seed: u64) -> Vec<f32> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut params = Vec::with_capacity(self.num_params());
        let layers = self.sizes.len() - 1;
        for (l, w) in self.sizes.windows(2).enumerate() {
            let (n_in, n_out) = (w[0], w[1]);
            let norm_target = if l + 1 == layers { 0.01 } else { 1.0 };
            let start = params.len();
            for _ in 0..n_in * n_out {
                params.push(standard_normal(&mut rng));
            }
            for j in 0..n_out {
                let norm = (0..n_in)
                    .map(|i| params[start + i * n_out + j].powi(2))
                    .sum::<f32>()
                    .sqrt();
                for i in 0..n_in {
                    params[start + i * n_out + j] *= norm_target / norm.max(1e-12);
                }
            }
            params.extend(std::iter::repeat_n(0.0, n_out));
        }
        params
    }

    /// `params` (the flat layout) in the forward pass's layout.
    pub fn pack(&self, params: &[f32]) -> PackedParams {
        let mut packed = PackedParams::default();
        self.pack_into(params, &mut packed);
        packed
    }

    /// [`Mlp::pack`] into `packed`'s storage (a rollout's buffer, reused).
    pub fn pack_into(&self, params: &[f32], packed: &mut PackedParams) {
        assert_eq!(params.len(), self.num_params(), "parameter count");
        let values = &mut packed.values;
        values.clear();
        let mut offset = 0;
        for w in self.sizes.windows(2) {
            let (n_in, n_out) = (w[0], w[1]);
            let weights = &params[offset..offset + n_in * n_out];
            for block in (0..n_out).step_by(BLOCK) {
                let width = BLOCK.min(n_out - block);
                for row in weights.chunks_exact(n_out) {
                    values.extend_from_slice(&row[block..block + width]);
                }
            }
            offset += n_in * n_out;
            values.extend_from_slice(&params[offset..offset + n_out]);
            offset += n_out;
        }
    }

    /// `out = output_scale · tanh(layers(input))`. `params` are packed by
    /// [`Mlp::pack`]; `input` has [`Mlp::inputs`] values, `out` [`Mlp::outputs`].
    pub fn forward(
        &self,
        params: &PackedParams,
        input: &[f32],
        scratch: &mut MlpScratch,
        out: &mut [f32],
    ) {
        let params = params.values.as_slice();
        assert_eq!(params.len(), self.num_params(), "parameter count");
        let MlpScratch { a, b } = scratch;
        a[..input.len()].copy_from_slice(input);
        let mut offset = 0;
        let (mut x, mut y) = (a, b);
        for w in self.sizes.windows(2) {
            let (n_in, n_out) = (w[0], w[1]);
            let weights = &params[offset..offset + n_in * n_out];
            let bias = &params[offset + n_in * n_out..offset + n_in * n_out + n_out];
            offset += n_in * n_out + n_out;
            let x_in = &x[..n_in];
            for block in (0..n_out).step_by(BLOCK) {
                let width = BLOCK.min(n_out - block);
                let block_weights = &weights[block * n_in..(block + width) * n_in];
                let sums = &mut y[block..block + width];
                sums.copy_from_slice(&bias[block..block + width]);
                accumulate(block_weights, x_in, sums);
            }
            tanh_in_place(&mut y[..n_out]);
            std::mem::swap(&mut x, &mut y);
        }
        for (o, v) in out.iter_mut().zip(x.iter()) {
            *o = v * self.output_scale;
        }
    }
}

/// `sums[k] += x[i] · weights[i · width + k]`, input after input, for a
/// block of `width = sums.len()` outputs.
#[inline]
fn accumulate(weights: &[f32], x: &[f32], sums: &mut [f32]) {
    debug_assert_eq!(weights.len(), x.len() * sums.len());
    #[cfg(target_arch = "x86_64")]
    if let Ok(sums) = <&mut [f32; BLOCK]>::try_from(&mut *sums) {
        // SSE2 is part of baseline x86-64; AVX is there when the build
        // targets it. Nothing is detected at run time.
        #[cfg(not(target_feature = "avx"))]
        accumulate_block::<std::arch::x86_64::__m128, { BLOCK / 4 }>(weights, x, sums);
        #[cfg(target_feature = "avx")]
        accumulate_block::<std::arch::x86_64::__m256, { BLOCK / 8 }>(weights, x, sums);
        return;
    }
    let width = sums.len();
    for (xi, row) in x.iter().zip(weights.chunks_exact(width)) {
        for (s, w) in sums.iter_mut().zip(row) {
            *s += xi * w;
        }
    }
}

/// A vector register of f32 lanes, each lane IEEE f32 arithmetic: the
/// portable loop's operations, lane by lane.
#[cfg(target_arch = "x86_64")]
trait Lanes: Copy {
    const WIDTH: usize;
    /// The first [`Lanes::WIDTH`] values of `values`.
    fn load(values: &[f32]) -> Self;
    fn store(self, values: &mut [f32]);
    fn splat(x: f32) -> Self;
    /// `self + x·w`, rounded after the product and after the sum (no FMA).
    fn add_product(self, x: Self, w: Self) -> Self;
}

#[cfg(target_arch = "x86_64")]
impl Lanes for std::arch::x86_64::__m128 {
    const WIDTH: usize = 4;
    #[inline(always)]
    fn load(values: &[f32]) -> Self {
        let four: &[f32; 4] = values[..4].try_into().expect("four values");
        // SAFETY: SSE2 is part of baseline x86-64; the read is of an array of four.
        unsafe { std::arch::x86_64::_mm_loadu_ps(four.as_ptr()) }
    }
    #[inline(always)]
    fn store(self, values: &mut [f32]) {
        let four: &mut [f32; 4] = (&mut values[..4]).try_into().expect("four values");
        // SAFETY: as in `load`; the write is of an array of four.
        unsafe { std::arch::x86_64::_mm_storeu_ps(four.as_mut_ptr(), self) }
    }
    #[inline(always)]
    fn splat(x: f32) -> Self {
        // SAFETY: SSE2 is part of baseline x86-64.
        unsafe { std::arch::x86_64::_mm_set1_ps(x) }
    }
    #[inline(always)]
    fn add_product(self, x: Self, w: Self) -> Self {
        use std::arch::x86_64::{_mm_add_ps, _mm_mul_ps};
        // SAFETY: SSE2 is part of baseline x86-64.
        unsafe { _mm_add_ps(self, _mm_mul_ps(x, w)) }
    }
}

#[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
impl Lanes for std::arch::x86_64::__m256 {
    const WIDTH: usize = 8;
    #[inline(always)]
    fn load(values: &[f32]) -> Self {
        let eight: &[f32; 8] = values[..8].try_into().expect("eight values");
        // SAFETY: the build targets AVX; the read is of an array of eight.
        unsafe { std::arch::x86_64::_mm256_loadu_ps(eight.as_ptr()) }
    }
    #[inline(always)]
    fn store(self, values: &mut [f32]) {
        let eight: &mut [f32; 8] = (&mut values[..8]).try_into().expect("eight values");
        // SAFETY: as in `load`; the write is of an array of eight.
        unsafe { std::arch::x86_64::_mm256_storeu_ps(eight.as_mut_ptr(), self) }
    }
    #[inline(always)]
    fn splat(x: f32) -> Self {
        // SAFETY: the build targets AVX.
        unsafe { std::arch::x86_64::_mm256_set1_ps(x) }
    }
    #[inline(always)]
    fn add_product(self, x: Self, w: Self) -> Self {
        use std::arch::x86_64::{_mm256_add_ps, _mm256_mul_ps};
        // SAFETY: the build targets AVX. Separate multiply and add, never
        // fused, even where the CPU has FMA.
        unsafe { _mm256_add_ps(self, _mm256_mul_ps(x, w)) }
    }
}

/// [`accumulate`] for a whole block, its sums in `REGS` registers of
/// lanes `L` (`REGS · L::WIDTH = BLOCK`).
#[cfg(target_arch = "x86_64")]
#[inline]
fn accumulate_block<L: Lanes, const REGS: usize>(
    weights: &[f32],
    x: &[f32],
    sums: &mut [f32; BLOCK],
) {
    assert_eq!(REGS * L::WIDTH, BLOCK, "registers for a block");
    assert_eq!(weights.len(), x.len() * BLOCK);
    let mut acc: [L; REGS] = std::array::from_fn(|k| L::load(&sums[k * L::WIDTH..]));
    // Four inputs an iteration (each sum still gains x0·w0, x1·w1, x2·w2,
    // then x3·w3): the loop's own four instructions are paid once for four
    // inputs. With SSE2, 108 instructions for 128 multiply-adds where one
    // input at a time took 120. The inputs left over go one at a time.
    let input_quads = x.chunks_exact(4);
    let row_quads = weights.chunks_exact(4 * BLOCK);
    let (rest_inputs, rest_rows) = (input_quads.remainder(), row_quads.remainder());
    for (xq, rows) in input_quads.zip(row_quads) {
        let xv: [L; 4] = std::array::from_fn(|q| L::splat(xq[q]));
        for (k, a) in acc.iter_mut().enumerate() {
            for (q, &xq) in xv.iter().enumerate() {
                *a = a.add_product(xq, L::load(&rows[q * BLOCK + k * L::WIDTH..]));
            }
        }
    }
    for (&xi, row) in rest_inputs.iter().zip(rest_rows.chunks_exact(BLOCK)) {
        let xv = L::splat(xi);
        for (k, a) in acc.iter_mut().enumerate() {
            *a = a.add_product(xv, L::load(&row[k * L::WIDTH..]));
        }
    }
    for (k, a) in acc.iter().enumerate() {
        a.store(&mut sums[k * L::WIDTH..]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_and_shapes() {
        let mlp = Mlp::new(30, &[256, 256], 8, 30.0);
        assert_eq!(
            mlp.num_params(),
            30 * 256 + 256 + 256 * 256 + 256 + 256 * 8 + 8
        );
        assert_eq!(mlp.init(Init::Normc, 1).len(), mlp.num_params());
        assert_eq!(mlp.init(Init::Glorot, 1).len(), mlp.num_params());
    }

    #[test]
    fn glorot_draws_weights_and_biases_at_their_spreads() {
        let mlp = Mlp::new(300, &[200], 1, 1.0);
        let p = mlp.init(Init::Glorot, 3);
        let std = |v: &[f32]| {
            let n = v.len() as f64;
            let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
            (v.iter()
                .map(|&x| (f64::from(x) - mean).powi(2))
                .sum::<f64>()
                / n)
                .sqrt()
        };
        let weights = &p[..300 * 200];
        let biases = &p[300 * 200..300 * 200 + 200];
        let (w, b) = (std(weights), std(biases));
        assert!(
            (w / (2.0f64 / 500.0).sqrt() - 1.0).abs() < 0.02,
            "weight std {w}"
        );
        assert!(
            (b / (2.0f64 / 201.0).sqrt() - 1.0).abs() < 0.15,
            "bias std {b}"
        );
        // normc instead starts every bias at 0 and the output layer small.
        let q = mlp.init(Init::Normc, 3);
        assert!(q[300 * 200..300 * 200 + 200].iter().all(|&x| x == 0.0));
    }

    #[test]
    fn matches_a_plain_evaluation() {
        let mlp = Mlp::new(3, &[4], 2, 2.0);
        let params = mlp.init(Init::Glorot, 5);
        let x = [0.5f32, -1.0, 2.0];
        // Plain f64 evaluation of the documented layout.
        let layer = |p: &[f32], x: &[f64], n_in: usize, n_out: usize| -> Vec<f64> {
            (0..n_out)
                .map(|j| {
                    let s: f64 = (0..n_in)
                        .map(|i| x[i] * f64::from(p[i * n_out + j]))
                        .sum::<f64>()
                        + f64::from(p[n_in * n_out + j]);
                    s.tanh()
                })
                .collect()
        };
        let h = layer(&params, &[0.5, -1.0, 2.0], 3, 4);
        let o = layer(&params[3 * 4 + 4..], &h, 4, 2);
        let mut out = [0.0f32; 2];
        mlp.forward(&mlp.pack(&params), &x, &mut mlp.scratch(), &mut out);
        for k in 0..2 {
            assert!(
                (f64::from(out[k]) - 2.0 * o[k]).abs() < 1e-5,
                "{out:?} vs {o:?}"
            );
        }
    }

    /// A whole block's sums, four inputs an iteration, have the bits of the
    /// portable loop's, one input at a time, for every count of inputs left
    /// over.
    #[test]
    fn a_block_sums_as_one_input_at_a_time() {
        for n_in in 0..=9 {
            let x: Vec<f32> = (0..n_in).map(|i| (i as f32 * 1.3).sin() * 2.0).collect();
            let weights: Vec<f32> = (0..n_in * BLOCK)
                .map(|k| (k as f32 * 0.37).cos() * 0.9)
                .collect();
            let bias: Vec<f32> = (0..BLOCK).map(|j| j as f32 * 0.01 - 0.1).collect();
            let mut sums = bias.clone();
            accumulate(&weights, &x, &mut sums);
            let plain: Vec<u32> = (0..BLOCK)
                .map(|j| {
                    let mut s = bias[j];
                    for i in 0..n_in {
                        s += x[i] * weights[i * BLOCK + j];
                    }
                    s.to_bits()
                })
                .collect();
            assert_eq!(
                sums.iter().map(|s| s.to_bits()).collect::<Vec<_>>(),
                plain,
                "{n_in} inputs"
            );
        }
    }

    /// The packed pass gives the bits of the plainest evaluation of the
    /// flat layout, one input at a time from the bias, over widths with
    /// whole blocks, a remainder and a block alone.
    #[test]
    fn packed_pass_has_the_bits_of_one_input_at_a_time() {
        let mlp = Mlp::new(5, &[70, 32, 33], 3, 2.0);
        let params = mlp.init(Init::Glorot, 9);
        let packed = mlp.pack(&params);
        let mut scratch = mlp.scratch();
        for t in 0..20 {
            let input: Vec<f32> = (0..5)
                .map(|i| ((t * 5 + i) as f32 * 0.77).sin() * 3.0)
                .collect();
            let mut x = input.clone();
            let mut offset = 0;
            for w in mlp.sizes().windows(2) {
                let (n_in, n_out) = (w[0], w[1]);
                let weights = &params[offset..offset + n_in * n_out];
                let bias = &params[offset + n_in * n_out..offset + n_in * n_out + n_out];
                offset += n_in * n_out + n_out;
                x = (0..n_out)
                    .map(|j| {
                        let mut y = bias[j];
                        for i in 0..n_in {
                            y += x[i] * weights[i * n_out + j];
                        }
                        super::super::tanh::tanh(y)
                    })
                    .collect();
            }
            let mut out = [0.0f32; 3];
            mlp.forward(&packed, &input, &mut scratch, &mut out);
            let plain = x.iter().map(|v| (v * 2.0).to_bits()).collect::<Vec<_>>();
            assert_eq!(out.map(f32::to_bits).to_vec(), plain, "input {t}");
        }
    }

    #[test]
    fn output_is_bounded_by_its_scale() {
        let mlp = Mlp::new(4, &[8], 3, 30.0);
        let params: Vec<f32> = (0..mlp.num_params())
            .map(|i| (i as f32 * 0.37).sin() * 50.0)
            .collect();
        let mut out = [0.0; 3];
        mlp.forward(
            &mlp.pack(&params),
            &[1.0, -2.0, 3.0, 4.0],
            &mut mlp.scratch(),
            &mut out,
        );
        assert!(out.iter().all(|o| o.abs() <= 30.0));
    }
}
