//! Benchmarks of building the nearest-landmark lookup ([`NearestLandmarkLookup::new`]) with the
//! particle filter's default cell (1 m) and margin (the 1.2 m gate), on seeded synthetic maps:
//! the kidnapped-vehicle map's shape (42 landmarks over 330 m x 130 m), a highway loop like the
//! pipeline's `udacity-highway.ron` (6.5 km, 556 landmarks, in a 2.2 km x 1.9 km box),
//! and 40 000 landmarks over 100 km^2.

use common::maps::{Landmark, LandmarkMap};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use localization::association::{DEFAULT_CELL_M, NearestLandmarkLookup};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use std::hint::black_box;

/// The 1.2 m association gate of the default filter (4 sigma of 0.3 m).
const MARGIN_M: f64 = 1.2;

fn uniform_map(count: u32, width_m: f64, height_m: f64, seed: u64) -> LandmarkMap {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    LandmarkMap::new(
        (0..count)
            .map(|id| Landmark { id, x_m: rng.random_range(0.0..width_m), y_m: rng.random_range(0.0..height_m) })
            .collect(),
    )
}

/// Landmarks 17-27 m off both sides of the centre line of an elliptic loop of about 6.5 km.
fn highway_loop_map() -> LandmarkMap {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (a_m, b_m) = (1_100.0, 950.0);
    let count = 278;
    let mut landmarks = Vec::new();
    for i in 0..count {
        for side in [-1.0, 1.0] {
            let t = 2.0 * PI * (f64::from(i) + rng.random_range(0.0..1.0)) / f64::from(count);
            let offset_m = side * (17.0 + rng.random_range(0.0..10.0));
            let (sin, cos) = t.sin_cos();
            let normal = (b_m * cos, a_m * sin);
            let length = normal.0.hypot(normal.1);
            let id = landmarks.len() as u32;
            landmarks.push(Landmark {
                id,
                x_m: a_m * cos + offset_m * normal.0 / length,
                y_m: b_m * sin + offset_m * normal.1 / length,
            });
        }
    }
    LandmarkMap::new(landmarks)
}

fn bench_build(c: &mut Criterion) {
    let maps = [
        ("kidnapped-42", uniform_map(42, 330.0, 130.0, 42)),
        ("highway-loop-556", highway_loop_map()),
        ("uniform-100km2-40000", uniform_map(40_000, 10_000.0, 10_000.0, 17)),
    ];
    let mut group = c.benchmark_group("localization/lookup_build");
    group.sample_size(10);
    for (name, map) in maps {
        group.bench_with_input(BenchmarkId::from_parameter(name), &map, |b, map| {
            b.iter(|| black_box(NearestLandmarkLookup::new(map.clone(), DEFAULT_CELL_M, MARGIN_M)));
        });
    }
    group.finish();
}

criterion_group!(benches, bench_build);
criterion_main!(benches);
