//! Tests of the highway world built from the shipped scenarios: consistency, the speed traffic
//! allows, plan sampling, scripted events.

#[cfg(test)]
mod tests {
    use common::messages::{TrackedObject, Trajectory};
    use common::time::Stamp;
    use pipeline::runtime::highway::world_of;
    use sim::highway::World;
    use std::path::Path;

    fn highway() -> World {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/highway.ron");
        world_of(&pipeline::scenario::load(&path).unwrap()).unwrap()
    }

    #[test]
    fn the_default_scenario_builds_a_consistent_world() {
        let mut world = highway();
        assert!(world.road.is_closed());
        // Two 800 m and two 400 m straights, four corners of two 80 m clothoids and an arc.
        let corner = |radius_m: f64| 160.0 + radius_m * (std::f64::consts::FRAC_PI_2 - 80.0 / radius_m);
        let expected_m = 2.0 * (800.0 + 400.0) + 2.0 * (corner(300.0) + corner(250.0));
        assert!((world.road.length_m() - expected_m).abs() < 1e-6, "{} vs {expected_m}", world.road.length_m());
        assert_eq!(world.traffic.vehicles.len(), 30);
        assert!(world.collisions().is_empty());
        assert!(world.landmarks.len() > 300);
        let input = world.localization_input();
        assert!(input.gps.is_some() && !input.observations.is_empty());
        // Observations are in the vehicle frame: mapped back, each lies near a landmark.
        let map_from_vehicle = world.ego.pose.to_transform();
        for observation in &input.observations {
            let (_, distance_squared) = world.landmarks.nearest(map_from_vehicle * *observation).unwrap();
            assert!(distance_squared.sqrt() < 2.0);
        }
        let objects = world.object_list();
        assert!(objects.objects.iter().all(TrackedObject::is_finite));
        // Coasting with no plan keeps the ego in its lane.
        for _ in 0..50 {
            world.step(None);
        }
        assert!((world.ego.d_m - 6.0).abs() < 1e-6);
        assert_eq!(world.starved_ticks, 50);
    }

    #[test]
    fn the_speed_traffic_allows_counts_a_blocked_neighbouring_lane() {
        let mut world = highway();
        let lanes = world.road.lanes();
        let limit_mps = world.speed_limit_mps;
        let s_m = world.ego.s_m;
        // The ego in lane 1 behind a 15 m/s leader 25 m ahead; lane 0 free, lane 2 has a 14 m/s
        // car 3 m behind the ego's centre (beside it: a merge there is blocked).
        world.traffic.vehicles = vec![
            sim::traffic::Vehicle::in_lane(1, s_m + 25.0, 1, lanes, 15.0),
            sim::traffic::Vehicle::in_lane(2, s_m - 3.0, 2, lanes, 14.0),
        ];
        assert_eq!(world.traffic_allowed_speed_mps(), limit_mps, "lane 0 is free");
        world.traffic.vehicles.push(sim::traffic::Vehicle::in_lane(3, s_m + 40.0, 0, lanes, 16.0));
        assert_eq!(world.traffic_allowed_speed_mps(), 16.0, "lane 0 allows its leader's speed");
        // Lane 0's leader gone, a car close behind in lane 0 blocks a merge there; the car in
        // lane 2 does too, so the ego's own lane allows the most.
        world.traffic.vehicles[2] = sim::traffic::Vehicle::in_lane(3, s_m - 8.0, 0, lanes, 13.0);
        assert_eq!(world.traffic_allowed_speed_mps(), 15.0);
        // Far enough behind (more than 4 m + 1 s x 13 m/s bumper to bumper) it does not.
        world.traffic.vehicles[2] = sim::traffic::Vehicle::in_lane(3, s_m - 30.0, 0, lanes, 13.0);
        assert_eq!(world.traffic_allowed_speed_mps(), limit_mps);
    }

    #[test]
    fn point_at_interpolates_and_refuses_outside() {
        let point = |k: i64, x: f64| common::messages::TrajectoryPoint {
            stamp: Stamp::from_nanos(k * 20_000_000),
            x_m: x,
            y_m: 0.0,
            heading_rad: 0.0,
            speed_mps: 10.0,
            accel_mps2: 0.0,
            curvature_1pm: 0.0,
        };
        let plan =
            Trajectory { stamp: Stamp::ZERO, points: vec![point(1, 0.2), point(2, 0.4)], health: Default::default() };
        let (pose, _) = Trajectory::sample_at(&plan, Stamp::from_nanos(30_000_000)).unwrap();
        assert!((pose.x_m - 0.3).abs() < 1e-12);
        assert!(Trajectory::sample_at(&plan, Stamp::from_nanos(20_000_000)).is_some());
        assert!(Trajectory::sample_at(&plan, Stamp::from_nanos(10_000_000)).is_none());
        assert!(Trajectory::sample_at(&plan, Stamp::from_nanos(50_000_000)).is_none());
    }
}

#[cfg(test)]
mod event_tests {
    use pipeline::runtime::highway::world_of;
    use std::path::Path;

    #[test]
    fn cut_in_and_hard_brake_fire_at_their_time() {
        let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/highway.ron"))
            .unwrap()
            .replace(
                "traffic: TrafficSpec(vehicles: 30, speed_min_mps: 14.0, speed_max_mps: 21.0),",
                "traffic: TrafficSpec(vehicles: 0, events: [CutIn(at_s: 1.0, gap_m: 10.0, speed_mps: 8.0), HardBrake(at_s: 2.0, decel_mps2: 6.0, to_speed_mps: 0.0)]),",
            );
        let loaded = pipeline::scenario::parse(&text, "events.ron", Path::new("scenarios")).unwrap();
        let mut world = world_of(&loaded).unwrap();
        assert!(world.traffic.vehicles.is_empty());
        for _ in 0..60 {
            world.step(None);
        }
        assert_eq!(world.traffic.vehicles.len(), 1, "the cut-in vehicle appeared");
        let cutter = world.traffic.vehicles[0];
        assert_eq!(cutter.lane, 1, "it moves into the ego's lane");
        let speed_before = cutter.speed_mps;
        // The brake fires at 2.0 s; by 3.2 s it has shed 6 m/s^2 for 1.2 s.
        for _ in 0..100 {
            world.step(None);
        }
        let braked = world.traffic.vehicles[0];
        assert!(braked.speed_mps < speed_before - 6.5, "{} -> {}", speed_before, braked.speed_mps);
        assert!((braked.d_m - 6.0).abs() < 1e-9, "the lane change completed");
    }
}
