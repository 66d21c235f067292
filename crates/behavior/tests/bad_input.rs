//! Bad input never panics: NaN in an object's state, an empty road, stale or future predictions,
//! a non-finite ego, and bad weights give a documented safe decision or a configuration error.

use behavior::road_exercise::{LaneWorld, SimEgo, Vehicle};
use behavior::{BehaviorInput, BehaviorPlanner, ConfigError, Goal, PlannerConfig};
use common::frenet::Lanes;
use common::messages::{BehaviorDecision, BehaviorState, Health, Predictions};
use common::time::{Duration, Stamp};

fn world() -> LaneWorld {
    LaneWorld {
        lanes: Lanes { count: 3, width_m: 4.0 },
        speed_limit_mps: 25.0,
        vehicles: vec![
            Vehicle { id: 1, lane: 1, s_m: 30.0, speed_mps: 15.0 },
            Vehicle { id: 2, lane: 0, s_m: -20.0, speed_mps: 20.0 },
            Vehicle { id: 3, lane: 2, s_m: 10.0, speed_mps: 18.0 },
        ],
        ego: SimEgo { lane: 1, s_m: 0.0, speed_mps: 18.0, accel_mps2: 0.0 },
        vehicle_length_m: 4.5,
        max_accel_mps2: 2.0,
        max_decel_mps2: 4.0,
        decision_period_s: 1.0,
        time_s: 10.0,
        goal: Some(Goal { lane: 0, s_m: 500.0 }),
    }
}

fn decide(world: &LaneWorld, predictions: &Predictions, lanes: Lanes) -> (BehaviorDecision, BehaviorPlanner) {
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    let input = BehaviorInput {
        stamp: Stamp::from_secs_f64(world.time_s),
        ego: world.ego_state(),
        predictions,
        lanes,
        closed_road_length_m: None,
        speed_limit_mps: world.speed_limit_mps,
        goal: world.goal,
    };
    let decision = planner.step(&input);
    (decision, planner)
}

fn assert_finite(decision: &BehaviorDecision) {
    assert!(decision.target_speed_mps.is_finite() && decision.target_speed_mps >= 0.0, "{decision:?}");
    assert!(decision.horizon_s.is_finite() && decision.horizon_s > 0.0, "{decision:?}");
    if let Some(follow) = decision.follow {
        assert!(follow.gap_m.is_finite(), "{decision:?}");
    }
}

fn reason(health: &Health) -> &str {
    match health {
        Health::Nominal => "",
        Health::Degraded { reason } => reason,
    }
}

#[test]
fn nan_in_an_object_is_ignored_conservatively_with_degraded_health() {
    let world = world();
    let clean = world.predictions(5.0);
    let (nominal, _) = decide(&world, &clean, world.lanes);
    assert!(nominal.health.is_nominal(), "{nominal:?}");

    let mut unplaceable = clean.clone();
    unplaceable.objects[0].object.s_m = f64::NAN;
    unplaceable.objects[0].trajectories.clear();
    let (decision, planner) = decide(&world, &unplaceable, world.lanes);
    assert_finite(&decision);
    assert!(reason(&decision.health).contains("[1]"), "{:?}", decision.health);
    assert_eq!(planner.explanation().situation, behavior::Situation::DegradedInput);

    // A NaN speed: the object is kept as a stationary obstacle (conservative), health degraded.
    let mut bad_speed = clean.clone();
    bad_speed.objects[0].object.vx_mps = f64::NAN;
    bad_speed.objects[0].trajectories[0].points[1].speed_mps = f64::NAN;
    let (decision, _) = decide(&world, &bad_speed, world.lanes);
    assert_finite(&decision);
    assert!(!decision.health.is_nominal());
    assert!(decision.target_speed_mps < world.ego.speed_mps, "brakes for a stopped object: {decision:?}");
}

#[test]
fn an_empty_road_gives_keep_lane_and_slow_down() {
    let world = world();
    let predictions = world.predictions(5.0);
    for lanes in
        [Lanes { count: 0, width_m: 4.0 }, Lanes { count: 3, width_m: f64::NAN }, Lanes { count: 2, width_m: 0.0 }]
    {
        let (decision, planner) = decide(&world, &predictions, lanes);
        assert_eq!(decision.state, BehaviorState::KeepLane);
        assert_eq!(decision.target_lane, 0);
        assert!(decision.target_speed_mps < world.ego.speed_mps);
        assert_finite(&decision);
        assert!(reason(&decision.health).contains("no usable lanes"), "{:?}", decision.health);
        assert!(planner.explanation().candidates.is_empty());
    }
}

#[test]
fn stale_and_future_predictions_keep_lane_and_slow_down() {
    let world = world();
    for age_s in [1.5, 60.0, 1.0e6, -5.0] {
        let mut predictions = world.predictions(5.0);
        let shift = Duration::from_secs_f64(-age_s);
        predictions.stamp += shift;
        for object in &mut predictions.objects {
            for trajectory in &mut object.trajectories {
                for point in &mut trajectory.points {
                    point.stamp += shift;
                }
            }
        }
        let (decision, _) = decide(&world, &predictions, world.lanes);
        assert_eq!(decision.state, BehaviorState::KeepLane, "age {age_s}");
        assert_eq!(decision.target_lane, 1);
        assert!(decision.target_speed_mps < world.ego.speed_mps, "age {age_s}: {decision:?}");
        assert!(reason(&decision.health).contains("old"), "{:?}", decision.health);
        assert_finite(&decision);
    }
}

#[test]
fn a_non_finite_ego_gives_a_safe_decision() {
    let world = world();
    let predictions = world.predictions(5.0);
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    let mut ego = world.ego_state();
    ego.d_m = f64::NAN;
    ego.speed_mps = f64::INFINITY;
    let input = BehaviorInput {
        stamp: Stamp::from_secs_f64(world.time_s),
        ego,
        predictions: &predictions,
        lanes: world.lanes,
        closed_road_length_m: Some(f64::NAN),
        speed_limit_mps: f64::NAN,
        goal: Some(Goal { lane: 99, s_m: f64::NAN }),
    };
    let decision = planner.step(&input);
    assert_eq!(decision.state, BehaviorState::KeepLane);
    assert!(decision.target_lane < 3);
    assert_eq!(decision.target_speed_mps, 0.0);
    assert!(!decision.health.is_nominal());
}

#[test]
fn bad_weights_and_parameters_are_configuration_errors() {
    for value in [-1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut config = PlannerConfig::default();
        config.weights.cruise.collision = value;
        let error = BehaviorPlanner::try_new(config).unwrap_err();
        assert!(matches!(error, ConfigError::BadWeight { set: "cruise", field: "collision", .. }), "{error}");
        let mut config = PlannerConfig::default();
        config.weights.degraded_input.goal_distance = value;
        assert!(BehaviorPlanner::try_new(config).is_err());
    }
    let config = PlannerConfig { horizon_s: f64::NAN, ..PlannerConfig::default() };
    let error = BehaviorPlanner::try_new(config).unwrap_err();
    assert!(error.to_string().contains("horizon_s"), "{error}");
    let text = "(ego_length_m: 4.5, nonsense: 1.0)";
    let error = PlannerConfig::from_ron(text, "behavior.ron").unwrap_err();
    assert!(error.to_string().starts_with("behavior.ron:"), "{error}");
}
