//! A lane change around a vehicle that stands in the ego's lane: the decision hands the planner
//! a speed from which braking still stops short of the standing car, not that car's time gap
//! for the whole move (stopped-vehicle seeds 5082, 9 and 36: held to the time gap, the change
//! slowed down beside the standing car until the target lane's traffic closed in from behind).

use behavior::road_exercise::{LaneWorld, SimEgo, Vehicle};
use behavior::{BehaviorInput, BehaviorPlanner, PlannerConfig};
use common::frenet::Lanes;
use common::messages::{BehaviorDecision, BehaviorState};
use common::time::Stamp;

const LENGTH_M: f64 = 4.5;

/// A 3-lane highway (4 m lanes, limit 25 m/s), the ego in lane 1 at `speed_mps`, a vehicle
/// standing in lane 1 `ahead_m` ahead (centre to centre).
fn world(speed_mps: f64, ahead_m: f64) -> LaneWorld {
    LaneWorld {
        lanes: Lanes { count: 3, width_m: 4.0 },
        speed_limit_mps: 25.0,
        vehicles: vec![Vehicle { id: 7, lane: 1, s_m: ahead_m, speed_mps: 0.0 }],
        ego: SimEgo { lane: 1, s_m: 0.0, speed_mps, accel_mps2: 0.0 },
        vehicle_length_m: LENGTH_M,
        max_accel_mps2: 2.0,
        max_decel_mps2: 4.0,
        decision_period_s: 1.0,
        time_s: 0.0,
        goal: None,
    }
}

/// The decision half a second into a lane change (the ego moved 1 m towards the target lane,
/// still in its own), stepping the planner once a second from `world` until it changes lanes.
/// The ego and the standing car stay where they are.
fn change_under_way(world: &mut LaneWorld) -> Option<BehaviorDecision> {
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    for _ in 0..4 {
        let predictions = world.predictions(6.0);
        let input = BehaviorInput {
            stamp: Stamp::from_secs_f64(world.time_s),
            ego: world.ego_state(),
            predictions: &predictions,
            lanes: world.lanes,
            closed_road_length_m: None,
            speed_limit_mps: world.speed_limit_mps,
            goal: None,
        };
        let decision = planner.step(&input);
        if matches!(decision.state, BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight) {
            let towards = if decision.target_lane < 1 { -1.0 } else { 1.0 };
            let mut moving = input;
            moving.ego.d_m += towards;
            moving.stamp = Stamp::from_secs_f64(world.time_s + 0.5);
            return Some(planner.step(&moving));
        }
        world.time_s += 1.0;
    }
    None
}

/// The speed from which braking at the configured deceleration stops the standstill gap short
/// of a car `bumper_gap_m` ahead.
fn stoppable_mps(bumper_gap_m: f64) -> f64 {
    let config = PlannerConfig::default();
    (2.0 * config.max_decel_mps2 * (bumper_gap_m - config.standstill_gap_m).max(0.0)).sqrt()
}

#[test]
fn a_change_around_a_standing_car_is_not_held_to_its_time_gap() {
    // 12 m/s, 40.5 m bumper to bumper: the time gap (4 m + 1 s x speed, braked to within a
    // step) held the change below 12 m/s; braking from 17 m/s still stops 4 m short.
    let mut w = world(12.0, 45.0);
    let decision = change_under_way(&mut w).expect("a lane change around the standing car");
    assert!(decision.target_speed_mps >= 12.0, "held to the standing car's time gap: {decision:?}");
    assert!(decision.target_speed_mps <= stoppable_mps(45.0 - LENGTH_M) + 1e-9, "{decision:?}");
}

#[test]
fn a_change_close_to_a_standing_car_still_aims_at_a_speed_it_can_stop_from() {
    for ahead_m in [15.0, 20.0, 25.0, 30.0] {
        let mut w = world(8.0, ahead_m);
        let Some(decision) = change_under_way(&mut w) else { continue };
        let stoppable = stoppable_mps(ahead_m - LENGTH_M);
        assert!(decision.target_speed_mps <= stoppable.max(8.0) + 1e-9, "{ahead_m} m: {decision:?}");
        assert!(decision.target_speed_mps.is_finite() && decision.target_speed_mps >= 0.0, "{decision:?}");
    }
    // At least one of them is a change (otherwise the loop above checks nothing).
    assert!((15..=30).step_by(5).any(|ahead| change_under_way(&mut world(8.0, f64::from(ahead))).is_some()));
}
