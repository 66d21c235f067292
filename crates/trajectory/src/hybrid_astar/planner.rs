//! The Hybrid A* planner for one grid: the collision checker and the cached holonomic heuristic,
//! the motion primitives, the analytic Reeds-Shepp / Dubins expansion and the search itself.
//!
//! Read next: [`crate::collision`] and [`crate::reeds_shepp`].

use super::heuristic::{Inflation, turn_extra_m};
use super::{Direction, Goal, HybridAStarConfig, HybridAStarError, HybridPath, HybridPlan, PathPose};
use crate::collision::{CollisionChecker, Footprint, footprint_collides};
use crate::grid_search::{Cell, IncrementalField};
use crate::reeds_shepp::CurvePath;
use crate::{dubins, reeds_shepp};
use common::geometry::Pose2;
use common::maps::OccupancyGrid;
use common::messages::{Health, Trajectory};
use common::motion::arc_sin_cos;
use common::scan::CellState;
use common::time::Stamp;
use common::units::wrap_angle;
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};
use std::f64::consts::TAU;
use std::hash::{BuildHasherDefault, Hasher};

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
    /// True while the pose overlaps an obstacle within the start slack (the way out of a start
    /// that did, see [`HybridAStarConfig::start_slack_m`]).
    escaping: bool,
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

/// The search's nodes, the best node per cell key (and whether it is closed), and the queue.
struct OpenSet {
    nodes: Vec<Node>,
    slots: HashMap<u64, Slot, BuildHasherDefault<KeyHasher>>,
    heap: BinaryHeap<Queued>,
}

impl OpenSet {
    fn new(
        start: Pose2,
        start_h: f64,
        start_key: u64,
        weight: f64,
        direction: Option<Direction>,
        escaping: bool,
    ) -> Self {
        let nodes = vec![Node {
            pose: start,
            g: 0.0,
            h: start_h,
            exact: false,
            parent: u32::MAX,
            steer_rad: 0.0,
            direction,
            key: start_key,
            escaping,
        }];
        let mut slots: HashMap<u64, Slot, BuildHasherDefault<KeyHasher>> = HashMap::default();
        slots.insert(start_key, Slot { g: 0.0, node: 0, closed: false });
        let mut heap = BinaryHeap::new();
        heap.push(Queued { f: weight * start_h, node: 0 });
        Self { nodes, slots, heap }
    }

    /// A popped node: `None` when it is stale (closed, or its cell has a better node) or when it
    /// was re-queued because its exact heuristic (`non_holonomic`) is larger; else it is closed
    /// and returned as it was queued.
    fn settle(&mut self, index: u32, weight: f64, non_holonomic: impl Fn(&Pose2) -> f64) -> Option<Node> {
        let node = self.nodes[index as usize];
        let slot = self.slots.get(&node.key).copied().expect("queued nodes have slots");
        if slot.closed || slot.node != index {
            return None;
        }
        if !node.exact {
            let full = node.h.max(non_holonomic(&node.pose));
            self.nodes[index as usize].exact = true;
            self.nodes[index as usize].h = full;
            if full > node.h + 1e-9 {
                self.heap.push(Queued { f: node.g + weight * full, node: index });
                return None;
            }
        }
        if let Some(closed) = self.slots.get_mut(&node.key) {
            closed.closed = true;
        }
        Some(node)
    }

    /// Adds a node, makes it its cell's best and queues it.
    fn push(&mut self, node: Node, weight: f64) {
        let new_index = u32::try_from(self.nodes.len()).expect("fewer than 2^32 nodes");
        let (g, h, key) = (node.g, node.h, node.key);
        self.nodes.push(node);
        self.slots.insert(key, Slot { g, node: new_index, closed: false });
        self.heap.push(Queued { f: g + weight * h, node: new_index });
    }
}

/// The planner for one grid: holds the collision checker and the holonomic-heuristic cache.
#[derive(Debug, Clone)]
pub struct HybridAStar {
    pub(super) config: HybridAStarConfig,
    /// What collision checks see: occupied cells, and unknown ones when they are blocked.
    pub(super) grid: OccupancyGrid,
    pub(super) checker: CollisionChecker,
    steer_angles_rad: Vec<f64>,
    /// The holonomic distance field towards the cached goal cell, repaired as cells change.
    pub(super) holonomic: Option<IncrementalField>,
    /// Every cell's state, row-major (only `Free` and `Occupied` for a planner built from a grid).
    pub(super) states: Vec<CellState>,
    /// How many cells are `Unknown`.
    pub(super) unknown_count: usize,
    /// Cells the holonomic field's deferred repair expanded during the last plan.
    pub(super) last_heuristic_repairs: usize,
    /// The cells no collision-free pose has its rear axle in (within the footprint's rear-axle
    /// clearance of an occupied cell), blocked for the heuristic (see `heuristic.rs`).
    pub(super) inflation: Inflation,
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
        let states = grid.cells().iter().map(|&o| if o { CellState::Occupied } else { CellState::Free }).collect();
        let inflation = Inflation::new(&grid, config.vehicle.footprint().reference_clearance_m());
        Ok(Self {
            config,
            grid,
            checker,
            steer_angles_rad,
            holonomic: None,
            states,
            unknown_count: 0,
            last_heuristic_repairs: 0,
            inflation,
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &HybridAStarConfig {
        &self.config
    }

    /// The grid planned on: the occupancy the collision checks see (for a planner built from
    /// a tri-state map, the occupied cells and, when [`UnknownCells::Blocked`](super::UnknownCells),
    /// the unknown ones).
    #[must_use]
    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }

    /// The goal cell whose holonomic distance field is cached, if any (reused by the next plan
    /// to a goal in the same cell).
    #[must_use]
    pub fn cached_heuristic_goal(&self) -> Option<Cell> {
        self.holonomic.as_ref().map(IncrementalField::goal)
    }

    /// The footprint collision checker.
    #[must_use]
    pub fn checker(&self) -> &CollisionChecker {
        &self.checker
    }

    /// The holonomic heuristic for a goal cell, computed from scratch once per goal cell (and
    /// repaired by [`HybridAStar::update_cells`]).
    pub(super) fn holonomic_for(&mut self, goal_cell: Cell) -> Result<(), HybridAStarError> {
        let blocked = || {
            let center = self.grid.cell_center(goal_cell.0, goal_cell.1);
            HybridAStarError::GoalInCollision(center.x, center.y)
        };
        if self.heuristic_factor(goal_cell.1 * self.grid.columns() + goal_cell.0).is_infinite() {
            return Err(blocked());
        }
        if self.holonomic.as_ref().is_none_or(|field| field.goal() != goal_cell) {
            let costs: Vec<f64> = (0..self.states.len()).map(|index| self.heuristic_factor(index)).collect();
            let (columns, rows) = (self.grid.columns(), self.grid.rows());
            let field = IncrementalField::new(columns, rows, &costs, goal_cell, self.grid.cell_size_m())
                .map_err(|_| blocked())?;
            self.holonomic = Some(field);
        }
        Ok(())
    }

    /// The holonomic cost factor of a cell (by row-major index): 1 free, infinity occupied, the
    /// configured factor unknown.
    pub(super) fn cost_factor(&self, index: usize) -> f64 {
        match self.states[index] {
            CellState::Free => 1.0,
            CellState::Occupied => f64::INFINITY,
            CellState::Unknown => self.config.unknown_cells.cost_factor(),
        }
    }

    /// The holonomic heuristic's cost factor of a cell: [`Self::cost_factor`], or infinity where
    /// no collision-free pose has its rear axle (see `heuristic.rs`).
    pub(super) fn heuristic_factor(&self, index: usize) -> f64 {
        if self.inflation.is_inflated(index) { f64::INFINITY } else { self.cost_factor(index) }
    }

    /// The extra cost per metre (before the reverse penalty) of driving over an unknown cell,
    /// 0 when there are none or they are blocked.
    pub(super) fn unknown_extra_per_m(&self) -> f64 {
        match self.config.unknown_cells {
            super::UnknownCells::Traversable { cost_factor } if self.unknown_count > 0 => cost_factor - 1.0,
            _ => 0.0,
        }
    }

    /// True when the rear axle at `pose` is over an unknown cell.
    pub(super) fn over_unknown(&self, pose: &Pose2) -> bool {
        self.grid
            .cell_of(pose.position())
            .is_some_and(|(c, r)| self.states[r * self.grid.columns() + c] == CellState::Unknown)
    }

    fn key_of(&self, pose: &Pose2) -> Option<u64> {
        let (column, row) = self.grid.cell_of(pose.position())?;
        let bins = self.config.heading_bins;
        let bin = ((pose.heading_rad.rem_euclid(TAU) / TAU * bins as f64) as usize).min(bins - 1);
        let cell = match self.config.state_cell_m {
            None => row * self.grid.columns() + column,
            Some(cell_m) => {
                // Position cells of `cell_m` over the grid's extent (the pose is inside it).
                let offset = pose.position() - self.grid.origin();
                let columns = (self.grid.size_m().x / cell_m).ceil() as usize + 1;
                let (c, r) = ((offset.x / cell_m) as usize, (offset.y / cell_m) as usize);
                r * columns + c
            }
        };
        Some((cell * bins + bin) as u64)
    }

    pub(super) fn sample_step_m(&self) -> f64 {
        self.config.sample_step_m.min(self.grid.cell_size_m())
    }

    /// The collision samples along one primitive (each a piece of `step_m / pieces`).
    fn pieces_per_step(&self) -> f64 {
        (self.config.step_m / self.sample_step_m()).ceil().max(1.0)
    }

    /// Drives one primitive from `pose`, calling `visit` at every sample; false if `visit` is.
    /// `visit` gets each sample with the sine and cosine of its heading.
    fn drive(
        &self,
        pose: &Pose2,
        steer_rad: f64,
        direction: Direction,
        mut visit: impl FnMut(&Pose2, f64, f64) -> bool,
    ) -> bool {
        let pieces = self.pieces_per_step();
        let piece_m = direction.sign() * self.config.step_m / pieces;
        let curvature = steer_rad.tan() / self.config.vehicle.wheelbase_m;
        let mut current = *pose;
        let (mut sin, mut cos) = pose.heading_rad.sin_cos();
        for _ in 0..pieces as usize {
            (current, sin, cos) = arc_sin_cos(&current, sin, cos, piece_m, curvature);
            if !visit(&current, sin, cos) {
                return false;
            }
        }
        true
    }

    /// Search cost of an analytic path, driven after a move in `previous` direction (without the
    /// extra for unknown cells, which is added once the chosen path is sampled).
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

    /// Tries a collision-free analytic connection from `node` to the goal; its cost includes the
    /// extra for the distance driven over unknown cells. `distance_m`, the holonomic field's
    /// distance at the node, rules out unchecked the candidates too short to be free (see
    /// [`Self::shortest_free_length_m`]).
    fn analytic_expansion(&self, node: &Node, goal: &Goal, distance_m: f64) -> Option<(CurvePath, f64)> {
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
        let extra_per_m = self.unknown_extra_per_m();
        let reverse_penalty = self.config.reverse_penalty;
        let shortest_free_m = self.shortest_free_length_m(distance_m);
        options.into_iter().take(self.config.analytic_candidates).find_map(|(cost, path)| {
            if path.length_m() < shortest_free_m {
                return None;
            }
            let mut extra = 0.0;
            let free = path.sample(&node.pose, step, |pose, piece_m, _| {
                if extra_per_m > 0.0 && self.over_unknown(pose) {
                    let penalty = if piece_m < 0.0 { reverse_penalty } else { 1.0 };
                    extra += extra_per_m * penalty * piece_m.abs();
                }
                self.checker.is_free(pose)
            });
            free.then_some((path, if extra_per_m > 0.0 { cost + extra } else { cost }))
        })
    }

    /// A length no collision-free path from a pose whose holonomic distance is `distance_m` can
    /// be shorter than, metres. The rear axle of a free pose is never in a cell the field blocks,
    /// so a free path runs through cells the field counts; the field's 8-connected distance
    /// between cell centres exceeds the Euclidean length of such a path by at most the factor
    /// `1 / cos(22.5 deg)` plus a cell diagonal at each end, and over unknown cells it charges up
    /// to their cost factor per metre. Dividing all that out (with a cell of slack either
    /// side) leaves a bound that rules out only candidates that would have collided, except in a
    /// contrived case (a free path slipping diagonally between two blocked cells, a corner the
    /// field does not cut), where it only delays the analytic shortcut: a skipped candidate is
    /// never admitted unchecked. 0 when nothing can be said.
    fn shortest_free_length_m(&self, distance_m: f64) -> f64 {
        if !distance_m.is_finite() {
            return 0.0;
        }
        let factor = 1.0 + self.unknown_extra_per_m();
        let octile_stretch = 1.0 / (std::f64::consts::PI / 8.0).cos();
        let ends_m = 2.0 * std::f64::consts::SQRT_2 * self.grid.cell_size_m();
        // A further cell of slack on each side for the rounding of the field's sums.
        ((distance_m / factor - ends_m) / octile_stretch - 2.0 * self.grid.cell_size_m()).max(0.0)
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
        if !self.checker.is_free(start) && !self.is_free_within_slack(start) {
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
        self.plan_from(start, None, goal)
    }

    /// Plans from a car already moving in `start_direction`: a first move in the other direction
    /// pays `switch_penalty_m` (a car rolling forward does not reverse for free). `None` is
    /// [`HybridAStar::plan`], a car at rest.
    pub fn plan_from(
        &mut self,
        start: &Pose2,
        start_direction: Option<Direction>,
        goal: &Goal,
    ) -> Result<HybridPlan, HybridAStarError> {
        let goal_cell = self.validate_request(start, goal)?;
        let start = Pose2::new(start.x_m, start.y_m, start.heading_rad);
        let goal = Goal { position: goal.position, heading_rad: goal.heading_rad.map(wrap_angle) };
        self.holonomic_for(goal_cell)?;
        let mut holonomic = self.holonomic.take().expect("computed just above");
        if let Some(start_cell) = self.grid.cell_of(start.position()) {
            // The search asks about the cells around the start first: repair those first.
            holonomic.set_focus(start_cell);
        }
        let repaired_before = holonomic.repaired_cells();
        let plan = self.search(&start, start_direction, &goal, &mut holonomic);
        self.last_heuristic_repairs = holonomic.repaired_cells() - repaired_before;
        self.holonomic = Some(holonomic);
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

    /// The search proper, on a validated request with its holonomic distance field (repaired
    /// on demand where the search looks, when cells have changed since the last plan).
    fn search(
        &self,
        start: &Pose2,
        direction: Option<Direction>,
        goal: &Goal,
        holonomic: &mut IncrementalField,
    ) -> HybridPlan {
        let (start, goal) = (*start, *goal);
        let radius_m = self.config.vehicle.min_turning_radius_m();
        let reverse_penalty = self.config.reverse_penalty;
        let slack_cells = (self.config.start_slack_m / self.grid.cell_size_m()).ceil() as usize;
        let mut holonomic_at = |pose: &Pose2, escaping: bool| {
            let Some(mut cell) = self.grid.cell_of(pose.position()) else { return (f64::INFINITY, f64::INFINITY) };
            let mut distance_m = holonomic.distance_repaired(cell);
            if escaping && !distance_m.is_finite() {
                // A pose inside the slack may have its rear axle in a cell the heuristic blocks
                // (that reasoning holds for collision-free poses only): use the nearest cell
                // within the slack that it does not.
                (cell, distance_m) = nearest_open_cell(holonomic, cell, slack_cells + 1);
            }
            if !distance_m.is_finite() {
                return (distance_m, distance_m);
            }
            // A goal heading is the Reeds-Shepp part's to price: near such a goal the way in is
            // not the way the field descends (a car backs into a slot it faces away from).
            let turn_m = if goal.heading_rad.is_some() {
                0.0
            } else {
                turn_extra_m(holonomic, cell, distance_m, pose.heading_rad, radius_m, reverse_penalty)
            };
            (distance_m, distance_m + turn_m)
        };
        let weight = self.config.heuristic_weight;
        let escaping = !self.checker.is_free(&start);
        let (_, start_h) = holonomic_at(&start, escaping);
        if start_h.is_infinite() {
            return HybridPlan { path: None, expansions: 0 };
        }
        let start_key = self.key_of(&start).expect("the start is inside the grid");
        let mut open = OpenSet::new(start, start_h, start_key, weight, direction, escaping);
        let mut expansions = 0;
        let mut since_attempt = usize::MAX / 2;
        while let Some(Queued { node: index, .. }) = open.heap.pop() {
            let Some(node) = open.settle(index, weight, |pose| self.non_holonomic_m(pose, &goal)) else { continue };
            expansions += 1;
            since_attempt += 1;
            let (distance_here, holonomic_here) = holonomic_at(&node.pose, node.escaping);
            let interval = (holonomic_here / self.config.analytic_range_m).ceil().max(1.0) as usize;
            if since_attempt >= interval && !node.escaping {
                since_attempt = 0;
                if let Some((curve, curve_cost)) = self.analytic_expansion(&node, &goal, distance_here) {
                    let path = self.reconstruct(&open.nodes, index, &curve, node.g + curve_cost);
                    return HybridPlan { path: Some(path), expansions };
                }
            }
            if expansions >= self.config.max_expansions {
                break;
            }
            self.expand(&mut open, &node, index, &mut holonomic_at);
        }
        HybridPlan { path: None, expansions }
    }

    /// Queues the successors of `node` (one primitive per direction and steering angle) that are
    /// collision-free, reach a cell that is not closed, improve on its cost and can reach the goal.
    fn expand(
        &self,
        open: &mut OpenSet,
        node: &Node,
        index: u32,
        holonomic_at: &mut impl FnMut(&Pose2, bool) -> (f64, f64),
    ) {
        let directions: &[Direction] =
            if self.config.allow_reverse { &[Direction::Forward, Direction::Reverse] } else { &[Direction::Forward] };
        let extra_per_m = self.unknown_extra_per_m();
        let mut samples: Vec<(Pose2, f64, f64)> = Vec::with_capacity(self.pieces_per_step() as usize);
        for &direction in directions {
            for &steer_rad in &self.steer_angles_rad {
                // The poses first: a primitive that ends in a closed state (or off the grid) is
                // dropped before its collision checks, the bulk of an expansion's work. Every
                // test below only drops a primitive, and each is a pure function of the
                // primitive, so their order does not change the search.
                samples.clear();
                self.drive(&node.pose, steer_rad, direction, |pose, sin, cos| {
                    samples.push((*pose, sin, cos));
                    true
                });
                let Some(&(end, end_sin, end_cos)) = samples.last() else { continue };
                let Some(key) = self.key_of(&end) else { continue };
                let existing = open.slots.get(&key).copied();
                if existing.is_some_and(|s| s.closed) {
                    continue;
                }
                // The cost next (grid lookups only: a dropped primitive's count is never used),
                // so a primitive that improves on nothing skips its collision checks too.
                let unknown_samples = if extra_per_m > 0.0 {
                    samples.iter().filter(|(pose, _, _)| self.over_unknown(pose)).count()
                } else {
                    0
                };
                let mut g = node.g + self.step_cost(node, steer_rad, direction);
                if unknown_samples > 0 {
                    g += self.unknown_step_cost(direction, unknown_samples);
                }
                if existing.is_some_and(|s| s.g <= g) {
                    continue;
                }
                // Most primitives that collide do so at their end (they start from a free pose):
                // that one check first, outside an escape (where a colliding end may still do).
                if !node.escaping && !self.checker.is_free_with(&end, end_sin, end_cos) {
                    continue;
                }
                let mut end_free = true;
                let free = samples.iter().all(|(pose, sin, cos)| {
                    end_free = self.checker.is_free_with(pose, *sin, *cos);
                    end_free || (node.escaping && self.is_free_within_slack(pose))
                });
                if !free || (!end_free && g > self.escape_cost_limit()) {
                    continue;
                }
                let (_, h) = holonomic_at(&end, !end_free);
                if h.is_infinite() {
                    continue;
                }
                let child = Node {
                    pose: end,
                    g,
                    h,
                    exact: false,
                    parent: index,
                    steer_rad,
                    direction: Some(direction),
                    key,
                    escaping: !end_free,
                };
                open.push(child, self.config.heuristic_weight);
            }
        }
    }

    /// The cost of one primitive from `node`: its length (times the reverse penalty), the
    /// steering, the steering change and a direction switch.
    fn step_cost(&self, node: &Node, steer_rad: f64, direction: Direction) -> f64 {
        let c = &self.config;
        let mut cost = c.step_m * if direction == Direction::Reverse { c.reverse_penalty } else { 1.0 };
        cost += c.steer_penalty_per_rad * steer_rad.abs() * c.step_m;
        // Not from the start: its steering is unknown (a start direction only adds the switch).
        if node.parent != u32::MAX {
            cost += c.steer_change_penalty_m_per_rad * (steer_rad - node.steer_rad).abs();
        }
        if node.direction.is_some_and(|d| d != direction) {
            cost += c.switch_penalty_m;
        }
        cost
    }

    /// The extra cost of a primitive with `samples` of its collision samples over unknown cells
    /// (each sample stands for one piece of the primitive).
    fn unknown_step_cost(&self, direction: Direction, samples: usize) -> f64 {
        let c = &self.config;
        let pieces = self.pieces_per_step();
        let penalty = if direction == Direction::Reverse { c.reverse_penalty } else { 1.0 };
        self.unknown_extra_per_m() * penalty * c.step_m / pieces * samples as f64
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
        // The poses driven from escaping nodes, of which the last that overlaps ends the escape.
        let mut escape_candidates = usize::from(nodes[chain[0] as usize].escaping);
        for pair in chain.windows(2) {
            let parent = &nodes[pair[0] as usize];
            let child = &nodes[pair[1] as usize];
            if parent.escaping {
                escape_candidates = poses.len() + self.pieces_per_step() as usize;
            }
            let direction = child.direction.expect("every node but the start has a direction");
            let curvature_1pm = child.steer_rad.tan() / self.config.vehicle.wheelbase_m;
            self.drive(&parent.pose, child.steer_rad, direction, |pose, _, _| {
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
        let escape_poses = poses[..escape_candidates.min(poses.len())]
            .iter()
            .rposition(|p| !self.checker.is_free(&p.pose))
            .map_or(0, |last| last + 1);
        HybridPath { poses, length_m, cost, escape_poses }
    }

    /// True when the footprint shrunk by [`HybridAStarConfig::start_slack_m`] on every side is
    /// free at `pose` (false without a slack: the whole footprint is then the only test).
    pub(super) fn is_free_within_slack(&self, pose: &Pose2) -> bool {
        let slack_m = self.config.start_slack_m;
        if slack_m <= 0.0 {
            return false;
        }
        let whole = self.config.vehicle.footprint();
        let shrunk = Footprint {
            front_m: whole.front_m - slack_m,
            rear_m: whole.rear_m - slack_m,
            width_m: whole.width_m - 2.0 * slack_m,
        };
        pose.is_finite() && !footprint_collides(&self.grid, &shrunk.at(pose))
    }

    /// The most a path may cost while it is still escaping a start within the slack: about a car
    /// length in reverse and one change of direction.
    fn escape_cost_limit(&self) -> f64 {
        self.config.vehicle.length_m * self.config.reverse_penalty + self.config.switch_penalty_m
    }
}

/// The cell within `reach` cells (a square ring search, nearest ring first) of `cell` with the
/// smallest finite distance, and that distance; `cell` and infinity when there is none.
fn nearest_open_cell(field: &mut IncrementalField, cell: Cell, reach: usize) -> (Cell, f64) {
    let mut best = (cell, f64::INFINITY);
    for ring in 1..=reach {
        for dr in -(ring as isize)..=ring as isize {
            for dc in -(ring as isize)..=ring as isize {
                if dc.unsigned_abs().max(dr.unsigned_abs()) != ring {
                    continue;
                }
                if let (Some(c), Some(r)) = (cell.0.checked_add_signed(dc), cell.1.checked_add_signed(dr)) {
                    let distance_m = field.distance_repaired((c, r));
                    if distance_m < best.1 {
                        best = ((c, r), distance_m);
                    }
                }
            }
        }
        if best.1.is_finite() {
            break;
        }
    }
    best
}
