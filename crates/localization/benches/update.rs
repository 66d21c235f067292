//! Benchmarks of one particle-filter step (predict, update, estimate, resample) at 100, 1 000
//! and 10 000 particles, on a seeded synthetic map shaped like the kidnapped-vehicle map (42
//! landmarks over 330 m x 130 m): with the vehicle standing among them (`update`), and driving
//! a circle among them (`update_moving`: the steps that move test the control with their
//! outlier particles, the motion-component decision and the refit of the restored outliers
//! run every step).

use common::geometry::{Pose2, Vec2};
use common::maps::{Landmark, LandmarkMap};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use localization::{Control, GpsFix, ParticleFilter, ParticleFilterConfig, PoseSigma, StepInput};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn scene() -> (LandmarkMap, Pose2, Vec<Vec2>) {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let landmarks: Vec<Landmark> = (0..42)
        .map(|id| Landmark { id, x_m: rng.random_range(-40.0..290.0), y_m: rng.random_range(-100.0..30.0) })
        .collect();
    let map = LandmarkMap::new(landmarks);
    let vehicle = Pose2::new(120.0, -30.0, 0.7);
    let vehicle_from_map = vehicle.to_transform().inverse();
    let observations: Vec<Vec2> = map
        .landmarks()
        .iter()
        .map(|l| vehicle_from_map * l.position())
        .filter(|p| p.length() < 50.0)
        .map(|p| p + Vec2::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3)))
        .collect();
    (map, vehicle, observations)
}

fn bench_update(c: &mut Criterion) {
    let (map, vehicle, observations) = scene();
    let mut group = c.benchmark_group("localization/update");
    for particles in [100usize, 1000, 10_000] {
        let config = ParticleFilterConfig { particles, ..ParticleFilterConfig::default() };
        let mut filter = ParticleFilter::new(config, map.clone(), 7).expect("valid configuration");
        filter.init_from_fix(&GpsFix { pose: vehicle, sigma: PoseSigma::new(0.3, 0.3, 0.01) });
        // The vehicle stands still, so the same observations stay consistent step after step.
        let input = StepInput {
            dt_s: 0.1,
            control: Control { speed_mps: 0.0, yaw_rate_radps: 0.0 },
            observations: observations.clone(),
            ..StepInput::default()
        };
        for _ in 0..60 {
            filter.step(&input);
        }
        group.bench_with_input(BenchmarkId::from_parameter(particles), &input, |b, input| {
            b.iter(|| black_box(filter.step(black_box(input))));
        });
    }
    group.finish();
}

/// One lap of a circle of 20 m radius at 5 m/s around the vehicle's spot, 0.1 s steps: the
/// inputs (control, observations with seeded noise) and the start pose. The lap closes, so
/// the inputs can be replayed lap after lap.
fn lap(map: &LandmarkMap, centre: Pose2) -> (Pose2, Vec<StepInput>) {
    let mut rng = ChaCha8Rng::seed_from_u64(43);
    let (radius_m, speed_mps, dt_s) = (20.0, 5.0, 0.1);
    let yaw_rate_radps = speed_mps / radius_m;
    let steps = (2.0 * std::f64::consts::PI / (yaw_rate_radps * dt_s)).round() as usize;
    let yaw_rate_radps = 2.0 * std::f64::consts::PI / (steps as f64 * dt_s);
    let pose_at = |k: usize| {
        let angle = yaw_rate_radps * dt_s * k as f64;
        let (s, c) = angle.sin_cos();
        Pose2::new(centre.x_m + radius_m * s, centre.y_m - radius_m * c, angle)
    };
    let inputs = (1..=steps)
        .map(|k| {
            let vehicle_from_map = pose_at(k).to_transform().inverse();
            let observations = map
                .landmarks()
                .iter()
                .map(|l| vehicle_from_map * l.position())
                .filter(|p| p.length() < 50.0)
                .map(|p| p + Vec2::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3)))
                .collect();
            StepInput {
                dt_s,
                control: Control { speed_mps: radius_m * yaw_rate_radps, yaw_rate_radps },
                observations,
                ..StepInput::default()
            }
        })
        .collect();
    (pose_at(0), inputs)
}

fn bench_update_moving(c: &mut Criterion) {
    let (map, vehicle, _) = scene();
    let (start, inputs) = lap(&map, vehicle);
    let mut group = c.benchmark_group("localization/update_moving");
    for particles in [100usize, 1000, 10_000] {
        let config = ParticleFilterConfig { particles, ..ParticleFilterConfig::default() };
        let mut filter = ParticleFilter::new(config, map.clone(), 7).expect("valid configuration");
        filter.init_from_fix(&GpsFix { pose: start, sigma: PoseSigma::new(0.3, 0.3, 0.01) });
        let mut step = 0;
        for _ in 0..inputs.len() {
            filter.step(&inputs[step % inputs.len()]);
            step += 1;
        }
        // A lap later the vehicle is back at the start: the filter tracks it.
        let mean = filter.weighted_mean();
        let error_m = (mean.x_m - start.x_m).hypot(mean.y_m - start.y_m);
        assert!(error_m < 0.5, "{particles} particles: {error_m} m off after a lap");
        group.bench_function(BenchmarkId::from_parameter(particles), |b| {
            b.iter(|| {
                let estimate = filter.step(black_box(&inputs[step % inputs.len()]));
                step += 1;
                black_box(estimate)
            });
        });
    }
    group.finish();
}

criterion_group!(benches, bench_update, bench_update_moving);
criterion_main!(benches);
