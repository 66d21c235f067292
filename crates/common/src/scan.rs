//! What a 2-D range scanner sees and what a map built from it knows: the scan message and the
//! three states of a mapped cell.
//!
//! A scan is a fan of beams in the sensor's frame (x ahead, y left): beam `i` points at
//! `angle_min_rad + i * angle_increment_rad`. Its range is the distance to the first return, or
//! `None` when the beam saw nothing within `max_range_m` (the free space along it still counts).
//! Shared by the simulated world (which casts the beams) and the mapper (which reads them).

use crate::time::Stamp;
use serde::{Deserialize, Serialize};

/// One sweep of a 2-D range scanner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RangeScan {
    /// When the sweep was taken (one instant: the sweep's motion blur is not modelled).
    pub stamp: Stamp,
    /// Direction of the first beam in the sensor frame, radians (counter-clockwise from ahead).
    pub angle_min_rad: f64,
    /// Angle between neighbouring beams, radians (positive).
    pub angle_increment_rad: f64,
    /// The sensor's maximum range, metres: no return beyond it.
    pub max_range_m: f64,
    /// Per beam: the measured range to the first return, metres, or `None` for no return.
    pub ranges_m: Vec<Option<f64>>,
}

impl RangeScan {
    /// The direction of beam `index` in the sensor frame, radians.
    #[must_use]
    pub fn beam_angle_rad(&self, index: usize) -> f64 {
        self.angle_min_rad + index as f64 * self.angle_increment_rad
    }
}

/// What a map knows of one cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
pub enum CellState {
    /// Seen and free.
    Free,
    /// Seen and occupied.
    Occupied,
    /// Not seen (or seen too little to tell): neither free nor occupied.
    #[default]
    Unknown,
}
