//! proptest strategies for the common types, for the property suites of every crate.
//!
//! Enabled with the `proptest-support` feature. Strategies are free functions, as in nalgebra's
//! `proptest-support`, so suites compose them: `(pose(100.0), finite(-5.0, 5.0))`.

use crate::frenet::{Closure, FrenetRoad, Lanes, Waypoint};
use crate::geometry::{OrientedBox, Pose2, Transform2, Vec2};
use crate::maps::{Landmark, LandmarkMap};
use crate::messages::TrackedObject;
use proptest::prelude::*;

/// A finite number in [lo, hi).
pub fn finite(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    lo..hi
}

/// A point with coordinates in [-extent, extent).
pub fn point(extent_m: f64) -> impl Strategy<Value = Vec2> {
    (-extent_m..extent_m, -extent_m..extent_m).prop_map(|(x, y)| Vec2::new(x, y))
}

/// A pose with position in [-extent, extent) and any heading.
pub fn pose(extent_m: f64) -> impl Strategy<Value = Pose2> {
    (-extent_m..extent_m, -extent_m..extent_m, -std::f64::consts::PI..std::f64::consts::PI)
        .prop_map(|(x, y, h)| Pose2::new(x, y, h))
}

/// A rigid transform with translation in [-extent, extent).
pub fn transform(extent_m: f64) -> impl Strategy<Value = Transform2> {
    pose(extent_m).prop_map(|p| p.to_transform())
}

/// An oriented box near the origin with sides between 0.5 and 6 m.
pub fn oriented_box(extent_m: f64) -> impl Strategy<Value = OrientedBox> {
    (pose(extent_m), 0.5f64..6.0, 0.5f64..3.0).prop_map(|(p, l, w)| OrientedBox::new(p.position(), p.heading_rad, l, w))
}

/// A landmark map of 1..max landmarks within [-extent, extent).
pub fn landmark_map(max_landmarks: usize, extent_m: f64) -> impl Strategy<Value = LandmarkMap> {
    proptest::collection::vec(point(extent_m), 1..max_landmarks.max(2)).prop_map(|points| {
        LandmarkMap::new(
            points.into_iter().enumerate().map(|(i, p)| Landmark { id: i as u32 + 1, x_m: p.x, y_m: p.y }).collect(),
        )
    })
}

/// A tracked object on a road of length `road_length_m` with `lanes`.
pub fn tracked_object(road_length_m: f64, lanes: Lanes) -> impl Strategy<Value = TrackedObject> {
    (0u32..1000, 0.0..road_length_m, 0.0..lanes.total_width_m(), 0.0f64..40.0, -2.0f64..2.0).prop_map(
        |(id, s_m, d_m, speed, lateral)| TrackedObject {
            id,
            x_m: s_m,
            y_m: -d_m,
            vx_mps: speed,
            vy_mps: -lateral,
            s_m,
            d_m,
            length_m: 4.5,
            width_m: 2.0,
        },
    )
}

/// A closed, wobbly loop: a circle of radius 150..400 m with a radial wave, sampled at 40..120
/// waypoints. Curvature radius stays above 60 m, so |d| <= 12 m projects uniquely.
pub fn generated_loop() -> impl Strategy<Value = FrenetRoad> {
    (150.0f64..400.0, 0.0f64..0.05, 2u32..5, 40usize..120).prop_map(|(radius, wobble, waves, count)| {
        let mut points: Vec<Vec2> = (0..count)
            .map(|i| {
                let angle = std::f64::consts::TAU * i as f64 / count as f64;
                let r = radius * (1.0 + wobble * (f64::from(waves) * angle).sin());
                Vec2::new(r * angle.cos(), r * angle.sin())
            })
            .collect();
        points.dedup();
        let mut s_m = 0.0;
        let mut waypoints = Vec::with_capacity(points.len());
        for (i, p) in points.iter().enumerate() {
            if i > 0 {
                s_m += p.distance(points[i - 1]);
            }
            waypoints.push(Waypoint { x_m: p.x, y_m: p.y, s_m });
        }
        FrenetRoad::from_waypoints(&waypoints, Closure::Closed { length_m: None }, Lanes::default())
            .expect("generated loops are valid")
    })
}
