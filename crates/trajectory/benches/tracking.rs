//! Benchmark of one path-tracking step (Stanley projection onto a 251-point plan, the
//! longitudinal terms and the steering smoother) plus one bicycle integration, on seeded
//! vehicle states around a circular plan.

use common::geometry::Pose2;
use common::messages::{Trajectory, TrajectoryPoint};
use common::motion::arc;
use common::time::{Duration, Stamp};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use trajectory::tracking::{
    BicycleParams, BicycleState, PathTracker, StanleyConfig, TrackingInput, TrackingState, step_bicycle,
};

fn bench_tracking(c: &mut Criterion) {
    let curvature_1pm = 1.0 / 250.0;
    let points = (0..=250)
        .map(|k| {
            let pose = arc(&Pose2::new(0.0, 0.0, 0.0), 22.0 * 0.02 * f64::from(k), curvature_1pm);
            TrajectoryPoint {
                stamp: Stamp::ZERO + Duration::from_nanos(20_000_000 * i64::from(k)),
                x_m: pose.x_m,
                y_m: pose.y_m,
                heading_rad: pose.heading_rad,
                speed_mps: 22.0,
                accel_mps2: 0.0,
                curvature_1pm,
            }
        })
        .collect();
    let plan = Trajectory { stamp: Stamp::ZERO, points, health: Default::default() };
    let params = BicycleParams::default();
    let tracker = PathTracker::new(StanleyConfig::default(), params).expect("the defaults are valid");
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let cases: Vec<(Stamp, BicycleState)> = (0..256)
        .map(|_| {
            let t_s = rng.random_range(0.0..4.5);
            let on_plan = arc(&Pose2::new(0.0, 0.0, 0.0), 22.0 * t_s, curvature_1pm);
            let centre = Pose2::new(
                on_plan.x_m + rng.random_range(-0.3..0.3),
                on_plan.y_m + rng.random_range(-0.3..0.3),
                on_plan.heading_rad + rng.random_range(-0.02..0.02),
            );
            (Stamp::from_secs_f64(t_s), BicycleState::from_centre(centre, rng.random_range(20.0..24.0), &params))
        })
        .collect();
    let mut i = 0;
    c.bench_function("trajectory/tracking/step/251", |b| {
        b.iter(|| {
            i = (i + 1) % cases.len();
            let (now, vehicle) = cases[i];
            let input = TrackingInput { now, dt_s: 0.02, plan: black_box(&plan), vehicle: black_box(vehicle) };
            let (output, state) = tracker.step(TrackingState::for_vehicle(&vehicle), &input);
            black_box((step_bicycle(&params, &vehicle, output.command, 0.02), state))
        });
    });
}

criterion_group!(benches, bench_tracking);
criterion_main!(benches);
