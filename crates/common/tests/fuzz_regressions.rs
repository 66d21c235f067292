//! Inputs the fuzz targets (`fuzz/`, `tools/fuzz.sh`) found, each kept as the bad input it is.

use common::error::DataErrorKind;
use common::frenet::{Closure, FrenetRoad, Lanes};

/// Found by `waypoints`: an `s` of 1e26 m two waypoints after one at 52 m (a typo of a digit run)
/// made the projection table ask for 1e26 samples, an overflow in the sample count.
#[test]
fn a_waypoint_whose_s_runs_far_ahead_of_the_road_is_rejected_on_its_line() {
    let text = "100.37844388 49.99999999999999 52.35987755982988 0.866 0.5\n\
                50.000000000000014 86.60254037844386 104171975511965951023931953 -0.5 0.866\n";
    let error = FrenetRoad::parse_waypoints(text, "map.csv", Closure::Open, Lanes::default()).unwrap_err();
    assert_eq!(error.file, "map.csv");
    assert_eq!(error.line, Some(2));
    let DataErrorKind::Invalid(message) = &error.kind else { panic!("{error}") };
    assert!(message.contains("s must be the distance along the road"), "{message}");
}

/// The other side of the same check: `s` cannot advance less than the straight distance.
#[test]
fn a_waypoint_whose_s_lags_the_straight_distance_is_rejected_on_its_line() {
    let text = "0 0 0 0 1\n10 0 10 0 1\n20 0 15 0 1\n";
    let error = FrenetRoad::parse_waypoints(text, "map.csv", Closure::Open, Lanes::default()).unwrap_err();
    assert_eq!(error.line, Some(3), "{error}");
    assert!(error.to_string().contains("s advances 5 m over a straight distance of 10 m"), "{error}");
}

/// A loop's closing step is checked too (it has no line of its own).
#[test]
fn a_loop_whose_length_leaves_a_long_closing_step_is_rejected() {
    let text = "0 0 0 0 1\n10 0 10 0 1\n10 10 20 0 1\n";
    let closure = Closure::Closed { length_m: Some(1e9) };
    let error = FrenetRoad::parse_waypoints(text, "loop.csv", closure, Lanes::default()).unwrap_err();
    assert_eq!(error.line, None, "{error}");
    assert!(error.to_string().contains("waypoint 3: s advances"), "{error}");
    let fine = FrenetRoad::parse_waypoints(text, "loop.csv", Closure::Closed { length_m: None }, Lanes::default());
    assert!(fine.is_ok(), "the straight closing step is an arc length: {fine:?}");
}
