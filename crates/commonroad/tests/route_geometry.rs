//! The route module's geometry: polyline lengths and distances, shape and lanelet containment
//! (boundaries and the 1 mm edge tolerance included), the distance to a lanelet, the start
//! lanelet chosen by heading and the goal lanelets of goal shapes. Expected values are worked out
//! by hand or come from independent half-plane and angle checks.

use std::f64::consts::{FRAC_PI_2, PI};

use commonroad::route::{
    goal_lanelets, lanelet_contains, lanelet_distance_m, polyline_distance_m, polyline_length_m, start_lanelet,
};
use commonroad::{GoalPosition, GoalState, InitialState, Interval, Lanelet, PlanningProblem, Shape, shape_contains};

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

/// A lanelet with these bounds (paired point by point).
fn lanelet(id: u64, left_bound: &[[f64; 2]], right_bound: &[[f64; 2]]) -> Lanelet {
    Lanelet::with_bounds(id, left_bound.to_vec(), right_bound.to_vec())
}

/// A straight lanelet along +x from x0 to x1 between y_right and y_left, 5 points per bound.
fn along_x(id: u64, [x0, x1]: [f64; 2], [y_right, y_left]: [f64; 2]) -> Lanelet {
    let xs: Vec<f64> = (0..5).map(|i| x0 + (x1 - x0) * f64::from(i) / 4.0).collect();
    let left: Vec<[f64; 2]> = xs.iter().map(|x| [*x, y_left]).collect();
    let right: Vec<[f64; 2]> = xs.iter().map(|x| [*x, y_right]).collect();
    lanelet(id, &left, &right)
}

#[test]
fn a_polyline_length_sums_its_segments() {
    assert_eq!(polyline_length_m(&[]), 0.0);
    assert_eq!(polyline_length_m(&[[3.0, 4.0]]), 0.0);
    assert_eq!(polyline_length_m(&[[1.0, 2.0], [4.0, 6.0], [4.0, 12.0]]), 11.0);
    assert_eq!(polyline_length_m(&[[-1.0, -1.0], [-4.0, 3.0]]), 5.0);
}

#[test]
fn the_distance_to_a_polyline_is_to_its_nearest_segment() {
    assert_eq!(polyline_distance_m([1.0, 1.0], &[]), f64::INFINITY);
    assert_eq!(polyline_distance_m([4.0, 5.0], &[[1.0, 1.0]]), 5.0);
    // From (1, 1) to (5, 4): 5 m long, direction (0.8, 0.6), left normal (-0.6, 0.8).
    let segment = [[1.0, 1.0], [5.0, 4.0]];
    for (point, expected) in [
        ([1.8, 4.1], 2.0),  // 2 m left of the middle (3, 2.5)
        ([4.2, 0.9], 2.0),  // 2 m right of the middle
        ([1.4, 2.55], 1.0), // 1 m left of a quarter along (2, 1.75)
        ([4.3, 2.85], 0.5), // 0.5 m right of 3.75 m along (4, 3.25)
        ([7.0, 5.5], 2.5),  // 2.5 m beyond the end, along the segment
        ([0.2, 0.4], 1.0),  // 1 m before the start
        ([5.0, 4.0], 0.0),  // the end point
        ([3.0, 2.5], 0.0),  // on the segment
    ] {
        let distance = polyline_distance_m(point, &segment);
        assert!((distance - expected).abs() < 1e-12, "{point:?}: {distance} != {expected}");
    }
    // A segment of zero length is its point.
    assert_eq!(polyline_distance_m([5.0, 6.0], &[[2.0, 2.0], [2.0, 2.0]]), 5.0);
    // The nearest of several segments.
    let line = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [20.0, 10.0]];
    assert!(close(polyline_distance_m([5.0, 3.0], &line), 3.0));
    assert!(close(polyline_distance_m([8.0, 5.0], &line), 2.0));
    assert!(close(polyline_distance_m([15.0, 11.5], &line), 1.5));
    assert!(close(polyline_distance_m([23.0, 14.0], &line), 5.0));
}

#[test]
fn a_rectangle_holds_its_boundary_and_nothing_beyond() {
    let rectangle = Shape::Rectangle { length_m: 4.0, width_m: 2.0, center_m: [1.0, 2.0], orientation_rad: 0.0 };
    for point in [[1.0, 2.0], [3.0, 2.0], [-1.0, 2.0], [1.0, 3.0], [1.0, 1.0], [3.0, 3.0], [-1.0, 1.0], [2.9, 2.9]] {
        assert!(shape_contains(&rectangle, point), "{point:?}");
    }
    for point in [[3.000001, 2.0], [1.0, 3.000001], [-1.000001, 2.0], [1.0, 0.999999], [4.0, 2.0], [1.0, 4.5]] {
        assert!(!shape_contains(&rectangle, point), "{point:?}");
    }
    // Turned: the length runs along the orientation. Points at (u, v) in the rectangle's frame.
    let (center, angle) = ([10.0, -5.0], 0.7_f64);
    let turned = Shape::Rectangle { length_m: 4.0, width_m: 2.0, center_m: center, orientation_rad: angle };
    let (sin, cos) = angle.sin_cos();
    for i in 0..14 {
        for j in 0..11 {
            let (u, v) = (-2.6 + 0.4 * f64::from(i), -1.5 + 0.3 * f64::from(j));
            let point = [center[0] + u * cos - v * sin, center[1] + u * sin + v * cos];
            let inside = u.abs() <= 2.0 && v.abs() <= 1.0;
            assert_eq!(shape_contains(&turned, point), inside, "u {u}, v {v}");
        }
    }
}

#[test]
fn a_circle_holds_its_boundary_and_nothing_beyond() {
    let circle = Shape::Circle { radius_m: 2.0, center_m: [1.0, 2.0] };
    for point in [[1.0, 2.0], [3.0, 2.0], [1.0, 4.0], [-1.0, 2.0], [2.4, 3.3]] {
        assert!(shape_contains(&circle, point), "{point:?}");
    }
    for point in [[3.000001, 2.0], [1.0, -0.000001], [2.5, 3.5], [-2.0, -2.0]] {
        assert!(!shape_contains(&circle, point), "{point:?}");
    }
}

/// Whether `point` is inside the convex polygon `vertices` (counter-clockwise), and whether it
/// is clear of every edge's line by more than 2 mm (so that the 1 mm tolerance cannot matter).
fn convex_oracle(vertices: &[[f64; 2]], point: [f64; 2]) -> (bool, bool) {
    let mut inside = true;
    let mut clear = true;
    for (k, a) in vertices.iter().enumerate() {
        let b = vertices[(k + 1) % vertices.len()];
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let side = (ex * (point[1] - a[1]) - ey * (point[0] - a[0])) / ex.hypot(ey);
        inside &= side >= 0.0;
        clear &= side.abs() > 2e-3;
    }
    (inside, clear)
}

#[test]
fn convex_polygons_hold_what_the_half_planes_hold() {
    let triangle = vec![[1.0, 1.0], [5.0, 1.0], [1.0, 5.0]];
    let quadrilateral = vec![[-3.0, -1.0], [2.0, -4.0], [6.0, 0.5], [-1.0, 3.0]];
    for vertices in [triangle, quadrilateral] {
        let polygon = Shape::Polygon { vertices_m: vertices.clone() };
        let mut inside_count = 0;
        for i in 0..60 {
            for j in 0..60 {
                let point = [-4.05 + 0.173 * f64::from(i), -5.03 + 0.171 * f64::from(j)];
                let (inside, clear) = convex_oracle(&vertices, point);
                if clear {
                    assert_eq!(shape_contains(&polygon, point), inside, "{point:?} in {vertices:?}");
                    inside_count += usize::from(inside);
                }
            }
        }
        assert!(inside_count > 100, "the grid covers the polygon: {inside_count}");
    }
}

#[test]
fn a_concave_polygon_leaves_out_its_notch() {
    // A "U": the square [10, 16] x [-3, 3] without the notch (12, 14) x (-1, 3].
    let u_shape: Vec<[f64; 2]> =
        [[0.0, 0.0], [6.0, 0.0], [6.0, 6.0], [4.0, 6.0], [4.0, 2.0], [2.0, 2.0], [2.0, 6.0], [0.0, 6.0]]
            .iter()
            .map(|[x, y]| [x + 10.0, y - 3.0])
            .collect();
    let polygon = Shape::Polygon { vertices_m: u_shape };
    let at = |x: f64, y: f64| shape_contains(&polygon, [x + 10.0, y - 3.0]);
    // At the height of the notch's bottom corners (a ray through two vertices).
    assert!(at(1.0, 2.0) && at(5.0, 2.0) && at(3.0, 2.0));
    assert!(!at(-1.0, 2.0) && !at(7.0, 2.0));
    // At the height of the top corners.
    assert!(at(1.0, 6.0) && at(5.0, 6.0));
    assert!(!at(3.0, 6.0) && !at(-0.5, 6.0) && !at(6.5, 6.0));
    // Inside the arms and the base, out in the notch and around.
    for (x, y) in [(1.0, 4.0), (5.0, 4.0), (3.0, 1.0), (0.5, 0.5), (5.5, 5.5)] {
        assert!(at(x, y), "({x}, {y})");
    }
    for (x, y) in [(3.0, 4.0), (3.0, 2.5), (2.5, 5.5), (3.0, -1.0), (3.0, 7.0), (8.0, 3.0), (-2.0, 3.0)] {
        assert!(!at(x, y), "({x}, {y})");
    }
}

#[test]
fn a_point_level_with_vertices_is_counted_once() {
    let diamond = Shape::Polygon { vertices_m: vec![[0.0, -2.0], [2.0, 0.0], [0.0, 2.0], [-2.0, 0.0]] };
    for point in [[0.5, 0.0], [-0.5, 0.0], [0.0, 0.0], [1.5, 0.0], [0.0, 1.0], [0.0, -1.5]] {
        assert!(shape_contains(&diamond, point), "{point:?}");
    }
    for point in [[2.5, 0.0], [-2.5, 0.0], [0.0, 2.5], [1.5, 1.5], [-1.5, -1.5]] {
        assert!(!shape_contains(&diamond, point), "{point:?}");
    }
}

#[test]
fn polygon_edges_count_within_one_millimetre() {
    let triangle = Shape::Polygon { vertices_m: vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]] };
    assert!(shape_contains(&triangle, [0.5, 0.0]), "on an edge");
    assert!(shape_contains(&triangle, [0.5, -0.0005]), "0.5 mm outside");
    assert!(shape_contains(&triangle, [1.0009, 0.0]), "0.9 mm beyond a vertex");
    assert!(!shape_contains(&triangle, [0.5, -0.001]), "exactly 1 mm outside");
    assert!(!shape_contains(&triangle, [0.5, -0.002]), "2 mm outside");
    assert!(!shape_contains(&triangle, [0.6, 0.6]), "beyond the long edge");
}

#[test]
fn fewer_than_three_vertices_hold_nothing() {
    let segment = Shape::Polygon { vertices_m: vec![[0.0, 0.0], [4.0, 0.0]] };
    assert!(!shape_contains(&segment, [2.0, 0.0]));
    assert!(!shape_contains(&segment, [0.0, 0.0]));
    let point = Shape::Polygon { vertices_m: vec![[1.0, 1.0]] };
    assert!(!shape_contains(&point, [1.0, 1.0]));
    let empty = Shape::Polygon { vertices_m: Vec::new() };
    assert!(!shape_contains(&empty, [0.0, 0.0]));
}

#[test]
fn a_lanelet_holds_its_area_and_measures_the_distance_to_it() {
    let strip = lanelet(7, &[[0.0, 3.0], [10.0, 3.0], [20.0, 3.0]], &[[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]]);
    for point in [[10.0, 1.5], [10.0, 3.0], [20.0, 1.0], [0.0, 0.0], [10.0, 3.0005], [19.9, 0.1]] {
        assert!(lanelet_contains(&strip, point), "{point:?}");
        assert_eq!(lanelet_distance_m(&strip, point), 0.0, "{point:?}");
    }
    for (point, expected) in
        [([10.0, 5.0], 2.0), ([23.0, 1.0], 3.0), ([-3.0, 7.0], 5.0), ([10.0, -0.5], 0.5), ([10.0, 3.002], 0.002)]
    {
        assert!(!lanelet_contains(&strip, point), "{point:?}");
        let distance = lanelet_distance_m(&strip, point);
        assert!((distance - expected).abs() < 1e-12, "{point:?}: {distance}");
    }
}

/// The absolute difference of two angles, wrapped into [0, pi].
fn angle_between(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(2.0 * PI);
    d.min(2.0 * PI - d)
}

#[test]
fn of_crossing_lanelets_the_start_is_the_one_heading_most_nearly_the_vehicles_way() {
    // Far from the origin, so that a sum where a difference belongs shows.
    let east = along_x(1, [980.0, 1020.0], [-502.0, -498.0]);
    let north = {
        let ys: Vec<f64> = (0..5).map(|i| -520.0 + 10.0 * f64::from(i)).collect();
        let left: Vec<[f64; 2]> = ys.iter().map(|y| [998.0, *y]).collect();
        let right: Vec<[f64; 2]> = ys.iter().map(|y| [1002.0, *y]).collect();
        lanelet(2, &left, &right)
    };
    let west = {
        let mut west = along_x(3, [980.0, 1020.0], [-502.0, -498.0]);
        let left: Vec<[f64; 2]> = west.right_bound.iter().rev().copied().collect();
        let right: Vec<[f64; 2]> = west.left_bound.iter().rev().copied().collect();
        (west.left_bound, west.right_bound) = (left, right);
        west
    };
    let lanelets = vec![east, north, west];
    let at = [1000.5, -499.25];
    for k in 0..125 {
        let orientation = -3.1 + 0.05 * f64::from(k);
        let expected = [(1, 0.0), (2, FRAC_PI_2), (3, PI)]
            .into_iter()
            .min_by(|a, b| angle_between(orientation, a.1).total_cmp(&angle_between(orientation, b.1)))
            .map(|(id, _)| id);
        assert_eq!(start_lanelet(&lanelets, at, orientation), expected, "heading {orientation}");
    }
    assert_eq!(start_lanelet(&lanelets, [1010.0, -499.0], 1.5), Some(1), "only the east-west strip is there");
    assert_eq!(start_lanelet(&lanelets, [1000.0, -515.0], 0.0), Some(2), "only the northbound lanelet is there");
    assert_eq!(start_lanelet(&lanelets, [0.0, 0.0], 0.0), None);
    assert_eq!(start_lanelet(&[], at, 0.0), None);
}

#[test]
fn a_repeated_bound_point_gives_the_centre_line_no_direction() {
    // Northbound, its first centre segment of zero length: its heading is the next segment's.
    let north = lanelet(1, &[[-2.0, 0.0], [-2.0, 0.0], [-2.0, 10.0]], &[[2.0, 0.0], [2.0, 0.0], [2.0, 10.0]]);
    let east = lanelet(2, &[[-5.0, 1.0], [5.0, 1.0]], &[[-5.0, -1.0], [5.0, -1.0]]);
    let lanelets = vec![north, east];
    assert_eq!(start_lanelet(&lanelets, [1.0, 0.0], 1.2), Some(1));
    assert_eq!(start_lanelet(&lanelets, [1.0, 0.0], 0.3), Some(2));
}

fn problem_with_goals(positions: Vec<Option<GoalPosition>>) -> PlanningProblem {
    PlanningProblem {
        id: 1,
        initial_state: InitialState {
            time_step: 0,
            position_m: [1.0, 1.0],
            orientation_rad: 0.0,
            velocity_mps: 1.0,
            yaw_rate_radps: 0.0,
            slip_angle_rad: 0.0,
            acceleration_mps2: None,
        },
        goal_states: positions
            .into_iter()
            .map(|position| GoalState {
                time_step: Interval { start: 0, end: 10 },
                position,
                orientation_rad: None,
                velocity_mps: None,
            })
            .collect(),
        source_line: 0,
    }
}

fn network() -> Vec<Lanelet> {
    vec![
        along_x(1, [0.0, 100.0], [0.0, 3.5]),
        along_x(2, [100.0, 200.0], [0.0, 3.5]),
        along_x(3, [0.0, 100.0], [-3.5, 0.0]),
    ]
}

fn goals_of(shapes: Vec<Shape>) -> Vec<u64> {
    goal_lanelets(&network(), &problem_with_goals(vec![Some(GoalPosition::Shapes(shapes))]))
}

#[test]
fn goal_lanelets_are_the_referenced_ones_sorted_once() {
    let lanelets = network();
    let problem = problem_with_goals(vec![
        Some(GoalPosition::Lanelets(vec![5, 2, 5])),
        None,
        Some(GoalPosition::Lanelets(vec![2, 1])),
    ]);
    assert_eq!(goal_lanelets(&lanelets, &problem), vec![1, 2, 5]);
    assert_eq!(goal_lanelets(&lanelets, &problem_with_goals(vec![None])), Vec::<u64>::new());
}

#[test]
fn goal_shapes_are_on_the_lanelets_holding_their_centres() {
    let rectangle = Shape::Rectangle { length_m: 20.0, width_m: 3.0, center_m: [150.0, 1.75], orientation_rad: 0.0 };
    assert_eq!(goals_of(vec![rectangle]), vec![2]);
    // On the shared bound of 1 and 3: both.
    assert_eq!(goals_of(vec![Shape::Circle { radius_m: 1.0, center_m: [50.0, 0.0] }]), vec![1, 3]);
    // A polygon's centre is its vertex mean: (80, -13/6) here, on lanelet 3.
    let on_three = Shape::Polygon { vertices_m: vec![[60.0, -3.0], [90.0, -3.0], [90.0, -0.5]] };
    assert_eq!(goals_of(vec![on_three]), vec![3]);
    // Its vertex mean (163.3, 1.67) is on lanelet 2.
    let on_two = Shape::Polygon { vertices_m: vec![[110.0, 1.0], [190.0, 1.0], [190.0, 3.0]] };
    assert_eq!(goals_of(vec![on_two.clone()]), vec![2]);
    // Several shapes: every one counts.
    let circle = Shape::Circle { radius_m: 1.0, center_m: [20.0, -2.0] };
    assert_eq!(goals_of(vec![on_two, circle]), vec![2, 3]);
}

#[test]
fn a_goal_shape_off_the_network_is_on_the_nearest_lanelet() {
    assert_eq!(goals_of(vec![Shape::Circle { radius_m: 1.0, center_m: [150.0, 20.0] }]), vec![2]);
    assert_eq!(goals_of(vec![Shape::Circle { radius_m: 1.0, center_m: [-10.0, -10.0] }]), vec![3]);
    assert_eq!(goals_of(vec![Shape::Circle { radius_m: 1.0, center_m: [-10.0, 10.0] }]), vec![1]);
    // A polygon without vertices has no centre and no lanelet.
    assert_eq!(goals_of(vec![Shape::Polygon { vertices_m: Vec::new() }]), Vec::<u64>::new());
    assert_eq!(goal_lanelets(&[], &problem_with_goals(vec![Some(GoalPosition::Shapes(vec![]))])), Vec::<u64>::new());
}

#[test]
fn a_polygon_goal_centre_divides_both_coordinate_sums_by_the_vertex_count() {
    // Three lanes along x: 3 (y -3.5..0), 1 (0..3.5) and, beyond a gap, 4 (7..10.5).
    let lanelets = vec![
        along_x(1, [0.0, 100.0], [0.0, 3.5]),
        along_x(3, [0.0, 100.0], [-3.5, 0.0]),
        along_x(4, [0.0, 100.0], [7.0, 10.5]),
    ];
    let goals = |vertices_m: Vec<[f64; 2]>| {
        let shapes = vec![Shape::Polygon { vertices_m }];
        goal_lanelets(&lanelets, &problem_with_goals(vec![Some(GoalPosition::Shapes(shapes))]))
    };
    // Vertex sums (75, 3): the centre (25, 1) is on lanelet 1 only.
    assert_eq!(goals(vec![[10.0, 0.5], [40.0, 0.5], [25.0, 2.0]]), vec![1]);
    // Vertex sums (240, 27): the centre (80, 9) is on lanelet 4.
    assert_eq!(goals(vec![[60.0, 8.0], [90.0, 8.0], [90.0, 11.0]]), vec![4]);
}
