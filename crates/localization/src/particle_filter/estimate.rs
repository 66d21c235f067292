//! The step's estimate: the weighted mean (circular mean for the heading) and covariance of the
//! dominant cluster of particles (see `cluster`), which is the whole set while it is compact
//! (position standard deviation at most `cluster_cell_m`), and the highest-weight particle.
//! A multimodal set (after an injection, a kidnapping, a global start) is never averaged across
//! its modes.

use super::ParticleFilter;
use super::particles::Particles;
use common::geometry::Pose2;
use std::f64::consts::PI;

/// The weighted mean, covariance and total weight of the particles `member` selects (all when
/// `None`); weights are renormalised over the selection. `None` when the selection has no
/// weight or the result is not finite.
fn weighted_statistics(p: &Particles, weights: &[f64], member: Option<&[bool]>) -> Option<(Pose2, [[f64; 3]; 3])> {
    let n = p.len();
    let selected = |i: usize| member.is_none_or(|m| m[i]);
    let (mut sw, mut sx, mut sy, mut sc, mut ss) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, &weight) in weights.iter().enumerate().take(n) {
        let w = if selected(i) { weight } else { 0.0 };
        sw += w;
        sx += w * p.x[i];
        sy += w * p.y[i];
        sc += w * p.cos[i];
        ss += w * p.sin[i];
    }
    if !(sw > 0.0 && sw.is_finite()) || sc == 0.0 && ss == 0.0 {
        return None;
    }
    let inv = 1.0 / sw;
    let (mx, my, heading) = (sx * inv, sy * inv, ss.atan2(sc));
    let (mut cxx, mut cxy, mut cxh, mut cyy, mut cyh, mut chh) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, &weight) in weights.iter().enumerate().take(n) {
        let w = if selected(i) { weight * inv } else { 0.0 };
        let (dx, dy) = (p.x[i] - mx, p.y[i] - my);
        let mut dh = p.heading[i] - heading;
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
    let mean = Pose2 { x_m: mx, y_m: my, heading_rad: heading };
    let cov = [[cxx, cxy, cxh], [cxy, cyy, cyh], [cxh, cyh, chh]];
    (mean.is_finite() && cov.iter().flatten().all(|v| v.is_finite())).then_some((mean, cov))
}

impl ParticleFilter {
    pub(super) fn compute_estimates(&mut self) {
        let n = self.particles.len();
        if n == 0 {
            return;
        }
        let mut best = (0, f64::NEG_INFINITY);
        for (i, &w) in self.weights.iter().enumerate() {
            if w > best.1 {
                best = (i, w);
            }
        }
        self.best = self.particles.pose(best.0);
        self.diagnostics.clusters = 1;
        self.diagnostics.cluster_weight = 1.0;
        let Some((mean, cov)) = weighted_statistics(&self.particles, &self.weights, None) else {
            // Degraded: no finite weighted mean; the best particle, covariance kept.
            self.mean = self.best;
            return;
        };
        let cell_m = self.config.cluster_cell_m;
        if cov[0][0] + cov[1][1] <= cell_m * cell_m {
            self.mean = mean;
            self.covariance = cov;
            return;
        }
        let (clusters, weight) = self.clusters.dominant_cluster(&self.particles, &self.weights, cell_m);
        self.diagnostics.clusters = clusters;
        self.diagnostics.cluster_weight = weight;
        match weighted_statistics(&self.particles, &self.weights, Some(&self.clusters.member)) {
            Some((mean, cov)) => {
                self.mean = mean;
                self.covariance = cov;
            }
            None => {
                self.mean = mean;
                self.covariance = cov;
            }
        }
    }
}
