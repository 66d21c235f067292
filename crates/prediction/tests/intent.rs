//! The hybrid intent filter against the single-snapshot classifier on generated highway traffic
//! with many lane changes (600 vehicles, 258 lane changes of 3 to 6 s, the predictor's default
//! observation noise). Both use the same features and training data; the snapshot is the
//! three-class Gaussian Naive Bayes posterior, the filter the phase-resolved model of the
//! predictor ([`prediction::intent::PhasedIntentModel`], transition matrix estimated from the
//! training labels). Scored with the sustained metric: a confident (> threshold) intent that is
//! retracted before the crossing is a false alarm, and the lead time counts from the confident
//! intent that holds until the crossing.

use common::Stamp;
use common::frenet::Lanes;
use prediction::evaluation::{
    IntentSample, LaneChangeScores, SustainedScoring, evaluate_sustained_lane_changes, intent_flips,
};
use prediction::gnb::{GaussianNaiveBayes, GnbOptions};
use prediction::intent::{IntentFilterConfig, PhasedIntentModel};
use prediction::predictor::{BUILTIN_INTENT_FEATURES, BUILTIN_INTENT_PHASES};
use prediction::synthetic::{TrafficConfig, intent_training_set};

/// Per vehicle: the snapshot's and the filter's intent series.
type Series = (Vec<IntentSample>, Vec<IntentSample>);

fn run() -> Vec<Series> {
    let lanes = Lanes::default();
    let noise = prediction::ObservationNoise::default();
    // The built-in model's recipe on another seed.
    let training = TrafficConfig {
        objects: 300,
        lane_change_duration_s: 6.0,
        shortest_lane_change_s: Some(1.5),
        d_noise_m: noise.d_m,
        velocity_noise_mps: noise.d_dot_mps,
        ..TrafficConfig::default()
    };
    let train = intent_training_set(&training, lanes, 1000).expect("a valid traffic config");
    let options = GnbOptions {
        features: BUILTIN_INTENT_FEATURES.to_vec(),
        lane_width_m: 4.0,
        lane_center_offset_m: 2.0,
        variance_floor: 1e-4,
    };
    let snapshot = GaussianNaiveBayes::train(&train.samples, &train.labels, &options).expect("every class has samples");
    let model = PhasedIntentModel::train(&train, &options, BUILTIN_INTENT_PHASES, IntentFilterConfig::default())
        .expect("every phase has samples");
    let evaluation = TrafficConfig {
        objects: 60,
        lane_change_duration_s: 6.0,
        shortest_lane_change_s: Some(3.0),
        d_noise_m: noise.d_m,
        velocity_noise_mps: noise.d_dot_mps,
        ..TrafficConfig::default()
    };
    let mut series = Vec::new();
    for seed in 1..=10 {
        let set = intent_training_set(&evaluation, lanes, seed).expect("a valid traffic config");
        for range in &set.sequences {
            let mut filter = model.filter();
            let (mut raw, mut filtered) = (Vec::new(), Vec::new());
            for (k, i) in range.clone().enumerate() {
                let stamp = Stamp::from_secs_f64(0.1 * k as f64);
                let (sample, d_m) = (&set.samples[i], set.truth_d_m[i]);
                let p = snapshot.log_posterior(sample).map(f64::exp);
                raw.push(IntentSample { stamp, p_left: p[0], p_right: p[2], d_m });
                let b = filter.update_after(&model, sample, 0.1);
                filtered.push(IntentSample { stamp, p_left: b[0], p_right: b[2], d_m });
            }
            series.push((raw, filtered));
        }
    }
    series
}

fn score(series: &[Vec<IntentSample>], threshold: f64) -> LaneChangeScores {
    let scoring = SustainedScoring { threshold, ..SustainedScoring::default() };
    let mut total = LaneChangeScores::default();
    series.iter().for_each(|s| total.merge(&evaluate_sustained_lane_changes(s, Lanes::default(), &scoring)));
    total
}

/// The series with each direction held at or below 0.8 until it has been above 0.8 for `n`
/// consecutive samples: the snapshot made steadier by a debounce.
fn debounced(series: &[IntentSample], n: usize) -> Vec<IntentSample> {
    let (mut left, mut right) = (0, 0);
    series
        .iter()
        .map(|s| {
            left = if s.p_left > 0.8 { left + 1 } else { 0 };
            right = if s.p_right > 0.8 { right + 1 } else { 0 };
            IntentSample {
                p_left: if left >= n { s.p_left } else { s.p_left.min(0.8) },
                p_right: if right >= n { s.p_right } else { s.p_right.min(0.8) },
                ..*s
            }
        })
        .collect()
}

fn describe(name: &str, s: &LaneChangeScores) -> String {
    format!(
        "{name}: lead {:.2} s, false alarms {}, precision {:.3}, recall {:.3}",
        s.mean_lead_time_s().unwrap_or(0.0),
        s.false_positives,
        s.precision(),
        s.recall()
    )
}

#[test]
fn the_intent_filter_is_earlier_and_steadier_than_the_snapshot_at_equal_false_alarms() {
    let series = run();
    let snapshots: Vec<Vec<IntentSample>> = series.iter().map(|s| s.0.clone()).collect();
    let filtered: Vec<Vec<IntentSample>> = series.iter().map(|s| s.1.clone()).collect();
    let vehicles = series.len() as f64;
    let flips = |all: &[Vec<IntentSample>]| all.iter().map(|s| intent_flips(s)).sum::<usize>() as f64 / vehicles;
    let (snapshot, filter) = (score(&snapshots, 0.8), score(&filtered, 0.8));
    println!("{} vehicles, {} lane changes", series.len(), snapshot.crossings);
    println!("{}; flips per vehicle {:.2}", describe("snapshot p > 0.8", &snapshot), flips(&snapshots));
    println!("{}; flips per vehicle {:.2}", describe("filter p > 0.8", &filter), flips(&filtered));
    assert!(snapshot.crossings > 200);
    // Steadier: fewer changes of the most probable intent and far fewer false alarms, no misses.
    assert!(flips(&filtered) < 0.8 * flips(&snapshots), "{} vs {}", flips(&filtered), flips(&snapshots));
    assert!(3 * filter.false_positives <= snapshot.false_positives, "{filter:?} vs {snapshot:?}");
    assert!(filter.recall() >= snapshot.recall());
    // At the threshold as early as the flickering snapshot.
    let (filter_lead, snapshot_lead) = (filter.mean_lead_time_s().unwrap(), snapshot.mean_lead_time_s().unwrap());
    assert!(filter_lead >= snapshot_lead - 0.02, "{filter_lead} vs {snapshot_lead}");
    // Earlier at equal false alarms: the operating points of each detector (higher thresholds;
    // for the snapshot also 2..5-sample debounces), and for each false-alarm budget the earliest
    // point within it that keeps recall.
    let mut snapshot_points: Vec<(String, LaneChangeScores)> = Vec::new();
    let mut filter_points: Vec<(String, LaneChangeScores)> = Vec::new();
    for threshold in [0.8, 0.9, 0.95, 0.99] {
        snapshot_points.push((format!("snapshot p > {threshold}"), score(&snapshots, threshold)));
        filter_points.push((format!("filter p > {threshold}"), score(&filtered, threshold)));
    }
    for n in 2..=5 {
        let debounced_series: Vec<Vec<IntentSample>> = snapshots.iter().map(|s| debounced(s, n)).collect();
        snapshot_points.push((format!("snapshot debounced {n}"), score(&debounced_series, 0.8)));
    }
    for (name, scores) in snapshot_points.iter().chain(&filter_points) {
        println!("  {}", describe(name, scores));
    }
    let earliest = |points: &[(String, LaneChangeScores)], budget: usize| {
        points
            .iter()
            .filter(|(_, s)| s.false_positives <= budget && s.recall() >= 0.99)
            .map(|(name, s)| (s.mean_lead_time_s().unwrap_or(0.0), name.clone()))
            .max_by(|a, b| a.0.total_cmp(&b.0))
    };
    for budget in [0, 1, filter.false_positives] {
        let (filter_best, filter_name) = earliest(&filter_points, budget).expect("the filter has a point");
        let (snapshot_best, snapshot_name) = earliest(&snapshot_points, budget).unwrap_or((0.0, "none".into()));
        println!(
            "at most {budget} false alarms: {filter_name} {filter_best:.2} s vs {snapshot_name} {snapshot_best:.2} s"
        );
        assert!(filter_best > snapshot_best + 0.03, "budget {budget}: {filter_best} vs {snapshot_best}");
    }
}
