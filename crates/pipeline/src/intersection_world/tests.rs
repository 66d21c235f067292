//! Tests of the intersection world, its training, prediction and planner.

use super::*;
use std::path::Path;

fn shipped() -> LoadedScenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/intersection.ron");
    crate::scenario::load(&path).unwrap()
}

#[test]
fn traffic_alone_never_collides_and_every_manoeuvre_is_learned() {
    let loaded = shipped();
    let spec = loaded.scenario.intersection.clone().unwrap();
    let geometry = Arc::new(JunctionGeometry::new(&spec));
    let model = train(&loaded, &geometry).unwrap();
    assert_eq!(model.clustering.clusters.len(), 12, "one cluster per approach and manoeuvre");
    assert!(model.purity > 0.99, "purity {}", model.purity);
    let distinct: BTreeSet<PathKind> = model.labels.iter().copied().collect();
    assert_eq!(distinct.len(), 12);
    let mut world =
        IntersectionWorld::new(&spec, geometry, 99, None, loaded.scenario.traffic.idm, loaded.scenario.sensors);
    for _ in 0..(300.0 / TICK_S) as usize {
        world.step(None);
    }
    assert!(world.spawned > 50, "{} vehicles", world.spawned);
    assert_eq!(world.traffic_collisions, 0);
}

#[test]
fn a_recorded_run_writes_every_message_it_counts_and_the_report_streams() {
    let (dir, options) = crate::runtime::recording_options("intersection-record");
    let outcome = run_intersection_with_stack(&shipped(), &options).unwrap();
    assert!(outcome.report.intersection.as_ref().unwrap().completed);
    let (messages, topics) = crate::output::run_log::recorded_topics(&dir.join("run.mcap"));
    assert!(messages > 0);
    assert_eq!(messages, outcome.report.recorded_messages, "the count printed is the count written");
    for topic in ["/map", "/scene", "/ego/pose", "/prediction/status", "/trajectory/status"] {
        assert!(topics.contains(topic), "{topic} in {topics:?}");
    }
    // No localization and no behavior stage at the junction.
    assert!(!topics.contains("/localization/status") && !topics.contains("/behavior/decision"), "{topics:?}");
    // The series: no speed spike where the ego starts its next crossing far from the last.
    let series = std::fs::read_to_string(dir.join("report").join(crate::output::replay::SERIES_FILE)).unwrap();
    for line in series.lines() {
        let value: serde_json::Value = serde_json::from_str(line).unwrap();
        let speed_mps = value["v"].as_f64().unwrap();
        assert!(speed_mps <= 1.05 * outcome.report.max_speed_mps + 0.1, "{line}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_outline_is_closed_and_its_kerbs_keep_off_the_lanes() {
    let loaded = shipped();
    let spec = loaded.scenario.intersection.clone().unwrap();
    let geometry = JunctionGeometry::new(&spec);
    let lines = geometry.outline(spec.approach_length_m.get());
    // The outline's two halves first and last, four centre lines between them.
    assert_eq!(lines.len(), 6);
    assert!(lines[0].edge && lines[5].edge && lines[1..5].iter().all(|line| !line.edge));
    let (first, last) = (&lines[0].points, &lines[5].points);
    assert!(first.last().unwrap().distance(last[0]) < 3.0 * geometry.lane_width_m, "the halves join");
    assert!(last.last().unwrap().distance(first[0]) < 1e-9, "the outline is closed");
    // Every path's centre stays inside the kerbs (its turns drift 0.15 lanes towards them),
    // apart from the roads' far ends, where the outline closes across the roads.
    let far_m = geometry.half_size_m + spec.approach_length_m.get();
    let kerb_points: Vec<Vec2> = first.iter().chain(last.iter()).copied().collect();
    for path in &geometry.paths {
        for point in path.points.iter().filter(|p| p.x.abs().max(p.y.abs()) < far_m - 1.0) {
            let nearest_m = kerb_points
                .windows(2)
                .map(|w| {
                    let (a, b) = (w[0], w[1]);
                    let t = ((*point - a).dot(b - a) / (b - a).dot(b - a).max(1e-12)).clamp(0.0, 1.0);
                    point.distance(a + (b - a) * t)
                })
                .fold(f64::INFINITY, f64::min);
            assert!(nearest_m > 0.3 * geometry.lane_width_m, "{:?} at {point:?}: {nearest_m} m", path.kind);
        }
    }
}

#[test]
fn predictions_are_normalised_per_object() {
    let loaded = shipped();
    let spec = loaded.scenario.intersection.clone().unwrap();
    let geometry = Arc::new(JunctionGeometry::new(&spec));
    let model = Arc::new(train(&loaded, &geometry).unwrap());
    let mut stage = ClusterPrediction::new(model, spec.matcher_sigma_m.get(), spec.prediction_horizon_s.get());
    let mut world = IntersectionWorld::for_scenario(&loaded).unwrap();
    let mut checked = 0;
    for tick in 0..(120.0 / TICK_S) as usize {
        world.step(None);
        if tick % 5 == 0 {
            let mut list = world.object_list();
            if tick == 500 {
                // Bad input is skipped, not propagated.
                if let Some(first) = list.objects.first_mut() {
                    first.x_m = f64::NAN;
                }
            }
            let predictions = stage.step(list);
            for object in &predictions.objects {
                let total: f64 = object.trajectories.iter().map(|t| t.probability).sum();
                assert!((total - 1.0).abs() < 1e-9, "{total}");
                assert!(object.trajectories.iter().all(|t| !t.points.is_empty() && t.probability > 0.0));
                checked += 1;
            }
        }
    }
    assert!(checked > 100, "{checked}");
}

// Regression: a vehicle granted while the ego approached, then stuck behind the ego waiting at
// its stop line, held the junction for ever; the ego waited for the traffic it blocked.
#[test]
fn a_grant_is_given_back_behind_the_waiting_ego() {
    let loaded = shipped();
    let mut world = IntersectionWorld::for_scenario(&loaded).unwrap();
    let route = world.ego.unwrap().route;
    let stop_line_s_m = world.geometry.path(route).stop_line_s_m;
    if let Some(ego) = &mut world.ego {
        ego.s_m = stop_line_s_m - STOP_MARGIN_M - 0.5 * ego.length_m;
        ego.speed_mps = 0.0;
        ego.pose = world.geometry.path(route).pose_at(ego.s_m);
    }
    let behind = PathKind { approach: route.approach, turn: Turn::Straight };
    world.cars.push(Car {
        id: 500,
        path: behind.index(),
        s_m: stop_line_s_m - 15.0,
        speed_mps: 0.0,
        accel_mps2: 0.0,
        desired_mps: 10.0,
        granted: true,
        requested_at_s: Some(0.0),
    });
    assert!(!world.ego_holds());
    world.step(None);
    let car = world.cars.iter().find(|c| c.id == 500).unwrap();
    assert!(!car.granted, "the grant is given back while the ego waits ahead");
}

#[test]
fn a_yielding_profile_stops_before_the_line_within_the_comfort_limits() {
    let spec: IntersectionSpec = ron::from_str("IntersectionSpec()").unwrap();
    let geometry = JunctionGeometry::new(&spec);
    let path = geometry.path(PathKind { approach: Approach::South, turn: Turn::Left });
    let target = path.stop_line_s_m - STOP_MARGIN_M - 2.25;
    let profile = simulate_profile(path, (2.25, 11.0, 0.0), Some(target), None, 20.0);
    let last = *profile.s_m.last().unwrap();
    assert!(last <= target + 0.3 && last > target - 3.0, "stopped at {last}, target {target}");
    assert!(*profile.speed_mps.last().unwrap() < 0.05);
    for w in profile.accel_mps2.windows(2) {
        assert!(((w[1] - w[0]) / TICK_S).abs() <= EGO_MAX_JERK_MPS3 + 1e-9);
    }
    assert!(profile.accel_mps2.iter().all(|a| (-EGO_MAX_DECEL_MPS2..=EGO_MAX_ACCEL_MPS2).contains(a)));
    // Going: through the turn below the lateral limit.
    let go = simulate_profile(path, (2.25, 11.0, 0.0), None, None, 20.0);
    assert!(*go.s_m.last().unwrap() > path.box_exit_s_m);
}
