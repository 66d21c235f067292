//! Seeded synthetic data: for the clustering demonstration a four-way intersection with forward,
//! left and right maneuvers from each of four approaches (12 maneuvers), right-hand traffic,
//! and the online evaluation of prototype matching on it; for the predictor, noisy highway
//! traffic with lane changes and its ground truth ([`highway_traffic`]), and the same traffic as
//! labelled Frenet observations for the intent classifier and filter ([`intent_training_set`]).
//!
//! Geometry: two perpendicular two-lane roads crossing at the origin, lanes 3.5 m wide, the
//! intersection box `[-7, 7]^2` m, approach and exit legs 45 m long. A right turn follows a
//! quarter circle of radius 5.25 m, a left turn one of radius 8.75 m. Each recorded vehicle has
//! its own lateral offset (uniform +-0.4 m), cruise speed (8..12 m/s) and, for turns, a slower
//! speed near the box (4..6 m/s); points are recorded every 0.1 s with Gaussian position noise.

use crate::clustering::PrototypeMatcher;
use crate::gnb::{Intent, LaneSample};
use common::Vec2;
use common::frenet::Lanes;
use common::messages::JunctionTurn;
use common::polynomial::{AxisState, Polynomial};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

/// Lane width, metres.
pub const LANE_M: f64 = 3.5;
/// Half the side of the intersection box, metres.
pub const HALF_BOX_M: f64 = 7.0;
/// Length of the approach and exit legs, metres.
pub const LEG_M: f64 = 45.0;
/// Sampling period of the recorded trajectories, seconds.
pub const DT_S: f64 = 0.1;
/// Number of maneuvers (4 approaches x 3 turns).
pub const MANEUVERS: usize = 12;

/// The three turns, in label order.
pub const TURNS: [JunctionTurn; 3] = [JunctionTurn::Straight, JunctionTurn::Left, JunctionTurn::Right];
/// The four approaches, in label order (a vehicle from the south drives north).
pub const APPROACHES: [&str; 4] = ["south", "east", "north", "west"];

/// A maneuver's label `approach * 3 + turn` as text, e.g. "south left".
#[must_use]
pub fn maneuver_name(label: usize) -> String {
    format!("{} {}", APPROACHES[(label / 3) % 4], TURNS[label % 3].name())
}

/// One recorded trajectory and its true maneuver label (`approach * 3 + turn`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LabelledTrajectory {
    /// The true maneuver.
    pub label: usize,
    /// Recorded positions every [`DT_S`], metres.
    pub points: Vec<Vec2>,
}

/// The centre line of a maneuver, densely sampled (0.25 m): the south approach's path rotated by
/// `approach * 90` degrees counter-clockwise.
#[must_use]
pub fn reference_path(approach: usize, turn: JunctionTurn) -> Vec<Vec2> {
    let lane = 0.5 * LANE_M;
    let mut points = Vec::new();
    let straight = |points: &mut Vec<Vec2>, from: Vec2, to: Vec2| {
        let steps = (from.distance(to) / 0.25).ceil() as usize;
        points.extend((0..steps).map(|i| from.lerp(to, i as f64 / steps as f64)));
    };
    let entry = Vec2::new(lane, -HALF_BOX_M);
    straight(&mut points, Vec2::new(lane, -HALF_BOX_M - LEG_M), entry);
    let end = match turn {
        JunctionTurn::Straight => {
            let end = Vec2::new(lane, HALF_BOX_M + LEG_M);
            straight(&mut points, entry, end);
            end
        }
        JunctionTurn::Right | JunctionTurn::Left => {
            let (center, radius, from, to, end) = if turn == JunctionTurn::Right {
                (
                    Vec2::new(HALF_BOX_M, -HALF_BOX_M),
                    HALF_BOX_M - lane,
                    PI,
                    FRAC_PI_2,
                    Vec2::new(HALF_BOX_M + LEG_M, -lane),
                )
            } else {
                (
                    Vec2::new(-HALF_BOX_M, -HALF_BOX_M),
                    HALF_BOX_M + lane,
                    0.0,
                    FRAC_PI_2,
                    Vec2::new(-HALF_BOX_M - LEG_M, lane),
                )
            };
            let steps = (radius * (to - from).abs() / 0.25).ceil() as usize;
            for i in 0..steps {
                let angle = from + (to - from) * i as f64 / steps as f64;
                points.push(center + radius * Vec2::new(angle.cos(), angle.sin()));
            }
            straight(&mut points, center + radius * Vec2::new(to.cos(), to.sin()), end);
            end
        }
    };
    points.push(end);
    let rotation = Vec2::from_angle(FRAC_PI_2 * (approach % 4) as f64);
    points.into_iter().map(|p| rotation.rotate(p)).collect()
}

/// One vehicle following `reference`, recorded every [`DT_S`] with position noise.
fn record(reference: &[Vec2], turn: JunctionTurn, rng: &mut ChaCha8Rng, noise: &Normal<f64>) -> Vec<Vec2> {
    let mut cumulative = Vec::with_capacity(reference.len());
    cumulative.push(0.0);
    for w in reference.windows(2) {
        let last = cumulative.last().copied().unwrap_or(0.0);
        cumulative.push(last + w[0].distance(w[1]));
    }
    let length = cumulative.last().copied().unwrap_or(0.0);
    let offset_m = rng.random_range(-0.4..0.4);
    let cruise_mps = rng.random_range(8.0..12.0);
    let turn_mps = if turn == JunctionTurn::Straight { cruise_mps } else { rng.random_range(4.0..6.0) };
    let mut points = Vec::new();
    let mut s = 0.0;
    while s <= length && reference.len() >= 2 {
        let i = cumulative.partition_point(|c| *c <= s).clamp(1, reference.len() - 1);
        let (a, b) = (reference[i - 1], reference[i]);
        let span = (cumulative[i] - cumulative[i - 1]).max(1e-12);
        let point = a.lerp(b, ((s - cumulative[i - 1]) / span).clamp(0.0, 1.0));
        let normal = (b - a).normalize_or(Vec2::X).perp();
        points.push(point + normal * offset_m + Vec2::new(noise.sample(rng), noise.sample(rng)));
        let near_box = point.x.abs() < HALF_BOX_M + 5.0 && point.y.abs() < HALF_BOX_M + 5.0;
        s += DT_S * if near_box { turn_mps } else { cruise_mps };
    }
    points
}

/// `per_maneuver` recorded trajectories of each of the 12 maneuvers, seeded; `noise_m` is the
/// one-sigma position noise. Errors on a negative or non-finite noise.
pub fn intersection_trajectories(
    seed: u64,
    per_maneuver: usize,
    noise_m: f64,
) -> Result<Vec<LabelledTrajectory>, String> {
    if !(noise_m.is_finite() && noise_m >= 0.0) {
        return Err(format!("noise must be finite and non-negative, got {noise_m} m"));
    }
    let noise = Normal::new(0.0, noise_m).map_err(|e| format!("noise {noise_m} m: {e}"))?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut trajectories = Vec::with_capacity(MANEUVERS * per_maneuver);
    for approach in 0..APPROACHES.len() {
        for (t, turn) in TURNS.iter().enumerate() {
            let reference = reference_path(approach, *turn);
            for _ in 0..per_maneuver {
                trajectories.push(LabelledTrajectory {
                    label: approach * 3 + t,
                    points: record(&reference, *turn, &mut rng, &noise),
                });
            }
        }
    }
    Ok(trajectories)
}

/// Online accuracy of prototype matching on labelled trajectories.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OnlineAccuracy {
    /// (fraction of the trajectory's points seen, accuracy), for fractions 0.1, 0.2, .., 1.0.
    pub by_fraction: Vec<(f64, f64)>,
    /// Accuracy with the trajectory seen up to its point closest to the intersection's centre.
    pub at_centre: f64,
}

/// Matches growing prefixes of each test trajectory with `matcher` and scores the most probable
/// cluster, whose maneuver is `cluster_labels[cluster]`.
#[must_use]
pub fn online_accuracy(
    matcher: &mut PrototypeMatcher,
    cluster_labels: &[usize],
    test: &[LabelledTrajectory],
) -> OnlineAccuracy {
    let fractions: Vec<f64> = (1..=10).map(|i| f64::from(i) / 10.0).collect();
    let mut correct = vec![0usize; fractions.len()];
    let mut correct_at_centre = 0usize;
    let mut belief = Vec::new();
    let mut predicted = |matcher: &mut PrototypeMatcher, points: &[Vec2]| {
        matcher.belief_into(points, &mut belief);
        let best = belief.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map_or(0, |(i, _)| i);
        cluster_labels.get(best).copied().unwrap_or(usize::MAX)
    };
    for sample in test.iter().filter(|s| s.points.len() >= 2) {
        for (f, fraction) in fractions.iter().enumerate() {
            let seen = ((sample.points.len() as f64 * fraction).ceil() as usize).clamp(2, sample.points.len());
            if predicted(matcher, &sample.points[..seen]) == sample.label {
                correct[f] += 1;
            }
        }
        let closest =
            sample.points.iter().enumerate().min_by(|a, b| a.1.length().total_cmp(&b.1.length())).map_or(0, |(i, _)| i);
        if predicted(matcher, &sample.points[..(closest + 1).max(2)]) == sample.label {
            correct_at_centre += 1;
        }
    }
    let n = test.len().max(1) as f64;
    OnlineAccuracy {
        by_fraction: fractions.iter().zip(&correct).map(|(f, c)| (*f, *c as f64 / n)).collect(),
        at_centre: correct_at_centre as f64 / n,
    }
}

/// Options of the generated highway traffic ([`highway_traffic`], [`intent_training_set`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrafficConfig {
    /// Number of objects.
    pub objects: usize,
    /// Length of the run, seconds.
    pub duration_s: f64,
    /// Time between object lists, seconds.
    pub step_s: f64,
    /// Duration of a lane change (jerk-minimal quintic between lane centres), seconds; the
    /// longest one when [`TrafficConfig::shortest_lane_change_s`] is set.
    pub lane_change_duration_s: f64,
    /// When set, each lane change takes a duration uniform between this and
    /// [`TrafficConfig::lane_change_duration_s`], seconds (fast changes such as cut-ins).
    pub shortest_lane_change_s: Option<f64>,
    /// One-sigma noise of the observed lateral offset, metres.
    pub d_noise_m: f64,
    /// One-sigma noise of each observed velocity component (along and across the road), m/s.
    pub velocity_noise_mps: f64,
    /// Objects' speeds are uniform in this range, m/s.
    pub speed_range_mps: (f64, f64),
}

impl Default for TrafficConfig {
    fn default() -> Self {
        Self {
            objects: 12,
            duration_s: 15.0,
            step_s: 0.1,
            lane_change_duration_s: 4.0,
            shortest_lane_change_s: None,
            d_noise_m: 0.05,
            velocity_noise_mps: 0.1,
            speed_range_mps: (8.0, 30.0),
        }
    }
}

impl TrafficConfig {
    /// Checks the configuration; the error names it.
    fn validate(&self) -> Result<(), String> {
        let (low, high) = self.speed_range_mps;
        let shortest_ok = self.shortest_lane_change_s.is_none_or(|s| s > 0.0 && s <= self.lane_change_duration_s);
        let valid = self.duration_s.is_finite()
            && self.step_s > 0.0
            && self.step_s.is_finite()
            && self.duration_s / self.step_s < 1e6
            && self.lane_change_duration_s > 0.0
            && shortest_ok
            && self.duration_s > self.lane_change_duration_s + 3.0
            && low.is_finite()
            && high.is_finite()
            && 0.0 <= low
            && low < high;
        if valid { Ok(()) } else { Err(format!("bad traffic configuration {self:?}")) }
    }
}

/// One scripted lane change: from the centre of `from_lane` to the centre of `target_lane`, a
/// jerk-minimal quintic starting at `start_s` and lasting `duration_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScriptedChange {
    /// Start time, seconds.
    pub start_s: f64,
    /// The lane it starts in.
    pub from_lane: usize,
    /// The lane it ends in (adjacent).
    pub target_lane: usize,
    /// Duration, seconds.
    pub duration_s: f64,
}

impl ScriptedChange {
    /// The true `(d, d_dot)` at `t_s` of an object in `lane` that may perform `change`.
    #[must_use]
    pub fn lateral(lanes: Lanes, lane: usize, change: Option<&ScriptedChange>, t_s: f64) -> (f64, f64) {
        let Some(change) = change.filter(|c| t_s >= c.start_s) else { return (lanes.center_d(lane), 0.0) };
        let (start_d, end_d) = (lanes.center_d(change.from_lane), lanes.center_d(change.target_lane));
        let elapsed = t_s - change.start_s;
        if elapsed >= change.duration_s {
            return (end_d, 0.0);
        }
        match Polynomial::quintic(AxisState::new(start_d, 0.0, 0.0), AxisState::new(end_d, 0.0, 0.0), change.duration_s)
        {
            Ok(polynomial) => (polynomial.position(elapsed), polynomial.velocity(elapsed)),
            Err(_) => (end_d, 0.0),
        }
    }

    /// The true intent at `t_s`: the change's direction while it lasts (from its start until the
    /// object settles at the target lane's centre), keep otherwise, as in the lesson's labels.
    #[must_use]
    pub fn intent(change: Option<&ScriptedChange>, t_s: f64) -> Intent {
        match change {
            Some(c) if t_s >= c.start_s && t_s < c.start_s + c.duration_s => {
                if c.target_lane < c.from_lane {
                    Intent::Left
                } else {
                    Intent::Right
                }
            }
            _ => Intent::Keep,
        }
    }
}

impl ScriptedChange {
    /// The elapsed fraction of the change at `t_s`, in [0, 1), while it lasts.
    #[must_use]
    pub fn progress(change: Option<&ScriptedChange>, t_s: f64) -> Option<f64> {
        change
            .filter(|c| t_s >= c.start_s && t_s < c.start_s + c.duration_s)
            .map(|c| ((t_s - c.start_s) / c.duration_s).clamp(0.0, 1.0 - 1e-12))
    }
}

/// The objects of generated traffic: (start s, speed, lane, optional lane change). The draws are
/// those of [`highway_traffic`]'s first versions (a fixed duration draws nothing), so seeded
/// scenarios are unchanged.
fn scripted_objects(
    config: &TrafficConfig,
    lanes: Lanes,
    road_length_m: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<(f64, f64, usize, Option<ScriptedChange>)> {
    let (low, high) = config.speed_range_mps;
    let mut objects = Vec::with_capacity(config.objects);
    for i in 0..config.objects {
        let lane = rng.random_range(0..lanes.count);
        let start_s = rng.random_range(2.0..config.duration_s - config.lane_change_duration_s - 1.0);
        let target = match i % 3 {
            1 => lanes.left_of(lane),
            2 => lanes.right_of(lane),
            _ => None,
        };
        let duration_s = match config.shortest_lane_change_s {
            Some(shortest) if target.is_some() && shortest < config.lane_change_duration_s => {
                rng.random_range(shortest..config.lane_change_duration_s)
            }
            _ => config.lane_change_duration_s,
        };
        let change = target.map(|target_lane| ScriptedChange { start_s, from_lane: lane, target_lane, duration_s });
        objects.push((rng.random_range(0.0..road_length_m), rng.random_range(low..high), lane, change));
    }
    objects
}

/// Generated traffic: the object lists the predictor sees and the ground truth per object id.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrafficScenario {
    /// One list per step.
    pub lists: Vec<common::messages::ObjectList>,
    /// Noise-free positions and `d` per object id, one per step.
    pub truth: std::collections::BTreeMap<u32, Vec<crate::evaluation::TruthPoint>>,
    /// The scripted lane change of each object id that changes lanes.
    pub changes: std::collections::BTreeMap<u32, ScriptedChange>,
}

/// Seeded traffic on `road`: constant-speed objects in random lanes; one in three keeps its lane,
/// the others change once to the left or to the right (where that lane exists) at a random time;
/// observations carry Gaussian noise on `d` and on both velocity components. Errors on a bad
/// configuration.
pub fn highway_traffic(
    road: &common::frenet::FrenetRoad,
    config: &TrafficConfig,
    seed: u64,
) -> Result<TrafficScenario, String> {
    use crate::evaluation::TruthPoint;
    use common::messages::{ObjectList, TrackedObject};
    config.validate()?;
    let d_noise = Normal::new(0.0, config.d_noise_m).map_err(|e| format!("d noise: {e}"))?;
    let v_noise = Normal::new(0.0, config.velocity_noise_mps).map_err(|e| format!("velocity noise: {e}"))?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let lanes = road.lanes();
    let objects = scripted_objects(config, lanes, road.length_m(), &mut rng);
    let steps = (config.duration_s / config.step_s).round() as usize;
    let mut scenario = TrafficScenario::default();
    for (id, (_, _, _, change)) in objects.iter().enumerate() {
        if let Some(change) = change {
            scenario.changes.insert(id as u32, *change);
        }
    }
    for k in 0..=steps {
        let t = k as f64 * config.step_s;
        let stamp = common::Stamp::from_secs_f64(t);
        let mut list = ObjectList { stamp, objects: Vec::with_capacity(objects.len()) };
        for (id, (s0, speed, lane, change)) in objects.iter().enumerate() {
            let (d_m, d_dot_mps) = ScriptedChange::lateral(lanes, *lane, change.as_ref(), t);
            let s_m = road.wrap_s(s0 + speed * t);
            scenario.truth.entry(id as u32).or_default().push(TruthPoint {
                stamp,
                position: road.to_cartesian(s_m, d_m),
                d_m,
            });
            let observed_d = d_m + d_noise.sample(&mut rng);
            let frame = road.frame_at(s_m);
            let along =
                (speed + v_noise.sample(&mut rng)) * frame.speed_scale * (1.0 + frame.curvature_1pm * observed_d);
            let velocity = frame.tangent * along + frame.normal_right * (d_dot_mps + v_noise.sample(&mut rng));
            let position = road.to_cartesian(s_m, observed_d);
            list.objects.push(TrackedObject {
                id: id as u32,
                x_m: position.x,
                y_m: position.y,
                vx_mps: velocity.x,
                vy_mps: velocity.y,
                s_m,
                d_m: observed_d,
                length_m: 4.5,
                width_m: 2.0,
            });
        }
        scenario.lists.push(list);
    }
    Ok(scenario)
}

/// Labelled observation sequences for the intent classifier and filter, one per object.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IntentTrainingSet {
    /// Every object's observations, object after object.
    pub samples: Vec<LaneSample>,
    /// The true intent of each observation ([`ScriptedChange::intent`]).
    pub labels: Vec<Intent>,
    /// The true (noise-free) `d` of each observation, metres.
    pub truth_d_m: Vec<f64>,
    /// The fraction of its lane change an observation is at, in [0, 1), where its label is a
    /// change ([`ScriptedChange::progress`]); `None` for keep.
    pub progress: Vec<Option<f64>>,
    /// The index range of each object's sequence in `samples` and `labels`.
    pub sequences: Vec<std::ops::Range<usize>>,
}

impl IntentTrainingSet {
    /// The label sequences, one per object (for [`crate::intent::IntentFilterConfig::from_label_sequences`]).
    pub fn label_sequences(&self) -> impl Iterator<Item = &[Intent]> {
        self.sequences.iter().map(|range| &self.labels[range.clone()])
    }
}

/// The traffic of [`highway_traffic`] observed directly in Frenet coordinates (no road
/// geometry: `s` is not wrapped, the noise is added to `d`, `s_dot` and `d_dot`), with each
/// observation's true intent. Cheap enough to run when a predictor is built. Errors on a bad
/// configuration.
pub fn intent_training_set(config: &TrafficConfig, lanes: Lanes, seed: u64) -> Result<IntentTrainingSet, String> {
    config.validate()?;
    let d_noise = Normal::new(0.0, config.d_noise_m).map_err(|e| format!("d noise: {e}"))?;
    let v_noise = Normal::new(0.0, config.velocity_noise_mps).map_err(|e| format!("velocity noise: {e}"))?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let objects = scripted_objects(config, lanes, 1000.0, &mut rng);
    let steps = (config.duration_s / config.step_s).round() as usize;
    let mut set = IntentTrainingSet::default();
    set.samples.reserve(objects.len() * (steps + 1));
    set.labels.reserve(objects.len() * (steps + 1));
    for (s0, speed, lane, change) in &objects {
        let first = set.samples.len();
        for k in 0..=steps {
            let t = k as f64 * config.step_s;
            let (d_m, d_dot_mps) = ScriptedChange::lateral(lanes, *lane, change.as_ref(), t);
            set.samples.push(LaneSample {
                s_m: s0 + speed * t,
                d_m: d_m + d_noise.sample(&mut rng),
                s_dot_mps: speed + v_noise.sample(&mut rng),
                d_dot_mps: d_dot_mps + v_noise.sample(&mut rng),
            });
            set.labels.push(ScriptedChange::intent(change.as_ref(), t));
            set.truth_d_m.push(d_m);
            set.progress.push(ScriptedChange::progress(change.as_ref(), t));
        }
        set.sequences.push(first..set.samples.len());
    }
    Ok(set)
}
