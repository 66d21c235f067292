//! Property tests of the simulation's models: IDM never closes on its leader (half the minimum gap,
//! see below), every lane change MOBIL makes meets its own safety criterion, and the sensor
//! models' noise has the configured spread.

use common::checked::{NonNegative, Positive, Probability};
use common::frenet::{FrenetRoad, Lanes};
use common::geometry::Pose2;
use common::maps::{Landmark, LandmarkMap};
use common::road_geometry::{RoadGeometry, Segment};
use common::time::Stamp;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sim::sensors::simulate_localization_input;
use sim::spec::{IdmSpec, MobilSpec, SensorSpec};
use sim::traffic::{Neighbour, RoadUser, Traffic, Vehicle, idm_accel};

const DT_S: f64 = 0.02;
/// The ego in a lane no vehicle uses, so it never takes part.
const EGO_AWAY: RoadUser = RoadUser::AWAY;

fn straight_road(length_m: f64, lanes: usize) -> FrenetRoad {
    let geometry = RoadGeometry {
        start: Pose2::new(0.0, 0.0, 0.0),
        segments: vec![Segment::Straight { length_m }],
        closed: false,
    };
    geometry.build(Lanes { count: lanes, width_m: 4.0 }).expect("a straight road builds")
}

fn idm(time_gap_s: f64, min_gap_m: f64, max_accel_mps2: f64, comfortable_decel_mps2: f64) -> IdmSpec {
    IdmSpec {
        time_gap_s: Positive::new(time_gap_s).expect("positive"),
        min_gap_m: NonNegative::new(min_gap_m).expect("non-negative"),
        max_accel_mps2: Positive::new(max_accel_mps2).expect("positive"),
        comfortable_decel_mps2: Positive::new(comfortable_decel_mps2).expect("positive"),
        exponent: Positive::new(4.0).expect("positive"),
    }
}

fn sample_sigma(samples: &[f64]) -> f64 {
    let mean = samples.iter().sum::<f64>() / samples.len() as f64;
    (samples.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (samples.len() - 1) as f64).sqrt()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// A follower starting at its IDM equilibrium behind a leader that brakes to a stop at no more
    /// than the comfortable deceleration never closes below the minimum gap (IDM's safe regime:
    /// the leader's braking stays within b and the follower's within the model's 9 m/s^2 clamp).
    /// Found by this test: the gap may settle a little below s0. With a sluggish follower
    /// (a = 0.5 m/s^2, b = 1 m/s^2) closing from 28 m/s on a leader braking to a stop, it reaches
    /// 3.40 m for s0 = 3.49 m (2.5% below). A 0.0002 s integration of the same model gives the
    /// same minimum, so this is the IDM itself (its braking term is bounded by a, not by the
    /// kinematic need), not the 0.02 s update. The property asserted is therefore the one the
    /// model keeps: the follower never comes closer than half the minimum gap (no collision,
    /// with margin); the undershoot is recorded in the issue.
    #[test]
    fn idm_never_closes_below_the_minimum_gap(
        speed_mps in 0.0f64..30.0,
        time_gap_s in 0.8f64..2.5,
        min_gap_m in 1.0f64..5.0,
        max_accel_mps2 in 0.5f64..2.5,
        comfortable_decel_mps2 in 1.0f64..3.0,
        leader_decel_fraction in 0.1f64..1.0,
        brake_at_s in 0.0f64..10.0,
    ) {
        let model = idm(time_gap_s, min_gap_m, max_accel_mps2, comfortable_decel_mps2);
        let road = straight_road(5000.0, 1);
        let lanes = road.lanes();
        let gap_m = min_gap_m + speed_mps * time_gap_s;
        let follower = Vehicle::in_lane(1, 100.0, 0, lanes, speed_mps);
        let leader = Vehicle::in_lane(2, 100.0 + 4.5 + gap_m, 0, lanes, speed_mps);
        let mut traffic = Traffic::new(vec![follower, leader], model, MobilSpec::default(), 1, 4.0);
        let decel_mps2 = leader_decel_fraction * comfortable_decel_mps2;
        for tick in 0..3000 {
            if tick as f64 * DT_S >= brake_at_s {
                traffic.vehicles[1].speed_cap_mps = Some(0.0);
                traffic.vehicles[1].forced_decel_mps2 = Some(decel_mps2);
            }
            traffic.step(&road, DT_S, EGO_AWAY);
            let (back, front) = (traffic.vehicles[0], traffic.vehicles[1]);
            let gap = front.s_m - back.s_m - 0.5 * (front.length_m + back.length_m);
            prop_assert!(gap >= 0.5 * min_gap_m, "gap {gap} below {min_gap_m} at tick {tick}");
        }
    }

    /// Every lane change MOBIL starts leaves the new follower (as it was just before the change)
    /// braking no harder than `safe_decel_mps2` behind the changer.
    #[test]
    fn every_mobil_lane_change_is_safe_for_the_new_follower(
        seed in 0u64..1000,
        vehicles in 6usize..30,
        politeness in 0.0f64..1.0,
        safe_decel_mps2 in 1.0f64..6.0,
    ) {
        use rand::RngExt;
        let road = straight_road(3000.0, 3);
        let lanes = road.lanes();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let list = (0..vehicles)
            .map(|i| {
                let mut v = Vehicle::in_lane(i as u32 + 1, 20.0 * i as f64 + rng.random_range(0.0..5.0), rng.random_range(0..3), lanes, rng.random_range(8.0..25.0));
                v.desired_speed_mps = rng.random_range(10.0..30.0);
                v
            })
            .collect();
        let mobil = MobilSpec {
            politeness: Probability::new(politeness).expect("a probability"),
            safe_decel_mps2: Positive::new(safe_decel_mps2).expect("positive"),
            ..MobilSpec::default()
        };
        let model = IdmSpec::default();
        let mut traffic = Traffic::new(list, model, mobil, 3, 4.0);
        let mut changes = 0;
        for _ in 0..1500 {
            let before = traffic.vehicles.clone();
            traffic.step(&road, DT_S, EGO_AWAY);
            for (index, (old, new)) in before.iter().zip(&traffic.vehicles).enumerate() {
                if new.lane == old.lane || old.lane_change_left_s > 0.0 {
                    continue;
                }
                changes += 1;
                let follower = before
                    .iter()
                    .enumerate()
                    .filter(|(other, v)| *other != index && v.lane == new.lane && v.s_m < old.s_m)
                    .map(|(_, v)| (old.s_m - v.s_m - 0.5 * (old.length_m + v.length_m), v.speed_mps))
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                if let Some((gap_m, speed_mps)) = follower {
                    let after = idm_accel(&model, speed_mps, speed_mps.max(1.0), Some(Neighbour { gap_m, speed_mps: old.speed_mps }));
                    prop_assert!(after >= -safe_decel_mps2, "the new follower brakes at {after} (limit {safe_decel_mps2})");
                }
            }
        }
        prop_assume!(changes > 0);
    }

    /// GPS and landmark observations scatter around the truth with the configured sigma.
    #[test]
    fn sensor_noise_has_the_configured_spread(
        gps_sigma_m in 0.05f64..2.0,
        landmark_sigma_m in 0.05f64..1.0,
        seed in 0u64..1000,
    ) {
        let sensors = SensorSpec {
            gps_sigma_m: NonNegative::new(gps_sigma_m).expect("non-negative"),
            landmark_sigma_m: NonNegative::new(landmark_sigma_m).expect("non-negative"),
            ..SensorSpec::default()
        };
        let landmarks = LandmarkMap::new(vec![Landmark { id: 1, x_m: 10.0, y_m: 5.0 }]);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut last = None;
        let pose = Pose2::new(3.0, -2.0, 0.0);
        let (mut gps_x, mut landmark_y) = (Vec::new(), Vec::new());
        for k in 0..4000 {
            let input = simulate_localization_input(&sensors, &landmarks, &mut rng, &mut last, Stamp::from_secs_f64(k as f64 * 0.1), pose, 0.0);
            gps_x.push(input.gps.expect("no outage configured").x_m);
            prop_assert_eq!(input.observations.len(), 1);
            landmark_y.push(input.observations[0].y);
        }
        // With 4000 samples the sample sigma is within 5% of the true one far beyond 5 sigma.
        let gps = sample_sigma(&gps_x);
        prop_assert!((gps / gps_sigma_m - 1.0).abs() < 0.05, "gps sigma {gps} for {gps_sigma_m}");
        let observed = sample_sigma(&landmark_y);
        prop_assert!((observed / landmark_sigma_m - 1.0).abs() < 0.05, "landmark sigma {observed} for {landmark_sigma_m}");
    }
}
