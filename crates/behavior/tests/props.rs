//! Property tests: the chosen state is always a legal successor, every cost is in [0, 1],
//! decisions are finite for any finite input, and stale predictions never leave the road.

use behavior::{BehaviorInput, BehaviorPlanner, Goal, PlannerConfig, is_legal_transition};
use common::frenet::Lanes;
use common::messages::{
    BehaviorState, EgoState, Maneuver, ObjectPrediction, PredictedPoint, PredictedTrajectory, Predictions,
    TrackedObject,
};
use common::strategies::finite;
use common::time::{Duration, Stamp};
use proptest::prelude::*;

/// One object near the ego: (lane offset in d, s offset, speed, lateral drift per second).
fn object() -> impl Strategy<Value = (f64, f64, f64, f64)> {
    (finite(-1.0, 17.0), finite(-120.0, 120.0), finite(0.0, 40.0), finite(-1.5, 1.5))
}

fn predictions(stamp: Stamp, ego_s_m: f64, objects: &[(f64, f64, f64, f64)]) -> Predictions {
    let objects = objects
        .iter()
        .enumerate()
        .map(|(i, (d_m, ds_m, speed, drift))| {
            let s_m = ego_s_m + ds_m;
            let object = TrackedObject {
                id: i as u32,
                x_m: s_m,
                y_m: -d_m,
                vx_mps: *speed,
                vy_mps: -drift,
                s_m,
                d_m: *d_m,
                length_m: 4.5,
                width_m: 2.0,
            };
            let points = (0..=6)
                .map(|k| {
                    let t = f64::from(k);
                    PredictedPoint {
                        stamp: stamp + Duration::from_secs_f64(t),
                        x_m: s_m + speed * t,
                        y_m: -(d_m + drift * t),
                        s_m: s_m + speed * t,
                        d_m: d_m + drift * t,
                        speed_mps: *speed,
                        sigma_m: 0.5 * t,
                    }
                })
                .collect();
            let trajectory = PredictedTrajectory { maneuver: Maneuver::KeepLane, probability: 1.0, points };
            ObjectPrediction { object, trajectories: vec![trajectory] }
        })
        .collect();
    Predictions { stamp, objects, ..Predictions::default() }
}

fn ego(stamp: Stamp, s_m: f64, d_m: f64, speed_mps: f64, accel_mps2: f64) -> EgoState {
    EgoState { stamp, s_m, d_m, speed_mps, accel_mps2, s_dot_mps: speed_mps, ..EgoState::default() }
}

/// A scenario: lanes, ego (s, d, speed, accel), objects, speed limit, optional goal.
#[derive(Debug, Clone)]
struct Scenario {
    lanes: usize,
    ego_s_m: f64,
    ego_d_m: f64,
    ego_speed_mps: f64,
    ego_accel_mps2: f64,
    objects: Vec<(f64, f64, f64, f64)>,
    limit_mps: f64,
    goal: Option<(usize, f64)>,
    closed: bool,
}

fn scenario() -> impl Strategy<Value = Scenario> {
    (
        1usize..5,
        finite(0.0, 2000.0),
        finite(0.0, 1.0),
        finite(0.0, 35.0),
        finite(-5.0, 3.0),
        proptest::collection::vec(object(), 0..24),
        finite(0.0, 40.0),
        proptest::option::of((0usize..5, finite(0.0, 3000.0))),
        any::<bool>(),
    )
        .prop_map(
            |(lanes, ego_s_m, d_fraction, ego_speed_mps, ego_accel_mps2, objects, limit_mps, goal, closed)| Scenario {
                lanes,
                ego_s_m,
                ego_d_m: d_fraction * 4.0 * lanes as f64,
                ego_speed_mps,
                ego_accel_mps2,
                objects,
                limit_mps,
                goal,
                closed,
            },
        )
}

/// Runs `steps` decisions one second apart on a scenario whose traffic is frozen in time.
fn run(scenario: &Scenario, steps: usize, prediction_age_s: f64) -> Vec<BehaviorState> {
    let lanes = Lanes { count: scenario.lanes, width_m: 4.0 };
    let mut planner = BehaviorPlanner::new(PlannerConfig::default());
    let mut out = Vec::new();
    for k in 0..steps {
        let now = Stamp::from_secs_f64(100.0 + k as f64);
        let prediction_stamp = now + Duration::from_secs_f64(-prediction_age_s);
        let predictions = predictions(prediction_stamp, scenario.ego_s_m, &scenario.objects);
        let previous = planner.state();
        let input = BehaviorInput {
            stamp: now,
            ego: ego(now, scenario.ego_s_m, scenario.ego_d_m, scenario.ego_speed_mps, scenario.ego_accel_mps2),
            predictions: &predictions,
            lanes,
            closed_road_length_m: scenario.closed.then_some(2500.0),
            speed_limit_mps: scenario.limit_mps,
            goal: scenario.goal.map(|(lane, s_m)| Goal { lane, s_m }),
        };
        let decision = planner.step(&input);
        assert!(is_legal_transition(previous, decision.state), "{previous:?} -> {:?}", decision.state);
        assert!(decision.target_lane < scenario.lanes, "{decision:?}");
        assert!(decision.target_speed_mps.is_finite() && decision.target_speed_mps >= 0.0, "{decision:?}");
        assert!(decision.horizon_s.is_finite());
        assert!(decision.follow.is_none_or(|f| f.gap_m.is_finite()));
        out.push(decision.state);
        let explanation = planner.explanation();
        for candidate in &explanation.candidates {
            for (name, value) in candidate.terms.named() {
                assert!((0.0..=1.0).contains(&value), "{name} = {value} for {:?}", candidate.state);
            }
            assert!(candidate.total.is_finite() && candidate.total >= 0.0);
            assert!(candidate.target_speed_mps.is_finite());
            assert!(candidate.intended_lane < scenario.lanes && candidate.final_lane < scenario.lanes);
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    /// The chosen state is a legal successor, costs are in [0, 1] and decisions finite.
    #[test]
    fn decisions_are_legal_bounded_and_finite(scenario in scenario()) {
        run(&scenario, 6, 0.0);
    }

    /// Predictions of any age, also from the future, never produce a decision off the road.
    #[test]
    fn stale_predictions_never_leave_the_road(scenario in scenario(), age_s in prop_oneof![
        finite(0.0, 2.0), finite(2.0, 1.0e4), finite(-10.0, 0.0), Just(1.0e9)]) {
        let states = run(&scenario, 3, age_s);
        if age_s.abs() > PlannerConfig::default().max_prediction_age_s {
            prop_assert!(states.iter().all(|state| *state == BehaviorState::KeepLane));
        }
    }
}
