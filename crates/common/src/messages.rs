//! The messages that cross stage boundaries: pose estimates, object lists, predictions, behavior
//! decisions and trajectories. Every message carries the [`Stamp`] of the data it describes.
//!
//! Producers and consumers (see ARCHITECTURE.md, "Data flow"): localization -> [`PoseEstimate`];
//! world sensors -> [`ObjectList`]; prediction -> [`Predictions`]; behavior -> [`BehaviorDecision`];
//! trajectory -> [`Trajectory`].

use crate::geometry::Pose2;
use crate::time::Stamp;
use crate::units::angle_diff;
use serde::{Deserialize, Serialize};

/// Whether a stage's output can be trusted.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Health {
    /// Working as designed.
    #[default]
    Nominal,
    /// Working, but with a documented fallback; the reason says which.
    Degraded {
        /// Human-readable reason, e.g. "all particle weights underflowed; reinitialised".
        reason: String,
    },
}

impl Health {
    /// A degraded health with a reason.
    pub fn degraded(reason: impl Into<String>) -> Self {
        Self::Degraded { reason: reason.into() }
    }

    /// True when nominal.
    #[must_use]
    pub fn is_nominal(&self) -> bool {
        matches!(self, Self::Nominal)
    }
}

/// Where the vehicle is, with uncertainty.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseEstimate {
    /// Time the estimate refers to.
    pub stamp: Stamp,
    /// Estimated pose of the vehicle in the map frame.
    pub pose: Pose2,
    /// Covariance of (x, y, heading), m^2 / m rad / rad^2.
    pub covariance: [[f64; 3]; 3],
    /// Whether the estimate is trustworthy.
    pub health: Health,
}

/// One object from the sensor-fusion object list.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackedObject {
    /// Stable identifier while the object is tracked.
    pub id: u32,
    /// Map-frame x, metres.
    pub x_m: f64,
    /// Map-frame y, metres.
    pub y_m: f64,
    /// Map-frame velocity x, m/s.
    pub vx_mps: f64,
    /// Map-frame velocity y, m/s.
    pub vy_mps: f64,
    /// Frenet s, metres.
    pub s_m: f64,
    /// Frenet d (right of the reference line), metres.
    pub d_m: f64,
    /// Length of the object's box, metres.
    pub length_m: f64,
    /// Width of the object's box, metres.
    pub width_m: f64,
}

impl TrackedObject {
    /// Ground speed, m/s.
    #[must_use]
    pub fn speed_mps(&self) -> f64 {
        self.vx_mps.hypot(self.vy_mps)
    }

    /// True when every numeric field is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        [self.x_m, self.y_m, self.vx_mps, self.vy_mps, self.s_m, self.d_m, self.length_m, self.width_m]
            .iter()
            .all(|v| v.is_finite())
    }
}

/// The object list at one instant.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ObjectList {
    /// Time of the measurement.
    pub stamp: Stamp,
    /// The objects seen.
    pub objects: Vec<TrackedObject>,
}

/// What an object is predicted to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Maneuver {
    /// Keep its lane at roughly constant speed.
    KeepLane,
    /// Change to the lane on its left.
    LaneChangeLeft,
    /// Change to the lane on its right.
    LaneChangeRight,
    /// Slow down or stop.
    Stop,
    /// Constant velocity with no lane semantics (fallback, off-road objects).
    ConstantVelocity,
    /// A learned prototype path (data-driven prediction), by cluster index.
    Prototype(u32),
}

/// One point of a predicted trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PredictedPoint {
    /// Time of the point.
    pub stamp: Stamp,
    /// Map-frame x, metres.
    pub x_m: f64,
    /// Map-frame y, metres.
    pub y_m: f64,
    /// Frenet s, metres.
    pub s_m: f64,
    /// Frenet d, metres.
    pub d_m: f64,
    /// Speed along the road, m/s.
    pub speed_mps: f64,
    /// One-sigma position uncertainty, metres (grows with the horizon).
    pub sigma_m: f64,
}

/// One hypothesis for an object's future.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PredictedTrajectory {
    /// The maneuver this trajectory follows.
    pub maneuver: Maneuver,
    /// Probability of this hypothesis; an object's probabilities sum to 1.
    pub probability: f64,
    /// Points at a fixed time step from the prediction's stamp.
    pub points: Vec<PredictedPoint>,
}

/// All hypotheses for one object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectPrediction {
    /// The object's state when predicted.
    pub object: TrackedObject,
    /// Its possible futures; probabilities sum to 1.
    pub trajectories: Vec<PredictedTrajectory>,
}

/// The prediction stage's output.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Predictions {
    /// Stamp of the object list the prediction was made from.
    pub stamp: Stamp,
    /// One entry per object.
    pub objects: Vec<ObjectPrediction>,
    /// Whether the prediction is trustworthy.
    pub health: Health,
}

/// The behavior finite-state machine's states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum BehaviorState {
    /// Stay in the current lane, following the leader if any.
    #[default]
    KeepLane,
    /// Match the speed of the gap in the left lane, turn signal on.
    PrepareLaneChangeLeft,
    /// Match the speed of the gap in the right lane, turn signal on.
    PrepareLaneChangeRight,
    /// Move into the left lane.
    LaneChangeLeft,
    /// Move into the right lane.
    LaneChangeRight,
}

/// The turn signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum TurnSignal {
    /// Off.
    #[default]
    Off,
    /// Left indicator.
    Left,
    /// Right indicator.
    Right,
}

/// What a vehicle does at a junction: the one name for a junction manoeuvre across the crates
/// (the simulated junction's routes, the synthetic intersection traffic the clustering predictor
/// learns from). The grid lesson's steering choice is `trajectory::dynamic_programming::GridTurn`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum JunctionTurn {
    /// Turn left (crossing the oncoming lane).
    Left,
    /// Go straight through.
    Straight,
    /// Turn right.
    Right,
}

impl JunctionTurn {
    /// The three manoeuvres, left to right.
    pub const ALL: [JunctionTurn; 3] = [JunctionTurn::Left, JunctionTurn::Straight, JunctionTurn::Right];

    /// The manoeuvre's lower-case name: `left`, `straight` or `right`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            JunctionTurn::Left => "left",
            JunctionTurn::Straight => "straight",
            JunctionTurn::Right => "right",
        }
    }
}

/// The vehicle to follow and the gap to keep to it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FollowTarget {
    /// The object's id.
    pub object_id: u32,
    /// The bumper-to-bumper gap to keep, metres.
    pub gap_m: f64,
}

/// What the behavior planner asks the trajectory planner to do.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BehaviorDecision {
    /// Time of the decision (the ego state it was made from).
    pub stamp: Stamp,
    /// The chosen state.
    pub state: BehaviorState,
    /// The lane the trajectory should end in.
    pub target_lane: usize,
    /// The speed to aim for, m/s.
    pub target_speed_mps: f64,
    /// The vehicle to follow, if any.
    pub follow: Option<FollowTarget>,
    /// How far ahead the decision looks, seconds.
    pub horizon_s: f64,
    /// The turn signal to show.
    pub turn_signal: TurnSignal,
    /// Whether the decision was made on trustworthy inputs.
    pub health: Health,
}

/// The ego vehicle's kinematic state, in the map frame and in Frenet coordinates, as behavior and
/// trajectory planning consume it (from localization, or the end of the previous plan).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EgoState {
    /// Time of the state.
    pub stamp: Stamp,
    /// Pose in the map frame.
    pub pose: Pose2,
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Longitudinal acceleration, m/s^2.
    pub accel_mps2: f64,
    /// Frenet s, metres.
    pub s_m: f64,
    /// ds/dt, m/s.
    pub s_dot_mps: f64,
    /// d^2s/dt^2, m/s^2.
    pub s_ddot_mps2: f64,
    /// Frenet d, metres (right of the reference line).
    pub d_m: f64,
    /// dd/dt, m/s.
    pub d_dot_mps: f64,
    /// d^2d/dt^2, m/s^2.
    pub d_ddot_mps2: f64,
}

/// One point of a planned trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryPoint {
    /// When the vehicle should be here.
    pub stamp: Stamp,
    /// Map-frame x, metres.
    pub x_m: f64,
    /// Map-frame y, metres.
    pub y_m: f64,
    /// Heading, radians.
    pub heading_rad: f64,
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Longitudinal acceleration, m/s^2.
    pub accel_mps2: f64,
    /// Path curvature, 1/m (positive turns left).
    pub curvature_1pm: f64,
}

impl TrajectoryPoint {
    /// The pose part of the point.
    #[must_use]
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.x_m, self.y_m, self.heading_rad)
    }
}

/// A planned trajectory.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Trajectory {
    /// Time the plan was made.
    pub stamp: Stamp,
    /// Points in time order, usually every 0.02 s.
    pub points: Vec<TrajectoryPoint>,
    /// Whether the plan meets every hard limit (degraded: the best of infeasible candidates).
    pub health: Health,
}

impl Trajectory {
    /// The point the trajectory prescribes at `time`, every field interpolated linearly between
    /// the neighbouring points (the heading along the shorter way round, not wrapped); `None`
    /// when the time is outside it.
    #[must_use]
    pub fn point_at(&self, time: Stamp) -> Option<TrajectoryPoint> {
        let points = &self.points;
        let after = points.partition_point(|p| p.stamp < time);
        let upper = *points.get(after)?;
        if upper.stamp == time {
            return Some(upper);
        }
        let lower = *points.get(after.checked_sub(1)?)?;
        let span_s = upper.stamp.since(lower.stamp).as_secs_f64();
        let fraction = if span_s > 0.0 { time.since(lower.stamp).as_secs_f64() / span_s } else { 1.0 };
        let lerp = |a: f64, b: f64| a + (b - a) * fraction;
        Some(TrajectoryPoint {
            stamp: time,
            x_m: lerp(lower.x_m, upper.x_m),
            y_m: lerp(lower.y_m, upper.y_m),
            heading_rad: lower.heading_rad + angle_diff(upper.heading_rad, lower.heading_rad) * fraction,
            speed_mps: lerp(lower.speed_mps, upper.speed_mps),
            accel_mps2: lerp(lower.accel_mps2, upper.accel_mps2),
            curvature_1pm: lerp(lower.curvature_1pm, upper.curvature_1pm),
        })
    }

    /// The pose and speed the trajectory prescribes at `time` ([`Self::point_at`]); `None` when
    /// the time is outside it.
    #[must_use]
    pub fn sample_at(&self, time: Stamp) -> Option<(Pose2, f64)> {
        self.point_at(time).map(|point| (point.pose(), point.speed_mps))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_round_trip_through_ron() {
        let decision = BehaviorDecision {
            stamp: Stamp::from_nanos(20_000_000),
            state: BehaviorState::PrepareLaneChangeLeft,
            target_lane: 0,
            target_speed_mps: 20.0,
            follow: Some(FollowTarget { object_id: 7, gap_m: 30.0 }),
            horizon_s: 5.0,
            turn_signal: TurnSignal::Left,
            health: Health::degraded("prediction is 1.2 s old"),
        };
        let text = ron::to_string(&decision).unwrap();
        let back: BehaviorDecision = ron::from_str(&text).unwrap();
        assert_eq!(back, decision);
        let json = serde_json::to_string(&decision).unwrap();
        assert!(json.contains("\"stamp\":20000000"), "{json}");
    }
}
