//! Scenario tests of the predictor: lane keeping, a synthetic lane change detected before the
//! line crossing (with the evaluation helpers' lead time), stopped objects, NaN input, objects
//! that leave and re-enter range, and lane changes only towards existing lanes.

use common::frenet::{FrenetRoad, Lanes};
use common::messages::{Maneuver, ObjectList, Predictions, TrackedObject};
use common::polynomial::{AxisState, Polynomial};
use common::road_geometry::RoadGeometry;
use common::{Stamp, Vec2};
use prediction::evaluation::{IntentSample, TruthPoint, displacement_errors, evaluate_lane_changes};
use prediction::predictor::{maneuver_probability, most_likely};
use prediction::{Predictor, PredictorConfig};

fn road() -> FrenetRoad {
    RoadGeometry::stadium(1000.0, 200.0).build(Lanes::default()).expect("the stadium builds")
}

/// An object at Frenet (s, d) moving with (s_dot, d_dot).
fn object(road: &FrenetRoad, id: u32, s_m: f64, d_m: f64, s_dot_mps: f64, d_dot_mps: f64) -> TrackedObject {
    let frame = road.frame_at(s_m);
    let position = road.to_cartesian(s_m, d_m);
    let velocity: Vec2 = frame.tangent * s_dot_mps * frame.speed_scale * (1.0 + frame.curvature_1pm * d_m)
        + frame.normal_right * d_dot_mps;
    TrackedObject {
        id,
        x_m: position.x,
        y_m: position.y,
        vx_mps: velocity.x,
        vy_mps: velocity.y,
        s_m,
        d_m,
        length_m: 4.5,
        width_m: 2.0,
    }
}

fn list(t_s: f64, objects: Vec<TrackedObject>) -> ObjectList {
    ObjectList { stamp: Stamp::from_secs_f64(t_s), objects }
}

fn check_probabilities(predictions: &Predictions) {
    for prediction in &predictions.objects {
        let sum: f64 = prediction.trajectories.iter().map(|t| t.probability).sum();
        assert!((sum - 1.0).abs() < 1e-9, "sum {sum}");
        assert!(prediction.trajectories.iter().all(|t| t.probability.is_finite() && t.probability >= 0.0));
    }
}

#[test]
fn lane_keeping_object_gets_all_maneuvers_with_keep_lane_most_likely() {
    let road = road();
    let mut predictor = Predictor::new(PredictorConfig::default()).unwrap();
    let mut last = None;
    for k in 0..30 {
        let t = 0.1 * k as f64;
        let predictions = predictor.step(&list(t, vec![object(&road, 7, 100.0 + 20.0 * t, 6.0, 20.0, 0.0)]), &road);
        check_probabilities(&predictions);
        assert!(predictions.health.is_nominal());
        last = Some(predictions);
    }
    let predictions = last.unwrap();
    let prediction = &predictions.objects[0];
    assert_eq!(prediction.trajectories.len(), 6, "lane 1 has lanes on both sides");
    let keep = maneuver_probability(prediction, Maneuver::KeepLane);
    let left = maneuver_probability(prediction, Maneuver::LaneChangeLeft);
    assert!(keep > 0.3 && left < 0.1, "keep {keep} left {left}");
    for trajectory in &prediction.trajectories {
        assert_eq!(trajectory.points.len(), 50);
        assert_eq!(trajectory.points[0].stamp, Stamp::from_secs_f64(2.9 + 0.1));
        assert!(trajectory.points.windows(2).all(|w| w[1].sigma_m > w[0].sigma_m), "sigma grows");
        assert!(trajectory.points.iter().all(|p| p.x_m.is_finite() && p.y_m.is_finite()));
    }
    // The most likely trajectory follows the truth closely.
    let best = most_likely(prediction).unwrap();
    let truth: Vec<TruthPoint> = (0..=60)
        .map(|k| {
            let t = 2.9 + 0.1 * k as f64;
            TruthPoint { stamp: Stamp::from_secs_f64(t), position: road.to_cartesian(100.0 + 20.0 * t, 6.0), d_m: 6.0 }
        })
        .collect();
    let errors = displacement_errors(best, predictions.stamp, &truth);
    assert!(errors.fde_5s_m.unwrap() < 1.0, "{errors:?}");
}

#[test]
fn a_lane_change_left_is_predicted_before_the_line_is_crossed() {
    let road = road();
    let mut predictor = Predictor::new(PredictorConfig::default()).unwrap();
    // Lane 1 (d = 6) to lane 0 (d = 2): keep for 3 s, then a 4 s jerk-minimal change; line at d = 4.
    let change = Polynomial::quintic(AxisState::new(6.0, 0.0, 0.0), AxisState::new(2.0, 0.0, 0.0), 4.0).unwrap();
    let mut samples = Vec::new();
    let mut first_confident = None;
    let mut crossing = None;
    for k in 0..100 {
        let t = 0.1 * k as f64;
        let (d, d_dot) = if t < 3.0 {
            (6.0, 0.0)
        } else if t < 7.0 {
            (change.position(t - 3.0), change.velocity(t - 3.0))
        } else {
            (2.0, 0.0)
        };
        let predictions = predictor.step(&list(t, vec![object(&road, 1, 50.0 + 18.0 * t, d, 18.0, d_dot)]), &road);
        check_probabilities(&predictions);
        let prediction = &predictions.objects[0];
        let p_left = maneuver_probability(prediction, Maneuver::LaneChangeLeft);
        if p_left > 0.8 && first_confident.is_none() {
            first_confident = Some(t);
        }
        if d < 4.0 && crossing.is_none() {
            crossing = Some(t);
        }
        samples.push(IntentSample {
            stamp: predictions.stamp,
            p_left,
            p_right: maneuver_probability(prediction, Maneuver::LaneChangeRight),
            d_m: d,
        });
    }
    let (first, crossing) = (first_confident.expect("a confident left intent"), crossing.unwrap());
    assert!(first < crossing - 0.5, "confident at {first} s, crossing at {crossing} s");
    let scores = evaluate_lane_changes(&samples, Lanes::default(), 0.8, 5.0);
    assert_eq!(scores.crossings, 1);
    assert_eq!(scores.recall(), 1.0);
    assert_eq!(scores.precision(), 1.0, "{scores:?}");
    println!("lane change left: confident {first:.1} s, crossing {crossing:.1} s, lead {:?}", scores.lead_times_s);
}

#[test]
fn stopped_and_slow_objects_are_predicted() {
    let road = road();
    let mut predictor = Predictor::new(PredictorConfig::default()).unwrap();
    for k in 0..10 {
        let t = 0.1 * k as f64;
        let objects = vec![object(&road, 1, 300.0, 2.0, 0.0, 0.0), object(&road, 2, 400.0, 10.0, 0.5, 0.0)];
        let predictions = predictor.step(&list(t, objects), &road);
        assert_eq!(predictions.objects.len(), 2);
        check_probabilities(&predictions);
        for prediction in &predictions.objects {
            assert!(!prediction.trajectories.is_empty());
            for trajectory in &prediction.trajectories {
                let last = trajectory.points.last().unwrap();
                assert!((last.s_m - prediction.object.s_m).abs() < 5.0, "{last:?}");
            }
        }
    }
}

#[test]
fn objects_with_nan_fields_are_skipped_and_reported() {
    let road = road();
    let mut predictor = Predictor::new(PredictorConfig::default()).unwrap();
    let mut bad = object(&road, 9, 100.0, 6.0, 20.0, 0.0);
    bad.vx_mps = f64::NAN;
    let predictions = predictor.step(&list(0.0, vec![bad, object(&road, 3, 200.0, 6.0, 20.0, 0.0)]), &road);
    assert_eq!(predictions.objects.len(), 1);
    assert_eq!(predictions.objects[0].object.id, 3);
    assert!(!predictions.health.is_nominal());
    assert!(format!("{:?}", predictions.health).contains("ids [9]"), "{:?}", predictions.health);
}

#[test]
fn objects_leaving_and_reentering_range_are_handled() {
    let road = road();
    let mut predictor = Predictor::new(PredictorConfig::default()).unwrap();
    let at = |t: f64| object(&road, 5, 100.0 + 20.0 * t, 6.0, 20.0, 0.0);
    for k in 0..10 {
        predictor.step(&list(0.1 * k as f64, vec![at(0.1 * k as f64)]), &road);
    }
    // Gone for 2 s (another object keeps the clock going), then back: still tracked, still predicted.
    for k in 10..30 {
        predictor.step(&list(0.1 * k as f64, vec![object(&road, 6, 500.0, 2.0, 10.0, 0.0)]), &road);
    }
    assert_eq!(predictor.tracked_count(), 2);
    let back = predictor.step(&list(3.0, vec![at(3.0)]), &road);
    check_probabilities(&back);
    assert_eq!(back.objects[0].trajectories.len(), 6);
    // Gone for longer than the timeout: forgotten.
    predictor.step(&list(7.0, vec![]), &road);
    assert_eq!(predictor.tracked_count(), 0);
    // Time going backwards resets rather than panics.
    let again = predictor.step(&list(1.0, vec![at(1.0)]), &road);
    check_probabilities(&again);
}

#[test]
fn lane_changes_only_towards_existing_lanes() {
    let road = road();
    let mut predictor = Predictor::new(PredictorConfig::default()).unwrap();
    let predictions = predictor.step(
        &list(0.0, vec![object(&road, 1, 100.0, 2.0, 20.0, 0.0), object(&road, 2, 100.0, 10.0, 20.0, 0.0)]),
        &road,
    );
    let maneuvers = |i: usize| predictions.objects[i].trajectories.iter().map(|t| t.maneuver).collect::<Vec<_>>();
    assert!(!maneuvers(0).contains(&Maneuver::LaneChangeLeft) && maneuvers(0).contains(&Maneuver::LaneChangeRight));
    assert!(!maneuvers(1).contains(&Maneuver::LaneChangeRight) && maneuvers(1).contains(&Maneuver::LaneChangeLeft));
    // Far off the road: only the kinematic models.
    let off = predictor.step(&list(0.1, vec![object(&road, 3, 100.0, -30.0, 20.0, 0.0)]), &road);
    let maneuvers: Vec<Maneuver> = off.objects[0].trajectories.iter().map(|t| t.maneuver).collect();
    assert!(!maneuvers.contains(&Maneuver::KeepLane) && maneuvers.contains(&Maneuver::ConstantVelocity));
}

#[test]
fn bad_configs_are_rejected() {
    let mut config = PredictorConfig { horizon_s: f64::NAN, ..PredictorConfig::default() };
    assert!(Predictor::new(config.clone()).unwrap_err().to_string().contains("horizon_s"));
    config.horizon_s = 5.0;
    config.models.clear();
    assert!(Predictor::new(config).is_err());
    assert_eq!(Predictor::default().config(), &PredictorConfig::default());
}

#[test]
fn noisy_traffic_lane_changes_are_detected_early_with_few_false_alarms() {
    use prediction::evaluation::{LaneChangeScores, evaluate_run};
    use prediction::synthetic::{TrafficConfig, highway_traffic};
    let road = road();
    let (mut total, mut sustained, mut without_intent) =
        (LaneChangeScores::default(), LaneChangeScores::default(), LaneChangeScores::default());
    for seed in 0..5 {
        let scenario = highway_traffic(&road, &TrafficConfig::default(), seed).unwrap();
        let mut predictor = Predictor::new(PredictorConfig::default()).unwrap();
        let run = evaluate_run(&mut predictor, &road, &scenario.lists, &scenario.truth, 10);
        let (scores, errors) = (&run.lane_changes, &run.most_likely);
        println!(
            "seed {seed}: crossings {}, recall {:.2}, precision {:.2}, mean lead {:?} s; ADE/FDE 1 s {:.2?}/{:.2?}, 3 s {:.2?}/{:.2?}, 5 s {:.2?}/{:.2?}",
            scores.crossings,
            scores.recall(),
            scores.precision(),
            scores.mean_lead_time_s(),
            errors.ade_1s_m,
            errors.fde_1s_m,
            errors.ade_3s_m,
            errors.fde_3s_m,
            errors.ade_5s_m,
            errors.fde_5s_m
        );
        assert_eq!(run.degraded_cycles, 0);
        assert!(run.scored > 0);
        total.merge(scores);
        sustained.merge(&run.sustained_lane_changes);
        let mut predictor = Predictor::new(PredictorConfig { intent: None, ..PredictorConfig::default() }).unwrap();
        without_intent.merge(&evaluate_run(&mut predictor, &road, &scenario.lists, &scenario.truth, 0).lane_changes);
    }
    let line = |name: &str, s: &LaneChangeScores| {
        println!(
            "{name}: crossings {}, recall {:.2}, precision {:.2}, mean lead {:?} s",
            s.crossings,
            s.recall(),
            s.precision(),
            s.mean_lead_time_s()
        );
    };
    line("all", &total);
    line("all, sustained", &sustained);
    line("all, without intent", &without_intent);
    assert!(total.crossings >= 20);
    // Measured over seeds 0..5 (23 crossings): recall 1.00, precision 1.00, mean lead 1.27 s
    // (sustained: the same); without the intent fusion recall 0.96, precision 1.00, lead 0.87 s.
    assert!(total.recall() >= 0.95, "{total:?}");
    assert!(total.precision() >= 0.95, "{total:?}");
    assert!(sustained.precision() >= 0.95 && sustained.recall() >= 0.95, "{sustained:?}");
    assert!(total.mean_lead_time_s().unwrap() > 1.0, "{total:?}");
    // The fused intent detects earlier than the estimator alone, at no loss of precision.
    let gain_s = total.mean_lead_time_s().unwrap() - without_intent.mean_lead_time_s().unwrap();
    assert!(gain_s > 0.2 && total.precision() >= without_intent.precision(), "{total:?} vs {without_intent:?}");
}

// Guards the shared reference frames (central-difference normals, interpolation for other speed
// profiles): every point's (x, y) must match the road's exact Frenet-to-Cartesian conversion.
#[test]
fn trajectory_positions_match_the_exact_road_conversion_on_curves() {
    let road = road();
    let mut predictor = Predictor::new(PredictorConfig::default()).unwrap();
    // The first curve starts at s = 1000 m; objects on it at various speeds, one braking.
    let mut worst: f64 = 0.0;
    for k in 0..10 {
        let t = 0.1 * k as f64;
        let speed = |i: u32| 5.0 + 10.0 * f64::from(i) - if i == 2 { 3.0 * t } else { 0.0 };
        let objects = (0..4u32)
            .map(|i| {
                object(
                    &road,
                    i,
                    1000.0 + 30.0 * f64::from(i) + speed(i) * t,
                    2.0 + 4.0 * f64::from(i % 3),
                    speed(i),
                    0.0,
                )
            })
            .collect();
        let predictions = predictor.step(&list(t, objects), &road);
        for trajectory in predictions.objects.iter().flat_map(|p| &p.trajectories) {
            for point in &trajectory.points {
                let exact = road.to_cartesian(point.s_m, point.d_m);
                worst = worst.max(exact.distance(Vec2::new(point.x_m, point.y_m)));
            }
        }
    }
    assert!(worst < 0.01, "worst position error {worst} m");
    println!("worst position error {worst:e} m");
}

// Determinism: the same object lists give bit-identical predictions (and JSON) on a second run.
#[test]
fn the_same_inputs_give_identical_predictions() {
    use prediction::synthetic::{TrafficConfig, highway_traffic};
    let road = road();
    let scenario = highway_traffic(&road, &TrafficConfig { objects: 8, ..TrafficConfig::default() }, 3).unwrap();
    let run = || {
        let mut predictor = Predictor::default();
        scenario
            .lists
            .iter()
            .map(|list| serde_json::to_string(&predictor.step(list, &road)).unwrap())
            .collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}

#[test]
fn a_partial_serialised_config_takes_defaults() {
    let config: PredictorConfig =
        serde_json::from_str(r#"{"horizon_s": 3.0, "parameters": {"stop_decel_mps2": 3.0}}"#).unwrap();
    assert_eq!(config.horizon_s, 3.0);
    assert_eq!(config.parameters.stop_decel_mps2, 3.0);
    assert_eq!(config.step_s, PredictorConfig::default().step_s);
    assert_eq!(config.models, PredictorConfig::default().models);
    assert!(serde_json::from_str::<PredictorConfig>(r#"{"horizon": 3.0}"#).is_err(), "unknown fields are errors");
    assert!(config.intent.is_some(), "the intent fusion is on by default");
    let off: PredictorConfig = serde_json::from_str(r#"{"intent": null}"#).unwrap();
    assert_eq!(off.intent, None);
    let weight: PredictorConfig = serde_json::from_str(r#"{"intent": {"weight": 0.5}}"#).unwrap();
    assert_eq!(weight.intent.map(|i| i.weight), Some(0.5));
}

// `step_into` reuses the previous output's vectors; the result must equal `step`'s even when the
// number of objects and of applicable models changes between cycles.
#[test]
fn step_into_reuses_buffers_and_equals_step() {
    use prediction::synthetic::{TrafficConfig, highway_traffic};
    let road = road();
    let scenario = highway_traffic(&road, &TrafficConfig { objects: 9, ..TrafficConfig::default() }, 4).unwrap();
    let (mut a, mut b) = (Predictor::default(), Predictor::default());
    let mut buffer = common::messages::Predictions::default();
    for (k, list) in scenario.lists.iter().enumerate() {
        // Drop some objects on some cycles, and add a NaN one.
        let mut list = list.clone();
        list.objects.truncate(9 - k % 4);
        if k % 7 == 0 {
            let mut bad = list.objects[0];
            bad.x_m = f64::NAN;
            list.objects.push(bad);
        }
        let expected = a.step(&list, &road);
        b.step_into(&list, &road, &mut buffer);
        assert_eq!(buffer, expected, "cycle {k}");
    }
}

/// One cut-in: an object at 12 m/s in lane 2 (d = 10) moves to lane 1 (d = 6) in 1.5 s, starting
/// at 1 s. `profile` gives (d, d_dot) at the time since the start of the change.
fn cut_in(profile: impl Fn(f64) -> (f64, f64), config: PredictorConfig) -> (f64, f64, f64, f64, f64) {
    let road = road();
    let mut predictor = Predictor::new(config).expect("a valid config");
    let (start_s, duration_s) = (1.0, 1.5);
    let (mut first_above_half, mut halfway) = (None, None);
    let (mut end_d_at_halfway, mut lane_change_d_at_arrival, mut p_left_before_line) = (f64::NAN, f64::NAN, 0.0);
    for k in 0..40 {
        let t = 0.1 * k as f64;
        let (d, d_dot) = if t < start_s {
            (10.0, 0.0)
        } else if t < start_s + duration_s {
            profile(t - start_s)
        } else {
            (6.0, 0.0)
        };
        let predictions = predictor.step(&list(t, vec![object(&road, 1, 200.0 + 12.0 * t, d, 12.0, d_dot)]), &road);
        check_probabilities(&predictions);
        let prediction = &predictions.objects[0];
        let p_left = maneuver_probability(prediction, Maneuver::LaneChangeLeft);
        if p_left > 0.5 && first_above_half.is_none() && t >= start_s {
            first_above_half = Some(t - start_s);
        }
        if d <= 8.0 && halfway.is_none() {
            halfway = Some(t - start_s);
        }
        if d > 8.0 && t >= start_s {
            // The last prediction before the lane line (d = 8) is crossed: where the most likely
            // trajectory ends, and where the lane-change trajectory is when the object arrives.
            let best = most_likely(prediction).expect("every object has trajectories");
            end_d_at_halfway = best.points.last().expect("50 points").d_m;
            p_left_before_line = p_left;
            let change = prediction.trajectories.iter().find(|t| t.maneuver == Maneuver::LaneChangeLeft);
            let change = change.expect("lane 2 has a lane on its left");
            let remaining_steps = ((start_s + duration_s - t) / 0.1).round() as usize;
            lane_change_d_at_arrival = change.points[remaining_steps.saturating_sub(1)].d_m;
        }
    }
    (
        first_above_half.unwrap_or(f64::INFINITY),
        halfway.expect("the line is crossed"),
        end_d_at_halfway,
        lane_change_d_at_arrival,
        p_left_before_line,
    )
}

// The pipeline's scripted cut-in moves a car one lane over in 1.5 s; with a fixed 4 s lane-change
// template the prediction was late and the ego reacted late.
#[test]
fn a_fast_cut_in_is_predicted_before_half_way_and_ends_in_the_target_lane() {
    let quintic = Polynomial::quintic(AxisState::new(10.0, 0.0, 0.0), AxisState::new(6.0, 0.0, 0.0), 1.5).unwrap();
    let smooth = |t: f64| (quintic.position(t), quintic.velocity(t));
    // The pipeline's traffic model: a constant lateral speed over the change.
    let constant_rate = |t: f64| (10.0 - 4.0 * t / 1.5, -4.0 / 1.5);
    let fixed = prediction::ModelParameters { shortest_lane_change_s: 4.0, ..prediction::ModelParameters::default() };
    for (name, profile) in [("quintic", &smooth as &dyn Fn(f64) -> (f64, f64)), ("constant rate", &constant_rate)] {
        for (variant, config, asserted) in [
            ("default", PredictorConfig::default(), true),
            // The duration estimate alone covers the smooth change; the constant-rate profile is
            // better explained by constant velocity until the intent filter weighs in.
            ("without intent", PredictorConfig { intent: None, ..PredictorConfig::default() }, name == "quintic"),
            (
                "fixed 4 s template, without intent (before)",
                PredictorConfig { intent: None, parameters: fixed, ..PredictorConfig::default() },
                false,
            ),
        ] {
            let (above_half_s, halfway_s, end_d, arrival_d, p_left) = cut_in(profile, config);
            println!(
                "{name} cut-in, {variant}: p(left) > 0.5 at {above_half_s:.1} s, half way at {halfway_s:.1} s; \
                 before the line: p(left) {p_left:.2}, most likely trajectory ends at d = {end_d:.2} m, \
                 lane-change trajectory at arrival d = {arrival_d:.2} m"
            );
            if asserted {
                assert!(above_half_s < halfway_s, "{name}, {variant}: {above_half_s} s vs half way {halfway_s} s");
                assert!(p_left > 0.5, "{name}, {variant}: p(left) {p_left} just before the line");
                assert!((end_d - 6.0).abs() < 1.0, "{name}, {variant}: ends at {end_d} m, not in lane 1");
                assert!((arrival_d - 6.0).abs() < 1.0, "{name}, {variant}: at arrival {arrival_d} m");
            }
        }
    }
}
