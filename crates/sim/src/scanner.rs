//! The simulated 2-D range scanner: a fan of beams cast exactly against the true occupancy grid
//! of a world the car does not know (a maze, a street network), with Gaussian range noise from
//! the world's seeded stream. It produces the [`RangeScan`] that `localization::mapping` turns
//! into a map.
//!
//! Each beam walks the grid cell by cell (Amanatides and Woo, "A Fast Voxel Traversal Algorithm
//! for Ray Tracing", Eurographics 1987) and returns the exact distance at which it enters the
//! first occupied cell. Cell (c, r) is the half-open square [c, c+1) x [r, r+1) in cell units
//! (as [`OccupancyGrid::cell_of`] reads it); a beam through a grid vertex steps diagonally and
//! touches neither side cell. Space outside the grid is empty: a beam that leaves the grid gets
//! no return, and a sensor outside the grid sees the grid's walls from outside. (Unlike
//! [`OccupancyGrid::is_occupied`], which treats the outside as occupied for collision checks; a
//! world that should be walled in occupies its border, [`OccupancyGrid::occupy_border`].)
//! A sensor inside an occupied cell returns range 0 on every beam (on its face, on the beams
//! that enter the cell).
//!
//! ```
//! use common::geometry::{Pose2, Vec2};
//! use common::maps::OccupancyGrid;
//! use common::time::Stamp;
//! use rand::SeedableRng;
//! use sim::scanner::{Scanner, ScannerSpec};
//!
//! let mut maze = OccupancyGrid::new_free(40, 40, 0.25, Vec2::ZERO).expect("valid grid");
//! maze.occupy_border();
//! let scanner = Scanner::new(ScannerSpec { range_sigma_m: 0.0, ..ScannerSpec::default() }).expect("valid spec");
//! let rear_axle = Pose2::new(3.0, 5.0, 0.0);
//! let sensor = scanner.spec().sensor_pose(&rear_axle); // 1.4 m ahead: x = 4.4
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
//! let scan = scanner.scan(&maze, sensor, Stamp::ZERO, &mut rng);
//! // Beam 180 looks straight ahead, at the inner face of the east wall (x = 9.75).
//! let ahead_m = scan.ranges_m[180].expect("the wall is in range");
//! assert!((ahead_m - 5.35).abs() < 1e-9);
//! ```

use common::geometry::{Pose2, Vec2};
use common::maps::OccupancyGrid;
use common::scan::RangeScan;
use common::time::{Duration, Stamp};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// What a scenario says about the scanner. Validate it with [`ScannerSpec::validate`] or build a
/// [`Scanner`] from it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScannerSpec {
    /// Angular width of the fan, radians, in (0, 2 pi], centred straight ahead. A full circle
    /// spaces the beams `2 pi / beams` apart starting behind the sensor; a narrower fan puts
    /// its first and last beams on its edges.
    pub field_of_view_rad: f64,
    /// Number of beams, at least 1 (a single beam points straight ahead).
    pub beams: usize,
    /// Maximum range, metres (positive): no return beyond it.
    pub max_range_m: f64,
    /// Standard deviation of the Gaussian range noise, metres (>= 0).
    pub range_sigma_m: f64,
    /// Sweeps per second, Hz (positive).
    pub rate_hz: f64,
    /// Where the sensor sits ahead of the rear axle on the vehicle's centre line, metres
    /// (negative: behind it). The sensor looks along the vehicle's heading.
    pub mount_ahead_m: f64,
}

impl Default for ScannerSpec {
    /// A roof-mounted 360-beam scanner, 30 m, 2 cm noise, 10 Hz, 1.4 m ahead of the rear axle.
    fn default() -> Self {
        Self {
            field_of_view_rad: TAU,
            beams: 360,
            max_range_m: 30.0,
            range_sigma_m: 0.02,
            rate_hz: 10.0,
            mount_ahead_m: 1.4,
        }
    }
}

/// A scanner parameter that cannot be used, naming the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScannerSpecError {
    /// A number that must be finite is not.
    #[error("scanner.{field}: must be finite, got {value}")]
    NotFinite {
        /// The offending field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A number outside its allowed range.
    #[error("scanner.{field}: must be {expected}, got {value}")]
    OutOfRange {
        /// The offending field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range, in words.
        expected: &'static str,
    },
    /// No beams.
    #[error("scanner.beams: must be at least 1")]
    NoBeams,
}

impl ScannerSpecError {
    /// The name of the offending field.
    #[must_use]
    pub fn field(&self) -> &'static str {
        match self {
            Self::NotFinite { field, .. } | Self::OutOfRange { field, .. } => field,
            Self::NoBeams => "beams",
        }
    }
}

impl ScannerSpec {
    /// Checks every field; the first bad one is reported.
    pub fn validate(&self) -> Result<(), ScannerSpecError> {
        let finite = |field: &'static str, value: f64| {
            if value.is_finite() { Ok(()) } else { Err(ScannerSpecError::NotFinite { field, value }) }
        };
        let positive = |field: &'static str, value: f64| {
            finite(field, value)?;
            if value > 0.0 { Ok(()) } else { Err(ScannerSpecError::OutOfRange { field, value, expected: "positive" }) }
        };
        positive("field_of_view_rad", self.field_of_view_rad)?;
        if self.field_of_view_rad > TAU {
            return Err(ScannerSpecError::OutOfRange {
                field: "field_of_view_rad",
                value: self.field_of_view_rad,
                expected: "at most 2 pi",
            });
        }
        if self.beams == 0 {
            return Err(ScannerSpecError::NoBeams);
        }
        positive("max_range_m", self.max_range_m)?;
        finite("range_sigma_m", self.range_sigma_m)?;
        if self.range_sigma_m < 0.0 {
            return Err(ScannerSpecError::OutOfRange {
                field: "range_sigma_m",
                value: self.range_sigma_m,
                expected: ">= 0",
            });
        }
        positive("rate_hz", self.rate_hz)?;
        finite("mount_ahead_m", self.mount_ahead_m)
    }

    /// The direction of the first beam and the spacing between beams, radians (sensor frame).
    #[must_use]
    pub fn beam_angles_rad(&self) -> (f64, f64) {
        let fov = self.field_of_view_rad;
        if fov >= TAU {
            (-0.5 * TAU, TAU / self.beams as f64)
        } else if self.beams <= 1 {
            // One beam straight ahead; the increment is never used but must be positive.
            (0.0, fov)
        } else {
            (-0.5 * fov, fov / (self.beams - 1) as f64)
        }
    }

    /// The sensor's pose for a vehicle whose rear axle is at `rear_axle`.
    #[must_use]
    pub fn sensor_pose(&self, rear_axle: &Pose2) -> Pose2 {
        let position = rear_axle.position() + rear_axle.direction() * self.mount_ahead_m;
        Pose2 { x_m: position.x, y_m: position.y, heading_rad: rear_axle.heading_rad }
    }

    /// The time between sweeps.
    #[must_use]
    pub fn period(&self) -> Duration {
        Duration::from_secs_f64(1.0 / self.rate_hz)
    }
}

/// A scanner with a validated spec.
#[derive(Debug, Clone, PartialEq)]
pub struct Scanner {
    spec: ScannerSpec,
    noise: Option<Normal<f64>>,
}

impl Scanner {
    /// A scanner, or the first bad field of `spec`.
    pub fn new(spec: ScannerSpec) -> Result<Self, ScannerSpecError> {
        spec.validate()?;
        let noise = if spec.range_sigma_m > 0.0 {
            let normal = Normal::new(0.0, spec.range_sigma_m).map_err(|_| ScannerSpecError::OutOfRange {
                field: "range_sigma_m",
                value: spec.range_sigma_m,
                expected: ">= 0",
            })?;
            Some(normal)
        } else {
            None
        };
        Ok(Self { spec, noise })
    }

    /// The spec it was built from.
    #[must_use]
    pub fn spec(&self) -> &ScannerSpec {
        &self.spec
    }

    /// One sweep from `sensor_pose` (the sensor's pose in the map frame, see
    /// [`ScannerSpec::sensor_pose`]) against the true grid: each beam's exact range to the first
    /// occupied cell, plus noise, clamped to [0, max range]; `None` when nothing is within the
    /// maximum range. With noise on, exactly one normal sample is drawn per beam, in beam order,
    /// whatever the beams hit; without noise, none. A non-finite pose sees nothing.
    pub fn scan(&self, truth: &OccupancyGrid, sensor_pose: Pose2, stamp: Stamp, rng: &mut impl Rng) -> RangeScan {
        let (angle_min_rad, angle_increment_rad) = self.spec.beam_angles_rad();
        let max_range_m = self.spec.max_range_m;
        let mut ranges_m = Vec::with_capacity(self.spec.beams);
        for beam in 0..self.spec.beams {
            let angle_rad = sensor_pose.heading_rad + angle_min_rad + beam as f64 * angle_increment_rad;
            let (sin, cos) = angle_rad.sin_cos();
            let exact = if sensor_pose.is_finite() {
                cast_beam(truth, sensor_pose.position(), Vec2::new(cos, sin), max_range_m)
            } else {
                None
            };
            let noise_m = self.noise.map_or(0.0, |normal| normal.sample(rng));
            ranges_m.push(exact.map(|range_m| (range_m + noise_m).clamp(0.0, max_range_m)));
        }
        RangeScan { stamp, angle_min_rad, angle_increment_rad, max_range_m, ranges_m }
    }
}

/// The exact distance from `start` along the unit vector `direction` to the first occupied cell
/// of `grid`, or `None` when the beam meets none within `max_range_m` (or leaves the grid).
/// 0 when `start` is inside an occupied cell.
#[must_use]
pub fn cast_beam(grid: &OccupancyGrid, start: Vec2, direction: Vec2, max_range_m: f64) -> Option<f64> {
    let (columns, rows) = (grid.columns(), grid.rows());
    // Grid units: the beam is at g0 + t * step_per_m after t metres.
    let g0 = (start - grid.origin()) / grid.cell_size_m();
    let per_m = direction / grid.cell_size_m();
    if !(g0.is_finite() && per_m.is_finite() && max_range_m >= 0.0) {
        return None;
    }
    let (t_enter_m, t_leave_m) = clip_to_box(g0, per_m, columns as f64, rows as f64)?;
    let t_start_m = t_enter_m.max(0.0);
    if t_start_m >= t_leave_m || t_start_m > max_range_m {
        return None;
    }
    let entry = g0 + per_m * t_start_m;
    // The entry point may round to just outside the face it entered through.
    let mut column = (entry.x.floor().max(0.0) as usize).min(columns - 1);
    let mut row = (entry.y.floor().max(0.0) as usize).min(rows - 1);
    let cells = grid.cells();
    let mut t_in_m = t_start_m;
    loop {
        // Distance to the next column and row boundary, each computed from the start (no drift).
        let t_next_x_m = boundary_distance_m(g0.x, per_m.x, column);
        let t_next_y_m = boundary_distance_m(g0.y, per_m.y, row);
        let t_out_m = t_next_x_m.min(t_next_y_m).max(t_in_m);
        // A cell the beam only touches at its start (the sensor on the face the beam looks away
        // from) does not return it.
        if cells[row * columns + column] && t_out_m > t_in_m {
            return Some(t_in_m);
        }
        if t_out_m > max_range_m || t_out_m >= t_leave_m {
            return None;
        }
        // On a tie the beam passes through the vertex into the diagonal cell.
        if t_next_x_m <= t_next_y_m {
            column = step_index(column, per_m.x, columns)?;
        }
        if t_next_y_m <= t_next_x_m {
            row = step_index(row, per_m.y, rows)?;
        }
        t_in_m = t_out_m;
    }
}

/// The distance along the beam at which it crosses out of cell `index` on one axis (infinite when
/// it does not move along that axis).
fn boundary_distance_m(start: f64, per_m: f64, index: usize) -> f64 {
    if per_m > 0.0 {
        (index as f64 + 1.0 - start) / per_m
    } else if per_m < 0.0 {
        (index as f64 - start) / per_m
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
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn exact_spec(beams: usize, field_of_view_rad: f64) -> ScannerSpec {
        ScannerSpec { field_of_view_rad, beams, range_sigma_m: 0.0, ..ScannerSpec::default() }
    }

    /// A 20 x 10 grid of 0.5 m cells at (-2, -1) with a wall in column 14 (x in [5, 5.5)).
    fn walled_grid() -> OccupancyGrid {
        let mut grid = OccupancyGrid::new_free(20, 10, 0.5, Vec2::new(-2.0, -1.0)).expect("valid grid");
        for row in 0..10 {
            grid.set_occupied(14, row, true);
        }
        grid
    }

    #[test]
    fn beam_toward_a_wall_returns_its_distance() {
        let grid = walled_grid();
        let scanner = Scanner::new(exact_spec(1, 0.1)).expect("valid spec");
        let check = |pose: Pose2, expected: Option<f64>| {
            let scan = scanner.scan(&grid, pose, Stamp::ZERO, &mut ChaCha8Rng::seed_from_u64(1));
            match (scan.ranges_m[0], expected) {
                (Some(range), Some(expected)) => assert!((range - expected).abs() < 1e-9, "{range} vs {expected}"),
                (got, expected) => assert_eq!(got, expected, "pose {pose:?}"),
            }
        };
        check(Pose2::new(1.3, 0.7, 0.0), Some(3.7));
        check(Pose2::new(1.3, 0.7, 0.5), Some(3.7 / 0.5f64.cos()));
        check(Pose2::new(1.3, 0.7, std::f64::consts::PI), None);
        // Along a grid line (y = 1.5 is the bottom of row 5).
        check(Pose2::new(-2.0, 1.5, 0.0), Some(7.0));
        // From outside the grid, through its left face.
        check(Pose2::new(-10.0, 0.0, 0.0), Some(15.0));
        // Inside the wall: range 0; on its face looking out: the wall is behind.
        check(Pose2::new(5.2, 0.0, 0.0), Some(0.0));
        check(Pose2::new(5.0, 0.0, std::f64::consts::PI), None);
        check(Pose2::new(5.0, 0.0, 0.0), Some(0.0));
        // Beyond the maximum range.
        check(Pose2::new(-31.0, 0.0, 0.0), None);
    }

    #[test]
    fn spec_errors_name_the_field() {
        let check = |spec: ScannerSpec, field: &str, message: &str| {
            let error = spec.validate().expect_err("invalid spec");
            assert_eq!(error.field(), field);
            assert_eq!(error.to_string(), message);
        };
        let base = ScannerSpec::default();
        check(
            ScannerSpec { field_of_view_rad: 7.0, ..base },
            "field_of_view_rad",
            "scanner.field_of_view_rad: must be at most 2 pi, got 7",
        );
        check(ScannerSpec { beams: 0, ..base }, "beams", "scanner.beams: must be at least 1");
        check(
            ScannerSpec { max_range_m: f64::NAN, ..base },
            "max_range_m",
            "scanner.max_range_m: must be finite, got NaN",
        );
        check(
            ScannerSpec { range_sigma_m: -0.1, ..base },
            "range_sigma_m",
            "scanner.range_sigma_m: must be >= 0, got -0.1",
        );
        check(ScannerSpec { rate_hz: 0.0, ..base }, "rate_hz", "scanner.rate_hz: must be positive, got 0");
        check(
            ScannerSpec { mount_ahead_m: f64::INFINITY, ..base },
            "mount_ahead_m",
            "scanner.mount_ahead_m: must be finite, got inf",
        );
        assert!(base.validate().is_ok());
    }

    #[test]
    fn spec_deserialises_with_defaults_and_rejects_unknown_fields() {
        let spec: ScannerSpec = ron::from_str("(beams: 180, max_range_m: 20.0)").expect("valid RON");
        assert_eq!(spec, ScannerSpec { beams: 180, max_range_m: 20.0, ..ScannerSpec::default() });
        assert!(ron::from_str::<ScannerSpec>("(range_m: 20.0)").is_err());
    }

    #[test]
    fn beam_angles_cover_the_fan() {
        let full = exact_spec(4, TAU).beam_angles_rad();
        assert_eq!(full, (-0.5 * TAU, 0.25 * TAU));
        let (min, increment) = exact_spec(3, 1.0).beam_angles_rad();
        assert_eq!((min, min + 2.0 * increment), (-0.5, 0.5));
        assert_eq!(exact_spec(1, 1.0).beam_angles_rad().0, 0.0);
        let rear_axle = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        let sensor = ScannerSpec { mount_ahead_m: 1.5, ..ScannerSpec::default() }.sensor_pose(&rear_axle);
        assert!((sensor.x_m - 1.0).abs() < 1e-12 && (sensor.y_m - 3.5).abs() < 1e-12);
        assert_eq!(ScannerSpec::default().period(), Duration::from_secs_f64(0.1));
    }

    #[test]
    fn noise_has_the_configured_spread() {
        // One beam at a wall 6.7 m ahead, 4000 sweeps: mean and spread of the error.
        let scanner = Scanner::new(ScannerSpec { range_sigma_m: 0.1, ..exact_spec(1, 0.1) }).expect("valid spec");
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let errors: Vec<f64> = (0..4000)
            .map(|_| scanner.scan(&walled_grid(), Pose2::new(-1.7, 0.0, 0.0), Stamp::ZERO, &mut rng).ranges_m[0])
            .map(|range| range.expect("the wall is in range") - 6.7)
            .collect();
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let sigma = (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (errors.len() - 1) as f64).sqrt();
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((sigma - 0.1).abs() < 0.005, "{sigma}");
    }

    #[test]
    fn noise_is_seeded_and_clamped() {
        let grid = walled_grid();
        let spec = ScannerSpec { range_sigma_m: 0.5, beams: 90, ..ScannerSpec::default() };
        let scanner = Scanner::new(spec).expect("valid spec");
        let pose = Pose2::new(4.9, 0.0, 0.0);
        let first = scanner.scan(&grid, pose, Stamp::ZERO, &mut ChaCha8Rng::seed_from_u64(7));
        let again = scanner.scan(&grid, pose, Stamp::ZERO, &mut ChaCha8Rng::seed_from_u64(7));
        assert_eq!(first, again);
        assert!(first.ranges_m.iter().flatten().all(|&r| (0.0..=spec.max_range_m).contains(&r)));
        assert!(first.ranges_m.iter().flatten().any(|&r| r == 0.0), "a wall 0.1 m ahead with 0.5 m noise");
    }
}
