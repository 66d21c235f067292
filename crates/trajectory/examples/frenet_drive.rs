//! Closed-loop drive of the Frenet planner alone, timed: the ego follows each plan point by point
//! on the Udacity highway map (a stadium with `--stadium` or when the data is absent) among
//! seeded constant-velocity vehicles, replanning every 0.1 s with stitching; a toy behavior layer
//! follows the leader and changes to a faster free lane. Prints the planner's cost per cycle and
//! the driven figures (speed, total acceleration and jerk over 0.02 s, collisions).
//!
//! `cargo run --release -p drive-stack-trajectory --example frenet_drive -- --vehicles 15 --duration 120 --json`

use clap::Parser;
use common::frenet::{Closure, FrenetRoad, Lanes};
use common::geometry::{OrientedBox, Pose2, Vec2};
use common::messages::{
    BehaviorDecision, BehaviorState, EgoState, FollowTarget, Health, Maneuver, ObjectPrediction, PredictedPoint,
    PredictedTrajectory, Predictions, TrackedObject, TurnSignal,
};
use common::road_geometry::RoadGeometry;
use common::time::{Duration, Stamp};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::process::ExitCode;
use trajectory::frenet_planner::{FrenetPlanner, FrenetPlannerConfig, MeasuredLimits, PlannerInput};

/// Arguments.
#[derive(Debug, Parser)]
#[command(about = "Closed-loop drive of the Frenet planner among constant-velocity vehicles")]
struct Args {
    /// Number of other vehicles.
    #[arg(long, default_value_t = 15)]
    vehicles: usize,
    /// Simulated seconds.
    #[arg(long, default_value_t = 120.0)]
    duration: f64,
    /// Seed of the traffic.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Drive on a stadium instead of the Udacity map.
    #[arg(long)]
    stadium: bool,
    /// Print one JSON object as the last line.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Clone, Copy)]
struct Car {
    s_m: f64,
    d_m: f64,
    speed_mps: f64,
}

fn predictions(road: &FrenetRoad, cars: &[Car], t_s: f64) -> Predictions {
    let stamp = Stamp::from_secs_f64(t_s);
    let objects = cars
        .iter()
        .enumerate()
        .map(|(i, car)| {
            let point_at = |k: i64| {
                let s = road.wrap_s(car.s_m + car.speed_mps * (t_s + 0.1 * k as f64));
                let p = road.to_cartesian(s, car.d_m);
                PredictedPoint {
                    stamp: stamp + Duration::from_millis(100 * k),
                    x_m: p.x,
                    y_m: p.y,
                    s_m: s,
                    d_m: car.d_m,
                    speed_mps: car.speed_mps,
                    sigma_m: 0.0,
                }
            };
            let points: Vec<PredictedPoint> = (0..=50).map(point_at).collect();
            let heading = road.heading_at(points[0].s_m);
            let object = TrackedObject {
                id: i as u32,
                x_m: points[0].x_m,
                y_m: points[0].y_m,
                vx_mps: car.speed_mps * heading.cos(),
                vy_mps: car.speed_mps * heading.sin(),
                s_m: points[0].s_m,
                d_m: car.d_m,
                length_m: 4.8,
                width_m: 2.0,
            };
            ObjectPrediction {
                object,
                trajectories: vec![PredictedTrajectory { maneuver: Maneuver::KeepLane, probability: 1.0, points }],
            }
        })
        .collect();
    Predictions { stamp, objects, health: Health::Nominal }
}

/// The toy behavior layer: follow the leader in the lane; move to a neighbour lane whose next
/// 60 m ahead and 20 m behind are free when the leader is slower than 19 m/s.
fn decide(road: &FrenetRoad, cars: &[Car], t_s: f64, ego_s: f64, ego_lane: usize, current: usize) -> BehaviorDecision {
    let lanes = road.lanes();
    let gap_to = |car: &Car| road.s_delta(ego_s, car.s_m + car.speed_mps * t_s);
    let leader = |lane: usize| {
        cars.iter()
            .enumerate()
            .filter(|(_, car)| lanes.lane_of(car.d_m) == Some(lane))
            .map(|(i, car)| (i, gap_to(car), car.speed_mps))
            .filter(|(_, gap, _)| *gap > 0.0 && *gap < 80.0)
            .min_by(|a, b| a.1.total_cmp(&b.1))
    };
    let mut target = current;
    if current == ego_lane
        && let Some((_, _, speed)) = leader(ego_lane)
        && speed < 19.0
    {
        for lane in [lanes.left_of(ego_lane), lanes.right_of(ego_lane)].into_iter().flatten() {
            let free = cars
                .iter()
                .filter(|car| lanes.lane_of(car.d_m) == Some(lane))
                .all(|car| !(-20.0..60.0).contains(&gap_to(car)));
            if free {
                target = lane;
                break;
            }
        }
    }
    let follow = leader(target).map(|(i, _, _)| FollowTarget { object_id: i as u32, gap_m: 15.0 });
    BehaviorDecision {
        stamp: Stamp::from_secs_f64(t_s),
        state: BehaviorState::KeepLane,
        target_lane: target,
        target_speed_mps: 21.5,
        follow,
        horizon_s: 5.0,
        turn_signal: TurnSignal::Off,
        health: Health::Nominal,
    }
}

#[expect(clippy::disallowed_methods, reason = "the example times the planner with the wall clock")]
fn timed_plan(
    planner: &mut FrenetPlanner,
    input: &PlannerInput<'_>,
) -> (common::messages::Trajectory, std::time::Duration) {
    let start = std::time::Instant::now();
    let trajectory = planner.plan(input);
    (trajectory, start.elapsed())
}

fn main() -> ExitCode {
    let args = Args::parse();
    if !(args.duration.is_finite() && args.duration > 0.0 && args.duration <= 36_000.0) {
        eprintln!("error: --duration must be in (0, 36000] s, got {}", args.duration);
        return ExitCode::from(2);
    }
    let udacity = if args.stadium { None } else { common::testdata::data_path("highway/highway_map.csv") };
    let road_name = if udacity.is_some() { "udacity" } else { "stadium" };
    let road = match udacity {
        Some(path) => {
            match FrenetRoad::load_waypoints(&path, Closure::Closed { length_m: Some(6945.554) }, Lanes::default()) {
                Ok(road) => road,
                Err(error) => {
                    eprintln!("error: {error}");
                    return ExitCode::from(2);
                }
            }
        }
        None => match RoadGeometry::stadium(1000.0, 300.0).build(Lanes::default()) {
            Ok(road) => road,
            Err(error) => {
                eprintln!("error: {error}");
                return ExitCode::from(2);
            }
        },
    };
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let start_s = 100.0;
    let mut cars: Vec<Car> = Vec::new();
    let mut attempts = 0;
    while cars.len() < args.vehicles && attempts < 100_000 {
        attempts += 1;
        let car = Car {
            s_m: start_s + rng.random_range(-150.0..400.0),
            d_m: 2.0 + 4.0 * rng.random_range(0..3usize) as f64,
            speed_mps: rng.random_range(14.0..21.0),
        };
        // Keep cars apart from each other and from the ego's start.
        let clear = (car.s_m - start_s).abs() > 30.0
            && cars.iter().all(|other| other.d_m != car.d_m || (other.s_m - car.s_m).abs() > 25.0);
        if clear {
            cars.push(car);
        }
    }
    // Cars in one lane at different speeds would drive through each other: one speed per lane.
    for car in &mut cars {
        car.speed_mps = 14.0 + 2.5 * (car.d_m / 4.0).floor();
    }
    let mut planner = FrenetPlanner::new(FrenetPlannerConfig::default()).expect("the default config is valid");
    let p = road.to_cartesian(start_s, 6.0);
    let mut ego = EgoState {
        stamp: Stamp::ZERO,
        pose: Pose2::new(p.x, p.y, road.heading_at(start_s)),
        speed_mps: 15.0,
        s_m: start_s,
        s_dot_mps: 15.0,
        d_m: 6.0,
        ..EgoState::default()
    };
    let cycles = (args.duration / 0.1).round() as usize;
    let mut driven: Vec<Vec2> = Vec::with_capacity(5 * cycles);
    let (mut collisions, mut degraded, mut lane_changes) = (0usize, 0usize, 0usize);
    let mut times_us: Vec<f64> = Vec::with_capacity(cycles);
    let (mut candidates, mut checked) = (0usize, 0usize);
    let mut max_checked = 0usize;
    let mut target_lane = 1;
    let mut ego_lane = 1;
    for cycle in 0..cycles {
        let t_s = 0.1 * cycle as f64;
        let decision = decide(&road, &cars, t_s, ego.s_m, ego_lane, target_lane);
        if decision.target_lane != target_lane {
            lane_changes += 1;
            target_lane = decision.target_lane;
        }
        let predictions = predictions(&road, &cars, t_s);
        let input =
            PlannerInput { now: ego.stamp, ego: &ego, decision: &decision, predictions: &predictions, road: &road };
        let (trajectory, elapsed) = timed_plan(&mut planner, &input);
        times_us.push(elapsed.as_secs_f64() * 1e6);
        let stats = planner.last_stats();
        candidates += stats.candidates;
        checked += stats.checked;
        max_checked = max_checked.max(stats.checked);
        if !trajectory.health.is_nominal() {
            degraded += 1;
        }
        for (k, point) in trajectory.points.iter().take(5).enumerate() {
            let t_point = t_s + 0.02 * k as f64;
            let ego_box = OrientedBox::new(Vec2::new(point.x_m, point.y_m), point.heading_rad, 4.8, 2.0);
            for car in &cars {
                let s = car.s_m + car.speed_mps * t_point;
                if ego_box.overlaps(&OrientedBox::new(road.to_cartesian(s, car.d_m), road.heading_at(s), 4.8, 2.0)) {
                    collisions += 1;
                }
            }
            driven.push(Vec2::new(point.x_m, point.y_m));
        }
        let next = trajectory.points[5];
        let frenet =
            road.to_frenet(Vec2::new(next.x_m, next.y_m), Some(ego.s_m)).expect("trajectory points are finite");
        ego_lane = road.lanes().lane_of(frenet.d_m).unwrap_or(ego_lane);
        ego = EgoState {
            stamp: next.stamp,
            pose: next.pose(),
            speed_mps: next.speed_mps,
            accel_mps2: next.accel_mps2,
            s_m: frenet.s_m,
            d_m: frenet.d_m,
            ..EgoState::default()
        };
    }
    let limits = MeasuredLimits::measure(&driven, 0.02);
    let distance_m: f64 = driven.windows(2).map(|w| w[0].distance(w[1])).sum();
    let mut sorted = times_us.clone();
    sorted.sort_by(f64::total_cmp);
    let mean_us = times_us.iter().sum::<f64>() / times_us.len().max(1) as f64;
    let p99_us = sorted.get(sorted.len() * 99 / 100).copied().unwrap_or(0.0);
    let max_us = sorted.last().copied().unwrap_or(0.0);
    println!(
        "{road_name}: {cycles} cycles, {:.0} m driven, {} vehicles, {lane_changes} lane-change requests",
        distance_m,
        cars.len()
    );
    println!(
        "planner: {:.0} candidates and {:.2} checked per cycle (max {max_checked}); {mean_us:.0} us mean, {p99_us:.0} us p99, {max_us:.0} us max",
        candidates as f64 / cycles as f64,
        checked as f64 / cycles as f64
    );
    println!(
        "driven: max speed {:.3} m/s, max accel {:.3} m/s^2, max jerk {:.3} m/s^3; {collisions} collisions, {degraded} degraded cycles",
        limits.max_speed_mps, limits.max_accel_mps2, limits.max_jerk_mps3
    );
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "road": road_name,
                "cycles": cycles,
                "distance_m": distance_m,
                "candidates_per_cycle": candidates as f64 / cycles as f64,
                "checked_per_cycle": checked as f64 / cycles as f64,
                "cycle_us_mean": mean_us,
                "cycle_us_p99": p99_us,
                "max_speed_mps": limits.max_speed_mps,
                "max_accel_mps2": limits.max_accel_mps2,
                "max_jerk_mps3": limits.max_jerk_mps3,
                "collisions": collisions,
                "degraded_cycles": degraded,
            })
        );
    }
    ExitCode::SUCCESS
}
