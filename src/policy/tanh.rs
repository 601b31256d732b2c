//! A fast, accurate f32 tanh.
//!
//! tanh(x) ≈ x·P(x²)/Q(x²) with P and Q of degree 4 in x², fitted here (a
//! Loeb-iterated least-squares fit of the relative error on [0, 9]); |x| is
//! clamped to 9, where tanh rounds to 1 in f32. Maximum absolute error
//! 3.66e-7 (a few ulp near ±1), measured over 400,001 points in
//! `tests::accuracy`. Only +, ×, ÷: the same bits on every machine, and
//! LLVM vectorises it in a loop.

pub const P: [f32; 5] = [
    1.0,
    0.133_850_11,
    3.500_190_3e-3,
    2.067_946_8e-5,
    1.344_213_3e-8,
];
pub const Q: [f32; 5] = [
    1.0,
    0.467_183_32,
    2.589_483_2e-2,
    3.292_930_8e-4,
    7.814_485e-7,
];

/// tanh(x), |error| < 4e-7.
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    let x = x.clamp(-9.0, 9.0);
    let x2 = x * x;
    let p = P[0] + x2 * (P[1] + x2 * (P[2] + x2 * (P[3] + x2 * P[4])));
    let q = Q[0] + x2 * (Q[1] + x2 * (Q[2] + x2 * (Q[3] + x2 * Q[4])));
    x * p / q
}

/// `tanh` over a slice, in place.
#[inline]
pub fn tanh_in_place(values: &mut [f32]) {
    for v in values {
        *v = tanh(*v);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accuracy() {
        let mut worst = 0.0f64;
        for i in 0..=400_000 {
            let x = -12.0 + 24.0 * i as f64 / 400_000.0;
            let err = (f64::from(tanh(x as f32)) - (x as f32 as f64).tanh()).abs();
            worst = worst.max(err);
        }
        println!("tanh: max absolute error {worst:.2e} over 400,001 points in [-12, 12]");
        assert!(worst < 4e-7, "max error {worst}");
    }

    #[test]
    fn odd_bounded_and_exact_at_zero() {
        assert_eq!(tanh(0.0), 0.0);
        for x in [0.1f32, 1.0, 3.0, 8.9, 50.0, f32::MAX] {
            assert_eq!(tanh(-x), -tanh(x));
            assert!(tanh(x) <= 1.0);
        }
        assert_eq!(tanh(1e30), 1.0);
    }
}
