//! Resampling helpers: the effective sample size, systematic (low-variance) resampling in O(N),
//! and the KLD-sampling bound on the number of particles (Fox, 2003).
//!
//! All take normalised or unnormalised non-negative weights; non-finite or negative entries
//! count as zero, and an all-zero input is treated as uniform so the result is always defined.

/// The effective sample size `(sum w)^2 / sum w^2`; 0 for an empty or all-zero input.
#[must_use]
pub fn effective_sample_size(weights: &[f64]) -> f64 {
    let (mut sum, mut sum_squares) = (0.0, 0.0);
    for &w in weights {
        // NaN and negative entries fail the test; +inf is excluded explicitly.
        if w > 0.0 && w < f64::INFINITY {
            sum += w;
            sum_squares += w * w;
        }
    }
    effective_sample_size_of_sums(sum, sum_squares)
}

/// [`effective_sample_size`] from the sum and the sum of squares of the counted weights (added
/// in order, the others skipped), for a caller that adds them in a loop of its own.
#[inline]
pub(crate) fn effective_sample_size_of_sums(sum: f64, sum_squares: f64) -> f64 {
    if sum_squares > 0.0 { sum * sum / sum_squares } else { 0.0 }
}

/// Systematic resampling: fills `out` with `count` indices into `weights`, one comb tooth at
/// `(offset + k) / count` of the cumulative weight for k in 0..count. `offset` must be in [0, 1)
/// (it is clamped). Each index `i` is drawn `floor` or `ceil` of `count * w_i / sum w` times, so the
/// expected number of copies is exactly `count * w_i / sum w`. Output indices are ascending.
pub fn systematic_resample(weights: &[f64], count: usize, offset: f64, out: &mut Vec<usize>) {
    out.clear();
    if weights.is_empty() || count == 0 {
        return;
    }
    let clean = |w: f64| if w.is_finite() && w > 0.0 { w } else { 0.0 };
    let total: f64 = weights.iter().map(|w| clean(*w)).sum();
    if !(total > 0.0 && total.is_finite()) {
        // Uniform weights: the comb over equal cells.
        let n = weights.len();
        out.extend((0..count).map(|k| (((k as f64 + offset.clamp(0.0, 1.0)) / count as f64) * n as f64) as usize));
        out.iter_mut().for_each(|i| *i = (*i).min(n - 1));
        return;
    }
    let step = total / count as f64;
    let mut tooth = offset.clamp(0.0, 1.0 - f64::EPSILON) * step;
    let mut index = 0;
    let mut cumulative = clean(weights[0]);
    let last = weights.len() - 1;
    for _ in 0..count {
        while tooth >= cumulative && index < last {
            index += 1;
            cumulative += clean(weights[index]);
        }
        out.push(index);
        tooth += step;
    }
}

/// The KLD-sampling bound: the number of particles needed so that, with probability
/// `1 - delta` (`z_quantile` is the upper `1 - delta` quantile of the standard normal), the
/// Kullback-Leibler distance between the sample-based and the true posterior over `occupied_bins`
/// histogram bins stays below `epsilon`.
#[must_use]
pub fn kld_bound(occupied_bins: usize, epsilon: f64, z_quantile: f64) -> f64 {
    if occupied_bins < 2 || !(epsilon > 0.0) {
        return 1.0;
    }
    let k = (occupied_bins - 1) as f64;
    let a = 2.0 / (9.0 * k);
    let cube = 1.0 - a + a.sqrt() * z_quantile;
    k / (2.0 * epsilon) * cube * cube * cube
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn systematic_copies_are_floor_or_ceil() {
        let weights = [0.1, 0.0, 0.55, 0.35];
        let mut out = Vec::new();
        systematic_resample(&weights, 10, 0.3, &mut out);
        assert_eq!(out, vec![0, 2, 2, 2, 2, 2, 2, 3, 3, 3]);
        systematic_resample(&[0.0, 0.0], 3, 0.2, &mut out);
        assert_eq!(out, vec![0, 0, 1]);
        assert!((effective_sample_size(&[0.25; 4]) - 4.0).abs() < 1e-12);
        assert_eq!(effective_sample_size(&[f64::NAN, 0.0]), 0.0);
    }

    #[test]
    fn kld_bound_matches_the_paper_scale() {
        // Fox (2003): epsilon 0.05, delta 0.01 needs roughly 1300 samples for 100 bins.
        let n = kld_bound(100, 0.05, 2.326);
        assert!((1300.0..1400.0).contains(&n), "{n}");
        assert_eq!(kld_bound(1, 0.05, 2.326), 1.0);
    }
}
