//! Closed-loop runs of the Frenet planner alone: the ego follows each plan point by point,
//! replanning every 0.1 s with stitching, among constant-velocity vehicles whose predictions are
//! exact. Checks: no collision, speed <= limit, total acceleration <= 10 m/s^2 and jerk
//! <= 10 m/s^3 over 0.02 s on the driven points, target speed reached when free, lane changes done.

use common::frenet::{Closure, FrenetRoad, Lanes};
use common::geometry::{OrientedBox, Pose2, Vec2};
use common::messages::{
    BehaviorDecision, BehaviorState, EgoState, FollowTarget, Health, Maneuver, ObjectPrediction, PredictedPoint,
    PredictedTrajectory, Predictions, TrackedObject, TurnSignal,
};
use common::road_geometry::{RoadGeometry, Segment};
use common::testdata::data_path;
use common::time::{Duration, Stamp};
use trajectory::frenet_planner::{FrenetPlanner, FrenetPlannerConfig, MeasuredLimits, PlannerInput};

const SPEED_LIMIT_MPS: f64 = 22.352;

/// A vehicle driving at constant speed along a lane.
#[derive(Debug, Clone, Copy)]
struct Car {
    id: u32,
    s_m: f64,
    d_m: f64,
    speed_mps: f64,
}

impl Car {
    fn s_at(&self, t_s: f64) -> f64 {
        self.s_m + self.speed_mps * t_s
    }

    fn footprint(&self, road: &FrenetRoad, t_s: f64) -> OrientedBox {
        let s = self.s_at(t_s);
        OrientedBox::new(road.to_cartesian(s, self.d_m), road.heading_at(s), 4.8, 2.0)
    }
}

fn predictions(road: &FrenetRoad, cars: &[Car], t_s: f64) -> Predictions {
    let stamp = Stamp::from_secs_f64(t_s);
    let objects = cars
        .iter()
        .map(|car| {
            let s = road.wrap_s(car.s_at(t_s));
            let p = road.to_cartesian(s, car.d_m);
            let heading = road.heading_at(s);
            let object = TrackedObject {
                id: car.id,
                x_m: p.x,
                y_m: p.y,
                vx_mps: car.speed_mps * heading.cos(),
                vy_mps: car.speed_mps * heading.sin(),
                s_m: s,
                d_m: car.d_m,
                length_m: 4.8,
                width_m: 2.0,
            };
            let points = (0..=50)
                .map(|i| {
                    let dt = 0.1 * i as f64;
                    let s = road.wrap_s(car.s_at(t_s + dt));
                    let p = road.to_cartesian(s, car.d_m);
                    PredictedPoint {
                        stamp: stamp + Duration::from_millis(100 * i),
                        x_m: p.x,
                        y_m: p.y,
                        s_m: s,
                        d_m: car.d_m,
                        speed_mps: car.speed_mps,
                        sigma_m: 0.1 * dt,
                    }
                })
                .collect();
            ObjectPrediction {
                object,
                trajectories: vec![PredictedTrajectory { maneuver: Maneuver::KeepLane, probability: 1.0, points }],
            }
        })
        .collect();
    Predictions { stamp, objects, health: Health::Nominal }
}

fn decision(lane: usize, speed_mps: f64, follow: Option<FollowTarget>) -> BehaviorDecision {
    BehaviorDecision {
        stamp: Stamp::ZERO,
        state: BehaviorState::KeepLane,
        target_lane: lane,
        target_speed_mps: speed_mps,
        follow,
        horizon_s: 5.0,
        turn_signal: TurnSignal::Off,
        health: Health::Nominal,
    }
}

#[derive(Debug)]
struct Report {
    limits: MeasuredLimits,
    collisions: usize,
    degraded: usize,
    final_speed_mps: f64,
    final_d_m: f64,
    min_d_m: f64,
    max_d_m: f64,
    distance_m: f64,
    min_gap_m: f64,
}

/// Drives `duration_s`; `decide(t, ego_s, ego_d)` plays the behavior layer.
fn run(
    road: &FrenetRoad,
    cars: &[Car],
    start_s: f64,
    start_d: f64,
    start_speed: f64,
    duration_s: f64,
    decide: impl FnMut(f64, f64, f64) -> BehaviorDecision,
) -> Report {
    run_with_stale_predictions(road, cars, start_s, start_d, start_speed, duration_s, 0.0, decide)
}

/// As [`run`], with predictions made `prediction_age_s` before each planning cycle.
#[expect(clippy::too_many_arguments, reason = "a test driver: the scenario's knobs, named at the call sites")]
fn run_with_stale_predictions(
    road: &FrenetRoad,
    cars: &[Car],
    start_s: f64,
    start_d: f64,
    start_speed: f64,
    duration_s: f64,
    prediction_age_s: f64,
    mut decide: impl FnMut(f64, f64, f64) -> BehaviorDecision,
) -> Report {
    let mut planner = FrenetPlanner::new(FrenetPlannerConfig::default()).expect("the default config is valid");
    let p = road.to_cartesian(start_s, start_d);
    let mut ego = EgoState {
        stamp: Stamp::ZERO,
        pose: Pose2::new(p.x, p.y, road.heading_at(start_s)),
        speed_mps: start_speed,
        s_m: start_s,
        s_dot_mps: start_speed,
        d_m: start_d,
        ..EgoState::default()
    };
    let mut driven: Vec<Vec2> = Vec::new();
    let mut collisions = 0;
    let mut degraded = 0;
    let mut min_gap_m = f64::INFINITY;
    let mut last_s = start_s;
    let mut min_d_m = start_d;
    let mut max_d_m = start_d;
    let cycles = (duration_s / 0.1).round() as usize;
    let mut final_speed = start_speed;
    for cycle in 0..cycles {
        let t_s = 0.1 * cycle as f64;
        let now = Stamp::from_nanos(100_000_000 * cycle as i64);
        let decision = decide(t_s, ego.s_m, ego.d_m);
        let predictions = predictions(road, cars, t_s - prediction_age_s);
        let input = PlannerInput { now, ego: &ego, decision: &decision, predictions: &predictions, road };
        let trajectory = planner.plan(&input);
        assert_eq!(trajectory.points.len(), 251);
        if !trajectory.health.is_nominal() {
            degraded += 1;
            println!("t = {t_s:.1} s: {:?}", trajectory.health);
        }
        for (k, point) in trajectory.points.iter().take(5).enumerate() {
            let t_point = t_s + 0.02 * k as f64;
            let ego_box = OrientedBox::new(Vec2::new(point.x_m, point.y_m), point.heading_rad, 4.8, 2.0);
            for car in cars {
                if ego_box.overlaps(&car.footprint(road, t_point)) {
                    collisions += 1;
                    println!("collision with car {} at t = {t_point:.2} s", car.id);
                }
            }
            driven.push(Vec2::new(point.x_m, point.y_m));
        }
        let next = trajectory.points[5];
        let frenet = road.to_frenet(Vec2::new(next.x_m, next.y_m), Some(last_s)).expect("a finite point projects");
        for car in cars {
            let car_s = car.s_at(t_s + 0.1);
            if (car.d_m - frenet.d_m).abs() < 2.0 {
                let gap = road.s_delta(frenet.s_m, car_s);
                if gap > 0.0 {
                    min_gap_m = min_gap_m.min(gap - 4.8);
                }
            }
        }
        last_s = frenet.s_m;
        min_d_m = min_d_m.min(frenet.d_m);
        max_d_m = max_d_m.max(frenet.d_m);
        final_speed = next.speed_mps;
        ego = EgoState {
            stamp: next.stamp,
            pose: next.pose(),
            speed_mps: next.speed_mps,
            accel_mps2: next.accel_mps2,
            s_m: frenet.s_m,
            s_dot_mps: next.speed_mps,
            d_m: frenet.d_m,
            ..EgoState::default()
        };
    }
    let limits = MeasuredLimits::measure(&driven, 0.02);
    let distance_m = driven.windows(2).map(|w| w[0].distance(w[1])).sum();
    Report {
        limits,
        collisions,
        degraded,
        final_speed_mps: final_speed,
        final_d_m: ego.d_m,
        min_d_m,
        max_d_m,
        distance_m,
        min_gap_m,
    }
}

fn assert_hard_limits(report: &Report) {
    println!("{report:?}");
    assert_eq!(report.collisions, 0);
    assert!(report.limits.max_speed_mps <= SPEED_LIMIT_MPS, "{report:?}");
    assert!(report.limits.max_accel_mps2 <= 10.0, "{report:?}");
    assert!(report.limits.max_jerk_mps3 <= 10.0, "{report:?}");
}

/// A stadium whose half circles are entered through curvature ramps (eight arcs of rising
/// curvature over 100 m, a stand-in for clothoids), as a real road would be built.
fn stadium() -> FrenetRoad {
    RoadGeometry { segments: stadium_segments(300.0, 150.0), ..RoadGeometry::stadium(300.0, 150.0) }
        .build(Lanes::default())
        .expect("the ramped stadium closes")
}

fn stadium_segments(straight_m: f64, radius_m: f64) -> Vec<Segment> {
    let steps = 8;
    let step_m = 12.5;
    let ramp: Vec<Segment> = (0..steps)
        .map(|i| {
            let curvature = (i as f64 + 0.5) / steps as f64 / radius_m;
            Segment::Arc { radius_m: 1.0 / curvature, turn_deg: (step_m * curvature).to_degrees() }
        })
        .collect();
    let ramp_deg: f64 = (0..steps).map(|i| (step_m * (i as f64 + 0.5) / steps as f64 / radius_m).to_degrees()).sum();
    let mut half = vec![Segment::Straight { length_m: straight_m }];
    half.extend(ramp.iter().copied());
    half.push(Segment::Arc { radius_m, turn_deg: 180.0 - 2.0 * ramp_deg });
    half.extend(ramp.iter().rev().copied());
    let mut segments = half.clone();
    segments.extend(half);
    segments
}

fn udacity() -> Option<FrenetRoad> {
    let path = data_path("highway/highway_map.csv")?;
    Some(
        FrenetRoad::load_waypoints(&path, Closure::Closed { length_m: Some(6945.554) }, Lanes::default())
            .expect("the Udacity map loads"),
    )
}

#[test]
fn stadium_free_lane_reaches_the_target_speed_past_slower_cars() {
    let road = stadium();
    let cars = [
        Car { id: 1, s_m: 60.0, d_m: 2.0, speed_mps: 14.0 },
        Car { id: 2, s_m: 90.0, d_m: 10.0, speed_mps: 12.0 },
        Car { id: 3, s_m: 200.0, d_m: 2.0, speed_mps: 13.0 },
    ];
    let report = run(&road, &cars, 10.0, 6.0, 8.0, 40.0, |_, _, _| decision(1, 20.0, None));
    assert_hard_limits(&report);
    assert_eq!(report.degraded, 0);
    assert!(report.distance_m > 600.0, "{report:?}");
    assert!((report.final_speed_mps - 20.0).abs() < 0.3, "{report:?}");
    assert!((report.final_d_m - 6.0).abs() < 0.3, "{report:?}");
}

#[test]
fn stadium_follows_a_slower_leader_then_changes_lane() {
    let road = stadium();
    let cars =
        [Car { id: 7, s_m: 80.0, d_m: 6.0, speed_mps: 12.0 }, Car { id: 8, s_m: 0.0, d_m: 2.0, speed_mps: 14.0 }];
    let report = run(&road, &cars, 20.0, 6.0, 18.0, 40.0, |t, _, _| {
        if t < 20.0 {
            decision(1, 20.0, Some(FollowTarget { object_id: 7, gap_m: 20.0 }))
        } else {
            decision(2, 20.0, None)
        }
    });
    assert_hard_limits(&report);
    assert!(report.min_gap_m > 5.0, "{report:?}");
    assert!((report.final_d_m - 10.0).abs() < 0.3, "{report:?}");
    assert!((report.final_speed_mps - 20.0).abs() < 0.5, "{report:?}");
}

#[test]
fn udacity_map_traffic_with_lane_changes() {
    let Some(road) = udacity() else { return };
    // Start just before the seam so the run crosses it.
    let start_s = 6945.554 - 150.0;
    let cars: Vec<Car> = [
        (0.0, 2.0, 18.0),
        (40.0, 6.0, 16.0),
        (-30.0, 10.0, 19.0),
        (120.0, 2.0, 17.0),
        (150.0, 10.0, 15.0),
        (260.0, 6.0, 14.0),
        (-60.0, 2.0, 21.0),
        (330.0, 2.0, 12.0),
        (380.0, 10.0, 16.0),
        (20.0, 10.0, 20.0),
    ]
    .iter()
    .enumerate()
    .map(|(i, (ds, d, v))| Car { id: i as u32 + 1, s_m: start_s + ds, d_m: *d, speed_mps: *v })
    .collect();
    let report = run(&road, &cars, start_s, 6.0, 15.0, 45.0, |t, ego_s, ego_d| {
        // A simple behavior layer: keep lane 1 following its leader, go left at 15 s, back at 30 s.
        let lane = if (15.0..30.0).contains(&t) { 0 } else { 1 };
        let leader = cars
            .iter()
            .filter(|car| Lanes::default().lane_of(car.d_m) == Some(lane) && Lanes::default().lane_of(ego_d).is_some())
            .map(|car| (car, road.s_delta(ego_s, car.s_at(t))))
            .filter(|(_, gap)| *gap > 0.0 && *gap < 80.0)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(car, _)| FollowTarget { object_id: car.id, gap_m: 15.0 });
        decision(lane, 21.0, leader)
    });
    assert_hard_limits(&report);
    assert!(report.distance_m > 500.0, "{report:?}");
    assert!(report.min_d_m < 2.5, "the lane change to lane 0 did not happen: {report:?}");
    assert!((report.final_d_m - 6.0).abs() < 0.5, "{report:?}");
}

#[test]
fn stale_predictions_are_read_at_the_right_time() {
    let road = stadium();
    // Predictions 0.4 s old: read at their own stamps they still place the cars exactly.
    let cars =
        [Car { id: 7, s_m: 70.0, d_m: 6.0, speed_mps: 12.0 }, Car { id: 8, s_m: 30.0, d_m: 2.0, speed_mps: 16.0 }];
    let report = run_with_stale_predictions(&road, &cars, 20.0, 6.0, 18.0, 30.0, 0.4, |_, _, _| {
        decision(1, 20.0, Some(FollowTarget { object_id: 7, gap_m: 15.0 }))
    });
    assert_hard_limits(&report);
    assert!(report.min_gap_m > 5.0, "{report:?}");
    assert!((report.final_speed_mps - 12.0).abs() < 1.0, "{report:?}");
}

#[test]
fn udacity_map_free_lanes_at_the_aimed_speed_stay_under_the_limit() {
    let Some(road) = udacity() else { return };
    // The aimed speed is 0.97 x the limit; every lane, with the map's imperfect s, for 60 s.
    for d in [2.0, 6.0, 10.0] {
        let lane = (d / 4.0) as usize;
        let report = run(&road, &[], 100.0, d, 10.0, 60.0, |_, _, _| decision(lane, 30.0, None));
        assert_hard_limits(&report);
        assert_eq!(report.degraded, 0);
        let aim = 0.97 * SPEED_LIMIT_MPS;
        assert!(report.final_speed_mps > 0.97 * aim && report.final_speed_mps <= SPEED_LIMIT_MPS, "{report:?}");
        assert!(report.distance_m > 1100.0, "{report:?}");
    }
}

#[test]
fn starts_from_standstill_and_stops_for_a_standing_car() {
    let road = stadium();
    // Standing start, free road: reaches the target speed.
    let report = run(&road, &[], 0.0, 6.0, 0.0, 30.0, |_, _, _| decision(1, 15.0, None));
    assert_hard_limits(&report);
    assert_eq!(report.degraded, 0);
    assert!((report.final_speed_mps - 15.0).abs() < 0.3, "{report:?}");
    // Gently: the speed-keeping candidates ramp at the comfortable acceleration (a quartic peaks
    // at 1.5 times its mean), not at whatever the 10 m/s^2 limit allows.
    let comfort_mps2 = FrenetPlannerConfig::default().comfort_accel_mps2;
    assert!(report.limits.max_accel_mps2 <= 1.6 * comfort_mps2, "{report:?}");
    // A standing car 150 m ahead in the ego's lane, the behavior layer says keep the lane.
    let standing = [Car { id: 9, s_m: 160.0, d_m: 6.0, speed_mps: 0.0 }];
    let report = run(&road, &standing, 10.0, 6.0, 15.0, 30.0, |_, _, _| {
        decision(1, 15.0, Some(FollowTarget { object_id: 9, gap_m: 5.0 }))
    });
    assert_hard_limits(&report);
    assert!(report.final_speed_mps < 0.1, "{report:?}");
    // It stops about `min_stationary_gap_m` (15 m, less the collision margins) short of a
    // standing car: room to pull out around it later, but not much more.
    let stationary_gap_m = FrenetPlannerConfig::default().min_stationary_gap_m;
    assert!(report.min_gap_m > stationary_gap_m - 1.5 && report.min_gap_m < stationary_gap_m + 3.0, "{report:?}");
}

#[test]
fn a_late_seen_standing_car_is_stopped_for_in_lane_at_the_standing_gap() {
    let road = stadium();
    // At 21 m/s, 90 m behind a standing car; behavior keeps the lane and, as it does, follows
    // the standing car at 10 m, closer than the planner's hard gap for standing vehicles. The
    // follow position must be the hard gap: aiming at 10 m, each plan only just kept 15 m over
    // its horizon and was still rolling at its end, the gap shrank cycle by cycle, and the
    // planner swerved into the next lane (stopped-vehicle seed 487653).
    let standing = [Car { id: 9, s_m: 160.0, d_m: 6.0, speed_mps: 0.0 }];
    let start_s = 160.0 - 4.5 - 90.0;
    let report = run(&road, &standing, start_s, 6.0, 21.0, 30.0, |_, _, _| {
        decision(1, 21.0, Some(FollowTarget { object_id: 9, gap_m: 10.0 }))
    });
    assert_hard_limits(&report);
    assert_eq!(report.degraded, 0, "{report:?}");
    assert!(report.final_speed_mps < 0.1, "{report:?}");
    assert!(report.min_d_m > 5.5 && report.max_d_m < 6.5, "left the lane: {report:?}");
    let stationary_gap_m = FrenetPlannerConfig::default().min_stationary_gap_m;
    assert!(report.min_gap_m > stationary_gap_m - 1.5 && report.min_gap_m < stationary_gap_m + 3.0, "{report:?}");
}

#[test]
fn a_lane_change_around_a_standing_car_does_not_follow_it() {
    let road = stadium();
    // Rolling at 6 m/s towards a standing car 40 m ahead; behavior asks for the change to lane
    // 0 and, as it does while the ego is still in lane 1, names the standing car as the one to
    // follow. The car is driven around, not followed: the change passes it.
    let standing = [Car { id: 9, s_m: 160.0, d_m: 6.0, speed_mps: 0.0 }];
    let start_s = 160.0 - 4.5 - 40.0;
    let report = run(&road, &standing, start_s, 6.0, 6.0, 20.0, |_, _, _| {
        decision(0, 10.0, Some(FollowTarget { object_id: 9, gap_m: 10.0 }))
    });
    assert_hard_limits(&report);
    assert!((report.final_d_m - 2.0).abs() < 0.3, "{report:?}");
    assert!(report.final_speed_mps > 5.0, "stopped beside the standing car: {report:?}");
    assert!(report.distance_m > 100.0, "{report:?}");
}

#[test]
fn pulls_out_from_standstill_around_a_standing_car() {
    let road = stadium();
    // Stopped where the planner stops for a standing car (about 15 m bumper gap), then asked
    // to change lanes: below the low speed, only a delayed lateral move is drivable (from
    // standstill any timed lateral move has unbounded curvature). Without it the car waits
    // behind the standing one for ever.
    let standing = [Car { id: 9, s_m: 160.0, d_m: 6.0, speed_mps: 0.0 }];
    let start_s = 160.0 - 4.5 - 14.5;
    for target_lane in [0, 2] {
        let report = run(&road, &standing, start_s, 6.0, 0.0, 20.0, |_, _, _| decision(target_lane, 10.0, None));
        assert_hard_limits(&report);
        let target_d = 2.0 + 4.0 * target_lane as f64;
        assert!((report.final_d_m - target_d).abs() < 0.3, "lane {target_lane}: {report:?}");
        assert!(report.distance_m > 60.0, "lane {target_lane}: it passed the standing car: {report:?}");
    }
}

#[test]
fn same_inputs_give_bit_identical_drives() {
    let road = stadium();
    let cars =
        [Car { id: 1, s_m: 60.0, d_m: 6.0, speed_mps: 12.0 }, Car { id: 2, s_m: 20.0, d_m: 2.0, speed_mps: 17.0 }];
    let drive = || {
        let report =
            run(&road, &cars, 0.0, 6.0, 15.0, 12.0, |t, _, _| decision(if t < 6.0 { 1 } else { 2 }, 20.0, None));
        format!("{report:?}")
    };
    assert_eq!(drive(), drive());
}

#[test]
fn waits_for_a_faster_car_before_cutting_into_its_lane() {
    let road = stadium();
    // Asked to go left at once while a faster car closes in from behind in that lane.
    let cars = [Car { id: 5, s_m: 0.0, d_m: 2.0, speed_mps: 21.0 }];
    let report = run(&road, &cars, 25.0, 6.0, 15.0, 25.0, |_, _, _| decision(0, 15.0, None));
    assert_hard_limits(&report);
    assert!((report.final_d_m - 2.0).abs() < 0.3, "{report:?}");
}

#[test]
fn close_cut_ins_are_met_by_braking_within_the_limits_not_by_stopping() {
    let road = stadium();
    // Cars appearing (bumper-to-bumper gap, speed) ahead of the ego at 21.7 m/s, all far inside
    // the hard headway (2 m + 0.5 s): every candidate fails it until the gap has opened again.
    // Before the emergency braking profile, the last case was met with 14 m/s^3 of jerk.
    for (gap_m, speed_mps) in [(12.0, 15.0), (8.0, 15.0), (10.0, 13.0), (6.0, 17.0), (12.0, 12.0), (15.0, 10.0)] {
        let cutter = [Car { id: 4, s_m: 20.0 + gap_m + 4.8, d_m: 6.0, speed_mps }];
        let report = run(&road, &cutter, 20.0, 6.0, 21.7, 20.0, |_, _, _| {
            decision(1, 21.7, Some(FollowTarget { object_id: 4, gap_m: 20.0 }))
        });
        assert_hard_limits(&report);
        assert!(report.degraded > 0, "the cut-in is inside the headway: {report:?}");
        assert!(report.min_gap_m > 1.5, "{gap_m} m at {speed_mps} m/s: {report:?}");
        // Settled behind the cutter at its speed, not braked to a stop.
        assert!((report.final_speed_mps - speed_mps).abs() < 0.5, "{gap_m} m at {speed_mps} m/s: {report:?}");
    }
}
