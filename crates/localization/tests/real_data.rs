//! Runs the particle filter on the Udacity kidnapped-vehicle data with the upstream protocol and
//! checks the acceptance criteria on seeds 1..=10: the accuracy targets from a GPS start, global
//! localization (converged within 100 steps, then under 0.2 m), kidnap recovery, determinism.
//!
//! "Error" is checked for both estimates the runner reports: the best (highest-weight) particle,
//! the upstream estimator, and the weighted mean, the filter's output.

use localization::ParticleFilterConfig;
use localization::data::{KidnappedVehicleData, load_kidnapped_vehicle};
use localization::evaluation::{CHECK_FROM_STEP, ProtocolOptions, ProtocolSummary, log_config, run_protocol};

/// The acceptance seeds.
const SEEDS: std::ops::RangeInclusive<u64> = 1..=10;
/// From step 100 on, neither estimate may be farther than this from the truth, metres.
const MAX_ERROR_M: f64 = 0.2;

fn data() -> Option<KidnappedVehicleData> {
    let path = common::testdata::data_path("kidnapped-vehicle")?;
    Some(load_kidnapped_vehicle(&path).expect("the reference data loads"))
}

fn run(data: &KidnappedVehicleData, config: ParticleFilterConfig, options: ProtocolOptions) -> ProtocolSummary {
    run_protocol(data, config, options, |filter, input| filter.step(input)).expect("valid configuration")
}

fn gps_config() -> ParticleFilterConfig {
    log_config(ParticleFilterConfig::default())
}

fn global_config() -> ParticleFilterConfig {
    log_config(ParticleFilterConfig::global(ParticleFilterConfig::default().particles))
}

#[test]
fn gps_start_meets_the_accuracy_targets_on_every_seed() {
    let Some(data) = data() else { return };
    for seed in SEEDS {
        let s = run(&data, gps_config(), ProtocolOptions { seed, global: false, kidnap_at: None });
        assert_eq!(s.steps, 2444);
        assert!(s.passed, "seed {seed}: {s:?}");
        assert!(s.mean_error_x_m <= 0.10 && s.mean_error_y_m <= 0.10, "seed {seed}: {s:?}");
        assert!(s.mean_error_yaw_rad <= 0.004, "seed {seed}: {s:?}");
        assert_eq!(s.max_error_of, "best_particle");
        assert!(s.max_error_m < MAX_ERROR_M, "seed {seed}: best particle after step {CHECK_FROM_STEP}: {s:?}");
        assert!(s.max_mean_error_m < MAX_ERROR_M, "seed {seed}: weighted mean after step {CHECK_FROM_STEP}: {s:?}");
    }
}

#[test]
fn global_start_converges_within_100_steps_then_stays_under_0_2_m() {
    let Some(data) = data() else { return };
    for seed in SEEDS {
        let s = run(&data, global_config(), ProtocolOptions { seed, global: true, kidnap_at: None });
        assert!(s.converged_step.is_some_and(|step| step <= CHECK_FROM_STEP), "seed {seed}: {s:?}");
        assert!(s.passed, "seed {seed}: {s:?}");
        assert!(s.max_error_m < MAX_ERROR_M, "seed {seed}: best particle after step {CHECK_FROM_STEP}: {s:?}");
        assert!(s.max_mean_error_m < MAX_ERROR_M, "seed {seed}: weighted mean after step {CHECK_FROM_STEP}: {s:?}");
    }
}

#[test]
fn kidnapping_at_step_1000_recovers_within_50_steps_on_every_seed() {
    let Some(data) = data() else { return };
    for seed in SEEDS {
        let s = run(&data, gps_config(), ProtocolOptions { seed, global: false, kidnap_at: Some(1000) });
        assert!(s.recovery_steps.is_some_and(|steps| steps <= 50), "seed {seed}: {s:?}");
    }
}

/// Regression: the log's vehicle stands still for one step at steps 237, 1041 and 1870 while its
/// controls say it drives 0.6-0.9 m, and moves 5 cm of 0.77 m at step 2443; the filter must say
/// that the control was wrong there (and nowhere else on these seeds) instead of following it.
#[test]
fn the_logs_wrong_controls_are_recognised() {
    let Some(data) = data() else { return };
    for seed in [1, 2] {
        let s = run(&data, gps_config(), ProtocolOptions { seed, global: false, kidnap_at: None });
        assert_eq!(s.motion_outlier_steps, 4, "seed {seed}: {s:?}");
    }
}

#[test]
fn same_seed_same_run() {
    let Some(data) = data() else { return };
    let options = ProtocolOptions { seed: 5, global: false, kidnap_at: Some(700) };
    let first = run(&data, gps_config(), options);
    let second = run(&data, gps_config(), options);
    assert_eq!(first, second);
}
