//! The motion model: CTRV of the reference point plus Gaussian noise, and the robust mixture's
//! outlier components ([`MotionComponent::Hold`], [`MotionComponent::Spread`]) that test the
//! control against the observations (see the parent module's docs).

use super::ParticleFilter;
use super::config::PoseSigma;
use super::input::Control;
use super::particles::Particles;
use super::simd::{Kernel, vectorised};
use crate::noise::NormalTable;
use common::geometry::Pose2;
use common::motion::CTRV_MIN_YAW_RATE_RADPS;
use common::units::wrap_angle;
use rand::{Rng, RngExt};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The parts of the robust motion model (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum MotionComponent {
    /// The control was right: CTRV plus Gaussian noise.
    #[default]
    Nominal,
    /// The translation did not happen (a dropped wheel-odometry update, wheels spinning on the
    /// spot): the position holds, the heading still turns by the yaw rate.
    Hold,
    /// The translation was anything between none and twice the commanded one.
    Spread,
}

/// How a prediction uses the motion components.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum OutlierPlan {
    /// This fraction of the particles, evenly spread over the set, alternate between `Hold`
    /// and `Spread`; the rest are `Nominal`.
    Mixture(f64),
    /// Every particle takes this component.
    All(MotionComponent),
}

/// The motion of one step as the prediction uses it: the control (calibrated: its speed
/// extrapolated and scaled, its yaw rate biased), the step length, the motion noise (warm-up and
/// adaptation included) and the heading lead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct StepMotion {
    pub(super) control: Control,
    pub(super) dt_s: f64,
    pub(super) noise: PoseSigma,
    /// The (calibrated) heading lead, seconds.
    pub(super) heading_lead_s: f64,
}

/// The CTRV step shared by all particles: the heading change, the chord geometry and the slip
/// of the direction of motion against the heading.
#[derive(Debug, Clone, Copy)]
pub(super) struct CtrvStep {
    dtheta: f64,
    distance: f64,
    sin_d: f64,
    cos_d: f64,
    straight: bool,
    radius: f64,
    sin_b: f64,
    cos_b: f64,
}

impl CtrvStep {
    pub(super) fn new(control: Control, dt_s: f64, reference_offset_m: f64, heading_lead_s: f64) -> Self {
        // The log's yaw rate jumps by 2 pi / dt when its heading wraps: unwrap the heading change.
        let dtheta = wrap_angle(control.yaw_rate_radps * dt_s);
        let distance = control.speed_mps * dt_s;
        let (sin_d, cos_d) = dtheta.sin_cos();
        let straight = dtheta.abs() < CTRV_MIN_YAW_RATE_RADPS * dt_s;
        let radius = if straight { 0.0 } else { distance / dtheta };
        // The reference point moves on the same circle as the rear axle, along heading + slip.
        let offset_slip = if control.speed_mps.abs() > 1e-3 {
            let tangent = reference_offset_m * dtheta / dt_s.max(1e-9) / control.speed_mps;
            // atan(+-0) is +-0 exactly: no libm call for the usual offset of 0.
            if tangent == 0.0 { tangent } else { tangent.atan() }
        } else {
            0.0
        };
        let slip = offset_slip + heading_lead_s * dtheta / dt_s.max(1e-9);
        let (sin_b, cos_b) = slip.sin_cos();
        Self { dtheta, distance, sin_d, cos_d, straight, radius, sin_b, cos_b }
    }

    /// One pose moved by this step without noise (`hold`: the heading turns, the position stays).
    pub(super) fn apply(&self, pose: Pose2, hold: bool) -> Pose2 {
        let (s0, c0) = pose.heading_rad.sin_cos();
        let (c, s) = self.direction(c0, s0);
        let (dx, dy) = if hold { (0.0, 0.0) } else { self.displacement(c, s) };
        Pose2 { x_m: pose.x_m + dx, y_m: pose.y_m + dy, heading_rad: pose.heading_rad + self.dtheta }
    }

    /// The direction of motion (cos, sin) of a particle whose heading has cosine `c0` and sine `s0`.
    #[inline(always)]
    fn direction(&self, c0: f64, s0: f64) -> (f64, f64) {
        (c0 * self.cos_b - s0 * self.sin_b, s0 * self.cos_b + c0 * self.sin_b)
    }

    /// The CTRV displacement (x, y) along the direction of motion (`c`, `s`).
    #[inline(always)]
    fn displacement(&self, c: f64, s: f64) -> (f64, f64) {
        if self.straight {
            (self.distance * c, self.distance * s)
        } else {
            let s2 = s * self.cos_d + c * self.sin_d;
            let c2 = c * self.cos_d - s * self.sin_d;
            (self.radius * (s2 - s), self.radius * (c - c2))
        }
    }
}

/// Which particles a prediction moves by an outlier component.
#[derive(Debug, Clone, Copy)]
struct OutlierLayout {
    plan: OutlierPlan,
    /// Number of outliers.
    count: usize,
    /// Number of `Spread` outliers, the strata of the along-track offset.
    spread_count: usize,
    /// Outlier k sits at index floor(start + k * stride).
    start: f64,
    stride: f64,
    /// Spread outlier j takes stratum (j + rotation) mod `spread_count`.
    rotation: usize,
}

impl OutlierLayout {
    /// The component of outlier `k` and its index among the outliers of that component. In a
    /// mixture the even ones hold and the odd ones spread.
    fn component_of(&self, k: usize) -> (MotionComponent, usize) {
        match self.plan {
            OutlierPlan::Mixture(_) if k.is_multiple_of(2) => (MotionComponent::Hold, 0),
            OutlierPlan::Mixture(_) => (MotionComponent::Spread, k / 2),
            OutlierPlan::All(component) => (component, k),
        }
    }
}

impl ParticleFilter {
    /// Moves every particle by the motion model into `spare`: CTRV plus Gaussian noise; the
    /// outliers of `plan` then either drop the translation (`Hold`) or add an along-track offset
    /// stratified over `[-distance, distance]` (`Spread`). Records each particle's component and
    /// each outlier's offset; returns the number of outliers.
    pub(super) fn predict(&mut self, motion: StepMotion, plan: OutlierPlan) -> usize {
        let source = std::mem::take(&mut self.particles);
        let mut target = std::mem::take(&mut self.spare);
        let outliers = self.predict_from(&source, &mut target, motion, plan);
        self.particles = source;
        self.spare = target;
        outliers
    }

    /// [`predict`](Self::predict) from `source` into `target`.
    pub(super) fn predict_from(
        &mut self,
        source: &Particles,
        target: &mut Particles,
        motion: StepMotion,
        plan: OutlierPlan,
    ) -> usize {
        let ctrv = CtrvStep::new(motion.control, motion.dt_s, self.config.reference_offset_m, motion.heading_lead_s);
        let n = source.len();
        let layout = self.outlier_layout(plan, ctrv.distance, n);
        self.outlier_flags.clear();
        self.outlier_flags.resize(n, MotionComponent::Nominal);
        self.outlier_offsets.clear();
        target.x.resize(n, 0.0);
        target.y.resize(n, 0.0);
        target.heading.resize(n, 0.0);
        target.cos.resize(n, 0.0);
        target.sin.resize(n, 0.0);
        self.move_nominal(source, target, &ctrv, motion.noise);
        self.offset_outliers(source, target, &ctrv, &layout);
        layout.count
    }

    /// Draws the outliers of `plan` among `n` particles (none without a translation, where the
    /// outlier components coincide with the nominal one).
    fn outlier_layout(&mut self, plan: OutlierPlan, distance: f64, n: usize) -> OutlierLayout {
        let count = match plan {
            _ if distance == 0.0 || n == 0 => 0,
            OutlierPlan::Mixture(fraction) => {
                ((fraction * n as f64 + self.rng.random::<f64>()).floor() as usize).min(n)
            }
            OutlierPlan::All(MotionComponent::Nominal) => 0,
            OutlierPlan::All(_) => n,
        };
        let spread_count = match plan {
            OutlierPlan::Mixture(_) => count / 2,
            OutlierPlan::All(MotionComponent::Spread) => count,
            OutlierPlan::All(_) => 0,
        };
        let stride = n as f64 / count.max(1) as f64;
        let start = self.rng.random::<f64>() * stride;
        let rotation = if spread_count > 0 { self.rng.random_range(0..spread_count) } else { 0 };
        OutlierLayout { plan, count, spread_count, start, stride, rotation }
    }

    /// The hot loop: every particle of `source` moved by `ctrv` plus Gaussian noise into
    /// `target` (already of the same length). The RNG words are drawn first (one per particle,
    /// in particle order, in one bulk fill), so the noise and the motion are one loop the
    /// compiler vectorises (under [`vectorised`]).
    fn move_nominal(&mut self, source: &Particles, target: &mut Particles, ctrv: &CtrvStep, noise: PoseSigma) {
        let mut draws = std::mem::take(&mut self.noise_draws);
        draws.fill(source.len(), &mut self.rng, &self.normal_table);
        let kernel = MoveNominal { source, target, ctrv, noise, draws: &draws };
        // Small heading noise rotates the cached (cos, sin) by a Taylor series instead of a
        // sin_cos per particle (error below 1e-13 for |noise| < 0.05 rad, ~5 sigma at 0.01).
        if noise.heading_rad <= 0.01 {
            vectorised(kernel);
        } else {
            kernel.with_sin_cos();
        }
        self.noise_draws = draws;
    }

    /// The outliers, apart from the hot loop: adds each one's offset from its nominal
    /// prediction and records its component and offset.
    fn offset_outliers(&mut self, source: &Particles, target: &mut Particles, ctrv: &CtrvStep, layout: &OutlierLayout) {
        let n = source.len();
        for k in 0..layout.count {
            let i = ((layout.start + k as f64 * layout.stride) as usize).min(n - 1);
            let (c, s) = ctrv.direction(source.cos[i], source.sin[i]);
            let (component, j) = layout.component_of(k);
            let (dx, dy) = if component == MotionComponent::Hold {
                // Minus the CTRV displacement.
                let (dx, dy) = ctrv.displacement(c, s);
                (-dx, -dy)
            } else {
                let strata = layout.spread_count.max(1);
                // `j + rotation` is below twice `strata` (both are below it): one subtraction
                // instead of the division of `%`, the same value.
                let shifted = j + layout.rotation;
                let stratum = if shifted < strata {
                    shifted
                } else if shifted - strata < strata {
                    shifted - strata
                } else {
                    shifted % strata
                };
                let u = (stratum as f64 + self.rng.random::<f64>()) / strata as f64;
                let along = ctrv.distance * (2.0 * u - 1.0);
                (along * c, along * s)
            };
            target.x[i] += dx;
            target.y[i] += dy;
            self.outlier_flags[i] = component;
            self.outlier_offsets.push((i, dx, dy));
        }
    }
}

/// Standard-normal draws for one prediction: three per particle from one RNG word each (see
/// [`NormalTable::draw3`]).
///
/// The words come from one bulk `fill_bytes` of the ChaCha8 stream, which gives the same words
/// as a `next_u64` per particle: both take consecutive 32-bit words of the stream, the first as
/// the low half (rand_core's `BlockRng`). The table lookups do not vectorise (no gathers on
/// the baseline or AVX2 tuning), so the draws are their own loop, before the motion's.
#[derive(Debug, Clone, Default)]
pub(super) struct NoiseDraws {
    bytes: Vec<u8>,
    x: Vec<f64>,
    y: Vec<f64>,
    heading: Vec<f64>,
}

impl NoiseDraws {
    fn fill(&mut self, n: usize, rng: &mut ChaCha8Rng, table: &NormalTable) {
        self.bytes.resize(8 * n, 0);
        rng.fill_bytes(&mut self.bytes);
        self.x.resize(n, 0.0);
        self.y.resize(n, 0.0);
        self.heading.resize(n, 0.0);
        let words = &self.bytes.as_chunks::<8>().0[..n];
        vectorised(Draw { words, table, x: &mut self.x[..n], y: &mut self.y[..n], heading: &mut self.heading[..n] });
    }
}

/// [`NoiseDraws::fill`]'s table lookups, as a [`Kernel`] (scalar, but with the shorter
/// encodings and BMI of the dispatched instruction set).
struct Draw<'a> {
    words: &'a [[u8; 8]],
    table: &'a NormalTable,
    x: &'a mut [f64],
    y: &'a mut [f64],
    heading: &'a mut [f64],
}

impl Kernel for Draw<'_> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        draw_all(self.words, self.table, self.x, self.y, self.heading);
    }
}

/// [`Draw::run`].
#[inline(always)]
fn draw_all(words: &[[u8; 8]], table: &NormalTable, x: &mut [f64], y: &mut [f64], heading: &mut [f64]) {
    let n = words.len();
    let (x, y, heading) = (&mut x[..n], &mut y[..n], &mut heading[..n]);
    for i in 0..n {
        [x[i], y[i], heading[i]] = table.draw3(u64::from_le_bytes(words[i]));
    }
}

/// [`ParticleFilter::move_nominal`]'s loop over the particles, as a [`Kernel`].
struct MoveNominal<'a> {
    source: &'a Particles,
    target: &'a mut Particles,
    ctrv: &'a CtrvStep,
    noise: PoseSigma,
    draws: &'a NoiseDraws,
}

/// The CTRV position of particle `i` plus its noise, and its heading plus `dtheta` and the
/// heading noise `epsilon`, wrapped once (`epsilon` is small).
#[inline(always)]
fn moved_position_and_heading(
    ctrv: &CtrvStep,
    noise: PoseSigma,
    (x, y, heading, c0, s0): (f64, f64, f64, f64, f64),
    (n1, n2, epsilon): (f64, f64, f64),
) -> (f64, f64, f64) {
    let (c, s) = ctrv.direction(c0, s0);
    let (dx, dy) = ctrv.displacement(c, s);
    let (x, y) = (x + dx, y + dy);
    let heading = heading + ctrv.dtheta + epsilon;
    let (up, down) = (heading - 2.0 * PI, heading + 2.0 * PI);
    let heading = if heading > PI {
        up
    } else if heading <= -PI {
        down
    } else {
        heading
    };
    (x + noise.x_m * n1, y + noise.y_m * n2, heading)
}

impl Kernel for MoveNominal<'_> {
    type Output = ();

    /// For a heading noise of at most 0.01 rad: the cached (cos, sin) are rotated by `dtheta`
    /// (exactly) and by the noise (Taylor), then renormalised (one Newton step).
    #[inline(always)]
    fn run(self) {
        // A function of its own: its reference arguments do not alias (the struct's fields
        // are not known to), which the vectoriser needs.
        let Self { source, target, ctrv, noise, draws } = self;
        move_with_taylor_rotation(source, target, *ctrv, noise, draws);
    }
}

/// [`MoveNominal::run`].
#[inline(always)]
fn move_with_taylor_rotation(
    source: &Particles,
    target: &mut Particles,
    ctrv: CtrvStep,
    noise: PoseSigma,
    draws: &NoiseDraws,
) {
    let n = source.len();
    let (nx, ny, nh) = (&draws.x[..n], &draws.y[..n], &draws.heading[..n]);
    let (cos_d, sin_d) = (ctrv.cos_d, ctrv.sin_d);
    let (sx, sy, sh, sc, ss) =
        (&source.x[..n], &source.y[..n], &source.heading[..n], &source.cos[..n], &source.sin[..n]);
    let (tx, ty, th, tc, ts) =
        (&mut target.x[..n], &mut target.y[..n], &mut target.heading[..n], &mut target.cos[..n], &mut target.sin[..n]);
    for i in 0..n {
        let (c0, s0) = (sc[i], ss[i]);
        let epsilon = noise.heading_rad * nh[i];
        let (x, y, heading) =
            moved_position_and_heading(&ctrv, noise, (sx[i], sy[i], sh[i], c0, s0), (nx[i], ny[i], epsilon));
        tx[i] = x;
        ty[i] = y;
        th[i] = heading;
        let (cd, sd) = (c0 * cos_d - s0 * sin_d, s0 * cos_d + c0 * sin_d);
        let e2 = epsilon * epsilon;
        let ce = 1.0 - e2 * (0.5 - e2 * (1.0 / 24.0));
        let se = epsilon * (1.0 - e2 * (1.0 / 6.0 - e2 * (1.0 / 120.0)));
        let (cn, sn) = (cd * ce - sd * se, sd * ce + cd * se);
        let correction = 1.5 - 0.5 * (cn * cn + sn * sn);
        tc[i] = cn * correction;
        ts[i] = sn * correction;
    }
}

impl MoveNominal<'_> {
    /// For a larger heading noise: the heading is wrapped exactly and its (cos, sin) recomputed.
    fn with_sin_cos(self) {
        let Self { source, target, ctrv, noise, draws } = self;
        let n = source.len();
        for i in 0..n {
            let epsilon = noise.heading_rad * draws.heading[i];
            let state = (source.x[i], source.y[i], source.heading[i], source.cos[i], source.sin[i]);
            let (x, y, heading) = moved_position_and_heading(ctrv, noise, state, (draws.x[i], draws.y[i], epsilon));
            let heading = wrap_angle(heading);
            let (sn, cn) = heading.sin_cos();
            (target.x[i], target.y[i], target.heading[i], target.cos[i], target.sin[i]) = (x, y, heading, cn, sn);
        }
    }
}
