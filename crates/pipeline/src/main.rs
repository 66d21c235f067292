//! The `pipeline` command line: run a scenario (the built-in default when none is given), check
//! one (`validate`), run many seeds (`sweep`), solve a CommonRoad problem (`commonroad`) or a
//! folder of them (`commonroad-sweep`), and join a sweep's shards (`sweep-merge`).
//!
//! Exit codes: 0 success; 1 the run ended early (a stage failed, interrupted); 2 bad input.

use clap::{Parser, Subcommand};
use pipeline::scenario::{self, LoadedScenario};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// jemalloc rather than the system allocator: a sweep runs run after run on worker threads, and
/// glibc's per-thread arenas kept growing with the number of seeds (see ARCHITECTURE.md).
#[global_allocator]
static ALLOCATOR: tikv_jemallocator::Jemalloc = tikv_jemallocator::Jemalloc;

/// The built-in default scenario, so `cargo run -p pipeline` needs no file.
const DEFAULT_SCENARIO: &str = include_str!("../../../scenarios/highway.ron");

#[derive(Parser)]
#[command(
    name = "pipeline",
    about = "Closed-loop driving simulation of the stack",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(clap::Args)]
struct RunArgs {
    /// Scenario file (RON); the built-in highway scenario when omitted.
    scenario: Option<PathBuf>,
    /// Override the scenario's seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Write report.json, report.html and its SVG plots into this folder.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Write an MCAP recording (Foxglove opens it) to this file.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Print the report as one JSON line at the end.
    #[arg(long)]
    json: bool,
    /// Override the scenario's clock: `sim` (as fast as the machine allows, deterministic) or
    /// `wall` (real time).
    #[arg(long, value_enum)]
    clock: Option<ClockArg>,
    /// Run for exactly this long, seconds of simulated time: replaces the scenario's stop (its
    /// `laps` and `max_duration_s`).
    #[arg(long)]
    duration_s: Option<f64>,
}

/// The scenario clocks, as `--clock` names them.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum ClockArg {
    /// Virtual time.
    Sim,
    /// Real time.
    Wall,
}

#[derive(Subcommand)]
enum Command {
    /// Check a scenario and print every error with its line and column.
    Validate {
        /// Scenario file.
        file: PathBuf,
    },
    /// Run many seeds of a scenario in parallel.
    Sweep {
        /// Scenario file.
        file: PathBuf,
        /// Seeds as A..=B.
        #[arg(long)]
        seeds: String,
        /// Parallel runs.
        #[arg(long, default_value_t = 2)]
        jobs: usize,
        /// Run only shard I of N (I in 0..N) of the seed range, as I/N.
        #[arg(long)]
        shard: Option<String>,
        /// Folder for runs.jsonl, summary.json and index.html (with full reports of the worst seeds).
        #[arg(long)]
        report: PathBuf,
    },
    /// Solve a CommonRoad planning problem (2018b or 2020a XML) with the stack; exit code 1 when
    /// the goal was not reached or the ego collided or left the road.
    Commonroad {
        /// Scenario file (XML).
        file: PathBuf,
        /// Write the solution (KS states) to this XML file.
        #[arg(long)]
        solution: Option<PathBuf>,
        /// Vehicle type: 1 Ford Escort, 2 BMW 320i, 3 VW Vanagon.
        #[arg(long, default_value_t = 2)]
        vehicle: u8,
        /// Planning problem id (default: the file's first).
        #[arg(long)]
        problem: Option<u64>,
        /// Seed of the object-list noise.
        #[arg(long)]
        seed: Option<u64>,
        /// Write report.json, report.html and its SVG plots into this folder.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Write an MCAP recording to this file.
        #[arg(long)]
        record: Option<PathBuf>,
        /// Print the report as one JSON line at the end.
        #[arg(long)]
        json: bool,
    },
    /// Solve every CommonRoad scenario (`*.xml`, by file name) of a folder; exit code 1 when
    /// some did not reach its goal or could not be run.
    CommonroadSweep {
        /// The folder.
        folder: PathBuf,
        /// Folder for runs.jsonl, summary.json and index.html.
        #[arg(long)]
        report: PathBuf,
        /// Parallel runs.
        #[arg(long, default_value_t = 2)]
        jobs: usize,
        /// Run only shard I of N (I in 0..N): the files whose index in name order is I modulo N.
        #[arg(long)]
        shard: Option<String>,
        /// Vehicle type: 1 Ford Escort, 2 BMW 320i, 3 VW Vanagon.
        #[arg(long, default_value_t = 2)]
        vehicle: u8,
        /// Write each solution to REPORT/solutions/<scenario id>.xml.
        #[arg(long)]
        solutions: bool,
    },
    /// Join the runs.jsonl of a sweep's shard folders (seed or CommonRoad sweeps) into OUT_DIR,
    /// with summary.json and index.html recomputed; exit code 1 when some merged run failed.
    SweepMerge {
        /// The merged sweep's folder.
        out_dir: PathBuf,
        /// The shards' folders.
        #[arg(required = true)]
        shard_dirs: Vec<PathBuf>,
    },
}

fn load_or_default(path: Option<&Path>) -> Result<LoadedScenario, ExitCode> {
    let loaded = match path {
        Some(path) => scenario::load(path),
        None => scenario::parse(DEFAULT_SCENARIO, "<built-in highway.ron>", Path::new("scenarios")),
    };
    loaded.map_err(|errors| {
        for error in errors {
            eprintln!("error: {error}");
        }
        ExitCode::from(2)
    })
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Validate { file }) => match load_or_default(Some(&file)) {
            Ok(loaded) => {
                pipeline::outln!("{}: ok (scenario '{}')", file.display(), loaded.scenario.name);
                ExitCode::SUCCESS
            }
            Err(code) => code,
        },
        Some(Command::Sweep { file, seeds, jobs, shard, report }) => {
            let loaded = match load_or_default(Some(&file)) {
                Ok(loaded) => loaded,
                Err(code) => return code,
            };
            match pipeline::cli::sweep::SweepPlan::parse(&seeds, shard.as_deref(), jobs) {
                Ok(plan) => pipeline::cli::sweep::run_sweep(&loaded, &plan, &report),
                Err(message) => {
                    eprintln!("error: {message}");
                    ExitCode::from(2)
                }
            }
        }
        Some(Command::Commonroad { file, solution, vehicle, problem, seed, report, record, json }) => {
            let mut loaded = match scenario::commonroad::scenario_for(&file, vehicle, problem) {
                Ok(loaded) => loaded,
                Err(errors) => {
                    for error in errors {
                        eprintln!("error: {error}");
                    }
                    return ExitCode::from(2);
                }
            };
            if let Some(seed) = seed {
                loaded.scenario.seed = seed;
            }
            let outputs = pipeline::cli::Outputs {
                report_dir: report.as_deref(),
                record: record.as_deref(),
                solution: solution.as_deref(),
                json,
            };
            pipeline::cli::run_with_outputs(&loaded, outputs)
        }
        Some(Command::CommonroadSweep { folder, report, jobs, shard, vehicle, solutions }) => {
            use pipeline::cli::commonroad_sweep::{CommonRoadSweepPlan, run_commonroad_sweep};
            match CommonRoadSweepPlan::new(&folder, shard.as_deref(), vehicle, jobs) {
                Ok(plan) => run_commonroad_sweep(&plan, &report, solutions),
                Err(message) => {
                    eprintln!("error: {message}");
                    ExitCode::from(2)
                }
            }
        }
        Some(Command::SweepMerge { out_dir, shard_dirs }) => {
            pipeline::cli::sweep_merge::run_merge(&out_dir, &shard_dirs)
        }
        None => {
            let mut loaded = match load_or_default(cli.run.scenario.as_deref()) {
                Ok(loaded) => loaded,
                Err(code) => return code,
            };
            if let Some(seed) = cli.run.seed {
                loaded.scenario.seed = seed;
            }
            if let Some(clock) = cli.run.clock {
                loaded.scenario.clock = match clock {
                    ClockArg::Sim => scenario::ClockMode::Sim,
                    ClockArg::Wall => scenario::ClockMode::Wall,
                };
            }
            if let Some(seconds) = cli.run.duration_s {
                match common::checked::Positive::new(seconds) {
                    Some(seconds) => {
                        loaded.scenario.stop.laps = None;
                        loaded.scenario.stop.max_duration_s = seconds;
                    }
                    None => {
                        eprintln!("error: --duration-s {seconds}: expected a positive, finite number of seconds");
                        return ExitCode::from(2);
                    }
                }
            }
            pipeline::cli::run_once(&loaded, cli.run.report.as_deref(), cli.run.record.as_deref(), cli.run.json)
        }
    }
}
