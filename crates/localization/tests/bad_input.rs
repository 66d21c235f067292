//! Bad input never panics or produces NaN: missing and malformed data files name the file and
//! line, an empty map is a configuration error, NaN observations degrade the health.

use common::geometry::{Pose2, Vec2};
use common::maps::{Landmark, LandmarkMap};
use localization::data::load_kidnapped_vehicle;
use localization::markov::{Markov1dConfig, MarkovLocalizer1d, load_1d};
use localization::{Control, GpsFix, ParticleFilter, ParticleFilterConfig, PoseSigma, StepInput};
use std::path::PathBuf;

/// A fresh folder under the system temp dir holding a tiny kidnapped-vehicle data set.
fn scratch_data_set(name: &str, controls: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("localization-bad-input-{}-{name}", std::process::id()));
    std::fs::create_dir_all(dir.join("observation")).expect("the temp dir is writable");
    std::fs::write(dir.join("map_data.txt"), "10 0 1\n0 10 2\n").expect("the temp dir is writable");
    std::fs::write(dir.join("gt_data.txt"), "0 0 0\n1 0 0\n").expect("the temp dir is writable");
    std::fs::write(dir.join("control_data.txt"), controls).expect("the temp dir is writable");
    std::fs::write(dir.join("observation/observations_000001.txt"), "10 0\n").expect("the temp dir is writable");
    std::fs::write(dir.join("observation/observations_000002.txt"), "9 0\n").expect("the temp dir is writable");
    dir
}

#[test]
fn missing_and_malformed_files_name_file_and_line() {
    let error = load_kidnapped_vehicle(&PathBuf::from("/nonexistent/kidnapped-vehicle")).unwrap_err();
    assert!(error.to_string().contains("map_data.txt: cannot read"), "{error}");

    let good = scratch_data_set("good", "10 0\n10 0\n");
    assert_eq!(load_kidnapped_vehicle(&good).unwrap().steps(), 2);

    let malformed = scratch_data_set("malformed", "10 0\n10 fast\n");
    let error = load_kidnapped_vehicle(&malformed).unwrap_err().to_string();
    assert!(error.ends_with("control_data.txt:2: column 2 (yaw rate): expected a number, found 'fast'"), "{error}");

    let missing_observation = scratch_data_set("missing-observation", "10 0\n10 0\n");
    std::fs::remove_file(missing_observation.join("observation/observations_000002.txt")).unwrap();
    let error = load_kidnapped_vehicle(&missing_observation).unwrap_err().to_string();
    assert!(error.contains("observations_000002.txt: cannot read"), "{error}");

    let error = load_1d(&good.join("nope.txt"), &good.join("nope.txt"), &good).unwrap_err().to_string();
    assert!(error.contains("nope.txt: cannot read"), "{error}");
    for dir in [good, malformed, missing_observation] {
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn empty_map_is_a_clear_error() {
    let error = ParticleFilter::new(ParticleFilterConfig::default(), LandmarkMap::new(Vec::new()), 1).unwrap_err();
    assert_eq!(error.to_string(), "invalid particle filter configuration: `map` is empty: no landmarks");
    // The 1-D filter accepts an empty map: every observation is then compared with the maximum range.
    let mut filter = MarkovLocalizer1d::new(Markov1dConfig::lesson(), &[]).unwrap();
    assert!(filter.step(1.0, &[5.0]).is_nominal());
    assert!((filter.belief().iter().sum::<f64>() - 1.0).abs() < 1e-12);
}

#[test]
fn nan_observations_and_controls_degrade_health_without_nan() {
    let map = LandmarkMap::new(vec![Landmark { id: 1, x_m: 10.0, y_m: 0.0 }, Landmark { id: 2, x_m: 0.0, y_m: 10.0 }]);
    let mut filter = ParticleFilter::new(ParticleFilterConfig::default(), map, 1).unwrap();
    let fix = GpsFix { pose: Pose2::new(0.0, 0.0, 0.0), sigma: PoseSigma::new(0.3, 0.3, 0.01) };
    let first = filter.step(&StepInput {
        dt_s: 0.1,
        observations: vec![Vec2::new(10.0, 0.0), Vec2::new(f64::NAN, 3.0)],
        gps: Some(fix),
        ..StepInput::default()
    });
    assert!(!first.health.is_nominal());
    for _ in 0..5 {
        let estimate = filter.step(&StepInput {
            dt_s: 0.1,
            control: Control { speed_mps: f64::NAN, yaw_rate_radps: f64::INFINITY },
            observations: vec![Vec2::new(f64::INFINITY, f64::NEG_INFINITY), Vec2::new(1e308, 1e308)],
            ..StepInput::default()
        });
        assert!(!estimate.health.is_nominal());
        assert!(estimate.pose.is_finite(), "{estimate:?}");
        assert!(estimate.covariance.iter().flatten().all(|v| v.is_finite()));
        assert!(filter.particles().all(|(pose, weight)| pose.is_finite() && weight.is_finite()));
    }
    // A GPS fix with NaN is ignored: the filter starts globally instead.
    let map = LandmarkMap::new(vec![Landmark { id: 1, x_m: 10.0, y_m: 0.0 }]);
    let mut filter = ParticleFilter::new(ParticleFilterConfig::default(), map, 2).unwrap();
    let nan_fix = GpsFix { pose: Pose2 { x_m: f64::NAN, y_m: 0.0, heading_rad: 0.0 }, sigma: fix.sigma };
    let estimate = filter.step(&StepInput { gps: Some(nan_fix), ..StepInput::default() });
    assert!(estimate.pose.is_finite());
}

/// Found by the `kidnapped_vehicle_log` fuzz target: a map with one landmark at x = 2.2e221 m
/// made the nearest-landmark lookup's cells so large that every squared distance overflowed to
/// infinity, no candidate was "nearer" than infinity, and the build indexed the landmark list with
/// the no-landmark marker. The first candidate is now taken, and each landmark is its own nearest.
#[test]
fn a_map_with_a_landmark_beyond_1e154_m_builds_its_lookup() {
    use localization::association::{DEFAULT_CELL_M, NearestLandmarkLookup};
    let text = "1.5\t-0.25\t1\n20\t4\t2\n-7.16 .05\t1\n22E220\t4\t2\n20\t4\t2\n";
    let map = LandmarkMap::parse_udacity(text, "map_data.txt").expect("finite coordinates parse");
    let lookup = NearestLandmarkLookup::new(map.clone(), DEFAULT_CELL_M, 1.2);
    for landmark in map.landmarks() {
        let (_, distance_squared) = lookup.nearest(landmark.position()).expect("a landmark");
        assert_eq!(distance_squared, 0.0, "{landmark:?}");
    }
}
