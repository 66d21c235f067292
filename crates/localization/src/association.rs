//! Nearest-landmark association: a sparse lookup grid built around the map's landmarks that
//! answers "which landmark is nearest to this map point" with one cell read and usually one
//! distance.
//!
//! Each stored cell holds the landmarks that can be nearest to *some* point of the cell: with
//! `c` the cell centre, `h` its half-diagonal and `d` the distance from `c` to its nearest
//! landmark, every landmark within `d + 2 h` of `c`, in index order. The nearest landmark of any
//! point `p` in the cell is in that set, because `|p - nearest(p)| <= |p - nearest(c)| <= d + h`;
//! the first of the set at the smallest distance (the lowest index on a tie) is the answer.
//!
//! Only the cells within the build margin of some landmark are stored (a square of cells
//! around each landmark, in an open-addressing hash table keyed by the cell's index in the grid
//! over the map's bounds grown by the margin), and their candidates are found among the
//! landmarks near that one (one k-d tree range query per landmark), so the build time and the
//! memory grow with the number of landmarks, not with the area of the map. A point inside the
//! bounds but in no stored cell is farther than the margin from every landmark: the gated
//! lookups answer "none" there, the exact ones ask the k-d tree and apply the same rule (the
//! lowest index among the nearest). Points outside the bounds fall back to the k-d tree.

use common::geometry::Vec2;
use common::maps::LandmarkMap;

/// Default lookup cell size, metres.
pub const DEFAULT_CELL_M: f64 = 1.0;

/// Exact nearest-landmark queries through a sparse grid around the landmarks (see the module
/// docs).
#[derive(Debug, Clone)]
pub struct NearestLandmarkLookup {
    map: LandmarkMap,
    positions: Vec<Vec2>,
    origin: Vec2,
    cell_m: f64,
    inv_cell_m: f64,
    margin_m: f64,
    columns: usize,
    columns_f: f64,
    rows_f: f64,
    /// Per stored cell (keyed by `row * columns + column`): a landmark index when the cell has a
    /// single candidate, else `LIST_FLAG + offset` into `lists`, which holds the count followed
    /// by the candidates.
    cells: CellTable,
    lists: Vec<u32>,
}

/// Marks a cell code as an offset into the candidate lists.
const LIST_FLAG: u32 = 1 << 31;
/// Most cells [`NearestLandmarkLookup::nearest_in_box`] reads.
pub const MAX_BOX_CELLS: usize = 16;
/// "No landmark" from [`NearestLandmarkLookup::nearest_index`].
pub const NO_LANDMARK: u32 = u32::MAX;
/// Most cells stored; the cell size grows when the landmarks would need more.
const MAX_CELLS: f64 = 4.0e6;

/// Where a point falls in the lookup grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum CellLookup {
    /// Outside the map's bounds grown by the margin (or not finite).
    Outside,
    /// Inside them but farther than the margin from every landmark.
    Empty,
    /// The nearest landmark.
    Found(u32),
}

/// An open-addressing (linear probing) hash table from a cell's grid index to its code.
#[derive(Debug, Clone, Default)]
struct CellTable {
    keys: Vec<u64>,
    codes: Vec<u32>,
    mask: usize,
    len: usize,
}

/// A free slot of [`CellTable`].
const EMPTY_KEY: u64 = u64::MAX;

impl CellTable {
    /// A table for up to `cells` entries at a load factor of at most one half.
    fn with_capacity(cells: usize) -> Self {
        let slots = cells.saturating_mul(2).max(2).next_power_of_two();
        Self { keys: vec![EMPTY_KEY; slots], codes: vec![0; slots], mask: slots - 1, len: 0 }
    }

    #[inline]
    fn slot_of(&self, key: u64) -> usize {
        // Fibonacci hashing: the high bits of the product mix the row and column bits.
        (key.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 32) as usize & self.mask
    }

    /// The slot holding `key`, or the free slot where it would go.
    #[inline]
    fn find(&self, key: u64) -> usize {
        let mut slot = self.slot_of(key);
        loop {
            let stored = self.keys[slot];
            if stored == key || stored == EMPTY_KEY {
                return slot;
            }
            slot = (slot + 1) & self.mask;
        }
    }

    #[inline]
    fn get(&self, key: u64) -> Option<u32> {
        let slot = self.find(key);
        (self.keys[slot] == key).then(|| self.codes[slot])
    }

    fn contains(&self, key: u64) -> bool {
        self.get(key).is_some()
    }

    fn insert(&mut self, key: u64, code: u32) {
        if 2 * (self.len + 1) > self.keys.len() {
            self.grow();
        }
        let slot = self.find(key);
        if self.keys[slot] == EMPTY_KEY {
            self.len += 1;
        }
        self.keys[slot] = key;
        self.codes[slot] = code;
    }

    fn grow(&mut self) {
        let old = std::mem::replace(self, Self::with_capacity(self.keys.len()));
        for (key, code) in old.keys.into_iter().zip(old.codes) {
            if key != EMPTY_KEY {
                self.insert(key, code);
            }
        }
    }
}

/// The first landmark of `candidates` (indices into `positions`) at the smallest distance from
/// `point`: the lowest index on a tie when `candidates` are in index order.
fn nearest_of(positions: &[Vec2], candidates: impl IntoIterator<Item = u32>, point: Vec2) -> u32 {
    let mut best = (NO_LANDMARK, f64::INFINITY);
    for index in candidates {
        let distance_squared = positions[index as usize].distance_squared(point);
        // The first candidate is taken even when its squared distance overflows (coordinates
        // beyond about 1e154 m), so a non-empty candidate list always names a landmark.
        if best.0 == NO_LANDMARK || distance_squared < best.1 {
            best = (index, distance_squared);
        }
    }
    best.0
}

/// Cells per side of the square of cells around one landmark.
fn cells_per_side(margin_m: f64, cell_m: f64) -> f64 {
    (2.0 * margin_m / cell_m).floor() + 2.0
}

impl NearestLandmarkLookup {
    /// Builds the lookup: square cells of `cell_m` (grown so that at most about 4 million cells
    /// are stored) over the map's bounds grown by `margin_m` on every side, stored where they
    /// are within `margin_m` of a landmark.
    #[must_use]
    pub fn new(map: LandmarkMap, cell_m: f64, margin_m: f64) -> Self {
        let positions: Vec<Vec2> = map.landmarks().iter().map(|l| l.position()).collect();
        let Some((lo, hi)) = map.bounds() else {
            return Self {
                map,
                positions,
                origin: Vec2::ZERO,
                cell_m: 1.0,
                inv_cell_m: 1.0,
                margin_m: 0.0,
                columns: 0,
                columns_f: 0.0,
                rows_f: 0.0,
                cells: CellTable::with_capacity(0),
                lists: Vec::new(),
            };
        };
        let margin_m = if margin_m.is_finite() { margin_m.max(0.0) } else { 0.0 };
        let origin = lo - Vec2::splat(margin_m);
        let extent = hi - lo + Vec2::splat(2.0 * margin_m);
        let mut cell_m = if cell_m.is_finite() && cell_m > 0.0 { cell_m } else { DEFAULT_CELL_M };
        // The grid index of a cell must fit the lookup's rounding (below 2^31 per axis).
        cell_m = cell_m.max(extent.x.max(extent.y) / f64::from(1u32 << 30));
        let landmark_count = positions.len() as f64;
        while landmark_count * cells_per_side(margin_m, cell_m).powi(2) > MAX_CELLS && 2.0 * margin_m >= cell_m {
            cell_m *= 1.25;
        }
        let columns = (extent.x / cell_m).floor() as usize + 1;
        let rows = (extent.y / cell_m).floor() as usize + 1;
        let mut lookup = Self {
            map,
            positions,
            origin,
            cell_m,
            inv_cell_m: 1.0 / cell_m,
            margin_m,
            columns,
            columns_f: columns as f64,
            rows_f: rows as f64,
            cells: CellTable::with_capacity(
                (landmark_count * cells_per_side(margin_m, cell_m).powi(2)).min(columns as f64 * rows as f64) as usize,
            ),
            lists: Vec::new(),
        };
        lookup.store_cells_near_landmarks();
        lookup
    }

    /// Stores every cell that meets the square of side `2 margin` around a landmark.
    fn store_cells_near_landmarks(&mut self) {
        let half_diagonal_m = 0.5 * self.cell_m * std::f64::consts::SQRT_2;
        // A little more than the margin, so that rounding cannot leave out a cell a point within
        // the margin falls in.
        let reach_m = self.margin_m + 1e-6 * self.cell_m;
        // Centre to landmark of a stored cell, at most; the candidates of such a cell are within
        // twice that plus the cell's 2 h of the landmark (see the module docs).
        let centre_m = std::f64::consts::SQRT_2 * (reach_m + 0.5 * self.cell_m);
        let local_radius_m = (2.0 * centre_m + 2.0 * half_diagonal_m) * (1.0 + 1e-9) + 1e-6 * self.cell_m;
        let max_column = self.columns as f64 - 1.0;
        let max_row = self.rows_f - 1.0;
        let mut candidates = Vec::new();
        for index in 0..self.positions.len() {
            let landmark = self.positions[index];
            let near = self.map.within(landmark, local_radius_m);
            let cell_range = |value: f64, origin: f64, max: f64| {
                let first = ((value - reach_m - origin) * self.inv_cell_m).floor().clamp(0.0, max);
                let last = ((value + reach_m - origin) * self.inv_cell_m).floor().clamp(0.0, max);
                (first as usize, last as usize)
            };
            let (c0, c1) = cell_range(landmark.x, self.origin.x, max_column);
            let (r0, r1) = cell_range(landmark.y, self.origin.y, max_row);
            for row in r0..=r1 {
                for column in c0..=c1 {
                    let key = (row * self.columns + column) as u64;
                    if self.cells.contains(key) {
                        continue;
                    }
                    let centre = self.origin + (Vec2::new(column as f64, row as f64) + 0.5) * self.cell_m;
                    let nearest = nearest_of(&self.positions, near.iter().map(|&i| i as u32), centre);
                    let distance_squared = self.positions[nearest as usize].distance_squared(centre);
                    // A small slack keeps rounding from dropping a tie.
                    let radius = distance_squared.sqrt() + 2.0 * half_diagonal_m + 1e-6 * self.cell_m;
                    let radius_squared = radius * radius;
                    candidates.clear();
                    candidates.extend(
                        near.iter()
                            .map(|&i| i as u32)
                            .filter(|&i| self.positions[i as usize].distance_squared(centre) <= radius_squared),
                    );
                    let code = if let [single] = candidates[..] {
                        single
                    } else {
                        let code = LIST_FLAG + self.lists.len() as u32;
                        self.lists.push(candidates.len() as u32);
                        self.lists.extend_from_slice(&candidates);
                        code
                    };
                    self.cells.insert(key, code);
                }
            }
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

    /// The grid's answer for (`x`, `y`). One hash probe in the common case.
    #[inline]
    fn grid_lookup(&self, x: f64, y: f64) -> CellLookup {
        let fx = (x - self.origin.x) * self.inv_cell_m;
        let fy = (y - self.origin.y) * self.inv_cell_m;
        // NaN fails the comparisons and is rejected.
        if !(fx >= 0.0 && fy >= 0.0 && fx < self.columns_f && fy < self.rows_f) {
            return CellLookup::Outside;
        }
        // floor() of a value in [0, 2^31) without the saturating float-to-int conversion:
        // adding 1.5 * 2^52 rounds to an integer in the low mantissa bits. Rounding fx - 0.5
        // to nearest can differ from floor(fx) only exactly on a cell edge, where the
        // neighbouring cell's candidates are valid too (the build adds a slack).
        const ROUND: f64 = 6_755_399_441_055_744.0;
        let column = ((fx - 0.5) + ROUND).to_bits() as u32 as usize;
        let row = ((fy - 0.5) + ROUND).to_bits() as u32 as usize;
        match self.cells.get((row * self.columns + column) as u64) {
            None => CellLookup::Empty,
            Some(code) if code < LIST_FLAG => CellLookup::Found(code),
            Some(code) => CellLookup::Found(self.nearest_in_list((code - LIST_FLAG) as usize, Vec2::new(x, y))),
        }
    }

    /// The index of the landmark nearest to (`x`, `y`) (the lowest index on a tie inside the
    /// map's bounds grown by the margin; the k-d tree's choice outside them), or [`NO_LANDMARK`]
    /// for an empty map or a non-finite point. One cell read near the landmarks, the k-d tree
    /// elsewhere.
    #[inline]
    #[must_use]
    pub fn nearest_index(&self, x: f64, y: f64) -> u32 {
        match self.grid_lookup(x, y) {
            CellLookup::Found(index) => index,
            CellLookup::Empty => self.nearest_by_tree(Vec2::new(x, y)),
            CellLookup::Outside => self.map.nearest(Vec2::new(x, y)).map_or(NO_LANDMARK, |(index, _)| index as u32),
        }
    }

    /// The grid's rule (the first in index order among the nearest) through the k-d tree, for a
    /// point inside the bounds that no stored cell covers.
    fn nearest_by_tree(&self, point: Vec2) -> u32 {
        let Some((_, distance_squared)) = self.map.nearest(point) else { return NO_LANDMARK };
        let radius = distance_squared.sqrt() * (1.0 + 1e-9) + 1e-9;
        nearest_of(&self.positions, self.map.within(point, radius).into_iter().map(|i| i as u32), point)
    }

    /// Like [`nearest_index`](Self::nearest_index) but without the k-d tree: a point farther
    /// than the build margin from every landmark may give [`NO_LANDMARK`]. For a gated residual
    /// (gate no larger than the margin) the answer is therefore the same as the exact one.
    #[inline]
    #[must_use]
    pub fn nearest_index_within_margin(&self, x: f64, y: f64) -> u32 {
        match self.grid_lookup(x, y) {
            CellLookup::Found(index) => index,
            CellLookup::Empty | CellLookup::Outside => NO_LANDMARK,
        }
    }

    /// The landmark that is the unique nearest one to every point of the axis-aligned box
    /// `[lo, hi]`, when the grid shows it cheaply: the box lies inside the grid, covers at most
    /// [`MAX_BOX_CELLS`] cells and each of them is stored with that landmark as its only
    /// candidate. `None` otherwise (the caller then asks point by point). A particle cloud is
    /// usually much smaller than the spacing of the landmarks, so one answer serves the whole
    /// cloud.
    #[must_use]
    pub fn nearest_in_box(&self, lo: Vec2, hi: Vec2) -> Option<u32> {
        self.single_candidate_in_box(lo, hi, false)
    }

    /// Like [`nearest_in_box`](Self::nearest_in_box), but cells that are not stored (farther
    /// than the margin from every landmark) do not count against the answer: it is the nearest
    /// landmark of every point of the box within the margin of some landmark, as
    /// [`nearest_index_within_margin`](Self::nearest_index_within_margin) would answer, and
    /// farther than the margin from the others. For a gated residual (gate no larger than the
    /// margin) every point of the box therefore gets the residual it would get point by point.
    #[must_use]
    pub fn nearest_in_box_within_margin(&self, lo: Vec2, hi: Vec2) -> Option<u32> {
        self.single_candidate_in_box(lo, hi, true)
    }

    fn single_candidate_in_box(&self, lo: Vec2, hi: Vec2, skip_empty: bool) -> Option<u32> {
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
        let mut answer = None;
        for row in r0..=r1 {
            for column in c0..=c1 {
                match self.cells.get((row * self.columns + column) as u64) {
                    None if skip_empty => {}
                    Some(code) if code < LIST_FLAG && answer.is_none_or(|first| first == code) => answer = Some(code),
                    _ => return None,
                }
            }
        }
        answer
    }

    /// The margin the grid was built with, metres.
    #[must_use]
    pub fn margin_m(&self) -> f64 {
        self.margin_m
    }

    /// Number of cells stored.
    #[must_use]
    pub fn stored_cells(&self) -> usize {
        self.cells.len
    }

    /// Heap memory of the grid (the hash table and the candidate lists), bytes.
    #[must_use]
    pub fn grid_bytes(&self) -> usize {
        self.cells.keys.capacity() * size_of::<u64>()
            + self.cells.codes.capacity() * size_of::<u32>()
            + self.lists.capacity() * size_of::<u32>()
    }

    fn nearest_in_list(&self, offset: usize, point: Vec2) -> u32 {
        let count = self.lists[offset] as usize;
        nearest_of(&self.positions, self.lists[offset + 1..offset + 1 + count].iter().copied(), point)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::maps::Landmark;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The exact answer: the lowest index among the landmarks at the smallest distance.
    fn brute_force_nearest(positions: &[Vec2], point: Vec2) -> (u32, f64) {
        let mut best = (NO_LANDMARK, f64::INFINITY);
        for (index, position) in positions.iter().enumerate() {
            let distance_squared = position.distance_squared(point);
            if distance_squared < best.1 {
                best = (index as u32, distance_squared);
            }
        }
        best
    }

    /// Checks every query of `lookup` at `point` against brute force (inside the grid over the
    /// map's bounds grown by the margin) or the k-d tree (outside it, where the lookup defers to
    /// the tree's choice, as the dense grid did).
    fn check(lookup: &NearestLandmarkLookup, point: Vec2) {
        let map = lookup.map();
        // The grid spans the bounds grown by the margin, rounded up to whole cells.
        let inside = lookup.grid_lookup(point.x, point.y) != CellLookup::Outside;
        let (exact_index, exact_distance) = if inside {
            brute_force_nearest(lookup.positions(), point)
        } else {
            let (index, distance) = map.nearest(point).unwrap();
            (index as u32, distance)
        };
        let (index, distance) = lookup.nearest(point).unwrap();
        assert_eq!((index as u32, distance), (exact_index, exact_distance), "nearest at {point}");
        assert_eq!(lookup.nearest_index(point.x, point.y), exact_index, "nearest_index at {point}");
        let gated = lookup.nearest_index_within_margin(point.x, point.y);
        if gated == NO_LANDMARK {
            assert!(exact_distance.sqrt() >= lookup.margin_m(), "none within the margin at {point}");
        } else {
            assert_eq!(gated, exact_index, "within the margin at {point}");
        }
    }

    #[test]
    fn lookup_agrees_with_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let landmarks =
            (0..60).map(|id| Landmark { id, x_m: rng.random_range(-50.0..80.0), y_m: rng.random_range(-20.0..30.0) });
        let lookup = NearestLandmarkLookup::new(LandmarkMap::new(landmarks.collect()), 1.5, 5.0);
        for _ in 0..20_000 {
            check(&lookup, Vec2::new(rng.random_range(-70.0..100.0), rng.random_range(-40.0..50.0)));
        }
        // Near the landmarks, where the stored cells answer.
        for _ in 0..20_000 {
            let landmark = lookup.positions()[rng.random_range(0..60)];
            check(&lookup, landmark + Vec2::new(rng.random_range(-6.0..6.0), rng.random_range(-6.0..6.0)));
        }
        assert!(lookup.nearest(Vec2::new(f64::NAN, 0.0)).is_none());
        assert_eq!(lookup.nearest_index_within_margin(f64::NAN, 0.0), NO_LANDMARK);
    }

    /// Regression guard for the tie-breaking: on a square lattice of landmarks (given in a
    /// shuffled order), points on cell edges and lattice midpoints are equally far from two or
    /// four landmarks, and the lowest index must win, as the dense grid chose.
    #[test]
    fn ties_go_to_the_lowest_index() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut points: Vec<(f64, f64)> =
            (0..12).flat_map(|i| (0..8).map(move |j| (i as f64 * 4.0, j as f64 * 4.0))).collect();
        for k in (1..points.len()).rev() {
            points.swap(k, rng.random_range(0..=k));
        }
        let landmarks = points.iter().enumerate().map(|(id, &(x_m, y_m))| Landmark { id: id as u32, x_m, y_m });
        for (cell_m, margin_m) in [(1.0, 1.2), (0.5, 3.0), (2.0, 0.0)] {
            let lookup = NearestLandmarkLookup::new(LandmarkMap::new(landmarks.clone().collect()), cell_m, margin_m);
            for i in -4..100 {
                for j in -4..70 {
                    check(&lookup, Vec2::new(f64::from(i) * 0.5, f64::from(j) * 0.5));
                }
            }
        }
    }

    /// A 10 km x 10 km map (100 km^2) with 40 000 landmarks: the grid holds only the cells near
    /// the landmarks (its build time is measured by the `lookup` benchmark).
    #[test]
    fn a_large_map_stores_only_the_cells_near_its_landmarks() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let landmarks = (0..40_000).map(|id| Landmark {
            id,
            x_m: rng.random_range(0.0..10_000.0),
            y_m: rng.random_range(0.0..10_000.0),
        });
        let (cell_m, margin_m) = (DEFAULT_CELL_M, 1.2);
        let lookup = NearestLandmarkLookup::new(LandmarkMap::new(landmarks.collect()), cell_m, margin_m);
        let per_landmark = cells_per_side(margin_m, cell_m).powi(2) as usize;
        assert!(lookup.stored_cells() <= 40_000 * per_landmark, "{} cells", lookup.stored_cells());
        assert!(lookup.grid_bytes() < 64 << 20, "{} bytes", lookup.grid_bytes());
        for _ in 0..2_000 {
            let landmark = lookup.positions()[rng.random_range(0..40_000)];
            check(&lookup, landmark + Vec2::new(rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0)));
            check(&lookup, Vec2::new(rng.random_range(-100.0..10_100.0), rng.random_range(-100.0..10_100.0)));
        }
    }

    #[test]
    fn a_box_answer_is_the_nearest_landmark_of_every_point_in_the_box() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let landmarks =
            (0..40).map(|id| Landmark { id, x_m: rng.random_range(-50.0..80.0), y_m: rng.random_range(-20.0..30.0) });
        let lookup = NearestLandmarkLookup::new(LandmarkMap::new(landmarks.collect()), 1.0, 5.0);
        let mut answered = 0;
        let positions = lookup.positions().to_vec();
        for _ in 0..5_000 {
            // Near a landmark: farther than the margin from all of them no cell is stored.
            let landmark = positions[rng.random_range(0..positions.len())];
            let lo = landmark + Vec2::new(rng.random_range(-4.5..2.0), rng.random_range(-4.5..2.0));
            let hi = lo + Vec2::new(rng.random_range(0.0..2.5), rng.random_range(0.0..2.5));
            let Some(index) = lookup.nearest_in_box(lo, hi) else { continue };
            answered += 1;
            for _ in 0..20 {
                let point = Vec2::new(rng.random_range(lo.x..=hi.x), rng.random_range(lo.y..=hi.y));
                assert_eq!(lookup.nearest_index_within_margin(point.x, point.y), index);
            }
        }
        assert!(answered > 1_000, "only {answered} boxes answered");
        // The relaxed query: every point of the box either has that landmark as its nearest
        // within the margin or none within the margin at all.
        let mut relaxed = 0;
        for _ in 0..5_000 {
            let landmark = positions[rng.random_range(0..positions.len())];
            let lo = landmark + Vec2::new(rng.random_range(-7.0..5.0), rng.random_range(-7.0..5.0));
            let hi = lo + Vec2::new(rng.random_range(0.0..2.5), rng.random_range(0.0..2.5));
            let strict = lookup.nearest_in_box(lo, hi);
            let Some(index) = lookup.nearest_in_box_within_margin(lo, hi) else {
                assert!(strict.is_none(), "a strict answer is a relaxed one");
                continue;
            };
            assert!(strict.is_none_or(|strict| strict == index));
            relaxed += usize::from(strict.is_none());
            for _ in 0..20 {
                let point = Vec2::new(rng.random_range(lo.x..=hi.x), rng.random_range(lo.y..=hi.y));
                let gated = lookup.nearest_index_within_margin(point.x, point.y);
                assert!(gated == index || gated == NO_LANDMARK, "{point}: {gated} in a box of {index}");
            }
        }
        assert!(relaxed > 100, "only {relaxed} boxes answered by the relaxed query alone");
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
