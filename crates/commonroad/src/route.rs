//! A route through the lanelet network: from the lanelet under a planning problem's initial
//! state to a goal lanelet, shortest by length through successors, with lane changes to
//! same-direction neighbours allowed at a cost; and the route's reference line (the chain's
//! centre lines) with the road edges available in the driving direction at every point.
//!
//! Pure graph work on the data model ([`Lanelet`], [`PlanningProblem`]); no planner types.
//! Read next: the tests at the end and `tests/route.rs`.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

use crate::model::{GoalPosition, Lanelet, PlanningProblem, Shape};

/// What a lane change costs in the route search, metres of equivalent driving.
pub const LANE_CHANGE_COST_M: f64 = 20.0;

/// Why no route could be found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RouteError {
    /// There are no lanelets.
    #[error("the lanelet network is empty")]
    EmptyNetwork,
    /// The initial position lies on no lanelet.
    #[error("the start ({x_m}, {y_m}) lies on no lanelet", x_m = position_m[0], y_m = position_m[1])]
    StartNotOnLanelet {
        /// The initial position.
        position_m: [f64; 2],
    },
    /// A lanelet reference (a successor, a neighbour, a goal lanelet) names no lanelet.
    #[error("lanelet {id} is referred to but does not exist")]
    UnknownLanelet {
        /// The missing id.
        id: u64,
    },
    /// No goal lanelet can be reached from the start.
    #[error("no goal lanelet ({goals:?}) can be reached from lanelet {start} through successors and lane changes")]
    GoalUnreachable {
        /// The start lanelet.
        start: u64,
        /// The goal lanelets.
        goals: Vec<u64>,
    },
}

/// How the route enters a lanelet of its chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Entry {
    /// The first lanelet: the initial state is on it.
    Start,
    /// From the previous lanelet's end, as its successor.
    Successor,
    /// A lane change to the previous lanelet's left neighbour.
    LaneChangeLeft,
    /// A lane change to the previous lanelet's right neighbour.
    LaneChangeRight,
}

/// One step of a route: a lanelet and how it is entered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RouteStep {
    /// The lanelet.
    pub lanelet_id: u64,
    /// How the route gets onto it.
    pub entry: Entry,
}

/// A point of a route's reference line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferencePoint {
    /// The point (on a chain lanelet's centre line).
    pub position_m: [f64; 2],
    /// Distance along the reference line from its first point.
    pub arc_length_m: f64,
    /// The lanelet whose centre line the point is on.
    pub lanelet_id: u64,
    /// Distance to the own lane's left bound.
    pub lane_left_m: f64,
    /// Distance to the own lane's right bound.
    pub lane_right_m: f64,
    /// Distance to the left road edge in the driving direction: the left bound of the outermost
    /// same-direction left neighbour (the own left bound when there is none).
    pub road_left_m: f64,
    /// Distance to the right road edge: the right bound of the outermost same-direction right
    /// neighbour.
    pub road_right_m: f64,
}

/// A route from a start lanelet to a goal lanelet.
#[derive(Debug, Clone, PartialEq)]
pub struct Route<'a> {
    lanelets: &'a [Lanelet],
    index: HashMap<u64, usize>,
    /// The reference chain: the lanelets in driving order, lane changes as their own steps.
    pub steps: Vec<RouteStep>,
    /// The search cost: lanelet lengths plus [`LANE_CHANGE_COST_M`] per lane change.
    pub cost_m: f64,
}

/// The length of a polyline.
#[must_use]
pub fn polyline_length_m(points: &[[f64; 2]]) -> f64 {
    points.windows(2).map(|pair| distance_m(pair[0], pair[1])).sum()
}

fn distance_m(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Distance from `point` to the segment `a`-`b`.
fn segment_distance_m(point: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let length_sq = dx * dx + dy * dy;
    let t = if length_sq > 0.0 {
        (((point[0] - a[0]) * dx + (point[1] - a[1]) * dy) / length_sq).clamp(0.0, 1.0)
    } else {
        0.0
    };
    distance_m(point, [a[0] + t * dx, a[1] + t * dy])
}

/// Distance from `point` to a polyline (infinite for an empty one).
#[must_use]
pub fn polyline_distance_m(point: [f64; 2], line: &[[f64; 2]]) -> f64 {
    match line {
        [] => f64::INFINITY,
        [only] => distance_m(point, *only),
        _ => line.windows(2).map(|pair| segment_distance_m(point, pair[0], pair[1])).fold(f64::INFINITY, f64::min),
    }
}

/// The lanelet's outline: the left bound, then the right bound backwards.
fn outline(lanelet: &Lanelet) -> Vec<[f64; 2]> {
    lanelet.left_bound.iter().chain(lanelet.right_bound.iter().rev()).copied().collect()
}

/// Whether `point` is inside the polygon (even-odd rule) or within 1 mm of its edge.
fn polygon_contains(polygon: &[[f64; 2]], point: [f64; 2]) -> bool {
    if polygon.len() < 3 {
        return false;
    }
    let mut inside = false;
    let mut previous = polygon[polygon.len() - 1];
    for &vertex in polygon {
        if (vertex[1] > point[1]) != (previous[1] > point[1]) {
            let x_at = vertex[0] + (point[1] - vertex[1]) * (previous[0] - vertex[0]) / (previous[1] - vertex[1]);
            if point[0] < x_at {
                inside = !inside;
            }
        }
        previous = vertex;
    }
    let mut closed = polygon.to_vec();
    closed.push(polygon[0]);
    inside || polyline_distance_m(point, &closed) < 1e-3
}

/// Whether `shape` (in absolute coordinates, as a goal's) holds `point` (its boundary included).
#[must_use]
pub fn shape_contains(shape: &Shape, point: [f64; 2]) -> bool {
    match shape {
        Shape::Rectangle { length_m, width_m, center_m, orientation_rad } => {
            let (dx, dy) = (point[0] - center_m[0], point[1] - center_m[1]);
            let (sin, cos) = orientation_rad.sin_cos();
            let along = dx * cos + dy * sin;
            let across = -dx * sin + dy * cos;
            along.abs() <= 0.5 * length_m + 1e-9 && across.abs() <= 0.5 * width_m + 1e-9
        }
        Shape::Circle { radius_m, center_m } => distance_m(point, *center_m) <= *radius_m + 1e-9,
        Shape::Polygon { vertices_m } => polygon_contains(vertices_m, point),
    }
}

/// Whether the lanelet's area holds `point` (bounds included).
#[must_use]
pub fn lanelet_contains(lanelet: &Lanelet, point: [f64; 2]) -> bool {
    polygon_contains(&outline(lanelet), point)
}

/// Distance from `point` to the lanelet's area (0 inside).
#[must_use]
pub fn lanelet_distance_m(lanelet: &Lanelet, point: [f64; 2]) -> f64 {
    let polygon = outline(lanelet);
    if polygon_contains(&polygon, point) {
        return 0.0;
    }
    let mut closed = polygon;
    if let Some(first) = closed.first().copied() {
        closed.push(first);
    }
    polyline_distance_m(point, &closed)
}

/// The centre line's direction at the segment nearest to `point`, radians.
fn centre_heading_rad(lanelet: &Lanelet, point: [f64; 2]) -> Option<f64> {
    let centre = lanelet.centre_line();
    centre
        .windows(2)
        .filter(|pair| distance_m(pair[0], pair[1]) > 0.0)
        .min_by(|p, q| segment_distance_m(point, p[0], p[1]).total_cmp(&segment_distance_m(point, q[0], q[1])))
        .map(|pair| (pair[1][1] - pair[0][1]).atan2(pair[1][0] - pair[0][0]))
}

/// The lanelet the vehicle at `position_m` heading `orientation_rad` is on: of those containing
/// the point, the one whose centre line points most nearly the vehicle's way.
#[must_use]
pub fn start_lanelet(lanelets: &[Lanelet], position_m: [f64; 2], orientation_rad: f64) -> Option<u64> {
    let alignment = |lanelet: &Lanelet| {
        centre_heading_rad(lanelet, position_m).map_or(f64::NEG_INFINITY, |heading| (heading - orientation_rad).cos())
    };
    lanelets
        .iter()
        .filter(|lanelet| lanelet_contains(lanelet, position_m))
        .max_by(|a, b| alignment(a).total_cmp(&alignment(b)))
        .map(|lanelet| lanelet.id)
}

/// The centre of a goal shape (a polygon's vertex mean).
fn shape_centre_m(shape: &Shape) -> Option<[f64; 2]> {
    match shape {
        Shape::Rectangle { center_m, .. } | Shape::Circle { center_m, .. } => Some(*center_m),
        Shape::Polygon { vertices_m } if !vertices_m.is_empty() => {
            let count = vertices_m.len() as f64;
            let sum = vertices_m.iter().fold([0.0, 0.0], |acc, v| [acc[0] + v[0], acc[1] + v[1]]);
            Some([sum[0] / count, sum[1] / count])
        }
        Shape::Polygon { .. } => None,
    }
}

/// The lanelets a planning problem's goal is on: its lanelet references; for goal shapes, the
/// lanelets containing a shape's centre, or the nearest lanelet when none does. Empty when no
/// goal state constrains the position.
#[must_use]
pub fn goal_lanelets(lanelets: &[Lanelet], problem: &PlanningProblem) -> Vec<u64> {
    let mut goals = Vec::new();
    for goal in &problem.goal_states {
        match &goal.position {
            Some(GoalPosition::Lanelets(ids)) => goals.extend(ids.iter().copied()),
            Some(GoalPosition::Shapes(shapes)) => {
                for centre in shapes.iter().filter_map(shape_centre_m) {
                    let containing: Vec<u64> =
                        lanelets.iter().filter(|l| lanelet_contains(l, centre)).map(|l| l.id).collect();
                    if containing.is_empty() {
                        let nearest = lanelets
                            .iter()
                            .min_by(|a, b| lanelet_distance_m(a, centre).total_cmp(&lanelet_distance_m(b, centre)));
                        goals.extend(nearest.map(|lanelet| lanelet.id));
                    } else {
                        goals.extend(containing);
                    }
                }
            }
            None => {}
        }
    }
    goals.sort_unstable();
    goals.dedup();
    goals
}

#[derive(Debug, PartialEq)]
struct Queued {
    cost_m: f64,
    at: usize,
}

impl Eq for Queued {}

impl Ord for Queued {
    fn cmp(&self, other: &Self) -> Ordering {
        other.cost_m.total_cmp(&self.cost_m).then_with(|| other.at.cmp(&self.at))
    }
}

impl PartialOrd for Queued {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// The route for a planning problem: from [`start_lanelet`] to the nearest of
/// [`goal_lanelets`]. Without a goal position the route follows first successors from the start
/// until the network ends (or would loop).
///
/// # Errors
/// [`RouteError`]: an empty network, a start on no lanelet, a reference to a missing lanelet, no
/// goal lanelet reachable.
pub fn plan_route<'a>(lanelets: &'a [Lanelet], problem: &PlanningProblem) -> Result<Route<'a>, RouteError> {
    if lanelets.is_empty() {
        return Err(RouteError::EmptyNetwork);
    }
    let start = problem.initial_state;
    let start_id = start_lanelet(lanelets, start.position_m, start.orientation_rad)
        .ok_or(RouteError::StartNotOnLanelet { position_m: start.position_m })?;
    route_between(lanelets, start_id, &goal_lanelets(lanelets, problem))
}

/// The shortest route from lanelet `start` to any of `goals` (successor moves cost the next
/// lanelet's length, a lane change [`LANE_CHANGE_COST_M`] plus any length the neighbour has
/// beyond the current lanelet). Empty `goals`: first successors until the network ends.
///
/// # Errors
/// As [`plan_route`].
pub fn route_between<'a>(lanelets: &'a [Lanelet], start: u64, goals: &[u64]) -> Result<Route<'a>, RouteError> {
    if lanelets.is_empty() {
        return Err(RouteError::EmptyNetwork);
    }
    let index: HashMap<u64, usize> = lanelets.iter().enumerate().map(|(at, lanelet)| (lanelet.id, at)).collect();
    let find = |id: u64| index.get(&id).copied().ok_or(RouteError::UnknownLanelet { id });
    let start_at = find(start)?;
    let lengths: Vec<f64> = lanelets.iter().map(|l| polyline_length_m(&l.centre_line())).collect();
    if goals.is_empty() {
        let mut steps = vec![RouteStep { lanelet_id: start, entry: Entry::Start }];
        let mut cost_m = lengths[start_at];
        let mut at = start_at;
        while let Some(&next) = lanelets[at].successors.first() {
            if steps.iter().any(|step| step.lanelet_id == next) {
                break;
            }
            at = find(next)?;
            cost_m += lengths[at];
            steps.push(RouteStep { lanelet_id: next, entry: Entry::Successor });
        }
        return Ok(Route { lanelets, index, steps, cost_m });
    }
    let goal_at: Vec<usize> = goals.iter().map(|id| find(*id)).collect::<Result<_, _>>()?;
    let mut best = vec![f64::INFINITY; lanelets.len()];
    let mut came_from: Vec<Option<(usize, Entry)>> = vec![None; lanelets.len()];
    let mut queue = BinaryHeap::new();
    best[start_at] = lengths[start_at];
    queue.push(Queued { cost_m: best[start_at], at: start_at });
    let mut reached = None;
    while let Some(Queued { cost_m, at }) = queue.pop() {
        if cost_m > best[at] {
            continue;
        }
        if goal_at.contains(&at) {
            reached = Some(at);
            break;
        }
        let lanelet = &lanelets[at];
        let mut moves: Vec<(u64, Entry)> = lanelet.successors.iter().map(|id| (*id, Entry::Successor)).collect();
        let same = |adjacent: &Option<crate::model::Adjacent>| adjacent.filter(|a| a.same_direction).map(|a| a.id);
        moves.extend(same(&lanelet.adjacent_left).map(|id| (id, Entry::LaneChangeLeft)));
        moves.extend(same(&lanelet.adjacent_right).map(|id| (id, Entry::LaneChangeRight)));
        for (id, entry) in moves {
            let next = find(id)?;
            let step_cost_m = match entry {
                Entry::Successor => lengths[next],
                _ => LANE_CHANGE_COST_M + (lengths[next] - lengths[at]).max(0.0),
            };
            let candidate = cost_m + step_cost_m;
            if candidate < best[next] {
                best[next] = candidate;
                came_from[next] = Some((at, entry));
                queue.push(Queued { cost_m: candidate, at: next });
            }
        }
    }
    let Some(end) = reached else {
        return Err(RouteError::GoalUnreachable { start, goals: goals.to_vec() });
    };
    let mut steps = Vec::new();
    let mut at = end;
    while let Some((previous, entry)) = came_from[at] {
        steps.push(RouteStep { lanelet_id: lanelets[at].id, entry });
        at = previous;
    }
    steps.push(RouteStep { lanelet_id: start, entry: Entry::Start });
    steps.reverse();
    Ok(Route { lanelets, index, steps, cost_m: best[end] })
}

impl<'a> Route<'a> {
    /// The chain's lanelet ids in driving order.
    #[must_use]
    pub fn lanelet_ids(&self) -> Vec<u64> {
        self.steps.iter().map(|step| step.lanelet_id).collect()
    }

    /// How many lane changes the route makes.
    #[must_use]
    pub fn lane_changes(&self) -> usize {
        self.steps.iter().filter(|step| matches!(step.entry, Entry::LaneChangeLeft | Entry::LaneChangeRight)).count()
    }

    fn lanelet(&self, id: u64) -> Option<&'a Lanelet> {
        self.index.get(&id).and_then(|at| self.lanelets.get(*at))
    }

    /// The outermost same-direction neighbour's bound on one side (the own bound without one).
    fn road_edge(&self, lanelet: &'a Lanelet, left: bool) -> &'a [[f64; 2]] {
        let mut current = lanelet;
        for _ in 0..self.lanelets.len() {
            let adjacent = if left { current.adjacent_left } else { current.adjacent_right };
            match adjacent.filter(|a| a.same_direction).and_then(|a| self.lanelet(a.id)) {
                Some(next) if next.id != lanelet.id => current = next,
                _ => break,
            }
        }
        if left { &current.left_bound } else { &current.right_bound }
    }

    /// The reference line: the chain's centre lines joined, duplicate joint points dropped. A run
    /// of lanelets joined by lane changes shares one stretch of road: each takes an equal share
    /// of it by arc-length fraction (the first the start, the last the end), so the line moves
    /// across at the changes and never runs back.
    #[must_use]
    pub fn reference_line(&self) -> Vec<ReferencePoint> {
        let mut runs: Vec<Vec<&'a Lanelet>> = Vec::new();
        for step in &self.steps {
            let Some(lanelet) = self.lanelet(step.lanelet_id) else { continue };
            match (step.entry, runs.last_mut()) {
                (Entry::LaneChangeLeft | Entry::LaneChangeRight, Some(run)) => run.push(lanelet),
                _ => runs.push(vec![lanelet]),
            }
        }
        let mut points: Vec<ReferencePoint> = Vec::new();
        for run in runs {
            let share = 1.0 / run.len() as f64;
            for (slot, lanelet) in run.iter().enumerate() {
                let (from, to) = (slot as f64 * share, (slot + 1) as f64 * share);
                let centre = lanelet.centre_line();
                let length_m = polyline_length_m(&centre).max(f64::MIN_POSITIVE);
                let road_left = self.road_edge(lanelet, true);
                let road_right = self.road_edge(lanelet, false);
                let mut along_m = 0.0;
                for (at, &position_m) in centre.iter().enumerate() {
                    if at > 0 {
                        along_m += distance_m(centre[at - 1], position_m);
                    }
                    let fraction = along_m / length_m;
                    // A point at a share's boundary belongs to the earlier lanelet only.
                    let keep =
                        (slot == 0 || fraction > from + 1e-6) && (slot + 1 == run.len() || fraction <= to + 1e-6);
                    if !keep {
                        continue;
                    }
                    if let Some(last) = points.last()
                        && distance_m(last.position_m, position_m) < 1e-6
                    {
                        continue;
                    }
                    let arc_length_m =
                        points.last().map_or(0.0, |last| last.arc_length_m + distance_m(last.position_m, position_m));
                    points.push(ReferencePoint {
                        position_m,
                        arc_length_m,
                        lanelet_id: lanelet.id,
                        lane_left_m: polyline_distance_m(position_m, &lanelet.left_bound),
                        lane_right_m: polyline_distance_m(position_m, &lanelet.right_bound),
                        road_left_m: polyline_distance_m(position_m, road_left),
                        road_right_m: polyline_distance_m(position_m, road_right),
                    });
                }
            }
        }
        points
    }
}
