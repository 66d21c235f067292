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
