//! Closed loop on the parking fixtures (the lot, the parallel-parking street and, with the tiny
//! vehicle, the example maze): Hybrid A* plans the manoeuvre (rear-axle poses, a reverse into the
//! slot), `retime` times it as the pipeline's parking run does, and the
//! kinematic bicycle under the rear-axle path tracker drives it at 0.02 s ticks. The vehicle ends
//! in the slot (within 0.3 m and 5 degrees), its footprint never collides (the [`CollisionChecker`], confirmed by the exact
//! footprint test where its conservative disks cannot clear a pose, as the plan's own poses need
//! in one spot), and it comes to rest
//! at each cusp without overshooting it. Run with `--nocapture` for the measured errors.

use common::geometry::Pose2;
use common::maps::OccupancyGrid;
use common::messages::Trajectory;
use common::time::{Duration, Stamp};
use common::units::angle_diff;
use trajectory::collision::{CollisionChecker, footprint_collides};
use trajectory::hybrid_astar::{HybridAStar, SpeedProfile, retime};
use trajectory::scenarios;
use trajectory::tracking::{
    BicycleParams, BicycleState, PathTracker, RearWheelConfig, ReverseParams, StanleyConfig, TrackingInput,
    TrackingState,
};

/// The pipeline's world tick, seconds.
const TICK_S: f64 = 0.02;

/// The shipped parking scenario's profile (`scenarios/parking.ron`).
const PROFILE: SpeedProfile = SpeedProfile { speed_mps: 1.5, accel_mps2: 0.5, switch_pause_s: 0.5 };

/// The clearance the plan keeps around the vehicle's footprint on each side, metres.
const PLAN_MARGIN_M: f64 = 0.1;

/// What a closed-loop run measured.
#[derive(Debug)]
struct Run {
    final_position_error_m: f64,
    final_heading_error_rad: f64,
    max_cross_track_m: f64,
    /// Per cusp, how far the rear axle went past it in the incoming direction, metres.
    cusp_overshoots_m: Vec<f64>,
    /// The first tick whose footprint touches an occupied cell (the exact test).
    collided_at_s: Option<f64>,
    /// Ticks the conservative [`CollisionChecker`] could not clear (the exact test then did).
    conservative_hits: usize,
    max_steer_rad: f64,
    /// When the vehicle last moved, seconds from the plan's start.
    last_moving_s: f64,
}

/// The plan's cusps: (pose, incoming direction +1 / -1) at each standstill between opposite
/// motions.
fn cusps(plan: &Trajectory) -> Vec<(Pose2, f64)> {
    let points = &plan.points;
    let mut found = Vec::new();
    let mut last_sign = 0.0;
    for (i, p) in points.iter().enumerate() {
        let sign = if p.speed_mps > 0.0 {
            1.0
        } else if p.speed_mps < 0.0 {
            -1.0
        } else {
            0.0
        };
        if sign != 0.0 {
            if last_sign != 0.0 && sign != last_sign {
                // The held pose before this point.
                found.push((points[i - 1].pose(), last_sign));
            }
            last_sign = sign;
        }
    }
    found
}

fn drive(
    plan: &Trajectory,
    tracker: &PathTracker,
    (checker, grid): (&CollisionChecker, &OccupancyGrid),
    extra_s: f64,
) -> (BicycleState, Run) {
    let first = plan.points.first().expect("a plan");
    let mut vehicle = BicycleState::from_rear_axle(first.pose(), 0.0);
    let mut state = TrackingState::for_vehicle(&vehicle);
    let end = plan.points.last().expect("a plan").stamp;
    let steps = (end.since(plan.stamp).as_secs_f64() / TICK_S).ceil() as i64 + (extra_s / TICK_S) as i64;
    let cusps = cusps(plan);
    let mut run = Run {
        final_position_error_m: 0.0,
        final_heading_error_rad: 0.0,
        max_cross_track_m: 0.0,
        cusp_overshoots_m: vec![0.0; cusps.len()],
        collided_at_s: None,
        conservative_hits: 0,
        max_steer_rad: 0.0,
        last_moving_s: 0.0,
    };
    for k in 0..steps {
        let now = plan.stamp + Duration::from_nanos(20_000_000 * k);
        let input = TrackingInput { now, dt_s: TICK_S, plan, vehicle };
        let (output, next) = tracker.step(state, &input);
        state = next;
        vehicle = tracker.drive(&vehicle, output.command, TICK_S);
        if vehicle.speed_mps != 0.0 {
            run.last_moving_s = now.as_secs_f64() + TICK_S;
        }
        if output.on_plan {
            run.max_cross_track_m = run.max_cross_track_m.max(output.cross_track_m.abs());
        }
        run.max_steer_rad = run.max_steer_rad.max(vehicle.steer_rad.abs());
        if !checker.is_free(&vehicle.rear_axle) {
            run.conservative_hits += 1;
            // The checker's disks over-cover the rectangle; the exact test decides.
            let footprint = checker.footprint().at(&vehicle.rear_axle);
            if run.collided_at_s.is_none() && footprint_collides(grid, &footprint) {
                run.collided_at_s = Some(now.as_secs_f64());
            }
        }
        for (overshoot_m, (cusp, direction)) in run.cusp_overshoots_m.iter_mut().zip(&cusps) {
            // Only near the cusp (within 1 m), so the path's other passes do not count.
            let offset = vehicle.rear_axle.position() - cusp.position();
            if offset.length() < 1.0 {
                *overshoot_m = overshoot_m.max(direction * offset.dot(cusp.direction()));
            }
        }
    }
    let goal = plan.points.last().expect("a plan").pose();
    run.final_position_error_m = vehicle.rear_axle.position().distance(goal.position());
    run.final_heading_error_rad = angle_diff(vehicle.rear_axle.heading_rad, goal.heading_rad);
    (vehicle, run)
}

/// The bicycle of the scenario's planner vehicle (the lot's: 3 m wheelbase, 0.6 rad lock), with
/// the default steering rate and acceleration limits and a 2 m/s reverse gear.
fn tracker(scenario: &scenarios::Scenario) -> PathTracker {
    let vehicle = scenario.config.vehicle;
    let params =
        BicycleParams { wheelbase_m: vehicle.wheelbase_m, max_steer_rad: vehicle.max_steer_rad, ..Default::default() };
    PathTracker::for_rear_axle_plans(
        StanleyConfig::default(),
        RearWheelConfig::default(),
        params,
        ReverseParams::default(),
    )
    .expect("valid gains")
}

/// Plans `scenario` with the margin, retimes it and drives it; prints and returns the figures.
fn park(scenario: &scenarios::Scenario) -> (BicycleState, Run) {
    // Hybrid A* checks its poses 0.25 m apart and the retimed points between them can clip a
    // cell corner (on the lot they do, at 22.5 s): the plan keeps a margin around the vehicle,
    // the drive is checked with the true footprint.
    let true_vehicle = scenario.config.vehicle;
    let mut config = scenario.config;
    config.vehicle.width_m += 2.0 * PLAN_MARGIN_M;
    config.vehicle.length_m += 2.0 * PLAN_MARGIN_M;
    config.vehicle.rear_overhang_m += PLAN_MARGIN_M;
    let mut planner = HybridAStar::new(config, scenario.grid.clone()).expect("a valid config");
    let path = planner.plan(&scenario.start, &scenario.goal).expect("a valid request").path.expect("solvable");
    let plan = retime(&path, Stamp::ZERO, PROFILE, TICK_S);
    let checker = CollisionChecker::new(&scenario.grid, true_vehicle.footprint());
    let (vehicle, run) = drive(&plan, &tracker(scenario), (&checker, &scenario.grid), 20.0);
    eprintln!(
        "{}: {} switches, final position error {:.4} m, heading error {:.3} deg, max cross-track {:.4} m, \
         cusp overshoots {:?} m, max steer {:.3} rad, final speed {:.4} m/s, {} ticks the conservative \
         checker could not clear (exact test: free); at rest from {:.2} s, the plan ends at {:.2} s",
        scenario.name,
        path.direction_switches(),
        run.final_position_error_m,
        run.final_heading_error_rad.to_degrees(),
        run.max_cross_track_m,
        run.cusp_overshoots_m,
        run.max_steer_rad,
        vehicle.speed_mps,
        run.conservative_hits,
        run.last_moving_s,
        plan.points.last().map_or(0.0, |p| p.stamp.as_secs_f64())
    );
    (vehicle, run)
}

fn check_parked(vehicle: &BicycleState, run: &Run) {
    assert!(run.collided_at_s.is_none(), "collided at {:?} s", run.collided_at_s);
    assert!(run.final_position_error_m < 0.3, "{run:?}");
    assert!(run.final_heading_error_rad.abs() < 5f64.to_radians(), "{run:?}");
    assert!(vehicle.speed_mps.abs() < 1e-9, "still moving at {} m/s", vehicle.speed_mps);
    assert!(run.cusp_overshoots_m.iter().all(|&o| o < 0.05), "{run:?}");
}

#[test]
fn the_bicycle_parks_in_the_lot_slot_along_the_retimed_hybrid_astar_plan() {
    let (vehicle, run) = park(&scenarios::parking_lot());
    check_parked(&vehicle, &run);
}

#[test]
fn the_bicycle_parallel_parks_backing_into_the_gap() {
    let (vehicle, run) = park(&scenarios::parallel_parking());
    assert!(!run.cusp_overshoots_m.is_empty(), "the manoeuvre reverses");
    check_parked(&vehicle, &run);
}

#[test]
fn the_tiny_vehicle_drives_the_example_maze() {
    let (vehicle, run) = park(&scenarios::example_maze());
    check_parked(&vehicle, &run);
}
