//! Benchmark of one PTG search (99 goals, 100 cost samples each) on the lesson's follow scenario
//! with three other vehicles, seeded.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use trajectory::ptg::{ConstantAccelVehicle, FrenetState, Ptg, PtgConfig, PtgProblem};

fn bench_ptg(c: &mut Criterion) {
    let vehicles = [
        ConstantAccelVehicle::new([40.0, 10.0, 0.0, 6.0, 0.0, 0.0]),
        ConstantAccelVehicle::new([0.0, 12.0, 0.0, 10.0, 0.0, 0.0]),
        ConstantAccelVehicle::new([70.0, 8.0, 0.0, 2.0, 0.0, 0.0]),
        ConstantAccelVehicle::new([-20.0, 14.0, 0.0, 6.0, 0.0, 0.0]),
    ];
    let problem = PtgProblem {
        start: FrenetState::from_array([10.0, 10.0, 0.0, 2.0, 0.0, 0.0]),
        target: 0,
        delta: FrenetState::from_array([-5.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        duration_s: 5.0,
        vehicles: &vehicles,
    };
    let mut ptg = Ptg::new(PtgConfig::default(), 42).expect("the default config is valid");
    c.bench_function("trajectory/ptg/search", |b| b.iter(|| black_box(ptg.search(black_box(&problem)))));
}

criterion_group!(benches, bench_ptg);
criterion_main!(benches);
