//! What flows between the stages and the runtime: each stage's input and output as the loop
//! hands them over (the stage crates' own types, bundled with what the runtime adds: the
//! latest predictions, a particle sample for the recording, the cost breakdown of a decision).
//!
//! Plain data: the runtime, the worlds' adapters and the output writers all import these, and
//! this module imports none of them.

use behavior::planner::Explanation;
use common::geometry::Pose2;
use common::messages::{BehaviorDecision, EgoState, PoseEstimate, Predictions};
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
