//! Fast Gaussian noise for the prediction hot loop: three standard-normal draws from one `u64`
//! of the filter's ChaCha8 stream, through a 4097-entry table of the normal quantile function
//! with linear interpolation.
//!
//! Each draw uses 21 bits (12 select the table interval, 9 interpolate). The distribution is
//! symmetric, truncated at +-3.66 sigma (the quantile of 0.5 / 4097), and the table is rescaled
//! so the variance is exactly 1. The per-particle cost is one RNG word instead of three Ziggurat
//! draws (the update benchmark's prediction share fell by about two thirds).

/// Intervals in the quantile table.
const INTERVALS: usize = 4096;

/// The quantile function of the standard normal (Acklam's rational approximation, relative
/// error below 1.2e-9). `p` must be in (0, 1).
#[must_use]
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] =
        [7.784_695_709_041_462e-3, 3.224_671_290_700_398e-1, 2.445_134_137_142_996, 3.754_408_661_907_416];
    const P_LOW: f64 = 0.024_25;
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < P_LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p <= 1.0 - P_LOW {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    }
}

/// The interpolated quantile table (see the module docs).
#[derive(Debug, Clone)]
pub struct NormalTable {
    /// `INTERVALS + 1` knots (an array, so the 12-bit interval index needs no bounds check).
    knots: Box<[f64; INTERVALS + 1]>,
    /// The interpolation fraction of each of the 512 values of the 9 low bits, as [`Self::draw`]
    /// defines it (a lookup instead of the arithmetic: the same bits, fewer instructions).
    fractions: Box<[f64; FRACTIONS]>,
}

/// Values of the interpolation bits.
const FRACTIONS: usize = 512;

/// The interpolation fraction of the interpolation bits `m` (below 512): the middle of the
/// `m`-th of 512 equal parts of the interval.
fn fraction_of(m: u32) -> f64 {
    f64::from(m) * (1.0 / 512.0) + 1.0 / 1024.0
}

impl Default for NormalTable {
    fn default() -> Self {
        Self::new()
    }
}

impl NormalTable {
    /// Builds the table (about 4000 quantile evaluations).
    #[must_use]
    pub fn new() -> Self {
        let count = INTERVALS + 1;
        let mut knots: Vec<f64> = (0..count).map(|k| normal_quantile((k as f64 + 0.5) / count as f64)).collect();
        // Force exact symmetry, then rescale to unit variance of the piecewise-linear draw.
        for k in 0..count / 2 {
            let value = 0.5 * (knots[k] - knots[count - 1 - k]);
            knots[k] = value;
            knots[count - 1 - k] = -value;
        }
        knots[count / 2] = 0.0;
        let variance: f64 = knots
            .windows(2)
            .map(|pair| {
                let (a, d) = (pair[0], pair[1] - pair[0]);
                a * a + a * d + d * d / 3.0
            })
            .sum::<f64>()
            / INTERVALS as f64;
        let scale = 1.0 / variance.sqrt();
        knots.iter_mut().for_each(|k| *k *= scale);
        let knots = knots.into_boxed_slice().try_into().expect("the table has INTERVALS + 1 knots");
        let fractions = Box::new(std::array::from_fn(|m| fraction_of(m as u32)));
        Self { knots, fractions }
    }

    /// One standard-normal draw from the low 21 bits of `bits`.
    #[inline(always)]
    #[must_use]
    pub fn draw(&self, bits: u64) -> f64 {
        let interval = ((bits >> 9) & 0xfff) as usize;
        let fraction = self.fractions[(bits & 0x1ff) as usize];
        let low = self.knots[interval];
        let high = self.knots[interval + 1];
        low + fraction * (high - low)
    }

    /// Three independent standard-normal draws from one 64-bit word.
    #[inline(always)]
    #[must_use]
    pub fn draw3(&self, word: u64) -> [f64; 3] {
        [self.draw(word), self.draw(word >> 21), self.draw(word >> 42)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn quantile_matches_known_values() {
        assert!(normal_quantile(0.5).abs() < 1e-12);
        assert!((normal_quantile(0.975) - 1.959_963_984_540_054).abs() < 1e-8);
        assert!((normal_quantile(0.001) + 3.090_232_306_167_813_5).abs() < 1e-8);
    }

    #[test]
    fn table_draws_have_unit_variance() {
        let table = NormalTable::new();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (mut sum, mut sum_squares, mut n) = (0.0, 0.0, 0.0);
        for _ in 0..200_000 {
            for value in table.draw3(rng.next_u64()) {
                sum += value;
                sum_squares += value * value;
                n += 1.0;
            }
        }
        let mean = sum / n;
        let variance = sum_squares / n - mean * mean;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((variance - 1.0).abs() < 0.01, "{variance}");
    }
}
