//! The lesson's polynomial trajectory generator (PTG): sample goals around a target vehicle's
//! predicted state plus a desired offset, fit a jerk-minimal trajectory in `s` and in `d` to each,
//! score every one with weighted cost functions and return the cheapest with its cost breakdown.
//!
//! As in the lesson, other vehicles move with constant acceleration in `s` and `d`
//! ([`ConstantAccelVehicle`]); goals are the target's state at times `T - 4 dt .. T + 4 dt`
//! (step [`PtgConfig::time_step_s`]) plus the offset, each with
//! [`PtgConfig::samples_per_time`] Gaussian perturbations (seeded RNG). Every cost is in
//! [0, 1]: the lesson's logistic `2 / (1 + e^-x) - 1` of a non-negative ratio, or a 0/1 flag, and
//! 1 for anything non-finite. Differences from the lesson: `s_diff`/`d_diff` average their three
//! terms (the lesson sums them), `efficiency` only penalises being slower than the target,
//! accelerations and jerks are the norms of the (s, d) vectors, `stays_on_road` and
//! `exceeds_speed_limit` are implemented, and the default weights make the hard constraints
//! dominate.
//!
//! The pipeline's planner is [`crate::frenet_planner`]; this module is the lesson's method, kept
//! for comparison and teaching.

use crate::jmt::{AxisState, Polynomial};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// A Frenet state `[s, s_dot, s_ddot]`, `[d, d_dot, d_ddot]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FrenetState {
    /// Along the road: position (m), velocity (m/s), acceleration (m/s^2).
    pub s: AxisState,
    /// Across the road (right of the reference line): position, velocity, acceleration.
    pub d: AxisState,
}

impl FrenetState {
    /// From the lesson's six numbers `[s, s_dot, s_ddot, d, d_dot, d_ddot]`.
    #[must_use]
    pub const fn from_array(v: [f64; 6]) -> Self {
        Self { s: AxisState::new(v[0], v[1], v[2]), d: AxisState::new(v[3], v[4], v[5]) }
    }

    /// The six numbers `[s, s_dot, s_ddot, d, d_dot, d_ddot]`.
    #[must_use]
    pub const fn to_array(&self) -> [f64; 6] {
        [self.s.position, self.s.velocity, self.s.acceleration, self.d.position, self.d.velocity, self.d.acceleration]
    }

    fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }

    fn plus(&self, other: &Self) -> Self {
        let (a, b) = (self.to_array(), other.to_array());
        Self::from_array(std::array::from_fn(|i| a[i] + b[i]))
    }
}

/// A vehicle moving with constant acceleration in `s` and in `d` (the lesson's `Vehicle`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ConstantAccelVehicle {
    /// Its state at time 0.
    pub start: FrenetState,
}

impl ConstantAccelVehicle {
    /// A vehicle from the lesson's six numbers.
    #[must_use]
    pub const fn new(state: [f64; 6]) -> Self {
        Self { start: FrenetState::from_array(state) }
    }

    /// Its state at `t_s`.
    #[must_use]
    pub fn state_in(&self, t_s: f64) -> FrenetState {
        let axis = |a: AxisState| {
            AxisState::new(
                a.position + a.velocity * t_s + 0.5 * a.acceleration * t_s * t_s,
                a.velocity + a.acceleration * t_s,
                a.acceleration,
            )
        };
        FrenetState { s: axis(self.start.s), d: axis(self.start.d) }
    }
}

/// Weights of the cost functions (the total is the weighted sum of the [0, 1] costs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PtgWeights {
    /// Duration differing from the requested `T`.
    pub time_diff: f64,
    /// End `s` state differing from the goal.
    pub s_diff: f64,
    /// End `d` state differing from the goal.
    pub d_diff: f64,
    /// Coming within two vehicle radii of a vehicle.
    pub collision: f64,
    /// Getting close to a vehicle.
    pub buffer: f64,
    /// Leaving the road's `d` range.
    pub stays_on_road: f64,
    /// Exceeding the speed limit.
    pub exceeds_speed_limit: f64,
    /// Average speed below the target's.
    pub efficiency: f64,
    /// Accumulated acceleration per second.
    pub total_accel: f64,
    /// Exceeding the acceleration limit.
    pub max_accel: f64,
    /// Accumulated jerk per second.
    pub total_jerk: f64,
    /// Exceeding the jerk limit.
    pub max_jerk: f64,
}

impl Default for PtgWeights {
    fn default() -> Self {
        Self {
            time_diff: 1.0,
            s_diff: 10.0,
            d_diff: 10.0,
            collision: 1000.0,
            buffer: 10.0,
            stays_on_road: 100.0,
            exceeds_speed_limit: 100.0,
            efficiency: 1.0,
            total_accel: 1.0,
            max_accel: 100.0,
            total_jerk: 1.0,
            max_jerk: 100.0,
        }
    }
}

/// The PTG's parameters; defaults are the lesson's constants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PtgConfig {
    /// Standard deviations of the goal perturbation in (s, s_dot, s_ddot).
    pub sigma_s: [f64; 3],
    /// Standard deviations of the goal perturbation in (d, d_dot, d_ddot).
    pub sigma_d: [f64; 3],
    /// Perturbed goals per sampled time (besides the unperturbed one).
    pub samples_per_time: usize,
    /// Step between sampled durations, seconds.
    pub time_step_s: f64,
    /// Sampled durations each side of the requested one.
    pub time_steps_each_side: usize,
    /// Radius of the circle standing for a vehicle, metres.
    pub vehicle_radius_m: f64,
    /// Acceleration limit, m/s^2.
    pub max_accel_mps2: f64,
    /// Jerk limit, m/s^3.
    pub max_jerk_mps3: f64,
    /// Acceleration per second that costs logistic(1).
    pub expected_accel_in_one_sec_mps2: f64,
    /// Jerk per second that costs logistic(1).
    pub expected_jerk_in_one_sec_mps3: f64,
    /// Speed limit, m/s.
    pub speed_limit_mps: f64,
    /// The road's `d` range, metres.
    pub road_d_range_m: (f64, f64),
    /// Samples over a trajectory when evaluating the costs.
    pub cost_samples: usize,
    /// Weights.
    pub weights: PtgWeights,
}

impl Default for PtgConfig {
    fn default() -> Self {
        Self {
            sigma_s: [10.0, 4.0, 2.0],
            sigma_d: [1.0, 1.0, 1.0],
            samples_per_time: 10,
            time_step_s: 0.5,
            time_steps_each_side: 4,
            vehicle_radius_m: 1.5,
            max_accel_mps2: 10.0,
            max_jerk_mps3: 10.0,
            expected_accel_in_one_sec_mps2: 1.0,
            expected_jerk_in_one_sec_mps3: 2.0,
            speed_limit_mps: 30.0,
            road_d_range_m: (0.0, 12.0),
            cost_samples: 100,
            weights: PtgWeights::default(),
        }
    }
}

/// Why a search could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PtgError {
    /// The requested duration is not positive and finite.
    #[error("duration must be positive and finite, got {0} s")]
    BadDuration(f64),
    /// An input state is NaN or infinite.
    #[error("{0} is not finite")]
    NotFinite(&'static str),
    /// The target index names no vehicle.
    #[error("target vehicle {index} does not exist ({count} vehicles)")]
    UnknownTarget {
        /// The index given.
        index: usize,
        /// Number of vehicles.
        count: usize,
    },
    /// A configuration value cannot work.
    #[error("ptg config: `{field}` {problem}")]
    BadConfig {
        /// The field.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
}

/// One search: where the ego is, which vehicle to aim at and how.
#[derive(Debug, Clone, Copy)]
pub struct PtgProblem<'a> {
    /// The ego's Frenet state.
    pub start: FrenetState,
    /// Index of the target vehicle in `vehicles`.
    pub target: usize,
    /// Desired offset from the target's state (e.g. s = -5 m: five metres behind it).
    pub delta: FrenetState,
    /// Requested duration, seconds.
    pub duration_s: f64,
    /// Every vehicle, the target included.
    pub vehicles: &'a [ConstantAccelVehicle],
}

/// Each cost function's value, every one in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CostBreakdown {
    /// See [`PtgWeights::time_diff`].
    pub time_diff: f64,
    /// See [`PtgWeights::s_diff`].
    pub s_diff: f64,
    /// See [`PtgWeights::d_diff`].
    pub d_diff: f64,
    /// See [`PtgWeights::collision`].
    pub collision: f64,
    /// See [`PtgWeights::buffer`].
    pub buffer: f64,
    /// See [`PtgWeights::stays_on_road`].
    pub stays_on_road: f64,
    /// See [`PtgWeights::exceeds_speed_limit`].
    pub exceeds_speed_limit: f64,
    /// See [`PtgWeights::efficiency`].
    pub efficiency: f64,
    /// See [`PtgWeights::total_accel`].
    pub total_accel: f64,
    /// See [`PtgWeights::max_accel`].
    pub max_accel: f64,
    /// See [`PtgWeights::total_jerk`].
    pub total_jerk: f64,
    /// See [`PtgWeights::max_jerk`].
    pub max_jerk: f64,
}

impl CostBreakdown {
    /// The costs in declaration order, with their names.
    #[must_use]
    pub fn named(&self) -> [(&'static str, f64); 12] {
        [
            ("time_diff", self.time_diff),
            ("s_diff", self.s_diff),
            ("d_diff", self.d_diff),
            ("collision", self.collision),
            ("buffer", self.buffer),
            ("stays_on_road", self.stays_on_road),
            ("exceeds_speed_limit", self.exceeds_speed_limit),
            ("efficiency", self.efficiency),
            ("total_accel", self.total_accel),
            ("max_accel", self.max_accel),
            ("total_jerk", self.total_jerk),
            ("max_jerk", self.max_jerk),
        ]
    }

    /// The weighted sum.
    #[must_use]
    pub fn total(&self, w: &PtgWeights) -> f64 {
        let weights = [
            w.time_diff,
            w.s_diff,
            w.d_diff,
            w.collision,
            w.buffer,
            w.stays_on_road,
            w.exceeds_speed_limit,
            w.efficiency,
            w.total_accel,
            w.max_accel,
            w.total_jerk,
            w.max_jerk,
        ];
        self.named().iter().zip(weights).map(|((_, cost), weight)| cost * weight).sum()
    }
}

/// The cheapest trajectory found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PtgResult {
    /// Longitudinal quintic.
    pub s: Polynomial,
    /// Lateral quintic.
    pub d: Polynomial,
    /// Its duration, seconds.
    pub duration_s: f64,
    /// The (perturbed) goal it was fitted to.
    pub goal: FrenetState,
    /// Its costs.
    pub costs: CostBreakdown,
    /// The weighted total.
    pub total_cost: f64,
    /// Goals tried.
    pub candidates: usize,
}

/// The lesson's logistic, `2 / (1 + e^-x) - 1`, of a non-negative ratio; 1 for NaN.
#[must_use]
pub fn logistic(x: f64) -> f64 {
    if x.is_nan() {
        return 1.0;
    }
    let x = x.max(0.0);
    (2.0 / (1.0 + (-x).exp()) - 1.0).clamp(0.0, 1.0)
}

fn flag(bad: bool) -> f64 {
    if bad { 1.0 } else { 0.0 }
}

/// The generator: a config and its seeded RNG.
#[derive(Debug, Clone)]
pub struct Ptg {
    config: PtgConfig,
    rng: ChaCha8Rng,
}

impl Ptg {
    /// A generator with a validated config and an RNG seeded with `seed`.
    pub fn new(config: PtgConfig, seed: u64) -> Result<Self, PtgError> {
        let bad = |field: &'static str, problem: String| Err(PtgError::BadConfig { field, problem });
        for (field, sigmas) in [("sigma_s", config.sigma_s), ("sigma_d", config.sigma_d)] {
            if sigmas.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
                return bad(field, format!("must be non-negative and finite, got {sigmas:?}"));
            }
        }
        for (field, value) in [
            ("time_step_s", config.time_step_s),
            ("vehicle_radius_m", config.vehicle_radius_m),
            ("max_accel_mps2", config.max_accel_mps2),
            ("max_jerk_mps3", config.max_jerk_mps3),
            ("expected_accel_in_one_sec_mps2", config.expected_accel_in_one_sec_mps2),
            ("expected_jerk_in_one_sec_mps3", config.expected_jerk_in_one_sec_mps3),
            ("speed_limit_mps", config.speed_limit_mps),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return bad(field, format!("must be positive and finite, got {value}"));
            }
        }
        let (d_min, d_max) = config.road_d_range_m;
        if !(d_min.is_finite() && d_max.is_finite() && d_min < d_max) {
            return bad(
                "road_d_range_m",
                format!("must be a finite, non-empty range, got {:?}", config.road_d_range_m),
            );
        }
        if config.cost_samples < 2 || config.cost_samples > 100_000 {
            return bad("cost_samples", format!("must be 2..=100000, got {}", config.cost_samples));
        }
        Ok(Self { config, rng: ChaCha8Rng::seed_from_u64(seed) })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &PtgConfig {
        &self.config
    }

    /// Samples goals, fits a trajectory to each and returns the cheapest.
    pub fn search(&mut self, problem: &PtgProblem<'_>) -> Result<PtgResult, PtgError> {
        if !(problem.duration_s.is_finite() && problem.duration_s > 0.0) {
            return Err(PtgError::BadDuration(problem.duration_s));
        }
        if !problem.start.is_finite() {
            return Err(PtgError::NotFinite("the start state"));
        }
        if !problem.delta.is_finite() {
            return Err(PtgError::NotFinite("the offset"));
        }
        if problem.vehicles.iter().any(|v| !v.start.is_finite()) {
            return Err(PtgError::NotFinite("a vehicle state"));
        }
        let Some(target) = problem.vehicles.get(problem.target) else {
            return Err(PtgError::UnknownTarget { index: problem.target, count: problem.vehicles.len() });
        };
        let config = &self.config;
        let normal = |sigma: f64| Normal::new(0.0, sigma).expect("sigmas are validated finite and non-negative");
        let s_noise = config.sigma_s.map(normal);
        let d_noise = config.sigma_d.map(normal);
        let mut best: Option<PtgResult> = None;
        let mut candidates = 0;
        let steps = config.time_steps_each_side as i64;
        for step in -steps..=steps {
            let t = problem.duration_s + step as f64 * config.time_step_s;
            if !(t > 0.0) {
                continue;
            }
            let goal = target.state_in(t).plus(&problem.delta);
            for sample in 0..=config.samples_per_time {
                let goal = if sample == 0 {
                    goal
                } else {
                    let mut g = goal.to_array();
                    for i in 0..3 {
                        g[i] += s_noise[i].sample(&mut self.rng);
                        g[i + 3] += d_noise[i].sample(&mut self.rng);
                    }
                    FrenetState::from_array(g)
                };
                let (Ok(s), Ok(d)) =
                    (Polynomial::quintic(problem.start.s, goal.s, t), Polynomial::quintic(problem.start.d, goal.d, t))
                else {
                    continue;
                };
                candidates += 1;
                let costs = evaluate(config, &s, &d, problem);
                let total_cost = costs.total(&config.weights);
                let total_cost = if total_cost.is_nan() { f64::INFINITY } else { total_cost };
                if best.as_ref().is_none_or(|b| total_cost < b.total_cost) {
                    best = Some(PtgResult { s, d, duration_s: t, goal, costs, total_cost, candidates: 0 });
                }
            }
        }
        let mut best = best.ok_or(PtgError::BadDuration(problem.duration_s))?;
        best.candidates = candidates;
        Ok(best)
    }
}

/// The costs of the trajectory `(s, d)` (duration `s.duration_s`) for `problem`, each in [0, 1].
#[must_use]
pub fn evaluate(config: &PtgConfig, s: &Polynomial, d: &Polynomial, problem: &PtgProblem<'_>) -> CostBreakdown {
    let t_end = s.duration_s;
    let requested = problem.duration_s;
    let target = problem.vehicles.get(problem.target).copied().unwrap_or_default();
    let goal = target.state_in(t_end).plus(&problem.delta);
    let end = FrenetState { s: s.state(t_end), d: d.state(t_end) };
    let diff = |actual: AxisState, wanted: AxisState, sigma: [f64; 3]| {
        let terms = [
            (actual.position - wanted.position, sigma[0]),
            (actual.velocity - wanted.velocity, sigma[1]),
            (actual.acceleration - wanted.acceleration, sigma[2]),
        ];
        // A zero sigma makes any difference maximal (and none free).
        terms.iter().map(|(delta, sigma)| if *delta == 0.0 { 0.0 } else { logistic(delta.abs() / sigma) }).sum::<f64>()
            / 3.0
    };
    // Sampled quantities.
    let n = config.cost_samples;
    let dt = t_end / n as f64;
    let mut nearest = f64::INFINITY;
    let mut off_road = false;
    let mut max_speed: f64 = 0.0;
    let mut max_accel: f64 = 0.0;
    let mut max_jerk: f64 = 0.0;
    let mut accel_sum = 0.0;
    let mut jerk_sum = 0.0;
    for i in 0..=n {
        let t = i as f64 * dt;
        let (s_t, d_t) = (s.position(t), d.position(t));
        for vehicle in problem.vehicles {
            let other = vehicle.state_in(t);
            nearest = nearest.min((s_t - other.s.position).hypot(d_t - other.d.position));
        }
        off_road |= !(d_t >= config.road_d_range_m.0 && d_t <= config.road_d_range_m.1);
        max_speed = max_speed.max(s.velocity(t).hypot(d.velocity(t)));
        let accel = s.acceleration(t).hypot(d.acceleration(t));
        let jerk = s.jerk(t).hypot(d.jerk(t));
        max_accel = max_accel.max(accel);
        max_jerk = max_jerk.max(jerk);
        if i < n {
            accel_sum += accel * dt;
            jerk_sum += jerk * dt;
        }
    }
    if nearest.is_nan() {
        nearest = 0.0;
    }
    let average_speed = (s.position(t_end) - s.position(0.0)) / t_end;
    let target_speed = target.state_in(t_end).s.velocity;
    let efficiency = if average_speed > 0.0 {
        logistic(2.0 * (target_speed - average_speed) / average_speed)
    } else {
        flag(target_speed > 0.0 || average_speed.is_nan())
    };
    let nan_is_bad = |x: f64| if x.is_nan() { 1.0 } else { x };
    CostBreakdown {
        time_diff: logistic((t_end - requested).abs() / requested),
        s_diff: nan_is_bad(diff(end.s, goal.s, config.sigma_s)),
        d_diff: nan_is_bad(diff(end.d, goal.d, config.sigma_d)),
        collision: flag(!(nearest >= 2.0 * config.vehicle_radius_m)),
        buffer: if problem.vehicles.is_empty() { 0.0 } else { logistic(2.0 * config.vehicle_radius_m / nearest) },
        stays_on_road: flag(off_road),
        exceeds_speed_limit: flag(!(max_speed <= config.speed_limit_mps)),
        efficiency: nan_is_bad(efficiency),
        total_accel: logistic(accel_sum / t_end / config.expected_accel_in_one_sec_mps2),
        max_accel: flag(!(max_accel <= config.max_accel_mps2)),
        total_jerk: logistic(jerk_sum / t_end / config.expected_jerk_in_one_sec_mps3),
        max_jerk: flag(!(max_jerk <= config.max_jerk_mps3)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn logistic_is_bounded() {
        assert_eq!(logistic(0.0), 0.0);
        assert_eq!(logistic(-3.0), 0.0);
        assert_eq!(logistic(f64::INFINITY), 1.0);
        assert_eq!(logistic(f64::NAN), 1.0);
        assert!((logistic(1.0) - 0.462_117_157_260_009_8).abs() < 1e-12);
    }

    #[test]
    fn same_seed_same_result() {
        let vehicles = [ConstantAccelVehicle::new([30.0, 10.0, 0.0, 6.0, 0.0, 0.0])];
        let problem = PtgProblem {
            start: FrenetState::from_array([0.0, 10.0, 0.0, 2.0, 0.0, 0.0]),
            target: 0,
            delta: FrenetState::from_array([-5.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            duration_s: 5.0,
            vehicles: &vehicles,
        };
        let a = Ptg::new(PtgConfig::default(), 9).unwrap().search(&problem).unwrap();
        let b = Ptg::new(PtgConfig::default(), 9).unwrap().search(&problem).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.candidates, 99);
    }
}
