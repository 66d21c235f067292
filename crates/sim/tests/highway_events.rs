//! The highway world's traffic against the ego's own motion: traffic sees an ego that straddles a
//! line in both lanes, and a scripted cut-in never appears in the lane the ego is entering.

use common::checked::{Finite, NonNegative, Positive};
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

/// The cutter of a cut-in fired with the ego at `d_m` moving sideways at about `d_dot_mps`
/// (positive to higher `d`): (the lane it appears in, the lane it changes into).
fn cut_in_lanes(d_m: f64, d_dot_mps: f64) -> (usize, usize) {
    let traffic = TrafficSpec {
        vehicles: 0,
        events: vec![Event::CutIn {
            at_s: NonNegative::new(0.0).expect("non-negative"),
            gap_m: Positive::new(12.0).expect("positive"),
            speed_mps: NonNegative::new(15.0).expect("non-negative"),
        }],
        ..TrafficSpec::default()
    };
    let mut world = world(&traffic);
    let position = world.road.to_cartesian(world.ego.s_m, d_m);
    // d grows to the right of travel: a heading to the right of the road's moves to higher d.
    let heading_rad = world.road.heading_at(world.ego.s_m) - (d_dot_mps / world.ego.speed_mps).asin();
    world.ego.pose = Pose2::new(position.x, position.y, heading_rad);
    world.ego.d_m = d_m;
    world.step(None);
    let cutter = world.traffic.vehicles.iter().find(|v| v.id >= 2000).expect("the cutter appeared");
    let lanes = world.road.lanes();
    (lanes.lane_of(cutter.d_m).expect("on the road"), cutter.lane)
}

#[test]
fn a_cut_in_never_appears_in_the_lane_the_ego_is_entering() {
    // Keeping lane 1: from the left, into lane 1 (as always).
    assert_eq!(cut_in_lanes(6.0, 0.0), (0, 1));
    // Half-way out of lane 0 into lane 1 (its body still in lane 0): the cutter comes from lane 2
    // into lane 1, not from lane 1 into lane 0 (appearing 12 m ahead in the ego's path).
    assert_eq!(cut_in_lanes(3.0, 1.5), (2, 1));
    // Leaving lane 1 for lane 0, an outer lane whose only neighbour the ego is leaving: the
    // cutter comes from the lane left behind, ahead of the ego, into lane 0.
    assert_eq!(cut_in_lanes(5.0, -1.5), (1, 0));
    // Drifting within noise (below the signal speed): the lane of the centre.
    assert_eq!(cut_in_lanes(5.0, -0.2), (0, 1));
}
