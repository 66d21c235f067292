//! The go/yield rule at a junction: may the ego enter, given the other objects' predicted
//! hypotheses and the footprints it will sweep through the conflict zone?
//!
//! [`decide`] is a pure function of a [`CrossingQuery`] (the ego's timed footprints, a time
//! margin, a yield threshold and how much to inflate the others' boxes) and the prediction
//! stage's [`Predictions`]; it returns a [`CrossingDecision`]. Who builds the query (the junction's
//! lane paths, the ego's speed profile) is the caller's business: today `pipeline`'s intersection
//! world. Read [`decide`] top-down: the window, then one object's conflicting probability, then
//! one hypothesis, then one point.
//!
//! Times are seconds of simulated time (the predicted points' stamps as seconds), lengths metres,
//! map frame. Bad input (non-finite points, probabilities or sizes) never panics: a non-finite
//! point is skipped, a non-finite probability counts for nothing.

use common::geometry::{OrientedBox, Vec2};
use common::messages::{ObjectPrediction, PredictedPoint, Predictions};
use serde::Serialize;

/// What the ego does at the junction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum CrossingDecision {
    /// Enter the junction.
    Go,
    /// Stop at the stop line and wait: an object's conflicting hypotheses are this likely.
    Yield {
        /// The object that makes the ego wait.
        object_id: u32,
        /// Total probability of its hypotheses that occupy the ego's swept path in its window.
        probability: f64,
    },
}

/// One footprint of the ego's swept path and when the ego would occupy it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweptBox {
    /// The footprint.
    pub footprint: OrientedBox,
    /// When the ego starts to overlap it, seconds of simulated time.
    pub enter_s: f64,
    /// When it stops overlapping it, seconds of simulated time.
    pub exit_s: f64,
}

/// The question [`decide`] answers: may the ego, sweeping `swept` (each footprint during its own
/// part of the crossing window), enter?
#[derive(Debug, Clone, Copy)]
pub struct CrossingQuery<'a> {
    /// The ego's footprints along its path through the conflict zone.
    pub swept: &'a [SweptBox],
    /// Added before and after the window, seconds.
    pub margin_s: f64,
    /// Yield when an object's conflicting probability reaches this (a threshold of 0 or less
    /// yields to every object, conflicting or not).
    pub yield_probability: f64,
    /// Added to every side of the other vehicles' boxes, metres.
    pub inflate_m: f64,
}

/// Go or yield: for every predicted object, the total probability of its hypotheses with a point
/// whose box, inflated and oriented along the trajectory, overlaps one of the ego's swept
/// footprints at a time when the ego occupies that footprint (plus and minus the margin). The ego
/// yields to the object with the largest such probability if it reaches `yield_probability`
/// (the first such object on a tie); otherwise it goes. Hypotheses shorter than the window say
/// nothing about its rest (the prediction's horizon must cover it).
///
/// A point with a non-finite position is skipped; a hypothesis with a non-finite probability
/// counts for nothing; no input makes it panic or report a NaN probability.
#[must_use]
pub fn decide(query: &CrossingQuery<'_>, predictions: &Predictions) -> CrossingDecision {
    let window = Window::of(query);
    let mut worst: Option<(u32, f64)> = None;
    for object in &predictions.objects {
        let probability = conflicting_probability(query, window, object);
        if probability >= query.yield_probability && worst.is_none_or(|(_, p)| probability > p) {
            worst = Some((object.object.id, probability));
        }
    }
    match worst {
        Some((object_id, probability)) => CrossingDecision::Yield { object_id, probability },
        None => CrossingDecision::Go,
    }
}

/// The whole crossing window: from the earliest entry to the latest exit over all footprints,
/// widened by the margin on both sides. Points outside it cannot conflict.
#[derive(Debug, Clone, Copy)]
struct Window {
    from_s: f64,
    to_s: f64,
}

impl Window {
    fn of(query: &CrossingQuery<'_>) -> Self {
        let (from_s, to_s) = query
            .swept
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), swept| (a.min(swept.enter_s), b.max(swept.exit_s)));
        Self { from_s: from_s - query.margin_s, to_s: to_s + query.margin_s }
    }

    fn excludes(self, t_s: f64) -> bool {
        t_s < self.from_s || t_s > self.to_s
    }
}

/// An object's box inflated by the query's margin, and the radius of its bounding circle.
#[derive(Debug, Clone, Copy)]
struct InflatedSize {
    length_m: f64,
    width_m: f64,
    reach_m: f64,
}

impl InflatedSize {
    fn of(query: &CrossingQuery<'_>, object: &ObjectPrediction) -> Self {
        let length_m = object.object.length_m + 2.0 * query.inflate_m;
        let width_m = object.object.width_m + 2.0 * query.inflate_m;
        Self { length_m, width_m, reach_m: 0.5 * length_m.hypot(width_m) }
    }
}

/// The total probability of the object's hypotheses that conflict with the ego's swept path,
/// summed in hypothesis order (non-finite probabilities skipped).
fn conflicting_probability(query: &CrossingQuery<'_>, window: Window, object: &ObjectPrediction) -> f64 {
    let size = InflatedSize::of(query, object);
    let velocity_mps = Vec2::new(object.object.vx_mps, object.object.vy_mps);
    let mut probability = 0.0;
    for hypothesis in &object.trajectories {
        let points = &hypothesis.points;
        let conflicting =
            (0..points.len()).any(|k| point_conflicts(query, window, size, Neighbourhood { points, k, velocity_mps }));
        if conflicting && hypothesis.probability.is_finite() {
            probability += hypothesis.probability;
        }
    }
    probability
}

/// Point `k` of a hypothesis, with what orients its box: the neighbouring points, or the object's
/// velocity when the hypothesis has a single point.
#[derive(Debug, Clone, Copy)]
struct Neighbourhood<'a> {
    points: &'a [PredictedPoint],
    k: usize,
    velocity_mps: Vec2,
}

impl Neighbourhood<'_> {
    fn position(&self, k: usize) -> Vec2 {
        Vec2::new(self.points[k].x_m, self.points[k].y_m)
    }

    /// Heading of the segment through point `k` (to the next point, else from the previous one,
    /// else along the velocity); 0 when the segment is shorter than a micrometre or not finite.
    fn heading_rad(&self, here: Vec2) -> f64 {
        let k = self.k;
        let (a, b) = if k + 1 < self.points.len() {
            (here, self.position(k + 1))
        } else if k > 0 {
            (self.position(k - 1), here)
        } else {
            (here, here + self.velocity_mps)
        };
        if a.distance(b) > 1e-6 { (b.y - a.y).atan2(b.x - a.x) } else { 0.0 }
    }
}

/// True when the point lies in the window, is finite, and its inflated box overlaps a footprint
/// that the ego occupies at the point's time (plus and minus the margin).
fn point_conflicts(query: &CrossingQuery<'_>, window: Window, size: InflatedSize, point: Neighbourhood<'_>) -> bool {
    let predicted = &point.points[point.k];
    let t = predicted.stamp.as_secs_f64();
    if window.excludes(t) || !(predicted.x_m.is_finite() && predicted.y_m.is_finite()) {
        return false;
    }
    let here = point.position(point.k);
    let other = OrientedBox::new(here, point.heading_rad(here), size.length_m, size.width_m);
    let margin_s = query.margin_s;
    query.swept.iter().any(|swept| {
        let ego = &swept.footprint;
        let ego_reach = ego.half_length_m.hypot(ego.half_width_m);
        t >= swept.enter_s - margin_s
            && t <= swept.exit_s + margin_s
            && ego.center.distance(here) <= ego_reach + size.reach_m
            && ego.overlaps(&other)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::messages::{Maneuver, PredictedTrajectory, TrackedObject};
    use common::time::Stamp;

    /// A point of a hypothesis at `t_s`.
    fn point(t_s: f64, x_m: f64, y_m: f64) -> PredictedPoint {
        PredictedPoint { stamp: Stamp::from_secs_f64(t_s), x_m, y_m, s_m: 0.0, d_m: 0.0, speed_mps: 10.0, sigma_m: 0.5 }
    }

    /// An object 30 m west of the junction heading east: with `probability_crossing` it crosses
    /// the origin eastwards (at the origin at `at_s`), otherwise it turns away south at x = -25 m.
    fn crossing_object(id: u32, probability_crossing: f64, at_s: f64) -> ObjectPrediction {
        let object = TrackedObject {
            id,
            x_m: -30.0,
            y_m: 0.0,
            vx_mps: 10.0,
            vy_mps: 0.0,
            s_m: 0.0,
            d_m: 0.0,
            length_m: 4.5,
            width_m: 2.0,
        };
        let times_s = (0..60).map(|k| 0.1 * f64::from(k));
        let crossing = times_s.clone().map(|t| point(t, -30.0 + 30.0 * t / at_s, 0.0)).collect();
        let away = times_s.enumerate().map(|(k, t)| point(t, -25.0, -0.5 * k as f64)).collect();
        let hypothesis = |index, probability, points| PredictedTrajectory {
            maneuver: Maneuver::Prototype(index),
            probability,
            points,
        };
        ObjectPrediction {
            object,
            trajectories: vec![
                hypothesis(0, probability_crossing, crossing),
                hypothesis(1, 1.0 - probability_crossing, away),
            ],
        }
    }

    fn predictions(objects: Vec<ObjectPrediction>) -> Predictions {
        Predictions { stamp: Stamp::ZERO, objects, health: Default::default() }
    }

    /// The ego crosses the x axis northwards at x = 0: footprints from y = -5 to 5 m, all
    /// occupied during `window_s`.
    fn northbound(window_s: (f64, f64)) -> Vec<SweptBox> {
        (-5..=5)
            .map(|k| SweptBox {
                footprint: OrientedBox::new(Vec2::new(0.0, f64::from(k)), 1.57, 4.5, 2.0),
                enter_s: window_s.0,
                exit_s: window_s.1,
            })
            .collect()
    }

    fn query(swept: &[SweptBox]) -> CrossingQuery<'_> {
        CrossingQuery { swept, margin_s: 0.5, yield_probability: 0.1, inflate_m: 0.3 }
    }

    fn check(probability_crossing: f64, at_s: f64, window_s: (f64, f64), expected: CrossingDecision) {
        let swept = northbound(window_s);
        let decision = decide(&query(&swept), &predictions(vec![crossing_object(7, probability_crossing, at_s)]));
        assert_eq!(decision, expected, "{probability_crossing} {at_s} {window_s:?}");
    }

    fn yield_to_7(probability: f64) -> CrossingDecision {
        CrossingDecision::Yield { object_id: 7, probability }
    }

    #[test]
    fn a_likely_crossing_inside_the_window_makes_the_ego_yield() {
        // Likely to cross at 3 s, the ego there from 2 to 4 s.
        check(0.9, 3.0, (2.0, 4.0), yield_to_7(0.9));
    }

    #[test]
    fn a_crossing_outside_the_window_lets_the_ego_go() {
        // After the ego has left (window plus margin ends at 1.5 s).
        check(0.9, 3.0, (0.0, 1.0), CrossingDecision::Go);
        // Before the ego arrives (it has passed by 5 s).
        check(0.9, 3.0, (5.0, 6.0), CrossingDecision::Go);
    }

    #[test]
    fn the_threshold_is_reached_at_equality() {
        // 5 % < 10 %: go; at 10 % exactly: yield.
        check(0.05, 3.0, (2.0, 4.0), CrossingDecision::Go);
        check(0.1, 3.0, (2.0, 4.0), yield_to_7(0.1));
    }

    #[test]
    fn only_footprints_occupied_at_the_time_count() {
        // The ego reaches the crossing point (y = 0) only after 6 s, the part of its path south
        // of it from 2 s; the object has crossed by then.
        let timed: Vec<SweptBox> = (-5..=5)
            .map(|k| {
                let y = f64::from(k);
                SweptBox {
                    footprint: OrientedBox::new(Vec2::new(0.0, y), 1.57, 4.5, 2.0),
                    enter_s: 6.0 + 0.5 * y - 0.5,
                    exit_s: 6.0 + 0.5 * y + 0.5,
                }
            })
            .collect();
        let decision = decide(&query(&timed), &predictions(vec![crossing_object(7, 0.9, 3.0)]));
        assert_eq!(decision, CrossingDecision::Go, "it has crossed by the time the ego arrives");
    }

    #[test]
    fn no_predictions_or_no_footprints_let_the_ego_go() {
        let swept = [SweptBox { footprint: OrientedBox::new(Vec2::ZERO, 0.0, 4.5, 2.0), enter_s: 0.0, exit_s: 5.0 }];
        let query_swept = CrossingQuery { swept: &swept, margin_s: 1.0, yield_probability: 0.1, inflate_m: 0.3 };
        assert_eq!(decide(&query_swept, &Predictions::default()), CrossingDecision::Go);
        let nothing_swept = predictions(vec![crossing_object(7, 0.9, 3.0)]);
        assert_eq!(decide(&query(&[]), &nothing_swept), CrossingDecision::Go);
    }

    #[test]
    fn the_ego_yields_to_the_most_likely_conflict() {
        let swept = northbound((2.0, 4.0));
        let objects = vec![crossing_object(3, 0.4, 3.0), crossing_object(7, 0.8, 3.0), crossing_object(9, 0.8, 3.2)];
        assert_eq!(decide(&query(&swept), &predictions(objects)), yield_to_7(0.8), "the first of equals");
    }

    #[test]
    fn non_finite_points_and_probabilities_are_ignored() {
        let swept = northbound((2.0, 4.0));
        let mut object = crossing_object(7, 0.9, 3.0);
        for point in &mut object.trajectories[0].points {
            point.x_m = f64::NAN;
        }
        assert_eq!(decide(&query(&swept), &predictions(vec![object])), CrossingDecision::Go);
        let mut object = crossing_object(7, 0.9, 3.0);
        object.trajectories[0].probability = f64::INFINITY;
        assert_eq!(decide(&query(&swept), &predictions(vec![object])), CrossingDecision::Go);
    }

    #[test]
    fn a_single_point_hypothesis_is_oriented_along_the_velocity() {
        // A 4.5 m by 2 m box at (0, 3.8) heading east (the velocity) clears the ego's footprint at
        // the origin heading north (its top edge at y = 2.25, the object's bottom edge at 2.5);
        // heading north it would reach down to 3.8 - 2.55 = 1.25 m and overlap.
        let swept = [SweptBox { footprint: OrientedBox::new(Vec2::ZERO, 1.57, 4.5, 2.0), enter_s: 0.0, exit_s: 5.0 }];
        let mut object = crossing_object(7, 1.0, 3.0);
        object.trajectories = vec![PredictedTrajectory {
            maneuver: Maneuver::ConstantVelocity,
            probability: 1.0,
            points: vec![point(1.0, 0.0, 3.8)],
        }];
        assert_eq!(decide(&query(&swept), &predictions(vec![object.clone()])), CrossingDecision::Go);
        (object.object.vx_mps, object.object.vy_mps) = (0.0, 10.0);
        assert_eq!(decide(&query(&swept), &predictions(vec![object])), yield_to_7(1.0));
    }
}
