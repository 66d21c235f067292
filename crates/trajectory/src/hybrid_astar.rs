//! Hybrid A*: search over (x, y, heading) cells that remember the continuous pose that reached
//! them (Dolgov, Thrun, Montemerlo and Diebel, "Path planning for autonomous vehicles in unknown
//! semi-structured environments", IJRR 2010).
//!
//! - Successors: the kinematic bicycle ([`common::motion::arc`]) driven `step_m` forward and, when
//!   allowed, in reverse, at `steer_samples` steering angles in [-max, max].
//! - Collision: the footprint is checked at every `sample_step_m` along every primitive and every
//!   analytic expansion ([`crate::collision`]).
//! - Heuristic: the maximum of the obstacle-free Reeds-Shepp (or Dubins, without reverse) length
//!   and the holonomic-with-obstacles distance from an 8-connected Dijkstra from the goal cell,
//!   which is cached per goal cell and reused across plans. The non-holonomic part is evaluated
//!   lazily: nodes are queued with the cheap holonomic value and re-queued once when popped if
//!   the full value is larger.
//! - Analytic expansion: a collision-free Reeds-Shepp (or Dubins) connection to the goal is tried
//!   as nodes are popped, more often as they get closer to the goal.
//! - Cost: distance, times `reverse_penalty` in reverse, plus penalties for direction switches,
//!   steering and steering changes (all in [`HybridAStarConfig`]).
//!
//! The search resolution in x and y is the grid's cell size. The result is a sequence of poses
//! at most `sample_step_m` apart, each reached from its predecessor by one constant-curvature
//! piece, with its driving direction; [`HybridPath::to_trajectory`] stamps it for the pipeline.

use crate::collision::{CollisionChecker, Footprint};
use crate::grid_search::{Cell, Connectivity, distance_field};
use crate::reeds_shepp::CurvePath;
use crate::{dubins, reeds_shepp};
use common::geometry::{Pose2, Vec2};
use common::maps::OccupancyGrid;
use common::messages::{Health, Trajectory, TrajectoryPoint};
use common::motion::arc;
use common::time::{Duration, Stamp};
use common::units::{angle_diff, wrap_angle};
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};
use std::f64::consts::TAU;
use std::hash::{BuildHasherDefault, Hasher};

/// The vehicle: kinematic bicycle about the rear axle with a rectangular body.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleConfig {
    /// Distance between the axles, metres.
    pub wheelbase_m: f64,
    /// Body length, metres.
    pub length_m: f64,
    /// Distance from the rear axle to the rear bumper, metres.
    pub rear_overhang_m: f64,
    /// Body width, metres.
    pub width_m: f64,
    /// Largest steering angle of the front wheels, radians.
    pub max_steer_rad: f64,
}

impl Default for VehicleConfig {
    /// The reference demo's car: wheelbase 3.0 m, 4.3 m long (3.3 m ahead of the rear axle,
    /// 1.0 m behind), 2.0 m wide, 0.6 rad maximum steering.
    fn default() -> Self {
        Self { wheelbase_m: 3.0, length_m: 4.3, rear_overhang_m: 1.0, width_m: 2.0, max_steer_rad: 0.6 }
    }
}

impl VehicleConfig {
    /// The footprint about the rear axle.
    #[must_use]
    pub fn footprint(&self) -> Footprint {
        Footprint { front_m: self.length_m - self.rear_overhang_m, rear_m: self.rear_overhang_m, width_m: self.width_m }
    }

    /// Curvature at full steering lock, 1/m.
    #[must_use]
    pub fn max_curvature_1pm(&self) -> f64 {
        self.max_steer_rad.tan() / self.wheelbase_m
    }

    /// Turning radius of the rear axle at full lock, metres.
    #[must_use]
    pub fn min_turning_radius_m(&self) -> f64 {
        1.0 / self.max_curvature_1pm()
    }
}

/// Every parameter of the search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HybridAStarConfig {
    /// The vehicle.
    pub vehicle: VehicleConfig,
    /// Number of heading cells in a full turn (24 is 15 degrees).
    pub heading_bins: usize,
    /// Number of steering angles per direction, evenly spaced in [-max, max] (at least 2; an odd
    /// count includes straight ahead).
    pub steer_samples: usize,
    /// Length of one motion primitive, metres (more than a cell diagonal, so that successors
    /// leave their parent's cell).
    pub step_m: f64,
    /// Spacing of the collision checks along primitives and analytic expansions, and of the
    /// output poses, metres (capped at the cell size).
    pub sample_step_m: f64,
    /// Whether the vehicle may reverse (Reeds-Shepp) or only drive forward (Dubins).
    pub allow_reverse: bool,
    /// Multiplier on the distance driven in reverse (>= 1).
    pub reverse_penalty: f64,
    /// Cost added per change of driving direction, metres.
    pub switch_penalty_m: f64,
    /// Cost per metre driven per radian of steering.
    pub steer_penalty_per_rad: f64,
    /// Cost per radian of steering change between consecutive primitives, metres.
    pub steer_change_penalty_m_per_rad: f64,
    /// Weight on the heuristic (1 keeps it admissible for the distance part; larger is greedier
    /// and faster).
    pub heuristic_weight: f64,
    /// Analytic expansion is tried on every popped node whose holonomic distance to the goal is
    /// below this, and on every `ceil(distance / analytic_range_m)`-th popped node beyond, metres.
    pub analytic_range_m: f64,
    /// How many of the cheapest analytic candidates are collision-checked per attempt.
    pub analytic_candidates: usize,
    /// The search gives up (no path) after this many expansions.
    pub max_expansions: usize,
}

impl Default for HybridAStarConfig {
    /// The reference demo's settings (2 m cells): 15 degree headings, 3 m primitives.
    fn default() -> Self {
        Self {
            vehicle: VehicleConfig::default(),
            heading_bins: 24,
            steer_samples: 5,
            step_m: 3.0,
            sample_step_m: 0.5,
            allow_reverse: true,
            reverse_penalty: 2.0,
            switch_penalty_m: 10.0,
            steer_penalty_per_rad: 0.5,
            steer_change_penalty_m_per_rad: 1.0,
            heuristic_weight: 1.5,
            analytic_range_m: 10.0,
            analytic_candidates: 4,
            max_expansions: 200_000,
        }
    }
}

impl HybridAStarConfig {
    /// Checks every parameter; the error names the first bad one.
    pub fn validate(&self) -> Result<(), HybridAStarError> {
        let bad = |what: &str| Err(HybridAStarError::InvalidConfig(what.to_owned()));
        let v = &self.vehicle;
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if !positive(v.wheelbase_m) {
            return bad("wheelbase_m must be positive and finite");
        }
        if !(positive(v.length_m) && v.rear_overhang_m.is_finite() && v.rear_overhang_m >= 0.0)
            || v.rear_overhang_m >= v.length_m
        {
            return bad("length_m must be positive and larger than rear_overhang_m >= 0");
        }
        if !positive(v.width_m) {
            return bad("width_m must be positive and finite");
        }
        if !(v.max_steer_rad > 0.0 && v.max_steer_rad < 1.5) {
            return bad("max_steer_rad must be in (0, 1.5)");
        }
        if !(2..=4096).contains(&self.heading_bins) {
            return bad("heading_bins must be in 2..=4096");
        }
        if !(2..=64).contains(&self.steer_samples) {
            return bad("steer_samples must be in 2..=64");
        }
        if !positive(self.step_m) || !positive(self.sample_step_m) {
            return bad("step_m and sample_step_m must be positive and finite");
        }
        if !(self.reverse_penalty.is_finite() && self.reverse_penalty >= 1.0) {
            return bad("reverse_penalty must be finite and >= 1");
        }
        let non_negative = |x: f64| x.is_finite() && x >= 0.0;
        if !(non_negative(self.switch_penalty_m)
            && non_negative(self.steer_penalty_per_rad)
            && non_negative(self.steer_change_penalty_m_per_rad))
        {
            return bad("penalties must be finite and >= 0");
        }
        if !(self.heuristic_weight.is_finite() && self.heuristic_weight >= 1.0) {
            return bad("heuristic_weight must be finite and >= 1");
        }
        if !positive(self.analytic_range_m) || self.analytic_candidates == 0 {
            return bad("analytic_range_m must be positive and analytic_candidates at least 1");
        }
        Ok(())
    }
}

/// Why a plan could not be attempted (no path is not an error: see [`HybridPlan`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HybridAStarError {
    /// A configuration parameter is out of range.
    #[error("invalid Hybrid A* configuration: {0}")]
    InvalidConfig(String),
    /// The start or goal has a NaN or infinite component.
    #[error("the {0} is not finite")]
    NotFinite(&'static str),
    /// The start pose is outside the grid.
    #[error("the start ({0:.3}, {1:.3}) is outside the grid")]
    StartOutside(f64, f64),
    /// The goal is outside the grid.
    #[error("the goal ({0:.3}, {1:.3}) is outside the grid")]
    GoalOutside(f64, f64),
    /// The vehicle at the start pose overlaps an obstacle or leaves the grid.
    #[error("the vehicle at the start ({0:.3}, {1:.3}) overlaps an obstacle or the grid border")]
    StartInCollision(f64, f64),
    /// The vehicle at the goal pose overlaps an obstacle or leaves the grid.
    #[error("the vehicle at the goal ({0:.3}, {1:.3}) overlaps an obstacle or the grid border")]
    GoalInCollision(f64, f64),
}

/// The goal: a position and, optionally, a heading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Goal {
    /// Rear-axle position to reach, metres.
    pub position: Vec2,
    /// Heading to arrive with, radians; `None` accepts any heading.
    pub heading_rad: Option<f64>,
}

impl Goal {
    /// A goal pose.
    #[must_use]
    pub fn pose(pose: Pose2) -> Self {
        Self { position: pose.position(), heading_rad: Some(pose.heading_rad) }
    }

    /// A goal position with any heading.
    #[must_use]
    pub fn position(x_m: f64, y_m: f64) -> Self {
        Self { position: Vec2::new(x_m, y_m), heading_rad: None }
    }
}

/// Driving direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Direction {
    /// Driving forward.
    Forward,
    /// Driving in reverse.
    Reverse,
}

impl Direction {
    /// +1 forward, -1 in reverse.
    #[must_use]
    pub fn sign(self) -> f64 {
        match self {
            Direction::Forward => 1.0,
            Direction::Reverse => -1.0,
        }
    }

    fn of_length(length_m: f64) -> Self {
        if length_m < 0.0 { Direction::Reverse } else { Direction::Forward }
    }
}

/// One pose of a planned path.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PathPose {
    /// Rear-axle pose.
    pub pose: Pose2,
    /// Direction driven to reach this pose (for the first pose: the direction of the first move).
    pub direction: Direction,
    /// Curvature of the piece that reached this pose, 1/m (positive turns left).
    pub curvature_1pm: f64,
}

/// A planned path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HybridPath {
    /// Poses from the start to the goal, at most `sample_step_m` apart.
    pub poses: Vec<PathPose>,
    /// Driven length, metres.
    pub length_m: f64,
    /// Search cost of the path (distance plus penalties).
    pub cost: f64,
}

impl HybridPath {
    /// Number of changes of driving direction.
    #[must_use]
    pub fn direction_switches(&self) -> usize {
        self.poses.windows(2).filter(|w| w[0].direction != w[1].direction).count()
    }

    /// The path as trajectory points at a constant `speed_mps` (negative in reverse), stamped
    /// from `start` by the distance driven. A non-positive or non-finite speed is replaced by
    /// 1 m/s and reported as degraded health.
    #[must_use]
    pub fn to_trajectory(&self, start: Stamp, speed_mps: f64) -> Trajectory {
        let (speed_mps, health) = if speed_mps.is_finite() && speed_mps > 0.0 {
            (speed_mps, Health::Nominal)
        } else {
            (1.0, Health::degraded(format!("speed {speed_mps} m/s is not positive; used 1 m/s")))
        };
        let mut distance_m = 0.0;
        let mut points = Vec::with_capacity(self.poses.len());
        for (i, p) in self.poses.iter().enumerate() {
            if i > 0 {
                distance_m += p.pose.position().distance(self.poses[i - 1].pose.position());
            }
            let direction = self.poses.get(i + 1).map_or(p.direction, |next| next.direction);
            points.push(TrajectoryPoint {
                stamp: start + Duration::from_secs_f64(distance_m / speed_mps),
                x_m: p.pose.x_m,
                y_m: p.pose.y_m,
                heading_rad: p.pose.heading_rad,
                speed_mps: direction.sign() * speed_mps,
                accel_mps2: 0.0,
                curvature_1pm: self.poses.get(i + 1).map_or(p.curvature_1pm, |next| next.curvature_1pm),
            });
        }
        Trajectory { stamp: start, points, health }
    }
}

/// The result of one plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HybridPlan {
    /// The path, or `None` when the search found none (goal unreachable or expansion limit).
    pub path: Option<HybridPath>,
    /// Nodes expanded.
    pub expansions: usize,
}

/// True when `to` is reached from `from` by one constant-curvature piece with |curvature| at most
/// `max_curvature_1pm` (plus a small tolerance) and length at most `max_length_m`, in either
/// direction. This is the "one primitive" property the tests check on every planned path.
#[must_use]
pub fn is_single_primitive(from: &Pose2, to: &Pose2, max_curvature_1pm: f64, max_length_m: f64) -> bool {
    let chord = to.position() - from.position();
    let chord_m = chord.length();
    let turn = angle_diff(to.heading_rad, from.heading_rad);
    if chord_m < 1e-9 {
        return turn.abs() < 1e-9;
    }
    let mid_heading = from.heading_rad + 0.5 * turn;
    let forward = chord.dot(Vec2::new(mid_heading.cos(), mid_heading.sin())) > 0.0;
    let unsigned_m = if turn.abs() < 1e-9 { chord_m } else { chord_m * (0.5 * turn) / (0.5 * turn).sin() };
    let length_m = if forward { unsigned_m } else { -unsigned_m };
    let curvature = turn / length_m;
    let end = arc(from, length_m, curvature);
    let matches =
        end.position().distance(to.position()) < 1e-6 && angle_diff(end.heading_rad, to.heading_rad).abs() < 1e-6;
    matches && curvature.abs() <= max_curvature_1pm * (1.0 + 1e-6) + 1e-9 && unsigned_m <= max_length_m * (1.0 + 1e-6)
}

/// A fast hasher for the packed integer cell keys.
#[derive(Default)]
struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(8) ^ u64::from(b)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        }
    }
    fn write_u64(&mut self, value: u64) {
        self.0 = (value ^ (value >> 29)).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (value >> 32);
    }
}

#[derive(Debug, Clone, Copy)]
struct Node {
    pose: Pose2,
    g: f64,
    /// The heuristic value the node was queued with.
    h: f64,
    /// True once the non-holonomic part has been included in `h`.
    exact: bool,
    parent: u32,
    steer_rad: f64,
    direction: Option<Direction>,
    key: u64,
}

#[derive(Debug, Clone, Copy)]
struct Slot {
    g: f64,
    node: u32,
    closed: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Queued {
    f: f64,
    node: u32,
}

impl Eq for Queued {}

impl Ord for Queued {
    fn cmp(&self, other: &Self) -> Ordering {
        other.f.total_cmp(&self.f).then_with(|| other.node.cmp(&self.node))
    }
}

impl PartialOrd for Queued {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// The planner for one grid: holds the collision checker and the holonomic-heuristic cache.
#[derive(Debug, Clone)]
pub struct HybridAStar {
    config: HybridAStarConfig,
    grid: OccupancyGrid,
    checker: CollisionChecker,
    steer_angles_rad: Vec<f64>,
    holonomic: Option<(Cell, Vec<f64>)>,
}

impl HybridAStar {
    /// A planner for `grid`; fails on an invalid configuration (including a primitive longer than
    /// 10000 collision samples on this grid).
    pub fn new(config: HybridAStarConfig, grid: OccupancyGrid) -> Result<Self, HybridAStarError> {
        config.validate()?;
        let sample_step_m = config.sample_step_m.min(grid.cell_size_m());
        if config.step_m / sample_step_m > 10_000.0 {
            return Err(HybridAStarError::InvalidConfig(format!(
                "step_m {} is more than 10000 collision samples of {sample_step_m} m",
                config.step_m
            )));
        }
        let checker = CollisionChecker::new(&grid, config.vehicle.footprint());
        let n = config.steer_samples;
        let max = config.vehicle.max_steer_rad;
        let steer_angles_rad = (0..n).map(|i| -max + 2.0 * max * i as f64 / (n - 1) as f64).collect();
        Ok(Self { config, grid, checker, steer_angles_rad, holonomic: None })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &HybridAStarConfig {
        &self.config
    }

    /// The grid planned on.
    #[must_use]
    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }

    /// The goal cell whose holonomic distance field is cached, if any (reused by the next plan
    /// to a goal in the same cell).
    #[must_use]
    pub fn cached_heuristic_goal(&self) -> Option<Cell> {
        self.holonomic.as_ref().map(|(cell, _)| *cell)
    }

    /// The footprint collision checker.
    #[must_use]
    pub fn checker(&self) -> &CollisionChecker {
        &self.checker
    }

    /// The holonomic heuristic for a goal cell, computed once per goal cell.
    fn holonomic_for(&mut self, goal_cell: Cell) -> Result<(), HybridAStarError> {
        if self.holonomic.as_ref().is_none_or(|(cell, _)| *cell != goal_cell) {
            let field = distance_field(&self.grid, goal_cell, Connectivity::Eight).map_err(|_| {
                let center = self.grid.cell_center(goal_cell.0, goal_cell.1);
                HybridAStarError::GoalInCollision(center.x, center.y)
            })?;
            self.holonomic = Some((goal_cell, field));
        }
        Ok(())
    }

    fn key_of(&self, pose: &Pose2) -> Option<u64> {
        let (column, row) = self.grid.cell_of(pose.position())?;
        let bins = self.config.heading_bins;
        let bin = ((pose.heading_rad.rem_euclid(TAU) / TAU * bins as f64) as usize).min(bins - 1);
        Some(((row * self.grid.columns() + column) * bins + bin) as u64)
    }

    fn sample_step_m(&self) -> f64 {
        self.config.sample_step_m.min(self.grid.cell_size_m())
    }

    /// Drives one primitive from `pose`, calling `visit` at every sample; false if `visit` is.
    fn drive(&self, pose: &Pose2, steer_rad: f64, direction: Direction, mut visit: impl FnMut(&Pose2) -> bool) -> bool {
        let pieces = (self.config.step_m / self.sample_step_m()).ceil().max(1.0);
        let piece_m = direction.sign() * self.config.step_m / pieces;
        let curvature = steer_rad.tan() / self.config.vehicle.wheelbase_m;
        let mut current = *pose;
        for _ in 0..pieces as usize {
            current = arc(&current, piece_m, curvature);
            if !visit(&current) {
                return false;
            }
        }
        true
    }

    /// Search cost of an analytic path, driven after a move in `previous` direction.
    fn curve_cost(&self, path: &CurvePath, previous: Option<Direction>) -> f64 {
        let c = &self.config;
        let mut cost = 0.0;
        let mut direction = previous;
        for segment in &path.segments {
            let here = Direction::of_length(segment.length_m);
            let length = segment.length_m.abs();
            cost += if here == Direction::Reverse { c.reverse_penalty * length } else { length };
            if segment.kind != reeds_shepp::SegmentKind::Straight {
                cost += c.steer_penalty_per_rad * c.vehicle.max_steer_rad * length;
            }
            if direction.is_some_and(|d| d != here) {
                cost += c.switch_penalty_m;
            }
            direction = Some(here);
        }
        cost
    }

    fn analytic_targets(&self, pose: &Pose2, goal: &Goal) -> Vec<Pose2> {
        match goal.heading_rad {
            Some(heading) => vec![Pose2::new(goal.position.x, goal.position.y, heading)],
            None => {
                let toward = goal.position - pose.position();
                let bearing = if toward.length() > 1e-9 { toward.y.atan2(toward.x) } else { pose.heading_rad };
                let mut targets = vec![Pose2::new(goal.position.x, goal.position.y, bearing)];
                if self.config.allow_reverse {
                    targets.push(Pose2::new(goal.position.x, goal.position.y, bearing + std::f64::consts::PI));
                }
                targets
            }
        }
    }

    /// Tries a collision-free analytic connection from `node` to the goal.
    fn analytic_expansion(&self, node: &Node, goal: &Goal) -> Option<(CurvePath, f64)> {
        let radius_m = self.config.vehicle.min_turning_radius_m();
        let mut options: Vec<(f64, CurvePath)> = Vec::new();
        for target in self.analytic_targets(&node.pose, goal) {
            let found = if self.config.allow_reverse {
                reeds_shepp::candidates(&node.pose, &target, radius_m)
            } else {
                dubins::candidates(&node.pose, &target, radius_m)
            };
            options.extend(found.into_iter().map(|p| (self.curve_cost(&p, node.direction), p)));
        }
        options.sort_by(|a, b| a.0.total_cmp(&b.0));
        let step = self.sample_step_m();
        options.into_iter().take(self.config.analytic_candidates).find_map(|(cost, path)| {
            path.sample(&node.pose, step, |pose, _, _| self.checker.is_free(pose)).then_some((path, cost))
        })
    }

    fn non_holonomic_m(&self, pose: &Pose2, goal: &Goal) -> f64 {
        let Some(heading) = goal.heading_rad else { return 0.0 };
        let target = Pose2::new(goal.position.x, goal.position.y, heading);
        let radius_m = self.config.vehicle.min_turning_radius_m();
        if self.config.allow_reverse {
            reeds_shepp::distance_m(pose, &target, radius_m)
        } else {
            dubins::distance_m(pose, &target, radius_m)
        }
    }

    fn validate_request(&self, start: &Pose2, goal: &Goal) -> Result<Cell, HybridAStarError> {
        if !start.is_finite() {
            return Err(HybridAStarError::NotFinite("start"));
        }
        if !goal.position.is_finite() || goal.heading_rad.is_some_and(|h| !h.is_finite()) {
            return Err(HybridAStarError::NotFinite("goal"));
        }
        if self.grid.cell_of(start.position()).is_none() {
            return Err(HybridAStarError::StartOutside(start.x_m, start.y_m));
        }
        let Some(goal_cell) = self.grid.cell_of(goal.position) else {
            return Err(HybridAStarError::GoalOutside(goal.position.x, goal.position.y));
        };
        if !self.checker.is_free(start) {
            return Err(HybridAStarError::StartInCollision(start.x_m, start.y_m));
        }
        let goal_free = match goal.heading_rad {
            Some(heading) => self.checker.is_free(&Pose2::new(goal.position.x, goal.position.y, heading)),
            None => !self.grid.is_occupied(goal_cell.0, goal_cell.1),
        };
        if !goal_free {
            return Err(HybridAStarError::GoalInCollision(goal.position.x, goal.position.y));
        }
        Ok(goal_cell)
    }

    /// Plans from `start` to `goal`. `Ok` with `path: None` when no path exists (or the expansion
    /// limit is reached); `Err` for a non-finite, outside or colliding start or goal.
    pub fn plan(&mut self, start: &Pose2, goal: &Goal) -> Result<HybridPlan, HybridAStarError> {
        let goal_cell = self.validate_request(start, goal)?;
        let start = Pose2::new(start.x_m, start.y_m, start.heading_rad);
        let goal = Goal { position: goal.position, heading_rad: goal.heading_rad.map(wrap_angle) };
        self.holonomic_for(goal_cell)?;
        let (cached_cell, holonomic) = self.holonomic.take().expect("computed just above");
        let plan = self.search(&start, &goal, &holonomic);
        self.holonomic = Some((cached_cell, holonomic));
        Ok(plan)
    }

    /// The stage-style call for the pipeline: plans from `start` to `goal` and returns the path
    /// as a constant-speed [`Trajectory`] stamped from `stamp`. Never fails: a bad request or no
    /// path gives an empty trajectory with degraded health naming the reason.
    pub fn plan_trajectory(&mut self, stamp: Stamp, start: &Pose2, goal: &Goal, speed_mps: f64) -> Trajectory {
        let failed = |reason: String| Trajectory { stamp, points: Vec::new(), health: Health::degraded(reason) };
        match self.plan(start, goal) {
            Ok(HybridPlan { path: Some(path), .. }) => path.to_trajectory(stamp, speed_mps),
            Ok(HybridPlan { path: None, expansions }) => {
                failed(format!("Hybrid A* found no path after {expansions} expansions"))
            }
            Err(error) => failed(error.to_string()),
        }
    }

    /// The search proper, on a validated request with its holonomic distance field.
    fn search(&self, start: &Pose2, goal: &Goal, holonomic: &[f64]) -> HybridPlan {
        let (start, goal) = (*start, *goal);
        let columns = self.grid.columns();
        let holonomic_at = |pose: &Pose2| {
            self.grid.cell_of(pose.position()).map_or(f64::INFINITY, |(c, r)| holonomic[r * columns + c])
        };
        let weight = self.config.heuristic_weight;
        let start_h = holonomic_at(&start);
        if start_h.is_infinite() {
            return HybridPlan { path: None, expansions: 0 };
        }
        let start_key = self.key_of(&start).expect("the start is inside the grid");
        let mut nodes = vec![Node {
            pose: start,
            g: 0.0,
            h: start_h,
            exact: false,
            parent: u32::MAX,
            steer_rad: 0.0,
            direction: None,
            key: start_key,
        }];
        let mut slots: HashMap<u64, Slot, BuildHasherDefault<KeyHasher>> = HashMap::default();
        slots.insert(start_key, Slot { g: 0.0, node: 0, closed: false });
        let mut heap = BinaryHeap::new();
        heap.push(Queued { f: weight * start_h, node: 0 });
        let mut expansions = 0;
        let mut since_attempt = usize::MAX / 2;
        let directions: &[Direction] =
            if self.config.allow_reverse { &[Direction::Forward, Direction::Reverse] } else { &[Direction::Forward] };
        let c = self.config;
        while let Some(Queued { node: index, .. }) = heap.pop() {
            let node = nodes[index as usize];
            let slot = slots.get(&node.key).copied().expect("queued nodes have slots");
            if slot.closed || slot.node != index {
                continue;
            }
            if !node.exact {
                let full = node.h.max(self.non_holonomic_m(&node.pose, &goal));
                nodes[index as usize].exact = true;
                nodes[index as usize].h = full;
                if full > node.h + 1e-9 {
                    heap.push(Queued { f: node.g + weight * full, node: index });
                    continue;
                }
            }
            if let Some(closed) = slots.get_mut(&node.key) {
                closed.closed = true;
            }
            expansions += 1;
            since_attempt += 1;
            let holonomic_here = holonomic_at(&node.pose);
            let interval = (holonomic_here / c.analytic_range_m).ceil().max(1.0) as usize;
            if since_attempt >= interval {
                since_attempt = 0;
                if let Some((curve, curve_cost)) = self.analytic_expansion(&node, &goal) {
                    let path = self.reconstruct(&nodes, index, &curve, node.g + curve_cost);
                    return HybridPlan { path: Some(path), expansions };
                }
            }
            if expansions >= c.max_expansions {
                break;
            }
            for &direction in directions {
                for &steer_rad in &self.steer_angles_rad {
                    let mut end = node.pose;
                    let free = self.drive(&node.pose, steer_rad, direction, |pose| {
                        end = *pose;
                        self.checker.is_free(pose)
                    });
                    if !free {
                        continue;
                    }
                    let Some(key) = self.key_of(&end) else { continue };
                    let existing = slots.get(&key).copied();
                    if existing.is_some_and(|s| s.closed) {
                        continue;
                    }
                    let mut cost = c.step_m * if direction == Direction::Reverse { c.reverse_penalty } else { 1.0 };
                    cost += c.steer_penalty_per_rad * steer_rad.abs() * c.step_m;
                    if node.direction.is_some() {
                        cost += c.steer_change_penalty_m_per_rad * (steer_rad - node.steer_rad).abs();
                    }
                    if node.direction.is_some_and(|d| d != direction) {
                        cost += c.switch_penalty_m;
                    }
                    let g = node.g + cost;
                    if existing.is_some_and(|s| s.g <= g) {
                        continue;
                    }
                    let h = holonomic_at(&end);
                    if h.is_infinite() {
                        continue;
                    }
                    let new_index = u32::try_from(nodes.len()).expect("fewer than 2^32 nodes");
                    nodes.push(Node {
                        pose: end,
                        g,
                        h,
                        exact: false,
                        parent: index,
                        steer_rad,
                        direction: Some(direction),
                        key,
                    });
                    slots.insert(key, Slot { g, node: new_index, closed: false });
                    heap.push(Queued { f: g + weight * h, node: new_index });
                }
            }
        }
        HybridPlan { path: None, expansions }
    }

    /// Rebuilds the sampled path from the start through `last` and the analytic `curve`.
    fn reconstruct(&self, nodes: &[Node], last: u32, curve: &CurvePath, cost: f64) -> HybridPath {
        let mut chain = Vec::new();
        let mut at = last;
        while at != u32::MAX {
            chain.push(at);
            at = nodes[at as usize].parent;
        }
        chain.reverse();
        let start = nodes[chain[0] as usize].pose;
        let mut poses = vec![PathPose { pose: start, direction: Direction::Forward, curvature_1pm: 0.0 }];
        let mut length_m = 0.0;
        for pair in chain.windows(2) {
            let parent = &nodes[pair[0] as usize];
            let child = &nodes[pair[1] as usize];
            let direction = child.direction.expect("every node but the start has a direction");
            let curvature_1pm = child.steer_rad.tan() / self.config.vehicle.wheelbase_m;
            self.drive(&parent.pose, child.steer_rad, direction, |pose| {
                poses.push(PathPose { pose: *pose, direction, curvature_1pm });
                true
            });
            length_m += self.config.step_m;
        }
        let from = poses.last().map_or(start, |p| p.pose);
        curve.sample(&from, self.sample_step_m(), |pose, piece_m, curvature_1pm| {
            poses.push(PathPose { pose: *pose, direction: Direction::of_length(piece_m), curvature_1pm });
            length_m += piece_m.abs();
            true
        });
        if let Some(first_move) = poses.get(1).copied() {
            poses[0].direction = first_move.direction;
            poses[0].curvature_1pm = first_move.curvature_1pm;
        }
        HybridPath { poses, length_m, cost }
    }
}
