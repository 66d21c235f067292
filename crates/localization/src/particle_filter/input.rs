//! What the filter consumes at every step: the [`Control`] applied since the previous step, the
//! landmark observations, and an optional [`GpsFix`] (all in [`StepInput`]).

use super::config::PoseSigma;
use common::geometry::{Pose2, Vec2};
use common::time::Stamp;
use serde::{Deserialize, Serialize};

/// The control applied over one step: speed and yaw rate.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Control {
    /// Forward speed, m/s.
    pub speed_mps: f64,
    /// Yaw rate, rad/s (counter-clockwise positive).
    pub yaw_rate_radps: f64,
}

/// A GPS-like fix: a pose and its uncertainty.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GpsFix {
    /// The measured pose (map frame).
    pub pose: Pose2,
    /// Its standard deviations.
    pub sigma: PoseSigma,
}

/// What the filter consumes at every step.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StepInput {
    /// Time of the observations.
    pub stamp: Stamp,
    /// Time since the previous step, seconds (the control acts over it).
    pub dt_s: f64,
    /// The control applied since the previous step.
    pub control: Control,
    /// Landmark observations in the vehicle frame (x forward, y left), metres.
    pub observations: Vec<Vec2>,
    /// A GPS fix; used to initialise the filter when it has no particles yet.
    pub gps: Option<GpsFix>,
}
