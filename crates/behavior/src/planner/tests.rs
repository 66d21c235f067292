//! Unit tests of the planner's internals: the successor table and the road arithmetic (the
//! planner's behaviour is tested through its public API in `crates/behavior/tests`).

use super::road::{footprint_mask, s_delta};
use super::states::{is_legal_transition, successor_states};
use common::frenet::Lanes;
use common::messages::BehaviorState::*;

#[test]
fn successors_follow_the_lesson_and_stay_on_the_road() {
    let lanes = Lanes { count: 3, width_m: 4.0 };
    assert_eq!(
        successor_states(KeepLane, 1, lanes, false),
        vec![KeepLane, PrepareLaneChangeLeft, PrepareLaneChangeRight]
    );
    assert_eq!(successor_states(KeepLane, 0, lanes, false), vec![KeepLane, PrepareLaneChangeRight]);
    assert_eq!(successor_states(KeepLane, 2, lanes, false), vec![KeepLane, PrepareLaneChangeLeft]);
    assert_eq!(
        successor_states(PrepareLaneChangeLeft, 1, lanes, false),
        vec![KeepLane, PrepareLaneChangeLeft, LaneChangeLeft]
    );
    assert_eq!(successor_states(PrepareLaneChangeLeft, 0, lanes, false), vec![KeepLane]);
    assert_eq!(successor_states(LaneChangeRight, 2, lanes, false), vec![KeepLane, LaneChangeRight]);
    assert_eq!(successor_states(LaneChangeRight, 2, lanes, true), vec![KeepLane]);
    let one = Lanes { count: 1, width_m: 4.0 };
    assert_eq!(successor_states(KeepLane, 0, one, false), vec![KeepLane]);
    for previous in [KeepLane, PrepareLaneChangeLeft, PrepareLaneChangeRight, LaneChangeLeft, LaneChangeRight] {
        for lane in 0..3 {
            for next in successor_states(previous, lane, lanes, false) {
                assert!(is_legal_transition(previous, next), "{previous:?} -> {next:?}");
            }
        }
    }
    assert!(!is_legal_transition(KeepLane, LaneChangeLeft));
}

#[test]
fn footprints_and_wrapping() {
    let lanes = Lanes { count: 3, width_m: 4.0 };
    assert_eq!(footprint_mask(6.0, 1.0, lanes), 0b010);
    assert_eq!(footprint_mask(8.0, 1.0, lanes), 0b110);
    assert_eq!(footprint_mask(-5.0, 1.0, lanes), 0);
    assert_eq!(footprint_mask(f64::NAN, 1.0, lanes), 0);
    assert_eq!(s_delta(990.0, 10.0, Some(1000.0)), 20.0);
    assert_eq!(s_delta(10.0, 990.0, Some(1000.0)), -20.0);
    assert_eq!(s_delta(10.0, 990.0, None), 980.0);
}

/// Regression (stopped-vehicle seed 111): the planner refused both pull-outs and behavior held
/// `LaneChange*` for the rest of the run. A lane change standing in its lane for
/// `REFUSED_AFTER_S` is refused, and its side rests while the other is tried.
#[test]
fn a_lane_change_standing_in_its_lane_is_refused_and_its_side_rests() {
    use super::frame::CheckedInput;
    use super::states::{
        REFUSED_AFTER_S, REFUSED_SIDE_REST_S, Side, refused_change, rest_refused_side, standing_since,
    };
    use common::messages::EgoState;
    use common::time::Stamp;
    let lanes = Lanes { count: 3, width_m: 4.0 };
    let at = |t_s: f64, speed_mps: f64, d_m: f64| CheckedInput {
        stamp: Stamp::from_secs_f64(t_s),
        lanes,
        loop_length_m: None,
        ego: EgoState { speed_mps, d_m, ..EgoState::default() },
        ego_lane: 1,
        speed_limit_mps: 22.35,
        goal: None,
        prediction_age_s: 0.0,
        stale: false,
    };
    let mut since = None;
    for tick in 0..=8 {
        let t_s = 10.0 + 0.5 * f64::from(tick);
        since = standing_since(&at(t_s, 0.0, 6.0), LaneChangeRight, since);
        let refused = refused_change(&at(t_s, 0.0, 6.0), since);
        assert_eq!(refused.is_some(), t_s - 10.0 >= REFUSED_AFTER_S, "{t_s}: {refused:?}");
    }
    // Rolling, moving out of the lane, or keeping the lane is no refusal.
    assert_eq!(standing_since(&at(20.0, 1.0, 6.0), LaneChangeRight, since), None);
    assert_eq!(standing_since(&at(20.0, 0.0, 7.0), LaneChangeRight, since), None);
    assert_eq!(standing_since(&at(20.0, 0.0, 6.0), KeepLane, since), None);
    // The refused side is not prepared again for a while; the other side is.
    let refused = Some((Side::Right, Stamp::from_secs_f64(14.0)));
    let mut successors = successor_states(KeepLane, 1, lanes, false);
    rest_refused_side(&mut successors, refused, Stamp::from_secs_f64(15.0));
    assert_eq!(successors, vec![KeepLane, PrepareLaneChangeLeft]);
    let mut later = successor_states(KeepLane, 1, lanes, false);
    rest_refused_side(&mut later, refused, Stamp::from_secs_f64(14.0 + REFUSED_SIDE_REST_S));
    assert_eq!(later.len(), 3);
}

#[test]
fn past_the_point_of_no_return_only_a_clearly_safer_turn_back_stops_a_lane_change() {
    use super::states::{TURN_BACK_MARGIN, carries_on};
    use crate::cost::CostTerms;
    let with = |buffer: f64, time_to_collision: f64| CostTerms { buffer, time_to_collision, ..CostTerms::splat(0.0) };
    // Cut-in seed 72: the same close leader for both, a flicker of time-to-collision on the change.
    let keep = with(0.3174, 0.0);
    assert!(carries_on(&with(0.3174, 0.0787), true, Some(&keep)));
    // A risk only the change has, well above the flicker: turn back.
    assert!(!carries_on(&with(0.3174, TURN_BACK_MARGIN + 0.1), true, Some(&keep)));
    // Before the point of no return any safety cost may stop it; a safe change always carries on.
    assert!(!carries_on(&with(0.3174, 0.0787), false, Some(&keep)));
    assert!(carries_on(&CostTerms::splat(0.0), false, Some(&keep)));
}

/// Highway-dense seed 787: a change given up 1.5 m from the line while moving towards it at
/// 0.8 m/s overshot over the line while turning back, and was prepared and taken up again from
/// there, straddling the line for 3.0 s. A prepared change does not start while the body straddles
/// a line at speed; in the lane, or at walking speed, it does.
#[test]
fn a_prepared_change_waits_until_the_body_is_back_inside_its_lane() {
    use super::frame::CheckedInput;
    use super::states::{STRADDLE_HOLD_MIN_SPEED_MPS, hold_change_while_straddling};
    use crate::config::PlannerConfig;
    use common::messages::EgoState;
    use common::time::Stamp;
    let config = PlannerConfig::default();
    let lanes = Lanes { count: 3, width_m: 4.0 };
    let at = |speed_mps: f64, d_m: f64| CheckedInput {
        stamp: Stamp::from_secs_f64(10.0),
        lanes,
        loop_length_m: None,
        ego: EgoState { speed_mps, d_m, ..EgoState::default() },
        ego_lane: 0,
        speed_limit_mps: 22.35,
        goal: None,
        prediction_age_s: 0.0,
        stale: false,
    };
    let held = |previous, speed_mps: f64, d_m: f64| {
        let mut successors = successor_states(previous, 0, lanes, false);
        hold_change_while_straddling(&mut successors, &config, &at(speed_mps, d_m), previous);
        successors
    };
    // Lane 0's centre is at 2 m and its line at 4 m: a 2 m wide car straddles it beyond 3 m.
    assert_eq!(held(PrepareLaneChangeRight, 13.0, 3.5), vec![KeepLane, PrepareLaneChangeRight]);
    assert_eq!(held(PrepareLaneChangeRight, 13.0, 2.9), vec![KeepLane, PrepareLaneChangeRight, LaneChangeRight]);
    let slow_mps = 0.5 * STRADDLE_HOLD_MIN_SPEED_MPS;
    assert_eq!(held(PrepareLaneChangeRight, slow_mps, 3.5), vec![KeepLane, PrepareLaneChangeRight, LaneChangeRight]);
    // A lane change under way is not held back (carrying it on is `carries_on`'s business).
    assert_eq!(held(LaneChangeRight, 13.0, 3.5), vec![KeepLane, LaneChangeRight]);
}
