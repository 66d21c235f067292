//! Tests of the intersection run: training, the prediction and planner stages, the recording.

mod support;
use sim::TICK_S;
use sim::intersection::{IntersectionWorld, PathKind};
use std::sync::Arc;

use pipeline::runtime::intersection::*;
use pipeline::runtime::stage_thread::Stage;
use pipeline::runtime::stages::intersection::{ClusterPrediction, simulate_profile, train};
use pipeline::scenario::LoadedScenario;
use sim::intersection::world::{EGO_LIMITS, STOP_MARGIN_M};
use sim::intersection::{Approach, IntersectionSpec, JunctionGeometry, JunctionTurn};
use std::collections::BTreeSet;
use std::path::Path;

fn shipped() -> LoadedScenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/intersection.ron");
    pipeline::scenario::load(&path).expect("valid test input")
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
    let (dir, options) = support::recording_options("intersection-record");
    let outcome = run_intersection_with_stack(&shipped(), &options).unwrap();
    assert!(outcome.report.intersection.as_ref().unwrap().completed);
    let (messages, topics) = output::recording::recorded_topics(&dir.join("run.mcap")).expect("a readable recording");
    assert!(messages > 0);
    assert_eq!(messages, outcome.report.recorded_messages, "the count printed is the count written");
    for topic in ["/map", "/scene", "/ego/pose", "/prediction/status", "/trajectory/status"] {
        assert!(topics.contains(topic), "{topic} in {topics:?}");
    }
    // No localization and no behavior stage at the junction.
    assert!(!topics.contains("/localization/status") && !topics.contains("/behavior/decision"), "{topics:?}");
    // The series: no speed spike where the ego starts its next crossing far from the last.
    let series = std::fs::read_to_string(dir.join("report").join(output::replay::SERIES_FILE)).unwrap();
    for line in series.lines() {
        let value: serde_json::Value = serde_json::from_str(line).unwrap();
        let speed_mps = value["v"].as_f64().unwrap();
        assert!(speed_mps <= 1.05 * outcome.report.max_speed_mps + 0.1, "{line}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn predictions_are_normalised_per_object() {
    let loaded = shipped();
    let spec = loaded.scenario.intersection.clone().unwrap();
    let geometry = Arc::new(JunctionGeometry::new(&spec));
    let model = Arc::new(train(&loaded, &geometry).unwrap());
    let mut stage = ClusterPrediction::new(model, spec.matcher_sigma_m.get(), spec.prediction_horizon_s.get());
    let mut world = pipeline::scenario::intersection::world_of(&loaded).unwrap();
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

#[test]
fn a_yielding_profile_stops_before_the_line_within_the_comfort_limits() {
    let spec: IntersectionSpec = ron::from_str("IntersectionSpec()").unwrap();
    let geometry = JunctionGeometry::new(&spec);
    let path = geometry.path(PathKind { approach: Approach::South, turn: JunctionTurn::Left });
    let target = path.stop_line_s_m - STOP_MARGIN_M - 2.25;
    let profile = simulate_profile(path, (2.25, 11.0, 0.0), Some(target), None, 20.0);
    let last = *profile.s_m.last().unwrap();
    assert!(last <= target + 0.3 && last > target - 3.0, "stopped at {last}, target {target}");
    assert!(*profile.speed_mps.last().unwrap() < 0.05);
    for w in profile.accel_mps2.windows(2) {
        assert!(((w[1] - w[0]) / TICK_S).abs() <= EGO_LIMITS.max_jerk_mps3 + 1e-9);
    }
    assert!(profile.accel_mps2.iter().all(|a| (-EGO_LIMITS.max_decel_mps2..=EGO_LIMITS.max_accel_mps2).contains(a)));
    // Going: through the turn below the lateral limit.
    let go = simulate_profile(path, (2.25, 11.0, 0.0), None, None, 20.0);
    assert!(*go.s_m.last().unwrap() > path.box_exit_s_m);
}
