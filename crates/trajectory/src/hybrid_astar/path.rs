//! Hybrid A*'s request and result types: the [`Goal`], the sampled [`HybridPath`] with its
//! driving [`Direction`]s (stamped for the pipeline by [`HybridPath::to_trajectory`]), the
//! [`HybridPlan`], and [`is_single_primitive`], the property every planned step has.
//!
//! Read next: `planner.rs`.

use common::geometry::{Pose2, Vec2};
use common::messages::{Health, Trajectory, TrajectoryPoint};
use common::motion::arc;
use common::time::{Duration, Stamp};
use common::units::angle_diff;
use serde::{Deserialize, Serialize};

/// The goal: a position and, optionally, a heading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Goal {
    /// Rear-axle position to reach, metres.
    pub position: Vec2,
    /// Heading to arrive with, radians; `None` accepts any heading.
    pub heading_rad: Option<f64>,
}

impl Goal {
    /// A goal pose.
    #[must_use]
    pub fn pose(pose: Pose2) -> Self {
        Self { position: pose.position(), heading_rad: Some(pose.heading_rad) }
    }

    /// A goal position with any heading.
    #[must_use]
    pub fn position(x_m: f64, y_m: f64) -> Self {
        Self { position: Vec2::new(x_m, y_m), heading_rad: None }
    }
}

/// Driving direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Direction {
    /// Driving forward.
    Forward,
    /// Driving in reverse.
    Reverse,
}

impl Direction {
    /// +1 forward, -1 in reverse.
    #[must_use]
    pub fn sign(self) -> f64 {
        match self {
            Direction::Forward => 1.0,
            Direction::Reverse => -1.0,
        }
    }

    pub(super) fn of_length(length_m: f64) -> Self {
        if length_m < 0.0 { Direction::Reverse } else { Direction::Forward }
    }
}

/// One pose of a planned path.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PathPose {
    /// Rear-axle pose.
    pub pose: Pose2,
    /// Direction driven to reach this pose (for the first pose: the direction of the first move).
    pub direction: Direction,
    /// Curvature of the piece that reached this pose, 1/m (positive turns left).
    pub curvature_1pm: f64,
}

/// A planned path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HybridPath {
    /// Poses from the start to the goal, at most `sample_step_m` apart.
    pub poses: Vec<PathPose>,
    /// Driven length, metres.
    pub length_m: f64,
    /// Search cost of the path (distance plus penalties).
    pub cost: f64,
    /// How many leading poses were planned with the footprint shrunk by
    /// [`HybridAStarConfig::start_slack_m`](super::HybridAStarConfig::start_slack_m): the way out
    /// of a start that overlapped an obstacle by less than the slack (0 for a free start).
    #[serde(default)]
    pub escape_poses: usize,
}

impl HybridPath {
    /// Number of changes of driving direction.
    #[must_use]
    pub fn direction_switches(&self) -> usize {
        self.poses.windows(2).filter(|w| w[0].direction != w[1].direction).count()
    }

    /// The path as trajectory points at a constant `speed_mps` (negative in reverse), stamped
    /// from `start` by the distance driven. A non-positive or non-finite speed is replaced by
    /// 1 m/s and reported as degraded health.
    #[must_use]
    pub fn to_trajectory(&self, start: Stamp, speed_mps: f64) -> Trajectory {
        let (speed_mps, health) = if speed_mps.is_finite() && speed_mps > 0.0 {
            (speed_mps, Health::Nominal)
        } else {
            (1.0, Health::degraded(format!("speed {speed_mps} m/s is not positive; used 1 m/s")))
        };
        let mut distance_m = 0.0;
        let mut points = Vec::with_capacity(self.poses.len());
        for (i, p) in self.poses.iter().enumerate() {
            if i > 0 {
                distance_m += p.pose.position().distance(self.poses[i - 1].pose.position());
            }
            let direction = self.poses.get(i + 1).map_or(p.direction, |next| next.direction);
            points.push(TrajectoryPoint {
                stamp: start + Duration::from_secs_f64(distance_m / speed_mps),
                x_m: p.pose.x_m,
                y_m: p.pose.y_m,
                heading_rad: p.pose.heading_rad,
                speed_mps: direction.sign() * speed_mps,
                accel_mps2: 0.0,
                curvature_1pm: self.poses.get(i + 1).map_or(p.curvature_1pm, |next| next.curvature_1pm),
            });
        }
        Trajectory { stamp: start, points, health }
    }
}

/// The result of one plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HybridPlan {
    /// The path, or `None` when the search found none (goal unreachable or expansion limit).
    pub path: Option<HybridPath>,
    /// Nodes expanded.
    pub expansions: usize,
}

/// True when `to` is reached from `from` by one constant-curvature piece with |curvature| at most
/// `max_curvature_1pm` (plus a small tolerance) and length at most `max_length_m`, in either
/// direction. This is the "one primitive" property the tests check on every planned path.
#[must_use]
pub fn is_single_primitive(from: &Pose2, to: &Pose2, max_curvature_1pm: f64, max_length_m: f64) -> bool {
    let chord = to.position() - from.position();
    let chord_m = chord.length();
    let turn = angle_diff(to.heading_rad, from.heading_rad);
    if chord_m < 1e-9 {
        return turn.abs() < 1e-9;
    }
    let mid_heading = from.heading_rad + 0.5 * turn;
    let forward = chord.dot(Vec2::new(mid_heading.cos(), mid_heading.sin())) > 0.0;
    let unsigned_m = if turn.abs() < 1e-9 { chord_m } else { chord_m * (0.5 * turn) / (0.5 * turn).sin() };
    let length_m = if forward { unsigned_m } else { -unsigned_m };
    let curvature = turn / length_m;
    let end = arc(from, length_m, curvature);
    let matches =
        end.position().distance(to.position()) < 1e-6 && angle_diff(end.heading_rad, to.heading_rad).abs() < 1e-6;
    matches && curvature.abs() <= max_curvature_1pm * (1.0 + 1e-6) + 1e-9 && unsigned_m <= max_length_m * (1.0 + 1e-6)
}
