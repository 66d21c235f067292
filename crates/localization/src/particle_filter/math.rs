//! Numerical helpers of the filter: log-sum-exp over weights and likelihoods, a fast and exact
//! enough `exp` for non-positive arguments, and a standard-normal draw.

use super::simd::{Kernel, vectorised};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// `ln sum_i exp(log_weights_i + log_likelihoods_i)` (over the shorter of the two).
pub(super) fn log_sum_exp_sum(log_weights: &[f64], log_likelihoods: &[f64]) -> f64 {
    let n = log_weights.len().min(log_likelihoods.len());
    vectorised(LogSumExp { values: &log_weights[..n], added: Some(&log_likelihoods[..n]) })
}

/// `ln sum_i exp(log_values_i)`.
pub(super) fn log_sum_exp(log_values: &[f64]) -> f64 {
    vectorised(LogSumExp { values: log_values, added: None })
}

/// [`log_sum_exp`] of `values` (plus `added`, element by element, of the same length) as a
/// [`Kernel`].
struct LogSumExp<'a> {
    values: &'a [f64],
    added: Option<&'a [f64]>,
}

impl Kernel for LogSumExp<'_> {
    type Output = f64;

    #[inline(always)]
    fn run(self) -> f64 {
        match self.added {
            Some(added) => log_sum_exp_of::<true>(self.values, added),
            None => log_sum_exp_of::<false>(self.values, &[]),
        }
    }
}

/// [`LogSumExp::run`]. The maximum (NaN skipped, as `f64::max` does) is taken in lanes: the
/// same value as a scan, except that a tie of 0.0 and -0.0 may keep the other one, which gives
/// the same exponentials and the same result. The exponentials are computed four at a time
/// and added in order, from -0.0 as `Sum` does: the bits of a sequential sum.
#[inline(always)]
fn log_sum_exp_of<const ADDED: bool>(values: &[f64], added: &[f64]) -> f64 {
    const LANES: usize = 8;
    let n = values.len();
    let added = if ADDED { &added[..n] } else { added };
    let value = |i: usize| if ADDED { values[i] + added[i] } else { values[i] };
    let mut lanes = [f64::NEG_INFINITY; LANES];
    for start in (0..n / LANES * LANES).step_by(LANES) {
        lanes = std::array::from_fn(|lane| lanes[lane].max(value(start + lane)));
    }
    for i in n / LANES * LANES..n {
        lanes[0] = lanes[0].max(value(i));
    }
    let max = lanes.iter().fold(f64::NEG_INFINITY, |max, &lane| max.max(lane));
    if !max.is_finite() {
        return max;
    }
    let mut sum = -0.0;
    for start in (0..n / 4 * 4).step_by(4) {
        let terms: [f64; 4] = std::array::from_fn(|lane| exp_nonpositive(value(start + lane) - max));
        for term in terms {
            sum += term;
        }
    }
    for i in n / 4 * 4..n {
        sum += exp_nonpositive(value(i) - max);
    }
    max + sum.ln()
}

/// Replaces every value by `exp_nonpositive(value - max)` and returns `max`, the largest value
/// (NaN skipped, as a scan with `f64::max` finds it; see [`log_sum_exp_of`] for the lanes);
/// when `max` is not finite the values are left as they are.
pub(super) fn exp_below_max(values: &mut [f64]) -> f64 {
    vectorised(ExpBelowMax { values })
}

/// [`exp_below_max`] as a [`Kernel`].
struct ExpBelowMax<'a> {
    values: &'a mut [f64],
}

impl Kernel for ExpBelowMax<'_> {
    type Output = f64;

    #[inline(always)]
    fn run(self) -> f64 {
        const LANES: usize = 8;
        let values = self.values;
        let n = values.len();
        let mut lanes = [f64::NEG_INFINITY; LANES];
        for start in (0..n / LANES * LANES).step_by(LANES) {
            lanes = std::array::from_fn(|lane| lanes[lane].max(values[start + lane]));
        }
        for &value in &values[n / LANES * LANES..] {
            lanes[0] = lanes[0].max(value);
        }
        let max = lanes.iter().fold(f64::NEG_INFINITY, |max, &lane| max.max(lane));
        if max.is_finite() {
            for value in values.iter_mut() {
                *value = exp_nonpositive(*value - max);
            }
        }
        max
    }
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
