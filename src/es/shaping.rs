//! Fitness shaping: small pure functions on a generation's returns.
//!
//! We maximise: a higher fitness is better, everywhere in `es`.

/// Centred ranks: each value's rank among all values (0 for the lowest),
/// divided by `n − 1`, minus 0.5, so the results lie in [−0.5, 0.5] and sum
/// to 0. Ties share the mean of their ranks, so the result does not depend
/// on the order of equal values. NaN (a failed rollout) ranks below every
/// number; NaNs tie among themselves. One value gives 0.
pub fn centred_ranks(values: &[f64]) -> Vec<f64> {
    let n = values.len();
    if n < 2 {
        return vec![0.0; n];
    }
    let key = |v: f64| if v.is_nan() { f64::NEG_INFINITY } else { v };
    let mut order: Vec<usize> = (0..n).collect();
    // NaN and −∞ are kept apart: NaN sorts strictly first.
    order.sort_by(|&a, &b| {
        let (x, y) = (values[a], values[b]);
        match (x.is_nan(), y.is_nan()) {
            (true, true) => std::cmp::Ordering::Equal,
            (true, false) => std::cmp::Ordering::Less,
            (false, true) => std::cmp::Ordering::Greater,
            _ => key(x).total_cmp(&key(y)),
        }
    });
    let same = |a: f64, b: f64| (a.is_nan() && b.is_nan()) || a == b;
    let mut ranks = vec![0.0; n];
    let mut start = 0;
    while start < n {
        let mut end = start + 1;
        while end < n && same(values[order[end]], values[order[start]]) {
            end += 1;
        }
        let mean_rank = (start + end - 1) as f64 / 2.0;
        for &i in &order[start..end] {
            ranks[i] = mean_rank / (n - 1) as f64 - 0.5;
        }
        start = end;
    }
    ranks
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distinct_values() {
        assert_eq!(centred_ranks(&[3.0, 1.0, 2.0]), vec![0.5, -0.5, 0.0]);
        assert_eq!(centred_ranks(&[10.0, -4.0]), vec![0.5, -0.5]);
        assert_eq!(centred_ranks(&[7.0]), vec![0.0]);
        assert!(centred_ranks(&[]).is_empty());
    }

    #[test]
    fn ties_share_their_mean_rank() {
        // ranks 0, 1.5, 1.5, 3 over n - 1 = 3
        assert_eq!(
            centred_ranks(&[0.0, 5.0, 5.0, 9.0]),
            vec![-0.5, 0.0, 0.0, 0.5]
        );
        assert_eq!(centred_ranks(&[2.0; 5]), vec![0.0; 5]);
    }

    #[test]
    fn nan_ranks_lowest() {
        let r = centred_ranks(&[1.0, f64::NAN, f64::NEG_INFINITY, 2.0]);
        let expected = [1.0 / 6.0, -0.5, -1.0 / 6.0, 0.5];
        assert!(
            r.iter().zip(expected).all(|(a, b)| (a - b).abs() < 1e-12),
            "{r:?}"
        );
        let r = centred_ranks(&[f64::NAN, 0.0, f64::NAN]);
        assert_eq!(r, vec![-0.25, 0.5, -0.25]);
    }

    #[test]
    fn sum_to_zero_and_keep_order() {
        let v: Vec<f64> = (0..101)
            .map(|i| ((i * 37) % 101) as f64 * 0.5 - 3.0)
            .collect();
        let r = centred_ranks(&v);
        assert!(r.iter().sum::<f64>().abs() < 1e-12);
        for i in 0..v.len() {
            for j in 0..v.len() {
                if v[i] < v[j] {
                    assert!(r[i] < r[j]);
                }
            }
        }
    }
}
