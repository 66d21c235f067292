//! Runs 1-D Markov localization in the lesson's setting (map of landmarks, cells 0..99 of 1 m,
//! sigma 1 m, maximum distance 100 m, parked at a landmark +-1 m) on a map, a controls file and
//! an observation folder, and prints the final belief.
//!
//! `cargo run --release -p drive-stack-localization --example markov_1d -- --map FILE --controls FILE
//! --observations DIR [--json]` (a sample is in `examples/data/markov_1d`).

use clap::Parser;
use localization::markov::{Markov1dConfig, MarkovLocalizer1d, load_1d};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(about = "1-D Markov (histogram) localization, the lesson's setting")]
struct Args {
    /// Map file: one landmark per line, `id<TAB>x`.
    #[arg(long)]
    map: PathBuf,
    /// Controls file: one move (metres) per line.
    #[arg(long)]
    controls: PathBuf,
    /// Folder with `observations_000001.txt`, ... (whitespace-separated ranges, possibly empty).
    #[arg(long)]
    observations: PathBuf,
    /// Print one JSON object as the last line.
    #[arg(long)]
    json: bool,
}

#[derive(serde::Serialize)]
struct Summary {
    belief: Vec<f64>,
    argmax: usize,
    steps: usize,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let data = match load_1d(&args.map, &args.controls, &args.observations) {
        Ok(data) => data,
        Err(error) => {
            eprintln!("error: {error}");
            return ExitCode::from(2);
        }
    };
    let (moves, observations) = (&data.moves_m, &data.observations_m);
    let mut filter = match MarkovLocalizer1d::new(Markov1dConfig::lesson(), &data.landmarks_m) {
        Ok(filter) => filter,
        Err(error) => {
            eprintln!("error: {error}");
            return ExitCode::from(2);
        }
    };
    filter.init_at_landmarks(1.0);
    for (step, (move_m, ranges)) in moves.iter().zip(observations).enumerate() {
        let health = filter.step(*move_m, ranges);
        let argmax = filter.argmax();
        println!(
            "step {:>3}: move {move_m:>5.2} m, {} range(s), most likely cell {argmax} (p = {:.4}){}",
            step + 1,
            ranges.len(),
            filter.belief()[argmax],
            if health.is_nominal() { String::new() } else { format!(" [{health:?}]") }
        );
    }
    let summary = Summary { belief: filter.belief().to_vec(), argmax: filter.argmax(), steps: moves.len() };
    let sum: f64 = summary.belief.iter().sum();
    println!("after {} steps: most likely cell {} (belief sums to {sum:.12})", summary.steps, summary.argmax);
    if args.json {
        match serde_json::to_string(&summary) {
            Ok(line) => println!("{line}"),
            Err(error) => {
                eprintln!("error: cannot serialise the summary: {error}");
                return ExitCode::from(2);
            }
        }
    }
    ExitCode::SUCCESS
}
