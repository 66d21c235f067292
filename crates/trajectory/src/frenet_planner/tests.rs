//! Unit tests of the Frenet planner: the straddle term, the lane table, and plans on a free
//! road, with unusable predictions and with bad inputs and configs.

use super::cost::straddle_s;
use super::lane_table::LaneTable;
use super::{CostWeights, FrenetPlanner, FrenetPlannerConfig, MeasuredLimits, PlannerInput, lane_point};
use crate::jmt::{AxisState, Polynomial};
use common::frenet::{FrenetRoad, Lanes};
use common::geometry::Vec2;
use common::messages::{BehaviorDecision, BehaviorState, EgoState, Health, Predictions, TurnSignal};
use common::road_geometry::RoadGeometry;
use common::time::Stamp;

fn road() -> FrenetRoad {
    RoadGeometry::stadium(400.0, 150.0).build(Lanes::default()).unwrap()
}

#[test]
fn straddle_time_is_the_time_the_body_is_across_a_line() {
    let lanes = Lanes::default();
    let change = |duration_s: f64| {
        let p = Polynomial::quintic(AxisState::new(6.0, 0.0, 0.0), AxisState::new(2.0, 0.0, 0.0), duration_s);
        straddle_s(&p.unwrap(), lanes, 2.0)
    };
    // The body is across the line while d is between 5 and 3 m: the middle quarter to three
    // quarters of the move, 28.1% of a quintic change's duration.
    assert!((change(3.0) - 0.281 * 3.0).abs() < 0.11, "{}", change(3.0));
    assert!((change(5.0) - 0.281 * 5.0).abs() < 0.11, "{}", change(5.0));
    let keep = Polynomial::quintic(AxisState::new(6.3, 0.0, 0.0), AxisState::new(6.0, 0.0, 0.0), 3.0).unwrap();
    assert_eq!(straddle_s(&keep, lanes, 2.0), 0.0);
}

fn decision(lane: usize, speed: f64) -> BehaviorDecision {
    BehaviorDecision {
        stamp: Stamp::ZERO,
        state: BehaviorState::KeepLane,
        target_lane: lane,
        target_speed_mps: speed,
        follow: None,
        horizon_s: 5.0,
        turn_signal: TurnSignal::Off,
        health: Health::Nominal,
    }
}

fn ego_at(road: &FrenetRoad, s: f64, d: f64, speed: f64) -> EgoState {
    let p = road.to_cartesian(s, d);
    EgoState {
        stamp: Stamp::ZERO,
        pose: common::geometry::Pose2::new(p.x, p.y, road.heading_at(s)),
        speed_mps: speed,
        s_m: s,
        s_dot_mps: speed,
        d_m: d,
        ..EgoState::default()
    }
}

#[test]
fn free_road_plan_is_nominal_and_within_limits() {
    let road = road();
    let mut planner = FrenetPlanner::new(FrenetPlannerConfig::default()).unwrap();
    let ego = ego_at(&road, 50.0, 6.0, 15.0);
    let predictions = Predictions::default();
    let decision = decision(1, 20.0);
    let input =
        PlannerInput { now: Stamp::ZERO, ego: &ego, decision: &decision, predictions: &predictions, road: &road };
    let trajectory = planner.plan(&input);
    assert!(trajectory.health.is_nominal(), "{:?}", trajectory.health);
    assert_eq!(trajectory.points.len(), 251);
    let stats = planner.last_stats();
    assert!(stats.candidates >= 500, "{stats:?}");
    let measured = MeasuredLimits::of_trajectory(&trajectory);
    assert!(measured.max_speed_mps <= 22.352 && measured.max_accel_mps2 <= 10.0 && measured.max_jerk_mps3 <= 10.0);
    assert!((trajectory.points[0].x_m - ego.pose.x_m).abs() < 1e-6);
}

/// Regression (highway-bicycle seed 524): a lane change at the top speed touched the speed limit,
/// which a tracking controller then overshoots. Plans keep the tracking margin below it, or at
/// most the speed they start from when that is closer to the limit.
#[test]
fn plans_keep_the_tracking_margin_below_the_speed_limit() {
    let road = road();
    let config = FrenetPlannerConfig::default();
    let ceiling_mps = config.speed_limit_mps - config.speed_tracking_margin_mps;
    for (start_mps, lane) in [(22.2, 0), (22.2, 1), (22.33, 2)] {
        let mut planner = FrenetPlanner::new(config.clone()).unwrap();
        let ego = ego_at(&road, 50.0, 6.0, start_mps);
        let predictions = Predictions::default();
        let decision = decision(lane, 22.35);
        let input =
            PlannerInput { now: Stamp::ZERO, ego: &ego, decision: &decision, predictions: &predictions, road: &road };
        let trajectory = planner.plan(&input);
        let measured = MeasuredLimits::of_trajectory(&trajectory);
        let allowed_mps = ceiling_mps.max(start_mps) + 1e-6;
        assert!(trajectory.health.is_nominal(), "{start_mps} m/s to lane {lane}: {:?}", trajectory.health);
        assert!(measured.max_speed_mps <= allowed_mps, "{start_mps} m/s to lane {lane}: {measured:?}");
    }
}

#[test]
fn lane_table_matches_the_smoothed_mapping() {
    let road = road();
    let mut table = LaneTable::default();
    table.build(&road, 380.0, 700.0);
    let mut worst: f64 = 0.0;
    for i in 0..3000 {
        let s = 380.0 + 0.1 * i as f64;
        for d in [-2.0, 2.0, 6.0, 10.0] {
            worst = worst.max(table.point(&road, s, d).distance(lane_point(&road, s, d)));
        }
    }
    assert!(worst < 1e-6, "{worst}");
}

#[test]
fn unusable_predictions_fall_back_or_degrade() {
    use common::messages::{Maneuver, ObjectPrediction, PredictedTrajectory, TrackedObject};
    let road = road();
    let mut planner = FrenetPlanner::new(FrenetPlannerConfig::default()).unwrap();
    let ego = ego_at(&road, 50.0, 6.0, 15.0);
    let ahead = road.to_cartesian(90.0, 6.0);
    let stopped = TrackedObject {
        id: 3,
        x_m: ahead.x,
        y_m: ahead.y,
        vx_mps: 0.0,
        vy_mps: 0.0,
        s_m: 90.0,
        d_m: 6.0,
        length_m: f64::NAN,
        width_m: 2.0,
    };
    let nan_point = common::messages::PredictedPoint {
        stamp: Stamp::ZERO,
        x_m: f64::NAN,
        y_m: 0.0,
        s_m: 0.0,
        d_m: 0.0,
        speed_mps: 0.0,
        sigma_m: 0.0,
    };
    let predictions = Predictions {
        stamp: Stamp::ZERO,
        objects: vec![
            // No hypotheses: constant velocity from the object (here: standing in the ego's lane).
            ObjectPrediction { object: stopped, trajectories: vec![] },
            // A NaN hypothesis and a NaN object: ignored, and the plan says so.
            ObjectPrediction {
                object: TrackedObject { id: 4, x_m: f64::NAN, ..stopped },
                trajectories: vec![PredictedTrajectory {
                    maneuver: Maneuver::KeepLane,
                    probability: 1.0,
                    points: vec![nan_point],
                }],
            },
        ],
        health: Health::Nominal,
    };
    let decision = decision(1, 20.0);
    let input =
        PlannerInput { now: Stamp::ZERO, ego: &ego, decision: &decision, predictions: &predictions, road: &road };
    let trajectory = planner.plan(&input);
    let Health::Degraded { reason } = &trajectory.health else { panic!("NaN predictions must be reported") };
    assert!(reason.contains("not finite"), "{reason}");
    // The standing car 40 m ahead is respected: the plan brakes in the lane (behavior asked to
    // keep it, and braking keeps the distance within the limits; only its time gap is short) and
    // stops short of it.
    assert!(reason.contains("least bad") && reason.contains("headway to object 3"), "{reason}");
    let measured = MeasuredLimits::of_trajectory(&trajectory);
    assert!(measured.max_accel_mps2 <= 10.0 && measured.max_jerk_mps3 <= 10.0, "{measured:?}");
    for point in &trajectory.points {
        let frenet = road.to_frenet(Vec2::new(point.x_m, point.y_m), Some(60.0)).unwrap();
        assert!(frenet.s_m < 90.0 - 4.8 && (frenet.d_m - 6.0).abs() < 0.5, "{frenet:?}");
    }
}

#[test]
fn bad_inputs_degrade_without_nan() {
    let road = road();
    let mut planner = FrenetPlanner::new(FrenetPlannerConfig::default()).unwrap();
    let predictions = Predictions::default();
    let mut nan_ego = ego_at(&road, 50.0, 6.0, 15.0);
    nan_ego.pose.x_m = f64::NAN;
    nan_ego.s_m = f64::NAN;
    for (ego, decision) in [
        (nan_ego, decision(1, 20.0)),
        (ego_at(&road, 50.0, 6.0, 15.0), decision(7, 20.0)),
        (ego_at(&road, 50.0, 6.0, 15.0), decision(1, f64::NAN)),
    ] {
        planner.reset();
        let input =
            PlannerInput { now: Stamp::ZERO, ego: &ego, decision: &decision, predictions: &predictions, road: &road };
        let trajectory = planner.plan(&input);
        assert!(!trajectory.health.is_nominal());
        assert_eq!(trajectory.points.len(), 251);
        assert!(trajectory.points.iter().all(|p| p.x_m.is_finite() && p.speed_mps.is_finite()));
    }
    let bad = FrenetPlannerConfig { dt_s: 0.0, ..FrenetPlannerConfig::default() };
    assert_eq!(FrenetPlanner::new(bad).unwrap_err().field, "dt_s");
    let parsed: Result<FrenetPlannerConfig, _> = serde_json::from_str(r#"{"speed_limit": 3}"#);
    assert!(parsed.unwrap_err().to_string().contains("unknown field `speed_limit`"));
    // Partial configs take the defaults for the rest.
    let partial: FrenetPlannerConfig =
        serde_json::from_str(r#"{"speed_limit_mps": 20.0, "weights": {"lane": 50.0}}"#).unwrap();
    assert_eq!(partial.speed_limit_mps, 20.0);
    assert_eq!(partial.weights.lane, 50.0);
    assert_eq!(partial.weights.jerk, CostWeights::default().jerk);
    assert!(FrenetPlanner::new(partial).is_ok());
    for margin in [f64::NAN, -0.1, 22.352] {
        let bad = FrenetPlannerConfig { speed_tracking_margin_mps: margin, ..FrenetPlannerConfig::default() };
        assert_eq!(FrenetPlanner::new(bad).unwrap_err().field, "speed_tracking_margin_mps", "{margin}");
    }
    let empty_lattice = FrenetPlannerConfig { lateral_horizons_s: vec![], ..FrenetPlannerConfig::default() };
    assert_eq!(
        FrenetPlanner::new(empty_lattice).unwrap_err().to_string(),
        "frenet planner config: `lateral_horizons_s` must not be empty"
    );
}
