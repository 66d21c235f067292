//! Property tests of the occupancy mapper ([`localization::mapping`]) on random grids, poses and
//! scans: with exact scans from the true pose a cell seen free is never occupied in the truth and
//! vice versa; the returned changes are exactly the diff of the states; cells no beam came near
//! stay unknown; log-odds stay within their clamps; a rejected scan changes nothing; and with
//! small range noise the share of wrongly classified cells stays small.
//!
//! The exact scans come from a ray cast written here that is independent of the mapper's grid
//! traversal: the nearest entry into any occupied cell's box (slab method), outside the grid
//! empty, as `sim::scanner` casts them.

use common::geometry::{Pose2, Vec2};
use common::maps::OccupancyGrid;
use common::scan::{CellState, RangeScan};
use common::time::Stamp;
use localization::mapping::{GridGeometry, InverseSensorModel, OccupancyMapper};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A random grid: up to 24 x 24 cells of 0.1 to 2 m, up to half of them occupied.
fn grid() -> impl Strategy<Value = OccupancyGrid> {
    (1usize..24, 1usize..24, 0.1f64..2.0, -10.0f64..10.0, -10.0f64..10.0, 0.0f64..0.5).prop_flat_map(
        |(columns, rows, cell_size_m, x_m, y_m, density)| {
            proptest::collection::vec(proptest::bool::weighted(density), columns * rows).prop_map(move |occupied| {
                let mut grid =
                    OccupancyGrid::new_free(columns, rows, cell_size_m, Vec2::new(x_m, y_m)).expect("valid grid");
                for (index, &cell) in occupied.iter().enumerate() {
                    grid.set_occupied(index % columns, index / columns, cell);
                }
                grid
            })
        },
    )
}

/// A valid inverse sensor model with thresholds anywhere in their allowed ranges, the range
/// tolerance and the hit thickness up to the given bounds (0: exactly 0).
fn model(max_tolerance_m: f64, max_thickness_m: f64) -> impl Strategy<Value = InverseSensorModel> {
    let band = (0.0..=max_tolerance_m, 0.0..=max_thickness_m);
    (0.05f64..3.0, -3.0f64..-0.05, 0.1f64..8.0, 0.1f64..8.0, 0.0f64..0.95, 0.0f64..0.95, band).prop_map(
        |(hit, free, below, above, free_fraction, occupied_fraction, (range_tolerance_m, hit_thickness_m))| {
            InverseSensorModel {
                hit_log_odds: hit,
                free_log_odds: free,
                min_log_odds: -below,
                max_log_odds: above,
                free_below_log_odds: -below * free_fraction,
                occupied_above_log_odds: above * occupied_fraction,
                range_tolerance_m,
                hit_thickness_m,
            }
        },
    )
}

/// Where and how a scan is taken, as fractions of the grid (anywhere within 5 m of it).
#[derive(Debug, Clone)]
struct Shot {
    fx: f64,
    fy: f64,
    heading_rad: f64,
    beams: usize,
    field_of_view_rad: f64,
    range_cells: f64,
}

fn shots(max: usize) -> impl Strategy<Value = Vec<Shot>> {
    let shot = (0.0f64..1.0, 0.0f64..1.0, -4.0f64..4.0, 1usize..40, 0.1f64..7.0, 0.5f64..30.0).prop_map(
        |(fx, fy, heading_rad, beams, fov, range_cells)| Shot {
            fx,
            fy,
            heading_rad,
            beams,
            field_of_view_rad: fov.min(std::f64::consts::TAU),
            range_cells,
        },
    );
    proptest::collection::vec(shot, 1..=max)
}

/// Up to 30 beams' ranges as fractions of the maximum range, some without a return.
fn range_fractions() -> impl Strategy<Value = Vec<Option<f64>>> {
    proptest::collection::vec(proptest::option::of(0.0f64..=1.0), 1..30)
}

fn pose_of(grid: &OccupancyGrid, shot: &Shot) -> Pose2 {
    let size = grid.size_m() + 10.0;
    let corner = grid.origin() - 5.0;
    Pose2::new(corner.x + shot.fx * size.x, corner.y + shot.fy * size.y, shot.heading_rad)
}

/// The distances at which a ray from `start` along `direction` is inside the box [lo, hi)
/// (t >= 0), or `None` when it misses it or only touches it.
fn box_interval(start: Vec2, direction: Vec2, lo: Vec2, hi: Vec2) -> Option<(f64, f64)> {
    let (mut t_in, mut t_out) = (0.0f64, f64::INFINITY);
    for (o, d, l, h) in [(start.x, direction.x, lo.x, hi.x), (start.y, direction.y, lo.y, hi.y)] {
        if d == 0.0 {
            if !(o >= l && o < h) {
                return None;
            }
        } else {
            let (a, b) = ((l - o) / d, (h - o) / d);
            t_in = t_in.max(a.min(b));
            t_out = t_out.min(a.max(b));
        }
    }
    (t_in < t_out).then_some((t_in, t_out))
}

fn cell_box(grid: &OccupancyGrid, column: usize, row: usize) -> (Vec2, Vec2) {
    let lo = grid.origin() + Vec2::new(column as f64, row as f64) * grid.cell_size_m();
    (lo, lo + grid.cell_size_m())
}

/// The exact range of a beam: the nearest entry into an occupied cell within `max_range_m`.
fn exact_range(grid: &OccupancyGrid, start: Vec2, direction: Vec2, max_range_m: f64) -> Option<f64> {
    let mut nearest: Option<f64> = None;
    for row in 0..grid.rows() {
        for column in 0..grid.columns() {
            if grid.is_occupied(column, row) {
                let (lo, hi) = cell_box(grid, column, row);
                if let Some((t_in, _)) = box_interval(start, direction, lo, hi) {
                    nearest = Some(nearest.map_or(t_in, |n: f64| n.min(t_in)));
                }
            }
        }
    }
    nearest.filter(|&t| t <= max_range_m)
}

fn direction(pose: &Pose2, scan: &RangeScan, beam: usize) -> Vec2 {
    let angle_rad = pose.heading_rad + scan.beam_angle_rad(beam);
    let (sin, cos) = angle_rad.sin_cos();
    Vec2::new(cos, sin)
}

/// A scan of the truth from `pose`, with Gaussian range noise when `noise` is given.
fn scan_truth(
    grid: &OccupancyGrid,
    shot: &Shot,
    pose: &Pose2,
    noise: Option<(&Normal<f64>, &mut ChaCha8Rng)>,
) -> RangeScan {
    let max_range_m = shot.range_cells * grid.cell_size_m();
    let fov = shot.field_of_view_rad;
    let (angle_min_rad, angle_increment_rad) =
        if shot.beams == 1 { (0.0, 1.0) } else { (-0.5 * fov, fov / (shot.beams - 1) as f64) };
    let mut scan = RangeScan {
        stamp: Stamp::ZERO,
        angle_min_rad,
        angle_increment_rad,
        max_range_m,
        ranges_m: vec![None; shot.beams],
    };
    let mut noise = noise;
    for beam in 0..shot.beams {
        let exact = exact_range(grid, pose.position(), direction(pose, &scan, beam), max_range_m);
        let offset_m = noise.as_mut().map_or(0.0, |(normal, rng)| normal.sample(&mut **rng));
        scan.ranges_m[beam] = exact.map(|r| (r + offset_m).clamp(0.0, max_range_m));
    }
    scan
}

fn geometry_of(grid: &OccupancyGrid) -> GridGeometry {
    GridGeometry::of(grid)
}

proptest! {
    /// (a) Exact scans from the true pose: Free means free and Occupied means occupied (with any
    /// range tolerance: the face of the wall is then the boundary in the band; no thickness).
    #[test]
    fn exact_scans_never_misclassify(grid in grid(), model in model(1.0, 0.0), shots in shots(6)) {
        let mut mapper = OccupancyMapper::new(geometry_of(&grid), model).expect("valid configuration");
        for shot in &shots {
            let pose = pose_of(&grid, shot);
            let scan = scan_truth(&grid, shot, &pose, None);
            mapper.integrate(&scan, pose).expect("a valid scan");
            for row in 0..grid.rows() {
                for column in 0..grid.columns() {
                    match mapper.state(column, row) {
                        CellState::Free => {
                            prop_assert!(!grid.is_occupied(column, row), "({}, {}) called free", column, row);
                        }
                        CellState::Occupied => {
                            prop_assert!(grid.is_occupied(column, row), "({}, {}) called occupied", column, row);
                        }
                        CellState::Unknown => {}
                    }
                }
            }
            // Not vacuous: without a tolerance, a sensor strictly inside the grid always learns
            // about its own cell. (With one, a return within the tolerance of the sensor may
            // leave its cell without evidence: no free evidence that close, no certain hit.)
            let relative = (pose.position() - grid.origin()) / grid.cell_size_m();
            if let Some((column, row)) = grid.cell_of(pose.position())
                && model.range_tolerance_m == 0.0
                && relative.fract().min_element() > 1e-6
            {
                prop_assert!(mapper.log_odds(column, row) != 0.0, "the sensor's cell ({}, {})", column, row);
            }
        }
    }

    /// (b) The returned changes are exactly the diff of `states()`, row-major, each cell once.
    /// (c) A cell no beam segment came near keeps log-odds 0.
    /// (d) Log-odds stay within the clamps.
    #[test]
    fn changes_are_the_diff_and_unseen_cells_stay_unknown(
        grid in grid(),
        model in model(1.0, 1.0),
        shots in shots(5),
        sigma_cells in 0.0f64..0.5,
        seed in any::<u64>(),
    ) {
        let mut mapper = OccupancyMapper::new(geometry_of(&grid), model).expect("valid configuration");
        let normal = Normal::new(0.0, sigma_cells * grid.cell_size_m()).expect("a valid sigma");
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut near = vec![false; grid.columns() * grid.rows()];
        for shot in &shots {
            let pose = pose_of(&grid, shot);
            let scan = scan_truth(&grid, shot, &pose, Some((&normal, &mut rng)));
            let before = mapper.states().to_vec();
            let changes = mapper.integrate(&scan, pose).expect("a valid scan");
            let diff: Vec<(usize, usize, CellState)> = mapper
                .states()
                .iter()
                .zip(&before)
                .enumerate()
                .filter(|(_, (after, before))| after != before)
                .map(|(index, (after, _))| (index % grid.columns(), index / grid.columns(), *after))
                .collect();
            prop_assert_eq!(changes, diff);
            for beam in 0..scan.ranges_m.len() {
                let end_m = scan.ranges_m[beam].map_or(scan.max_range_m, |r| r + model.range_tolerance_m);
                let reach_m = end_m + model.hit_thickness_m + 1e-6;
                let d = direction(&pose, &scan, beam);
                for row in 0..grid.rows() {
                    for column in 0..grid.columns() {
                        let (lo, hi) = cell_box(&grid, column, row);
                        let slack = Vec2::splat(1e-6);
                        let crossed = box_interval(pose.position(), d, lo - slack, hi + slack);
                        if crossed.is_some_and(|(t_in, _)| t_in <= reach_m) {
                            near[row * grid.columns() + column] = true;
                        }
                    }
                }
            }
            for (index, &log_odds) in mapper.log_odds_cells().iter().enumerate() {
                prop_assert!(log_odds >= model.min_log_odds && log_odds <= model.max_log_odds, "{}", log_odds);
                if !near[index] {
                    prop_assert_eq!(log_odds, 0.0);
                    prop_assert_eq!(mapper.states()[index], CellState::Unknown);
                }
            }
        }
    }

    /// (d) Log-odds stay within the clamps for arbitrary valid scans (not from any truth).
    #[test]
    fn log_odds_stay_clamped_for_any_scan(
        grid in grid(),
        model in model(2.0, 2.0),
        scans in proptest::collection::vec((0.0f64..1.0, 0.0f64..1.0, -4.0f64..4.0, range_fractions()), 1..8),
    ) {
        let mut mapper = OccupancyMapper::new(geometry_of(&grid), model).expect("valid configuration");
        let max_range_m = 20.0 * grid.cell_size_m();
        for (fx, fy, heading_rad, fractions) in scans {
            let shot = Shot { fx, fy, heading_rad, beams: 1, field_of_view_rad: 1.0, range_cells: 1.0 };
            let scan = RangeScan {
                stamp: Stamp::ZERO,
                angle_min_rad: -3.0,
                angle_increment_rad: 0.2,
                max_range_m,
                ranges_m: fractions.iter().map(|f| f.map(|f| f * max_range_m)).collect(),
            };
            mapper.integrate(&scan, pose_of(&grid, &shot)).expect("a valid scan");
            for &log_odds in mapper.log_odds_cells() {
                prop_assert!(log_odds >= model.min_log_odds && log_odds <= model.max_log_odds, "{}", log_odds);
            }
        }
    }

    /// (e) A scan with a bad pose, angle, maximum range or range is rejected and changes nothing.
    #[test]
    fn rejected_scans_change_nothing(
        grid in grid(),
        model in model(1.0, 1.0),
        shots in shots(2),
        defect in 0usize..7,
        beam_fraction in 0.0f64..1.0,
    ) {
        let mut mapper = OccupancyMapper::new(geometry_of(&grid), model).expect("valid configuration");
        let pose = pose_of(&grid, &shots[0]);
        mapper.integrate(&scan_truth(&grid, &shots[0], &pose, None), pose).expect("a valid scan");
        let (log_odds, states) = (mapper.log_odds_cells().to_vec(), mapper.states().to_vec());
        let shot = shots.last().expect("at least one shot");
        let mut pose = pose_of(&grid, shot);
        let mut scan = scan_truth(&grid, shot, &pose, None);
        let beam = ((beam_fraction * scan.ranges_m.len() as f64) as usize).min(scan.ranges_m.len() - 1);
        match defect {
            0 => pose.x_m = f64::NAN,
            1 => pose.heading_rad = f64::INFINITY,
            2 => scan.ranges_m[beam] = Some(f64::NAN),
            3 => scan.ranges_m[beam] = Some(-1e-3),
            4 => scan.ranges_m[beam] = Some(scan.max_range_m * 1.01),
            5 => scan.max_range_m = f64::NAN,
            _ => scan.angle_min_rad = f64::NEG_INFINITY,
        }
        prop_assert!(mapper.integrate(&scan, pose).is_err());
        prop_assert_eq!(mapper.log_odds_cells(), &log_odds[..]);
        prop_assert_eq!(mapper.states(), &states[..]);
    }
}

/// With range noise of 2 cm on 0.25 m cells, few known cells are wrong: five 180-beam scans
/// from random free cells of each of 40 random worlds (20 % of the cells occupied), default
/// model. Measured: 0.84 % for this seed (21 % without the range tolerance).
#[test]
fn small_noise_keeps_the_error_rate_low() {
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    let normal = Normal::new(0.0, 0.02).expect("a valid sigma");
    let (mut known, mut wrong) = (0usize, 0usize);
    for _ in 0..40 {
        let mut grid = OccupancyGrid::new_free(40, 40, 0.25, Vec2::new(-5.0, -5.0)).expect("valid grid");
        for row in 0..40 {
            for column in 0..40 {
                grid.set_occupied(column, row, rng.random_bool(0.2));
            }
        }
        let mut mapper = OccupancyMapper::new(GridGeometry::of(&grid), InverseSensorModel::default()).expect("valid");
        for _ in 0..5 {
            let (column, row) = loop {
                let cell = (rng.random_range(0..40), rng.random_range(0..40));
                if !grid.is_occupied(cell.0, cell.1) {
                    break cell;
                }
            };
            let shot = Shot {
                fx: 0.0,
                fy: 0.0,
                heading_rad: 0.0,
                beams: 180,
                field_of_view_rad: std::f64::consts::TAU,
                range_cells: 40.0,
            };
            let pose = Pose2::new(
                grid.cell_center(column, row).x + rng.random_range(-0.1..0.1),
                grid.cell_center(column, row).y + rng.random_range(-0.1..0.1),
                rng.random_range(-3.0..3.0),
            );
            let scan = scan_truth(&grid, &shot, &pose, Some((&normal, &mut rng)));
            mapper.integrate(&scan, pose).expect("a valid scan");
        }
        for row in 0..40 {
            for column in 0..40 {
                match mapper.state(column, row) {
                    CellState::Unknown => {}
                    state => {
                        known += 1;
                        wrong += usize::from((state == CellState::Occupied) != grid.is_occupied(column, row));
                    }
                }
            }
        }
    }
    let rate = wrong as f64 / known as f64;
    println!("{wrong} of {known} known cells wrong ({:.2} %)", 100.0 * rate);
    assert!(known > 10_000, "{known}");
    assert!(rate < 0.02, "{rate}");
}
