//! The Frenet road on the Udacity highway map: round trips, seam handling and smoothness.

use common::frenet::{Closure, FrenetRoad, Lanes};
use common::testdata::data_path;
use common::units::angle_diff;

const UDACITY_LOOP_M: f64 = 6945.554;

fn udacity_road() -> Option<FrenetRoad> {
    let path = data_path("highway/highway_map.csv")?;
    Some(
        FrenetRoad::load_waypoints(&path, Closure::Closed { length_m: Some(UDACITY_LOOP_M) }, Lanes::default())
            .expect("the Udacity map loads"),
    )
}

#[test]
fn round_trip_within_a_millimetre_everywhere() {
    let Some(road) = udacity_road() else { return };
    assert_eq!(road.length_m(), UDACITY_LOOP_M);
    let mut worst_m: f64 = 0.0;
    let steps = 7000;
    for i in 0..steps {
        let s = UDACITY_LOOP_M * i as f64 / steps as f64;
        for d in [-12.0, -6.0, -2.0, 0.0, 2.0, 6.0, 10.0, 12.0] {
            let point = road.to_cartesian(s, d);
            for hint in [None, Some(s + 3.0)] {
                let back = road.to_frenet(point, hint).unwrap();
                let error = road.s_delta(back.s_m, s).abs().max((back.d_m - d).abs());
                worst_m = worst_m.max(error);
                assert!(back.s_m >= 0.0 && back.s_m < UDACITY_LOOP_M, "s not wrapped: {back:?}");
            }
        }
    }
    println!("worst round-trip error {worst_m:.3e} m");
    assert!(worst_m < 1e-3, "worst round-trip error {worst_m} m");
}

#[test]
fn heading_and_curvature_are_continuous_including_the_seam() {
    let Some(road) = udacity_road() else { return };
    let step = 0.05;
    let mut s = -10.0;
    let mut previous = road.frame_at(s);
    let mut max_heading_jump: f64 = 0.0;
    let mut max_curvature_jump: f64 = 0.0;
    while s < UDACITY_LOOP_M + 10.0 {
        s += step;
        let frame = road.frame_at(s);
        max_heading_jump = max_heading_jump.max(angle_diff(frame.heading_rad, previous.heading_rad).abs());
        max_curvature_jump = max_curvature_jump.max((frame.curvature_1pm - previous.curvature_1pm).abs());
        previous = frame;
    }
    // Over 5 cm, heading changes by at most |kappa| * 0.05 and curvature by its derivative * 0.05.
    assert!(max_heading_jump < 1e-3, "heading jump {max_heading_jump}");
    assert!(max_curvature_jump < 1e-4, "curvature jump {max_curvature_jump}");
    // The data's normals (dx, dy) agree with the spline's right normal at the waypoints.
    let text = std::fs::read_to_string(data_path("highway/highway_map.csv").unwrap()).unwrap();
    for line in text.lines() {
        let v: Vec<f64> = line.split_whitespace().map(|f| f.parse().unwrap()).collect();
        let frame = road.frame_at(v[2]);
        assert!((frame.point.x - v[0]).abs() < 1e-6 && (frame.point.y - v[1]).abs() < 1e-6);
        let agreement = frame.normal_right.x * v[3] + frame.normal_right.y * v[4];
        assert!(agreement > 0.99, "normal disagrees at s = {}: {agreement}", v[2]);
    }
    let worst_scale = (0..7000).map(|i| (road.frame_at(i as f64).speed_scale - 1.0).abs()).fold(0.0, f64::max);
    println!("worst |ds_arc/ds - 1| = {worst_scale:.2e}");
    assert!(worst_scale < 0.01);
}
