//! Benchmark of one jerk-minimal quintic (solve plus the closed-form jerk integral) on seeded
//! boundary conditions.

use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use trajectory::jmt::{AxisState, Polynomial, jerk_squared_integral};

fn bench_jmt(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let cases: Vec<(AxisState, AxisState, f64)> = (0..256)
        .map(|_| {
            let start =
                AxisState::new(rng.random_range(0.0..100.0), rng.random_range(0.0..25.0), rng.random_range(-3.0..3.0));
            let end = AxisState::new(start.position + rng.random_range(20.0..120.0), rng.random_range(0.0..25.0), 0.0);
            (start, end, rng.random_range(1.0..8.0))
        })
        .collect();
    let mut i = 0;
    c.bench_function("trajectory/jmt/quintic", |b| {
        b.iter(|| {
            i = (i + 1) % cases.len();
            let (start, end, duration) = cases[i];
            let p = Polynomial::quintic(black_box(start), black_box(end), black_box(duration)).expect("valid case");
            black_box(jerk_squared_integral(&p))
        });
    });
}

criterion_group!(benches, bench_jmt);
criterion_main!(benches);
