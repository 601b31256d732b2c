//! Small dense symmetric matrices in f64, row-major `n × n` slices: the
//! Cholesky factorization and solves the Newton solver needs. At the Ant's
//! 14 degrees of freedom a factorization is some 500 multiply-adds, so plain
//! loops in a fixed order serve, and give the same bits on every machine.

/// Why a factorization failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NotPositiveDefinite;

/// Factorizes symmetric positive definite `a` (`n × n`, row-major) in place
/// as `L Lᵀ`: its lower triangle becomes `L` (the upper one is left as is).
pub fn cholesky_in_place(a: &mut [f64], n: usize) -> Result<(), NotPositiveDefinite> {
    debug_assert_eq!(a.len(), n * n);
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if d.is_nan() || d <= 0.0 {
            return Err(NotPositiveDefinite);
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    Ok(())
}

/// Solves `L Lᵀ x = b` in place (`b` becomes `x`), with `l` from
/// [`cholesky_in_place`].
pub fn cholesky_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// `out = a x` for `n × n` row-major `a`.
pub fn mul_vec(a: &[f64], n: usize, x: &[f64], out: &mut [f64]) {
    for (i, o) in out.iter_mut().enumerate().take(n) {
        *o = dot(&a[i * n..(i + 1) * n], x);
    }
}

/// The dot product, summed in index order.
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_a_symmetric_positive_definite_system() {
        let n = 4;
        // A = Bᵀ B + I for a fixed B.
        let b: Vec<f64> = (0..n * n).map(|k| ((k * 7 % 5) as f64) - 2.0).collect();
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = (0..n).map(|k| b[k * n + i] * b[k * n + j]).sum::<f64>()
                    + if i == j { 1.0 } else { 0.0 };
            }
        }
        let x_true = [1.0, -2.0, 0.5, 3.0];
        let mut rhs = vec![0.0; n];
        mul_vec(&a, n, &x_true, &mut rhs);
        let mut l = a.clone();
        cholesky_in_place(&mut l, n).unwrap();
        cholesky_solve(&l, n, &mut rhs);
        for (x, t) in rhs.iter().zip(x_true) {
            assert!((x - t).abs() < 1e-12, "{rhs:?}");
        }
    }

    #[test]
    fn cholesky_refuses_an_indefinite_matrix() {
        let mut a = vec![1.0, 2.0, 2.0, 1.0];
        assert_eq!(cholesky_in_place(&mut a, 2), Err(NotPositiveDefinite));
        let mut nan = vec![f64::NAN];
        assert_eq!(cholesky_in_place(&mut nan, 1), Err(NotPositiveDefinite));
    }
}
