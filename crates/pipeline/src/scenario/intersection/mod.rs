//! Intersection runs ("turning traffic, trajectory clustering"): the scenario's `intersection`
//! section ([`IntersectionSpec`]), the junction's geometry (twelve lane paths, one per approach and
//! manoeuvre, with the conflict table between them) and the report's intersection section. The
//! ego's go/yield rule is `behavior::crossing::decide`.
//!
//! The world, the learned clustering prediction and the planner stage are in
//! `intersection_world.rs`; the kind of run is `runtime::intersection`.
//!
//! Frame: the junction's centre is the map origin, one road runs east-west along x, the other
//! north-south along y, one lane per direction, right-hand traffic. A path is built for a vehicle
//! coming from the south (heading +y) and rotated for the other approaches. Before the stop line a
//! vehicle that will turn drifts `0.15 lane_width_m` towards the side it turns to (left turners
//! towards the centre line, right turners towards the kerb) over the last 25 m: the cue the
//! prediction can see before the vehicle enters the junction. A turn is a curve whose heading
//! follows a smoothstep in arc length (curvature zero at both ends, continuous in between, so no
//! lateral-acceleration step), scaled so that it joins the entry and exit lane centre lines.

use crate::scenario::{LoadedScenario, ScenarioError};
use common::checked::{NonNegative, Positive, Probability};
use common::geometry::{Pose2, Vec2};
use common::maps::MapLine;
use serde::{Deserialize, Serialize};

/// Where a vehicle comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Approach {
    /// From the north, heading south.
    North,
    /// From the east, heading west.
    East,
    /// From the south, heading north.
    South,
    /// From the west, heading east.
    West,
}

impl Approach {
    /// The four approaches in path-table order.
    pub const ALL: [Approach; 4] = [Approach::North, Approach::East, Approach::South, Approach::West];

    /// Rotation from the path frame (coming from the south) to this approach, radians.
    #[must_use]
    pub fn rotation_rad(self) -> f64 {
        match self {
            Approach::South => 0.0,
            Approach::East => std::f64::consts::FRAC_PI_2,
            Approach::North => std::f64::consts::PI,
            Approach::West => -std::f64::consts::FRAC_PI_2,
        }
    }

    fn index(self) -> usize {
        Approach::ALL.iter().position(|a| *a == self).unwrap_or(0)
    }
}

/// What a vehicle does at the junction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Turn {
    /// Turn left (crossing the oncoming lane).
    Left,
    /// Go straight through.
    Straight,
    /// Turn right.
    Right,
}

impl Turn {
    /// The three manoeuvres in path-table order.
    pub const ALL: [Turn; 3] = [Turn::Left, Turn::Straight, Turn::Right];
}

/// One of the twelve lane paths: an approach and a manoeuvre.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct PathKind {
    /// Where it comes from.
    pub approach: Approach,
    /// What it does.
    pub turn: Turn,
}

impl PathKind {
    /// Index into [`JunctionGeometry::paths`].
    #[must_use]
    pub fn index(self) -> usize {
        self.approach.index() * 3 + Turn::ALL.iter().position(|t| *t == self.turn).unwrap_or(0)
    }

    /// The leg it leaves the junction on (named by where that leg lies).
    #[must_use]
    pub fn exit(self) -> Approach {
        let order = [Approach::North, Approach::East, Approach::South, Approach::West];
        let from = self.approach.index();
        // Heading away from `from`: straight exits opposite, a left turn one leg clockwise further.
        let steps = match self.turn {
            Turn::Straight => 2,
            Turn::Left => 1,
            Turn::Right => 3,
        };
        order[(from + steps) % 4]
    }
}

/// The ego's approach, route and start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntersectionEgoSpec {
    /// Where the ego comes from.
    #[serde(default = "default_ego_approach")]
    pub approach: Approach,
    /// The manoeuvre of each crossing, cycled when there are more crossings than entries.
    #[serde(default = "default_routes")]
    pub routes: Vec<Turn>,
    /// Speed at the start of the approach (each crossing), m/s.
    #[serde(default = "default_ego_start_speed")]
    pub start_speed_mps: NonNegative,
}

impl Default for IntersectionEgoSpec {
    fn default() -> Self {
        Self { approach: default_ego_approach(), routes: default_routes(), start_speed_mps: default_ego_start_speed() }
    }
}

fn default_ego_approach() -> Approach {
    Approach::South
}
fn default_routes() -> Vec<Turn> {
    vec![Turn::Left, Turn::Straight, Turn::Right]
}
fn default_ego_start_speed() -> NonNegative {
    NonNegative::new(8.0).expect("a non-negative default")
}

/// Arrivals per minute on each approach.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ApproachRates {
    /// From the north, vehicles per minute.
    pub north: NonNegative,
    /// From the east, vehicles per minute.
    pub east: NonNegative,
    /// From the south (behind the ego), vehicles per minute.
    pub south: NonNegative,
    /// From the west, vehicles per minute.
    pub west: NonNegative,
}

impl ApproachRates {
    /// The rate of one approach, vehicles per minute.
    #[must_use]
    pub fn of(&self, approach: Approach) -> f64 {
        match approach {
            Approach::North => self.north.get(),
            Approach::East => self.east.get(),
            Approach::South => self.south.get(),
            Approach::West => self.west.get(),
        }
    }
}

impl Default for ApproachRates {
    fn default() -> Self {
        let rate = |v| NonNegative::new(v).expect("a non-negative default");
        Self { north: rate(4.0), east: rate(4.0), south: rate(2.0), west: rate(4.0) }
    }
}

/// The mix of manoeuvres of the other vehicles (probabilities summing to 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurnMix {
    /// Probability of a left turn.
    pub left: Probability,
    /// Probability of going straight.
    pub straight: Probability,
    /// Probability of a right turn.
    pub right: Probability,
}

impl Default for TurnMix {
    fn default() -> Self {
        let p = |v| Probability::new(v).expect("a probability");
        Self { left: p(0.25), straight: p(0.5), right: p(0.25) }
    }
}

/// An intersection run: the ego crosses a four-way junction `crossings` times among turning
/// traffic, deciding go or yield from predictions made by learned trajectory clusters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntersectionSpec {
    /// Length of each approach (and exit) leg from the junction's edge, metres.
    #[serde(default = "default_approach_length")]
    pub approach_length_m: Positive,
    /// Lane width, metres.
    #[serde(default = "default_lane_width")]
    pub lane_width_m: Positive,
    /// Kerb radius at the corners: the junction's half-size is `lane_width_m + corner_radius_m`, metres.
    #[serde(default = "default_corner_radius")]
    pub corner_radius_m: Positive,
    /// Speed limit on both roads, m/s.
    #[serde(default = "default_speed_limit")]
    pub speed_limit_mps: Positive,
    /// Lateral acceleration the speed profiles allow in the turns (ego and traffic), m/s^2.
    #[serde(default = "default_lateral_accel")]
    pub max_lateral_accel_mps2: Positive,
    /// The ego.
    #[serde(default)]
    pub ego: IntersectionEgoSpec,
    /// Crossings the ego must complete (the run ends after the last one).
    #[serde(default = "default_crossings")]
    pub crossings: usize,
    /// Arrivals per minute on each approach (a Poisson process with a minimum headway).
    #[serde(default)]
    pub arrivals_per_min: ApproachRates,
    /// Smallest time between two arrivals on one approach, seconds.
    #[serde(default = "default_min_headway")]
    pub min_headway_s: Positive,
    /// The manoeuvre mix of the other vehicles.
    #[serde(default)]
    pub mix: TurnMix,
    /// Lowest desired speed of the other vehicles, m/s.
    #[serde(default = "default_traffic_speed_min")]
    pub traffic_speed_min_mps: Positive,
    /// Highest desired speed of the other vehicles, m/s (capped at the speed limit).
    #[serde(default = "default_traffic_speed_max")]
    pub traffic_speed_max_mps: Positive,
    /// Simulated traffic (own seed stream, no ego) whose tracks train the clustering, seconds.
    #[serde(default = "default_training")]
    pub training_s: Positive,
    /// Clusters closer than this (average linkage) are merged, metres.
    #[serde(default = "default_merge_threshold")]
    pub merge_threshold_m: Positive,
    /// One-sigma point error of the online prototype matching, metres.
    #[serde(default = "default_matcher_sigma")]
    pub matcher_sigma_m: Positive,
    /// Horizon of the predicted trajectories, seconds.
    #[serde(default = "default_horizon")]
    pub prediction_horizon_s: Positive,
    /// A predicted object whose conflicting hypotheses have at least this total probability
    /// makes the ego yield.
    #[serde(default = "default_yield_probability")]
    pub yield_probability: Probability,
    /// Time added before and after the ego's crossing window, seconds.
    #[serde(default = "default_margin")]
    pub margin_s: NonNegative,
}

fn positive(value: f64) -> Positive {
    Positive::new(value).expect("a positive default")
}
fn default_approach_length() -> Positive {
    positive(60.0)
}
fn default_lane_width() -> Positive {
    positive(3.5)
}
fn default_corner_radius() -> Positive {
    positive(8.0)
}
fn default_speed_limit() -> Positive {
    positive(11.0)
}
fn default_lateral_accel() -> Positive {
    positive(2.0)
}
fn default_crossings() -> usize {
    3
}
fn default_min_headway() -> Positive {
    positive(2.5)
}
fn default_traffic_speed_min() -> Positive {
    positive(8.0)
}
fn default_traffic_speed_max() -> Positive {
    positive(11.0)
}
fn default_training() -> Positive {
    positive(900.0)
}
fn default_merge_threshold() -> Positive {
    positive(4.0)
}
fn default_matcher_sigma() -> Positive {
    positive(0.35)
}
fn default_horizon() -> Positive {
    positive(10.0)
}
fn default_yield_probability() -> Probability {
    Probability::new(0.05).expect("a probability")
}
fn default_margin() -> NonNegative {
    NonNegative::new(1.0).expect("a non-negative default")
}

/// The ego's route of crossing `index` (0-based), cycling through `routes`.
#[must_use]
pub fn route_of(spec: &IntersectionSpec, index: usize) -> PathKind {
    let turn = if spec.ego.routes.is_empty() { Turn::Straight } else { spec.ego.routes[index % spec.ego.routes.len()] };
    PathKind { approach: spec.ego.approach, turn }
}

/// The checks of an `intersection` section, each located at its field.
pub fn check(loaded: &LoadedScenario, text: &str, file: &str) -> Vec<ScenarioError> {
    let Some(spec) = &loaded.scenario.intersection else { return Vec::new() };
    let section = text.find("IntersectionSpec").or_else(|| text.find("intersection:")).unwrap_or(0);
    let mut errors = Vec::new();
    let mut error_at = |needle: &str, message: String| {
        let offset = text[section..].find(needle).map_or(section, |at| section + at);
        let before = &text[..offset];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        errors.push(ScenarioError { file: file.to_owned(), line, column, message });
    };
    if loaded.scenario.parking.is_some() {
        error_at("intersection", "a scenario is either a parking run or an intersection run, not both".into());
    }
    let mix = spec.mix.left.get() + spec.mix.straight.get() + spec.mix.right.get();
    if (mix - 1.0).abs() > 1e-6 {
        error_at("mix", format!("the manoeuvre probabilities left + straight + right sum to {mix}, not 1"));
    }
    let rates = spec.arrivals_per_min;
    if Approach::ALL.iter().all(|a| rates.of(*a) == 0.0) {
        error_at(
            "arrivals_per_min",
            "every approach has zero arrivals: there is no traffic to learn the clusters from".into(),
        );
    }
    for approach in Approach::ALL {
        let per_s = rates.of(approach) / 60.0;
        if per_s * spec.min_headway_s.get() >= 1.0 {
            error_at(
                "arrivals_per_min",
                format!(
                    "{approach:?}: {} vehicles per minute cannot arrive at least min_headway_s {} s apart",
                    rates.of(approach),
                    spec.min_headway_s.get()
                ),
            );
        }
    }
    if spec.crossings == 0 {
        error_at("crossings", "crossings must be at least 1".into());
    }
    if spec.ego.routes.is_empty() {
        error_at("routes", "the ego needs at least one route".into());
    }
    if spec.approach_length_m.get() < 40.0 {
        error_at("approach_length_m", format!("approach_length_m {} is below 40 m", spec.approach_length_m.get()));
    }
    if spec.traffic_speed_min_mps > spec.traffic_speed_max_mps {
        error_at("traffic_speed_min_mps", "traffic_speed_min_mps exceeds traffic_speed_max_mps".into());
    }
    let ego = loaded.scenario.ego;
    if spec.lane_width_m.get() < ego.width_m.get() + 0.5 {
        error_at(
            "lane_width_m",
            format!("lane_width_m {} leaves less than 0.5 m beside the ego", spec.lane_width_m.get()),
        );
    }
    if spec.training_s.get() > 36_000.0 {
        error_at("training_s", "training_s above 10 hours".into());
    }
    errors
}

/// Path sample spacing, metres.
const PATH_STEP_M: f64 = 0.2;
/// Length of the pre-positioning drift before the stop line, metres.
const PREPARE_M: f64 = 25.0;
/// Deceleration the speed profiles plan with ahead of a turn, m/s^2.
const PROFILE_DECEL_MPS2: f64 = 1.5;

/// One lane path through the junction, sampled about every 0.2 m.
#[derive(Debug, Clone, PartialEq)]
pub struct LanePath {
    /// Which path.
    pub kind: PathKind,
    /// Points on the path (about 0.2 m apart), map frame.
    pub points: Vec<Vec2>,
    /// Arc length at each point (along the chords), metres.
    pub s_m: Vec<f64>,
    /// Heading at each point, radians.
    pub heading_rad: Vec<f64>,
    /// Speed limit at each point (the road's limit, the turn's lateral-acceleration limit and the
    /// deceleration ahead of the turn), m/s.
    pub speed_limit_mps: Vec<f64>,
    /// Arc length of the stop line (the junction's edge), metres.
    pub stop_line_s_m: f64,
    /// Arc length where the path leaves the junction, metres.
    pub box_exit_s_m: f64,
}

impl LanePath {
    /// Total length, metres.
    #[must_use]
    pub fn length_m(&self) -> f64 {
        self.s_m.last().copied().unwrap_or(0.0)
    }

    fn locate(&self, s_m: f64) -> (usize, f64) {
        let s = s_m.clamp(0.0, self.length_m());
        let index = self.s_m.partition_point(|v| *v <= s).saturating_sub(1).min(self.points.len().saturating_sub(2));
        let span = self.s_m[index + 1] - self.s_m[index];
        let fraction = if span > 0.0 { ((s - self.s_m[index]) / span).clamp(0.0, 1.0) } else { 0.0 };
        (index, fraction)
    }

    /// The pose at arc length `s_m` (clamped to the path): a cubic Hermite segment between the
    /// two samples around it, with their exact headings as tangents.
    #[must_use]
    pub fn pose_at(&self, s_m: f64) -> Pose2 {
        let (i, u) = self.locate(s_m);
        let span = self.s_m[i + 1] - self.s_m[i];
        let (p0, p1) = (self.points[i], self.points[i + 1]);
        let direction = |h: f64| Vec2::new(h.cos(), h.sin());
        let (t0, t1) = (direction(self.heading_rad[i]) * span, direction(self.heading_rad[i + 1]) * span);
        let (u2, u3) = (u * u, u * u * u);
        let p =
            p0 * (2.0 * u3 - 3.0 * u2 + 1.0) + t0 * (u3 - 2.0 * u2 + u) + p1 * (-2.0 * u3 + 3.0 * u2) + t1 * (u3 - u2);
        let d = p0 * (6.0 * u2 - 6.0 * u)
            + t0 * (3.0 * u2 - 4.0 * u + 1.0)
            + p1 * (-6.0 * u2 + 6.0 * u)
            + t1 * (3.0 * u2 - 2.0 * u);
        let heading = if d.length_squared() > 0.0 { d.y.atan2(d.x) } else { self.heading_rad[i] };
        Pose2::new(p.x, p.y, heading)
    }

    /// The speed limit at `s_m`, m/s.
    #[must_use]
    pub fn speed_limit_at(&self, s_m: f64) -> f64 {
        let (i, f) = self.locate(s_m);
        self.speed_limit_mps[i] + (self.speed_limit_mps[i + 1] - self.speed_limit_mps[i]) * f
    }

    /// The arc length of the point of the path between `from_m` and `to_m` closest to `point`,
    /// and the distance to it, metres.
    #[must_use]
    pub fn project(&self, point: Vec2, from_m: f64, to_m: f64) -> (f64, f64) {
        let (start, _) = self.locate(from_m);
        let (end, _) = self.locate(to_m);
        let mut best = (from_m, f64::INFINITY);
        for i in start..=(end + 1).min(self.points.len() - 1) {
            let distance = self.points[i].distance(point);
            if distance < best.1 {
                best = (self.s_m[i], distance);
            }
        }
        best
    }
}

/// The junction: its size and the twelve lane paths with their conflicts.
#[derive(Debug, Clone, PartialEq)]
pub struct JunctionGeometry {
    /// Half the side of the junction box (centre to stop line), metres.
    pub half_size_m: f64,
    /// Lane width, metres.
    pub lane_width_m: f64,
    /// The paths, indexed by [`PathKind::index`].
    pub paths: Vec<LanePath>,
    /// `conflicts[i][j]`: paths `i` and `j` come within 2.6 m of each other between their stop
    /// lines and 10 m past the junction (paths of one approach never conflict: they queue).
    pub conflicts: Vec<Vec<bool>>,
}

/// Heading fraction of a turn at arc fraction `u` (smoothstep).
fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// The unit turn (length 1, entry along +x from the origin) turning `angle_rad`: its points at
/// `steps + 1` equally spaced arc fractions.
fn unit_turn(angle_rad: f64, steps: usize) -> Vec<Vec2> {
    let mut points = Vec::with_capacity(steps + 1);
    let mut p = Vec2::ZERO;
    points.push(p);
    let du = 1.0 / steps as f64;
    for k in 0..steps {
        // Midpoint rule on the heading.
        let heading = angle_rad * smoothstep((k as f64 + 0.5) * du);
        p += Vec2::new(heading.cos(), heading.sin()) * du;
        points.push(p);
    }
    points
}

impl JunctionGeometry {
    /// The geometry of a scenario's junction.
    #[must_use]
    pub fn new(spec: &IntersectionSpec) -> Self {
        let lane_width_m = spec.lane_width_m.get();
        let half_size_m = lane_width_m + spec.corner_radius_m.get();
        let mut paths = Vec::with_capacity(12);
        for approach in Approach::ALL {
            for turn in Turn::ALL {
                paths.push(build_path(PathKind { approach, turn }, spec, half_size_m));
            }
        }
        let mut conflicts = vec![vec![false; paths.len()]; paths.len()];
        for i in 0..paths.len() {
            for j in (i + 1)..paths.len() {
                if paths[i].kind.approach == paths[j].kind.approach {
                    continue;
                }
                let zone = |p: &LanePath| {
                    p.points
                        .iter()
                        .zip(&p.s_m)
                        .filter(|(_, s)| **s >= p.stop_line_s_m && **s <= p.box_exit_s_m + 10.0)
                        .map(|(q, _)| *q)
                        .collect::<Vec<_>>()
                };
                let (a, b) = (zone(&paths[i]), zone(&paths[j]));
                let close = a.iter().any(|p| b.iter().any(|q| p.distance(*q) < 2.6));
                conflicts[i][j] = close;
                conflicts[j][i] = close;
            }
        }
        Self { half_size_m, lane_width_m, paths, conflicts }
    }

    /// The path of a kind.
    #[must_use]
    pub fn path(&self, kind: PathKind) -> &LanePath {
        &self.paths[kind.index()]
    }

    /// The junction as map lines for the recording and the report, for approaches
    /// `approach_length_m` long: the kerbs as one closed outline (the kerb of each approach, its
    /// corner arc and the kerb of the road it turns into, the four joined across the roads' far
    /// ends), split in two halves that are the first and the last line (drawn as boundaries),
    /// and between them the centre line of each road up to its stop line.
    #[must_use]
    pub fn outline(&self, approach_length_m: f64) -> Vec<MapLine> {
        const ARC_STEPS: usize = 16;
        let w = self.lane_width_m;
        let half = self.half_size_m;
        let radius_m = (half - w).max(0.0);
        let far = half + approach_length_m;
        // In the frame of the approach from the south (see `build_path`): its right kerb up to
        // the junction, the corner arc around (half, -half), the lower kerb of the eastern road.
        let mut kerb = vec![Vec2::new(w, -far), Vec2::new(w, -half)];
        for k in 1..ARC_STEPS {
            let angle = std::f64::consts::PI - std::f64::consts::FRAC_PI_2 * k as f64 / ARC_STEPS as f64;
            kerb.push(Vec2::new(half, -half) + Vec2::new(angle.cos(), angle.sin()) * radius_m);
        }
        kerb.push(Vec2::new(half, -w));
        kerb.push(Vec2::new(far, -w));
        let divider = [Vec2::new(0.0, -far), Vec2::new(0.0, -half)];
        // A quarter turn counter-clockwise maps one approach's corner onto the next one's.
        let turn = |p: Vec2, quarters: usize| (0..quarters).fold(p, |q, _| Vec2::new(-q.y, q.x));
        let corner = |quarters: usize| kerb.iter().map(|p| turn(*p, quarters)).collect::<Vec<_>>();
        let mut first = corner(0);
        first.extend(corner(1));
        let mut last = corner(2);
        last.extend(corner(3));
        if let Some(start) = first.first() {
            last.push(*start);
        }
        let mut lines = vec![MapLine { points: first, edge: true }];
        for quarters in 0..4 {
            lines.push(MapLine { points: divider.iter().map(|p| turn(*p, quarters)).collect(), edge: false });
        }
        lines.push(MapLine { points: last, edge: true });
        lines
    }
}

fn build_path(kind: PathKind, spec: &IntersectionSpec, half_size_m: f64) -> LanePath {
    let w = spec.lane_width_m.get();
    let length = spec.approach_length_m.get();
    let drift_m = 0.15
        * w
        * match kind.turn {
            Turn::Left => -1.0,
            Turn::Straight => 0.0,
            Turn::Right => 1.0,
        };
    let prepare_m = PREPARE_M.min(0.5 * length);
    let north = std::f64::consts::FRAC_PI_2;
    // In the frame of a vehicle coming from the south: x to the right, heading +y. Every point
    // lies exactly on the smooth curve, with its exact heading (the path is interpolated between
    // them by cubic Hermite segments, so positions are smooth to well below a millimetre).
    let mut local: Vec<(Vec2, f64)> = Vec::new();
    let entry_y = -half_size_m - length;
    let approach_steps = (length / PATH_STEP_M).ceil() as usize;
    for k in 0..approach_steps {
        let y = entry_y + length * k as f64 / approach_steps as f64;
        let u = (y - (-half_size_m - prepare_m)) / prepare_m;
        let slope = if (0.0..=1.0).contains(&u) { drift_m * 6.0 * u * (1.0 - u) / prepare_m } else { 0.0 };
        local.push((Vec2::new(0.5 * w + drift_m * smoothstep(u), y), 1f64.atan2(slope)));
    }
    let start = Vec2::new(0.5 * w + drift_m, -half_size_m);
    let exit_end = half_size_m + length;
    match kind.turn {
        Turn::Straight => {
            let steps = ((exit_end + half_size_m) / PATH_STEP_M).ceil() as usize;
            for k in 0..=steps {
                let y = -half_size_m + (exit_end + half_size_m) * k as f64 / steps as f64;
                local.push((Vec2::new(start.x, y), north));
            }
        }
        Turn::Left | Turn::Right => {
            const SUBSTEPS: usize = 64;
            let left = kind.turn == Turn::Left;
            // Distance from the curve's start to the corner of the entry and exit centre lines.
            let corner_m = if left { half_size_m + 0.5 * w } else { half_size_m - 0.5 * w };
            let angle = if left { std::f64::consts::FRAC_PI_2 } else { -std::f64::consts::FRAC_PI_2 };
            // Entry along +x: the corner lies at (corner distance, 0), which for a quarter turn
            // is the end's x; the unit curve's end fixes the scale.
            let unit_end = unit_turn(angle, 8192).last().copied().unwrap_or(Vec2::X);
            let curve_length_m = corner_m / unit_end.x.max(1e-9);
            let steps = (curve_length_m / PATH_STEP_M).ceil() as usize;
            let fine = unit_turn(angle, steps * SUBSTEPS);
            // Rotate the unit curve (entry +x) into the local frame (entry +y): +90 degrees.
            for k in 0..=steps {
                let q = fine[k * SUBSTEPS] * curve_length_m;
                let heading = north + angle * smoothstep(k as f64 / steps as f64);
                local.push((start + Vec2::new(-q.y, q.x), heading));
            }
            let (end, _) = *local.last().expect("the curve has points");
            let (direction, heading) = if left { (Vec2::new(-1.0, 0.0), std::f64::consts::PI) } else { (Vec2::X, 0.0) };
            let remaining_m = exit_end - end.x.abs();
            let exit_steps = (remaining_m / PATH_STEP_M).ceil().max(1.0) as usize;
            for k in 1..=exit_steps {
                local.push((end + direction * (remaining_m * k as f64 / exit_steps as f64), heading));
            }
        }
    }
    let rotation_rad = kind.approach.rotation_rad();
    let rotation = common::geometry::Transform2::new(Vec2::ZERO, rotation_rad);
    let points: Vec<Vec2> = local.iter().map(|(p, _)| rotation.rotate(*p)).collect();
    let headings: Vec<f64> = local.iter().map(|(_, h)| common::units::angle_diff(h + rotation_rad, 0.0)).collect();
    finish_path(kind, points, headings, spec, half_size_m)
}

fn finish_path(
    kind: PathKind,
    points: Vec<Vec2>,
    heading_rad: Vec<f64>,
    spec: &IntersectionSpec,
    half_size_m: f64,
) -> LanePath {
    let mut s_m = Vec::with_capacity(points.len());
    let mut total = 0.0;
    for (i, p) in points.iter().enumerate() {
        if i > 0 {
            total += points[i - 1].distance(*p);
        }
        s_m.push(total);
    }
    let n = points.len();
    let curvature: Vec<f64> = (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            if b > a && s_m[b] > s_m[a] {
                common::units::angle_diff(heading_rad[b], heading_rad[a]).abs() / (s_m[b] - s_m[a])
            } else {
                0.0
            }
        })
        .collect();
    let lateral = spec.max_lateral_accel_mps2.get();
    let limit = spec.speed_limit_mps.get();
    let mut speed_limit_mps: Vec<f64> =
        curvature.iter().map(|k| if *k > 1e-6 { limit.min((lateral / k).sqrt()) } else { limit }).collect();
    for i in (0..n.saturating_sub(1)).rev() {
        let reachable = (speed_limit_mps[i + 1].powi(2) + 2.0 * PROFILE_DECEL_MPS2 * (s_m[i + 1] - s_m[i])).sqrt();
        speed_limit_mps[i] = speed_limit_mps[i].min(reachable);
    }
    let inside = |p: Vec2| p.x.abs() <= half_size_m + 1e-9 && p.y.abs() <= half_size_m + 1e-9;
    let stop_line_s_m = points.iter().position(|p| inside(*p)).map_or(0.0, |i| s_m[i]);
    let box_exit_s_m = (0..n).rev().find(|i| inside(points[*i])).map_or(stop_line_s_m, |i| s_m[i]);
    LanePath { kind, points, s_m, heading_rad, speed_limit_mps, stop_line_s_m, box_exit_s_m }
}

#[cfg(test)]
mod tests;
