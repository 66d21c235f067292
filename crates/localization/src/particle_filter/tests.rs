//! Unit tests of the particle filter: convergence, bad input, the robust motion model and its
//! fixed-lag decision, the motion-model options, and the fast exponential.

use super::math::exp_nonpositive;
use super::*;
use common::geometry::Pose2;
use common::maps::Landmark;

fn square_map() -> LandmarkMap {
    let points = [(0.0, 0.0), (20.0, 0.0), (0.0, 20.0), (20.0, 20.0), (10.0, 35.0), (-12.0, 8.0)];
    LandmarkMap::new(points.iter().enumerate().map(|(i, &(x_m, y_m))| Landmark { id: i as u32, x_m, y_m }).collect())
}

fn observe(map: &LandmarkMap, pose: &Pose2) -> Vec<Vec2> {
    let vehicle_from_map = pose.to_transform().inverse();
    map.landmarks().iter().map(|l| vehicle_from_map * l.position()).filter(|p| p.length() <= 50.0).collect()
}

#[test]
fn converges_on_a_noise_free_fix() {
    let map = square_map();
    let truth = Pose2::new(8.0, 9.0, 0.4);
    let mut filter = ParticleFilter::new(ParticleFilterConfig::default(), map.clone(), 3).unwrap();
    let fix = GpsFix { pose: Pose2::new(8.3, 8.8, 0.41), sigma: PoseSigma::new(0.3, 0.3, 0.01) };
    let estimate = filter.step(&StepInput {
        observations: observe(&map, &truth),
        gps: Some(fix),
        dt_s: 0.1,
        ..StepInput::default()
    });
    assert!(estimate.health.is_nominal(), "{:?}", estimate.health);
    let best = filter.best_particle();
    assert!((best.x_m - 8.0).abs() < 0.15 && (best.y_m - 9.0).abs() < 0.15, "{best:?}");
}

#[test]
fn nan_observations_degrade_health_but_never_produce_nan() {
    let map = square_map();
    let mut filter = ParticleFilter::new(ParticleFilterConfig::default(), map, 1).unwrap();
    let fix = GpsFix { pose: Pose2::new(8.0, 9.0, 0.4), sigma: PoseSigma::new(0.3, 0.3, 0.01) };
    let input = StepInput {
        observations: vec![Vec2::new(f64::NAN, 1.0), Vec2::new(1e300, -1e300)],
        gps: Some(fix),
        control: Control { speed_mps: f64::INFINITY, yaw_rate_radps: 0.0 },
        dt_s: f64::NAN,
        ..StepInput::default()
    };
    let estimate = filter.step(&input);
    assert!(!estimate.health.is_nominal());
    assert!(estimate.pose.is_finite());
    assert!(estimate.covariance.iter().flatten().all(|v| v.is_finite()));
    let again = filter.step(&input);
    assert!(again.pose.is_finite());
}

#[test]
fn fast_exp_matches_libm() {
    let mut x = 0.0;
    while x > -700.0 {
        let (fast, exact) = (exp_nonpositive(x), x.exp());
        assert!((fast - exact).abs() <= 4.0 * f64::EPSILON * exact, "{x}: {fast} vs {exact}");
        x -= 0.013_7;
    }
    assert_eq!(exp_nonpositive(0.0), 1.0);
    assert_eq!(exp_nonpositive(-800.0), 0.0);
    assert_eq!(exp_nonpositive(f64::NEG_INFINITY), 0.0);
    assert!(exp_nonpositive(f64::NAN).is_nan());
}

/// Regression: a control that says the vehicle drove 0.9 m while it stood still must not move
/// the estimate (the kidnapped-vehicle log has such steps).
#[test]
fn a_wrong_control_is_recognised_and_not_followed() {
    let map = square_map();
    let truth = Pose2::new(8.0, 9.0, 0.4);
    let mut filter = ParticleFilter::new(ParticleFilterConfig::default(), map.clone(), 5).unwrap();
    let fix = GpsFix { pose: Pose2::new(8.1, 8.9, 0.41), sigma: PoseSigma::new(0.1, 0.1, 0.005) };
    let mut input =
        StepInput { observations: observe(&map, &truth), gps: Some(fix), dt_s: 0.1, ..StepInput::default() };
    for _ in 0..30 {
        filter.step(&input);
        assert_eq!(filter.diagnostics().motion_component, MotionComponent::Nominal);
        input.gps = None;
    }
    input.control = Control { speed_mps: 9.0, yaw_rate_radps: 0.0 };
    filter.step(&input);
    assert_eq!(filter.diagnostics().motion_component, MotionComponent::Hold);
    let best = filter.best_particle();
    assert!(best.position().distance(truth.position()) < 0.1, "{best:?}");
}

#[test]
fn right_controls_are_followed() {
    let map = square_map();
    let mut truth = Pose2::new(-5.0, 9.0, 0.1);
    let mut filter = ParticleFilter::new(ParticleFilterConfig::default(), map.clone(), 6).unwrap();
    let fix = GpsFix { pose: truth, sigma: PoseSigma::new(0.1, 0.1, 0.005) };
    let control = Control { speed_mps: 8.0, yaw_rate_radps: 0.0 };
    for step in 0..40 {
        if step > 0 {
            truth =
                Pose2::new(truth.x_m + 0.8 * truth.heading_rad.cos(), truth.y_m + 0.8 * truth.heading_rad.sin(), 0.1);
        }
        let input = StepInput {
            observations: observe(&map, &truth),
            gps: (step == 0).then_some(fix),
            control: if step > 0 { control } else { Control::default() },
            dt_s: 0.1,
            ..StepInput::default()
        };
        filter.step(&input);
        assert_eq!(filter.diagnostics().motion_component, MotionComponent::Nominal, "step {step}");
        assert!(filter.diagnostics().motion_outliers > 0 || step == 0, "step {step}");
    }
    let best = filter.best_particle();
    assert!(best.position().distance(truth.position()) < 0.1, "{best:?} vs {truth:?}");
}

/// Regression: the observations of one step can favour a wrong move (here they are of a pose
/// 0.6 m ahead, a 5-sigma noise event of six observations) while the control was right. The
/// step's decision cannot know better, but the fixed-lag decision must undo it at the next
/// step instead of letting the cloud drift back over many steps.
#[test]
fn a_wrong_motion_decision_is_undone_by_the_next_observations() {
    let map = square_map();
    let mut truth = Pose2::new(-5.0, 9.0, 0.1);
    let mut filter = ParticleFilter::new(ParticleFilterConfig::default(), map.clone(), 6).unwrap();
    let fix = GpsFix { pose: truth, sigma: PoseSigma::new(0.1, 0.1, 0.005) };
    let control = Control { speed_mps: 8.0, yaw_rate_radps: 0.0 };
    for step in 0..33 {
        if step > 0 {
            truth =
                Pose2::new(truth.x_m + 0.8 * truth.heading_rad.cos(), truth.y_m + 0.8 * truth.heading_rad.sin(), 0.1);
        }
        let seen_from = if step == 30 {
            Pose2::new(truth.x_m + 0.6 * truth.heading_rad.cos(), truth.y_m + 0.6 * truth.heading_rad.sin(), 0.1)
        } else {
            truth
        };
        let input = StepInput {
            observations: observe(&map, &seen_from),
            gps: (step == 0).then_some(fix),
            control: if step > 0 { control } else { Control::default() },
            dt_s: 0.1,
            ..StepInput::default()
        };
        filter.step(&input);
        let error_m = filter.best_particle().position().distance(truth.position());
        match step {
            30 => assert_eq!(filter.diagnostics().motion_component, MotionComponent::Spread, "the premise"),
            31 => {
                assert!(filter.diagnostics().motion_hypothesis_revised, "step 31: {:?}", filter.diagnostics());
                assert!(error_m < 0.2, "step 31: {error_m} m");
            }
            32 => assert!(error_m < 0.1, "step 32: {error_m} m"),
            _ => {}
        }
    }
}

/// Drives identical particles without noise or observations and returns the pose after each
/// control.
fn dead_reckon(config: ParticleFilterConfig, controls: &[Control]) -> Vec<Pose2> {
    let config = ParticleFilterConfig {
        motion_noise: PoseSigma::new(0.0, 0.0, 0.0),
        motion_outlier_fraction: 0.0,
        warmup_noise_factor: 1.0,
        ..config
    };
    let mut filter = ParticleFilter::new(config, square_map(), 1).unwrap();
    filter.init_from_fix(&GpsFix { pose: Pose2::new(0.0, 0.0, 0.0), sigma: PoseSigma::new(0.0, 0.0, 0.0) });
    controls
        .iter()
        .map(|&control| filter.step(&StepInput { control, dt_s: 0.1, ..StepInput::default() }).pose)
        .collect()
}

#[test]
fn speed_lookahead_extrapolates_the_last_speed_change() {
    let controls = [10.0, 12.0, 12.0].map(|speed_mps| Control { speed_mps, yaw_rate_radps: 0.0 });
    let held = dead_reckon(ParticleFilterConfig::default(), &controls);
    let config = ParticleFilterConfig { speed_lookahead_steps: 1.0, ..ParticleFilterConfig::default() };
    let ahead = dead_reckon(config, &controls);
    let x = |poses: &[Pose2]| poses.iter().map(|p| p.x_m).collect::<Vec<_>>();
    for (got, want) in x(&held).iter().zip([1.0, 2.2, 3.4]) {
        assert!((got - want).abs() < 1e-9, "held: {:?}", x(&held));
    }
    // The first step has no previous speed; the second extrapolates 12 + 2, the third 12 + 0.
    for (got, want) in x(&ahead).iter().zip([1.0, 2.4, 3.6]) {
        assert!((got - want).abs() < 1e-9, "lookahead: {:?}", x(&ahead));
    }
}

#[test]
fn heading_lead_turns_the_direction_of_motion() {
    let control = [Control { speed_mps: 10.0, yaw_rate_radps: 1.0 }];
    let config = ParticleFilterConfig { heading_lead_s: 0.15, ..ParticleFilterConfig::default() };
    let pose = dead_reckon(config, &control)[0];
    // CTRV's chord follows the mid-step heading (0.05 rad); the lead adds 0.15 s * 1 rad/s.
    let direction = pose.y_m.atan2(pose.x_m);
    assert!((direction - 0.2).abs() < 1e-9, "{pose:?}");
    assert!((pose.heading_rad - 0.1).abs() < 1e-9, "{pose:?}");
}

#[test]
fn empty_map_is_a_configuration_error() {
    let error = ParticleFilter::new(ParticleFilterConfig::default(), LandmarkMap::new(Vec::new()), 1).unwrap_err();
    assert_eq!(error.field, "map", "{error}");
    assert!(error.to_string().contains("`map` is empty"), "{error}");
}

/// Regression: the output of a cloud split 70/30 between two places 50 m apart was their
/// weighted mean, 15 m from both; it must be the heavier cluster's mean and covariance.
#[test]
fn the_estimate_of_a_split_cloud_is_its_dominant_cluster() {
    let mut filter = ParticleFilter::new(ParticleFilterConfig::default(), square_map(), 2).unwrap();
    let here = Pose2::new(5.0, 5.0, 0.3);
    filter.replace_particles_around(here, PoseSigma::new(0.2, 0.2, 0.01), 100);
    for i in 0..30 {
        filter.particles.x[i] += 50.0;
    }
    filter.compute_estimates();
    let mean = filter.weighted_mean();
    assert!(mean.position().distance(here.position()) < 0.1, "{mean:?}");
    assert!(filter.covariance[0][0] < 0.1 && filter.covariance[1][1] < 0.1, "{:?}", filter.covariance);
    assert_eq!(filter.diagnostics.clusters, 2);
    assert!((filter.diagnostics.cluster_weight - 0.7).abs() < 1e-9, "{:?}", filter.diagnostics);
    // A compact cloud is its own single cluster.
    filter.replace_particles_around(here, PoseSigma::new(0.2, 0.2, 0.01), 100);
    filter.compute_estimates();
    assert_eq!(filter.diagnostics.clusters, 1);
}
