//! Property tests of the junction's go/yield rule (`behavior::crossing::decide`): adding a
//! hypothesis never turns a yield into a go, predictions outside the crossing window never make
//! the ego yield, bad numbers never panic or give a NaN probability, and the ego yields only to an
//! object whose conflicting probability reaches the threshold.

use behavior::crossing::{CrossingDecision, CrossingQuery, SweptBox, decide};
use common::messages::{Maneuver, ObjectPrediction, PredictedPoint, PredictedTrajectory, Predictions, TrackedObject};
use common::strategies::{finite, oriented_box};
use common::time::Stamp;
use proptest::prelude::*;

/// A footprint within 8 m of the origin, occupied for up to 3 s starting in [-1, 5) s.
fn swept_box() -> impl Strategy<Value = SweptBox> {
    (oriented_box(8.0), finite(-1.0, 5.0), finite(0.0, 3.0)).prop_map(|(footprint, enter_s, occupied_s)| SweptBox {
        footprint,
        enter_s,
        exit_s: enter_s + occupied_s,
    })
}

fn swept_path() -> impl Strategy<Value = Vec<SweptBox>> {
    prop::collection::vec(swept_box(), 1..6)
}

/// Margin, yield threshold (strictly positive: at 0 every object is yielded to) and inflation.
fn query_numbers() -> impl Strategy<Value = (f64, f64, f64)> {
    (finite(0.0, 1.5), 0.01f64..=1.0, finite(0.0, 0.5))
}

fn query(swept: &[SweptBox], (margin_s, yield_probability, inflate_m): (f64, f64, f64)) -> CrossingQuery<'_> {
    CrossingQuery { swept, margin_s, yield_probability, inflate_m }
}

/// A number near the junction, or sometimes NaN or an infinity.
fn rough(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => finite(lo, hi),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
    ]
}

fn point_at(t_s: f64, x_m: f64, y_m: f64) -> PredictedPoint {
    PredictedPoint { stamp: Stamp::from_secs_f64(t_s), x_m, y_m, s_m: 0.0, d_m: 0.0, speed_mps: 0.0, sigma_m: 0.5 }
}

/// A point within 12 m of the origin at a time in [-1, 8) s.
fn point() -> impl Strategy<Value = PredictedPoint> {
    (finite(-1.0, 8.0), finite(-12.0, 12.0), finite(-12.0, 12.0)).prop_map(|(t, x, y)| point_at(t, x, y))
}

/// Like [`point`], with non-finite coordinates now and then.
fn rough_point() -> impl Strategy<Value = PredictedPoint> {
    (finite(-1.0, 8.0), rough(-12.0, 12.0), rough(-12.0, 12.0)).prop_map(|(t, x, y)| point_at(t, x, y))
}

fn hypothesis(
    probability: impl Strategy<Value = f64>,
    point: impl Strategy<Value = PredictedPoint>,
) -> impl Strategy<Value = PredictedTrajectory> {
    (probability, prop::collection::vec(point, 0..8)).prop_map(|(probability, points)| PredictedTrajectory {
        maneuver: Maneuver::ConstantVelocity,
        probability,
        points,
    })
}

fn tracked(id: u32, vx_mps: f64, vy_mps: f64, length_m: f64, width_m: f64) -> TrackedObject {
    TrackedObject { id, x_m: 0.0, y_m: 0.0, vx_mps, vy_mps, s_m: 0.0, d_m: 0.0, length_m, width_m }
}

/// An object with up to four hypotheses of probability in [0, 1] near the junction.
fn object() -> impl Strategy<Value = ObjectPrediction> {
    (0u32..6, finite(-10.0, 10.0), finite(-10.0, 10.0), prop::collection::vec(hypothesis(0.0f64..=1.0, point()), 0..4))
        .prop_map(|(id, vx, vy, trajectories)| ObjectPrediction { object: tracked(id, vx, vy, 4.5, 2.0), trajectories })
}

/// An object whose velocity, size, points and probabilities may be NaN or infinite.
fn rough_object() -> impl Strategy<Value = ObjectPrediction> {
    let sizes = (rough(-10.0, 10.0), rough(-10.0, 10.0), rough(0.5, 6.0), rough(0.5, 3.0));
    let trajectories = prop::collection::vec(hypothesis(rough(-0.5, 1.5), rough_point()), 0..4);
    (0u32..6, sizes, trajectories).prop_map(|(id, (vx, vy, length_m, width_m), trajectories)| ObjectPrediction {
        object: tracked(id, vx, vy, length_m, width_m),
        trajectories,
    })
}

fn predictions(objects: Vec<ObjectPrediction>) -> Predictions {
    Predictions { stamp: Stamp::ZERO, objects, ..Predictions::default() }
}

fn yield_probability_of(decision: CrossingDecision) -> Option<f64> {
    match decision {
        CrossingDecision::Go => None,
        CrossingDecision::Yield { probability, .. } => Some(probability),
    }
}

/// `objects` with `added` inserted at `position` into the hypotheses of the object picked by
/// `index` (one past the last object: a new object with only that hypothesis).
fn with_added(
    mut objects: Vec<ObjectPrediction>,
    added: PredictedTrajectory,
    index: prop::sample::Index,
    position: prop::sample::Index,
) -> Vec<ObjectPrediction> {
    let target = index.index(objects.len() + 1);
    if target == objects.len() {
        objects.push(ObjectPrediction { object: tracked(99, 1.0, 0.0, 4.5, 2.0), trajectories: vec![added] });
    } else {
        let trajectories = &mut objects[target].trajectories;
        trajectories.insert(position.index(trajectories.len() + 1), added);
    }
    objects
}

/// An object whose every point is at least `gap_s` before or after `(from_s, to_s)`.
fn outside_object(id: u32, window_s: (f64, f64), points: &[(bool, f64, f64, f64)]) -> ObjectPrediction {
    let points = points
        .iter()
        .map(|&(before, gap_s, x_m, y_m)| {
            point_at(if before { window_s.0 - gap_s } else { window_s.1 + gap_s }, x_m, y_m)
        })
        .collect();
    let trajectories = vec![PredictedTrajectory { maneuver: Maneuver::ConstantVelocity, probability: 1.0, points }];
    ObjectPrediction { object: tracked(id, 5.0, 0.0, 4.5, 2.0), trajectories }
}

/// The crossing window widened by the margin: earliest entry to latest exit, plus and minus.
fn window_s(swept: &[SweptBox], margin_s: f64) -> (f64, f64) {
    let from_s = swept.iter().map(|swept| swept.enter_s).fold(f64::INFINITY, f64::min);
    let to_s = swept.iter().map(|swept| swept.exit_s).fold(f64::NEG_INFINITY, f64::max);
    (from_s - margin_s, to_s + margin_s)
}

/// Points outside the window: (before it?, by how much in s, x, y), anywhere near the ego.
fn outside_points() -> impl Strategy<Value = Vec<(bool, f64, f64, f64)>> {
    prop::collection::vec((any::<bool>(), finite(0.01, 5.0), finite(-12.0, 12.0), finite(-12.0, 12.0)), 1..8)
}

proptest! {
    #[test]
    fn adding_a_hypothesis_never_turns_a_yield_into_a_go(
        swept in swept_path(),
        numbers in query_numbers(),
        objects in prop::collection::vec(object(), 0..4),
        added in hypothesis(prop_oneof![4 => 0.0f64..=1.0, 1 => Just(f64::NAN), 1 => Just(f64::INFINITY)], point()),
        index in any::<prop::sample::Index>(),
        position in any::<prop::sample::Index>(),
    ) {
        let query = query(&swept, numbers);
        let before = decide(&query, &predictions(objects.clone()));
        let after = decide(&query, &predictions(with_added(objects, added, index, position)));
        if let Some(probability_before) = yield_probability_of(before) {
            let probability_after = yield_probability_of(after);
            prop_assert!(probability_after.is_some_and(|p| p >= probability_before), "{before:?} -> {after:?}");
        }
    }

    #[test]
    fn predictions_outside_the_window_never_make_the_ego_yield(
        swept in swept_path(),
        numbers in query_numbers(),
        outside in prop::collection::vec(outside_points(), 1..4),
        others in prop::collection::vec(object(), 0..4),
    ) {
        let query = query(&swept, numbers);
        let window = window_s(&swept, numbers.0);
        let outside: Vec<ObjectPrediction> =
            outside.iter().enumerate().map(|(i, points)| outside_object(50 + i as u32, window, points)).collect();
        prop_assert_eq!(decide(&query, &predictions(outside.clone())), CrossingDecision::Go);
        let without = decide(&query, &predictions(others.clone()));
        let with = decide(&query, &predictions([others, outside].concat()));
        prop_assert_eq!(with, without);
    }

    #[test]
    fn non_finite_input_never_panics_or_gives_a_nan_probability(
        swept in swept_path(),
        numbers in query_numbers(),
        objects in prop::collection::vec(rough_object(), 0..5),
    ) {
        let decision = decide(&query(&swept, numbers), &predictions(objects));
        prop_assert!(yield_probability_of(decision).is_none_or(|p| !p.is_nan()), "{decision:?}");
    }

    #[test]
    fn the_ego_yields_only_to_a_present_object_that_reaches_the_threshold(
        swept in swept_path(),
        numbers in query_numbers(),
        objects in prop::collection::vec(object(), 0..5),
    ) {
        let query = query(&swept, numbers);
        let predictions = predictions(objects);
        if let CrossingDecision::Yield { object_id, probability } = decide(&query, &predictions) {
            prop_assert!(probability >= query.yield_probability, "{probability} < {}", query.yield_probability);
            prop_assert!(predictions.objects.iter().any(|object| object.object.id == object_id));
        }
    }
}
