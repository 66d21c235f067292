//! Nearest-landmark association: a lookup grid built from the map's k-d tree that answers
//! "which landmark is nearest to this map point" with one cell read and usually one distance.
//!
//! Each cell of the grid stores the landmarks that can be nearest to *some* point of the cell:
//! with `c` the cell centre, `h` its half-diagonal and `d` the distance from `c` to its nearest
//! landmark (a k-d tree query), every landmark within `d + 2 h` of `c` (a k-d tree range query).
//! The nearest landmark of any point `p` in the cell is in that set, because
//! `|p - nearest(p)| <= |p - nearest(c)| <= d + h`. Points outside the grid fall back to the
//! k-d tree. The answer is therefore always exact; the grid only removes the tree walk.

use common::geometry::Vec2;
use common::maps::LandmarkMap;

/// Default lookup cell size, metres.
pub const DEFAULT_CELL_M: f64 = 1.0;

/// Exact nearest-landmark queries through a precomputed grid over the map (see the module docs).
#[derive(Debug, Clone)]
pub struct NearestLandmarkLookup {
    map: LandmarkMap,
    positions: Vec<Vec2>,
    origin: Vec2,
    inv_cell_m: f64,
    margin_m: f64,
    columns: usize,
    columns_f: f64,
    rows_f: f64,
    /// Per cell (row-major): a landmark index when the cell has a single candidate, else
    /// `LIST_FLAG + offset` into `lists`, which holds the count followed by the candidates.
    cells: Vec<u32>,
    lists: Vec<u32>,
}

/// Marks a cell code as an offset into the candidate lists.
const LIST_FLAG: u32 = 1 << 31;
/// Most cells [`NearestLandmarkLookup::nearest_in_box`] reads.
pub const MAX_BOX_CELLS: usize = 16;
/// "No landmark" from [`NearestLandmarkLookup::nearest_index`].
pub const NO_LANDMARK: u32 = u32::MAX;

impl NearestLandmarkLookup {
    /// Builds the lookup over the map's bounds grown by `margin_m` on every side, with square
    /// cells of `cell_m` (clamped so the grid has at most about 4 million cells).
    #[must_use]
    pub fn new(map: LandmarkMap, cell_m: f64, margin_m: f64) -> Self {
        let positions: Vec<Vec2> = map.landmarks().iter().map(|l| l.position()).collect();
        let Some((lo, hi)) = map.bounds() else {
            return Self {
                map,
                positions,
                origin: Vec2::ZERO,
                inv_cell_m: 1.0,
                margin_m: 0.0,
                columns: 0,
                columns_f: 0.0,
                rows_f: 0.0,
                cells: Vec::new(),
                lists: Vec::new(),
            };
        };
        let margin_m = if margin_m.is_finite() { margin_m.max(0.0) } else { 0.0 };
        let origin = lo - Vec2::splat(margin_m);
        let extent = hi - lo + Vec2::splat(2.0 * margin_m);
        let mut cell_m = if cell_m.is_finite() && cell_m > 0.0 { cell_m } else { DEFAULT_CELL_M };
        const MAX_CELLS: f64 = 4.0e6;
        let cells_at = |size: f64| ((extent.x / size).floor() + 1.0) * ((extent.y / size).floor() + 1.0);
        if cells_at(cell_m) > MAX_CELLS {
            cell_m = (extent.x * extent.y / MAX_CELLS).sqrt().max(cell_m) * 1.01;
        }
        let columns = (extent.x / cell_m).floor() as usize + 1;
        let rows = (extent.y / cell_m).floor() as usize + 1;
        let half_diagonal_m = 0.5 * cell_m * std::f64::consts::SQRT_2;
        let mut cells = Vec::with_capacity(columns * rows);
        let mut lists = Vec::new();
        for row in 0..rows {
            for column in 0..columns {
                let center = origin + (Vec2::new(column as f64, row as f64) + 0.5) * cell_m;
                // A non-empty map always has a nearest landmark; a small slack keeps rounding from
                // dropping a tie.
                let distance_squared = map.nearest(center).map_or(0.0, |(_, d2)| d2);
                let radius = distance_squared.sqrt() + 2.0 * half_diagonal_m + 1e-6 * cell_m;
                let candidates = map.within(center, radius);
                if let [single] = candidates[..] {
                    cells.push(single as u32);
                } else {
                    cells.push(LIST_FLAG + lists.len() as u32);
                    lists.push(candidates.len() as u32);
                    lists.extend(candidates.iter().map(|&i| i as u32));
                }
            }
        }
        Self {
            map,
            positions,
            origin,
            inv_cell_m: 1.0 / cell_m,
            margin_m,
            columns,
            columns_f: columns as f64,
            rows_f: rows as f64,
            cells,
            lists,
        }
    }

    /// The map the lookup was built from.
    #[must_use]
    pub fn map(&self) -> &LandmarkMap {
        &self.map
    }

    /// Landmark positions, in map order.
    #[must_use]
    pub fn positions(&self) -> &[Vec2] {
        &self.positions
    }

    /// The index of the landmark nearest to `point` and its squared distance; `None` for an empty
    /// map or a non-finite point.
    #[must_use]
    pub fn nearest(&self, point: Vec2) -> Option<(usize, f64)> {
        let index = self.nearest_index(point.x, point.y);
        self.positions.get(index as usize).map(|p| (index as usize, p.distance_squared(point)))
    }

    /// The grid's answer for (`x`, `y`), or `None` when the point is outside the grid (or NaN).
    /// One cell read in the common case.
    #[inline]
    fn grid_lookup(&self, x: f64, y: f64) -> Option<u32> {
        let fx = (x - self.origin.x) * self.inv_cell_m;
        let fy = (y - self.origin.y) * self.inv_cell_m;
        // NaN fails the comparisons and is rejected.
        if !(fx >= 0.0 && fy >= 0.0 && fx < self.columns_f && fy < self.rows_f) {
            return None;
        }
        // floor() of a value in [0, 2^31) without the saturating float-to-int conversion:
        // adding 1.5 * 2^52 rounds to an integer in the low mantissa bits. Rounding fx - 0.5
        // to nearest can differ from floor(fx) only exactly on a cell edge, where the
        // neighbouring cell's candidates are valid too (the build adds a slack).
        const ROUND: f64 = 6_755_399_441_055_744.0;
        let column = ((fx - 0.5) + ROUND).to_bits() as u32 as usize;
        let row = ((fy - 0.5) + ROUND).to_bits() as u32 as usize;
        let &code = self.cells.get(row * self.columns + column)?;
        if code < LIST_FLAG {
            return Some(code);
        }
        Some(self.nearest_in_list((code - LIST_FLAG) as usize, Vec2::new(x, y)))
    }

    /// The index of the landmark nearest to (`x`, `y`), or [`NO_LANDMARK`] for an empty map or a
    /// non-finite point. The hot path of the particle weights: one cell read in the common case,
    /// the k-d tree outside the grid.
    #[inline]
    #[must_use]
    pub fn nearest_index(&self, x: f64, y: f64) -> u32 {
        self.grid_lookup(x, y)
            .unwrap_or_else(|| self.map.nearest(Vec2::new(x, y)).map_or(NO_LANDMARK, |(index, _)| index as u32))
    }

    /// Like [`nearest_index`](Self::nearest_index) but without the k-d tree fallback: a point
    /// outside the grid gives [`NO_LANDMARK`]. Such a point is farther than the build margin from
    /// every landmark, so for a gated residual (gate no larger than the margin) the answer is the
    /// same as the exact one.
    #[inline]
    #[must_use]
    pub fn nearest_index_within_margin(&self, x: f64, y: f64) -> u32 {
        self.grid_lookup(x, y).unwrap_or(NO_LANDMARK)
    }

    /// The landmark that is the unique nearest one to every point of the axis-aligned box
    /// `[lo, hi]`, when the grid shows it cheaply: the box lies inside the grid, covers at most
    /// [`MAX_BOX_CELLS`] cells and each of them has that landmark as its only candidate. `None`
    /// otherwise (the caller then asks point by point). A particle cloud is usually much smaller
    /// than the spacing of the landmarks, so one answer serves the whole cloud.
    #[must_use]
    pub fn nearest_in_box(&self, lo: Vec2, hi: Vec2) -> Option<u32> {
        let (fx0, fy0) = ((lo.x - self.origin.x) * self.inv_cell_m, (lo.y - self.origin.y) * self.inv_cell_m);
        let (fx1, fy1) = ((hi.x - self.origin.x) * self.inv_cell_m, (hi.y - self.origin.y) * self.inv_cell_m);
        // NaN fails the comparisons.
        if !(fx0 >= 0.0 && fy0 >= 0.0 && fx1 < self.columns_f && fy1 < self.rows_f && fx0 <= fx1 && fy0 <= fy1) {
            return None;
        }
        let (c0, c1) = (fx0.floor() as usize, fx1.floor() as usize);
        let (r0, r1) = (fy0.floor() as usize, fy1.floor() as usize);
        if (c1 - c0 + 1) * (r1 - r0 + 1) > MAX_BOX_CELLS {
            return None;
        }
        let first = *self.cells.get(r0 * self.columns + c0)?;
        if first >= LIST_FLAG {
            return None;
        }
        for row in r0..=r1 {
            let cells = self.cells.get(row * self.columns + c0..=row * self.columns + c1)?;
            if cells.iter().any(|&code| code != first) {
                return None;
            }
        }
        Some(first)
    }

    /// The margin the grid was built with, metres.
    #[must_use]
    pub fn margin_m(&self) -> f64 {
        self.margin_m
    }

    fn nearest_in_list(&self, offset: usize, point: Vec2) -> u32 {
        let count = self.lists[offset] as usize;
        let mut best = (NO_LANDMARK, f64::INFINITY);
        for &index in &self.lists[offset + 1..offset + 1 + count] {
            let distance_squared = self.positions[index as usize].distance_squared(point);
            if distance_squared < best.1 {
                best = (index, distance_squared);
            }
        }
        best.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::maps::Landmark;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn lookup_agrees_with_the_kd_tree() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let landmarks =
            (0..60).map(|id| Landmark { id, x_m: rng.random_range(-50.0..80.0), y_m: rng.random_range(-20.0..30.0) });
        let map = LandmarkMap::new(landmarks.collect());
        let lookup = NearestLandmarkLookup::new(map.clone(), 1.5, 5.0);
        for _ in 0..20_000 {
            let point = Vec2::new(rng.random_range(-70.0..100.0), rng.random_range(-40.0..50.0));
            let (fast_index, fast_distance) = lookup.nearest(point).unwrap();
            let (tree_index, tree_distance) = map.nearest(point).unwrap();
            assert!(
                (fast_distance - tree_distance).abs() <= 1e-9 * tree_distance.max(1.0),
                "{point}: {fast_index} vs {tree_index}"
            );
            let gated = lookup.nearest_index_within_margin(point.x, point.y);
            if gated == NO_LANDMARK {
                assert!(tree_distance.sqrt() >= lookup.margin_m(), "{point}");
            } else {
                assert_eq!(lookup.positions()[gated as usize].distance_squared(point), fast_distance);
            }
        }
        assert!(lookup.nearest(Vec2::new(f64::NAN, 0.0)).is_none());
    }

    #[test]
    fn a_box_answer_is_the_nearest_landmark_of_every_point_in_the_box() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let landmarks =
            (0..40).map(|id| Landmark { id, x_m: rng.random_range(-50.0..80.0), y_m: rng.random_range(-20.0..30.0) });
        let lookup = NearestLandmarkLookup::new(LandmarkMap::new(landmarks.collect()), 1.0, 5.0);
        let mut answered = 0;
        for _ in 0..5_000 {
            let lo = Vec2::new(rng.random_range(-60.0..90.0), rng.random_range(-30.0..40.0));
            let hi = lo + Vec2::new(rng.random_range(0.0..2.5), rng.random_range(0.0..2.5));
            let Some(index) = lookup.nearest_in_box(lo, hi) else { continue };
            answered += 1;
            for _ in 0..20 {
                let point = Vec2::new(rng.random_range(lo.x..=hi.x), rng.random_range(lo.y..=hi.y));
                assert_eq!(lookup.nearest_index_within_margin(point.x, point.y), index);
            }
        }
        assert!(answered > 1_000, "only {answered} boxes answered");
        let inside = Vec2::new(0.0, 0.0);
        assert!(lookup.nearest_in_box(inside, inside - Vec2::splat(0.1)).is_none(), "an inverted box");
        assert!(lookup.nearest_in_box(Vec2::new(f64::NAN, 0.0), inside).is_none());
        assert!(lookup.nearest_in_box(Vec2::splat(-1e6), inside).is_none(), "outside the grid");
    }

    #[test]
    fn empty_map_finds_nothing() {
        let lookup = NearestLandmarkLookup::new(LandmarkMap::new(Vec::new()), 1.0, 1.0);
        assert!(lookup.nearest(Vec2::ZERO).is_none());
    }
}
