//! Occupancy mapping of a world the car discovers as it drives (a maze, a street network it does
//! not know): [`OccupancyMapper`] turns range scans, taken at the poses the localization
//! *estimates*, into a log-odds occupancy grid whose cells are Free, Occupied or Unknown
//! ([`CellState`]; unknown is a third state, never free), and reports exactly which cells changed
//! state so the planner can replan on them.
//!
//! The update is the log-odds form of the binary Bayes filter with an inverse sensor model
//! (Thrun, Burgard and Fox, "Probabilistic Robotics", 2005, ch. 9, tables 9.1 and 9.2): each scan
//! adds `hit_log_odds` to the cells a beam ended in and `free_log_odds` to the cells a beam
//! crossed before its return (up to the maximum range for a beam without one), once per cell and
//! scan (a cell both hit and crossed by beams of one scan counts as hit), clamped to
//! [`InverseSensorModel::min_log_odds`, `max_log_odds`]. The book's model marks the cells
//! within half an obstacle depth of the measured range as hit; this one uses what a grid world
//! guarantees, that an obstacle's face is a cell boundary: the hit is the cell entered at the
//! boundary within [`InverseSensorModel::range_tolerance_m`] of the return, free evidence stops
//! before `range - tolerance`, and a band that holds two boundaries (a beam past a corner) gives
//! no hit at all. Noise within the tolerance then never marks the free cell before a wall
//! occupied, nor the wall free.
//!
//! Which cells a beam crossed is exact: the private `beam` module walks the grid and returns each
//! cell's entry and exit distance. A hit within [`OccupancyMapper::snap_m`] of a cell boundary
//! counts as the entry into the cell behind it, so a return that an exact ray cast reports at a
//! wall's face marks the wall and never the free cell before it: with noise-free scans from the
//! true pose and no hit thickness (with any range tolerance), every cell called Free is free and
//! every cell called Occupied is occupied (the property suite `tests/mapping_props.rs` checks
//! this on random grids).
//!
//! Start with [`OccupancyMapper::new`] and [`OccupancyMapper::integrate`]; the configuration and
//! errors are in [`model`].
//!
//! ```
//! use common::geometry::{Pose2, Vec2};
//! use common::scan::{CellState, RangeScan};
//! use common::time::Stamp;
//! use localization::mapping::{GridGeometry, InverseSensorModel, OccupancyMapper};
//!
//! let geometry = GridGeometry { columns: 40, rows: 40, cell_size_m: 0.25, origin: Vec2::new(-5.0, -5.0) };
//! let mut mapper = OccupancyMapper::new(geometry, InverseSensorModel::default()).expect("valid");
//! // One beam straight ahead from (0.1, 0.1), returning from a wall face at x = 2.
//! let scan = RangeScan {
//!     stamp: Stamp::ZERO,
//!     angle_min_rad: 0.0,
//!     angle_increment_rad: 0.01,
//!     max_range_m: 30.0,
//!     ranges_m: vec![Some(1.9)],
//! };
//! let changes = mapper.integrate(&scan, Pose2::new(0.1, 0.1, 0.0)).expect("a valid scan");
//! assert_eq!(changes.len(), 9); // columns 20 to 27 free, column 28 occupied, all in row 20
//! assert_eq!(changes.last(), Some(&(28, 20, CellState::Occupied)));
//! assert_eq!(mapper.state(20, 21), CellState::Unknown);
//! ```

mod beam;
pub mod model;
mod prior;

#[cfg(test)]
mod tests;

use beam::{CrossedCell, crossed_cells};
use common::geometry::{OrientedBox, Pose2, Vec2};
use common::maps::OccupancyGrid;
use common::scan::{CellState, RangeScan};
pub use model::{GridGeometry, InverseSensorModel, MapperConfigError, ScanError};
pub use prior::PriorError;

/// A cell whose state changed: (column, row, new state).
pub type CellChange = (usize, usize, CellState);

/// The columns and rows (inclusive) spanned by the cells that got evidence in one scan.
#[derive(Debug, Clone, Copy)]
struct TouchedBox {
    first_column: usize,
    last_column: usize,
    first_row: usize,
    last_row: usize,
}

impl TouchedBox {
    fn include(touched: Option<Self>, column: usize, row: usize) -> Self {
        match touched {
            None => Self { first_column: column, last_column: column, first_row: row, last_row: row },
            Some(b) => Self {
                first_column: b.first_column.min(column),
                last_column: b.last_column.max(column),
                first_row: b.first_row.min(row),
                last_row: b.last_row.max(row),
            },
        }
    }
}

/// What to make of unknown cells when the map is exported as a binary grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnknownAs {
    /// Unknown cells are free (optimistic exploration).
    Free,
    /// Unknown cells are occupied (a planner that only drives where it has seen).
    Occupied,
}

/// The value of a cell in [`OccupancyMapper::ros_occupancy`]: ROS `nav_msgs/OccupancyGrid`'s
/// convention, a percentage of occupancy or -1 for unknown.
pub mod ros_value {
    /// A free cell.
    pub const FREE: i8 = 0;
    /// An occupied cell.
    pub const OCCUPIED: i8 = 100;
    /// An unknown cell.
    pub const UNKNOWN: i8 = -1;
}

/// A log-odds occupancy grid built from range scans.
#[derive(Debug, Clone)]
pub struct OccupancyMapper {
    geometry: GridGeometry,
    model: InverseSensorModel,
    snap_m: f64,
    log_odds: Vec<f64>,
    states: Vec<CellState>,
    // Scratch for one scan, kept between calls so integrating does not allocate per beam: the
    // scan in which each cell last got evidence, whether that evidence was a hit, the bounding
    // box (columns, rows; inclusive) of the cells with evidence in this scan, and one beam's
    // cells.
    mark_scan: Vec<u32>,
    mark_hit: Vec<bool>,
    scan_count: u32,
    touched_box: Option<TouchedBox>,
    beam_cells: Vec<CrossedCell>,
}

impl OccupancyMapper {
    /// An all-unknown map (log-odds 0), or the first bad field of the geometry or the model.
    pub fn new(geometry: GridGeometry, model: InverseSensorModel) -> Result<Self, MapperConfigError> {
        geometry.validate()?;
        model.validate()?;
        let cells = geometry.cell_count();
        Ok(Self {
            geometry,
            model,
            snap_m: 1e-9f64.min(1e-6 * geometry.cell_size_m),
            log_odds: vec![0.0; cells],
            states: vec![CellState::Unknown; cells],
            mark_scan: vec![0; cells],
            mark_hit: vec![false; cells],
            scan_count: 0,
            touched_box: None,
            beam_cells: Vec::new(),
        })
    }

    /// The grid's geometry.
    #[must_use]
    pub fn geometry(&self) -> &GridGeometry {
        &self.geometry
    }

    /// The inverse sensor model.
    #[must_use]
    pub fn model(&self) -> &InverseSensorModel {
        &self.model
    }

    /// How close to a cell boundary a return counts as on it, metres (1e-9 m, or a millionth
    /// of a cell for cells under 1 mm): far above the rounding of an exact ray cast, far below
    /// any range noise.
    #[must_use]
    pub fn snap_m(&self) -> f64 {
        self.snap_m
    }

    /// Adds one scan taken at `sensor_pose` (the sensor's pose in the map frame, from the
    /// localization estimate) and returns the cells whose state changed, each once, in row-major
    /// order (row 0 first, then by column). A scan with a non-finite pose, a non-finite beam
    /// angle, a bad maximum range or a range that is non-finite, negative or beyond the maximum
    /// range is rejected whole and changes nothing.
    pub fn integrate(&mut self, scan: &RangeScan, sensor_pose: Pose2) -> Result<Vec<CellChange>, ScanError> {
        check_scan(scan, &sensor_pose)?;
        self.begin_scan();
        let start = sensor_pose.position();
        for (beam, range_m) in scan.ranges_m.iter().enumerate() {
            let angle_rad = sensor_pose.heading_rad + scan.beam_angle_rad(beam);
            let (sin, cos) = angle_rad.sin_cos();
            self.add_beam(start, Vec2::new(cos, sin), *range_m, scan.max_range_m);
        }
        let (hit, free) = (self.model.hit_log_odds, self.model.free_log_odds);
        Ok(self.apply_touched(|was_hit, old| old + if was_hit { hit } else { free }))
    }

    /// Marks the cells whose centres lie under `footprint` (the car at the start, which stands on
    /// free ground) as certainly free (log-odds at the lower clamp) and returns the changes as
    /// [`integrate`](Self::integrate) does. A non-finite footprint changes nothing.
    pub fn seed_free(&mut self, footprint: &OrientedBox) -> Vec<CellChange> {
        self.begin_scan();
        let corners = footprint.corners();
        if corners.iter().all(|corner| corner.is_finite()) {
            let low = corners.iter().fold(Vec2::INFINITY, |low, &corner| low.min(corner));
            let high = corners.iter().fold(Vec2::NEG_INFINITY, |high, &corner| high.max(corner));
            let geometry = self.geometry;
            // The columns (or rows) the footprint's bounding box spans, clipped to the grid.
            let span = |low: f64, high: f64, origin: f64, count: usize| {
                let first = ((low - origin) / geometry.cell_size_m).floor().max(0.0);
                let end = (((high - origin) / geometry.cell_size_m).floor() + 1.0).min(count as f64);
                if end > first { first as usize..end as usize } else { 0..0 }
            };
            let columns = span(low.x, high.x, geometry.origin.x, geometry.columns);
            let rows = span(low.y, high.y, geometry.origin.y, geometry.rows);
            if !columns.is_empty() && !rows.is_empty() {
                self.include(columns.start, rows.start);
                self.include(columns.end - 1, rows.end - 1);
            }
            for row in rows {
                for column in columns.clone() {
                    if footprint.contains(geometry.cell_center(column, row)) {
                        self.mark(column, row, false);
                    }
                }
            }
        }
        let min = self.model.min_log_odds;
        self.apply_touched(|_, _| min)
    }

    /// The state of a cell; [`CellState::Unknown`] outside the grid.
    #[must_use]
    pub fn state(&self, column: usize, row: usize) -> CellState {
        self.flat_index(column, row).map_or(CellState::Unknown, |index| self.states[index])
    }

    /// The state of every cell, row-major from row 0.
    #[must_use]
    pub fn states(&self) -> &[CellState] {
        &self.states
    }

    /// The log-odds of a cell; 0 (the prior) outside the grid.
    #[must_use]
    pub fn log_odds(&self, column: usize, row: usize) -> f64 {
        self.flat_index(column, row).map_or(0.0, |index| self.log_odds[index])
    }

    /// The log-odds of every cell, row-major from row 0.
    #[must_use]
    pub fn log_odds_cells(&self) -> &[f64] {
        &self.log_odds
    }

    /// The probability that a cell is occupied, `1 - 1 / (1 + exp(l))`; 0.5 outside the grid.
    #[must_use]
    pub fn probability(&self, column: usize, row: usize) -> f64 {
        1.0 - 1.0 / (1.0 + self.log_odds(column, row).exp())
    }

    /// The known map as a row-major array from row 0 (the lowest y), ROS
    /// `nav_msgs/OccupancyGrid` style ([`ros_value`]): 0 free, 100 occupied, -1 unknown. Ready for
    /// a `foxglove.Grid` message or an image layer.
    #[must_use]
    pub fn ros_occupancy(&self) -> Vec<i8> {
        self.states
            .iter()
            .map(|state| match state {
                CellState::Free => ros_value::FREE,
                CellState::Occupied => ros_value::OCCUPIED,
                CellState::Unknown => ros_value::UNKNOWN,
            })
            .collect()
    }

    /// The map as a binary grid for a planner: occupied cells occupied, free cells free, unknown
    /// cells as `unknown` says.
    #[must_use]
    pub fn to_occupancy_grid(&self, unknown: UnknownAs) -> OccupancyGrid {
        let GridGeometry { columns, rows, cell_size_m, origin } = self.geometry;
        let mut grid =
            OccupancyGrid::new_free(columns, rows, cell_size_m, origin).expect("the geometry was validated in new");
        for (index, state) in self.states.iter().enumerate() {
            let occupied = match state {
                CellState::Occupied => true,
                CellState::Free => false,
                CellState::Unknown => unknown == UnknownAs::Occupied,
            };
            grid.set_occupied(index % columns, index / columns, occupied);
        }
        grid
    }

    fn flat_index(&self, column: usize, row: usize) -> Option<usize> {
        (column < self.geometry.columns && row < self.geometry.rows).then(|| row * self.geometry.columns + column)
    }

    /// Starts collecting one scan's evidence.
    fn begin_scan(&mut self) {
        if self.scan_count == u32::MAX {
            self.mark_scan.fill(0);
            self.scan_count = 0;
        }
        self.scan_count += 1;
        self.touched_box = None;
    }

    /// Widens the current scan's box of touched cells to hold (column, row).
    fn include(&mut self, column: usize, row: usize) {
        self.touched_box = Some(TouchedBox::include(self.touched_box, column, row));
    }

    /// Records evidence for a cell in the current scan (a hit outweighs free evidence); the
    /// caller keeps the cell inside the touched box ([`Self::include`]).
    fn mark(&mut self, column: usize, row: usize, hit: bool) {
        let index = row * self.geometry.columns + column;
        if self.mark_scan[index] != self.scan_count {
            self.mark_scan[index] = self.scan_count;
            self.mark_hit[index] = hit;
        } else if hit {
            self.mark_hit[index] = true;
        }
    }

    /// Sets every cell with evidence in the current scan to `update(hit, log_odds)`, clamped,
    /// and returns the state changes in row-major order. (A pass over the touched cells'
    /// bounding box: cheaper than sorting them for a scanner's disc of cells.)
    fn apply_touched(&mut self, update: impl Fn(bool, f64) -> f64) -> Vec<CellChange> {
        let mut changes = Vec::new();
        let Some(touched) = self.touched_box.take() else {
            return changes;
        };
        let (min, max) = (self.model.min_log_odds, self.model.max_log_odds);
        for row in touched.first_row..=touched.last_row {
            let row_start = row * self.geometry.columns;
            for column in touched.first_column..=touched.last_column {
                let index = row_start + column;
                if self.mark_scan[index] != self.scan_count {
                    continue;
                }
                let new = update(self.mark_hit[index], self.log_odds[index]).clamp(min, max);
                self.log_odds[index] = new;
                let state = self.model.state(new);
                if state != self.states[index] {
                    self.states[index] = state;
                    changes.push((column, row, state));
                }
            }
        }
        changes
    }

    /// Collects one beam's evidence: free up to its return less the range tolerance (or up to its
    /// maximum range), a hit at the cell [`hit_cell`] picks and, with a hit thickness, at the
    /// cells behind it within the thickness.
    fn add_beam(&mut self, start: Vec2, direction: Vec2, range_m: Option<f64>, max_range_m: f64) {
        let snap_m = self.snap_m;
        let mut cells = std::mem::take(&mut self.beam_cells);
        // A beam's cells are monotone in column and row: its first and last cells span them.
        let span =
            |cells: &[CrossedCell]| cells.first().zip(cells.last()).map(|(a, b)| (a.column, a.row, b.column, b.row));
        match range_m {
            None => {
                // Every cell entered before the maximum range is free: an occupied one would have
                // returned the beam. Cells entered within the snap of it are left alone.
                let limit_m = max_range_m - snap_m;
                crossed_cells(&self.geometry, start, direction, limit_m, &mut cells);
                if let Some((c0, r0, c1, r1)) = span(&cells) {
                    self.include(c0, r0);
                    self.include(c1, r1);
                }
                for cell in cells.iter().filter(|cell| cell.t_in_m < limit_m) {
                    self.mark(cell.column, cell.row, false);
                }
            }
            Some(range_m) => {
                let (tolerance_m, thickness_m) = (self.model.range_tolerance_m, self.model.hit_thickness_m);
                let limit_m = range_m + tolerance_m + snap_m + thickness_m;
                let exit_m = crossed_cells(&self.geometry, start, direction, limit_m, &mut cells);
                if let Some((c0, r0, c1, r1)) = span(&cells) {
                    self.include(c0, r0);
                    self.include(c1, r1);
                }
                let hit = hit_cell(&cells, exit_m, range_m, tolerance_m, snap_m);
                // Free evidence ends before the band (and before the hit cell).
                let free_end = hit.map_or(cells.len(), |(hit_cell, _)| hit_cell);
                for cell in cells[..free_end].iter().filter(|cell| cell.t_in_m < range_m - tolerance_m) {
                    self.mark(cell.column, cell.row, false);
                }
                if let Some((hit_cell, hit_m)) = hit {
                    for (k, cell) in cells.iter().enumerate().skip(hit_cell) {
                        if k == hit_cell || cell.t_in_m < hit_m + thickness_m {
                            self.mark(cell.column, cell.row, true);
                        }
                    }
                }
            }
        }
        self.beam_cells = cells;
    }
}

/// Which of a beam's crossed cells its return at `range_m` came from, and the distance of the
/// hit. The band `range_m +- tolerance_m` (widened by `snap_m`) should hold the face of the
/// obstacle, a cell boundary:
/// - one boundary in the band: the cell entered there;
/// - two or more (the beam passes a corner): the one within `snap_m` of the return (an exact ray
///   cast reports the entry into the occupied cell), else none: the hit is ambiguous;
/// - none: the cell containing the return (the noise exceeded the tolerance, or the world's
///   obstacles do not fill whole cells).
///
/// `Some((cells.len(), _))` when the hit is beyond the grid (all cells are free); `None` for no
/// hit in the grid (before the beam enters it, or ambiguous).
fn hit_cell(
    cells: &[CrossedCell],
    exit_m: Option<f64>,
    range_m: f64,
    tolerance_m: f64,
    snap_m: f64,
) -> Option<(usize, f64)> {
    let first = cells.first()?;
    let (low_m, high_m) = (range_m - tolerance_m - snap_m, range_m + tolerance_m + snap_m);
    // The boundaries (cell entries, then the exit) increase along the beam and the band is at
    // its end: walk back from the end until below the band.
    let boundary = |k: usize| if k < cells.len() { cells[k].t_in_m } else { exit_m.unwrap_or(f64::INFINITY) };
    let last = if exit_m.is_some() { cells.len() } else { cells.len() - 1 };
    let (mut in_band, mut earliest, mut nearest) = (0usize, None, None::<(usize, f64, f64)>);
    for k in (0..=last).rev() {
        let t_m = boundary(k);
        if t_m < low_m {
            break;
        }
        if t_m <= high_m {
            in_band += 1;
            earliest = Some((k, t_m));
            let distance_m = (t_m - range_m).abs();
            if distance_m <= snap_m && nearest.is_none_or(|(_, _, best_m)| distance_m <= best_m) {
                nearest = Some((k, t_m, distance_m));
            }
        }
    }
    match in_band {
        1 => earliest,
        0 => {
            if range_m < first.t_in_m {
                return None;
            }
            let containing = cells.iter().position(|cell| range_m < cell.t_out_m).unwrap_or(cells.len());
            Some((containing, range_m))
        }
        _ => nearest.map(|(k, t_m, _)| (k, t_m)),
    }
}

/// Rejects a scan the mapper cannot use, before anything changes.
fn check_scan(scan: &RangeScan, sensor_pose: &Pose2) -> Result<(), ScanError> {
    if !sensor_pose.is_finite() {
        return Err(ScanError::NonFinitePose(*sensor_pose));
    }
    let max_range_m = scan.max_range_m;
    if !(max_range_m.is_finite() && max_range_m > 0.0) {
        return Err(ScanError::MaxRange(max_range_m));
    }
    for (beam, range_m) in scan.ranges_m.iter().enumerate() {
        if !(sensor_pose.heading_rad + scan.beam_angle_rad(beam)).is_finite() {
            return Err(ScanError::NonFiniteAngle { beam });
        }
        if let Some(range_m) = *range_m
            && !(range_m >= 0.0 && range_m <= max_range_m)
        {
            return Err(ScanError::Range { beam, range_m, max_range_m });
        }
    }
    Ok(())
}
