//! Property tests of the prediction crate: per-object probabilities are finite and sum to 1 for
//! any finite input; identical process models keep equal probabilities; the GNB classifier's
//! log-probabilities are finite for any finite features.

use common::Stamp;
use common::frenet::{FrenetRoad, Lanes};
use common::messages::{ObjectList, TrackedObject};
use common::road_geometry::RoadGeometry;
use prediction::gnb::{Feature, GaussianNaiveBayes, GnbOptions, Intent, LaneSample};
use prediction::{ModelSpec, Predictor, PredictorConfig, ProcessModel};
use proptest::prelude::*;
use std::sync::OnceLock;

fn road() -> &'static FrenetRoad {
    static ROAD: OnceLock<FrenetRoad> = OnceLock::new();
    ROAD.get_or_init(|| RoadGeometry::stadium(500.0, 100.0).build(Lanes::default()).expect("the stadium builds"))
}

/// Any finite number, mostly of road scale, sometimes huge.
fn any_finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -300.0f64..300.0,
        1 => -1e12f64..1e12,
        1 => prop::num::f64::NORMAL | prop::num::f64::ZERO | prop::num::f64::SUBNORMAL,
    ]
}

/// An object near the road (from its Frenet coordinates) or anywhere (arbitrary finite fields).
fn object() -> impl Strategy<Value = TrackedObject> {
    let on_road =
        (0u32..6, 0.0f64..1300.0, -3.0f64..15.0, -5.0f64..40.0, -3.0f64..3.0).prop_map(|(id, s, d, v, lateral)| {
            let road = road();
            let frame = road.frame_at(s);
            let position = road.to_cartesian(s, d);
            let velocity = frame.tangent * v + frame.normal_right * lateral;
            TrackedObject {
                id,
                x_m: position.x,
                y_m: position.y,
                vx_mps: velocity.x,
                vy_mps: velocity.y,
                s_m: s,
                d_m: d,
                length_m: 4.5,
                width_m: 2.0,
            }
        });
    let anywhere = (0u32..6, any_finite(), any_finite(), any_finite(), any_finite(), any_finite(), any_finite())
        .prop_map(|(id, x_m, y_m, vx_mps, vy_mps, s_m, d_m)| TrackedObject {
            id,
            x_m,
            y_m,
            vx_mps,
            vy_mps,
            s_m,
            d_m,
            length_m: 4.5,
            width_m: 2.0,
        });
    prop_oneof![3 => on_road, 1 => anywhere]
}

/// A few cycles of object lists with non-decreasing stamps.
fn cycles() -> impl Strategy<Value = Vec<ObjectList>> {
    prop::collection::vec((0i64..1_500_000_000, prop::collection::vec(object(), 0..6)), 1..8).prop_map(|steps| {
        let mut nanos = 0;
        steps
            .into_iter()
            .map(|(dt, objects)| {
                nanos += dt;
                ObjectList { stamp: Stamp::from_nanos(nanos), objects }
            })
            .collect()
    })
}

proptest! {
    #[test]
    fn probabilities_are_finite_and_sum_to_one(lists in cycles()) {
        let mut predictor = Predictor::new(PredictorConfig::default()).unwrap();
        for list in &lists {
            let predictions = predictor.step(list, road());
            for prediction in &predictions.objects {
                prop_assert!(!prediction.trajectories.is_empty());
                let sum: f64 = prediction.trajectories.iter().map(|t| t.probability).sum();
                prop_assert!((sum - 1.0).abs() < 1e-9, "sum {}", sum);
                for trajectory in &prediction.trajectories {
                    prop_assert!(trajectory.probability.is_finite() && trajectory.probability >= 0.0);
                    prop_assert!(trajectory.points.iter().all(|p| p.x_m.is_finite() && p.y_m.is_finite() && p.sigma_m.is_finite()));
                }
            }
        }
    }

    #[test]
    fn identical_process_models_keep_equal_probabilities(lists in cycles()) {
        let config = PredictorConfig {
            models: vec![
                ModelSpec::new(ProcessModel::LaneKeeping, 0.3),
                ModelSpec::new(ProcessModel::LaneKeeping, 0.3),
                ModelSpec::new(ProcessModel::ConstantVelocity, 0.2),
                ModelSpec::new(ProcessModel::ConstantVelocity, 0.2),
                ModelSpec::new(ProcessModel::LaneChangeLeft, 0.1),
            ],
            ..PredictorConfig::default()
        };
        let mut predictor = Predictor::new(config).unwrap();
        for list in &lists {
            predictor.step(list, road());
            for object in &list.objects {
                if let Some(p) = predictor.model_probabilities(object.id) {
                    prop_assert_eq!(p[0], p[1]);
                    prop_assert_eq!(p[2], p[3]);
                }
            }
        }
    }

    #[test]
    fn gnb_log_probabilities_are_finite_for_finite_features(
        s in any_finite(), d in any_finite(), s_dot in any_finite(), d_dot in any_finite()
    ) {
        let model = classifier();
        let sample = LaneSample { s_m: s, d_m: d, s_dot_mps: s_dot, d_dot_mps: d_dot };
        let posterior = model.log_posterior(&sample);
        prop_assert!(posterior.iter().all(|p| p.is_finite() && *p <= 1e-12), "{:?}", posterior);
        let total: f64 = posterior.iter().map(|p| p.exp()).sum();
        prop_assert!((total - 1.0).abs() < 1e-9);
        prop_assert!(model.log_likelihoods(&sample).iter().all(|l| l.is_finite()));
    }
}

/// A classifier on every feature, trained on a small synthetic set with one constant class.
fn classifier() -> &'static GaussianNaiveBayes {
    static MODEL: OnceLock<GaussianNaiveBayes> = OnceLock::new();
    MODEL.get_or_init(|| {
        let mut samples = Vec::new();
        let mut labels = Vec::new();
        for i in 0..30 {
            let x = i as f64 / 30.0;
            samples.push(LaneSample { s_m: 10.0 * x, d_m: 4.0 + x, s_dot_mps: 10.0, d_dot_mps: -1.0 - x });
            labels.push(Intent::Left);
            samples.push(LaneSample { s_m: 10.0 * x, d_m: 6.0 + 0.1 * x, s_dot_mps: 10.0 + x, d_dot_mps: 0.1 * x });
            labels.push(Intent::Keep);
        }
        // A class with zero variance in every feature.
        samples.push(LaneSample { s_m: 5.0, d_m: 7.0, s_dot_mps: 10.0, d_dot_mps: 1.0 });
        labels.push(Intent::Right);
        let options = GnbOptions { features: Feature::ALL.to_vec(), ..GnbOptions::default() };
        GaussianNaiveBayes::train(&samples, &labels, &options).expect("valid training data")
    })
}
