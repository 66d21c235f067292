//! The lesson's road exercise:
//! `cargo run --release -p drive-stack-behavior --example road -- --seed N [--json]`.
//!
//! Prints the outcome; with `--json` the last line is one JSON object with `reached_goal`,
//! `time_s`, `final_lane`, `lane_changes` and `collisions`. `--seeds A..=B` runs a range and prints
//! a summary (success count, collisions, median/min/max time).

use behavior::road_exercise::{
    ExerciseConfig, LaneWorld, Outcome, WorldStep, exercise_planner_config, run, run_observed,
};
use behavior::{Explanation, PlannerConfig};
use clap::Parser;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(about = "The lesson's behavior-planning road exercise")]
struct Args {
    /// Traffic seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run seeds 1..=N instead and print a summary.
    #[arg(long)]
    sweep: Option<u64>,
    /// Planner configuration (RON) instead of the exercise's built-in one.
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// Print the exercise's planner configuration as RON and exit.
    #[arg(long)]
    dump_config: bool,
    /// Print every decision with the candidates' costs.
    #[arg(long)]
    trace: bool,
    /// Print the result as one JSON object on the last line.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let args = match Args::try_parse() {
        Ok(args) => args,
        Err(error) => {
            let code = if error.use_stderr() { 2 } else { 0 };
            let _ = error.print();
            return ExitCode::from(code);
        }
    };
    let exercise = ExerciseConfig::default();
    let config = match &args.config {
        None => exercise_planner_config(&exercise),
        Some(path) => match PlannerConfig::load_ron(path) {
            Ok(config) => config,
            Err(error) => {
                eprintln!("error: {error}");
                return ExitCode::from(2);
            }
        },
    };
    if args.dump_config {
        match ron::ser::to_string_pretty(&config, ron::ser::PrettyConfig::default()) {
            Ok(text) => println!("{text}"),
            Err(error) => {
                eprintln!("error: {error}");
                return ExitCode::from(2);
            }
        }
        return ExitCode::SUCCESS;
    }
    if let Some(last) = args.sweep {
        let mut outcomes: Vec<Outcome> = Vec::new();
        for seed in 1..=last {
            match run(seed, &exercise, config.clone()) {
                Ok(outcome) => {
                    if !outcome.reached_goal || outcome.collisions > 0 {
                        println!("seed {seed}: {outcome:?}");
                    }
                    outcomes.push(outcome);
                }
                Err(error) => {
                    eprintln!("error: {error}");
                    return ExitCode::from(2);
                }
            }
        }
        let reached = outcomes.iter().filter(|o| o.reached_goal).count();
        let collisions: usize = outcomes.iter().map(|o| o.collisions).sum();
        let mut times: Vec<f64> = outcomes.iter().map(|o| o.time_s).collect();
        times.sort_by(f64::total_cmp);
        let median = if times.is_empty() { 0.0 } else { times[times.len() / 2] };
        let min = times.first().copied().unwrap_or(0.0);
        let max = times.last().copied().unwrap_or(0.0);
        println!(
            "seeds 1..={last}: reached {reached}/{}, collisions {collisions}, time median {median} s, min {min} s, max {max} s",
            outcomes.len()
        );
        if args.json {
            println!(
                "{}",
                serde_json::json!({"seeds": last, "reached": reached, "collisions": collisions,
                    "median_time_s": median, "min_time_s": min, "max_time_s": max})
            );
        }
        return ExitCode::SUCCESS;
    }
    let weight_sets = config.weights;
    let exercise_weights = |situation| *weight_sets.for_situation(situation);
    let mut trace = |world: &LaneWorld, step: &WorldStep, explanation: &Explanation| {
        if !args.trace {
            return;
        }
        let d = &step.decision;
        println!(
            "t={:>4} lane {} -> {} s={:>6.1} v={:>4.1} {:?} target {:.1} {}",
            world.time_s,
            step.lane_before,
            world.ego.lane,
            world.ego.s_m,
            world.ego.speed_mps,
            d.state,
            d.target_speed_mps,
            explanation.abort.as_ref().map_or(String::new(), |a| format!("ABORT {}", a.reason))
        );
        for c in &explanation.candidates {
            let weights = exercise_weights(explanation.situation);
            let (term, value) = c.terms.dominant(&weights);
            let parts: Vec<String> = c
                .terms
                .named()
                .iter()
                .zip(weights.named())
                .filter(|((_, cost), (_, weight))| cost * weight > 0.01)
                .map(|((name, cost), (_, weight))| format!("{name}={:.2}", cost * weight))
                .collect();
            println!(
                "      {:?} -> lane {}/{} v {:.1} total {:.2} (max {term} {value:.2}) {}",
                c.state,
                c.intended_lane,
                c.final_lane,
                c.target_speed_mps,
                c.total,
                parts.join(" ")
            );
        }
    };
    let outcome = match run_observed(args.seed, &exercise, config.clone(), &mut trace) {
        Ok(outcome) => outcome,
        Err(error) => {
            eprintln!("error: {error}");
            return ExitCode::from(2);
        }
    };
    if outcome.reached_goal {
        println!(
            "seed {}: reached the goal in {} s ({} lane changes, {} collisions)",
            args.seed, outcome.time_s, outcome.lane_changes, outcome.collisions
        );
    } else {
        println!(
            "seed {}: missed the goal: lane {} after {} s ({} collisions)",
            args.seed, outcome.final_lane, outcome.time_s, outcome.collisions
        );
    }
    if args.json {
        match serde_json::to_string(&outcome) {
            Ok(line) => println!("{line}"),
            Err(error) => {
                eprintln!("error: {error}");
                return ExitCode::from(2);
            }
        }
    }
    ExitCode::SUCCESS
}
