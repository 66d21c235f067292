//! The hybrid intent filter against the single-snapshot classifier on generated highway traffic
//! ([`prediction::synthetic::intent_training_set`]): both use the same features and training
//! data (other seeds); the snapshot is the three-class Gaussian Naive Bayes posterior, the filter
//! the phase-resolved model (`--phases`, default the predictor's; 0 for the three-class
//! `IntentFilter`) with the transition matrix estimated from the training labels. Scores per
//! detector: sustained lane-change lead time, false alarms, recall
//! ([`prediction::evaluation::evaluate_sustained_lane_changes`]) and flips of the most probable
//! intent per vehicle; then the snapshot debounced and both at higher thresholds. The defaults
//! reproduce `tests/intent.rs`.
//!
//! `cargo run --release -p drive-stack-prediction --example intent_filter [--seeds N] [--objects N]
//! [--shortest S] [--longest S] [--d-noise M] [--v-noise MPS] [--phases K] [--features LIST]
//! [--stay P] [--cap NATS] [--json]`

use clap::Parser;
use common::Stamp;
use common::frenet::Lanes;
use prediction::evaluation::{
    IntentSample, LaneChangeScores, SustainedScoring, evaluate_sustained_lane_changes, intent_flips,
};
use prediction::gnb::{Feature, GaussianNaiveBayes, GnbOptions};
use prediction::intent::{IntentFilter, IntentFilterConfig, PhasedIntentModel};
use prediction::predictor::BUILTIN_INTENT_FEATURES;
use prediction::synthetic::{TrafficConfig, intent_training_set};
use std::process::ExitCode;

/// Compare the intent filter with the snapshot classifier.
#[derive(Parser, Debug)]
#[command(about)]
struct Args {
    /// Number of evaluation seeds (from --first-seed; training uses seed 1000).
    #[arg(long, default_value_t = 10)]
    seeds: u64,
    /// Objects per evaluation seed.
    #[arg(long, default_value_t = 60)]
    objects: usize,
    /// Shortest lane change of the evaluation traffic, seconds (durations uniform up to
    /// --longest; equal to it for a fixed duration).
    #[arg(long, default_value_t = 3.0)]
    shortest: f64,
    /// Longest lane change of the evaluation traffic, seconds.
    #[arg(long, default_value_t = 6.0)]
    longest: f64,
    /// Comma-separated classifier features (default: the predictor's built-in set).
    #[arg(long)]
    features: Option<String>,
    /// Use a symmetric transition with this stay probability instead of the estimated one.
    #[arg(long)]
    stay: Option<f64>,
    /// Cap on one observation's log-likelihood ratio, nats (default: the filter's).
    #[arg(long)]
    cap: Option<f64>,
    /// Floor of the filter's belief (default: the filter's).
    #[arg(long)]
    floor: Option<f64>,
    /// One-sigma noise of the observed `d` (training and evaluation), metres.
    #[arg(long, default_value_t = 0.1)]
    d_noise: f64,
    /// One-sigma noise of the observed velocities (training and evaluation), m/s.
    #[arg(long, default_value_t = 0.1)]
    v_noise: f64,
    /// Phases per lane change of the filter's model (0: the filter over the classifier's three
    /// classes, `IntentFilter`; default: the predictor's built-in model).
    #[arg(long, default_value_t = prediction::predictor::BUILTIN_INTENT_PHASES)]
    phases: usize,
    /// First evaluation seed.
    #[arg(long, default_value_t = 1)]
    first_seed: u64,
    /// Print one JSON object as the last line.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    match run(&Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::from(2)
        }
    }
}

fn summary(name: &str, scores: &LaneChangeScores, flips: usize, vehicles: usize) -> serde_json::Value {
    println!(
        "{name:>9}: crossings {}, recall {:.3}, false alarms {}, precision {:.3}, mean lead {} s, median lead {} s, flips/vehicle {:.2}",
        scores.crossings,
        scores.recall(),
        scores.false_positives,
        scores.precision(),
        scores.mean_lead_time_s().map_or("-".into(), |v| format!("{v:.2}")),
        median(&scores.lead_times_s).map_or("-".into(), |v| format!("{v:.2}")),
        flips as f64 / vehicles.max(1) as f64
    );
    serde_json::json!({
        "crossings": scores.crossings,
        "recall": scores.recall(),
        "false_alarms": scores.false_positives,
        "precision": scores.precision(),
        "mean_lead_s": scores.mean_lead_time_s(),
        "flips_per_vehicle": flips as f64 / vehicles.max(1) as f64,
    })
}

/// The series with each direction's probability held at 0 until it has been above 0.8 for `n`
/// consecutive samples.
fn debounce(series: &[IntentSample], n: usize) -> Vec<IntentSample> {
    let (mut left_run, mut right_run) = (0, 0);
    series
        .iter()
        .map(|s| {
            left_run = if s.p_left > 0.8 { left_run + 1 } else { 0 };
            right_run = if s.p_right > 0.8 { right_run + 1 } else { 0 };
            IntentSample {
                p_left: if left_run >= n { s.p_left } else { s.p_left.min(0.8) },
                p_right: if right_run >= n { s.p_right } else { s.p_right.min(0.8) },
                ..*s
            }
        })
        .collect()
}

fn median(values: &[f64]) -> Option<f64> {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    (!sorted.is_empty()).then(|| sorted[sorted.len() / 2])
}

fn run(args: &Args) -> Result<(), String> {
    let lanes = Lanes::default();
    let training = TrafficConfig {
        objects: 300,
        lane_change_duration_s: 6.0,
        shortest_lane_change_s: Some(1.5),
        d_noise_m: args.d_noise,
        velocity_noise_mps: args.v_noise,
        ..TrafficConfig::default()
    };
    let train = intent_training_set(&training, lanes, 1000)?;
    let features = match &args.features {
        Some(text) => Feature::parse_list(text)?,
        None => BUILTIN_INTENT_FEATURES.to_vec(),
    };
    let options = GnbOptions { features, lane_width_m: 4.0, lane_center_offset_m: 2.0, variance_floor: 1e-4 };
    let model = GaussianNaiveBayes::train(&train.samples, &train.labels, &options).map_err(|e| e.to_string())?;
    let mut filter_config = match args.stay {
        Some(stay) => IntentFilterConfig::with_stay_probability(stay),
        None => IntentFilterConfig::from_label_sequences(train.label_sequences(), training.step_s),
    };
    if let Some(cap) = args.cap {
        filter_config.max_log_likelihood_ratio = cap;
    }
    if let Some(floor) = args.floor {
        filter_config.floor = floor;
    }
    let phased = if args.phases > 0 {
        Some(PhasedIntentModel::train(&train, &options, args.phases, filter_config).map_err(|e| e.to_string())?)
    } else {
        None
    };
    println!("features: {:?}", options.features);
    println!("transition (rows from left/keep/right): {:.4?}", filter_config.transition);
    let evaluation = TrafficConfig {
        objects: args.objects,
        lane_change_duration_s: args.longest,
        shortest_lane_change_s: (args.shortest < args.longest).then_some(args.shortest),
        d_noise_m: args.d_noise,
        velocity_noise_mps: args.v_noise,
        ..TrafficConfig::default()
    };
    let scoring = SustainedScoring::default();
    let (mut snapshot_scores, mut filter_scores) = (LaneChangeScores::default(), LaneChangeScores::default());
    let (mut snapshot_flips, mut filter_flips, mut vehicles) = (0, 0, 0);
    let mut all_snapshots = Vec::new();
    let mut all_filtered = Vec::new();
    for seed in args.first_seed..args.first_seed + args.seeds {
        let set = intent_training_set(&evaluation, lanes, seed)?;
        for range in &set.sequences {
            let mut filter = IntentFilter::new(&model, filter_config);
            let mut phased_filter = phased.as_ref().map(PhasedIntentModel::filter);
            let (mut snapshot, mut filtered) = (Vec::new(), Vec::new());
            for (k, i) in range.clone().enumerate() {
                let stamp = Stamp::from_secs_f64(k as f64 * evaluation.step_s);
                let sample = &set.samples[i];
                let posterior = model.log_posterior(sample).map(f64::exp);
                snapshot.push(IntentSample {
                    stamp,
                    p_left: posterior[0],
                    p_right: posterior[2],
                    d_m: set.truth_d_m[i],
                });
                let belief = match (&phased, phased_filter.as_mut()) {
                    (Some(phased), Some(f)) => f.update_after(phased, sample, evaluation.step_s),
                    _ => filter.update(&model, sample),
                };
                filtered.push(IntentSample { stamp, p_left: belief[0], p_right: belief[2], d_m: set.truth_d_m[i] });
            }
            snapshot_scores.merge(&evaluate_sustained_lane_changes(&snapshot, lanes, &scoring));
            filter_scores.merge(&evaluate_sustained_lane_changes(&filtered, lanes, &scoring));
            snapshot_flips += intent_flips(&snapshot);
            all_snapshots.push(snapshot);
            filter_flips += intent_flips(&filtered);
            all_filtered.push(filtered);
            vehicles += 1;
        }
    }
    println!(
        "evaluation: {} seeds x {} objects, lane changes {}..{} s, noise d {} m, velocity {} m/s",
        args.seeds,
        args.objects,
        args.shortest.min(args.longest),
        args.longest,
        evaluation.d_noise_m,
        evaluation.velocity_noise_mps
    );
    let a = summary("snapshot", &snapshot_scores, snapshot_flips, vehicles);
    let b = summary("filter", &filter_scores, filter_flips, vehicles);
    // The snapshot made as steady as the filter: confident only after n consecutive samples
    // above 0.8, or above a higher threshold.
    for n in 2..=5 {
        let mut scores = LaneChangeScores::default();
        for series in &all_snapshots {
            scores.merge(&evaluate_sustained_lane_changes(&debounce(series, n), lanes, &scoring));
        }
        summary(&format!("debounce{n}"), &scores, 0, vehicles);
    }
    for threshold in [0.9, 0.95, 0.99, 0.999] {
        let mut scores = LaneChangeScores::default();
        let strict = SustainedScoring { threshold, ..scoring };
        for series in &all_snapshots {
            scores.merge(&evaluate_sustained_lane_changes(series, lanes, &strict));
        }
        summary(&format!("p>{threshold}"), &scores, 0, vehicles);
        let mut scores = LaneChangeScores::default();
        for series in &all_filtered {
            scores.merge(&evaluate_sustained_lane_changes(series, lanes, &strict));
        }
        summary(&format!("filter p>{threshold}"), &scores, 0, vehicles);
    }
    if args.json {
        println!("{}", serde_json::json!({ "snapshot": a, "filter": b }));
    }
    Ok(())
}
