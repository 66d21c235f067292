//! Runs the kidnapped-vehicle protocol (see `kidnapped_vehicle.rs` and `shared/data/README.md`)
//! on a range of seeds in the three acceptance modes (GPS start, global start, kidnapping at step
//! 1000) and prints the worst figures of each mode, and every run whose error after step 100
//! reaches 0.2 m with the steps where it does.
//!
//! `cargo run --release -p drive-stack-localization --example kidnapped_vehicle_sweep -- --data DIR
//! [--seeds 40] [--particles N]`
//!
//! The filter runs with the default configuration (self-calibrating motion model), as in the
//! tests; `--log-config` uses [`localization::evaluation::log_config`] instead.

use clap::Parser;
use localization::ParticleFilterConfig;
use localization::data::{KidnappedVehicleData, load_kidnapped_vehicle};
use localization::evaluation::{
    CHECK_FROM_STEP, DT_S, ProtocolOptions, ProtocolSummary, RECOVERED_M, log_config, run_protocol,
};
use std::path::PathBuf;
use std::process::ExitCode;

/// The error bound whose excursions are listed, metres.
const BOUND_M: f64 = 0.2;

#[derive(Parser, Debug)]
#[command(about = "The kidnapped-vehicle protocol over many seeds: worst figures per mode")]
struct Args {
    /// The data folder (map_data.txt, control_data.txt, gt_data.txt, observation/).
    #[arg(long)]
    data: PathBuf,
    /// Seeds 1..=this.
    #[arg(long, default_value_t = 40)]
    seeds: u64,
    /// Number of particles (default: the filter's default).
    #[arg(long)]
    particles: Option<usize>,
    /// Start from the log's hand-set motion model (`evaluation::log_config`).
    #[arg(long)]
    log_config: bool,
}

/// One run: its summary and the steps after step 100 where either estimate was at least
/// [`BOUND_M`] off (not counting the steps from a kidnapping until the best particle is within
/// 1 m again; the re-convergence after that counts).
struct Run {
    summary: ProtocolSummary,
    excursions: Vec<(usize, f64, f64)>,
}

fn run(data: &KidnappedVehicleData, config: ParticleFilterConfig, options: ProtocolOptions) -> Result<Run, String> {
    let mut excursions = Vec::new();
    let mut recovered = false;
    let summary = run_protocol(data, config, options, |filter, input| {
        let estimate = filter.step(input);
        let step = (input.stamp.as_secs_f64() / DT_S).round() as usize;
        let truth = data.ground_truth[step].position();
        let best_m = filter.best_particle().position().distance(truth);
        let mean_m = estimate.pose.position().distance(truth);
        // From a kidnapping until the best particle is within 1 m again, as in the protocol.
        recovered |= best_m < RECOVERED_M;
        if options.kidnap_at == Some(step) {
            recovered = best_m < RECOVERED_M;
        }
        let kidnapped = options.kidnap_at.is_some_and(|k| step >= k) && !recovered;
        if step >= CHECK_FROM_STEP && !kidnapped && best_m.max(mean_m) >= BOUND_M {
            excursions.push((step, best_m, mean_m));
        }
        estimate
    })
    .map_err(|e| e.to_string())?;
    Ok(Run { summary, excursions })
}

fn main() -> ExitCode {
    let args = Args::parse();
    match sweep(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::from(2)
        }
    }
}

fn sweep(args: &Args) -> Result<(), String> {
    let data = load_kidnapped_vehicle(&args.data).map_err(|e| e.to_string())?;
    let particles = args.particles.unwrap_or(ParticleFilterConfig::default().particles);
    let by_hand = |config: ParticleFilterConfig| if args.log_config { log_config(config) } else { config };
    let gps = by_hand(ParticleFilterConfig { particles, ..ParticleFilterConfig::default() });
    let global = by_hand(ParticleFilterConfig::global(particles));
    let modes = [
        ("GPS start", gps, false, None),
        ("global start", global, true, None),
        ("kidnap at 1000", gps, false, Some(1000)),
    ];
    for (name, config, global, kidnap_at) in modes {
        let mut runs = Vec::new();
        for seed in 1..=args.seeds {
            runs.push(run(&data, config, ProtocolOptions { seed, global, kidnap_at })?);
        }
        print_mode(name, &runs);
    }
    Ok(())
}

/// The largest `value` over the runs and its seed.
fn worst(runs: &[Run], value: impl Fn(&ProtocolSummary) -> f64) -> (f64, u64) {
    runs.iter()
        .map(|r| (value(&r.summary), r.summary.seed))
        .fold((f64::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a })
}

fn print_mode(name: &str, runs: &[Run]) {
    let (best_m, best_seed) = worst(runs, |s| s.max_error_m);
    let (mean_m, mean_seed) = worst(runs, |s| s.max_mean_error_m);
    let (x_m, x_seed) = worst(runs, |s| s.mean_error_x_m);
    let (y_m, y_seed) = worst(runs, |s| s.mean_error_y_m);
    let (yaw_rad, yaw_seed) = worst(runs, |s| s.mean_error_yaw_rad);
    let all_passed = runs.iter().all(|r| r.summary.passed);
    println!("{name}: {} runs, all passed: {all_passed}", runs.len());
    println!(
        "  worst max error after step {CHECK_FROM_STEP}: best particle {best_m:.3} m (seed {best_seed}), weighted mean \
         {mean_m:.3} m (seed {mean_seed})"
    );
    println!(
        "  worst cumulative mean error: x {x_m:.4} m (seed {x_seed}), y {y_m:.4} m (seed {y_seed}), yaw {yaw_rad:.5} rad \
         (seed {yaw_seed})"
    );
    if runs.iter().any(|r| r.summary.global) {
        let converged = runs.iter().map(|r| r.summary.converged_step.map_or(f64::INFINITY, |s| s as f64));
        println!("  worst converged step (< 1 m): {}", converged.fold(f64::NEG_INFINITY, f64::max));
    }
    if runs.iter().any(|r| r.summary.kidnap_at.is_some()) {
        let recovery = runs.iter().map(|r| r.summary.recovery_steps.map_or(f64::INFINITY, |s| s as f64));
        println!("  worst recovery (steps to < 1 m): {}", recovery.fold(f64::NEG_INFINITY, f64::max));
    }
    let longest = runs.iter().map(|r| longest_run(&r.excursions)).max().unwrap_or(0);
    let failing: Vec<&Run> = runs.iter().filter(|r| !r.excursions.is_empty()).collect();
    println!(
        "  runs with an error of {BOUND_M} m or more after step {CHECK_FROM_STEP}: {} of {}; longest excursion {longest} \
         step(s)",
        failing.len(),
        runs.len()
    );
    for r in failing {
        let steps: Vec<String> = r
            .excursions
            .iter()
            .map(|(step, best_m, mean_m)| format!("step {step}: {best_m:.3} / {mean_m:.3} m"))
            .collect();
        println!("    seed {}: {} (best particle / weighted mean)", r.summary.seed, steps.join(", "));
    }
}

/// The longest run of consecutive steps in `excursions`.
fn longest_run(excursions: &[(usize, f64, f64)]) -> usize {
    let (mut longest, mut current, mut previous) = (0, 0, None);
    for &(step, _, _) in excursions {
        current = if previous == Some(step.wrapping_sub(1)) { current + 1 } else { 1 };
        longest = longest.max(current);
        previous = Some(step);
    }
    longest
}
