//! Benchmarks of the occupancy mapper: integrating one 360-beam scan of 30 m maximum range into a
//! 400 x 400 grid of 0.25 m cells (100 m x 100 m), the sensor near the centre. The seeded scan
//! has a return on 70 % of its beams, between 2 and 30 m, and none on the rest (free space to
//! 30 m, the longest traversals). `integrate` adds it to a map that has seen it before (no state
//! changes, the steady cost); `integrate_fresh` to an empty map (some 10 000 changes to report).

use common::geometry::{Pose2, Vec2};
use common::scan::RangeScan;
use common::time::Stamp;
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use localization::mapping::{GridGeometry, InverseSensorModel, OccupancyMapper};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;
use std::hint::black_box;

fn scan() -> RangeScan {
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    let ranges_m = (0..360).map(|_| rng.random_bool(0.7).then(|| rng.random_range(2.0..30.0))).collect();
    RangeScan {
        stamp: Stamp::ZERO,
        angle_min_rad: -0.5 * TAU,
        angle_increment_rad: TAU / 360.0,
        max_range_m: 30.0,
        ranges_m,
    }
}

fn bench_mapping(c: &mut Criterion) {
    let geometry = GridGeometry { columns: 400, rows: 400, cell_size_m: 0.25, origin: Vec2::new(-50.0, -50.0) };
    let empty = OccupancyMapper::new(geometry, InverseSensorModel::default()).expect("valid configuration");
    let scan = scan();
    let pose = Pose2::new(0.3, -0.7, 0.4);
    let mut seen = empty.clone();
    seen.integrate(&scan, pose).expect("a valid scan");
    c.bench_function("localization/mapping/integrate/360_beams_30m_400x400", |b| {
        b.iter(|| black_box(seen.integrate(black_box(&scan), black_box(pose)).expect("a valid scan")));
    });
    let changes = empty.clone().integrate(&scan, pose).expect("a valid scan").len();
    println!("a fresh map reports {changes} changes");
    c.bench_function("localization/mapping/integrate_fresh/360_beams_30m_400x400", |b| {
        b.iter_batched_ref(
            || empty.clone(),
            |mapper| black_box(mapper.integrate(black_box(&scan), black_box(pose)).expect("a valid scan")),
            BatchSize::LargeInput,
        );
    });
}

criterion_group!(benches, bench_mapping);
criterion_main!(benches);
