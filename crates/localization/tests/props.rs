//! Property tests: beliefs sum to 1, particle weights stay finite and normalised for any finite
//! observations, systematic resampling keeps the count and is unbiased, and the map-frame
//! transform of observations inverts, a generated log written in the Udacity files reads back as
//! generated, the motion calibration stays within its bounds, and the estimate's covariance (of
//! the dominant cluster) is symmetric positive semi-definite.

use common::geometry::{Pose2, Vec2};
use common::maps::{Landmark, LandmarkMap};
use common::strategies::{landmark_map, point, pose};
use localization::data::{load_kidnapped_vehicle, write_kidnapped_vehicle};
use localization::evaluation::{ProtocolOptions, run_protocol};
use localization::markov::{Grid2dConfig, Markov1dConfig, MarkovGrid2d, MarkovLocalizer1d};
use localization::resample::systematic_resample;
use localization::synth::{FAMILY, SynthSpec, family, generate};
use localization::{
    CalibrationConfig, Control, GpsFix, KldConfig, ParticleFilter, ParticleFilterConfig, PoseSigma, StepInput,
    observation_in_map,
};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A finite value that is sometimes huge, to stress the arithmetic.
fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![4 => -100.0f64..100.0, 1 => -1e6f64..1e6, 1 => prop::sample::select(vec![1e300, -1e300, 0.0, 1e-300])]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn markov_1d_belief_sums_to_one(
        landmarks in prop::collection::vec(-20.0f64..120.0, 0..8),
        moves in prop::collection::vec(-5.0f64..5.0, 1..8),
        observations in prop::collection::vec(prop::collection::vec(wild(), 0..5), 8),
        parked in any::<bool>(),
    ) {
        let mut filter = MarkovLocalizer1d::new(Markov1dConfig::lesson(), &landmarks).unwrap();
        if parked {
            filter.init_at_landmarks(1.0);
        }
        for (move_m, ranges) in moves.iter().zip(&observations) {
            filter.step(*move_m, ranges);
            let sum: f64 = filter.belief().iter().sum();
            prop_assert!((sum - 1.0).abs() < 1e-9, "sum {sum}");
            prop_assert!(filter.belief().iter().all(|p| p.is_finite() && *p >= 0.0));
        }
    }

    #[test]
    fn markov_grid_belief_sums_to_one(
        map in landmark_map(10, 20.0),
        moves in prop::collection::vec(point(3.0), 1..4),
        heading in -3.0f64..3.0,
        observations in prop::collection::vec(point(30.0), 0..5),
    ) {
        let config = Grid2dConfig { columns: 20, rows: 15, origin: Vec2::new(-5.0, -4.0), ..Grid2dConfig::default() };
        let mut grid = MarkovGrid2d::new(config, map).unwrap();
        for displacement in moves {
            grid.step(displacement, heading, &observations);
            let sum: f64 = grid.belief().iter().sum();
            prop_assert!((sum - 1.0).abs() < 1e-9, "sum {sum}");
        }
    }

    #[test]
    fn particle_weights_are_finite_and_normalised(
        map in landmark_map(20, 60.0),
        start in pose(60.0),
        controls in prop::collection::vec((wild(), -2.0f64..2.0), 1..4),
        observations in prop::collection::vec((wild(), wild()), 0..8),
        seed in any::<u64>(),
    ) {
        let config = ParticleFilterConfig { particles: 50, ..ParticleFilterConfig::default() };
        let mut filter = ParticleFilter::new(config, map, seed).unwrap();
        let observations: Vec<Vec2> = observations.into_iter().map(|(x, y)| Vec2::new(x, y)).collect();
        let gps = Some(GpsFix { pose: start, sigma: PoseSigma::new(1.0, 1.0, 0.1) });
        for (step, (speed_mps, yaw_rate_radps)) in controls.into_iter().enumerate() {
            let input = StepInput {
                dt_s: 0.1,
                control: Control { speed_mps, yaw_rate_radps },
                observations: observations.clone(),
                gps: if step == 0 { gps } else { None },
                ..StepInput::default()
            };
            let estimate = filter.step(&input);
            prop_assert!(estimate.pose.is_finite(), "{estimate:?}");
            prop_assert!(estimate.covariance.iter().flatten().all(|v| v.is_finite()));
            prop_assert!(is_symmetric_psd(&estimate.covariance), "{:?}", estimate.covariance);
            let weights: Vec<f64> = filter.particles().map(|(_, w)| w).collect();
            prop_assert!(weights.iter().all(|w| w.is_finite() && *w >= 0.0));
            let sum: f64 = weights.iter().sum();
            prop_assert!((sum - 1.0).abs() < 1e-9, "sum {sum}");
            prop_assert!(filter.particles().all(|(p, _)| p.is_finite()));
        }
    }

    #[test]
    fn systematic_resampling_keeps_the_count_and_is_unbiased(
        raw in prop::collection::vec(prop_oneof![1 => Just(0.0), 4 => 0.0f64..1.0], 1..40),
        count in 1usize..300,
        seed in any::<u64>(),
    ) {
        let total: f64 = raw.iter().sum();
        let weights: Vec<f64> =
            if total > 0.0 { raw.iter().map(|w| w / total).collect() } else { vec![1.0 / raw.len() as f64; raw.len()] };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut copies = vec![0.0; weights.len()];
        let mut out = Vec::new();
        const DRAWS: usize = 2000;
        for _ in 0..DRAWS {
            systematic_resample(&weights, count, rng.random::<f64>(), &mut out);
            prop_assert_eq!(out.len(), count);
            let mut these = vec![0usize; weights.len()];
            out.iter().for_each(|&i| these[i] += 1);
            for (i, c) in these.iter().enumerate() {
                // Low variance: every index gets floor or ceil of its expected count.
                let expected = count as f64 * weights[i];
                prop_assert!((*c as f64) >= (expected - 1e-6).floor() && (*c as f64) <= (expected + 1e-6).ceil(),
                    "index {i}: {c} copies, expected {expected}");
                copies[i] += *c as f64;
            }
        }
        for (i, total_copies) in copies.iter().enumerate() {
            let mean = total_copies / DRAWS as f64;
            let expected = count as f64 * weights[i];
            // The copies are floor/ceil, so the standard deviation of one draw is at most 0.5.
            prop_assert!((mean - expected).abs() < 0.06, "index {i}: mean {mean}, expected {expected}");
        }
    }

    #[test]
    fn map_frame_transform_inverts(vehicle in pose(1000.0), observation in point(100.0)) {
        let in_map = observation_in_map(&vehicle, observation);
        let via_transform = vehicle.to_transform() * observation;
        prop_assert!(in_map.distance(via_transform) < 1e-9);
        let back = vehicle.to_transform().inverse() * in_map;
        prop_assert!(back.distance(observation) < 1e-9, "{back} vs {observation}");
        // x forward, y left: an observation straight ahead lies along the heading.
        let ahead = observation_in_map(&vehicle, Vec2::new(1.0, 0.0)) - vehicle.position();
        prop_assert!((ahead - vehicle.direction()).length() < 1e-12);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn a_generated_log_reads_back_as_written(variant in 0..FAMILY.len(), steps in 2usize..60, seed in any::<u64>()) {
        let spec = SynthSpec { steps, ..family(FAMILY[variant]).expect("a family name") };
        let log = generate(&spec, seed);
        let dir = std::env::temp_dir().join(format!("localization-props-{}-{variant}-{steps}-{seed}", std::process::id()));
        write_kidnapped_vehicle(&dir, &log.data).expect("the temp dir is writable");
        let back = load_kidnapped_vehicle(&dir).expect("a written log loads");
        std::fs::remove_dir_all(&dir).expect("the temp dir is removable");
        prop_assert_eq!(back.map.landmarks(), log.data.map.landmarks());
        prop_assert_eq!(&back.controls, &log.data.controls);
        prop_assert_eq!(&back.ground_truth, &log.data.ground_truth);
        prop_assert_eq!(&back.observations, &log.data.observations);
    }
}

/// Symmetric and positive semi-definite (its leading principal minors, with a tolerance
/// relative to its scale).
fn is_symmetric_psd(c: &[[f64; 3]; 3]) -> bool {
    let scale = c.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    let tolerance = 1e-9 * scale;
    let symmetric = (0..3).all(|i| (0..3).all(|j| (c[i][j] - c[j][i]).abs() <= tolerance));
    let minor2 = c[0][0] * c[1][1] - c[0][1] * c[1][0];
    let det = c[0][0] * (c[1][1] * c[2][2] - c[1][2] * c[2][1]) - c[0][1] * (c[1][0] * c[2][2] - c[1][2] * c[2][0])
        + c[0][2] * (c[1][0] * c[2][1] - c[1][1] * c[2][0]);
    let diagonal = (0..3).all(|i| c[i][i] >= -tolerance);
    symmetric && diagonal && minor2 >= -tolerance * scale && det >= -tolerance * scale * scale
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, ..ProptestConfig::default() })]

    /// Whatever the vehicle (odometry far off, a large gyro bias, the speed row late or not),
    /// every step's calibration is finite and within the configured bounds.
    #[test]
    fn the_calibration_stays_within_its_bounds(
        variant in 0..FAMILY.len(),
        scale in 0.5f64..1.6,
        bias_radps in 0.0f64..0.3,
        seed in any::<u64>(),
    ) {
        let spec = SynthSpec {
            steps: 300,
            odometry_scale_range: (scale, scale),
            yaw_rate_bias_range_radps: (bias_radps, bias_radps),
            ..family(FAMILY[variant]).expect("a family name")
        };
        let log = generate(&spec, seed);
        let bounds = CalibrationConfig::default();
        let mut inside = true;
        run_protocol(&log.data, ParticleFilterConfig::default(), ProtocolOptions { seed, global: false, kidnap_at: None },
            |filter, input| {
                let estimate = filter.step(input);
                let c = filter.motion_calibration();
                let values = [c.odometry_scale, c.speed_lookahead_steps, c.heading_lead_s, c.yaw_rate_bias_radps];
                inside &= values.iter().enumerate().all(|(k, v)| v.is_finite() && *v >= bounds.lower[k] && *v <= bounds.upper[k]);
                estimate
            }).expect("valid configuration");
        prop_assert!(inside);
    }

    /// From a global start (a multimodal cloud) and under arbitrary observations, the reported
    /// covariance is symmetric positive semi-definite and the cluster weight a probability.
    #[test]
    fn the_cluster_covariance_is_symmetric_psd(
        map in landmark_map(20, 60.0),
        steps in prop::collection::vec((0.0f64..10.0, -0.5f64..0.5, prop::collection::vec(point(40.0), 0..8)), 1..5),
        seed in any::<u64>(),
    ) {
        let config = ParticleFilterConfig {
            particles: 50,
            kld: Some(KldConfig { min_particles: 50, max_particles: 400, ..KldConfig::default() }),
            ..ParticleFilterConfig::default()
        };
        let mut filter = ParticleFilter::new(config, map, seed).unwrap();
        for (speed_mps, yaw_rate_radps, observations) in steps {
            let input = StepInput { dt_s: 0.1, control: Control { speed_mps, yaw_rate_radps }, observations, ..StepInput::default() };
            let estimate = filter.step(&input);
            prop_assert!(estimate.pose.is_finite());
            prop_assert!(is_symmetric_psd(&estimate.covariance), "{:?}", estimate.covariance);
            let d = filter.diagnostics();
            prop_assert!(d.clusters >= 1 && d.cluster_weight > 0.0 && d.cluster_weight <= 1.0 + 1e-9, "{d:?}");
        }
    }
}

#[test]
fn a_landmark_straight_ahead_is_seen_ahead() {
    let vehicle = Pose2::new(2.0, 3.0, std::f64::consts::FRAC_PI_2);
    // Facing +y: a landmark 5 m ahead and 1 m to the left is at (1, 8).
    let in_map = observation_in_map(&vehicle, Vec2::new(5.0, 1.0));
    assert!(in_map.distance(Vec2::new(1.0, 8.0)) < 1e-12, "{in_map}");
    let map = LandmarkMap::new(vec![Landmark { id: 1, x_m: 1.0, y_m: 8.0 }]);
    assert_eq!(map.nearest(in_map).map(|(i, _)| i), Some(0));
}
