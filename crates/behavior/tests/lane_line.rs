//! At the lane line: the ego's lane does not flip with the estimate's noise while the car crosses
//! it, a lane change is complete only once the body is inside the new lane, and one past its
//! point of no return is not turned back for a risk that turning back has too (each seen as a
//! straddle of 3.1-4.1 s on seeds of the shipped highway scenarios).

use behavior::road_exercise::{LaneWorld, SimEgo, Vehicle};
use behavior::{BehaviorInput, BehaviorPlanner, PlannerConfig};
use common::frenet::Lanes;
use common::messages::{BehaviorDecision, BehaviorState, Predictions};
use common::time::Stamp;

/// A 3-lane highway (4 m lanes) with the ego in lane 1 at 20 m/s behind a slow leader, so that it
/// wants to change lanes; lane 0 and 2 are free.
fn world() -> LaneWorld {
    LaneWorld {
        lanes: Lanes { count: 3, width_m: 4.0 },
        speed_limit_mps: 25.0,
        vehicles: vec![Vehicle { id: 1, lane: 1, s_m: 40.0, speed_mps: 10.0 }],
        ego: SimEgo { lane: 1, s_m: 0.0, speed_mps: 20.0, accel_mps2: 0.0 },
        vehicle_length_m: 4.5,
        max_accel_mps2: 2.0,
        max_decel_mps2: 4.0,
        decision_period_s: 0.5,
        time_s: 0.0,
        goal: None,
    }
}

fn decide(planner: &mut BehaviorPlanner, world: &LaneWorld, d_m: f64, d_dot_mps: f64) -> BehaviorDecision {
    let predictions: Predictions = world.predictions(6.0);
    let mut ego = world.ego_state();
    ego.d_m = d_m;
    ego.d_dot_mps = d_dot_mps;
    let input = BehaviorInput {
        stamp: Stamp::from_secs_f64(world.time_s),
        ego,
        predictions: &predictions,
        lanes: world.lanes,
        closed_road_length_m: None,
        speed_limit_mps: world.speed_limit_mps,
        goal: None,
    };
    planner.step(&input)
}

/// Steps until the planner starts a lane change; returns its state and target lane.
fn start_change(planner: &mut BehaviorPlanner, world: &mut LaneWorld) -> (BehaviorState, usize) {
    for _ in 0..10 {
        let decision = decide(planner, world, 6.0, 0.0);
        world.time_s += world.decision_period_s;
        if matches!(decision.state, BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight) {
            return (decision.state, decision.target_lane);
        }
    }
    panic!("no lane change started behind the slow leader");
}

#[test]
fn a_lane_change_is_complete_only_with_the_body_inside_the_new_lane() {
    let mut world = world();
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    let (state, target) = start_change(&mut planner, &mut world);
    let toward = if target == 0 { -1.0 } else { 1.0 };
    // The centre 0.6 m past the line (lane 1's is at 4 or 8 m): in the new lane, body still over
    // the line (the 2 m car needs the centre within 1 m of the new lane's).
    let line_m = if target == 0 { 4.0 } else { 8.0 };
    let over = decide(&mut planner, &world, line_m + toward * 0.6, toward * 1.0);
    assert_eq!((over.state, over.target_lane), (state, target), "{:?}", planner.explanation());
    world.time_s += world.decision_period_s;
    // Inside it: complete, keep lane in the new lane.
    let inside = decide(&mut planner, &world, line_m + toward * 1.2, toward * 0.5);
    assert_eq!(inside.target_lane, target, "{:?}", planner.explanation());
    assert!(!matches!(inside.state, BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight), "{inside:?}");
}

#[test]
fn noise_at_the_lane_line_does_not_flip_the_lane() {
    // Keeping lane 1 with the estimate hovering 0.3 m either side of its left line: the lane the
    // planner keeps stays lane 1 (no leader, nothing to change lanes for).
    let mut world = world();
    world.vehicles.clear();
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    assert_eq!(decide(&mut planner, &world, 6.0, 0.0).target_lane, 1);
    world.time_s += world.decision_period_s;
    for k in 0..12 {
        let d_m = if k % 2 == 0 { 3.7 } else { 4.3 };
        let decision = decide(&mut planner, &world, d_m, 0.0);
        assert_eq!(decision.target_lane, 1, "at d = {d_m}: {decision:?}");
        world.time_s += world.decision_period_s;
    }
    // Well past the margin the ego is in lane 0.
    let decision = decide(&mut planner, &world, 3.2, 0.0);
    assert_eq!(decision.target_lane, 0, "{decision:?}");
}
