//! The mapper's configuration: the grid's geometry ([`GridGeometry`]), the inverse sensor model
//! in log-odds ([`InverseSensorModel`]), and the typed errors for a bad configuration
//! ([`MapperConfigError`]) and a bad scan ([`ScanError`]). Read [`super`] for how they are used.

use common::geometry::{Pose2, Vec2};
use common::maps::OccupancyGrid;
use common::scan::CellState;
use serde::{Deserialize, Serialize};

/// Where the map's cells are: the same layout as an [`OccupancyGrid`] (cell (c, r) covers
/// [c, c+1) x [r, r+1) cell sizes from the origin), so a map can be compared cell by cell with
/// the true grid of a simulated world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridGeometry {
    /// Number of columns (cells along x), at least 1.
    pub columns: usize,
    /// Number of rows (cells along y), at least 1.
    pub rows: usize,
    /// Edge length of a cell, metres (positive).
    pub cell_size_m: f64,
    /// The map position of the corner of cell (0, 0).
    pub origin: Vec2,
}

impl GridGeometry {
    /// The geometry of an existing grid.
    #[must_use]
    pub fn of(grid: &OccupancyGrid) -> Self {
        Self { columns: grid.columns(), rows: grid.rows(), cell_size_m: grid.cell_size_m(), origin: grid.origin() }
    }

    /// Checks the sizes; the cell count must fit in a `u32`.
    pub fn validate(&self) -> Result<(), MapperConfigError> {
        if self.columns == 0 {
            return Err(MapperConfigError::OutOfRange { field: "columns", value: 0.0, expected: "at least 1" });
        }
        if self.rows == 0 {
            return Err(MapperConfigError::OutOfRange { field: "rows", value: 0.0, expected: "at least 1" });
        }
        let cells = self.columns.checked_mul(self.rows).filter(|&cells| u32::try_from(cells).is_ok());
        if cells.is_none() {
            return Err(MapperConfigError::OutOfRange {
                field: "rows",
                value: self.rows as f64,
                expected: "such that columns * rows < 2^32",
            });
        }
        finite("cell_size_m", self.cell_size_m)?;
        if !(self.cell_size_m > 0.0) {
            return Err(MapperConfigError::OutOfRange {
                field: "cell_size_m",
                value: self.cell_size_m,
                expected: "positive",
            });
        }
        finite("origin.x", self.origin.x)?;
        finite("origin.y", self.origin.y)
    }

    /// Number of cells.
    #[must_use]
    pub fn cell_count(&self) -> usize {
        self.columns * self.rows
    }

    /// The cell containing a map point, or `None` outside the grid or for a non-finite point.
    #[must_use]
    pub fn cell_of(&self, point: Vec2) -> Option<(usize, usize)> {
        let relative = (point - self.origin) / self.cell_size_m;
        if !relative.is_finite() || relative.x < 0.0 || relative.y < 0.0 {
            return None;
        }
        let (column, row) = (relative.x.floor() as usize, relative.y.floor() as usize);
        (column < self.columns && row < self.rows).then_some((column, row))
    }

    /// The centre of a cell in map coordinates.
    #[must_use]
    pub fn cell_center(&self, column: usize, row: usize) -> Vec2 {
        self.origin + (Vec2::new(column as f64, row as f64) + 0.5) * self.cell_size_m
    }
}

/// The inverse sensor model of a range beam in log-odds (Thrun, Burgard and Fox, "Probabilistic
/// Robotics", 2005, ch. 9: table 9.1's update `l = l + inverse_sensor_model - l0` and table
/// 9.2's model of a beam). The prior is p = 0.5 (`l0 = 0`), so the two evidence values are
/// what one scan adds to a cell it hit or saw through. A scenario can carry it (serde, missing
/// fields from [`Default`]); [`OccupancyMapper::new`](super::OccupancyMapper::new) validates it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InverseSensorModel {
    /// What a scan adds to a cell a beam ended in (positive), log-odds.
    pub hit_log_odds: f64,
    /// What a scan adds to a cell a beam crossed before its return (negative), log-odds.
    pub free_log_odds: f64,
    /// Lower clamp (negative): the most certain "free", so a cell can still change its mind.
    pub min_log_odds: f64,
    /// Upper clamp (positive): the most certain "occupied".
    pub max_log_odds: f64,
    /// A cell is [`CellState::Occupied`] when its log-odds are strictly above this (>= 0).
    pub occupied_above_log_odds: f64,
    /// A cell is [`CellState::Free`] when its log-odds are strictly below this (<= 0).
    pub free_below_log_odds: f64,
    /// Half-width of the band around a return that holds the obstacle's face, metres (>= 0;
    /// about 2.5 range-noise sigmas). The hit is the cell entered at the one cell boundary in
    /// the band (none when the band holds two: the beam passes a corner and the hit is
    /// ambiguous; the cell of the return when it holds none); free evidence ends at the band's
    /// near end. Made for worlds whose obstacles fill whole cells (the simulated grids); 0 gives
    /// the book's hit at the cell of the return, right for noise-free scans.
    pub range_tolerance_m: f64,
    /// Depth of an obstacle behind the hit, metres (>= 0): the cells the beam would enter
    /// within this distance after the hit are occupied too. 0 marks only the cell of the hit.
    pub hit_thickness_m: f64,
}

impl Default for InverseSensorModel {
    /// p(occupied | hit) = 0.7 and p(occupied | seen through) = 0.4 (log-odds 0.85 and -0.41),
    /// clamped to p in [0.12, 0.97]; one hit makes a cell occupied, one look through it free;
    /// a 5 cm range tolerance (2.5 sigmas of the default scanner's noise).
    fn default() -> Self {
        Self {
            hit_log_odds: 0.85,
            free_log_odds: -0.4,
            min_log_odds: -2.0,
            max_log_odds: 3.5,
            occupied_above_log_odds: 0.5,
            free_below_log_odds: -0.2,
            range_tolerance_m: 0.05,
            hit_thickness_m: 0.0,
        }
    }
}

impl InverseSensorModel {
    /// Checks signs and order: `min < free_below <= 0 <= occupied_above < max`, hit > 0,
    /// free < 0, tolerance and thickness >= 0, all finite. The prior (0) is then always Unknown, and both
    /// Free and Occupied are reachable.
    pub fn validate(&self) -> Result<(), MapperConfigError> {
        for (field, value) in [
            ("hit_log_odds", self.hit_log_odds),
            ("free_log_odds", self.free_log_odds),
            ("min_log_odds", self.min_log_odds),
            ("max_log_odds", self.max_log_odds),
            ("occupied_above_log_odds", self.occupied_above_log_odds),
            ("free_below_log_odds", self.free_below_log_odds),
            ("range_tolerance_m", self.range_tolerance_m),
            ("hit_thickness_m", self.hit_thickness_m),
        ] {
            finite(field, value)?;
        }
        let check = |ok: bool, field: &'static str, value: f64, expected: &'static str| {
            if ok { Ok(()) } else { Err(MapperConfigError::OutOfRange { field, value, expected }) }
        };
        check(self.hit_log_odds > 0.0, "hit_log_odds", self.hit_log_odds, "positive")?;
        check(self.free_log_odds < 0.0, "free_log_odds", self.free_log_odds, "negative")?;
        check(self.range_tolerance_m >= 0.0, "range_tolerance_m", self.range_tolerance_m, ">= 0")?;
        check(self.hit_thickness_m >= 0.0, "hit_thickness_m", self.hit_thickness_m, ">= 0")?;
        check(
            self.free_below_log_odds <= 0.0,
            "free_below_log_odds",
            self.free_below_log_odds,
            "<= 0 (the prior is unknown)",
        )?;
        check(
            self.occupied_above_log_odds >= 0.0,
            "occupied_above_log_odds",
            self.occupied_above_log_odds,
            ">= 0 (the prior is unknown)",
        )?;
        check(
            self.min_log_odds < self.free_below_log_odds,
            "min_log_odds",
            self.min_log_odds,
            "below free_below_log_odds",
        )?;
        check(
            self.max_log_odds > self.occupied_above_log_odds,
            "max_log_odds",
            self.max_log_odds,
            "above occupied_above_log_odds",
        )
    }

    /// The state a cell with these log-odds is in.
    #[must_use]
    pub fn state(&self, log_odds: f64) -> CellState {
        if log_odds > self.occupied_above_log_odds {
            CellState::Occupied
        } else if log_odds < self.free_below_log_odds {
            CellState::Free
        } else {
            CellState::Unknown
        }
    }
}

/// A mapper configuration that cannot be used, naming the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MapperConfigError {
    /// A number that must be finite is not.
    #[error("mapping.{field}: must be finite, got {value}")]
    NotFinite {
        /// The offending field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A number outside its allowed range.
    #[error("mapping.{field}: must be {expected}, got {value}")]
    OutOfRange {
        /// The offending field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range, in words.
        expected: &'static str,
    },
}

impl MapperConfigError {
    /// The name of the offending field.
    #[must_use]
    pub fn field(&self) -> &'static str {
        match self {
            Self::NotFinite { field, .. } | Self::OutOfRange { field, .. } => field,
        }
    }
}

fn finite(field: &'static str, value: f64) -> Result<(), MapperConfigError> {
    if value.is_finite() { Ok(()) } else { Err(MapperConfigError::NotFinite { field, value }) }
}

/// Why a scan was not integrated (the map is then unchanged).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScanError {
    /// The sensor pose has a non-finite component.
    #[error("scan rejected: sensor pose {0:?} is not finite")]
    NonFinitePose(Pose2),
    /// A beam's direction is not finite (from `angle_min_rad` and `angle_increment_rad`).
    #[error("scan rejected: beam {beam} has a non-finite angle")]
    NonFiniteAngle {
        /// The first such beam.
        beam: usize,
    },
    /// The maximum range is not positive and finite.
    #[error("scan rejected: max_range_m must be positive and finite, got {0}")]
    MaxRange(f64),
    /// A range is not finite, negative, or beyond the maximum range.
    #[error("scan rejected: beam {beam} has range {range_m} m, outside [0, {max_range_m}]")]
    Range {
        /// The first such beam.
        beam: usize,
        /// Its range, metres.
        range_m: f64,
        /// The scan's maximum range, metres.
        max_range_m: f64,
    },
}
