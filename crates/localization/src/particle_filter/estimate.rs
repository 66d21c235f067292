//! The step's estimates: the weighted mean (circular mean for the heading), its covariance and
//! the highest-weight particle.

use super::ParticleFilter;
use common::geometry::Pose2;
use std::f64::consts::PI;

impl ParticleFilter {
    pub(super) fn compute_estimates(&mut self) {
        let n = self.particles.len();
        if n == 0 {
            return;
        }
        let p = &self.particles;
        let (mut sx, mut sy, mut sc, mut ss) = (0.0, 0.0, 0.0, 0.0);
        let mut best = (0, f64::NEG_INFINITY);
        for i in 0..n {
            let w = self.weights[i];
            sx += w * p.x[i];
            sy += w * p.y[i];
            sc += w * p.cos[i];
            ss += w * p.sin[i];
            if w > best.1 {
                best = (i, w);
            }
        }
        let heading = if sc == 0.0 && ss == 0.0 { p.heading[best.0] } else { ss.atan2(sc) };
        let mean = Pose2 { x_m: sx, y_m: sy, heading_rad: heading };
        let (mut cxx, mut cxy, mut cxh, mut cyy, mut cyh, mut chh) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let w = self.weights[i];
            let (dx, dy) = (p.x[i] - sx, p.y[i] - sy);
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
        let cov = [[cxx, cxy, cxh], [cxy, cyy, cyh], [cxh, cyh, chh]];
        self.best = p.pose(best.0);
        if mean.is_finite() && cov.iter().flatten().all(|v| v.is_finite()) {
            self.mean = mean;
            self.covariance = cov;
        } else {
            self.mean = self.best;
        }
    }
}
