//! Runs the particle filter on the Udacity kidnapped-vehicle data with the upstream protocol and
//! checks the accuracy targets, global localization, kidnap recovery and determinism.

use localization::ParticleFilterConfig;
use localization::data::{KidnappedVehicleData, load_kidnapped_vehicle};
use localization::evaluation::{ProtocolOptions, ProtocolSummary, run_protocol};

fn data() -> Option<KidnappedVehicleData> {
    let path = common::testdata::data_path("kidnapped-vehicle")?;
    Some(load_kidnapped_vehicle(&path).expect("the reference data loads"))
}

fn run(data: &KidnappedVehicleData, config: ParticleFilterConfig, options: ProtocolOptions) -> ProtocolSummary {
    run_protocol(data, config, options, |filter, input| filter.step(input)).expect("valid configuration")
}

#[test]
fn default_filter_meets_the_accuracy_targets() {
    let Some(data) = data() else { return };
    for seed in [1, 2] {
        let summary =
            run(&data, ParticleFilterConfig::default(), ProtocolOptions { seed, global: false, kidnap_at: None });
        assert!(summary.passed, "seed {seed}: {summary:?}");
        assert!(summary.mean_error_x_m <= 0.10, "seed {seed}: {summary:?}");
        assert!(summary.mean_error_y_m <= 0.10, "seed {seed}: {summary:?}");
        assert!(summary.mean_error_yaw_rad <= 0.004, "seed {seed}: {summary:?}");
        assert_eq!(summary.steps, 2444);
    }
}

#[test]
fn global_start_converges_and_kidnapping_recovers() {
    let Some(data) = data() else { return };
    let config = ParticleFilterConfig::global(ParticleFilterConfig::default().particles);
    let global = run(&data, config, ProtocolOptions { seed: 3, global: true, kidnap_at: None });
    assert!(global.converged_step.is_some_and(|step| step <= 100), "{global:?}");
    assert!(global.passed, "{global:?}");
    let kidnapped =
        run(&data, ParticleFilterConfig::default(), ProtocolOptions { seed: 4, global: false, kidnap_at: Some(1000) });
    assert!(kidnapped.recovery_steps.is_some_and(|steps| steps <= 50), "{kidnapped:?}");
}

#[test]
fn same_seed_same_run() {
    let Some(data) = data() else { return };
    let options = ProtocolOptions { seed: 5, global: false, kidnap_at: Some(700) };
    let first = run(&data, ParticleFilterConfig::default(), options);
    let second = run(&data, ParticleFilterConfig::default(), options);
    assert_eq!(first, second);
}
