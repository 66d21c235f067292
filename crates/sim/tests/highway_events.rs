//! The highway world's traffic against the ego's own motion: traffic sees an ego that straddles a
//! line in both lanes.

use common::checked::{Finite, NonNegative};
use common::frenet::{FrenetRoad, Lanes};
use common::geometry::Pose2;
use common::maps::LandmarkMap;
use common::road_geometry::{RoadGeometry, Segment};
use sim::highway::{HighwaySetup, Landmarks, World};
use sim::spec::{EgoSpec, Event, SensorSpec, TrafficSpec};

fn straight_road() -> FrenetRoad {
    let geometry = RoadGeometry {
        start: Pose2::new(0.0, 0.0, 0.0),
        segments: vec![Segment::Straight { length_m: 2000.0 }],
        closed: false,
    };
    geometry.build(Lanes { count: 3, width_m: 4.0 }).expect("a straight road builds")
}

fn world(traffic: &TrafficSpec) -> World {
    World::new(HighwaySetup {
        seed: 1,
        road: straight_road(),
        speed_limit_mps: 25.0,
        landmarks: Landmarks::Given(LandmarkMap::new(Vec::new())),
        ego: EgoSpec {
            start_s_m: NonNegative::new(100.0).expect("non-negative"),
            start_lane: 1,
            start_speed_mps: NonNegative::new(20.0).expect("non-negative"),
            ..EgoSpec::default()
        },
        traffic,
        sensors: SensorSpec::default(),
    })
    .expect("the world builds")
}

/// Puts the ego at lateral offset `d_m` (heading along the road) and lets it coast `ticks`.
fn coast_at(world: &mut World, d_m: f64, ticks: usize) {
    let position = world.road.to_cartesian(world.ego.s_m, d_m);
    world.ego.pose = Pose2::new(position.x, position.y, world.road.heading_at(world.ego.s_m));
    world.ego.d_m = d_m;
    for _ in 0..ticks {
        world.step(None);
    }
}

#[test]
fn traffic_follows_an_ego_that_straddles_into_its_lane() {
    // One car 40 m behind the ego in lane 2, faster than it.
    let traffic = TrafficSpec {
        vehicles: 0,
        events: vec![Event::SlowTruck {
            s_m: Finite::new(60.0).expect("finite"),
            lane: 2,
            speed_mps: NonNegative::new(24.0).expect("non-negative"),
        }],
        ..TrafficSpec::default()
    };
    let speed_after = |ego_d_m: f64| {
        let mut world = world(&traffic);
        coast_at(&mut world, ego_d_m, 50);
        world.traffic.vehicles[0].speed_mps
    };
    let free = speed_after(6.0);
    let straddling = speed_after(7.8);
    assert!(free > 23.9, "an ego in lane 1 does not slow lane 2: {free}");
    assert!(straddling < free - 0.5, "an ego over the line is followed in lane 2: {straddling} vs {free}");
}
