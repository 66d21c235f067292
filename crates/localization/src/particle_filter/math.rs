//! Numerical helpers of the filter: log-sum-exp over weights and likelihoods, a fast and exact
//! enough `exp` for non-positive arguments, and a standard-normal draw.

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// `ln sum_i exp(log_weights_i + log_likelihoods_i)`.
pub(super) fn log_sum_exp_sum(log_weights: &[f64], log_likelihoods: &[f64]) -> f64 {
    let max = log_weights.iter().zip(log_likelihoods).map(|(w, l)| w + l).fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return max;
    }
    let sum: f64 = log_weights.iter().zip(log_likelihoods).map(|(w, l)| exp_nonpositive(w + l - max)).sum();
    max + sum.ln()
}

/// `ln sum_i exp(log_values_i)`.
pub(super) fn log_sum_exp(log_values: &[f64]) -> f64 {
    let max = log_values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return max;
    }
    max + log_values.iter().map(|v| exp_nonpositive(v - max)).sum::<f64>().ln()
}

/// `exp(x)` for `x <= 0`, to about 2 ulp, without the libm call (the weight normalisation does
/// one per particle per step). Range reduction `x = n ln 2 + r` (Cody-Waite), a degree-12
/// Taylor polynomial for `exp(r)` on |r| <= ln 2 / 2 (truncation below 2e-16), and `2^n` from
/// the exponent bits. Below -708 (where the result would be subnormal) it returns 0; NaN gives NaN.
/// Branch-free (the out-of-range cases are selected at the end), so a loop over it vectorises.
#[inline(always)]
pub(super) fn exp_nonpositive(x: f64) -> f64 {
    const LOG2_E: f64 = std::f64::consts::LOG2_E;
    // ln 2 split so that n * LN2_HI is exact (fdlibm's constants).
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    // 1.5 * 2^52: adding it rounds to an integer, which then sits in the low mantissa bits.
    const ROUND: f64 = 6_755_399_441_055_744.0;
    let in_range = x >= -708.0;
    let reduced = if in_range { x.min(0.0) } else { 0.0 };
    let shifted = reduced * LOG2_E + ROUND;
    let n = shifted - ROUND;
    let r = (reduced - n * LN2_HI) - n * LN2_LO;
    let mut p = 1.0 / 479_001_600.0;
    for k in (1..12).rev() {
        p = p * r + 1.0 / FACTORIALS[k];
    }
    let poly = p * r + 1.0;
    // `shifted`'s bits are those of 1.5 * 2^52 plus n (-1022 <= n <= 0); shifted by 52, only
    // n + 1023, the biased exponent of 2^n, is left.
    let scale = f64::from_bits(shifted.to_bits().wrapping_add(1023) << 52);
    let value = poly * scale;
    if in_range {
        value
    } else if x.is_nan() {
        x
    } else {
        0.0
    }
}

/// k! for k in 0..12.
const FACTORIALS: [f64; 12] =
    [1.0, 1.0, 2.0, 6.0, 24.0, 120.0, 720.0, 5040.0, 40_320.0, 362_880.0, 3_628_800.0, 39_916_800.0];

pub(super) fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}
