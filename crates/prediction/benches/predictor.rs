//! Benchmark of one prediction cycle: `prediction/step/50` predicts 50 objects (seeded random
//! lanes, positions and speeds on a stadium loop) that have been tracked for a while, so every
//! cycle runs the full multiple-model update and samples 50 points per trajectory.
//! `prediction/step_into/50` is the same cycle writing into a reused output buffer;
//! `prediction/step_without_intent/50` the cycle without the intent fusion (`intent: None`).

use common::Stamp;
use common::frenet::{FrenetRoad, Lanes};
use common::messages::{ObjectList, TrackedObject};
use common::road_geometry::RoadGeometry;
use criterion::{Criterion, criterion_group, criterion_main};
use prediction::{Predictor, PredictorConfig};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn objects_at(road: &FrenetRoad, states: &[(f64, f64, f64)], t_s: f64) -> ObjectList {
    let objects = states
        .iter()
        .enumerate()
        .map(|(i, (s0, d, speed))| {
            let s = road.wrap_s(s0 + speed * t_s);
            let frame = road.frame_at(s);
            let position = road.to_cartesian(s, *d);
            let velocity = frame.tangent * *speed;
            TrackedObject {
                id: i as u32,
                x_m: position.x,
                y_m: position.y,
                vx_mps: velocity.x,
                vy_mps: velocity.y,
                s_m: s,
                d_m: *d,
                length_m: 4.5,
                width_m: 2.0,
            }
        })
        .collect();
    ObjectList { stamp: Stamp::from_secs_f64(t_s), objects }
}

fn bench_step(c: &mut Criterion) {
    bench_step_with(c, "prediction/step/50", PredictorConfig::default());
}

fn bench_step_without_intent(c: &mut Criterion) {
    bench_step_with(
        c,
        "prediction/step_without_intent/50",
        PredictorConfig { intent: None, ..PredictorConfig::default() },
    );
}

fn bench_step_with(c: &mut Criterion, name: &str, config: PredictorConfig) {
    let road = RoadGeometry::stadium(1000.0, 200.0).build(Lanes::default()).expect("the stadium builds");
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let states: Vec<(f64, f64, f64)> = (0..50)
        .map(|_| {
            let lane = rng.random_range(0..3usize);
            (rng.random_range(0.0..road.length_m()), 2.0 + 4.0 * lane as f64, rng.random_range(0.0..30.0))
        })
        .collect();
    let lists: Vec<ObjectList> = (0..100).map(|k| objects_at(&road, &states, 0.1 * k as f64)).collect();
    let mut predictor = Predictor::new(config).expect("the config is valid");
    for list in &lists[..10] {
        predictor.step(list, &road);
    }
    let mut k = 10;
    c.bench_function(name, |b| {
        b.iter(|| {
            // Cycle through the lists; a jump back in time resets the tracks, so restart cleanly.
            if k == lists.len() {
                k = 10;
                predictor.reset();
                for list in &lists[..10] {
                    predictor.step(list, &road);
                }
            }
            let predictions = predictor.step(black_box(&lists[k]), &road);
            k += 1;
            black_box(predictions)
        });
    });
}

fn bench_step_into(c: &mut Criterion) {
    let road = RoadGeometry::stadium(1000.0, 200.0).build(Lanes::default()).expect("the stadium builds");
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let states: Vec<(f64, f64, f64)> = (0..50)
        .map(|_| {
            let lane = rng.random_range(0..3usize);
            (rng.random_range(0.0..road.length_m()), 2.0 + 4.0 * lane as f64, rng.random_range(0.0..30.0))
        })
        .collect();
    let lists: Vec<ObjectList> = (0..100).map(|k| objects_at(&road, &states, 0.1 * k as f64)).collect();
    let mut predictor = Predictor::new(PredictorConfig::default()).expect("the default config is valid");
    let mut out = common::messages::Predictions::default();
    for list in &lists[..10] {
        predictor.step_into(list, &road, &mut out);
    }
    let mut k = 10;
    c.bench_function("prediction/step_into/50", |b| {
        b.iter(|| {
            if k == lists.len() {
                k = 10;
                predictor.reset();
                for list in &lists[..10] {
                    predictor.step_into(list, &road, &mut out);
                }
            }
            predictor.step_into(black_box(&lists[k]), &road, &mut out);
            k += 1;
            black_box(out.objects.len())
        });
    });
}

criterion_group!(benches, bench_step, bench_step_into, bench_step_without_intent);
criterion_main!(benches);
