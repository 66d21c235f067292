//! Frenet to Cartesian for the checks and the output: [`lane_point`] and `LaneTable`, its
//! per-cycle tabulation; and `nearest_lane`.
//!
//! Read next: `mod.rs` (the overview) or `plan.rs` (the driver).

use common::frenet::{FrenetRoad, Lanes};
use common::geometry::Vec2;

/// The Cartesian point `d_m` right of the reference line at `s_m`: `FrenetRoad::to_cartesian`,
/// whose frame normal is already the smoothed chord normal (see `common::frenet`).
#[must_use]
pub fn lane_point(road: &FrenetRoad, s_m: f64, d_m: f64) -> Vec2 {
    road.to_cartesian(s_m, d_m)
}

/// [`lane_point`] tabulated for one cycle: the reference point and the frame normal with their
/// `s`-derivatives at nodes every [`LaneTable::SPACING_M`] (aligned to multiples of it, so
/// consecutive cycles share nodes), cubic Hermite in between. Within a spline piece the reference
/// point is a cubic, which Hermite interpolation reproduces exactly; the normal is smooth, so the
/// error is far below a micrometre, at a few nanoseconds per point instead of three spline
/// evaluations.
#[derive(Debug, Clone, Default)]
pub(super) struct LaneTable {
    start_s_m: f64,
    /// (point, d point / ds, normal, d normal / ds) per node.
    nodes: Vec<[Vec2; 4]>,
}

impl LaneTable {
    const SPACING_M: f64 = 1.0;

    pub(super) fn build(&mut self, road: &FrenetRoad, from_s_m: f64, to_s_m: f64) {
        self.nodes.clear();
        self.start_s_m = (from_s_m / Self::SPACING_M).floor() * Self::SPACING_M;
        let count = ((to_s_m - self.start_s_m) / Self::SPACING_M).ceil().max(1.0) as usize + 1;
        for i in 0..count {
            let frame = road.frame_at(self.start_s_m + i as f64 * Self::SPACING_M);
            self.nodes.push([frame.point, frame.point_rate, frame.normal_right, frame.normal_rate]);
        }
    }

    pub(super) fn point(&self, road: &FrenetRoad, s_m: f64, d_m: f64) -> Vec2 {
        let x = (s_m - self.start_s_m) / Self::SPACING_M;
        let index = x.floor();
        if !(index >= 0.0 && (index as usize) + 1 < self.nodes.len()) {
            return lane_point(road, s_m, d_m);
        }
        let i = index as usize;
        let u = x - index;
        let (u2, u3) = (u * u, u * u * u);
        let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
        let h10 = (u3 - 2.0 * u2 + u) * Self::SPACING_M;
        let h01 = -2.0 * u3 + 3.0 * u2;
        let h11 = (u3 - u2) * Self::SPACING_M;
        let [p0, dp0, n0, dn0] = self.nodes[i];
        let [p1, dp1, n1, dn1] = self.nodes[i + 1];
        let on_line = p0 * h00 + dp0 * h10 + p1 * h01 + dp1 * h11;
        let normal = n0 * h00 + dn0 * h10 + n1 * h01 + dn1 * h11;
        on_line + normal * d_m
    }
}

/// The lane containing `d`, or the nearest one off the carriageway ([`Lanes::nearest_lane`]).
pub(super) fn nearest_lane(lanes: Lanes, d_m: f64) -> usize {
    lanes.nearest_lane(d_m)
}
