//! What flows between the stages and the runtime: each stage's input and output as the loop
//! hands them over (the stage crates' own types, bundled with what the runtime adds: the
//! latest predictions, a particle sample for the recording, the cost breakdown of a decision).
//!
//! Plain data: the runtime, the worlds' adapters and the output writers all import these, and
//! this module imports none of them.

use behavior::crossing::CrossingDecision;
use behavior::planner::Explanation;
use common::geometry::Pose2;
use common::messages::{BehaviorDecision, EgoState, Health, PoseEstimate, Predictions, Trajectory, TrajectoryPoint};
use common::time::{Duration, Stamp};
use sim::TICK_S;
use sim::intersection::{LanePath, PathKind};
use std::sync::Arc;

/// Behavior's input: the ego and the latest predictions (possibly stale).
#[derive(Debug, Clone)]
pub struct BehaviorStageInput {
    /// The ego's state now.
    pub ego: EgoState,
    /// The latest predictions.
    pub predictions: Arc<Predictions>,
}

/// Trajectory's input: the ego, the latest decision and the latest predictions.
#[derive(Debug, Clone)]
pub struct TrajectoryStageInput {
    /// The ego's state now.
    pub ego: EgoState,
    /// The latest behavior decision.
    pub decision: BehaviorDecision,
    /// The latest predictions.
    pub predictions: Arc<Predictions>,
}

/// Localization's output: the estimate and a small sample of the particles behind it (for the
/// recording and the report; empty for a localization without particles).
#[derive(Debug, Clone)]
pub struct LocalizationOutput {
    /// The estimate.
    pub estimate: PoseEstimate,
    /// At most [`PARTICLE_SAMPLE`] particles, evenly spaced through the filter's set.
    pub particles: Arc<[Pose2]>,
}

/// Particles kept in [`LocalizationOutput::particles`].
pub const PARTICLE_SAMPLE: usize = 100;

impl LocalizationOutput {
    /// The estimate with every `len / PARTICLE_SAMPLE`-th of `len` particles.
    pub fn with_particle_sample(estimate: PoseEstimate, particles: impl Iterator<Item = Pose2>, len: usize) -> Self {
        let stride = len.div_ceil(PARTICLE_SAMPLE).max(1);
        Self { estimate, particles: particles.step_by(stride).take(PARTICLE_SAMPLE).collect() }
    }
}

impl From<PoseEstimate> for LocalizationOutput {
    fn from(estimate: PoseEstimate) -> Self {
        Self { estimate, particles: Arc::from([]) }
    }
}

/// Behavior's output: the decision and, when the stage has one, why (every candidate's costs).
#[derive(Debug, Clone)]
pub struct BehaviorOutput {
    /// The decision.
    pub decision: BehaviorDecision,
    /// The cost breakdown behind it.
    pub explanation: Option<Arc<Explanation>>,
}

impl From<BehaviorDecision> for BehaviorOutput {
    fn from(decision: BehaviorDecision) -> Self {
        Self { decision, explanation: None }
    }
}

/// The trajectory stage's input: the ego's true pose (the point-following world tracks the plan
/// perfectly; see ARCHITECTURE.md, "Which pose each stage sees") and the plan it follows.
#[derive(Debug, Clone)]
pub struct ParkingPlanInput {
    /// Time of the input.
    pub stamp: Stamp,
    /// The ego's rear-axle pose.
    pub ego: Pose2,
    /// The plan the ego is following, if any.
    pub current: Option<Arc<ParkingPlan>>,
}

/// A discovery run's trajectory stage input: the scans since its last step, each with the
/// estimate the particle filter gave for the same instant; the latest estimate and odometry
/// speed; the plan the ego follows.
#[derive(Debug, Clone)]
pub struct ExplorePlanInput {
    /// Time of the input.
    pub stamp: Stamp,
    /// The latest pose estimate (rear axle), if there is one yet.
    pub estimate: Option<Pose2>,
    /// The latest odometry speed, m/s (signed: negative in reverse).
    pub speed_mps: f64,
    /// Scans not yet mapped, each with the estimate of its instant.
    pub scans: Vec<(common::scan::RangeScan, Pose2)>,
    /// The plan the ego is following, if any.
    pub current: Option<Arc<ExplorePlan>>,
}

/// A discovery run's trajectory stage output: the plan (new or kept) and the map cells whose
/// state this step changed.
#[derive(Debug, Clone, PartialEq)]
pub struct ExplorePlan {
    /// Increases with every new plan (1 for the first).
    pub id: u64,
    /// The timed path (empty when planning failed or before the first plan).
    pub trajectory: Arc<Trajectory>,
    /// Length of the path, metres.
    pub length_m: f64,
    /// Why there is no plan, when the last attempt failed.
    pub failure: Option<String>,
    /// The replan this step made, if it made one.
    pub replan: Option<output::sections::ReplanEvent>,
    /// Cells whose state changed in this step, in order.
    pub changes: Arc<[(usize, usize, common::scan::CellState)]>,
}

/// The trajectory stage's output.
#[derive(Debug, Clone, PartialEq)]
pub struct ParkingPlan {
    /// Increases with every new plan (1 for the first).
    pub id: u64,
    /// The timed path (empty when planning failed).
    pub trajectory: Trajectory,
    /// Hybrid A* expansions of this plan.
    pub expansions: u64,
    /// Changes of driving direction in the plan.
    pub direction_switches: u64,
    /// Length of the path, metres.
    pub length_m: f64,
    /// Why there is no plan, when planning failed.
    pub failure: Option<String>,
}

/// The planner's input: the ego's state on its route (the world's truth; this run has no
/// localization) and the latest predictions.
#[derive(Debug, Clone)]
pub struct IntersectionPlanInput {
    /// Time of the state.
    pub stamp: Stamp,
    /// The crossing under way.
    pub crossing: usize,
    /// The ego's route.
    pub route: PathKind,
    /// Arc length of the ego's centre along the route, metres.
    pub s_m: f64,
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Acceleration, m/s^2.
    pub accel_mps2: f64,
    /// The latest predictions.
    pub predictions: Arc<Predictions>,
}

/// The planner's output: a speed profile along the route every 0.02 s from `stamp`.
#[derive(Debug, Clone, PartialEq)]
pub struct IntersectionPlan {
    /// The crossing it is for.
    pub crossing: usize,
    /// Time of the first sample.
    pub stamp: Stamp,
    /// Arc length of the ego's centre at each sample, metres.
    pub s_m: Vec<f64>,
    /// Speed at each sample, m/s.
    pub speed_mps: Vec<f64>,
    /// Acceleration at each sample, m/s^2.
    pub accel_mps2: Vec<f64>,
    /// The decision behind it.
    pub decision: CrossingDecision,
    /// True once the ego is committed to entering (it no longer reconsiders).
    pub committed: bool,
}

impl IntersectionPlan {
    /// The (arc length, speed, acceleration) the plan prescribes at `time`; `None` outside it.
    #[must_use]
    pub fn state_at(&self, time: Stamp) -> Option<(f64, f64, f64)> {
        let offset_s = time.since(self.stamp).as_secs_f64();
        if offset_s < 0.0 {
            return None;
        }
        let position = offset_s / TICK_S;
        let index = position.floor() as usize;
        if index + 1 >= self.s_m.len() {
            return None;
        }
        let f = position - index as f64;
        let lerp = |v: &[f64]| v[index] + (v[index + 1] - v[index]) * f;
        Some((lerp(&self.s_m), lerp(&self.speed_mps), lerp(&self.accel_mps2)))
    }

    /// The plan as a trajectory on the map along `path` (its route), every 0.1 s and its last
    /// sample: what the recording and the report draw.
    #[must_use]
    pub fn on_map(&self, path: &LanePath) -> Trajectory {
        const EVERY_SAMPLES: usize = 5;
        let last = self.s_m.len().saturating_sub(1);
        let points = (0..self.s_m.len())
            .filter(|k| k % EVERY_SAMPLES == 0 || *k == last)
            .map(|k| {
                let pose = path.pose_at(self.s_m[k]);
                TrajectoryPoint {
                    stamp: self.stamp + Duration::from_secs_f64(k as f64 * TICK_S),
                    x_m: pose.x_m,
                    y_m: pose.y_m,
                    heading_rad: pose.heading_rad,
                    speed_mps: self.speed_mps.get(k).copied().unwrap_or(0.0),
                    accel_mps2: self.accel_mps2.get(k).copied().unwrap_or(0.0),
                    curvature_1pm: 0.0,
                }
            })
            .collect();
        Trajectory { stamp: self.stamp, points, health: Health::Nominal }
    }
}
