//! The holonomic heuristic's two refinements. First, the obstacles as the rear axle sees them: the cells the reference point of a collision-free
//! pose can never be in, kept up to date as cells flip. The holonomic heuristic blocks them, so
//! a gap narrower than the car (a wall seen through beams wider apart than a cell, a half-open
//! door) no longer looks passable to it; without this a freshly seen wall with holes let the
//! heuristic lead the search into every pose in front of the wall before it went round.
//!
//! Why this keeps the heuristic a lower bound: the footprint holds a disk of radius
//! `reference_clearance_m` (`rc`) around the reference point, and touching an occupied cell is
//! a collision, so a collision-free pose has its reference point farther than `rc` from every
//! point of every occupied cell. The point of a cell farthest from another cell `(dc, dr)` cells
//! away is a corner, at exactly the centre-to-centre distance `sqrt(dc^2 + dr^2)` cells. So when
//! that distance is at most `rc`, every point of the cell is within `rc` of the occupied one:
//! the cell holds the reference point of no collision-free pose, and blocking it removes no path
//! a car can drive. (Two walls can together cover a cell that neither covers alone; that case
//! is left open, which only makes the heuristic weaker, never wrong.)
//!
//! Second, [`turn_extra_m`]: what facing the wrong way costs on top of the holonomic distance.
//! Without it a car that finds its street blocked expands every reversing pose back to the
//! last junction before it tries to turn: the distance-only heuristic rates a car reversing
//! away from the block as well as one that has turned round.
//!
//! Read next: `discovered.rs` (where the counts follow the mapper's changes).

use crate::grid_search::{Cell, IncrementalField};
use common::maps::OccupancyGrid;

/// Per cell, how many occupied cells lie within the inflation radius (centre to centre).
#[derive(Debug, Clone)]
pub(super) struct Inflation {
    columns: usize,
    rows: usize,
    /// Cell offsets `(dc, dr)`, not `(0, 0)`, within the radius.
    offsets: Vec<(isize, isize)>,
    /// Occupied cells within the radius of each cell (row-major).
    near: Vec<u32>,
}

impl Inflation {
    /// The counts for `grid` with cells within `radius_m` (centre to centre) of an occupied cell
    /// inflated; a radius below a cell size inflates nothing beyond the cells themselves.
    pub(super) fn new(grid: &OccupancyGrid, radius_m: f64) -> Self {
        let radius_cells = if radius_m.is_finite() { (radius_m / grid.cell_size_m()).max(0.0) } else { 0.0 };
        let reach = radius_cells.ceil() as isize;
        let mut offsets = Vec::new();
        for dr in -reach..=reach {
            for dc in -reach..=reach {
                let squared = (dc * dc + dr * dr) as f64;
                // The 1e-9 keeps a radius of a whole number of cells whole after the division.
                if (dc, dr) != (0, 0) && squared <= radius_cells * radius_cells + 1e-9 {
                    offsets.push((dc, dr));
                }
            }
        }
        let (columns, rows) = (grid.columns(), grid.rows());
        let mut inflation = Self { columns, rows, offsets, near: vec![0; columns * rows] };
        for row in 0..rows {
            for column in 0..columns {
                if grid.is_occupied(column, row) {
                    inflation.add(column, row, 1, |_| {});
                }
            }
        }
        inflation
    }

    /// True when the cell (row-major index) is within the radius of an occupied cell.
    pub(super) fn is_inflated(&self, index: usize) -> bool {
        self.near[index] > 0
    }

    /// Records that cell (`column`, `row`) became occupied (`true`) or free; calls `flipped`
    /// with the index of every cell whose inflated state changed.
    pub(super) fn set(&mut self, column: usize, row: usize, occupied: bool, flipped: impl FnMut(usize)) {
        self.add(column, row, if occupied { 1 } else { -1 }, flipped);
    }

    fn add(&mut self, column: usize, row: usize, delta: i32, mut flipped: impl FnMut(usize)) {
        for &(dc, dr) in &self.offsets {
            let (c, r) = (column as isize + dc, row as isize + dr);
            if c < 0 || r < 0 || c >= self.columns as isize || r >= self.rows as isize {
                continue;
            }
            let index = r as usize * self.columns + c as usize;
            let before = self.near[index] > 0;
            self.near[index] = self.near[index].saturating_add_signed(delta);
            if before != (self.near[index] > 0) {
                flipped(index);
            }
        }
    }
}

/// What turning round costs on top of the holonomic distance `distance_m` at `cell` for a car
/// heading `heading_rad`: the holonomic field knows where to go but not which way the car faces.
/// With `phi` the angle between the heading and the field's descent direction (central
/// differences of the distances, one-sided beside a blocked cell), driving forward needs at
/// least an arc of `R phi` (R the turning radius) to face the descent, and makes at most
/// `R sin phi` of progress along it: an extra `R (phi - sin phi)`. Driving there in reverse
/// faces the descent with `psi = pi - phi` and pays the reverse penalty on the distance and the
/// turn. The smaller of the two is the extra; 0 where the field has no slope (the goal, a
/// ridge between two ways round). In free space with a straight descent it is a lower bound;
/// where the descent bends it is a good estimate rather than a bound, which a search with a
/// heuristic weight above 1 is anyway.
pub(super) fn turn_extra_m(
    field: &mut IncrementalField,
    cell: Cell,
    distance_m: f64,
    heading_rad: f64,
    radius_m: f64,
    reverse_penalty: f64,
) -> f64 {
    let (column, row) = cell;
    let mut at = |dc: isize, dr: isize| match (column.checked_add_signed(dc), row.checked_add_signed(dr)) {
        (Some(c), Some(r)) => field.distance_repaired((c, r)),
        _ => f64::INFINITY,
    };
    let (east, west, north, south) = (at(1, 0), at(-1, 0), at(0, 1), at(0, -1));
    let slope = |plus: f64, minus: f64| match (plus.is_finite(), minus.is_finite()) {
        (true, true) => 0.5 * (plus - minus),
        (true, false) => plus - distance_m,
        (false, true) => distance_m - minus,
        (false, false) => 0.0,
    };
    let (gx, gy) = (slope(east, west), slope(north, south));
    let norm = gx.hypot(gy);
    if !(norm > 1e-6) {
        return 0.0;
    }
    let (sin, cos) = heading_rad.sin_cos();
    let phi = (-(gx * cos + gy * sin) / norm).clamp(-1.0, 1.0).acos();
    let forward_m = radius_m * (phi - phi.sin());
    let psi = std::f64::consts::PI - phi;
    let reverse_m = (reverse_penalty - 1.0) * distance_m + reverse_penalty * radius_m * (psi - psi.sin());
    forward_m.min(reverse_m).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::geometry::Vec2;

    #[test]
    fn counts_follow_flips_and_match_a_fresh_build() {
        let mut grid = OccupancyGrid::new_free(20, 12, 0.25, Vec2::new(0.0, 0.0)).expect("grid");
        let mut inflation = Inflation::new(&grid, 0.6);
        let mut flipped = Vec::new();
        for &(c, r, occupied) in &[(5, 5, true), (6, 5, true), (5, 5, false), (19, 11, true), (0, 0, true)] {
            grid.set_occupied(c, r, occupied);
            inflation.set(c, r, occupied, |i| flipped.push(i));
            let fresh = Inflation::new(&grid, 0.6);
            assert_eq!(inflation.near, fresh.near);
        }
        assert!(!flipped.is_empty());
        // 0.6 m is 2.4 cells: (2, 1) is within (sqrt 5 = 2.24), (2, 2) is not (2.83).
        assert!(inflation.is_inflated(11 * 20 + 17));
        assert!(inflation.is_inflated(10 * 20 + 17));
        assert!(!inflation.is_inflated(9 * 20 + 17));
    }

    #[test]
    fn the_turn_extra_is_the_arc_a_car_facing_away_needs_and_nothing_when_it_faces_the_goal() {
        // An open field with the goal at its east end: the descent points east everywhere.
        let (columns, rows) = (40, 20);
        let mut field = IncrementalField::new(columns, rows, &vec![1.0; columns * rows], (39, 10), 0.5).expect("field");
        let cell = (10, 10);
        let distance_m = field.distance_repaired(cell);
        let extra = |field: &mut IncrementalField, heading_rad: f64, reverse_penalty: f64| {
            turn_extra_m(field, cell, distance_m, heading_rad, 2.0, reverse_penalty)
        };
        assert!(extra(&mut field, 0.0, 2.0).abs() < 1e-9, "facing the goal");
        let pi = std::f64::consts::PI;
        // Facing away: forward needs the half circle (2 pi), reversing the 14.5 m once more.
        assert!((extra(&mut field, pi, 2.0) - 2.0 * pi).abs() < 1e-9);
        assert!((extra(&mut field, pi, 1.2) - 0.2 * distance_m).abs() < 1e-9, "reversing is cheaper");
        assert!((extra(&mut field, pi, 1.0)).abs() < 1e-9, "free reversing costs nothing more");
        // Square to the descent: R (pi/2 - 1) forward.
        assert!((extra(&mut field, 0.5 * pi, 2.0) - 2.0 * (0.5 * pi - 1.0)).abs() < 1e-9);
        // Growing with the angle, never negative.
        let mut last = -1.0;
        for step in 0..=32 {
            let value = extra(&mut field, pi * f64::from(step) / 32.0, 2.0);
            assert!(value >= last - 1e-12 && value >= 0.0);
            last = value;
        }
        // At the goal nothing is added, whichever way the car faces.
        assert_eq!(turn_extra_m(&mut field, (39, 10), 0.0, pi, 2.0, 2.0), 0.0);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 256, ..Default::default() })]
        /// The reason the heuristic may block inflated cells: no collision-free pose, of any
        /// footprint, has its rear axle in one.
        #[test]
        fn no_collision_free_pose_has_its_rear_axle_in_an_inflated_cell(
            seed in 0u64..10_000, x in 0.0f64..10.0, y in 0.0f64..10.0, heading in -3.2f64..3.2,
            front_m in 0.2f64..3.5, rear_m in 0.0f64..1.5, width_m in 0.2f64..2.5, cell_m in 0.1f64..0.6,
        ) {
            let cells = (10.0 / cell_m).ceil() as usize;
            let mut grid = OccupancyGrid::new_free(cells, cells, cell_m, Vec2::ZERO).expect("grid");
            let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            for _ in 0..(cells * cells / 40) {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let index = (state >> 33) as usize % (cells * cells);
                grid.set_occupied(index % cells, index / cells, true);
            }
            let footprint = crate::collision::Footprint { front_m, rear_m, width_m };
            let inflation = Inflation::new(&grid, footprint.reference_clearance_m());
            let checker = crate::collision::CollisionChecker::new(&grid, footprint);
            let pose = common::geometry::Pose2::new(x, y, heading);
            if checker.is_free(&pose) {
                let (column, row) = grid.cell_of(pose.position()).expect("inside");
                proptest::prop_assert!(!inflation.is_inflated(row * cells + column));
                proptest::prop_assert!(!grid.is_occupied(column, row));
            }
        }
    }
}
