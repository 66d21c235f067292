//! The particle set as structure of arrays (x, y, heading and the heading's cached cos/sin),
//! and the vehicle-to-map transform of an observation used by every weight computation.

use common::geometry::{Pose2, Vec2};
use common::units::wrap_angle;

/// The particle set as structure of arrays; `cos`/`sin` cache the heading's.
#[derive(Debug, Clone, Default)]
pub(super) struct Particles {
    pub(super) x: Vec<f64>,
    pub(super) y: Vec<f64>,
    pub(super) heading: Vec<f64>,
    pub(super) cos: Vec<f64>,
    pub(super) sin: Vec<f64>,
}

impl Particles {
    pub(super) fn len(&self) -> usize {
        self.x.len()
    }

    pub(super) fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.heading.clear();
        self.cos.clear();
        self.sin.clear();
    }

    pub(super) fn push(&mut self, x: f64, y: f64, heading: f64) {
        let heading = wrap_angle(heading);
        let (sin, cos) = heading.sin_cos();
        self.x.push(x);
        self.y.push(y);
        self.heading.push(heading);
        self.cos.push(cos);
        self.sin.push(sin);
    }

    pub(super) fn pose(&self, index: usize) -> Pose2 {
        Pose2 { x_m: self.x[index], y_m: self.y[index], heading_rad: self.heading[index] }
    }
}

/// Where an observation made from `pose` (vehicle frame: x forward, y left) lies in the map
/// frame: `map_from_vehicle * observation`, written out as in the weight loop.
#[inline]
#[must_use]
pub fn observation_in_map(pose: &Pose2, observation: Vec2) -> Vec2 {
    let (sin, cos) = pose.heading_rad.sin_cos();
    transform_observation(pose.x_m, pose.y_m, cos, sin, observation)
}

#[inline(always)]
pub(super) fn transform_observation(x: f64, y: f64, cos: f64, sin: f64, o: Vec2) -> Vec2 {
    Vec2::new(x + cos * o.x - sin * o.y, y + sin * o.x + cos * o.y)
}
