//! Benchmarks of one particle-filter step (predict, update, estimate, resample) at 100, 1 000
//! and 10 000 particles, on a seeded synthetic map shaped like the kidnapped-vehicle map (42
//! landmarks over 330 m x 130 m) with the vehicle standing among them.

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

criterion_group!(benches, bench_update);
criterion_main!(benches);
