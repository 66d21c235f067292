//! Gaussians: univariate and bivariate densities (diagonal and full covariance), in the linear and
//! the log domain, and numerically safe log-weight normalisation.
//!
//! Filters multiply many small likelihoods; they should add log-densities and call
//! [`normalize_log_weights`], which never produces NaN for finite input and reports when the
//! input was degenerate (all `-inf`, NaN) instead of panicking.

use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

const LN_TWO_PI: f64 = 1.837_877_066_409_345_5; // ln(2 pi)

/// Density of N(mean, sigma^2) at `x`. `sigma` must be positive.
#[must_use]
pub fn normal_pdf(x: f64, mean: f64, sigma: f64) -> f64 {
    let z = (x - mean) / sigma;
    (-0.5 * z * z).exp() / (sigma * TAU.sqrt())
}

/// Log-density of N(mean, sigma^2) at `x`.
#[must_use]
pub fn normal_log_pdf(x: f64, mean: f64, sigma: f64) -> f64 {
    let z = (x - mean) / sigma;
    -0.5 * z * z - sigma.ln() - 0.5 * LN_TWO_PI
}

/// Log-density of a bivariate Gaussian with diagonal covariance at offset (`dx`, `dy`) from the mean.
#[must_use]
pub fn bivariate_diag_log_pdf(dx: f64, dy: f64, sigma_x: f64, sigma_y: f64) -> f64 {
    let zx = dx / sigma_x;
    let zy = dy / sigma_y;
    -0.5 * (zx * zx + zy * zy) - (TAU * sigma_x * sigma_y).ln()
}

/// Density of a bivariate Gaussian with diagonal covariance at offset (`dx`, `dy`) from the mean.
#[must_use]
pub fn bivariate_diag_pdf(dx: f64, dy: f64, sigma_x: f64, sigma_y: f64) -> f64 {
    bivariate_diag_log_pdf(dx, dy, sigma_x, sigma_y).exp()
}

/// A bivariate Gaussian with full covariance, with its inverse and normaliser precomputed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bivariate {
    mean: [f64; 2],
    /// Inverse covariance entries (a, b; b, c).
    inv: [f64; 3],
    /// log of 1 / (2 pi sqrt(det)).
    log_norm: f64,
}

impl Bivariate {
    /// Builds the density from a mean and a covariance `[[sxx, sxy], [sxy, syy]]`; `None` when the
    /// covariance is not symmetric positive definite or not finite.
    #[must_use]
    pub fn try_new(mean: [f64; 2], covariance: [[f64; 2]; 2]) -> Option<Self> {
        let [[sxx, sxy], [syx, syy]] = covariance;
        let finite = mean.iter().chain([sxx, sxy, syx, syy].iter()).all(|v| v.is_finite());
        if !finite || (sxy - syx).abs() > 1e-12 * (sxx.abs() + syy.abs()).max(1e-300) {
            return None;
        }
        let det = sxx * syy - sxy * sxy;
        if sxx <= 0.0 || det <= 0.0 {
            return None;
        }
        Some(Self { mean, inv: [syy / det, -sxy / det, sxx / det], log_norm: -(2.0 * PI).ln() - 0.5 * det.ln() })
    }

    /// Log-density at `point`.
    #[must_use]
    pub fn log_pdf(&self, point: [f64; 2]) -> f64 {
        let dx = point[0] - self.mean[0];
        let dy = point[1] - self.mean[1];
        let [a, b, c] = self.inv;
        self.log_norm - 0.5 * (a * dx * dx + 2.0 * b * dx * dy + c * dy * dy)
    }

    /// Density at `point`.
    #[must_use]
    pub fn pdf(&self, point: [f64; 2]) -> f64 {
        self.log_pdf(point).exp()
    }

    /// The squared Mahalanobis distance of `point` from the mean.
    #[must_use]
    pub fn mahalanobis_squared(&self, point: [f64; 2]) -> f64 {
        let dx = point[0] - self.mean[0];
        let dy = point[1] - self.mean[1];
        let [a, b, c] = self.inv;
        a * dx * dx + 2.0 * b * dx * dy + c * dy * dy
    }
}

/// `ln(sum(exp(x_i)))` computed without overflow. Empty input or all `-inf` gives `-inf`; NaN
/// entries are ignored; a `+inf` entry gives `+inf`.
#[must_use]
pub fn log_sum_exp(values: &[f64]) -> f64 {
    let max = values.iter().copied().filter(|v| !v.is_nan()).fold(f64::NEG_INFINITY, f64::max);
    if max.is_infinite() {
        return max;
    }
    let sum: f64 = values.iter().filter(|v| !v.is_nan()).map(|v| (v - max).exp()).sum();
    max + sum.ln()
}

/// What [`normalize_log_weights`] found in its input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Normalization {
    /// At least one finite log-weight; the result is the exact softmax of the finite entries
    /// (NaN entries became weight 0).
    Normal,
    /// No usable entry (empty, all `-inf` or NaN, or several `+inf`): the weights were made
    /// uniform. The caller should report degraded health.
    Degenerate,
}

/// Turns log-weights into normalised weights in place (softmax).
///
/// For any input the output is finite, non-negative and sums to 1 (unless the slice is empty).
/// NaN entries get weight zero; if nothing usable remains the weights become uniform and
/// [`Normalization::Degenerate`] is returned.
pub fn normalize_log_weights(log_weights: &mut [f64]) -> Normalization {
    if log_weights.is_empty() {
        return Normalization::Degenerate;
    }
    let max = log_weights.iter().copied().filter(|v| !v.is_nan()).fold(f64::NEG_INFINITY, f64::max);
    if max == f64::INFINITY {
        // Every +inf entry shares the mass equally; everything else gets zero.
        let count = log_weights.iter().filter(|v| **v == f64::INFINITY).count() as f64;
        for w in log_weights.iter_mut() {
            *w = if *w == f64::INFINITY { 1.0 / count } else { 0.0 };
        }
        return if count == 1.0 { Normalization::Normal } else { Normalization::Degenerate };
    }
    if max == f64::NEG_INFINITY {
        let uniform = 1.0 / log_weights.len() as f64;
        log_weights.iter_mut().for_each(|w| *w = uniform);
        return Normalization::Degenerate;
    }
    let mut sum = 0.0;
    for w in log_weights.iter_mut() {
        *w = if w.is_nan() { 0.0 } else { (*w - max).exp() };
        sum += *w;
    }
    // sum >= 1 because the maximum contributes exp(0) = 1.
    let inv_sum = 1.0 / sum;
    log_weights.iter_mut().for_each(|w| *w *= inv_sum);
    Normalization::Normal
}

/// Normalises linear weights in place so they sum to 1; non-finite or negative entries become 0.
/// If nothing positive remains the weights become uniform and `Degenerate` is returned.
pub fn normalize_weights(weights: &mut [f64]) -> Normalization {
    let mut sum = 0.0;
    for w in weights.iter_mut() {
        if !w.is_finite() || *w < 0.0 {
            *w = 0.0;
        }
        sum += *w;
    }
    if weights.is_empty() || !(sum > 0.0 && sum.is_finite()) {
        let uniform = 1.0 / weights.len().max(1) as f64;
        weights.iter_mut().for_each(|w| *w = uniform);
        return Normalization::Degenerate;
    }
    let inv_sum = 1.0 / sum;
    weights.iter_mut().for_each(|w| *w *= inv_sum);
    Normalization::Normal
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn densities_agree() {
        assert!((normal_pdf(0.0, 0.0, 1.0) - 0.398_942_280_401_432_7).abs() < 1e-15);
        assert!((normal_log_pdf(1.3, 0.2, 0.7) - normal_pdf(1.3, 0.2, 0.7).ln()).abs() < 1e-12);
        let diag = bivariate_diag_log_pdf(0.3, -0.2, 0.3, 0.3);
        let full = Bivariate::try_new([1.0, 2.0], [[0.09, 0.0], [0.0, 0.09]]).unwrap();
        assert!((diag - full.log_pdf([1.3, 1.8])).abs() < 1e-12);
        // The particle-weight lesson's worked example: sigma 0.3 m, offset (1, 0) m -> 6.84e-3.
        assert!((bivariate_diag_pdf(1.0, 0.0, 0.3, 0.3) - 6.837e-3).abs() < 1e-6);
        assert!(Bivariate::try_new([0.0, 0.0], [[1.0, 2.0], [2.0, 1.0]]).is_none());
        assert!(Bivariate::try_new([0.0, 0.0], [[f64::NAN, 0.0], [0.0, 1.0]]).is_none());
        let correlated = Bivariate::try_new([0.0, 0.0], [[2.0, 0.5], [0.5, 1.0]]).unwrap();
        assert!((correlated.mahalanobis_squared([1.0, 0.0]) - 1.0 / 1.75).abs() < 1e-12);
    }

    #[test]
    fn degenerate_weights_become_uniform() {
        let mut all_neg_inf = [f64::NEG_INFINITY; 4];
        assert_eq!(normalize_log_weights(&mut all_neg_inf), Normalization::Degenerate);
        assert_eq!(all_neg_inf, [0.25; 4]);
        let mut with_nan = [f64::NAN, -1000.0, -1001.0];
        assert_eq!(normalize_log_weights(&mut with_nan), Normalization::Normal);
        assert_eq!(with_nan[0], 0.0);
        assert!((with_nan[1] + with_nan[2] - 1.0).abs() < 1e-15);
        let mut zeros = [0.0, 0.0];
        assert_eq!(normalize_weights(&mut zeros), Normalization::Degenerate);
        assert_eq!(zeros, [0.5, 0.5]);
        assert_eq!(log_sum_exp(&[]), f64::NEG_INFINITY);
        assert!((log_sum_exp(&[1000.0, 1000.0]) - (1000.0 + 2f64.ln())).abs() < 1e-9);
    }

    proptest! {
        #[test]
        fn normalised_log_weights_are_finite_and_sum_to_one(
            log_weights in proptest::collection::vec(-1.0e300f64..1.0e300, 1..200)
        ) {
            let mut weights = log_weights.clone();
            normalize_log_weights(&mut weights);
            prop_assert!(weights.iter().all(|w| w.is_finite() && *w >= 0.0));
            let sum: f64 = weights.iter().sum();
            prop_assert!((sum - 1.0).abs() < 1e-9, "sum {sum}");
            // The largest log-weight keeps the largest weight.
            let argmax_in = log_weights.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|p| p.0);
            let argmax_out = weights.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|p| p.0);
            prop_assert_eq!(weights[argmax_in.unwrap()], weights[argmax_out.unwrap()]);
        }

        #[test]
        fn log_sum_exp_matches_direct_sum(values in proptest::collection::vec(-50.0f64..50.0, 1..50)) {
            let direct: f64 = values.iter().map(|v| v.exp()).sum::<f64>().ln();
            prop_assert!((log_sum_exp(&values) - direct).abs() < 1e-9);
        }
    }
}
