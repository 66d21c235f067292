//! Gaussian Naive Bayes lane-change intent classifier on the Udacity prediction lesson's data:
//! trains on a states/labels pair, reports k-fold cross-validated accuracy on the training set,
//! then the accuracy and confusion matrix on a test pair (which may be the training files).
//!
//! `cargo run --release -p drive-stack-prediction --example gnb -- --train-states FILE --train-labels FILE
//! --test-states FILE --test-labels FILE [--json]`; with `--json` the last line is
//! `{"accuracy": .., "confusion": {"left": {"left": n, ...}, ...}}` (outer key: true intent).

use clap::Parser;
use prediction::gnb::{
    ConfusionMatrix, DEFAULT_FEATURES, Feature, GaussianNaiveBayes, GnbOptions, Intent, LabelledSamples, cross_validate,
};
use std::path::PathBuf;
use std::process::ExitCode;

/// Train and evaluate the GNB intent classifier.
#[derive(Parser, Debug)]
#[command(about)]
struct Args {
    /// Training states: `s, d, s_dot, d_dot` per line.
    #[arg(long)]
    train_states: PathBuf,
    /// Training labels: `left`, `keep` or `right` per line.
    #[arg(long)]
    train_labels: PathBuf,
    /// Test states (the training file may be given to evaluate on the training set).
    #[arg(long)]
    test_states: PathBuf,
    /// Test labels.
    #[arg(long)]
    test_labels: PathBuf,
    /// Comma-separated features (default: the tuned set; `s,lane_position,s_dot,d_dot` is the lesson's).
    #[arg(long)]
    features: Option<String>,
    /// Folds of the cross-validation on the training set (0 skips it).
    #[arg(long, default_value_t = 10)]
    folds: usize,
    /// Seed of the cross-validation shuffle.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print one JSON object as the last line.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::from(2)
        }
    }
}

fn print_confusion(confusion: &ConfusionMatrix) {
    println!("confusion (rows: true intent, columns: predicted):");
    println!("{:>8}{:>8}{:>8}{:>8}", "", "left", "keep", "right");
    for truth in Intent::ALL {
        let row = confusion.counts[truth.index()];
        println!("{:>8}{:>8}{:>8}{:>8}", truth.label(), row[0], row[1], row[2]);
    }
}

fn run(args: &Args) -> Result<(), String> {
    let features = match &args.features {
        Some(text) => Feature::parse_list(text)?,
        None => DEFAULT_FEATURES.to_vec(),
    };
    let options = GnbOptions { features, ..GnbOptions::default() };
    let train = LabelledSamples::load(&args.train_states, &args.train_labels).map_err(|e| e.to_string())?;
    let test = LabelledSamples::load(&args.test_states, &args.test_labels).map_err(|e| e.to_string())?;
    let names: Vec<&str> = options.features.iter().map(|f| f.name()).collect();
    println!("features: {}", names.join(","));
    let count = |intent: Intent| train.labels.iter().filter(|l| **l == intent).count();
    println!(
        "training set: {} samples (left {}, keep {}, right {})",
        train.samples.len(),
        count(Intent::Left),
        count(Intent::Keep),
        count(Intent::Right)
    );
    if args.folds > 0 {
        let cv = cross_validate(&train.samples, &train.labels, &options, args.folds, args.seed)
            .map_err(|e| format!("cross-validation: {e}"))?;
        let min = cv.fold_accuracies.iter().copied().fold(f64::INFINITY, f64::min);
        let max = cv.fold_accuracies.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        println!(
            "{}-fold cross-validation on the training set (seed {}): accuracy {:.1}% (folds {:.1}%..{:.1}%)",
            cv.folds,
            args.seed,
            100.0 * cv.accuracy(),
            100.0 * min,
            100.0 * max
        );
        print_confusion(&cv.confusion);
    }
    let model = GaussianNaiveBayes::train(&train.samples, &train.labels, &options)
        .map_err(|e| format!("{}: {e}", args.train_states.display()))?;
    let confusion = model.evaluate(&test.samples, &test.labels);
    println!(
        "test set {}: {} samples, accuracy {:.1}%",
        args.test_states.display(),
        confusion.total(),
        100.0 * confusion.accuracy()
    );
    print_confusion(&confusion);
    if args.json {
        let mut table = serde_json::Map::new();
        for truth in Intent::ALL {
            let mut row = serde_json::Map::new();
            for predicted in Intent::ALL {
                row.insert(predicted.label().into(), confusion.counts[truth.index()][predicted.index()].into());
            }
            table.insert(truth.label().into(), row.into());
        }
        let json = serde_json::json!({ "accuracy": confusion.accuracy(), "confusion": table });
        println!("{json}");
    }
    Ok(())
}
