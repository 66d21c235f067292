//! The route search and the reference line on hand-built networks: exact steps and costs
//! (successor moves, lane changes onto longer and shorter neighbours, ties, loops, routes without
//! a goal), the reference line point by point with its lane and road edges, and a property test
//! that the search finds the cheapest route of small random networks, checked by brute force.

use commonroad::route::{Entry, LANE_CHANGE_COST_M, ReferencePoint, Route, RouteError, RouteStep, route_between};
use commonroad::{Adjacent, Lanelet};
use proptest::prelude::*;
mod support;

use support::{get, link, side_by_side, wire_on_ramp};

/// A straight lanelet along +x from x0 to x1 between y_right and y_left, `points` per bound.
fn straight(id: u64, [x0, x1]: [f64; 2], [y_right, y_left]: [f64; 2], points: u32) -> Lanelet {
    let xs: Vec<f64> = (0..points).map(|i| x0 + (x1 - x0) * f64::from(i) / f64::from(points - 1)).collect();
    Lanelet::with_bounds(id, xs.iter().map(|x| [*x, y_left]).collect(), xs.iter().map(|x| [*x, y_right]).collect())
}

/// The on-ramp of `tests/route.rs`: main lane 1 -> 2 -> 5 (100 m each), the ramp 3 (100 m)
/// beside 1 and its end 4 (50 m, no successor) beside 2.
fn on_ramp() -> Vec<Lanelet> {
    let mut lanelets = vec![
        straight(1, [0.0, 100.0], [0.0, 3.5], 5),
        straight(2, [100.0, 200.0], [0.0, 3.5], 5),
        straight(3, [0.0, 100.0], [-3.5, 0.0], 5),
        straight(4, [100.0, 150.0], [-3.5, 0.0], 3),
        straight(5, [200.0, 300.0], [0.0, 3.5], 5),
    ];
    wire_on_ramp(&mut lanelets);
    lanelets
}

fn steps(list: &[(u64, Entry)]) -> Vec<RouteStep> {
    list.iter().map(|&(lanelet_id, entry)| RouteStep { lanelet_id, entry }).collect()
}

fn assert_route(route: &Route<'_>, expected: &[(u64, Entry)], cost_m: f64) {
    assert_eq!(route.steps, steps(expected));
    assert!((route.cost_m - cost_m).abs() < 1e-9, "cost {} != {cost_m}", route.cost_m);
}

#[test]
fn the_cost_is_the_driven_length_plus_the_lane_changes() {
    let lanelets = on_ramp();
    let route = route_between(&lanelets, 1, &[5]).expect("along the main lane");
    assert_route(&route, &[(1, Entry::Start), (2, Entry::Successor), (5, Entry::Successor)], 300.0);
    assert_eq!(route.lane_changes(), 0);
    // Onto a longer neighbour: the change and the 50 m the neighbour has beyond the ramp's end.
    let route = route_between(&lanelets, 4, &[2]).expect("off the ramp's end");
    assert_route(&route, &[(4, Entry::Start), (2, Entry::LaneChangeLeft)], 50.0 + LANE_CHANGE_COST_M + 50.0);
    // Onto a shorter one: the change only.
    let route = route_between(&lanelets, 2, &[4]).expect("onto the ramp's end");
    assert_route(&route, &[(2, Entry::Start), (4, Entry::LaneChangeRight)], 100.0 + LANE_CHANGE_COST_M);
    assert_eq!(route.lane_changes(), 1);
    // Already there.
    assert_route(&route_between(&lanelets, 3, &[3, 5]).expect("the start"), &[(3, Entry::Start)], 100.0);
}

#[test]
fn of_equally_cheap_routes_the_first_found_is_kept() {
    // 3 -> 1 -> 2 -> 5 and 3 -> 4 -> 2 -> 5 both cost 320 m: changing early (onto 1) is found
    // first and kept, so the route is the same on every run.
    let lanelets = on_ramp();
    let route = route_between(&lanelets, 3, &[5]).expect("through the merge");
    let expected = [(3, Entry::Start), (1, Entry::LaneChangeLeft), (2, Entry::Successor), (5, Entry::Successor)];
    assert_route(&route, &expected, 320.0);
    assert_eq!(route.lanelet_ids(), vec![3, 1, 2, 5]);
    assert_eq!(route.lane_changes(), 1);
}

#[test]
fn a_shorter_detour_beats_a_direct_successor() {
    // 1 leads into a long 2 (200 m) and into a short 3 (20 m) that leads into 4 (20 m); the goal
    // 5 follows both 2 and 4. The cheaper way is through 3 and 4, whichever successor is listed
    // first.
    for first in [2, 3] {
        let mut lanelets = vec![
            straight(1, [0.0, 10.0], [0.0, 3.0], 2),
            straight(2, [10.0, 210.0], [0.0, 3.0], 2),
            straight(3, [10.0, 30.0], [10.0, 13.0], 2),
            straight(4, [30.0, 50.0], [10.0, 13.0], 2),
            straight(5, [210.0, 220.0], [0.0, 3.0], 2),
        ];
        link(&mut lanelets, 1, first);
        link(&mut lanelets, 1, 5 - first);
        link(&mut lanelets, 3, 4);
        link(&mut lanelets, 2, 5);
        link(&mut lanelets, 4, 5);
        let route = route_between(&lanelets, 1, &[5]).expect("a route");
        let expected = [(1, Entry::Start), (3, Entry::Successor), (4, Entry::Successor), (5, Entry::Successor)];
        assert_route(&route, &expected, 10.0 + 20.0 + 20.0 + 10.0);
    }
}

#[test]
fn opposite_neighbours_are_no_lane_changes() {
    let mut lanelets = vec![straight(1, [0.0, 50.0], [0.0, 3.0], 2), straight(2, [50.0, 0.0], [6.0, 3.0], 2)];
    lanelets[0].adjacent_left = Some(Adjacent { id: 2, same_direction: false });
    lanelets[1].adjacent_left = Some(Adjacent { id: 1, same_direction: false });
    let error = route_between(&lanelets, 1, &[2]).expect_err("no way across");
    assert_eq!(error, RouteError::GoalUnreachable { start: 1, goals: vec![2] });
    assert_eq!(route_between(&[], 1, &[2]).err(), Some(RouteError::EmptyNetwork));
    assert_eq!(route_between(&lanelets, 9, &[2]).err(), Some(RouteError::UnknownLanelet { id: 9 }));
}

#[test]
fn without_goals_the_route_follows_first_successors_and_stops_before_a_loop() {
    let lanelets = on_ramp();
    let route = route_between(&lanelets, 1, &[]).expect("the main lane");
    assert_route(&route, &[(1, Entry::Start), (2, Entry::Successor), (5, Entry::Successor)], 300.0);
    let route = route_between(&lanelets, 3, &[]).expect("the ramp");
    assert_route(&route, &[(3, Entry::Start), (4, Entry::Successor)], 150.0);
    // A ring: 1 -> 2 -> 1.
    let mut ring = vec![straight(1, [0.0, 30.0], [0.0, 3.0], 2), straight(2, [30.0, 0.0], [6.0, 3.0], 2)];
    link(&mut ring, 1, 2);
    link(&mut ring, 2, 1);
    assert_route(&route_between(&ring, 2, &[]).expect("once round"), &[(2, Entry::Start), (1, Entry::Successor)], 60.0);
    // A successor that does not exist.
    let mut broken = vec![straight(1, [0.0, 30.0], [0.0, 3.0], 2)];
    broken[0].successors.push(8);
    assert_eq!(route_between(&broken, 1, &[]).err(), Some(RouteError::UnknownLanelet { id: 8 }));
}

fn point(position_m: [f64; 2], arc_length_m: f64, lanelet_id: u64, road_m: [f64; 2]) -> ReferencePoint {
    ReferencePoint {
        position_m,
        arc_length_m,
        lanelet_id,
        lane_left_m: 1.75,
        lane_right_m: 1.75,
        road_left_m: road_m[0],
        road_right_m: road_m[1],
    }
}

fn assert_line(line: &[ReferencePoint], expected: &[ReferencePoint]) {
    let describe = |points: &[ReferencePoint]| points.iter().map(|p| (p.lanelet_id, p.position_m)).collect::<Vec<_>>();
    assert_eq!(describe(line), describe(expected), "the points and their lanelets");
    for (got, want) in line.iter().zip(expected) {
        let pairs = [
            (got.arc_length_m, want.arc_length_m),
            (got.lane_left_m, want.lane_left_m),
            (got.lane_right_m, want.lane_right_m),
            (got.road_left_m, want.road_left_m),
            (got.road_right_m, want.road_right_m),
        ];
        assert!(pairs.iter().all(|(a, b)| (a - b).abs() < 1e-9), "{got:?} != {want:?}");
    }
}

#[test]
fn the_reference_line_of_the_merge_point_by_point() {
    let lanelets = on_ramp();
    let route = route_between(&lanelets, 3, &[5]).expect("through the merge");
    let diagonal = 25.0_f64.hypot(3.5);
    // Ramp 3 and main lane 1 share the first 100 m: 3 takes the first half (its points up to
    // 50 m, the one at the boundary included), 1 the second. Joint points are not repeated.
    let mut expected = vec![
        point([0.0, -1.75], 0.0, 3, [5.25, 1.75]),
        point([25.0, -1.75], 25.0, 3, [5.25, 1.75]),
        point([50.0, -1.75], 50.0, 3, [5.25, 1.75]),
        point([75.0, 1.75], 50.0 + diagonal, 1, [1.75, 5.25]),
        point([100.0, 1.75], 75.0 + diagonal, 1, [1.75, 5.25]),
    ];
    // Lanelet 2's road edge on the right is the ramp's end 4, which stops at 150 m.
    for (k, road_right) in [5.25, 5.25, 25.0_f64.hypot(5.25), 50.0_f64.hypot(5.25)].into_iter().enumerate() {
        let x = 125.0 + 25.0 * k as f64;
        expected.push(point([x, 1.75], x - 25.0 + diagonal, 2, [1.75, road_right]));
    }
    for k in 0..4 {
        let x = 225.0 + 25.0 * f64::from(k);
        expected.push(point([x, 1.75], x - 25.0 + diagonal, 5, [1.75, 1.75]));
    }
    assert_line(&route.reference_line(), &expected);
}

#[test]
fn three_lanelets_joined_by_lane_changes_share_their_road_in_thirds() {
    let mut lanelets = vec![
        straight(1, [0.0, 60.0], [0.0, 3.0], 7),
        straight(2, [0.0, 60.0], [3.0, 6.0], 7),
        straight(3, [0.0, 60.0], [6.0, 9.0], 7),
    ];
    side_by_side(&mut lanelets, 2, 1);
    side_by_side(&mut lanelets, 3, 2);
    let route = route_between(&lanelets, 1, &[3]).expect("two lane changes");
    let expected = [(1, Entry::Start), (2, Entry::LaneChangeLeft), (3, Entry::LaneChangeLeft)];
    assert_route(&route, &expected, 60.0 + 2.0 * LANE_CHANGE_COST_M);
    assert_eq!(route.lane_changes(), 2);
    let step = 10.0_f64.hypot(3.0);
    let lane = |mut p: ReferencePoint| {
        (p.lane_left_m, p.lane_right_m) = (1.5, 1.5);
        p
    };
    let expected = [
        lane(point([0.0, 1.5], 0.0, 1, [7.5, 1.5])),
        lane(point([10.0, 1.5], 10.0, 1, [7.5, 1.5])),
        lane(point([20.0, 1.5], 20.0, 1, [7.5, 1.5])),
        lane(point([30.0, 4.5], 20.0 + step, 2, [4.5, 4.5])),
        lane(point([40.0, 4.5], 30.0 + step, 2, [4.5, 4.5])),
        lane(point([50.0, 7.5], 30.0 + 2.0 * step, 3, [1.5, 7.5])),
        lane(point([60.0, 7.5], 40.0 + 2.0 * step, 3, [1.5, 7.5])),
    ];
    assert_line(&route.reference_line(), &expected);
}

#[test]
fn a_neighbour_ring_ends_the_road_edge_before_the_own_lanelet() {
    // Malformed: 1's left is 2, 2's left is 3 and 3's left is 1 again. The left road edge of 1
    // is 3's left bound; the search does not come round to 1's own.
    let mut lanelets = vec![
        straight(1, [0.0, 20.0], [0.0, 3.0], 3),
        straight(2, [0.0, 20.0], [3.0, 6.0], 3),
        straight(3, [0.0, 20.0], [6.0, 9.0], 3),
    ];
    for (id, left) in [(1, 2), (2, 3), (3, 1)] {
        get(&mut lanelets, id).adjacent_left = Some(Adjacent { id: left, same_direction: true });
    }
    let route = route_between(&lanelets, 1, &[]).expect("the lanelet itself");
    let line = route.reference_line();
    assert_eq!(line.len(), 3);
    for p in &line {
        assert!((p.road_left_m - 7.5).abs() < 1e-12 && (p.road_right_m - 1.5).abs() < 1e-12, "{p:?}");
    }
}

#[test]
fn joint_points_merge_only_when_closer_than_a_micrometre() {
    // 1 ends at x = 0; 2 starts `gap_m` further on. Distances here are exact: |x| on a line.
    for (gap_m, merged) in [(0.0, true), (0.5e-6, true), (1.0e-6, false), (2.0e-6, false)] {
        let mut lanelets = vec![straight(1, [-10.0, 0.0], [0.0, 3.0], 3), straight(2, [gap_m, 10.0], [0.0, 3.0], 3)];
        link(&mut lanelets, 1, 2);
        let route = route_between(&lanelets, 1, &[2]).expect("a successor");
        let xs: Vec<f64> = route.reference_line().iter().map(|p| p.position_m[0]).collect();
        let mut expected = vec![-10.0, -5.0, 0.0];
        if !merged {
            expected.push(gap_m);
        }
        expected.extend([gap_m + (10.0 - gap_m) * 0.5, 10.0]);
        assert_eq!(xs, expected, "a gap of {gap_m} m");
    }
}

#[test]
fn a_point_within_a_micrometre_past_a_shares_boundary_stays_with_the_earlier_lanelet() {
    // 1 and its left neighbour 2 share one metre of road, half each. 2's middle point lies
    // exactly 1e-6 past the boundary (its length sums to exactly 1 m), so it is not taken.
    let boundary = 0.5 + 1e-6;
    let mut lanelets = vec![straight(1, [0.0, 1.0], [0.0, 3.0], 3), straight(2, [0.0, 1.0], [3.0, 6.0], 3)];
    let middle = &mut lanelets[1];
    (middle.left_bound[1][0], middle.right_bound[1][0]) = (boundary, boundary);
    side_by_side(&mut lanelets, 2, 1);
    let route = route_between(&lanelets, 1, &[2]).expect("a lane change");
    let points: Vec<(u64, [f64; 2])> = route.reference_line().iter().map(|p| (p.lanelet_id, p.position_m)).collect();
    assert_eq!(points, vec![(1, [0.0, 1.5]), (1, [0.5, 1.5]), (2, [1.0, 4.5])]);
    // A little further past the boundary it is 2's.
    let middle = &mut lanelets[1];
    (middle.left_bound[1][0], middle.right_bound[1][0]) = (0.5 + 2e-6, 0.5 + 2e-6);
    let route = route_between(&lanelets, 1, &[2]).expect("a lane change");
    let points: Vec<(u64, [f64; 2])> = route.reference_line().iter().map(|p| (p.lanelet_id, p.position_m)).collect();
    assert_eq!(points, vec![(1, [0.0, 1.5]), (1, [0.5, 1.5]), (2, [0.5 + 2e-6, 4.5]), (2, [1.0, 4.5])]);
}

/// A small network: lanelet i (0-based) is `lengths[i]` long; `successors` and `neighbours`
/// (left or right, same direction or not) index into it.
#[derive(Debug, Clone)]
struct Network {
    lengths: Vec<f64>,
    successors: Vec<(usize, usize)>,
    neighbours: Vec<(usize, usize, bool, bool)>,
    start: usize,
    goals: Vec<usize>,
}

fn network() -> impl Strategy<Value = Network> {
    (2usize..8).prop_flat_map(|n| {
        (
            prop::collection::vec(1u32..100, n),
            prop::collection::vec((0..n, 0..n), 0..3 * n),
            prop::collection::vec((0..n, 0..n, any::<bool>(), any::<bool>()), 0..n),
            0..n,
            prop::collection::vec(0..n, 1..3),
        )
            .prop_map(|(lengths, successors, neighbours, start, goals)| Network {
                lengths: lengths.into_iter().map(f64::from).collect(),
                successors,
                neighbours,
                start,
                goals,
            })
    })
}

fn build(network: &Network) -> Vec<Lanelet> {
    let id = |index: usize| index as u64 + 1;
    let mut lanelets: Vec<Lanelet> = network
        .lengths
        .iter()
        .enumerate()
        .map(|(i, length)| straight(id(i), [0.0, *length], [10.0 * i as f64, 10.0 * i as f64 + 3.0], 2))
        .collect();
    for &(from, to) in &network.successors {
        if !lanelets[from].successors.contains(&id(to)) {
            lanelets[from].successors.push(id(to));
        }
    }
    for &(at, other, left, same_direction) in &network.neighbours {
        let adjacent = Some(Adjacent { id: id(other), same_direction });
        if left { lanelets[at].adjacent_left = adjacent } else { lanelets[at].adjacent_right = adjacent }
    }
    lanelets
}

/// The cost of moving from `at` onto `next` by `entry`, as the search documents it.
fn move_cost(lanelets: &[Lanelet], at: usize, next: usize, entry: Entry) -> f64 {
    let length = |i: usize| commonroad::route::polyline_length_m(&lanelets[i].centre_line());
    match entry {
        Entry::Successor => length(next),
        _ => LANE_CHANGE_COST_M + (length(next) - length(at)).max(0.0),
    }
}

/// Every move out of lanelet `at`: (target index, entry).
fn moves(lanelets: &[Lanelet], at: usize) -> Vec<(usize, Entry)> {
    let index = |id: u64| lanelets.iter().position(|l| l.id == id).expect("a lanelet");
    let lanelet = &lanelets[at];
    let mut moves: Vec<(usize, Entry)> = lanelet.successors.iter().map(|id| (index(*id), Entry::Successor)).collect();
    for (adjacent, entry) in
        [(lanelet.adjacent_left, Entry::LaneChangeLeft), (lanelet.adjacent_right, Entry::LaneChangeRight)]
    {
        if let Some(Adjacent { id, same_direction: true }) = adjacent {
            moves.push((index(id), entry));
        }
    }
    moves
}

proptest! {
    #[test]
    fn the_search_finds_the_cheapest_route(network in network()) {
        let lanelets = build(&network);
        let n = lanelets.len();
        // Bellman-Ford: the cheapest cost to reach every lanelet from the start.
        let mut best = vec![f64::INFINITY; n];
        best[network.start] = network.lengths[network.start];
        for _ in 0..n {
            for at in 0..n {
                if best[at].is_finite() {
                    for (next, entry) in moves(&lanelets, at) {
                        best[next] = best[next].min(best[at] + move_cost(&lanelets, at, next, entry));
                    }
                }
            }
        }
        let goal_ids: Vec<u64> = network.goals.iter().map(|g| *g as u64 + 1).collect();
        let cheapest = network.goals.iter().map(|g| best[*g]).fold(f64::INFINITY, f64::min);
        let start_id = network.start as u64 + 1;
        match route_between(&lanelets, start_id, &goal_ids) {
            Ok(route) => {
                prop_assert!((route.cost_m - cheapest).abs() < 1e-9, "cost {} != {}", route.cost_m, cheapest);
                prop_assert_eq!(route.steps[0], RouteStep { lanelet_id: start_id, entry: Entry::Start });
                let last = route.steps.last().expect("a step").lanelet_id;
                prop_assert!(goal_ids.contains(&last));
                // The steps are moves of the network, and their costs add up to the route's.
                let mut cost_m = network.lengths[network.start];
                for pair in route.steps.windows(2) {
                    let (at, next) = ((pair[0].lanelet_id - 1) as usize, (pair[1].lanelet_id - 1) as usize);
                    prop_assert!(moves(&lanelets, at).contains(&(next, pair[1].entry)), "{:?}", route.steps);
                    cost_m += move_cost(&lanelets, at, next, pair[1].entry);
                }
                prop_assert!((cost_m - route.cost_m).abs() < 1e-9);
            }
            Err(error) => {
                prop_assert!(cheapest.is_infinite(), "{error} but {cheapest} m is possible");
                prop_assert_eq!(error, RouteError::GoalUnreachable { start: start_id, goals: goal_ids });
            }
        }
    }
}
