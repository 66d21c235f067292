//! Collision checking of a rectangular vehicle footprint against an occupancy grid.
//!
//! Two layers: a Euclidean distance transform of the grid (exact, Felzenszwalb and Huttenlocher's
//! lower-envelope algorithm) accepts poses whose footprint lies well clear of every obstacle in
//! O(1), first by the circumscribed circle and then by a chain of disks covering the rectangle;
//! the remaining poses are checked exactly by scan-converting the footprint rectangle row
//! by row and asking per-row prefix sums whether any occupied cell lies in the covered column
//! range, O(rows covered). Touching an occupied cell counts as a collision, and so does leaving
//! the grid (cells outside are occupied).
//!
//! [`CollisionChecker::update_cells`] brings both layers up to date after cells change (the
//! rows touched, and a distance transform over the changes' neighbourhood), for maps discovered
//! on the way.
//!
//! [`footprint_collides`] is the one-off exact test (no distance field, only the cells under the
//! box's bounds); [`collides_brute_force`] checks every cell and is the tests' reference.

use common::geometry::{OrientedBox, Pose2, Vec2};
use common::maps::OccupancyGrid;

/// The vehicle footprint relative to its reference point (the rear axle).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Footprint {
    /// Distance from the reference point to the front bumper, metres.
    pub front_m: f64,
    /// Distance from the reference point to the rear bumper, metres.
    pub rear_m: f64,
    /// Width, metres.
    pub width_m: f64,
}

impl Footprint {
    /// The rectangle occupied at `pose`.
    #[must_use]
    pub fn at(&self, pose: &Pose2) -> OrientedBox {
        OrientedBox::from_reference_pose(pose, self.front_m, self.rear_m, self.width_m)
    }

    /// Radius of the circle around the rectangle's centre that contains it, metres.
    #[must_use]
    pub fn circumradius_m(&self) -> f64 {
        (0.5 * (self.front_m + self.rear_m)).hypot(0.5 * self.width_m)
    }

    /// Radius of a disk around the reference point that lies inside the footprint, metres.
    #[must_use]
    pub fn reference_clearance_m(&self) -> f64 {
        self.front_m.min(self.rear_m).min(0.5 * self.width_m).max(0.0)
    }

    /// True when all dimensions are finite, the rectangle is non-degenerate and contains the
    /// reference point.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        let finite = self.front_m.is_finite() && self.rear_m.is_finite() && self.width_m.is_finite();
        finite && self.front_m >= 0.0 && self.rear_m >= 0.0 && self.front_m + self.rear_m > 0.0 && self.width_m > 0.0
    }
}

/// "No obstacle on this line" in squared cells: far above any real squared distance on grids up
/// to 10^5 cells a side, small enough that the parabola arithmetic stays exact.
const FAR_SQUARED: f64 = 1e12;

/// Squared distances along one line to the nearest zero of `f` (1-D lower envelope of parabolas).
fn distance_transform_1d(f: &[f64], out: &mut [f64], vertices: &mut [usize], boundaries: &mut [f64]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let parabola_meet =
        |q: usize, v: usize| ((f[q] + (q * q) as f64) - (f[v] + (v * v) as f64)) / (2.0 * (q as f64 - v as f64));
    let mut k = 0;
    vertices[0] = 0;
    boundaries[0] = f64::NEG_INFINITY;
    boundaries[1] = f64::INFINITY;
    for q in 1..n {
        let mut s = parabola_meet(q, vertices[k]);
        while k > 0 && s <= boundaries[k] {
            k -= 1;
            s = parabola_meet(q, vertices[k]);
        }
        if k == 0 && s <= boundaries[0] {
            vertices[0] = q;
            boundaries[1] = f64::INFINITY;
            continue;
        }
        k += 1;
        vertices[k] = q;
        boundaries[k] = s;
        boundaries[k + 1] = f64::INFINITY;
    }
    let mut k = 0;
    for (q, value) in out.iter_mut().enumerate() {
        while boundaries[k + 1] < q as f64 {
            k += 1;
        }
        let v = vertices[k];
        let d = q as f64 - v as f64;
        *value = d * d + f[v];
    }
}

/// Squared distances, in cells, from every cell centre of the `columns` x `rows` rectangle whose
/// lowest cell is (`column0`, `row0`) to the nearest occupied cell centre inside that rectangle
/// (row-major; [`FAR_SQUARED`] on lines without one).
fn squared_transform(grid: &OccupancyGrid, (column0, row0): (usize, usize), columns: usize, rows: usize) -> Vec<f64> {
    let mut squared = Vec::with_capacity(columns * rows);
    for row in row0..row0 + rows {
        for column in column0..column0 + columns {
            squared.push(if grid.is_occupied(column, row) { 0.0 } else { FAR_SQUARED });
        }
    }
    let longest = columns.max(rows);
    let mut line = vec![0.0; longest];
    let mut out = vec![0.0; longest];
    let mut vertices = vec![0; longest];
    let mut boundaries = vec![0.0; longest + 1];
    for column in 0..columns {
        for row in 0..rows {
            line[row] = squared[row * columns + column];
        }
        distance_transform_1d(&line[..rows], &mut out[..rows], &mut vertices, &mut boundaries);
        for row in 0..rows {
            squared[row * columns + column] = out[row];
        }
    }
    for row in 0..rows {
        line[..columns].copy_from_slice(&squared[row * columns..(row + 1) * columns]);
        distance_transform_1d(&line[..columns], &mut out[..columns], &mut vertices, &mut boundaries);
        squared[row * columns..(row + 1) * columns].copy_from_slice(&out[..columns]);
    }
    squared
}

/// Euclidean distance, in metres, from every cell centre to the nearest occupied cell centre
/// (row-major; 0 on occupied cells, infinite when the grid has no obstacle).
#[must_use]
pub fn distance_transform(grid: &OccupancyGrid) -> Vec<f64> {
    let squared = squared_transform(grid, (0, 0), grid.columns(), grid.rows());
    let cell_size_m = grid.cell_size_m();
    squared.iter().map(|&d2| if d2 >= 0.1 * FAR_SQUARED { f64::INFINITY } else { d2.sqrt() * cell_size_m }).collect()
}

/// The clearance bound of a cell whose centre is `distance_m` from the nearest occupied centre:
/// a point in a cell is within half a diagonal of its centre, and every point of an occupied
/// cell within half a diagonal of that cell's centre. The extra 1e-6 relative margin keeps the
/// bound conservative after rounding to f32.
fn clearance_bound_m(distance_m: f64, cell_size_m: f64) -> f32 {
    let slack_m = std::f64::consts::SQRT_2 * cell_size_m;
    (distance_m - slack_m - 1e-6 * distance_m.min(1e30)).max(0.0).min(f64::from(f32::MAX)) as f32
}

/// A footprint collision checker for one grid (build once, query many times).
#[derive(Debug, Clone)]
pub struct CollisionChecker {
    footprint: Footprint,
    origin: Vec2,
    cell_size_m: f64,
    columns: usize,
    rows: usize,
    /// Per row, `columns + 1` running counts of occupied cells.
    prefix: Vec<u32>,
    /// Lower bound on the distance from any point of a cell to any occupied cell, metres.
    clearance_m: Vec<f32>,
    /// Offsets along the heading (from the reference point) of the disks covering the footprint.
    disk_offsets_m: Vec<f64>,
    /// Radius of each covering disk, metres.
    disk_radius_m: f64,
    /// The footprint's circumradius, metres (kept: it is asked for on every check).
    circumradius_m: f64,
    /// Cap on the stored clearances once [`CollisionChecker::update_cells`] has run (infinite
    /// before): above the largest radius the fast tests compare with, so answers do not change,
    /// and it bounds how far a changed cell reaches.
    clearance_cap_m: f32,
}

impl CollisionChecker {
    /// Prepares the distance transform and the row prefix sums for `grid`.
    #[must_use]
    pub fn new(grid: &OccupancyGrid, footprint: Footprint) -> Self {
        let (columns, rows) = (grid.columns(), grid.rows());
        let mut prefix = Vec::with_capacity(rows * (columns + 1));
        for row in 0..rows {
            let mut count = 0u32;
            prefix.push(0);
            for column in 0..columns {
                count += u32::from(grid.is_occupied(column, row));
                prefix.push(count);
            }
        }
        let cell_size_m = grid.cell_size_m();
        let clearance_m = distance_transform(grid).iter().map(|&d| clearance_bound_m(d, cell_size_m)).collect();
        // Disks along the length, each covering a near-square slice of the rectangle.
        let length_m = footprint.front_m + footprint.rear_m;
        let disks = (3.0 * length_m / footprint.width_m.max(1e-9)).ceil().clamp(1.0, 16.0);
        let slice_m = length_m / disks;
        let disk_offsets_m = (0..disks as usize).map(|i| -footprint.rear_m + (i as f64 + 0.5) * slice_m).collect();
        let disk_radius_m = (0.5 * slice_m).hypot(0.5 * footprint.width_m);
        Self {
            footprint,
            origin: grid.origin(),
            cell_size_m: grid.cell_size_m(),
            columns,
            rows,
            prefix,
            clearance_m,
            disk_offsets_m,
            disk_radius_m,
            circumradius_m: footprint.circumradius_m(),
            clearance_cap_m: f32::INFINITY,
        }
    }

    /// Brings the tables up to date after the cells in `changed` (column, row) changed in `grid`,
    /// the grid the checker was built for with some cells flipped: the prefix sums of the rows
    /// touched, and the clearances within reach of the changes (a distance transform of the
    /// changes' bounding box grown by that reach). From the first call on, stored clearances are
    /// capped a cell size above the footprint's circumradius, which leaves every
    /// [`CollisionChecker::is_free`] answer as a freshly built checker's. A grid of another size,
    /// or changes spread over most of the grid, rebuild the checker. Out-of-grid cells are ignored.
    pub fn update_cells(&mut self, grid: &OccupancyGrid, changed: &[(usize, usize)]) {
        if grid.columns() != self.columns || grid.rows() != self.rows || grid.cell_size_m() != self.cell_size_m {
            *self = Self::new(grid, self.footprint);
        }
        let (columns, rows) = (self.columns, self.rows);
        let inside: Vec<(usize, usize)> = changed.iter().copied().filter(|&(c, r)| c < columns && r < rows).collect();
        let Some(&first) = inside.first() else { return };
        let mut touched_rows: Vec<usize> = inside.iter().map(|&(_, r)| r).collect();
        touched_rows.sort_unstable();
        touched_rows.dedup();
        for row in touched_rows {
            let base = row * (columns + 1);
            let mut count = 0u32;
            for column in 0..columns {
                count += u32::from(grid.is_occupied(column, row));
                self.prefix[base + column + 1] = count;
            }
        }
        let cap_m = (self.footprint.circumradius_m() + self.cell_size_m) as f32;
        if self.clearance_cap_m.is_infinite() {
            self.clearance_cap_m = cap_m;
            for value in &mut self.clearance_m {
                *value = value.min(cap_m);
            }
        }
        let slack_m = std::f64::consts::SQRT_2 * self.cell_size_m;
        let reach = ((f64::from(cap_m) + slack_m) / self.cell_size_m).ceil() as usize + 1;
        let (mut low, mut high) = (first, first);
        for &(c, r) in &inside {
            low = (low.0.min(c), low.1.min(r));
            high = (high.0.max(c), high.1.max(r));
        }
        let grow = |(low, high): ((usize, usize), (usize, usize))| {
            let low = (low.0.saturating_sub(reach), low.1.saturating_sub(reach));
            ((low), ((high.0 + reach).min(columns - 1), (high.1 + reach).min(rows - 1)))
        };
        let inner = grow((low, high));
        let outer = grow(inner);
        let (outer_columns, outer_rows) = (outer.1.0 - outer.0.0 + 1, outer.1.1 - outer.0.1 + 1);
        let squared = if 2 * outer_columns * outer_rows > columns * rows {
            (squared_transform(grid, (0, 0), columns, rows), ((0, 0), (columns - 1, rows - 1)), columns, (0, 0))
        } else {
            (squared_transform(grid, outer.0, outer_columns, outer_rows), inner, outer_columns, outer.0)
        };
        let (squared, (write_low, write_high), stride, offset) = squared;
        for row in write_low.1..=write_high.1 {
            for column in write_low.0..=write_high.0 {
                let d2 = squared[(row - offset.1) * stride + column - offset.0];
                let distance_m = if d2 >= 0.1 * FAR_SQUARED { f64::INFINITY } else { d2.sqrt() * self.cell_size_m };
                self.clearance_m[row * columns + column] = clearance_bound_m(distance_m, self.cell_size_m).min(cap_m);
            }
        }
    }

    /// The footprint being checked.
    #[must_use]
    pub fn footprint(&self) -> Footprint {
        self.footprint
    }

    /// A lower bound on the distance from `point` to the nearest occupied cell (ignoring the grid
    /// border), metres; 0 outside the grid.
    #[must_use]
    pub fn clearance_m(&self, point: Vec2) -> f64 {
        let relative = (point - self.origin) / self.cell_size_m;
        if !(relative.x >= 0.0 && relative.y >= 0.0) {
            return 0.0;
        }
        let (column, row) = (relative.x as usize, relative.y as usize);
        if column >= self.columns || row >= self.rows {
            return 0.0;
        }
        f64::from(self.clearance_m[row * self.columns + column])
    }

    /// True when the footprint at `pose` touches no occupied cell and stays inside the grid.
    #[must_use]
    pub fn is_free(&self, pose: &Pose2) -> bool {
        let (sin, cos) = pose.heading_rad.sin_cos();
        self.is_free_with(pose, sin, cos)
    }

    /// [`Self::is_free`] for a caller that has the sine and cosine of the pose's heading
    /// (`pose.heading_rad.sin_cos()`, which they must be) at hand.
    #[must_use]
    pub fn is_free_with(&self, pose: &Pose2, sin: f64, cos: f64) -> bool {
        if !pose.is_finite() {
            return false;
        }
        debug_assert!(
            sin.to_bits() == pose.heading_rad.sin().to_bits() && cos.to_bits() == pose.heading_rad.cos().to_bits()
        );
        // One sine and cosine for the whole check: the footprint's centre and corners are those
        // of `self.footprint.at(pose)`, computed the same way.
        let direction = Vec2::new(cos, sin);
        let position = pose.position();
        let footprint = self.footprint;
        let center_m = position + direction * (0.5 * (footprint.front_m - footprint.rear_m));
        let radius = self.circumradius_m;
        let center = (center_m - self.origin) / self.cell_size_m;
        let radius_cells = radius / self.cell_size_m;
        let inside = center.x - radius_cells > 0.0
            && center.y - radius_cells > 0.0
            && center.x + radius_cells < self.columns as f64
            && center.y + radius_cells < self.rows as f64;
        if inside {
            if self.clearance_m(center_m) > radius {
                return true;
            }
            // The covering disks lie inside the circumscribed circle, hence inside the grid.
            if self
                .disk_offsets_m
                .iter()
                .all(|offset| self.clearance_m(position + direction * *offset) > self.disk_radius_m)
            {
                return true;
            }
        }
        let along = direction * (0.5 * (footprint.front_m + footprint.rear_m));
        let across = Vec2::new(-sin, cos) * (0.5 * footprint.width_m);
        self.is_free_exact([
            center_m + along + across,
            center_m - along + across,
            center_m - along - across,
            center_m + along - across,
        ])
    }

    /// The exact scan-conversion test for one rectangle: per row of cells the rectangle's
    /// x-extent over the row's band (its edges at the band's two levels and its corners inside
    /// the band), then one prefix-sum lookup for the cells in that extent. Each level between two
    /// rows is intersected once and shared by both bands.
    fn is_free_exact(&self, corners_m: [Vec2; 4]) -> bool {
        let corners = corners_m.map(|c| (c - self.origin) / self.cell_size_m);
        let (mut min, mut max) = (corners[0], corners[0]);
        for c in &corners[1..] {
            min = min.min(*c);
            max = max.max(*c);
        }
        if !(min.x >= 0.0 && min.y >= 0.0 && max.x < self.columns as f64 && max.y < self.rows as f64) {
            return false;
        }
        // The non-horizontal edges: start, run and rise, and the rise's span.
        let mut edges = [(Vec2::ZERO, 0.0, 0.0, 0.0, 0.0); 4];
        let mut edge_count = 0;
        for (i, a) in corners.iter().enumerate() {
            let b = corners[(i + 1) % 4];
            let (lo, hi) = if a.y < b.y { (a.y, b.y) } else { (b.y, a.y) };
            if hi > lo {
                edges[edge_count] = (*a, b.x - a.x, b.y - a.y, lo, hi);
                edge_count += 1;
            }
        }
        let edges = &edges[..edge_count];
        // The x-extent of the rectangle's boundary on the line y = level.
        let extent_at = |level: f64| {
            let (mut x_low, mut x_high) = (f64::INFINITY, f64::NEG_INFINITY);
            for &(a, run, rise, lo, hi) in edges {
                if level >= lo && level <= hi {
                    let x = a.x + (level - a.y) * run / rise;
                    x_low = x_low.min(x);
                    x_high = x_high.max(x);
                }
            }
            (x_low, x_high)
        };
        let first_row = min.y as usize;
        let last_row = max.y as usize;
        let mut below = extent_at(min.y);
        for row in first_row..=last_row {
            let band_low = (row as f64).max(min.y);
            let band_high = ((row + 1) as f64).min(max.y);
            let above = extent_at(band_high);
            let (mut x_low, mut x_high) = (below.0.min(above.0), below.1.max(above.1));
            for c in &corners {
                if c.y >= band_low && c.y <= band_high {
                    x_low = x_low.min(c.x);
                    x_high = x_high.max(c.x);
                }
            }
            below = above;
            if x_low > x_high {
                continue;
            }
            let first_column = (x_low.max(0.0) as usize).min(self.columns - 1);
            let last_column = (x_high.max(0.0) as usize).min(self.columns - 1);
            let base = row * (self.columns + 1);
            if self.prefix[base + last_column + 1] > self.prefix[base + first_column] {
                return false;
            }
        }
        true
    }
}

/// True when the footprint overlaps an occupied cell or leaves the grid (the exact box test on
/// the cells under the footprint's bounding box). Touching counts, as in [`collides_brute_force`],
/// which it agrees with while visiting only the cells the box can reach; a non-finite corner
/// counts as leaving the grid. Unlike [`CollisionChecker`] it needs no precomputed distance field,
/// which suits one-off checks (the pipeline's parking world tests the ego's box every tick).
///
/// Replaces `pipeline::parking::footprint_collides`, same arguments, same arithmetic.
#[must_use]
pub fn footprint_collides(grid: &OccupancyGrid, footprint: &OrientedBox) -> bool {
    let corners = footprint.corners();
    let size = grid.size_m();
    let origin = grid.origin();
    let mut low = Vec2::splat(f64::INFINITY);
    let mut high = Vec2::splat(f64::NEG_INFINITY);
    for corner in corners {
        let relative = corner - origin;
        if !(relative.x >= 0.0 && relative.y >= 0.0 && relative.x < size.x && relative.y < size.y) {
            return true;
        }
        low = low.min(relative);
        high = high.max(relative);
    }
    let cell_m = grid.cell_size_m();
    let (c0, r0) = ((low.x / cell_m) as usize, (low.y / cell_m) as usize);
    let c1 = ((high.x / cell_m) as usize).min(grid.columns() - 1);
    let r1 = ((high.y / cell_m) as usize).min(grid.rows() - 1);
    (r0..=r1).any(|row| {
        (c0..=c1).any(|column| {
            grid.is_occupied(column, row)
                && footprint.overlaps(&OrientedBox::new(grid.cell_center(column, row), 0.0, cell_m, cell_m))
        })
    })
}

/// The brute-force reference test: does the rectangle touch any occupied cell or leave the grid?
/// Slow; for tests and debugging.
#[must_use]
pub fn collides_brute_force(grid: &OccupancyGrid, footprint: &OrientedBox) -> bool {
    let size = grid.size_m();
    if footprint.corners().iter().any(|c| {
        let r = *c - grid.origin();
        !(r.x >= 0.0 && r.y >= 0.0 && r.x < size.x && r.y < size.y)
    }) {
        return true;
    }
    let cell_size_m = grid.cell_size_m();
    (0..grid.rows()).any(|row| {
        (0..grid.columns()).any(|column| {
            grid.is_occupied(column, row)
                && footprint.overlaps(&OrientedBox::new(grid.cell_center(column, row), 0.0, cell_size_m, cell_size_m))
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn distance_transform_of_one_obstacle() {
        let mut grid = OccupancyGrid::new_free(5, 4, 0.5, Vec2::ZERO).unwrap();
        assert!(distance_transform(&grid).iter().all(|d| d.is_infinite()));
        grid.set_occupied(1, 1, true);
        let field = distance_transform(&grid);
        assert_eq!(field[grid.index(1, 1)], 0.0);
        assert!((field[grid.index(4, 3)] - 0.5 * 13f64.sqrt()).abs() < 1e-12);
        assert!((field[grid.index(0, 0)] - 0.5 * 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn footprint_against_a_wall() {
        let mut grid = OccupancyGrid::new_free(40, 40, 0.25, Vec2::ZERO).unwrap();
        for row in 0..40 {
            grid.set_occupied(20, row, true);
        }
        let checker = CollisionChecker::new(&grid, Footprint { front_m: 3.3, rear_m: 1.0, width_m: 2.0 });
        assert!(checker.is_free(&Pose2::new(1.2, 5.0, 0.0)));
        // The wall spans x in [5.0, 5.25): the front at 1.5 + 3.3 = 4.8 is clear, 1.8 + 3.3 is not.
        assert!(checker.is_free(&Pose2::new(1.5, 5.0, 0.0)));
        assert!(!checker.is_free(&Pose2::new(1.8, 5.0, 0.0)));
        assert!(!checker.is_free(&Pose2::new(0.5, 5.0, 0.0)), "the rear leaves the grid");
        assert!(!checker.is_free(&Pose2::new(f64::NAN, 5.0, 0.0)));
    }

    #[test]
    fn footprint_collides_against_a_wall_and_the_edges() {
        let mut grid = OccupancyGrid::new_free(40, 40, 0.25, Vec2::ZERO).unwrap();
        for row in 0..40 {
            grid.set_occupied(20, row, true);
        }
        let footprint = Footprint { front_m: 3.3, rear_m: 1.0, width_m: 2.0 };
        // The wall spans x in [5.0, 5.25): the front at 1.5 + 3.3 = 4.8 is clear, 1.8 + 3.3 is not.
        assert!(!footprint_collides(&grid, &footprint.at(&Pose2::new(1.5, 5.0, 0.0))));
        assert!(footprint_collides(&grid, &footprint.at(&Pose2::new(1.8, 5.0, 0.0))));
        assert!(footprint_collides(&grid, &footprint.at(&Pose2::new(0.5, 5.0, 0.0))), "the rear leaves the grid");
        assert!(footprint_collides(&grid, &footprint.at(&Pose2::new(1.5, 9.5, 0.0))), "a side leaves the grid");
        assert!(footprint_collides(&grid, &footprint.at(&Pose2::new(f64::NAN, 5.0, 0.0))));
        // Past the wall, turned: clear, until it swings into the wall.
        assert!(!footprint_collides(&grid, &footprint.at(&Pose2::new(7.0, 3.0, 1.2))));
        assert!(footprint_collides(&grid, &footprint.at(&Pose2::new(7.0, 3.0, 2.6))));
        // A box inside a single occupied cell collides; the same box one cell over does not.
        let mut single = OccupancyGrid::new_free(4, 4, 1.0, Vec2::new(-2.0, -2.0)).unwrap();
        single.set_occupied(1, 1, true);
        let tiny = |x: f64, y: f64| OrientedBox::new(Vec2::new(x, y), 0.3, 0.2, 0.2);
        assert!(footprint_collides(&single, &tiny(-0.5, -0.5)));
        assert!(!footprint_collides(&single, &tiny(0.5, -0.5)));
    }

    proptest! {
        #[test]
        fn footprint_collides_agrees_with_brute_force(
            seed in 0u64..1000, x in -1.0f64..11.0, y in -1.0f64..11.0, h in -3.2f64..3.2,
            front_m in 0.1f64..3.0, rear_m in 0.0f64..1.5, width_m in 0.1f64..2.5,
        ) {
            let mut grid = OccupancyGrid::new_free(20, 20, 0.5, Vec2::ZERO).unwrap();
            let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            for _ in 0..12 {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                grid.set_occupied((state >> 33) as usize % 20, (state >> 45) as usize % 20, true);
            }
            let footprint = Footprint { front_m, rear_m, width_m }.at(&Pose2::new(x, y, h));
            prop_assert_eq!(footprint_collides(&grid, &footprint), collides_brute_force(&grid, &footprint));
        }

        #[test]
        fn exact_check_agrees_with_brute_force(
            seed in 0u64..1000, x in 0.0f64..10.0, y in 0.0f64..10.0, h in -3.2f64..3.2,
        ) {
            let mut grid = OccupancyGrid::new_free(20, 20, 0.5, Vec2::ZERO).unwrap();
            let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            for _ in 0..12 {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                grid.set_occupied((state >> 33) as usize % 20, (state >> 45) as usize % 20, true);
            }
            let footprint = Footprint { front_m: 1.6, rear_m: 0.4, width_m: 1.0 };
            let checker = CollisionChecker::new(&grid, footprint);
            let pose = Pose2::new(x, y, h);
            let brute = collides_brute_force(&grid, &footprint.at(&pose));
            // Never free when the reference collides; the converse may differ only by touching.
            if brute {
                prop_assert!(!checker.is_free(&pose));
            } else {
                let grown = OrientedBox { half_length_m: 1.0 + 1e-6, half_width_m: 0.5 + 1e-6, ..footprint.at(&pose) };
                prop_assert!(checker.is_free(&pose) || collides_brute_force(&grid, &grown));
            }
        }
    }
}
