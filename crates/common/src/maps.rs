//! Maps: a [`LandmarkMap`] of point landmarks with a k-d tree for nearest-neighbour and range
//! queries, and an [`OccupancyGrid`] for the planners.
//!
//! Loaders read the Udacity `map_data.txt` format (x, y, id) and a CSV of 0 (free) / 1 (occupied);
//! both return [`DataError`]s that name the file and line.

use crate::error::{DataError, DataErrorKind, Separator, parse_columns, read_text};
use crate::geometry::Vec2;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One point landmark in the map frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Landmark {
    /// Identifier from the map file.
    pub id: u32,
    /// x position, metres.
    pub x_m: f64,
    /// y position, metres.
    pub y_m: f64,
}

impl Landmark {
    /// The position as a vector.
    #[must_use]
    pub fn position(&self) -> Vec2 {
        Vec2::new(self.x_m, self.y_m)
    }
}

/// A set of landmarks with a spatial index. May be empty (queries then find nothing).
#[derive(Clone, Serialize, Deserialize)]
#[serde(from = "Vec<Landmark>", into = "Vec<Landmark>")]
pub struct LandmarkMap {
    landmarks: Vec<Landmark>,
    tree: ImmutableKdTree<f64, 2>,
}

impl std::fmt::Debug for LandmarkMap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LandmarkMap").field("landmarks", &self.landmarks).finish_non_exhaustive()
    }
}

impl PartialEq for LandmarkMap {
    fn eq(&self, other: &Self) -> bool {
        self.landmarks == other.landmarks
    }
}

impl From<Vec<Landmark>> for LandmarkMap {
    fn from(landmarks: Vec<Landmark>) -> Self {
        Self::new(landmarks)
    }
}

impl From<LandmarkMap> for Vec<Landmark> {
    fn from(map: LandmarkMap) -> Self {
        map.landmarks
    }
}

impl LandmarkMap {
    /// Builds the map and its index. Landmarks with non-finite coordinates are dropped.
    #[must_use]
    pub fn new(mut landmarks: Vec<Landmark>) -> Self {
        landmarks.retain(|l| l.x_m.is_finite() && l.y_m.is_finite());
        let points: Vec<[f64; 2]> = landmarks.iter().map(|l| [l.x_m, l.y_m]).collect();
        let tree = ImmutableKdTree::new_from_slice(&points);
        Self { landmarks, tree }
    }

    /// Parses the Udacity format: one landmark per line, `x y id` separated by whitespace.
    pub fn parse_udacity(text: &str, file: &str) -> Result<Self, DataError> {
        let rows = parse_columns(text, file, Separator::Whitespace, ["x", "y", "id"])?;
        if rows.is_empty() {
            return Err(DataError::in_file(file, DataErrorKind::Invalid("the map has no landmarks".into())));
        }
        let mut landmarks = Vec::with_capacity(rows.len());
        for (line, [x_m, y_m, id]) in rows {
            if id.fract() != 0.0 || id < 0.0 || id > f64::from(u32::MAX) {
                return Err(DataError::at_line(
                    file,
                    line,
                    DataErrorKind::Invalid(format!("column 3 (id): expected a non-negative integer, found {id}")),
                ));
            }
            landmarks.push(Landmark { id: id as u32, x_m, y_m });
        }
        Ok(Self::new(landmarks))
    }

    /// Loads a Udacity `map_data.txt`.
    pub fn load_udacity(path: &Path) -> Result<Self, DataError> {
        Self::parse_udacity(&read_text(path)?, &path.display().to_string())
    }

    /// All landmarks, in file order.
    #[must_use]
    pub fn landmarks(&self) -> &[Landmark] {
        &self.landmarks
    }

    /// Number of landmarks.
    #[must_use]
    pub fn len(&self) -> usize {
        self.landmarks.len()
    }

    /// True when the map has no landmarks.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.landmarks.is_empty()
    }

    /// The index of the landmark nearest to `point` and the squared distance to it, or `None` for
    /// an empty map or a non-finite point.
    #[must_use]
    pub fn nearest(&self, point: Vec2) -> Option<(usize, f64)> {
        if self.landmarks.is_empty() || !point.is_finite() {
            return None;
        }
        let found = self.tree.nearest_one::<SquaredEuclidean>(&[point.x, point.y]);
        Some((found.item as usize, found.distance))
    }

    /// Indices of the landmarks within `radius_m` of `point` (inclusive), in index order.
    #[must_use]
    pub fn within(&self, point: Vec2, radius_m: f64) -> Vec<usize> {
        if self.landmarks.is_empty() || !point.is_finite() || !(radius_m >= 0.0) {
            return Vec::new();
        }
        let radius_squared = if radius_m.is_finite() { radius_m * radius_m } else { f64::MAX };
        let mut found: Vec<usize> = self
            .tree
            .within_unsorted::<SquaredEuclidean>(&[point.x, point.y], radius_squared)
            .into_iter()
            .map(|n| n.item as usize)
            .collect();
        found.sort_unstable();
        found
    }

    /// The axis-aligned bounding box of the landmarks as (min, max), or `None` when empty.
    #[must_use]
    pub fn bounds(&self) -> Option<(Vec2, Vec2)> {
        let first = self.landmarks.first()?.position();
        Some(self.landmarks.iter().fold((first, first), |(lo, hi), l| (lo.min(l.position()), hi.max(l.position()))))
    }
}

/// A 2-D occupancy grid: cell (column c, row r) covers x in [c, c+1) * size and y in
/// [r, r+1) * size from the origin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OccupancyGrid {
    cell_size_m: f64,
    origin: Vec2,
    columns: usize,
    rows: usize,
    occupied: Vec<bool>,
}

impl OccupancyGrid {
    /// A grid of `columns` x `rows` free cells. `None` when the size is zero or the cell size
    /// is not positive and finite.
    #[must_use]
    pub fn new_free(columns: usize, rows: usize, cell_size_m: f64, origin: Vec2) -> Option<Self> {
        let valid = columns > 0 && rows > 0 && cell_size_m.is_finite() && cell_size_m > 0.0 && origin.is_finite();
        valid.then(|| Self { cell_size_m, origin, columns, rows, occupied: vec![false; columns * rows] })
    }

    /// Parses a CSV of `0` (free) and `1` (occupied); line 1 is row 0 (the lowest y).
    pub fn parse_csv(text: &str, file: &str, cell_size_m: f64, origin: Vec2) -> Result<Self, DataError> {
        if !(cell_size_m.is_finite() && cell_size_m > 0.0) {
            return Err(DataError::in_file(
                file,
                DataErrorKind::Invalid(format!("cell size must be positive and finite, got {cell_size_m}")),
            ));
        }
        let mut occupied = Vec::new();
        let mut columns = None;
        let mut rows = 0;
        for (index, raw_line) in text.lines().enumerate() {
            let line = raw_line.trim();
            if line.is_empty() {
                continue;
            }
            let mut count = 0;
            for (column, field) in line.split(',').map(str::trim).enumerate() {
                let cell = match field {
                    "0" => false,
                    "1" => true,
                    other => {
                        return Err(DataError::at_line(
                            file,
                            index + 1,
                            DataErrorKind::Invalid(format!(
                                "column {}: expected 0 (free) or 1 (occupied), found '{other}'",
                                column + 1
                            )),
                        ));
                    }
                };
                occupied.push(cell);
                count += 1;
            }
            match columns {
                None => columns = Some(count),
                Some(expected) if expected != count => {
                    return Err(DataError::at_line(
                        file,
                        index + 1,
                        DataErrorKind::ExtraColumn { expected, found: count },
                    ));
                }
                Some(_) => {}
            }
            rows += 1;
        }
        let Some(columns) = columns else {
            return Err(DataError::in_file(file, DataErrorKind::Invalid("the grid is empty".into())));
        };
        Ok(Self { cell_size_m, origin, columns, rows, occupied })
    }

    /// Loads a grid CSV from a file.
    pub fn load_csv(path: &Path, cell_size_m: f64, origin: Vec2) -> Result<Self, DataError> {
        Self::parse_csv(&read_text(path)?, &path.display().to_string(), cell_size_m, origin)
    }

    /// Edge length of a cell, metres.
    #[must_use]
    pub fn cell_size_m(&self) -> f64 {
        self.cell_size_m
    }

    /// The map position of the corner of cell (0, 0).
    #[must_use]
    pub fn origin(&self) -> Vec2 {
        self.origin
    }

    /// Number of columns (cells along x).
    #[must_use]
    pub fn columns(&self) -> usize {
        self.columns
    }

    /// Number of rows (cells along y).
    #[must_use]
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Extent along x and y, metres.
    #[must_use]
    pub fn size_m(&self) -> Vec2 {
        Vec2::new(self.columns as f64, self.rows as f64) * self.cell_size_m
    }

    /// The flat index of a cell.
    #[must_use]
    pub fn index(&self, column: usize, row: usize) -> usize {
        row * self.columns + column
    }

    /// True when (column, row) is inside the grid and occupied. Cells outside count as occupied.
    #[must_use]
    pub fn is_occupied(&self, column: usize, row: usize) -> bool {
        column >= self.columns || row >= self.rows || self.occupied[self.index(column, row)]
    }

    /// Sets the state of a cell; out-of-range cells are ignored.
    pub fn set_occupied(&mut self, column: usize, row: usize, occupied: bool) {
        if column < self.columns && row < self.rows {
            let index = self.index(column, row);
            self.occupied[index] = occupied;
        }
    }

    /// Occupies the outermost ring of cells (a walled lot or maze).
    pub fn occupy_border(&mut self) {
        let (columns, rows) = (self.columns, self.rows);
        for column in 0..columns {
            self.set_occupied(column, 0, true);
            self.set_occupied(column, rows.saturating_sub(1), true);
        }
        for row in 0..rows {
            self.set_occupied(0, row, true);
            self.set_occupied(columns.saturating_sub(1), row, true);
        }
    }

    /// The occupancy of every cell, row-major from row 0.
    #[must_use]
    pub fn cells(&self) -> &[bool] {
        &self.occupied
    }

    /// The cell containing a map point, or `None` outside the grid (or for non-finite points).
    #[must_use]
    pub fn cell_of(&self, point: Vec2) -> Option<(usize, usize)> {
        let relative = (point - self.origin) / self.cell_size_m;
        if !relative.is_finite() || relative.x < 0.0 || relative.y < 0.0 {
            return None;
        }
        let (column, row) = (relative.x.floor() as usize, relative.y.floor() as usize);
        (column < self.columns && row < self.rows).then_some((column, row))
    }

    /// True when the point is inside the grid and in a free cell.
    #[must_use]
    pub fn is_free_at(&self, point: Vec2) -> bool {
        self.cell_of(point).is_some_and(|(c, r)| !self.is_occupied(c, r))
    }

    /// The centre of a cell in map coordinates.
    #[must_use]
    pub fn cell_center(&self, column: usize, row: usize) -> Vec2 {
        self.origin + (Vec2::new(column as f64, row as f64) + 0.5) * self.cell_size_m
    }
}

/// A polyline of a map that is not a Frenet road (a lot's outline, a junction's kerbs).
#[derive(Debug, Clone, PartialEq)]
pub struct MapLine {
    /// The points, in the map frame.
    pub points: Vec<crate::geometry::Vec2>,
    /// True for a boundary (drawn solid and thicker), false for a marking or an obstacle.
    pub edge: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn landmark_map_queries() {
        let map = LandmarkMap::parse_udacity("92.064\t-34.777\t1\n61.109 -47.132 2\n17.42 -4.5993 3\n", "m").unwrap();
        assert_eq!(map.len(), 3);
        let (index, distance_squared) = map.nearest(Vec2::new(60.0, -47.0)).unwrap();
        assert_eq!(map.landmarks()[index].id, 2);
        assert!((distance_squared - (1.109f64.powi(2) + 0.132f64.powi(2))).abs() < 1e-9);
        assert_eq!(map.within(Vec2::new(60.0, -40.0), 40.0), vec![0, 1]);
        assert!(LandmarkMap::new(Vec::new()).nearest(Vec2::ZERO).is_none());
        assert!(map.nearest(Vec2::new(f64::NAN, 0.0)).is_none());
        // Many coincident landmarks must not break the index.
        let stacked = LandmarkMap::new((0..100).map(|id| Landmark { id, x_m: 1.0, y_m: 1.0 }).collect());
        assert_eq!(stacked.within(Vec2::new(1.0, 1.0), 0.0).len(), 100);
    }

    #[test]
    fn landmark_map_errors() {
        let check = |text: &str, expected: &str| {
            assert_eq!(LandmarkMap::parse_udacity(text, "map_data.txt").unwrap_err().to_string(), expected);
        };
        check("", "map_data.txt: the map has no landmarks");
        check("1 2 1.5", "map_data.txt:1: column 3 (id): expected a non-negative integer, found 1.5");
        check("1 2 3\n1 inf 4", "map_data.txt:2: column 2 (y): value is not finite");
        let missing = LandmarkMap::load_udacity(Path::new("/nonexistent/map.txt")).unwrap_err();
        assert!(missing.to_string().starts_with("/nonexistent/map.txt: cannot read"));
    }

    #[test]
    fn grid_layout_and_errors() {
        let grid = OccupancyGrid::parse_csv("0,0,1\n1,0,0\n", "g.csv", 2.0, Vec2::new(-1.0, 0.0)).unwrap();
        assert_eq!((grid.columns(), grid.rows()), (3, 2));
        assert!(grid.is_occupied(2, 0) && grid.is_occupied(0, 1) && !grid.is_occupied(1, 1));
        assert_eq!(grid.cell_of(Vec2::new(3.5, 0.5)), Some((2, 0)));
        assert_eq!(grid.cell_of(Vec2::new(-1.5, 0.5)), None);
        assert!(!grid.is_free_at(Vec2::new(4.0, 1.0)));
        assert!(grid.is_free_at(Vec2::new(2.0, 3.0)));
        assert_eq!(grid.cell_center(1, 1), Vec2::new(2.0, 3.0));
        let check = |text: &str, expected: &str| {
            assert_eq!(OccupancyGrid::parse_csv(text, "g.csv", 1.0, Vec2::ZERO).unwrap_err().to_string(), expected);
        };
        check("", "g.csv: the grid is empty");
        check("0,1\n0", "g.csv:2: expected 2 columns, found 1");
        check("0,2", "g.csv:1: column 2: expected 0 (free) or 1 (occupied), found '2'");
        assert!(OccupancyGrid::parse_csv("0", "g.csv", 0.0, Vec2::ZERO).is_err());
    }
}
