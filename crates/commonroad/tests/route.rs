//! Routes through lanelet networks: the four shared scenarios (skipped with a message when the
//! data folder is missing), a hand-built on-ramp merge, the error cases, and a property test on
//! generated straight multi-lane roads.

use commonroad::route::{Entry, RouteError, goal_lanelets, lanelet_contains, lanelet_distance_m, route_between};
use commonroad::{
    GoalPosition, GoalState, InitialState, Interval, Lanelet, PlanningProblem, Scenario, load_scenario, plan_route,
};
use proptest::prelude::*;
mod support;

use support::{link, side_by_side, wire_on_ramp};

fn load(name: &str) -> Option<Scenario> {
    let path = common::testdata::data_path(&format!("commonroad/{name}"))?;
    Some(load_scenario(&path).unwrap_or_else(|error| panic!("{name} should load: {error}")))
}

#[test]
fn every_shared_scenario_has_a_route_from_the_start_lanelet_to_a_goal_lanelet() {
    for name in ["ZAM_Over-1_1.xml", "DEU_Test-1_1_T-1.xml", "USA_US101-3_3_T-1.xml", "ZAM_Tjunction-1_42_T-1.xml"] {
        let Some(scenario) = load(name) else { return };
        let problem = &scenario.planning_problems[0];
        let route = plan_route(&scenario.lanelets, problem).unwrap_or_else(|error| panic!("{name}: {error}"));
        let ids = route.lanelet_ids();
        let first = scenario.lanelet(ids[0]).expect("a lanelet");
        assert!(lanelet_contains(first, problem.initial_state.position_m), "{name}: start {ids:?}");
        let last = *ids.last().expect("a step");
        let goals = goal_lanelets(&scenario.lanelets, problem);
        assert!(goals.contains(&last), "{name}: route {ids:?} ends off the goal lanelets {goals:?}");
        for goal in &problem.goal_states {
            if let Some(GoalPosition::Shapes(shapes)) = &goal.position {
                let commonroad::Shape::Rectangle { center_m, .. } = &shapes[0] else { continue };
                let last = scenario.lanelet(last).expect("a lanelet");
                assert!(lanelet_distance_m(last, *center_m) < 1e-9, "{name}: goal centre off {}", last.id);
            }
        }
        let line = route.reference_line();
        assert!(line.len() >= 2, "{name}");
        assert!(line.windows(2).all(|pair| pair[1].arc_length_m > pair[0].arc_length_m), "{name}");
        for point in &line {
            assert!(point.road_left_m >= point.lane_left_m - 1e-9 && point.road_right_m >= point.lane_right_m - 1e-9);
            assert!(point.lane_left_m > 0.5 && point.lane_right_m > 0.5, "{name}: {point:?}");
        }
        println!(
            "{name}: route {ids:?}, {} lane changes, {:.1} m",
            route.lane_changes(),
            line.last().expect("a point").arc_length_m
        );
    }
}

/// A straight lanelet from x0 to x1 between y_right and y_left, `points` points per bound.
fn straight(id: u64, x0: f64, x1: f64, y_right: f64, y_left: f64, points: usize) -> Lanelet {
    widening(id, [x0, x1], [y_right, y_right], [y_left, y_left], points)
}

/// A straight lanelet along x whose bounds move linearly from their first to their last y.
fn widening(id: u64, x_m: [f64; 2], y_right_m: [f64; 2], y_left_m: [f64; 2], points: usize) -> Lanelet {
    let fractions: Vec<f64> = (0..points).map(|i| i as f64 / (points - 1) as f64).collect();
    let along = |f: f64, y: [f64; 2]| [x_m[0] + (x_m[1] - x_m[0]) * f, y[0] + (y[1] - y[0]) * f];
    Lanelet::with_bounds(
        id,
        fractions.iter().map(|f| along(*f, y_left_m)).collect(),
        fractions.iter().map(|f| along(*f, y_right_m)).collect(),
    )
}

fn problem(position_m: [f64; 2], goal: Vec<u64>) -> PlanningProblem {
    PlanningProblem {
        id: 1,
        initial_state: InitialState {
            time_step: 0,
            position_m,
            orientation_rad: 0.0,
            velocity_mps: 10.0,
            yaw_rate_radps: 0.0,
            slip_angle_rad: 0.0,
            acceleration_mps2: None,
        },
        goal_states: vec![GoalState {
            time_step: Interval { start: 10, end: 50 },
            position: Some(GoalPosition::Lanelets(goal)),
            orientation_rad: None,
            velocity_mps: None,
        }],
        source_line: 0,
    }
}

/// An on-ramp: the ramp (3) runs beside the main lane (1) and ends; its lanelet 4 beside main 2
/// has no successor, so the route from the ramp must change onto the main lane before it ends.
fn on_ramp() -> Vec<Lanelet> {
    let mut lanelets = vec![
        straight(1, 0.0, 100.0, 0.0, 3.5, 5),
        straight(2, 100.0, 200.0, 0.0, 3.5, 5),
        straight(3, 0.0, 100.0, -3.5, 0.0, 5),
        straight(4, 100.0, 150.0, -3.5, 0.0, 3),
        straight(5, 200.0, 300.0, 0.0, 3.5, 5),
    ];
    wire_on_ramp(&mut lanelets);
    lanelets
}

#[test]
fn a_route_from_an_on_ramp_goes_through_the_merge() {
    let lanelets = on_ramp();
    let route = plan_route(&lanelets, &problem([10.0, -1.75], vec![5])).expect("a route");
    let ids = route.lanelet_ids();
    assert_eq!(ids.first(), Some(&3));
    assert_eq!(ids.last(), Some(&5));
    assert_eq!(route.lane_changes(), 1, "{:?}", route.steps);
    assert!(route.steps.iter().any(|step| step.entry == Entry::LaneChangeLeft));
    let line = route.reference_line();
    assert!(line.windows(2).all(|pair| pair[1].position_m[0] > pair[0].position_m[0]), "{line:?}");
    assert!((line[0].position_m[1] + 1.75).abs() < 1e-9, "starts on the ramp");
    assert!((line.last().expect("a point").position_m[1] - 1.75).abs() < 1e-9, "ends on the main lane");
    // On the ramp, the main lane is the road to the left: 3.5 + 1.75 m.
    assert!((line[0].road_left_m - 5.25).abs() < 1e-9 && (line[0].road_right_m - 1.75).abs() < 1e-9);
    let end = line.last().expect("a point");
    assert!((end.road_left_m - 1.75).abs() < 1e-9 && (end.road_right_m - 1.75).abs() < 1e-9);
}

#[test]
fn errors_name_what_is_wrong() {
    let lanelets = on_ramp();
    assert_eq!(plan_route(&[], &problem([0.0, 0.0], vec![5])).err(), Some(RouteError::EmptyNetwork));
    assert!(matches!(
        plan_route(&lanelets, &problem([10.0, 40.0], vec![5])),
        Err(RouteError::StartNotOnLanelet { .. })
    ));
    // From the main lane the ramp's end (4) can be reached; from 5 nothing behind it.
    let error = route_between(&lanelets, 5, &[3]).expect_err("unreachable");
    assert_eq!(error, RouteError::GoalUnreachable { start: 5, goals: vec![3] });
    assert!(error.to_string().contains("lanelet 5") && error.to_string().contains("[3]"));
    assert_eq!(route_between(&lanelets, 1, &[99]).err(), Some(RouteError::UnknownLanelet { id: 99 }));
    let to_ramp_end = route_between(&lanelets, 1, &[4]).expect("a lane change to the right");
    assert_eq!(to_ramp_end.lanelet_ids().last(), Some(&4));
    assert_eq!(to_ramp_end.lane_changes(), 1);
    assert!(to_ramp_end.steps.iter().any(|step| step.entry == Entry::LaneChangeRight));
}

#[test]
fn without_a_goal_position_the_route_follows_successors() {
    let lanelets = on_ramp();
    let mut free = problem([10.0, 1.75], vec![]);
    free.goal_states[0].position = None;
    assert_eq!(plan_route(&lanelets, &free).expect("a route").lanelet_ids(), vec![1, 2, 5]);
}

proptest! {
    /// A straight road of `lanes` lanes and `segments` segments, the lane width changing
    /// linearly over each segment:
    /// from any lane of the first segment to any lane of the last, a route exists, and its
    /// reference line runs forward (x and arc length strictly increase).
    #[test]
    fn straight_multi_lane_roads_route_forward(
        lanes in 1usize..4,
        widths in prop::collection::vec(2.5f64..4.5, 2..7),
        start_lane in 0usize..4,
        goal_lane in 0usize..4,
        length_m in 20.0f64..120.0,
    ) {
        let (start_lane, goal_lane) = (start_lane % lanes, goal_lane % lanes);
        let segments = widths.len() - 1;
        let id = |segment: usize, lane: usize| (segment * 10 + lane + 1) as u64;
        let mut lanelets = Vec::new();
        for (segment, width_m) in widths.iter().take(segments).enumerate() {
            for lane in 0..lanes {
                let x0 = segment as f64 * length_m;
                let next_m = widths[segment + 1];
                let right = [lane as f64 * width_m, lane as f64 * next_m];
                let left = [right[0] + width_m, right[1] + next_m];
                lanelets.push(widening(id(segment, lane), [x0, x0 + length_m], right, left, 4));
            }
        }
        for segment in 0..segments {
            for lane in 0..lanes {
                if segment + 1 < segments {
                    link(&mut lanelets, id(segment, lane), id(segment + 1, lane));
                }
                if lane + 1 < lanes {
                    side_by_side(&mut lanelets, id(segment, lane + 1), id(segment, lane));
                }
            }
        }
        let start_m = [1.0, (start_lane as f64 + 0.5) * widths[0]];
        let route = plan_route(&lanelets, &problem(start_m, vec![id(segments - 1, goal_lane)]));
        let route = route.map_err(|error| TestCaseError::fail(error.to_string()))?;
        prop_assert_eq!(route.lanelet_ids()[0], id(0, start_lane));
        prop_assert_eq!(route.lane_changes(), start_lane.abs_diff(goal_lane));
        let line = route.reference_line();
        prop_assert!(line.windows(2).all(|p| p[1].arc_length_m > p[0].arc_length_m));
        prop_assert!(line.windows(2).all(|p| p[1].position_m[0] > p[0].position_m[0]), "{:?}", line);
        // The road's width across the point (perpendicular to the sloped edges: within 10%).
        for point in &line {
            let segment = ((point.lanelet_id - 1) / 10) as usize;
            let f = (point.position_m[0] / length_m - segment as f64).clamp(0.0, 1.0);
            let width_m = (widths[segment] + (widths[segment + 1] - widths[segment]) * f) * lanes as f64;
            let across_m = point.road_left_m + point.road_right_m;
            prop_assert!(across_m <= width_m + 1e-9 && across_m >= 0.9 * width_m, "{:?} of {}", point, width_m);
        }
    }
}

#[test]
fn of_overlapping_lanelets_the_start_is_the_one_heading_the_vehicles_way() {
    let forward = straight(1, 0.0, 50.0, 0.0, 3.5, 3);
    let mut backward = straight(2, 0.0, 50.0, 0.0, 3.5, 3);
    // The same strip driven the other way: bounds reversed and swapped.
    let left: Vec<[f64; 2]> = backward.right_bound.iter().rev().copied().collect();
    let right: Vec<[f64; 2]> = backward.left_bound.iter().rev().copied().collect();
    (backward.left_bound, backward.right_bound) = (left, right);
    let lanelets = vec![forward, backward];
    let at = [20.0, 1.75];
    assert_eq!(commonroad::route::start_lanelet(&lanelets, at, 0.1), Some(1));
    assert_eq!(commonroad::route::start_lanelet(&lanelets, at, 3.0), Some(2));
    assert_eq!(commonroad::route::start_lanelet(&lanelets, [20.0, 5.0], 0.0), None);
}
