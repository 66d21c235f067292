//! Benchmarks of Markov localization: one step of the 2-D grid filter on 60 x 60 cells of 0.5 m
//! and one step of the lesson's 1-D filter (100 cells).

use common::geometry::Vec2;
use common::maps::{Landmark, LandmarkMap};
use criterion::{Criterion, criterion_group, criterion_main};
use localization::markov::{Grid2dConfig, LESSON_MAP_M, Markov1dConfig, MarkovGrid2d, MarkovLocalizer1d};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn bench_markov(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let landmarks: Vec<Landmark> =
        (0..12).map(|id| Landmark { id, x_m: rng.random_range(0.0..30.0), y_m: rng.random_range(0.0..30.0) }).collect();
    let map = LandmarkMap::new(landmarks);
    let heading: f64 = 0.4;
    let truth = Vec2::new(14.0, 16.0);
    let (sin, cos) = heading.sin_cos();
    let observations: Vec<Vec2> = map
        .landmarks()
        .iter()
        .map(|l| {
            let d = l.position() - truth;
            Vec2::new(cos * d.x + sin * d.y, -sin * d.x + cos * d.y) + Vec2::new(rng.random_range(-0.2..0.2), 0.0)
        })
        .filter(|o| o.length() < 20.0)
        .collect();
    let mut grid = MarkovGrid2d::new(Grid2dConfig::default(), map).expect("valid configuration");
    c.bench_function("localization/markov_grid/60x60", |b| {
        b.iter(|| black_box(grid.step(black_box(Vec2::ZERO), heading, black_box(&observations))));
    });
    let mut line = MarkovLocalizer1d::new(Markov1dConfig::lesson(), &LESSON_MAP_M).expect("valid configuration");
    line.init_at_landmarks(1.0);
    let ranges = [6.0, 16.0, 22.0];
    c.bench_function("localization/markov_1d/100", |b| {
        b.iter(|| black_box(line.step(black_box(0.0), black_box(&ranges))));
    });
}

criterion_group!(benches, bench_markov);
criterion_main!(benches);
