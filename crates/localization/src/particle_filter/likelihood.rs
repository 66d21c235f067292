//! The measurement model: every observation is associated with its nearest landmark (through
//! [`crate::association::NearestLandmarkLookup`]) and contributes `-0.5 min(d^2, gate^2)` to a
//! particle's log-likelihood; the weights are multiplied by the likelihoods and normalised.

use super::ParticleFilter;
use super::math::exp_nonpositive;
use super::particles::{Particles, transform_observation};
use common::geometry::{Pose2, Vec2};

impl ParticleFilter {
    /// Fills `out` with the log-likelihood of every particle and returns the largest.
    pub(super) fn compute_log_likelihoods(&self, out: &mut Vec<f64>) -> f64 {
        self.log_likelihoods_of(&self.particles, out)
    }

    /// Fills `out` with the log-likelihood of every particle of `particles` and returns the largest.
    pub(super) fn log_likelihoods_of(&self, particles: &Particles, out: &mut Vec<f64>) -> f64 {
        let inv_sx2 = 1.0 / (self.config.observation_sigma_x_m * self.config.observation_sigma_x_m);
        let inv_sy2 = 1.0 / (self.config.observation_sigma_y_m * self.config.observation_sigma_y_m);
        let gate2 = self.config.gate_sigmas * self.config.gate_sigmas;
        let range2 = self.config.sensor_range_m * self.config.sensor_range_m;
        let positions = self.lookup.positions();
        let lookup = &self.lookup;
        // A landmark within the gate of an observation closer than `range - gate` is always in
        // range, so only the far observations need the range test.
        let (near, far) = (&self.near_observations[..], &self.far_observations[..]);
        out.clear();
        let mut best = f64::NEG_INFINITY;
        let gated = |px: f64, py: f64| -> (f64, Option<Vec2>) {
            match positions.get(lookup.nearest_index_within_margin(px, py) as usize) {
                Some(landmark) => {
                    let (dx, dy) = (px - landmark.x, py - landmark.y);
                    let d2 = dx * dx * inv_sx2 + dy * dy * inv_sy2;
                    (if d2 < gate2 { d2 } else { gate2 }, Some(*landmark))
                }
                None => (gate2, None),
            }
        };
        let n = particles.len();
        let (xs, ys, coss, sins) = (&particles.x[..n], &particles.y[..n], &particles.cos[..n], &particles.sin[..n]);
        // Observation by observation, each particle's sum in the same order (near ones, then far
        // ones) as a particle-by-particle loop would add it. When the whole cloud's transformed
        // points of an observation fall where one landmark is nearest everywhere (the common
        // case: the cloud is much smaller than the spacing of the landmarks), that landmark
        // serves all particles without a lookup each; the results are the same bits either way.
        out.resize(n, 0.0);
        for (k, o) in near.iter().chain(far).enumerate() {
            let in_range_test = k >= near.len();
            // Plain comparisons (a NaN point is skipped here and gated below, as a lookup would).
            let (mut lo_x, mut lo_y, mut hi_x, mut hi_y) =
                (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
            for i in 0..n {
                let point = transform_observation(xs[i], ys[i], coss[i], sins[i], *o);
                lo_x = if point.x < lo_x { point.x } else { lo_x };
                lo_y = if point.y < lo_y { point.y } else { lo_y };
                hi_x = if point.x > hi_x { point.x } else { hi_x };
                hi_y = if point.y > hi_y { point.y } else { hi_y };
            }
            let (lo, hi) = (Vec2::new(lo_x, lo_y), Vec2::new(hi_x, hi_y));
            let sums = &mut out[..n];
            match lookup.nearest_in_box(lo, hi).and_then(|index| positions.get(index as usize)) {
                Some(&landmark) => {
                    for i in 0..n {
                        let (x, y) = (xs[i], ys[i]);
                        let point = transform_observation(x, y, coss[i], sins[i], *o);
                        let (dx, dy) = (point.x - landmark.x, point.y - landmark.y);
                        let d2 = dx * dx * inv_sx2 + dy * dy * inv_sy2;
                        let mut term = if d2 < gate2 { d2 } else { gate2 };
                        if in_range_test {
                            let in_range =
                                (landmark.x - x) * (landmark.x - x) + (landmark.y - y) * (landmark.y - y) <= range2;
                            term = if in_range { term } else { gate2 };
                        }
                        sums[i] += term;
                    }
                }
                None => {
                    for i in 0..n {
                        let (x, y) = (xs[i], ys[i]);
                        let point = transform_observation(x, y, coss[i], sins[i], *o);
                        let (d2, landmark) = gated(point.x, point.y);
                        let term = if in_range_test {
                            let in_range =
                                landmark.is_some_and(|l| (l.x - x) * (l.x - x) + (l.y - y) * (l.y - y) <= range2);
                            if in_range { d2 } else { gate2 }
                        } else {
                            d2
                        };
                        sums[i] += term;
                    }
                }
            }
        }
        for value in out.iter_mut() {
            *value *= -0.5;
            best = best.max(*value);
        }
        best
    }

    /// Multiplies the weights by the likelihoods and normalises. Returns the log of the
    /// weighted mean likelihood, or `None` when the weights were degenerate (then uniform).
    pub(super) fn apply_log_likelihoods(&mut self) -> Option<f64> {
        let mut max = f64::NEG_INFINITY;
        for (lw, ll) in self.log_weights.iter_mut().zip(&self.log_likelihoods) {
            *lw += ll;
            if *lw > max {
                max = *lw;
            }
        }
        if !max.is_finite() {
            self.reset_weights();
            return None;
        }
        let mut sum = 0.0;
        for (w, lw) in self.weights.iter_mut().zip(&self.log_weights) {
            *w = exp_nonpositive(lw - max);
            sum += *w;
        }
        if !(sum.is_finite() && sum >= 1.0) {
            self.reset_weights();
            return None;
        }
        let inv_sum = 1.0 / sum;
        let log_norm = max + sum.ln();
        for (w, lw) in self.weights.iter_mut().zip(self.log_weights.iter_mut()) {
            *w *= inv_sum;
            *lw -= log_norm;
        }
        // The previous log-weights were normalised, so log_norm = ln(sum_i w_prev_i L_i).
        Some(log_norm)
    }

    /// Mean squared Mahalanobis residual per observation of `pose`, gated and range-checked
    /// exactly like the particle weights.
    pub(super) fn pose_fit(&self, pose: &Pose2) -> f64 {
        let (s, c) = pose.heading_rad.sin_cos();
        let gate2 = self.config.gate_sigmas * self.config.gate_sigmas;
        let range2 = self.config.sensor_range_m * self.config.sensor_range_m;
        let (sx, sy) = (self.config.observation_sigma_x_m, self.config.observation_sigma_y_m);
        let mut sum = 0.0;
        for o in &self.observations {
            let point = transform_observation(pose.x_m, pose.y_m, c, s, *o);
            let landmark =
                self.lookup.positions().get(self.lookup.nearest_index_within_margin(point.x, point.y) as usize);
            sum += match landmark {
                Some(l) if l.distance_squared(pose.position()) <= range2 => {
                    let d = point - *l;
                    let d2 = (d.x / sx).powi(2) + (d.y / sy).powi(2);
                    if d2 < gate2 { d2 } else { gate2 }
                }
                _ => gate2,
            };
        }
        sum / self.observations.len().max(1) as f64
    }
}
