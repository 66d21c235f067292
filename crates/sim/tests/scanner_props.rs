//! Property tests of the simulated range scanner ([`sim::scanner`]): on random grids and poses
//! each exact beam agrees with a brute-force ray march that samples the beam finely, and no pose
//! (inside, outside, huge, non-finite) yields a NaN or a range outside [0, max range].

use common::geometry::{Pose2, Vec2};
use common::maps::OccupancyGrid;
use common::time::Stamp;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sim::scanner::{Scanner, ScannerSpec};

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

/// A pose anywhere within 5 m of the grid (fractions of its size), any heading.
fn pose_near(grid: &OccupancyGrid, fx: f64, fy: f64, heading_rad: f64) -> Pose2 {
    let size = grid.size_m() + 10.0;
    let corner = grid.origin() - 5.0;
    Pose2::new(corner.x + fx * size.x, corner.y + fy * size.y, heading_rad)
}

/// The first sample along the beam, `step_m` apart up to `max_range_m`, that falls in an
/// occupied cell (outside the grid counts as empty).
fn march(grid: &OccupancyGrid, start: Vec2, direction: Vec2, max_range_m: f64, step_m: f64) -> Option<f64> {
    let samples = (max_range_m / step_m).floor() as usize;
    (0..=samples).map(|k| k as f64 * step_m).find(|&t_m| occupied_at(grid, start + direction * t_m))
}

fn occupied_at(grid: &OccupancyGrid, point: Vec2) -> bool {
    grid.cell_of(point).is_some_and(|(column, row)| grid.is_occupied(column, row))
}

proptest! {
    #[test]
    fn exact_beams_agree_with_a_ray_march(
        grid in grid(),
        fx in 0.0f64..1.0,
        fy in 0.0f64..1.0,
        heading_rad in -4.0f64..4.0,
        beams in 1usize..24,
        field_of_view_rad in 0.1f64..std::f64::consts::TAU,
        range_cells in 0.5f64..40.0,
    ) {
        let max_range_m = range_cells * grid.cell_size_m();
        let spec = ScannerSpec { field_of_view_rad, beams, max_range_m, range_sigma_m: 0.0, ..ScannerSpec::default() };
        let scanner = Scanner::new(spec).expect("valid spec");
        let pose = pose_near(&grid, fx, fy, heading_rad);
        let scan = scanner.scan(&grid, pose, Stamp::ZERO, &mut ChaCha8Rng::seed_from_u64(0));
        prop_assert_eq!(scan.ranges_m.len(), beams);
        let step_m = grid.cell_size_m() / 200.0;
        let nudge_m = grid.cell_size_m() * 1e-6;
        for (beam, range_m) in scan.ranges_m.iter().enumerate() {
            let angle_rad = pose.heading_rad + scan.beam_angle_rad(beam);
            let direction = Vec2::new(angle_rad.cos(), angle_rad.sin());
            let marched = march(&grid, pose.position(), direction, max_range_m, step_m);
            match *range_m {
                Some(range_m) => {
                    prop_assert!((0.0..=max_range_m).contains(&range_m), "beam {}: {}", beam, range_m);
                    // Nothing occupied before the return...
                    let clear = marched.is_none_or(|t_m| t_m >= range_m - 1e-9);
                    prop_assert!(clear, "beam {}: {} vs {:?}", beam, range_m, marched);
                    // ...and the return is the entry into an occupied cell.
                    let behind = pose.position() + direction * (range_m + nudge_m);
                    prop_assert!(occupied_at(&grid, behind), "beam {}: {}", beam, range_m);
                }
                None => prop_assert_eq!(marched, None, "beam {}", beam),
            }
        }
    }

    #[test]
    fn no_pose_yields_nan(
        grid in grid(),
        x_m in prop_oneof![-1e6f64..1e6, Just(f64::NAN), Just(f64::INFINITY), Just(1e300), Just(-1e300)],
        y_m in prop_oneof![-30.0f64..30.0, Just(f64::NAN), Just(f64::NEG_INFINITY), Just(1e300)],
        heading_rad in prop_oneof![-10.0f64..10.0, Just(f64::NAN)],
        sigma_m in 0.0f64..1.0,
        seed in any::<u64>(),
    ) {
        let spec = ScannerSpec { beams: 64, range_sigma_m: sigma_m, ..ScannerSpec::default() };
        let scanner = Scanner::new(spec).expect("valid spec");
        let pose = Pose2 { x_m, y_m, heading_rad };
        let scan = scanner.scan(&grid, pose, Stamp::ZERO, &mut ChaCha8Rng::seed_from_u64(seed));
        for range_m in scan.ranges_m.iter().flatten() {
            prop_assert!((0.0..=spec.max_range_m).contains(range_m), "{}", range_m);
        }
        if !pose.is_finite() {
            prop_assert!(scan.ranges_m.iter().all(Option::is_none));
        }
    }

    #[test]
    fn a_seed_reproduces_a_scan(grid in grid(), fx in 0.0f64..1.0, fy in 0.0f64..1.0, seed in any::<u64>()) {
        let spec = ScannerSpec { beams: 32, range_sigma_m: 0.1, ..ScannerSpec::default() };
        let scanner = Scanner::new(spec).expect("valid spec");
        let pose = pose_near(&grid, fx, fy, 0.3);
        let first = scanner.scan(&grid, pose, Stamp::ZERO, &mut ChaCha8Rng::seed_from_u64(seed));
        let again = scanner.scan(&grid, pose, Stamp::ZERO, &mut ChaCha8Rng::seed_from_u64(seed));
        prop_assert_eq!(first, again);
    }
}
