//! The step's estimate: the weighted mean (circular mean for the heading) and covariance of the
//! dominant cluster of particles (see `cluster`), which is the whole set while it is compact
//! (position standard deviation at most `cluster_cell_m`), and the highest-weight particle.
//! A multimodal set (after an injection, a kidnapping, a global start) is never averaged across
//! its modes.

use super::ParticleFilter;
use super::particles::Particles;
use super::simd::{Kernel, vectorised_v3};
use crate::resample::{effective_sample_size, effective_sample_size_of_sums};
use common::geometry::Pose2;
use std::f64::consts::PI;

/// The weighted mean and covariance of the particles, as [`Statistics`] computes them.
type MeanAndCovariance = Option<(Pose2, [[f64; 3]; 3])>;

/// What the loop over the whole set finds besides the mean: the effective sample size of the
/// weights ([`effective_sample_size`](crate::resample::effective_sample_size), its sums added
/// in the same loop) and the first particle of the highest weight (0 when none is above
/// -inf). Both 0 with a selection.
#[derive(Debug, Clone, Copy, PartialEq)]
struct WholeSet {
    effective_sample_size: f64,
    best: usize,
}

/// The weighted mean and covariance of the particles `member` selects (all when `None`);
/// weights are renormalised over the selection. `None` when the selection has no weight or the
/// result is not finite. Without a selection, also what [`WholeSet`] says.
fn weighted_statistics(p: &Particles, weights: &[f64], member: Option<&[bool]>) -> (MeanAndCovariance, WholeSet) {
    let n = p.len().min(weights.len());
    let (x, y, heading, cos, sin) = (&p.x[..n], &p.y[..n], &p.heading[..n], &p.cos[..n], &p.sin[..n]);
    let weights = &weights[..n];
    match member {
        None => vectorised_v3(Statistics { x, y, heading, cos, sin, weights, member: None }),
        Some(member) => {
            let member = &member[..n];
            vectorised_v3(Statistics { x, y, heading, cos, sin, weights, member: Some(member) })
        }
    }
}

/// [`weighted_statistics`] as a [`Kernel`], on slices of one length.
struct Statistics<'a> {
    x: &'a [f64],
    y: &'a [f64],
    heading: &'a [f64],
    cos: &'a [f64],
    sin: &'a [f64],
    weights: &'a [f64],
    member: Option<&'a [bool]>,
}

impl Kernel for Statistics<'_> {
    type Output = (MeanAndCovariance, WholeSet);

    #[inline(always)]
    fn run(self) -> Self::Output {
        let Self { x, y, heading, cos, sin, weights, member } = self;
        match member {
            None => statistics::<false>(x, y, heading, cos, sin, weights, &[]),
            Some(member) => statistics::<true>(x, y, heading, cos, sin, weights, member),
        }
    }
}

/// The loops of [`weighted_statistics`]; `SELECT`: only the particles `member` marks. The sums
/// are in particle order.
#[inline(always)]
fn statistics<const SELECT: bool>(
    x: &[f64],
    y: &[f64],
    heading: &[f64],
    cos: &[f64],
    sin: &[f64],
    weights: &[f64],
    member: &[bool],
) -> (MeanAndCovariance, WholeSet) {
    let n = weights.len();
    let (x, y, heading, cos, sin) = (&x[..n], &y[..n], &heading[..n], &cos[..n], &sin[..n]);
    let member = if SELECT { &member[..n] } else { member };
    let (mut sw, mut sx, mut sy, mut sc, mut ss) = (0.0, 0.0, 0.0, 0.0, 0.0);
    // The effective sample size's sums: a skipped weight adds +0.0, which leaves a sum that
    // starts at +0.0 and only grows unchanged, so they are the bits of its own loop.
    let (mut ess_sum, mut ess_sum_squares) = (0.0, 0.0);
    let mut best = (0, f64::NEG_INFINITY);
    for i in 0..n {
        let w = if !SELECT || member[i] { weights[i] } else { 0.0 };
        sw += w;
        sx += w * x[i];
        sy += w * y[i];
        sc += w * cos[i];
        ss += w * sin[i];
        if !SELECT {
            let counted = if w > 0.0 && w < f64::INFINITY { w } else { 0.0 };
            ess_sum += counted;
            ess_sum_squares += counted * counted;
            if w > best.1 {
                best = (i, w);
            }
        }
    }
    let whole =
        WholeSet { effective_sample_size: effective_sample_size_of_sums(ess_sum, ess_sum_squares), best: best.0 };
    if !(sw > 0.0 && sw.is_finite()) || sc == 0.0 && ss == 0.0 {
        return (None, whole);
    }
    let inv = 1.0 / sw;
    let (mx, my, mean_heading) = (sx * inv, sy * inv, ss.atan2(sc));
    let (mut cxx, mut cxy, mut cxh, mut cyy, mut cyh, mut chh) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        let w = if !SELECT || member[i] { weights[i] * inv } else { 0.0 };
        let (dx, dy) = (x[i] - mx, y[i] - my);
        let mut dh = heading[i] - mean_heading;
        if dh > PI {
            dh -= 2.0 * PI;
        } else if dh < -PI {
            dh += 2.0 * PI;
        }
        let (wx, wy) = (w * dx, w * dy);
        cxx += wx * dx;
        cxy += wx * dy;
        cxh += wx * dh;
        cyy += wy * dy;
        cyh += wy * dh;
        chh += w * dh * dh;
    }
    let mean = Pose2 { x_m: mx, y_m: my, heading_rad: mean_heading };
    let cov = [[cxx, cxy, cxh], [cxy, cyy, cyh], [cxh, cyh, chh]];
    ((mean.is_finite() && cov.iter().flatten().all(|v| v.is_finite())).then_some((mean, cov)), whole)
}

impl ParticleFilter {
    /// The estimate (see the module docs) and the best particle; returns the effective sample
    /// size of the weights.
    pub(super) fn compute_estimates(&mut self) -> f64 {
        let n = self.particles.len();
        if n == 0 {
            return effective_sample_size(&self.weights);
        }
        let (statistics, whole) = weighted_statistics(&self.particles, &self.weights, None);
        let (ess, best) = if self.weights.len() == n {
            (whole.effective_sample_size, whole.best)
        } else {
            // Not reached (one weight per particle); the loops of their own.
            let mut best = (0, f64::NEG_INFINITY);
            for (i, &w) in self.weights.iter().enumerate() {
                if w > best.1 {
                    best = (i, w);
                }
            }
            (effective_sample_size(&self.weights), best.0)
        };
        self.best = self.particles.pose(best);
        self.diagnostics.clusters = 1;
        self.diagnostics.cluster_weight = 1.0;
        let Some((mean, cov)) = statistics else {
            // Degraded: no finite weighted mean; the best particle, covariance kept.
            self.mean = self.best;
            return ess;
        };
        let cell_m = self.config.cluster_cell_m;
        if cov[0][0] + cov[1][1] <= cell_m * cell_m {
            self.mean = mean;
            self.covariance = cov;
            return ess;
        }
        let (clusters, weight) = self.clusters.dominant_cluster(&self.particles, &self.weights, cell_m);
        self.diagnostics.clusters = clusters;
        self.diagnostics.cluster_weight = weight;
        match weighted_statistics(&self.particles, &self.weights, Some(&self.clusters.member)).0 {
            Some((mean, cov)) => {
                self.mean = mean;
                self.covariance = cov;
            }
            None => {
                self.mean = mean;
                self.covariance = cov;
            }
        }
        ess
    }
}
