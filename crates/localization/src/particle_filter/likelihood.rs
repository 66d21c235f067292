//! The measurement model: every observation is associated with its nearest landmark (through
//! [`crate::association::NearestLandmarkLookup`]) and contributes `-0.5 min(d^2, gate^2)` to a
//! particle's log-likelihood; the weights are multiplied by the likelihoods and normalised.

use super::ParticleFilter;
use super::math::exp_nonpositive;
use super::particles::{Particles, transform_observation};
use common::geometry::{Pose2, Vec2};

/// The gated squared Mahalanobis residual of an observation: `min(d^2, gate^2)`, and the range
/// test of the associated landmark.
struct GatedResidual {
    inv_sx2: f64,
    inv_sy2: f64,
    gate2: f64,
    range2: f64,
}

impl GatedResidual {
    fn of(filter: &ParticleFilter) -> Self {
        let config = &filter.config;
        Self {
            inv_sx2: 1.0 / (config.observation_sigma_x_m * config.observation_sigma_x_m),
            inv_sy2: 1.0 / (config.observation_sigma_y_m * config.observation_sigma_y_m),
            gate2: config.gate_sigmas * config.gate_sigmas,
            range2: config.sensor_range_m * config.sensor_range_m,
        }
    }

    /// `min(d^2, gate^2)` of the map point `point` against `landmark`.
    #[inline(always)]
    fn gated(&self, point: Vec2, landmark: Vec2) -> f64 {
        let (dx, dy) = (point.x - landmark.x, point.y - landmark.y);
        let d2 = dx * dx * self.inv_sx2 + dy * dy * self.inv_sy2;
        if d2 < self.gate2 { d2 } else { self.gate2 }
    }

    /// Whether `landmark` is within the sensor range of the particle at (`x`, `y`).
    #[inline(always)]
    fn in_range(&self, x: f64, y: f64, landmark: Vec2) -> bool {
        (landmark.x - x) * (landmark.x - x) + (landmark.y - y) * (landmark.y - y) <= self.range2
    }

    /// Adds observation `o`'s gated residual against `landmark` to every particle's sum (an
    /// observation closer than the range minus the gate: no range test).
    fn add(&self, sums: &mut [f64], particles: &Particles, o: Vec2, landmark: Vec2) {
        let n = sums.len();
        let (xs, ys, coss, sins) = (&particles.x[..n], &particles.y[..n], &particles.cos[..n], &particles.sin[..n]);
        for i in 0..n {
            let point = transform_observation(xs[i], ys[i], coss[i], sins[i], o);
            sums[i] += self.gated(point, landmark);
        }
    }

    /// [`add`](Self::add) with the range test: out of range counts as the gate.
    fn add_in_range(&self, sums: &mut [f64], particles: &Particles, o: Vec2, landmark: Vec2) {
        let n = sums.len();
        let (xs, ys, coss, sins) = (&particles.x[..n], &particles.y[..n], &particles.cos[..n], &particles.sin[..n]);
        for i in 0..n {
            let (x, y) = (xs[i], ys[i]);
            let point = transform_observation(x, y, coss[i], sins[i], o);
            let term = self.gated(point, landmark);
            sums[i] += if self.in_range(x, y, landmark) { term } else { self.gate2 };
        }
    }
}

/// Bounds of a particle set's x, y and the cosine and sine of its headings, from which the box
/// of every particle's transformed observation follows without a pass over the particles.
///
/// The bound is exact for the computed points, not only for the true ones: a transformed point
/// is `(x + cos * o.x) - sin * o.y` and `(y + sin * o.x) + cos * o.y`, and IEEE rounding is
/// monotone, so each of those operations evaluated on the bounds of its operands bounds its
/// result. Non-finite values are skipped (plain comparisons); a NaN point is gated the same way
/// whether or not its landmark came from the box.
#[derive(Debug, Clone, Copy)]
struct CloudBounds {
    x: (f64, f64),
    y: (f64, f64),
    cos: (f64, f64),
    sin: (f64, f64),
}

impl CloudBounds {
    fn of(particles: &Particles) -> Self {
        let range = |values: &[f64]| {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for &v in values {
                lo = if v < lo { v } else { lo };
                hi = if v > hi { v } else { hi };
            }
            (lo, hi)
        };
        Self { x: range(&particles.x), y: range(&particles.y), cos: range(&particles.cos), sin: range(&particles.sin) }
    }

    /// The box `[lo, hi]` that holds every particle's transformed observation `o` (inverted or
    /// infinite when the set is empty or not finite, which no lookup answers).
    fn observation_box(&self, o: Vec2) -> (Vec2, Vec2) {
        let product = |(lo, hi): (f64, f64), factor: f64| {
            let (a, b) = (lo * factor, hi * factor);
            if a <= b { (a, b) } else { (b, a) }
        };
        let (cos_ox, sin_oy) = (product(self.cos, o.x), product(self.sin, o.y));
        let (sin_ox, cos_oy) = (product(self.sin, o.x), product(self.cos, o.y));
        let lo = Vec2::new(self.x.0 + cos_ox.0 - sin_oy.1, self.y.0 + sin_ox.0 + cos_oy.0);
        let hi = Vec2::new(self.x.1 + cos_ox.1 - sin_oy.0, self.y.1 + sin_ox.1 + cos_oy.1);
        (lo, hi)
    }
}

impl ParticleFilter {
    /// Fills `out` with the log-likelihood of every particle and returns the largest.
    pub(super) fn compute_log_likelihoods(&self, out: &mut Vec<f64>) -> f64 {
        self.log_likelihoods_of(&self.particles, out)
    }

    /// Fills `out` with the log-likelihood of every particle of `particles` and returns the largest.
    ///
    /// Observation by observation, each particle's sum in the same order (near ones, then far
    /// ones) as a particle-by-particle loop would add it. When the whole cloud's transformed
    /// points of an observation fall where one landmark is nearest everywhere within the margin
    /// (the common case: the cloud is much smaller than the spacing of the landmarks), that
    /// landmark serves all particles without a lookup each, in a loop the compiler vectorises;
    /// the results are the same bits either way (a point farther than the margin, which covers
    /// the gate, from every landmark is gated against any of them). The box of those points is bounded from the cloud's bounds (see
    /// [`CloudBounds`]), so finding the landmark costs no pass over the particles.
    pub(super) fn log_likelihoods_of(&self, particles: &Particles, out: &mut Vec<f64>) -> f64 {
        let model = GatedResidual::of(self);
        let positions = self.lookup.positions();
        // A landmark within the gate of an observation closer than `range - gate` is always in
        // range, so only the far observations need the range test.
        let (near, far) = (&self.near_observations[..], &self.far_observations[..]);
        let n = particles.len();
        out.clear();
        out.resize(n, 0.0);
        let cloud = CloudBounds::of(particles);
        for (k, o) in near.iter().chain(far).enumerate() {
            let in_range_test = k >= near.len();
            let (lo, hi) = cloud.observation_box(*o);
            let sums = &mut out[..n];
            match self.lookup.nearest_in_box_within_margin(lo, hi).and_then(|index| positions.get(index as usize)) {
                Some(&landmark) if in_range_test => model.add_in_range(sums, particles, *o, landmark),
                Some(&landmark) => model.add(sums, particles, *o, landmark),
                None => self.add_looked_up(&model, sums, particles, *o, in_range_test),
            }
        }
        let mut best = f64::NEG_INFINITY;
        for value in out.iter_mut() {
            *value *= -0.5;
            best = best.max(*value);
        }
        best
    }

    /// Adds observation `o`'s gated residual to every particle's sum, each with its own
    /// nearest landmark (range-tested when `in_range_test`).
    fn add_looked_up(
        &self,
        model: &GatedResidual,
        sums: &mut [f64],
        particles: &Particles,
        o: Vec2,
        in_range_test: bool,
    ) {
        let positions = self.lookup.positions();
        let n = sums.len();
        let (xs, ys, coss, sins) = (&particles.x[..n], &particles.y[..n], &particles.cos[..n], &particles.sin[..n]);
        for i in 0..n {
            let (x, y) = (xs[i], ys[i]);
            let point = transform_observation(x, y, coss[i], sins[i], o);
            let landmark = positions.get(self.lookup.nearest_index_within_margin(point.x, point.y) as usize);
            let term = match landmark {
                Some(l) => {
                    let d2 = model.gated(point, *l);
                    let in_range = !in_range_test || model.in_range(x, y, *l);
                    if in_range { d2 } else { model.gate2 }
                }
                None => model.gate2,
            };
            sums[i] += term;
        }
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
        for (w, lw) in self.weights.iter_mut().zip(&self.log_weights) {
            *w = exp_nonpositive(lw - max);
        }
        // Summed in particle order, apart from the (vectorised) exponentials.
        let mut sum = 0.0;
        for w in &self.weights {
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
