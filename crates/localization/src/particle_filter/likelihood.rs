//! The measurement model: every observation is associated with its nearest landmark (through
//! [`crate::association::NearestLandmarkLookup`]) and contributes `-0.5 min(d^2, gate^2)` to a
//! particle's log-likelihood; the weights are multiplied by the likelihoods and normalised.

use super::ParticleFilter;
use super::math::exp_nonpositive;
use super::particles::{Particles, transform_observation};
use super::simd::{Kernel, vectorised};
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

    /// Adds the gated residuals of the `K` observations `obs` against their `landmarks` to
    /// every particle's sum, in order (with the range test when `RANGE_TEST`: out of range
    /// counts as the gate). One pass over the particles for all `K`, with the sum in a
    /// register; the additions per particle are the same, in the same order, as `K` passes.
    #[inline(always)]
    fn add_fixed<const K: usize, const RANGE_TEST: bool>(
        &self,
        sums: &mut [f64],
        particles: &Particles,
        obs: &[Vec2; K],
        landmarks: &[Vec2; K],
    ) {
        let n = sums.len();
        let (xs, ys, coss, sins) = (&particles.x[..n], &particles.y[..n], &particles.cos[..n], &particles.sin[..n]);
        for i in 0..n {
            let (x, y, cos, sin) = (xs[i], ys[i], coss[i], sins[i]);
            let mut sum = sums[i];
            for k in 0..K {
                let point = transform_observation(x, y, cos, sin, obs[k]);
                let term = self.gated(point, landmarks[k]);
                sum += if RANGE_TEST && !self.in_range(x, y, landmarks[k]) { self.gate2 } else { term };
            }
            sums[i] = sum;
        }
    }

    /// Adds `group` (if any) and empties it.
    #[inline(always)]
    fn flush(&self, group: &mut Group, sums: &mut [f64], particles: &Particles) {
        if group.len > 0 {
            if group.range_test {
                self.add_group::<true>(sums, particles, group);
            } else {
                self.add_group::<false>(sums, particles, group);
            }
        }
        *group = Group::new(group.range_test);
    }

    /// [`add_fixed`](Self::add_fixed) for up to [`GROUP`] observations.
    #[inline(always)]
    fn add_group<const RANGE_TEST: bool>(&self, sums: &mut [f64], particles: &Particles, group: &Group) {
        let (o, l) = (&group.obs, &group.landmarks);
        match group.len {
            1 => self.add_fixed::<1, RANGE_TEST>(sums, particles, &[o[0]], &[l[0]]),
            2 => self.add_fixed::<2, RANGE_TEST>(sums, particles, &[o[0], o[1]], &[l[0], l[1]]),
            3 => self.add_fixed::<3, RANGE_TEST>(sums, particles, &[o[0], o[1], o[2]], &[l[0], l[1], l[2]]),
            _ => self.add_fixed::<GROUP, RANGE_TEST>(sums, particles, o, l),
        }
    }
}

/// [`ParticleFilter::log_likelihoods_kernel`] as a [`Kernel`].
struct LogLikelihoods<'a> {
    filter: &'a ParticleFilter,
    particles: &'a Particles,
    sums: &'a mut [f64],
}

impl Kernel for LogLikelihoods<'_> {
    type Output = f64;

    #[inline(always)]
    fn run(self) -> f64 {
        self.filter.log_likelihoods_kernel(self.particles, self.sums)
    }
}

/// [`ParticleFilter::apply_log_likelihoods`]'s loops, as a [`Kernel`].
struct ApplyLikelihoods<'a> {
    log_weights: &'a mut [f64],
    weights: &'a mut [f64],
    log_likelihoods: &'a [f64],
}

impl Kernel for ApplyLikelihoods<'_> {
    type Output = Option<f64>;

    #[inline(always)]
    fn run(self) -> Option<f64> {
        apply_likelihoods(self.log_weights, self.weights, self.log_likelihoods)
    }
}

/// `ln w_i += ln L_i`, the weights `exp` of that, normalised; returns the log of the
/// normaliser, `None` when it is not finite or the weights are degenerate (then the weights
/// are left to be reset). The slices are of the same length.
///
/// The maximum is taken in four lanes: the same value as a scan in particle order (NaN
/// skipped), except that a scan keeps the first of 0.0 and -0.0, which the lanes would not
/// know; that case is resolved by a scan. The sum of the weights is in particle order.
#[inline(always)]
fn apply_likelihoods(log_weights: &mut [f64], weights: &mut [f64], log_likelihoods: &[f64]) -> Option<f64> {
    let n = log_weights.len();
    let (log_likelihoods, weights) = (&log_likelihoods[..n], &mut weights[..n]);
    let mut lanes = [f64::NEG_INFINITY; 4];
    // Whole arrays per chunk (a loop over the lanes stayed scalar): lane `i % 4` as before.
    let chunks = log_weights.chunks_exact_mut(4).zip(log_likelihoods.chunks_exact(4));
    for (lw, ll) in chunks.map(|(lw, ll)| (lw.as_mut_array::<4>().expect("4"), ll.as_array::<4>().expect("4"))) {
        *lw = std::array::from_fn(|lane| lw[lane] + ll[lane]);
        lanes = std::array::from_fn(|lane| if lw[lane] > lanes[lane] { lw[lane] } else { lanes[lane] });
    }
    for i in n / 4 * 4..n {
        let lw = log_weights[i] + log_likelihoods[i];
        log_weights[i] = lw;
        lanes[0] = if lw > lanes[0] { lw } else { lanes[0] };
    }
    let mut max = f64::NEG_INFINITY;
    for lane in lanes {
        max = if lane > max { lane } else { max };
    }
    if max == 0.0 {
        max = log_weights.iter().copied().find(|&lw| lw == 0.0).unwrap_or(max);
    }
    if !max.is_finite() {
        return None;
    }
    // The exponentials four at a time (vectorised), each chunk's added to the sum in particle
    // order while the next ones are computed.
    let mut sum = 0.0;
    let chunks = weights.chunks_exact_mut(4).zip(log_weights.chunks_exact(4));
    for (w, lw) in chunks.map(|(w, lw)| (w.as_mut_array::<4>().expect("4"), lw.as_array::<4>().expect("4"))) {
        *w = std::array::from_fn(|lane| exp_nonpositive(lw[lane] - max));
        for &value in w.iter() {
            sum += value;
        }
    }
    for i in n / 4 * 4..n {
        weights[i] = exp_nonpositive(log_weights[i] - max);
        sum += weights[i];
    }
    if !(sum.is_finite() && sum >= 1.0) {
        return None;
    }
    let inv_sum = 1.0 / sum;
    let log_norm = max + sum.ln();
    for i in 0..n {
        weights[i] *= inv_sum;
        log_weights[i] -= log_norm;
    }
    // The previous log-weights were normalised, so log_norm = ln(sum_i w_prev_i L_i).
    Some(log_norm)
}

/// Most observations one pass over the particles adds.
const GROUP: usize = 4;

/// Consecutive observations whose landmark is the same for the whole cloud, all with or all
/// without the range test, added in one pass.
#[derive(Debug, Clone, Copy)]
struct Group {
    len: usize,
    range_test: bool,
    obs: [Vec2; GROUP],
    landmarks: [Vec2; GROUP],
}

impl Group {
    fn new(range_test: bool) -> Self {
        Self { len: 0, range_test, obs: [Vec2::new(0.0, 0.0); GROUP], landmarks: [Vec2::new(0.0, 0.0); GROUP] }
    }

    fn push(&mut self, o: Vec2, landmark: Vec2) {
        self.obs[self.len] = o;
        self.landmarks[self.len] = landmark;
        self.len += 1;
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

/// The smallest and largest finite-or-infinite (not NaN) value of `values`, see
/// [`CloudBounds::of`].
#[inline(always)]
fn value_range(values: &[f64]) -> (f64, f64) {
    const LANES: usize = 16;
    let (mut lo, mut hi) = ([f64::INFINITY; LANES], [f64::NEG_INFINITY; LANES]);
    let chunks = values.chunks_exact(LANES);
    let tail = chunks.remainder();
    // Whole arrays per chunk (not a loop over the lanes, which the loop vectoriser turned into
    // interleaved shuffles across chunks): one vector minimum and maximum per four values.
    for chunk in chunks.map(|chunk| chunk.as_array::<LANES>().expect("chunks of LANES")) {
        lo = std::array::from_fn(|lane| if chunk[lane] < lo[lane] { chunk[lane] } else { lo[lane] });
        hi = std::array::from_fn(|lane| if chunk[lane] > hi[lane] { chunk[lane] } else { hi[lane] });
    }
    for (lane, &v) in tail.iter().enumerate() {
        lo[lane] = if v < lo[lane] { v } else { lo[lane] };
        hi[lane] = if v > hi[lane] { v } else { hi[lane] };
    }
    let (mut low, mut high) = (f64::INFINITY, f64::NEG_INFINITY);
    for lane in 0..LANES {
        low = low.min(lo[lane]);
        high = high.max(hi[lane]);
    }
    (low, high)
}

impl CloudBounds {
    /// Sixteen lanes of minima and maxima (four vectors, so the comparisons of one chunk do
    /// not wait for the previous chunk's), combined at the end: the bounds do not depend on
    /// the order (non-finite values are skipped; a tie of 0.0 and -0.0 picks either, and both
    /// give the same lookup).
    #[inline(always)]
    fn of(particles: &Particles) -> Self {
        Self {
            x: value_range(&particles.x),
            y: value_range(&particles.y),
            cos: value_range(&particles.cos),
            sin: value_range(&particles.sin),
        }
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
    /// the gate, from every landmark is gated against any of them). The box of those points is
    /// bounded from the cloud's bounds (see [`CloudBounds`]), so finding the landmark costs no
    /// pass over the particles.
    pub(super) fn log_likelihoods_of(&self, particles: &Particles, out: &mut Vec<f64>) -> f64 {
        let n = particles.len();
        out.clear();
        out.resize(n, 0.0);
        vectorised(LogLikelihoods { filter: self, particles, sums: &mut out[..n] })
    }

    /// [`log_likelihoods_of`](Self::log_likelihoods_of) into `sums` (zeros, one per particle),
    /// inlined into the vectorised dispatch. Observations served by one landmark are added in
    /// groups of up to [`GROUP`] per pass; an observation that needs a lookup per particle
    /// ends the group before it, so every particle's sum is added in observation order.
    #[inline(always)]
    fn log_likelihoods_kernel(&self, particles: &Particles, sums: &mut [f64]) -> f64 {
        let model = GatedResidual::of(self);
        let positions = self.lookup.positions();
        // A landmark within the gate of an observation closer than `range - gate` is always in
        // range, so only the far observations need the range test.
        let (near, far) = (&self.near_observations[..], &self.far_observations[..]);
        let cloud = CloudBounds::of(particles);
        let mut group = Group::new(false);
        for (k, o) in near.iter().chain(far).enumerate() {
            let in_range_test = k >= near.len();
            if in_range_test != group.range_test {
                model.flush(&mut group, sums, particles);
                group.range_test = in_range_test;
            }
            let (lo, hi) = cloud.observation_box(*o);
            match self.lookup.nearest_in_box_within_margin(lo, hi).and_then(|index| positions.get(index as usize)) {
                Some(&landmark) => {
                    group.push(*o, landmark);
                    if group.len == GROUP {
                        model.flush(&mut group, sums, particles);
                    }
                }
                None => {
                    model.flush(&mut group, sums, particles);
                    self.add_looked_up(&model, sums, particles, *o, in_range_test);
                }
            }
        }
        model.flush(&mut group, sums, particles);
        let mut best = [f64::NEG_INFINITY; 4];
        let mut chunks = sums.chunks_exact_mut(4);
        // Whole arrays per chunk, which vectorise (a loop over the lanes may not).
        for chunk in chunks.by_ref().map(|chunk| chunk.as_mut_array::<4>().expect("chunks of 4")) {
            *chunk = std::array::from_fn(|lane| chunk[lane] * -0.5);
            best = std::array::from_fn(|lane| best[lane].max(chunk[lane]));
        }
        for value in chunks.into_remainder() {
            *value *= -0.5;
            best[0] = best[0].max(*value);
        }
        best[0].max(best[1]).max(best[2].max(best[3]))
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
        debug_assert_eq!(self.log_weights.len(), self.log_likelihoods.len());
        debug_assert_eq!(self.log_weights.len(), self.weights.len());
        let n = self.log_weights.len().min(self.log_likelihoods.len()).min(self.weights.len());
        let kernel = ApplyLikelihoods {
            log_weights: &mut self.log_weights[..n],
            weights: &mut self.weights[..n],
            log_likelihoods: &self.log_likelihoods[..n],
        };
        let log_norm = vectorised(kernel);
        if log_norm.is_none() {
            self.reset_weights();
        }
        log_norm
    }

    /// Mean squared Mahalanobis residual per observation of `pose`, gated and range-checked
    /// exactly like the particle weights.
    pub(super) fn pose_fit(&self, pose: &Pose2) -> f64 {
        let (s, c) = pose.heading_rad.sin_cos();
        let fit = FitTerm::of(self);
        let mut sum = 0.0;
        for o in &self.observations {
            let point = transform_observation(pose.x_m, pose.y_m, c, s, *o);
            let landmark =
                self.lookup.positions().get(self.lookup.nearest_index_within_margin(point.x, point.y) as usize);
            sum += fit.term(point, landmark, pose.position());
        }
        sum / self.observations.len().max(1) as f64
    }

    /// Sets `log_likelihoods[i]` to `-0.5 * pose_fit(pose_i) * n_obs` for every particle `i`
    /// of `indices` (a few: the restored outliers of a step), the same bits as one
    /// [`pose_fit`](Self::pose_fit) per particle, but observation by observation with one box
    /// lookup for all of them (see [`CloudBounds`]) where one landmark serves the whole box:
    /// for a point within the margin of some landmark that is the landmark its own lookup
    /// finds, and a point farther than the margin (which covers the gate) from every landmark
    /// is gated against any landmark, in range or not, as it is without one. Each sum is added
    /// in observation order, as `pose_fit` adds it.
    pub(super) fn refit_particles(
        &self,
        indices: impl Iterator<Item = usize>,
        scratch: &mut FitScratch,
        log_likelihoods: &mut [f64],
    ) {
        let FitScratch { poses, indices: chosen, sums } = scratch;
        poses.clear();
        chosen.clear();
        for index in indices {
            let pose = self.particles.pose(index);
            let (sin, cos) = pose.heading_rad.sin_cos();
            poses.x.push(pose.x_m);
            poses.y.push(pose.y_m);
            poses.heading.push(pose.heading_rad);
            poses.cos.push(cos);
            poses.sin.push(sin);
            chosen.push(index);
        }
        let m = chosen.len();
        sums.clear();
        sums.resize(m, 0.0);
        vectorised(Refit { filter: self, poses, sums: &mut sums[..m] });
        let n_obs = self.observations.len() as f64;
        for (&index, &sum) in chosen.iter().zip(sums.iter()) {
            let pose_fit = sum / self.observations.len().max(1) as f64;
            log_likelihoods[index] = -0.5 * pose_fit * n_obs;
        }
    }

    /// [`refit_particles`](Self::refit_particles)' sums of `poses` (their cos and sin as
    /// `pose_fit` computes them), inlined into the vectorised dispatch: where one landmark
    /// serves the whole box, the loop over the poses has no branch.
    #[inline(always)]
    fn refit_kernel(&self, poses: &Particles, sums: &mut [f64]) {
        let m = sums.len();
        let fit = FitTerm::of(self);
        let positions = self.lookup.positions();
        let cloud = CloudBounds::of(poses);
        let (xs, ys, coss, sins) = (&poses.x[..m], &poses.y[..m], &poses.cos[..m], &poses.sin[..m]);
        for o in &self.observations {
            let (lo, hi) = cloud.observation_box(*o);
            match self.lookup.nearest_in_box_within_margin(lo, hi).and_then(|index| positions.get(index as usize)) {
                Some(&landmark) => {
                    for j in 0..m {
                        let point = transform_observation(xs[j], ys[j], coss[j], sins[j], *o);
                        sums[j] += fit.term_of(point, landmark, Vec2::new(xs[j], ys[j]));
                    }
                }
                None => {
                    for j in 0..m {
                        let point = transform_observation(xs[j], ys[j], coss[j], sins[j], *o);
                        let index = self.lookup.nearest_index_within_margin(point.x, point.y);
                        sums[j] += fit.term(point, positions.get(index as usize), Vec2::new(xs[j], ys[j]));
                    }
                }
            }
        }
    }
}

/// [`ParticleFilter::refit_kernel`] as a [`Kernel`].
struct Refit<'a> {
    filter: &'a ParticleFilter,
    poses: &'a Particles,
    sums: &'a mut [f64],
}

impl Kernel for Refit<'_> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        self.filter.refit_kernel(self.poses, self.sums);
    }
}

/// The term of one observation in [`ParticleFilter::pose_fit`]: the gated squared Mahalanobis
/// residual of the map point against its landmark, the gate when the landmark is out of range
/// of the pose or there is none.
struct FitTerm {
    sx: f64,
    sy: f64,
    gate2: f64,
    range2: f64,
}

impl FitTerm {
    fn of(filter: &ParticleFilter) -> Self {
        let config = &filter.config;
        Self {
            sx: config.observation_sigma_x_m,
            sy: config.observation_sigma_y_m,
            gate2: config.gate_sigmas * config.gate_sigmas,
            range2: config.sensor_range_m * config.sensor_range_m,
        }
    }

    #[inline(always)]
    fn term(&self, point: Vec2, landmark: Option<&Vec2>, position: Vec2) -> f64 {
        match landmark {
            Some(l) => self.term_of(point, *l, position),
            None => self.gate2,
        }
    }

    /// [`term`](Self::term) with a landmark, without a branch (both cases computed, one kept).
    #[inline(always)]
    fn term_of(&self, point: Vec2, landmark: Vec2, position: Vec2) -> f64 {
        let in_range = landmark.distance_squared(position) <= self.range2;
        let d = point - landmark;
        let d2 = (d.x / self.sx).powi(2) + (d.y / self.sy).powi(2);
        let gated = if d2 < self.gate2 { d2 } else { self.gate2 };
        if in_range { gated } else { self.gate2 }
    }
}

/// Reused buffers of [`ParticleFilter::refit_particles`].
#[derive(Debug, Clone, Default)]
pub(super) struct FitScratch {
    poses: Particles,
    indices: Vec<usize>,
    sums: Vec<f64>,
}
