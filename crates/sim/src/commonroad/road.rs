//! From a CommonRoad route to the stack's road: the reference line along the left edge of the
//! route's carriageway (the outermost same-direction neighbour's left bound, or on a road with
//! one lane per direction the oncoming lane's outer bound), lanes from the same-direction
//! adjacency (plus that oncoming lane), and where each route lanelet and each goal lies in
//! Frenet coordinates.
//!
//! The stack's [`Lanes`] have one width; CommonRoad lanes vary (US-101: 3.1 to 4.0 m). The width
//! used is the median over every lane of the route's cross-sections, and [`RouteRoad`] keeps the
//! smallest and largest it saw, so a caller can tell how far the lane centres the planner aims
//! at may sit off the real ones (half the spread, times the lane's index from the left).

use common::frenet::{Closure, FrenetRoad, Lanes, Waypoint};
use common::geometry::Vec2;
use commonroad::route::polyline_distance_m;
use commonroad::{GoalPosition, Lanelet, PlanningProblem, Route, Scenario};

/// Half the chord of the road frame's tangent: junction turns have 5-10 m radii, which the
/// highway's 5 m half chord would smooth into bent offset lanes.
const CHORD_HALF_M: f64 = 1.0;

/// One lanelet of the route on the stack's road.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RouteSection {
    /// The lanelet.
    pub lanelet_id: u64,
    /// Its lane on the road (0 = leftmost).
    pub lane: usize,
    /// Where it starts along the road, metres.
    pub s_start_m: f64,
    /// Where it ends, metres.
    pub s_end_m: f64,
}

/// Where one goal state lies on the road.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalSpan {
    /// The goal state's index in the planning problem.
    pub goal_index: usize,
    /// The lane it is in (the lane of its centre).
    pub lane: usize,
    /// From here along the road, metres.
    pub s_start_m: f64,
    /// To here, metres.
    pub s_end_m: f64,
}

/// The route as the stack's road.
#[derive(Debug, Clone)]
pub struct RouteRoad {
    /// The reference line (the left edge) with its lanes.
    pub road: FrenetRoad,
    /// The route's lanelets in driving order.
    pub sections: Vec<RouteSection>,
    /// Each positioned goal state's span; a goal state without a position has none.
    pub goals: Vec<GoalSpan>,
    /// The narrowest lane width seen on the route's cross-sections, metres.
    pub min_lane_width_m: f64,
    /// The widest, metres.
    pub max_lane_width_m: f64,
}

/// Why a route cannot become a road.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RoadError {
    /// The route names a lanelet the scenario does not have.
    #[error("the route names lanelet {0}, which the scenario does not have")]
    UnknownLanelet(u64),
    /// The reference line could not be fitted.
    #[error("the route's reference line: {0}")]
    Reference(String),
}

/// The outermost same-direction neighbour of `lanelet` on the left (or right), and how many
/// lanes lie between (0: the lanelet itself).
fn outermost<'a>(scenario: &'a Scenario, lanelet: &'a Lanelet, left: bool) -> (&'a Lanelet, usize) {
    let mut current = lanelet;
    let mut count = 0;
    for _ in 0..scenario.lanelets.len() {
        let adjacent = if left { current.adjacent_left } else { current.adjacent_right };
        match adjacent.filter(|a| a.same_direction).and_then(|a| scenario.lanelet(a.id)) {
            Some(next) if next.id != lanelet.id => {
                current = next;
                count += 1;
            }
            _ => break,
        }
    }
    (current, count)
}

/// The lanelet's widths: from each left-bound point to the right bound (the nearest point of
/// its polyline; bounds of real maps are not always paired point by point), metres.
fn widths_m(lanelet: &Lanelet) -> impl Iterator<Item = f64> + '_ {
    lanelet.left_bound.iter().map(|&point| polyline_distance_m(point, &lanelet.right_bound))
}

/// Every lanelet of `lanelet`'s cross-section, left to right.
fn cross_section<'a>(scenario: &'a Scenario, lanelet: &'a Lanelet) -> Vec<&'a Lanelet> {
    let (mut current, _) = outermost(scenario, lanelet, true);
    let mut lanes = vec![current];
    for _ in 0..scenario.lanelets.len() {
        match current.adjacent_right.filter(|a| a.same_direction).and_then(|a| scenario.lanelet(a.id)) {
            Some(next) if lanes.iter().all(|l| l.id != next.id) => {
                lanes.push(next);
                current = next;
            }
            _ => break,
        }
    }
    lanes
}

/// Spacing of the reference line's knots, metres.
const RESAMPLE_M: f64 = 1.0;
/// Half-width of the moving average over the knots, in knots.
const SMOOTHING_KNOTS: usize = 2;
/// Passes of the moving average.
const SMOOTHING_PASSES: usize = 2;

/// The polyline resampled every `spacing_m` along its length (its ends kept). Real maps space
/// their bound points anywhere from centimetres to tens of metres apart; a spline through them as
/// they are swings between close knots.
fn resampled(line: &[[f64; 2]], spacing_m: f64) -> Vec<[f64; 2]> {
    let Some(&first) = line.first() else { return Vec::new() };
    let mut out = vec![first];
    let mut carried_m = 0.0;
    for pair in line.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let length = (b[0] - a[0]).hypot(b[1] - a[1]);
        let mut at_m = spacing_m - carried_m;
        while at_m < length {
            let t = at_m / length;
            out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
            at_m += spacing_m;
        }
        carried_m = length - (at_m - spacing_m);
    }
    if let Some(&last) = line.last()
        && out.last().is_some_and(|p| (p[0] - last[0]).hypot(p[1] - last[1]) > 0.25 * spacing_m)
    {
        out.push(last);
    }
    out
}

/// A moving average over `SMOOTHING_KNOTS` knots either side, `SMOOTHING_PASSES` times; the
/// ends stay (the window shrinks towards them). It rounds a corner by a few centimetres and
/// leaves straights and arcs wider than the window where they are.
fn smoothed(line: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut current = line.to_vec();
    for _ in 0..SMOOTHING_PASSES {
        let next: Vec<[f64; 2]> = (0..current.len())
            .map(|at| {
                let reach = SMOOTHING_KNOTS.min(at).min(current.len() - 1 - at);
                let window = &current[at - reach..=at + reach];
                let count = window.len() as f64;
                let sum = window.iter().fold([0.0, 0.0], |acc, p| [acc[0] + p[0], acc[1] + p[1]]);
                [sum[0] / count, sum[1] / count]
            })
            .collect();
        current = next;
    }
    current
}

/// Projects `point` on the road; `None` when it has no projection.
fn project(road: &FrenetRoad, point: [f64; 2]) -> Option<(f64, f64)> {
    road.to_frenet(Vec2::new(point[0], point[1]), None).map(|f| (f.s_m, f.d_m))
}

/// The s-span of a set of points on the road and the lane of their mean's projection.
fn span_of(road: &FrenetRoad, lanes: Lanes, points: &[[f64; 2]]) -> Option<(usize, f64, f64)> {
    let projected: Vec<(f64, f64)> = points.iter().filter_map(|&p| project(road, p)).collect();
    if projected.is_empty() {
        return None;
    }
    let s_start = projected.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let s_end = projected.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    let mean_d = projected.iter().map(|p| p.1).sum::<f64>() / projected.len() as f64;
    Some((lanes.nearest_lane(mean_d), s_start, s_end))
}

impl RouteRoad {
    /// The road of `route` in `scenario`, with the spans of `problem`'s goals.
    ///
    /// # Errors
    /// [`RoadError`] when the route names a missing lanelet or its left edge cannot be fitted.
    pub fn new(scenario: &Scenario, route: &Route<'_>, problem: &PlanningProblem) -> Result<Self, RoadError> {
        let mut lanelets = Vec::new();
        for id in route.lanelet_ids() {
            lanelets.push(scenario.lanelet(id).ok_or(RoadError::UnknownLanelet(id))?);
        }
        // A road with one lane per direction (every route lanelet's leftmost same-direction lane
        // has an oncoming neighbour): the oncoming lane is part of the carriageway, lane 0, so
        // a standing obstacle can be passed on it (the planner checks the oncoming traffic).
        let oncoming_of = |lanelet: &Lanelet| {
            let (leftmost, _) = outermost(scenario, lanelet, true);
            leftmost.adjacent_left.filter(|a| !a.same_direction).and_then(|a| scenario.lanelet(a.id))
        };
        let oncoming = lanelets.iter().all(|lanelet| oncoming_of(lanelet).is_some());
        let extra_lane = usize::from(oncoming);
        // The left edge, once per stretch of road: lanelets reached by a lane change share
        // their neighbour's edge.
        let mut edge: Vec<[f64; 2]> = Vec::new();
        let mut edge_owners: Vec<u64> = Vec::new();
        let mut widths: Vec<f64> = Vec::new();
        let mut lane_count = 1;
        for lanelet in &lanelets {
            let (leftmost, _) = outermost(scenario, lanelet, true);
            let section = cross_section(scenario, lanelet);
            lane_count = lane_count.max(section.len() + extra_lane);
            for lane in section.iter().copied().chain(oncoming_of(lanelet).filter(|_| oncoming)) {
                widths.extend(widths_m(lane).filter(|w| w.is_finite() && *w > 0.0));
            }
            if edge_owners.contains(&leftmost.id) {
                continue;
            }
            edge_owners.push(leftmost.id);
            // The oncoming lane's right bound runs against the route: reversed, it is the edge.
            let bound: Vec<[f64; 2]> = match oncoming_of(lanelet).filter(|_| oncoming) {
                Some(other) => other.right_bound.iter().rev().copied().collect(),
                None => leftmost.left_bound.clone(),
            };
            for &point in &bound {
                if edge.last().is_some_and(|last| (last[0] - point[0]).hypot(last[1] - point[1]) < 1e-3) {
                    continue;
                }
                edge.push(point);
            }
        }
        widths.sort_by(f64::total_cmp);
        // The median: a junction's flared ends do not widen every lane.
        let width_m = widths.get(widths.len() / 2).copied().unwrap_or(3.5);
        let (min_width, max_width) =
            (widths.first().copied().unwrap_or(width_m), widths.last().copied().unwrap_or(width_m));
        let lanes = Lanes { count: lane_count, width_m };
        let edge = smoothed(&resampled(&edge, RESAMPLE_M));
        let mut s_m = 0.0;
        let waypoints: Vec<Waypoint> = edge
            .iter()
            .enumerate()
            .map(|(at, point)| {
                if at > 0 {
                    s_m += (point[0] - edge[at - 1][0]).hypot(point[1] - edge[at - 1][1]);
                }
                Waypoint { x_m: point[0], y_m: point[1], s_m }
            })
            .collect();
        let road = FrenetRoad::from_waypoints(&waypoints, Closure::Open, lanes)
            .map_err(|error| RoadError::Reference(error.to_string()))?
            .with_chord_half_m(CHORD_HALF_M);
        let sections = lanelets
            .iter()
            .map(|lanelet| {
                let (_, lanes_left) = outermost(scenario, lanelet, true);
                let centre = lanelet.centre_line();
                let (_, s_start_m, s_end_m) = span_of(&road, lanes, &centre).unwrap_or((0, 0.0, 0.0));
                let lane = (lanes_left + extra_lane).min(lane_count - 1);
                RouteSection { lanelet_id: lanelet.id, lane, s_start_m, s_end_m }
            })
            .collect();
        let mut goals = Vec::new();
        for (goal_index, goal) in problem.goal_states.iter().enumerate() {
            let points: Vec<[f64; 2]> = match &goal.position {
                Some(GoalPosition::Lanelets(ids)) => {
                    ids.iter().filter_map(|id| scenario.lanelet(*id)).flat_map(Lanelet::centre_line).collect()
                }
                Some(GoalPosition::Shapes(shapes)) => shapes.iter().flat_map(|shape| shape.outline(4)).collect(),
                None => continue,
            };
            if let Some((lane, s_start_m, s_end_m)) = span_of(&road, lanes, &points) {
                goals.push(GoalSpan { goal_index, lane, s_start_m, s_end_m });
            }
        }
        Ok(Self { road, sections, goals, min_lane_width_m: min_width, max_lane_width_m: max_width })
    }

    /// The lanes.
    #[must_use]
    pub fn lanes(&self) -> Lanes {
        self.road.lanes()
    }

    /// The route lanelet at `s_m` (the last one starting before it).
    #[must_use]
    pub fn section_at(&self, s_m: f64) -> Option<&RouteSection> {
        self.sections.iter().rev().find(|section| section.s_start_m <= s_m + 1e-6).or(self.sections.first())
    }
}
