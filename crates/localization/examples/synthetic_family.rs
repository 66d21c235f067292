//! Runs the kidnapped-vehicle protocol with the default filter on the generated log family
//! ([`localization::synth::FAMILY`], seeds 1..=N) and prints per variant the worst figures of the
//! runs, the motion calibration the filter reached against the generator's truth, and the step
//! after which each parameter stayed within its tolerance ([`TOLERANCE`]; worst seed).
//!
//! `cargo run --release -p drive-stack-localization --example synthetic_family -- [--seeds 10]
//! [--variant NAME] [--global] [--kidnap-at STEP] [--write DIR]`
//!
//! `--write DIR` also writes every generated log into `DIR/<variant>-<seed>/` in the Udacity
//! files, so `kidnapped_vehicle --data` can replay one.

use clap::Parser;
use localization::ParticleFilterConfig;
use localization::data::write_kidnapped_vehicle;
use localization::evaluation::{CHECK_FROM_STEP, ProtocolOptions, run_protocol};
use localization::synth::{FAMILY, family, generate};
use std::path::PathBuf;
use std::process::ExitCode;

/// Tolerances of the convergence columns: scale, lookahead (steps), lead (s), bias (rad/s).
const TOLERANCE: [f64; 4] = [0.005, 0.25, 0.02, 0.001];

#[derive(Parser, Debug)]
#[command(about = "The default particle filter on the generated log family")]
struct Args {
    /// Seeds 1..=this per variant.
    #[arg(long, default_value_t = 10)]
    seeds: u64,
    /// Only this variant.
    #[arg(long)]
    variant: Option<String>,
    /// Start without a GPS fix.
    #[arg(long)]
    global: bool,
    /// Kidnap the filter at this step.
    #[arg(long)]
    kidnap_at: Option<usize>,
    /// Write the generated logs below this folder.
    #[arg(long)]
    write: Option<PathBuf>,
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
    let config = if args.global {
        ParticleFilterConfig::global(ParticleFilterConfig::default().particles)
    } else {
        ParticleFilterConfig::default()
    };
    let names: Vec<&str> = match &args.variant {
        Some(name) => vec![name.as_str()],
        None => FAMILY.to_vec(),
    };
    println!(
        "variant               runs pass  worst-cum-mean-m  worst-cum-yaw-rad  worst-max-mean-m(>{CHECK_FROM_STEP})  \
         worst-max-best-m  worst-recovery  calibration |est - true| max: scale lookahead lead-s bias-radps; \
         converged by step: scale lookahead lead bias"
    );
    for name in names {
        let spec = family(name).ok_or_else(|| format!("no variant {name}; one of {FAMILY:?}"))?;
        let (mut cum, mut yaw, mut mean_m, mut best_m) = ((0.0f64, 0), (0.0f64, 0), (0.0f64, 0), (0.0f64, 0));
        let mut recovery = 0usize;
        let mut passed = 0;
        let mut calibration_error = [0.0f64; 4];
        let mut converged_by = [0usize; 4];
        for seed in 1..=args.seeds {
            let log = generate(&spec, seed);
            if let Some(dir) = &args.write {
                write_kidnapped_vehicle(&dir.join(format!("{name}-{seed}")), &log.data).map_err(|e| e.to_string())?;
                let slips = log.slip_steps.first().zip(log.slip_steps.last());
                println!(
                    "{name}-{seed}: glitch rows {:?}, slip steps {slips:?}, truth {:?}",
                    log.glitch_rows, log.truth
                );
            }
            let options = ProtocolOptions { seed, global: args.global, kidnap_at: args.kidnap_at };
            let mut last_calibration = None;
            let t = log.truth;
            let truth = [t.odometry_scale, t.speed_lookahead_steps, t.heading_lead_s, t.yaw_rate_bias_radps];
            let mut step = 0usize;
            let s = run_protocol(&log.data, config, options, |filter, input| {
                let estimate = filter.step(input);
                let c = filter.motion_calibration();
                let values = [c.odometry_scale, c.speed_lookahead_steps, c.heading_lead_s, c.yaw_rate_bias_radps];
                for k in 0..4 {
                    if (values[k] - truth[k]).abs() > TOLERANCE[k] {
                        converged_by[k] = converged_by[k].max(step + 1);
                    }
                }
                step += 1;
                last_calibration = Some(c);
                estimate
            })
            .map_err(|e| e.to_string())?;
            passed += usize::from(s.passed);
            let worse = |acc: &mut (f64, u64), value: f64| {
                if value > acc.0 {
                    *acc = (value, seed);
                }
            };
            worse(&mut cum, s.mean_error_x_m.max(s.mean_error_y_m));
            worse(&mut yaw, s.mean_error_yaw_rad);
            worse(&mut mean_m, s.max_mean_error_m);
            worse(&mut best_m, s.max_error_m);
            if args.kidnap_at.is_some() {
                recovery = recovery.max(s.recovery_steps.unwrap_or(usize::MAX));
            }
            if let Some(c) = last_calibration {
                let t = log.truth;
                let errors = [
                    (c.odometry_scale - t.odometry_scale).abs(),
                    (c.speed_lookahead_steps - t.speed_lookahead_steps).abs(),
                    (c.heading_lead_s - t.heading_lead_s).abs(),
                    (c.yaw_rate_bias_radps - t.yaw_rate_bias_radps).abs(),
                ];
                for (acc, e) in calibration_error.iter_mut().zip(errors) {
                    *acc = acc.max(e);
                }
            }
        }
        println!(
            "{name:<20} {:>5} {passed:>4}  {:.4} (seed {:>2})  {:.5} (seed {:>2})  {:.3} (seed {:>2})  {:.3} (seed {:>2})  \
             {}  {:.4} {:.3} {:.3} {:.4}; {:?}",
            args.seeds,
            cum.0,
            cum.1,
            yaw.0,
            yaw.1,
            mean_m.0,
            mean_m.1,
            best_m.0,
            best_m.1,
            if args.kidnap_at.is_some() { recovery.to_string() } else { "-".into() },
            calibration_error[0],
            calibration_error[1],
            calibration_error[2],
            calibration_error[3],
            converged_by,
        );
    }
    Ok(())
}
