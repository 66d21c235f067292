//! Runs the particle filter on the Udacity kidnapped-vehicle data with the upstream evaluation
//! protocol (see `shared/data/README.md`) and prints the scores, optionally as JSON.
//!
//! `cargo run --release -p drive-stack-localization --example kidnapped_vehicle -- --data DIR [--particles N]
//! [--seed S] [--global] [--kidnap-at STEP] [--json]`
//!
//! The filter runs with the default configuration, which calibrates its motion model online
//! (the estimate is printed); `--log-config` runs it with
//! [`localization::evaluation::log_config`] instead, the log's measured timing set by hand, and
//! `--no-calibration` / `--no-adaptive-noise` switch those parts off. In the JSON, `mean_error_*` and `max_error_m` are of the best (highest-weight) particle, the upstream
//! estimator (`max_error_of` says so), and `rmse_*` and `max_mean_error_m` of the weighted mean,
//! the filter's output.

use clap::Parser;
use common::messages::PoseEstimate;
use common::units::angle_diff;
use localization::data::{KidnappedVehicleData, load_kidnapped_vehicle};
use localization::evaluation::{
    CHECK_FROM_STEP, ProtocolOptions, ProtocolSummary, RECOVERED_M, log_config, run_protocol,
};
use localization::{ParticleFilter, ParticleFilterConfig};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(about = "Particle-filter localization on the Udacity kidnapped-vehicle data")]
struct Args {
    /// The data folder (map_data.txt, control_data.txt, gt_data.txt, observation/).
    #[arg(long)]
    data: PathBuf,
    /// Number of particles (default: the filter's default).
    #[arg(long)]
    particles: Option<usize>,
    /// Seed of the protocol noise and of the filter.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Start without a GPS fix (uniform over the map, KLD-adaptive count).
    #[arg(long)]
    global: bool,
    /// Replace the particles at this step by particles around a pose 50 m away.
    #[arg(long)]
    kidnap_at: Option<usize>,
    /// Per-step motion noise of the filter in x and y, metres (default: the log's, 0.005).
    #[arg(long)]
    motion_sigma_xy: Option<f64>,
    /// Per-step motion noise of the filter in heading, radians (default: the log's, 0.0002).
    #[arg(long)]
    motion_sigma_yaw: Option<f64>,
    /// Reference point offset ahead of the rotation centre, metres (default: the log's, 0).
    #[arg(long)]
    offset_m: Option<f64>,
    /// Heading lead of the direction of motion, seconds (default: the log's, 0.15).
    #[arg(long)]
    heading_lead_s: Option<f64>,
    /// Speed extrapolation, steps (default: the log's, 1).
    #[arg(long)]
    speed_lookahead_steps: Option<f64>,
    /// Prior probability of a wrong control per step (default: the filter's).
    #[arg(long)]
    outlier_prior: Option<f64>,
    /// Observation sigma assumed by the filter, metres (default: the filter's).
    #[arg(long)]
    observation_sigma: Option<f64>,
    /// Resampling threshold as a fraction of the particle count (default: the filter's).
    #[arg(long)]
    ess_fraction: Option<f64>,
    /// Fraction of particles moved by the outlier component of the motion model (default: the filter's).
    #[arg(long)]
    outlier_fraction: Option<f64>,
    /// Steps the alternative motion hypothesis of an ambiguous step is kept; 0 decides on one
    /// step's observations (default: the filter's).
    #[arg(long)]
    hypothesis_lag_steps: Option<u32>,
    /// Posterior probability above which a motion component is kept as the alternative
    /// (default: the filter's).
    #[arg(long)]
    hypothesis_min_probability: Option<f64>,
    /// Warm-up noise factor (default: the filter's).
    #[arg(long)]
    warmup_factor: Option<f64>,
    /// Print every step whose best-particle error exceeds this (metres) to stderr.
    #[arg(long)]
    trace_above_m: Option<f64>,
    /// Start from the log's measured motion model (`evaluation::log_config`).
    #[arg(long)]
    log_config: bool,
    /// Keep the motion model fixed (no online calibration).
    #[arg(long)]
    no_calibration: bool,
    /// Keep the motion noise fixed (no adaptation).
    #[arg(long)]
    no_adaptive_noise: bool,
    /// Print one JSON object as the last line.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, serde::Serialize)]
struct Summary {
    #[serde(flatten)]
    protocol: ProtocolSummary,
    filter_s: f64,
    run_cpu_s: f64,
    total_s: f64,
    calibration: Option<localization::MotionCalibration>,
}

/// CPU time this thread has run, seconds, from `/proc/thread-self/schedstat` (Linux); `None`
/// elsewhere. Unlike wall time it does not count time the thread waited for a busy CPU.
fn thread_cpu_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let nanos: f64 = text.split_whitespace().next()?.parse().ok()?;
    Some(nanos * 1e-9)
}

/// Runs `work` and returns its result with the elapsed wall time in seconds.
#[expect(clippy::disallowed_methods, reason = "the runner measures the time spent in the filter")]
fn timed<T>(work: impl FnOnce() -> T) -> (T, f64) {
    let start = std::time::Instant::now();
    let result = work();
    (result, start.elapsed().as_secs_f64())
}

fn main() -> ExitCode {
    let args = Args::parse();
    match timed(|| run(&args)) {
        (Ok(mut summary), total_s) => {
            summary.total_s = total_s;
            print_summary(&summary);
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
        (Err(message), _) => {
            eprintln!("error: {message}");
            ExitCode::from(2)
        }
    }
}

fn run(args: &Args) -> Result<Summary, String> {
    let data = load_kidnapped_vehicle(&args.data).map_err(|e| e.to_string())?;
    // The defaults calibrate the motion model online; `log_config` sets what was measured about
    // this log's vehicle by hand (documented there).
    let by_hand = |config: ParticleFilterConfig| if args.log_config { log_config(config) } else { config };
    let mut config = by_hand(ParticleFilterConfig::default());
    if args.global {
        config = by_hand(ParticleFilterConfig::global(args.particles.unwrap_or(config.particles)));
    } else if let Some(particles) = args.particles {
        config.particles = particles;
    }
    if args.no_calibration {
        config.calibration = None;
    }
    if args.no_adaptive_noise {
        config.adaptive_noise = None;
    }
    if let Some(sigma) = args.motion_sigma_xy {
        config.motion_noise.x_m = sigma;
        config.motion_noise.y_m = sigma;
    }
    if let Some(sigma) = args.observation_sigma {
        config.observation_sigma_x_m = sigma;
        config.observation_sigma_y_m = sigma;
    }
    if let Some(fraction) = args.ess_fraction {
        config.resample_ess_fraction = fraction;
    }
    if let Some(fraction) = args.outlier_fraction {
        config.motion_outlier_fraction = fraction;
    }
    if let Some(steps) = args.hypothesis_lag_steps {
        config.motion_hypothesis_lag_steps = steps;
    }
    if let Some(probability) = args.hypothesis_min_probability {
        config.motion_hypothesis_min_probability = probability;
    }
    if let Some(factor) = args.warmup_factor {
        config.warmup_noise_factor = factor;
    }
    if let Some(offset_m) = args.offset_m {
        config.reference_offset_m = offset_m;
    }
    if let Some(lead_s) = args.heading_lead_s {
        config.heading_lead_s = lead_s;
    }
    if let Some(steps) = args.speed_lookahead_steps {
        config.speed_lookahead_steps = steps;
    }
    if let Some(prior) = args.outlier_prior {
        config.motion_outlier_prior = prior;
    }
    if let Some(sigma) = args.motion_sigma_yaw {
        config.motion_noise.heading_rad = sigma;
    }
    let mut filter_s = 0.0;
    let mut run_cpu_s = 0.0;
    let trace_above_m = args.trace_above_m;
    let mut step = 0usize;
    let options = ProtocolOptions { seed: args.seed, global: args.global, kidnap_at: args.kidnap_at };
    let cpu_before = thread_cpu_s();
    let mut calibration = None;
    let protocol = run_protocol(&data, config, options, |filter, input| {
        let (estimate, seconds) = timed(|| filter.step(input));
        calibration = Some(filter.motion_calibration());
        filter_s += seconds;
        if let Some(limit) = trace_above_m {
            trace(filter, &data, step, &estimate, limit);
        }
        step += 1;
        estimate
    })
    .map_err(|e| e.to_string())?;
    if let (Some(before), Some(after)) = (cpu_before, thread_cpu_s()) {
        run_cpu_s = after - before;
    }
    Ok(Summary { protocol, filter_s, run_cpu_s, total_s: 0.0, calibration })
}

/// Prints the steps whose best-particle error exceeds `limit_m`.
fn trace(filter: &ParticleFilter, data: &KidnappedVehicleData, step: usize, estimate: &PoseEstimate, limit_m: f64) {
    let truth = data.ground_truth[step];
    let best = filter.best_particle();
    let error_m = (best.x_m - truth.x_m).hypot(best.y_m - truth.y_m);
    let d = filter.diagnostics();
    if error_m > limit_m {
        let eyaw = angle_diff(best.heading_rad, truth.heading_rad).abs();
        let mean = estimate.pose;
        eprintln!(
            "step {step}: error {error_m:.3} m yaw {eyaw:.4}; mean error {:.3} m; fit {:.2}; motion component {:?}; injected {}; ess {:.0}; noise {:.4} m {:.5} rad; clusters {}; calibration {:.4} {:.3} {:.3} {:.5}",
            (mean.x_m - truth.x_m).hypot(mean.y_m - truth.y_m),
            d.best_fit,
            d.motion_component,
            d.injected,
            d.effective_sample_size,
            d.motion_noise.x_m,
            d.motion_noise.heading_rad,
            d.clusters,
            d.calibration.odometry_scale,
            d.calibration.speed_lookahead_steps,
            d.calibration.heading_lead_s,
            d.calibration.yaw_rate_bias_radps
        );
    }
}

fn print_summary(summary: &Summary) {
    let s = &summary.protocol;
    let mode = if s.global { "global start" } else { "GPS start" };
    println!(
        "kidnapped vehicle: {} steps, {} particles ({mode}, final {}), seed {}",
        s.steps, s.particles, s.final_particles, s.seed
    );
    println!(
        "  motion noise per step: {} m, {} m, {} rad; reference offset {} m; heading lead {} s; speed lookahead {} \
         steps; observation sigma {} m",
        s.motion_sigma_x_m,
        s.motion_sigma_y_m,
        s.motion_sigma_heading_rad,
        s.reference_offset_m,
        s.heading_lead_s,
        s.speed_lookahead_steps,
        s.observation_sigma_m
    );
    println!(
        "  robust motion model: {} of the particles test the control, prior of a wrong control {} per step",
        s.motion_outlier_fraction, s.motion_outlier_prior
    );
    println!(
        "  best particle, cumulative mean error: x {:.4} m  y {:.4} m  yaw {:.5} rad  -> {}",
        s.mean_error_x_m,
        s.mean_error_y_m,
        s.mean_error_yaw_rad,
        if s.passed { "PASSED" } else { "FAILED" }
    );
    println!("  weighted mean, RMSE: x {:.4} m  y {:.4} m  yaw {:.5} rad", s.rmse_x_m, s.rmse_y_m, s.rmse_yaw_rad);
    println!(
        "  max error after step {CHECK_FROM_STEP}: best particle {:.3} m, weighted mean {:.3} m",
        s.max_error_m, s.max_mean_error_m
    );
    if let Some(step) = s.converged_step {
        println!(
            "  converged (< {RECOVERED_M} m) at step {step}; max error afterwards: best particle {:.3} m, weighted mean {:.3} m",
            s.max_error_after_convergence_m.unwrap_or(f64::NAN),
            s.max_mean_error_after_convergence_m.unwrap_or(f64::NAN)
        );
    }
    if let Some(k) = s.kidnap_at {
        match s.recovery_steps {
            Some(steps) => println!("  kidnapped at step {k}: recovered in {steps} steps"),
            None => println!("  kidnapped at step {k}: NOT recovered"),
        }
    }
    println!(
        "  steps where the observations contradicted the control: {}, revised by the next steps: {}, degraded \
         steps: {}",
        s.motion_outlier_steps, s.motion_hypothesis_revisions, s.degraded_steps
    );
    if let Some(c) = summary.calibration {
        println!(
            "  motion calibration after {} windows: odometry scale {:.4}, speed lookahead {:.3} steps, heading lead {:.3} \
             s, yaw-rate bias {:.5} rad/s",
            c.windows, c.odometry_scale, c.speed_lookahead_steps, c.heading_lead_s, c.yaw_rate_bias_radps
        );
    }
    println!(
        "  time: filter {:.4} s (wall, in filter.step only); whole protocol loop {:.4} s on CPU; total {:.4} s wall",
        summary.filter_s, summary.run_cpu_s, summary.total_s
    );
}
