//! The cells one beam crosses, in order, with the distances at which it enters and leaves each
//! (a grid traversal after Amanatides and Woo, "A Fast Voxel Traversal Algorithm for Ray
//! Tracing", Eurographics 1987), clipped to the grid. [`super`] decides from these intervals
//! which cells a beam saw free and which one it hit.
//!
//! Cell (c, r) is the half-open square [c, c+1) x [r, r+1) in cell units; a beam through a grid
//! vertex steps diagonally and crosses neither side cell, and a beam that starts on a cell's
//! face and looks away from it does not cross that cell. Each boundary distance is computed
//! from the beam's start (no accumulated drift), so the entry distance of a cell agrees with an
//! exact ray cast to rounding.

use super::model::GridGeometry;
use common::geometry::Vec2;

/// One cell a beam crosses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct CrossedCell {
    /// Column of the cell.
    pub column: usize,
    /// Row of the cell.
    pub row: usize,
    /// Distance along the beam at which it enters the cell, metres.
    pub t_in_m: f64,
    /// Distance at which it leaves the cell, metres (>= `t_in_m`).
    pub t_out_m: f64,
}

/// Replaces the contents of `cells` with the cells of the grid the beam from `start` along the
/// unit vector `direction` enters at a distance of at most `limit_m` (from distance 0 on), in
/// order. Returns the distance at which the beam leaves the grid when that happens while
/// crossing these cells (so the last cell's exit is a crossing into the outside), else `None`.
pub(crate) fn crossed_cells(
    geometry: &GridGeometry,
    start: Vec2,
    direction: Vec2,
    limit_m: f64,
    cells: &mut Vec<CrossedCell>,
) -> Option<f64> {
    cells.clear();
    let (columns, rows) = (geometry.columns, geometry.rows);
    let g0 = (start - geometry.origin) / geometry.cell_size_m;
    let per_m = direction / geometry.cell_size_m;
    if !(g0.is_finite() && per_m.is_finite() && limit_m >= 0.0) {
        return None;
    }
    let (t_enter_m, t_leave_m) = clip_to_box(g0, per_m, columns as f64, rows as f64)?;
    let t_start_m = t_enter_m.max(0.0);
    if t_start_m >= t_leave_m || t_start_m > limit_m {
        return None;
    }
    let entry = g0 + per_m * t_start_m;
    // The entry point may round to just outside the face it entered through.
    let mut column = (entry.x.floor().max(0.0) as usize).min(columns - 1);
    let mut row = (entry.y.floor().max(0.0) as usize).min(rows - 1);
    // Metres per cell unit along each axis (infinite along an axis the beam does not move on).
    let m_per = Vec2::new(1.0 / per_m.x, 1.0 / per_m.y);
    let mut t_next_x_m = boundary_distance_m(g0.x, per_m.x, m_per.x, column);
    let mut t_next_y_m = boundary_distance_m(g0.y, per_m.y, m_per.y, row);
    let mut t_in_m = t_start_m;
    loop {
        let t_first_m = if t_next_x_m < t_next_y_m { t_next_x_m } else { t_next_y_m };
        let t_out_m = if t_first_m > t_in_m { t_first_m } else { t_in_m };
        // A cell the beam only touches at its start (a start on the face it looks away from)
        // is not crossed.
        if t_out_m > t_in_m {
            cells.push(CrossedCell { column, row, t_in_m, t_out_m });
        }
        if t_out_m > limit_m {
            return None;
        }
        // On a tie the beam passes through the vertex into the diagonal cell. Only the axis
        // that stepped gets a new boundary distance, still computed from the start.
        let mut inside = t_out_m < t_leave_m;
        let (step_x, step_y) = (t_next_x_m <= t_next_y_m, t_next_y_m <= t_next_x_m);
        if step_x {
            match step_index(column, per_m.x, columns) {
                Some(next) => column = next,
                None => inside = false,
            }
            t_next_x_m = boundary_distance_m(g0.x, per_m.x, m_per.x, column);
        }
        if step_y {
            match step_index(row, per_m.y, rows) {
                Some(next) => row = next,
                None => inside = false,
            }
            t_next_y_m = boundary_distance_m(g0.y, per_m.y, m_per.y, row);
        }
        if !inside {
            return Some(t_out_m);
        }
        t_in_m = t_out_m;
    }
}

/// The distance along the beam at which it crosses out of cell `index` on one axis (infinite when
/// it does not move along that axis), from the beam's start: `m_per` is `1 / per_m` (a multiply
/// instead of a division on the traversal's critical path; one rounding more than a division,
/// far below the mapper's boundary snap).
fn boundary_distance_m(start: f64, per_m: f64, m_per: f64, index: usize) -> f64 {
    if per_m > 0.0 {
        (index as f64 + 1.0 - start) * m_per
    } else if per_m < 0.0 {
        (index as f64 - start) * m_per
    } else {
        f64::INFINITY
    }
}

/// The neighbouring index in the beam's direction on one axis, or `None` off the grid.
fn step_index(index: usize, per_m: f64, count: usize) -> Option<usize> {
    if per_m > 0.0 {
        let next = index + 1;
        (next < count).then_some(next)
    } else {
        index.checked_sub(1)
    }
}

/// The distances at which the beam enters and leaves the box [0, width) x [0, height) in grid
/// units, or `None` when it misses it. A beam parallel to an axis is inside on that axis when its
/// coordinate is in the half-open range.
fn clip_to_box(g0: Vec2, per_m: Vec2, width: f64, height: f64) -> Option<(f64, f64)> {
    let mut t_enter_m = f64::NEG_INFINITY;
    let mut t_leave_m = f64::INFINITY;
    for (start, rate, size) in [(g0.x, per_m.x, width), (g0.y, per_m.y, height)] {
        if rate == 0.0 {
            if !(start >= 0.0 && start < size) {
                return None;
            }
        } else {
            let (a, b) = ((0.0 - start) / rate, (size - start) / rate);
            t_enter_m = t_enter_m.max(a.min(b));
            t_leave_m = t_leave_m.min(a.max(b));
        }
    }
    (t_enter_m < t_leave_m).then_some((t_enter_m, t_leave_m))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geometry() -> GridGeometry {
        GridGeometry { columns: 4, rows: 3, cell_size_m: 0.5, origin: Vec2::new(1.0, 1.0) }
    }

    /// Checks the crossed cells as (flat index, entry, exit) and the exit from the grid.
    fn check(start: Vec2, direction: Vec2, limit_m: f64, expected: &[(usize, f64, f64)], exit: Option<f64>) {
        let mut cells = Vec::new();
        let left = crossed_cells(&geometry(), start, direction, limit_m, &mut cells);
        let got: Vec<(usize, f64, f64)> = cells.iter().map(|c| (c.row * 4 + c.column, c.t_in_m, c.t_out_m)).collect();
        assert_eq!(got.len(), expected.len(), "{got:?}");
        for (g, e) in got.iter().zip(expected) {
            assert!(g.0 == e.0 && (g.1 - e.1).abs() < 1e-12 && (g.2 - e.2).abs() < 1e-12, "{got:?} vs {expected:?}");
        }
        assert_eq!(left.map(|t| (t * 1e9).round()), exit.map(|t| (t * 1e9).round()));
    }

    #[test]
    fn crosses_cells_in_order_and_reports_the_exit() {
        // Along row 1 from x = 1.25 (column 0) to the right edge at x = 3.
        let along = [(4, 0.0, 0.25), (5, 0.25, 0.75), (6, 0.75, 1.25), (7, 1.25, 1.75)];
        check(Vec2::new(1.25, 1.75), Vec2::X, 10.0, &along, Some(1.75));
        // Stopped by the limit inside column 2.
        check(Vec2::new(1.25, 1.75), Vec2::X, 1.0, &along[..3], None);
        // A limit exactly on a boundary includes the cell entered there.
        check(Vec2::new(1.25, 1.75), Vec2::X, 0.75, &along[..3], None);
        // From outside, entering through the left face.
        check(Vec2::new(0.0, 1.25), Vec2::X, 1.4, &[(0, 1.0, 1.5)], None);
        // Missing the grid, or starting beyond the limit.
        check(Vec2::new(0.0, 0.0), Vec2::NEG_Y, 10.0, &[], None);
        check(Vec2::new(0.0, 1.25), Vec2::X, 0.5, &[], None);
        // Along the grid line y = 1.5 (the bottom of row 1), going left: row 1.
        check(Vec2::new(1.75, 1.5), Vec2::NEG_X, 10.0, &[(5, 0.0, 0.25), (4, 0.25, 0.75)], Some(0.75));
        // Starting on the face between columns 0 and 1, looking left: column 1 is not crossed.
        check(Vec2::new(1.5, 1.25), Vec2::NEG_X, 10.0, &[(0, 0.0, 0.5)], Some(0.5));
        // Along the top edge y = 2.5: outside (row 3 does not exist).
        check(Vec2::new(1.25, 2.5), Vec2::X, 10.0, &[], None);
    }

    #[test]
    fn a_diagonal_through_vertices_skips_the_side_cells() {
        let d = Vec2::new(1.0, 1.0).normalize();
        let h = 0.5 * std::f64::consts::SQRT_2;
        check(Vec2::new(1.0, 1.0), d, 10.0, &[(0, 0.0, h), (5, h, 2.0 * h), (10, 2.0 * h, 3.0 * h)], Some(3.0 * h));
    }
}
