//! The model's small helpers, checked in this crate (a first cargo-mutants sample found them
//! covered only by `sim` and `pipeline` tests): shape outlines, intervals, the max-speed sign ids,
//! error locations, centre lines and an obstacle's time span. The lookups by id are checked in
//! `bad_input.rs` on its valid scenario.

use commonroad::{Interval, Location, Shape, max_speed_sign_id};

fn close(a: [f64; 2], b: [f64; 2]) -> bool {
    (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12
}

#[test]
fn a_rectangle_outline_is_its_four_corners_turned_about_its_centre() {
    let shape = Shape::Rectangle { length_m: 4.0, width_m: 2.0, center_m: [10.0, -3.0], orientation_rad: 0.0 };
    let corners = shape.outline(0);
    let expected = [[12.0, -2.0], [8.0, -2.0], [8.0, -4.0], [12.0, -4.0]];
    assert_eq!(corners.len(), 4);
    assert!(corners.iter().zip(expected).all(|(&c, e)| close(c, e)), "{corners:?}");
    let turned = Shape::Rectangle {
        length_m: 4.0,
        width_m: 2.0,
        center_m: [1.0, 1.0],
        orientation_rad: std::f64::consts::FRAC_PI_2,
    };
    let expected = [[0.0, 3.0], [0.0, -1.0], [2.0, -1.0], [2.0, 3.0]];
    let corners = turned.outline(0);
    assert!(corners.iter().zip(expected).all(|(&c, e)| close(c, e)), "{corners:?}");
}

#[test]
fn a_circle_outline_has_the_asked_points_at_its_radius_and_at_least_four() {
    let shape = Shape::Circle { radius_m: 2.0, center_m: [5.0, 7.0] };
    let points = shape.outline(12);
    assert_eq!(points.len(), 12);
    assert!(close(points[0], [7.0, 7.0]) && close(points[3], [5.0, 9.0]), "{points:?}");
    for p in &points {
        assert!(((p[0] - 5.0).hypot(p[1] - 7.0) - 2.0).abs() < 1e-12, "{p:?}");
    }
    let few = shape.outline(1);
    assert_eq!(few.len(), 4);
    assert!(close(few[1], [5.0, 9.0]) && close(few[2], [3.0, 7.0]), "{few:?}");
}

#[test]
fn a_polygon_outline_is_its_vertices() {
    let vertices = vec![[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]];
    assert_eq!(Shape::Polygon { vertices_m: vertices.clone() }.outline(8), vertices);
}

#[test]
fn an_interval_contains_both_ends_and_nothing_outside() {
    let interval = Interval { start: 2.0, end: 5.0 };
    assert!(interval.contains(2.0) && interval.contains(3.5) && interval.contains(5.0));
    assert!(!interval.contains(1.999) && !interval.contains(5.001));
    let point = Interval { start: 7_u32, end: 7 };
    assert!(point.contains(7) && !point.contains(6) && !point.contains(8));
}

#[test]
fn the_max_speed_sign_id_follows_the_country_and_falls_back_to_germany() {
    for (country, id) in [
        ("USA", "R2-1"),
        ("PRI", "R2-1"),
        ("ESP", "r301"),
        ("RUS", "3.24"),
        ("ARG", "R15"),
        ("BEL", "C43"),
        ("FRA", "B14"),
        ("GRC", "Ρ-32"),
        ("HRV", "B31"),
        ("DEU", "274"),
        ("ZAM", "274"),
        ("XYZ", "274"),
    ] {
        assert_eq!(max_speed_sign_id(country), id, "{country}");
    }
}

#[test]
fn a_location_reads_file_line_column() {
    let location = Location { file: "a.xml".into(), line: 12, column: 5 };
    assert_eq!(location.to_string(), "a.xml:12:5");
}

fn lanelet(left_bound: Vec<[f64; 2]>, right_bound: Vec<[f64; 2]>) -> commonroad::Lanelet {
    commonroad::Lanelet::with_bounds(1, left_bound, right_bound)
}

#[test]
fn a_centre_line_is_the_mean_of_the_paired_bound_points() {
    let skewed = lanelet(vec![[1.0, 4.0], [5.0, 6.0]], vec![[3.0, 1.0], [7.0, -2.0]]);
    assert_eq!(skewed.centre_line(), vec![[2.0, 2.5], [6.0, 2.0]]);
    assert_eq!(lanelet(Vec::new(), Vec::new()).centre_line(), Vec::<[f64; 2]>::new());
}

#[test]
fn an_obstacle_without_a_trajectory_exists_at_its_initial_step_only() {
    let initial_state = commonroad::State {
        time_step: 5,
        position_m: [1.0, 2.0],
        orientation_rad: 0.0,
        velocity_mps: Some(0.0),
        acceleration_mps2: None,
        yaw_rate_radps: None,
        slip_angle_rad: None,
    };
    let obstacle = commonroad::DynamicObstacle {
        id: 3,
        obstacle_type: commonroad::ObstacleType::Pedestrian,
        shape: Shape::Circle { radius_m: 0.4, center_m: [0.0, 0.0] },
        initial_state,
        trajectory: Vec::new(),
        source_line: 0,
    };
    assert_eq!(obstacle.final_time_step(), 5);
    assert_eq!(obstacle.state_at(5), Some(initial_state));
    assert_eq!((obstacle.state_at(4), obstacle.state_at(6)), (None, None));
}
