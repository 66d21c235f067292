//! Trajectory clustering on a generated four-way intersection ([`prediction::synthetic`]):
//! forward, left and right from each of four approaches (12 maneuvers), right-hand traffic,
//! seeded noise. Clusters a training set offline (average-linkage agglomerative clustering, mean
//! distance over arc-length-resampled points), then matches growing prefixes of a separate test
//! set online against the cluster prototypes and prints the accuracy as a function of the
//! fraction of the trajectory seen, and at each vehicle's closest approach to the centre.
//!
//! `cargo run --release -p drive-stack-prediction --example intersection_clustering [--json] [--seed N]`;
//! with `--json` the last line is one JSON object with the same figures.

use clap::Parser;
use prediction::clustering::{ClusteringConfig, MatcherConfig, PrototypeMatcher, cluster_trajectories, path_length};
use prediction::synthetic::{MANEUVERS, intersection_trajectories, maneuver_name, online_accuracy};
use std::process::ExitCode;

/// Cluster a generated intersection data set and evaluate online prototype matching.
#[derive(Parser, Debug)]
#[command(about)]
struct Args {
    /// Seed of the training data (the test set uses seed + 1).
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Training trajectories per maneuver.
    #[arg(long, default_value_t = 20)]
    train_per_maneuver: usize,
    /// Test trajectories per maneuver.
    #[arg(long, default_value_t = 10)]
    test_per_maneuver: usize,
    /// Position noise of each recorded point, metres (one sigma).
    #[arg(long, default_value_t = 0.2)]
    noise_m: f64,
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

fn run(args: &Args) -> Result<(), String> {
    if args.train_per_maneuver == 0 || args.test_per_maneuver == 0 {
        return Err("--train-per-maneuver and --test-per-maneuver must be at least 1".into());
    }
    let train = intersection_trajectories(args.seed, args.train_per_maneuver, args.noise_m)?;
    let test = intersection_trajectories(args.seed.wrapping_add(1), args.test_per_maneuver, args.noise_m)?;
    let trajectories: Vec<_> = train.iter().map(|t| t.points.clone()).collect();
    let config = ClusteringConfig::default();
    let clustering = cluster_trajectories(&trajectories, &config).map_err(|e| e.to_string())?;
    println!(
        "{} training trajectories ({} per maneuver, noise {} m); distance: mean over {} arc-length-resampled \
         points; average linkage, merge threshold {} m",
        train.len(),
        args.train_per_maneuver,
        args.noise_m,
        config.resample_points,
        config.merge_threshold_m
    );
    println!("clusters found: {} (expected {MANEUVERS})", clustering.clusters.len());
    // Each cluster's maneuver: the majority of its members; purity: the fraction agreeing.
    let mut cluster_labels = Vec::new();
    let mut agreeing = 0;
    for (index, cluster) in clustering.clusters.iter().enumerate() {
        let mut votes = [0usize; MANEUVERS];
        for member in &cluster.members {
            votes[train[*member].label] += 1;
        }
        let (label, count) = votes
            .iter()
            .enumerate()
            .max_by_key(|(label, count)| (**count, usize::MAX - label))
            .map_or((0, 0), |(label, count)| (label, *count));
        agreeing += count;
        cluster_labels.push(label);
        println!(
            "  cluster {index:>2}: {:>3} members, {:<14} purity {:.2}, prototype length {:.1} m",
            cluster.members.len(),
            maneuver_name(label),
            count as f64 / cluster.members.len() as f64,
            path_length(&cluster.prototype)
        );
    }
    let purity = agreeing as f64 / train.len() as f64;
    let mut covered = cluster_labels.clone();
    covered.sort_unstable();
    covered.dedup();
    println!(
        "purity {purity:.3}; maneuvers covered {}/{MANEUVERS}; largest merge {:.2} m, smallest refused merge {:.2} m",
        covered.len(),
        clustering.merge_distances_m.iter().copied().fold(0.0, f64::max),
        clustering.next_merge_distance_m
    );
    let mut matcher = PrototypeMatcher::new(&clustering, MatcherConfig::default());
    let accuracy = online_accuracy(&mut matcher, &cluster_labels, &test);
    println!("online prediction on {} test trajectories (seed {}):", test.len(), args.seed.wrapping_add(1));
    println!("  fraction seen  accuracy");
    for (fraction, value) in &accuracy.by_fraction {
        println!("  {fraction:>12.1}  {:>7.1}%", 100.0 * value);
    }
    println!("  at the closest approach to the centre: {:.1}%", 100.0 * accuracy.at_centre);
    if args.json {
        let by_fraction: Vec<serde_json::Value> = accuracy
            .by_fraction
            .iter()
            .map(|(fraction, value)| serde_json::json!({ "fraction": fraction, "accuracy": value }))
            .collect();
        let json = serde_json::json!({
            "clusters_found": clustering.clusters.len(),
            "clusters_expected": MANEUVERS,
            "purity": purity,
            "maneuvers_covered": covered.len(),
            "accuracy_by_fraction": by_fraction,
            "accuracy_at_centre": accuracy.at_centre,
        });
        println!("{json}");
    }
    Ok(())
}
