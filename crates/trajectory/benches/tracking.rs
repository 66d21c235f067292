//! Benchmark of one path-tracking step (Stanley projection onto a 251-point plan, the
//! longitudinal terms and the steering smoother) plus one bicycle integration, on seeded
//! vehicle states around a circular plan; and the same on a rear-axle plan in reverse (a retimed
//! forward-reverse-forward manoeuvre with two cusps: the direction-segment search, rear-wheel
//! feedback and the signed bicycle), on seeded states along its reverse segment (a fresh state:
//! the segment found by a walk), and stepping along it in time order with the state carried (the
//! previous step's segment as the hint, as in a run).

use common::geometry::Pose2;
use common::messages::{Trajectory, TrajectoryPoint};
use common::motion::arc;
use common::time::{Duration, Stamp};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use trajectory::hybrid_astar::{Direction, HybridPath, PathPose, SpeedProfile, retime};
use trajectory::tracking::{
    BicycleParams, BicycleState, PathTracker, RearWheelConfig, ReverseParams, StanleyConfig, TrackingInput,
    TrackingState, step_bicycle,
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

/// Forward 4 m, reverse 10 m on an arc, forward 4 m, sampled 0.25 m apart and retimed at the
/// parking profile every 0.02 s.
fn manoeuvre() -> Trajectory {
    let arcs = [(Direction::Forward, 0.05, 4.0), (Direction::Reverse, -0.1, 10.0), (Direction::Forward, 0.0, 4.0)];
    let mut pose = Pose2::new(0.0, 0.0, 0.0);
    let mut poses = vec![PathPose { pose, direction: Direction::Forward, curvature_1pm: 0.0 }];
    for (direction, curvature_1pm, length_m) in arcs {
        for _ in 0..(length_m / 0.25) as usize {
            pose = arc(&pose, direction.sign() * 0.25, curvature_1pm);
            poses.push(PathPose { pose, direction, curvature_1pm });
        }
    }
    let profile = SpeedProfile { speed_mps: 1.5, accel_mps2: 0.5, switch_pause_s: 0.5 };
    retime(&HybridPath { poses, length_m: 18.0, cost: 18.0, escape_poses: 0 }, Stamp::ZERO, profile, 0.02)
}

/// The rear-axle tracker with the default configurations.
fn rear_axle_tracker() -> PathTracker {
    let (params, reverse) = (BicycleParams::default(), ReverseParams::default());
    PathTracker::for_rear_axle_plans(StanleyConfig::default(), RearWheelConfig::default(), params, reverse)
        .expect("the defaults are valid")
}

fn bench_reverse_tracking(c: &mut Criterion) {
    let plan = manoeuvre();
    let tracker = rear_axle_tracker();
    // The reference points of the reverse segment, perturbed.
    let reversing: Vec<_> = plan.points.iter().filter(|p| p.speed_mps < -0.1).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let cases: Vec<(Stamp, BicycleState)> = (0..256)
        .map(|_| {
            let point = reversing[rng.random_range(0..reversing.len())];
            let rear_axle = Pose2::new(
                point.x_m + rng.random_range(-0.1..0.1),
                point.y_m + rng.random_range(-0.1..0.1),
                point.heading_rad + rng.random_range(-0.02..0.02),
            );
            let state = BicycleState { rear_axle, speed_mps: point.speed_mps, steer_rad: rng.random_range(-0.3..0.3) };
            (point.stamp, state)
        })
        .collect();
    let mut i = 0;
    c.bench_function(&format!("trajectory/tracking/step_rear_axle_reverse/{}", plan.points.len()), |b| {
        b.iter(|| {
            i = (i + 1) % cases.len();
            let (now, vehicle) = cases[i];
            let input = TrackingInput { now, dt_s: 0.02, plan: black_box(&plan), vehicle: black_box(vehicle) };
            let (output, state) = tracker.step(TrackingState::for_vehicle(&vehicle), &input);
            black_box((tracker.drive(&vehicle, output.command, 0.02), state))
        });
    });
}

/// Steps along the manoeuvre in time order, carrying the state (and with it the previous
/// step's direction segment) as a run does.
fn bench_tracking_along(c: &mut Criterion) {
    let plan = manoeuvre();
    let tracker = rear_axle_tracker();
    let vehicles: Vec<(Stamp, BicycleState)> = plan
        .points
        .iter()
        .map(|p| (p.stamp, BicycleState { rear_axle: p.pose(), speed_mps: p.speed_mps, steer_rad: 0.0 }))
        .collect();
    let mut i = 0;
    let mut state = TrackingState::for_vehicle(&vehicles[0].1);
    c.bench_function(&format!("trajectory/tracking/step_rear_axle_along/{}", plan.points.len()), |b| {
        b.iter(|| {
            i = (i + 1) % vehicles.len();
            let (now, vehicle) = vehicles[i];
            let input = TrackingInput { now, dt_s: 0.02, plan: black_box(&plan), vehicle: black_box(vehicle) };
            let (output, next) = tracker.step(state, &input);
            state = next;
            black_box(output)
        });
    });
}

criterion_group!(benches, bench_tracking, bench_reverse_tracking, bench_tracking_along);
criterion_main!(benches);
