//! Behaviours a user expects from the planner, each on a small scripted highway in the lane world
//! of `behavior::road_exercise` (constant-speed traffic, the default highway configuration).

use behavior::road_exercise::{LaneWorld, SimEgo, Vehicle, WorldStep};
use behavior::{BehaviorInput, BehaviorPlanner, PlannerConfig};
use common::frenet::Lanes;
use common::messages::{BehaviorState, Predictions};
use common::time::Stamp;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A 3-lane highway (4 m lanes, 4.5 m cars, limit 25 m/s) with the ego in `ego_lane` at s = 0.
fn highway(ego_lane: usize, ego_speed_mps: f64, vehicles: &[(usize, f64, f64)]) -> LaneWorld {
    LaneWorld {
        lanes: Lanes { count: 3, width_m: 4.0 },
        speed_limit_mps: 25.0,
        vehicles: vehicles
            .iter()
            .enumerate()
            .map(|(i, (lane, s_m, speed_mps))| Vehicle {
                id: i as u32 + 1,
                lane: *lane,
                s_m: *s_m,
                speed_mps: *speed_mps,
            })
            .collect(),
        ego: SimEgo { lane: ego_lane, s_m: 0.0, speed_mps: ego_speed_mps, accel_mps2: 0.0 },
        vehicle_length_m: 4.5,
        max_accel_mps2: 2.0,
        max_decel_mps2: 4.0,
        decision_period_s: 1.0,
        time_s: 0.0,
        goal: None,
    }
}

fn run(world: &mut LaneWorld, planner: &mut BehaviorPlanner, seconds: usize) -> Vec<WorldStep> {
    (0..seconds).map(|_| world.step(planner)).collect()
}

fn collisions(steps: &[WorldStep]) -> usize {
    steps.iter().map(|s| s.collided_with.len()).sum()
}

/// A dense platoon in `lane` from `from_m` to `to_m`, every `spacing_m`, at `speed_mps`.
fn platoon(lane: usize, from_m: f64, to_m: f64, spacing_m: f64, speed_mps: f64) -> Vec<(usize, f64, f64)> {
    let count = ((to_m - from_m) / spacing_m).floor() as usize + 1;
    (0..count).map(|i| (lane, from_m + i as f64 * spacing_m, speed_mps)).collect()
}

#[test]
fn overtakes_a_slow_leader_when_the_adjacent_lane_is_free() {
    let mut world = highway(1, 20.0, &[(1, 40.0, 10.0)]);
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    let steps = run(&mut world, &mut planner, 30);
    assert_eq!(collisions(&steps), 0);
    let changed = steps.iter().position(|s| s.decision.state != BehaviorState::KeepLane);
    assert!(changed.is_some_and(|t| t < 5), "should start the overtake at once: {changed:?}");
    let leader = world.vehicles[0];
    assert!(world.ego.s_m > leader.s_m + 20.0, "ego {} should have passed the leader at {}", world.ego.s_m, leader.s_m);
    assert!(world.ego.speed_mps > 18.0, "back at speed: {}", world.ego.speed_mps);
}

#[test]
fn stays_in_lane_when_both_neighbours_are_blocked() {
    let mut vehicles = vec![(1, 30.0, 10.0)];
    vehicles.extend(platoon(0, -80.0, 120.0, 8.0, 10.0));
    vehicles.extend(platoon(2, -80.0, 120.0, 8.0, 10.0));
    let mut world = highway(1, 10.0, &vehicles);
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    let steps = run(&mut world, &mut planner, 20);
    assert_eq!(collisions(&steps), 0);
    assert!(
        steps
            .iter()
            .all(|s| !matches!(s.decision.state, BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight))
    );
    assert_eq!(world.ego.lane, 1);
    assert!((world.ego.speed_mps - 10.0).abs() < 1.0, "follows the leader: {}", world.ego.speed_mps);
    let last = &steps[steps.len() - 1].decision;
    assert_eq!(last.follow.map(|f| f.object_id), Some(1), "{last:?}");
}

#[test]
fn is_never_stuck_for_long_behind_a_slower_vehicle_when_a_neighbour_lane_is_passable() {
    // Lane 2 is a solid wall at the leader's speed; lane 0 moves faster with 60 m gaps.
    let mut vehicles = vec![(1, 25.0, 10.0)];
    vehicles.extend(platoon(2, -100.0, 150.0, 7.0, 10.0));
    vehicles.extend(platoon(0, -300.0, 300.0, 60.0, 14.0));
    let mut world = highway(1, 10.0, &vehicles);
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    let steps = run(&mut world, &mut planner, 25);
    assert_eq!(collisions(&steps), 0);
    let left_at = steps.iter().position(|s| s.lane_before == 1 && s.decision.state == BehaviorState::LaneChangeLeft);
    assert!(left_at.is_some_and(|t| t <= 15), "left the slow lane at {left_at:?}");
    assert!(world.ego.s_m > world.vehicles[0].s_m, "passed the slow leader");
}

#[test]
fn aborts_a_prepared_change_when_the_gap_closes_and_says_why() {
    let mut world = highway(1, 20.0, &[(1, 40.0, 10.0)]);
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    let first = world.step(&mut planner);
    assert!(
        matches!(first.decision.state, BehaviorState::PrepareLaneChangeLeft | BehaviorState::PrepareLaneChangeRight),
        "prepares the overtake: {:?}",
        first.decision.state
    );
    let target_lane = planner.explanation().candidates[planner.explanation().chosen.unwrap()].intended_lane;
    assert_ne!(first.decision.turn_signal, common::messages::TurnSignal::Off, "signals while preparing");
    // A column of traffic fills the target lane around the ego: the gap is gone.
    let ego_s = world.ego.s_m;
    let next_id = 100;
    for (i, (lane, s_m, speed)) in
        platoon(target_lane, ego_s - 80.0, ego_s + 80.0, 7.0, world.ego.speed_mps).into_iter().enumerate()
    {
        world.vehicles.push(Vehicle { id: next_id + i as u32, lane, s_m, speed_mps: speed });
    }
    let second = world.step(&mut planner);
    assert_eq!(second.decision.state, BehaviorState::KeepLane);
    let abort = planner.explanation().abort.clone().expect("the abort is recorded");
    assert_eq!(abort.from, first.decision.state);
    assert_eq!(abort.target_lane, target_lane);
    assert!(abort.reason.contains("gap"), "{}", abort.reason);
    assert!(second.collided_with.is_empty());
}

/// Lane changes of a run as (time, from, to).
fn lane_changes(steps: &[WorldStep], world_period_s: f64) -> Vec<(f64, usize, usize)> {
    let mut changes = Vec::new();
    for (i, pair) in steps.windows(2).enumerate() {
        if pair[1].lane_before != pair[0].lane_before {
            changes.push(((i + 1) as f64 * world_period_s, pair[0].lane_before, pair[1].lane_before));
        }
    }
    changes
}

#[test]
fn does_not_oscillate_between_two_lanes() {
    // Random three-lane traffic, each lane at its own speed (the vehicles do not react, so a
    // lane's vehicles share one speed), all similar: the lane-speed incentive is weak and flips.
    let mut total_changes = 0;
    for seed in 1..=20u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut vehicles: Vec<(usize, f64, f64)> = Vec::new();
        for lane in 0..3 {
            let speed: f64 = rng.random_range(14.0..20.0);
            let mut s_m: f64 = rng.random_range(-80.0..-40.0);
            while s_m < 500.0 {
                if s_m.abs() > 12.0 {
                    vehicles.push((lane, s_m, speed));
                }
                s_m += rng.random_range(15.0..90.0);
            }
        }
        let ego_speed = vehicles.iter().find(|v| v.0 == 1).map_or(18.0, |v| v.2);
        let mut world = highway(1, ego_speed, &vehicles);
        let mut planner = BehaviorPlanner::new(PlannerConfig::default());
        let steps = run(&mut world, &mut planner, 60);
        assert_eq!(collisions(&steps), 0, "seed {seed}");
        let changes = lane_changes(&steps, 1.0);
        total_changes += changes.len();
        for pair in changes.windows(2) {
            let ((t0, a, b), (t1, c, d)) = (pair[0], pair[1]);
            let back = a == d && b == c;
            assert!(!(back && t1 - t0 < 8.0), "seed {seed}: {a}->{b} at {t0} s and back at {t1} s: {changes:?}");
        }
    }
    assert!(total_changes >= 10, "the scenarios should tempt lane changes: {total_changes}");
}

fn input<'a>(world: &LaneWorld, predictions: &'a Predictions, loop_m: Option<f64>) -> BehaviorInput<'a> {
    BehaviorInput {
        stamp: Stamp::from_secs_f64(world.time_s),
        ego: world.ego_state(),
        predictions,
        lanes: world.lanes,
        closed_road_length_m: loop_m,
        speed_limit_mps: world.speed_limit_mps,
        goal: world.goal,
    }
}

#[test]
fn sees_a_leader_across_the_seam_of_a_closed_road() {
    let mut world = highway(0, 20.0, &[(0, 15.0, 5.0)]);
    world.lanes.count = 1;
    world.ego.s_m = 990.0;
    let predictions = world.predictions(6.0);
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    let decision = planner.step(&input(&world, &predictions, Some(1000.0)));
    assert_eq!(decision.follow.map(|f| f.object_id), Some(1), "{decision:?}");
    assert!(decision.target_speed_mps < 19.0, "brakes for the leader 25 m ahead: {decision:?}");
    // On an open road the same vehicle is 975 m behind and irrelevant.
    let mut open = BehaviorPlanner::new(PlannerConfig::default());
    let decision = open.step(&input(&world, &predictions, None));
    assert!(decision.target_speed_mps >= 20.0, "{decision:?}");
}

#[test]
fn advances_an_old_prediction_to_the_decision_time() {
    let config = PlannerConfig { stale_gap_growth_mps: 0.0, ..PlannerConfig::default() };
    let mut world = highway(0, 20.0, &[(0, 25.0, 15.0)]);
    world.lanes.count = 1;
    let fresh = world.predictions(6.0);
    // The same vehicle, predicted 0.6 s earlier from where it was then.
    let mut earlier = world.clone();
    earlier.time_s -= 0.6;
    earlier.vehicles[0].s_m -= 15.0 * 0.6;
    let old = earlier.predictions(6.0);
    let mut a = BehaviorPlanner::new(config.clone());
    let mut b = BehaviorPlanner::new(config);
    let from_fresh = a.step(&input(&world, &fresh, None));
    let from_old = b.step(&input(&world, &old, None));
    assert!((from_fresh.target_speed_mps - from_old.target_speed_mps).abs() < 1e-6, "{from_fresh:?} vs {from_old:?}");
    assert!(from_fresh.target_speed_mps < 20.0);
}

#[test]
fn commits_to_a_lane_change_under_way() {
    // A 3 s lane change: after it starts, the ego is still in its old lane for a while; keeping
    // that lane would turn back, which only safety can justify.
    let mut world = highway(1, 20.0, &[(1, 40.0, 10.0)]);
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    let mut predictions = world.predictions(6.0);
    let mut state = BehaviorState::KeepLane;
    for _ in 0..3 {
        state = planner.step(&input(&world, &predictions, None)).state;
        if matches!(state, BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight) {
            break;
        }
        world.time_s += 1.0;
        predictions = world.predictions(6.0);
    }
    assert!(matches!(state, BehaviorState::LaneChangeLeft | BehaviorState::LaneChangeRight), "{state:?}");
    // One second later the ego has moved a third of a lane but is still in lane 1.
    world.time_s += 1.0;
    let predictions = world.predictions(6.0);
    let mut moving = input(&world, &predictions, None);
    let towards = if state == BehaviorState::LaneChangeLeft { -1.0 } else { 1.0 };
    moving.ego.d_m += towards * 4.0 / 3.0;
    let next = planner.step(&moving);
    assert_eq!(next.state, state, "{:?}", planner.explanation());
    assert!(planner.explanation().abort.is_none());
}

#[test]
fn does_not_brake_into_a_tailgater() {
    // Too close to a leader, with a faster follower that does not react: braking to the desired
    // gap would be rear-ended; the planner brakes only as much as the leader makes necessary.
    let mut world = highway(0, 18.0, &[(0, -11.0, 19.0), (0, 12.0, 19.0)]);
    world.lanes.count = 1;
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    let steps = run(&mut world, &mut planner, 10);
    assert_eq!(collisions(&steps), 0, "{:?}", steps.iter().map(|s| s.decision.target_speed_mps).collect::<Vec<_>>());
}

#[test]
fn no_collision_in_random_lane_traffic() {
    // 2 to 4 lanes, each at its own speed between 8 and 25 m/s, 10 to 80 m spacing, a random
    // goal lane 1200 m ahead: the ego never touches anyone.
    for seed in 1..=60u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let lanes = rng.random_range(2..5usize);
        let mut vehicles = Vec::new();
        let mut speeds = Vec::new();
        for lane in 0..lanes {
            let speed: f64 = rng.random_range(8.0..25.0);
            speeds.push(speed);
            let mut s_m: f64 = rng.random_range(-100.0..-40.0);
            while s_m < 1500.0 {
                if s_m.abs() > 12.0 {
                    vehicles.push((lane, s_m, speed));
                }
                s_m += rng.random_range(10.0..80.0);
            }
        }
        let ego_lane = rng.random_range(0..lanes);
        let mut world = highway(ego_lane, speeds[ego_lane], &vehicles);
        world.lanes.count = lanes;
        world.goal = Some(behavior::Goal { lane: rng.random_range(0..lanes), s_m: 1200.0 });
        let mut planner = BehaviorPlanner::new(PlannerConfig::default());
        for second in 0..100 {
            let step = world.step(&mut planner);
            assert!(step.collided_with.is_empty(), "seed {seed}, {second} s: {step:?}");
            if world.ego.s_m > 1200.0 {
                break;
            }
        }
    }
}

#[test]
fn the_explanation_serialises_for_the_recording() {
    let mut world = highway(1, 20.0, &[(1, 40.0, 10.0)]);
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    world.step(&mut planner);
    let explanation = planner.explanation();
    assert_eq!(explanation.candidates.len(), 3, "keep lane and both prepares from the middle lane");
    let json = serde_json::to_string(explanation).unwrap();
    for key in ["\"candidates\"", "\"terms\"", "\"goal_distance\"", "\"total\"", "\"situation\""] {
        assert!(json.contains(key), "{key} in {json}");
    }
    let back: behavior::Explanation = serde_json::from_str(&json).unwrap();
    assert_eq!(&back, explanation);
}

#[test]
fn leaves_two_slow_lanes_for_a_free_one_two_lanes_over() {
    // Lanes 0 and 1 move at 12 m/s; lane 2 is free. One change (to lane 1) gains nothing, so
    // only the prospect of the lane beyond makes the move worth it.
    let vehicles = [(0, 30.0, 12.0), (1, 45.0, 12.0)];
    let mut world = highway(0, 12.0, &vehicles);
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    let steps = run(&mut world, &mut planner, 40);
    assert_eq!(collisions(&steps), 0);
    assert_eq!(world.ego.lane, 2, "ends in the free lane");
    assert!(world.ego.speed_mps > 20.0, "at speed: {}", world.ego.speed_mps);
}

#[test]
fn a_slower_vehicle_behind_in_the_target_lane_does_not_stop_a_lane_change() {
    // The ego (18 m/s) comes up on a 10 m/s leader; in the target lane a car 15 m behind drives
    // 13 m/s: it falls back, so the change is safe although the speeds differ by 5 m/s.
    let vehicles = [(0, 60.0, 10.0), (1, -15.0, 13.0)];
    let mut world = highway(0, 18.0, &vehicles);
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    let steps = run(&mut world, &mut planner, 20);
    assert_eq!(collisions(&steps), 0);
    let changed = steps.iter().position(|s| s.decision.state == BehaviorState::LaneChangeRight);
    assert!(changed.is_some_and(|t| t < 5), "changed at {changed:?}");
}

#[test]
fn from_standstill_the_decision_names_the_speed_aimed_at() {
    // The rough trajectory's first step only reaches 2 m/s (its acceleration bound); the decision
    // passes on the speed it aims at and leaves the ramp to the trajectory planner. Before, a
    // standing start took 25 s to reach the limit on highway.ron.
    let world = highway(1, 0.0, &[]);
    let predictions = world.predictions(6.0);
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    let decision = planner.step(&input(&world, &predictions, None));
    let desired_mps = PlannerConfig::default().desired_speed_mps.min(world.speed_limit_mps);
    assert!((decision.target_speed_mps - desired_mps).abs() < 1e-9, "{decision:?}");
    // A slow leader ahead still bounds it, and slowing down is still by the first step's speed.
    let world = highway(1, 0.0, &[(0, 25.0, 5.0), (1, 25.0, 5.0), (2, 25.0, 5.0)]);
    let predictions = world.predictions(6.0);
    let decision = BehaviorPlanner::new(PlannerConfig::default()).step(&input(&world, &predictions, None));
    assert!(decision.target_speed_mps < 0.6 * desired_mps, "{decision:?}");
    assert_eq!(decision.follow.map(|f| f.object_id), Some(2), "{decision:?}");
    let world = highway(1, 20.0, &[(0, 30.0, 5.0), (1, 30.0, 5.0), (2, 30.0, 5.0)]);
    let predictions = world.predictions(6.0);
    let decision = BehaviorPlanner::new(PlannerConfig::default()).step(&input(&world, &predictions, None));
    assert!(decision.target_speed_mps < 20.0 && decision.target_speed_mps >= 16.0 - 1e-9, "{decision:?}");
}
