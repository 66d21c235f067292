//! Benchmarks of the Frenet conversions on the Udacity highway map (or a generated loop when the
//! reference data is absent).

use common::frenet::{Closure, FrenetRoad, Lanes};
use common::road_geometry::RoadGeometry;
use common::testdata::data_path;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn road() -> FrenetRoad {
    match data_path("highway/highway_map.csv") {
        Some(path) => FrenetRoad::load_waypoints(&path, Closure::Closed { length_m: Some(6945.554) }, Lanes::default())
            .expect("the Udacity map loads"),
        None => RoadGeometry::stadium(2000.0, 300.0).build(Lanes::default()).expect("the stadium builds"),
    }
}

fn bench_frenet(c: &mut Criterion) {
    let road = road();
    let length = road.length_m();
    let queries: Vec<(f64, f64)> = (0..1024).map(|i| ((i as f64 * 37.77) % length, (i % 13) as f64 - 1.0)).collect();
    let points: Vec<_> = queries.iter().map(|(s, d)| road.to_cartesian(*s, *d)).collect();
    let mut i = 0;
    c.bench_function("common/frenet/to_cartesian", |b| {
        b.iter(|| {
            i = (i + 1) % queries.len();
            let (s, d) = queries[i];
            black_box(road.to_cartesian(black_box(s), black_box(d)))
        });
    });
    c.bench_function("common/frenet/to_frenet_with_hint", |b| {
        b.iter(|| {
            i = (i + 1) % queries.len();
            black_box(road.to_frenet(black_box(points[i]), Some(queries[i].0 + 2.0)))
        });
    });
    c.bench_function("common/frenet/to_frenet_global", |b| {
        b.iter(|| {
            i = (i + 1) % queries.len();
            black_box(road.to_frenet(black_box(points[i]), None))
        });
    });
}

criterion_group!(benches, bench_frenet);
criterion_main!(benches);
