//! The kidnapped-vehicle log readers (`map_data.txt`, `control_data.txt`, `gt_data.txt`, an
//! `observations_NNNNNN.txt`); the first byte picks the file. An accepted file written back the
//! way `localization::data::write_kidnapped_vehicle` writes it reads back bit for bit; a rejected
//! one names the file and a line of it. An accepted map also builds the filter's
//! nearest-landmark lookup (bounded to small maps, so one input stays fast).
#![no_main]

use common::maps::LandmarkMap;
use drive_stack_fuzz::{FILE, assert_located, write_rows};
use libfuzzer_sys::fuzz_target;
use localization::association::{DEFAULT_CELL_M, NearestLandmarkLookup};
use localization::data::{parse_controls, parse_ground_truth, parse_observations};
use std::fmt::Write as _;

/// Largest map whose lookup is built.
const MAX_LOOKUP_LANDMARKS: usize = 64;

fn bits<const N: usize>(rows: &[[f64; N]]) -> Vec<[u64; N]> {
    rows.iter().map(|row| row.map(f64::to_bits)).collect()
}

fuzz_target!(|data: &[u8]| {
    let Some((&kind, rest)) = data.split_first() else { return };
    let Ok(text) = std::str::from_utf8(rest) else { return };
    match kind % 4 {
        0 => match LandmarkMap::parse_udacity(text, FILE) {
            Ok(map) => {
                let mut written = String::new();
                for l in map.landmarks() {
                    let _ = writeln!(written, "{}\t{}\t{}", l.x_m, l.y_m, l.id);
                }
                let again = LandmarkMap::parse_udacity(&written, FILE).expect("the written map reads back");
                assert_eq!(again.landmarks(), map.landmarks());
                if map.landmarks().len() <= MAX_LOOKUP_LANDMARKS {
                    // The filter's cell and its default gate (4 sigmas of 0.3 m) as the margin.
                    let lookup = NearestLandmarkLookup::new(map.clone(), DEFAULT_CELL_M, 1.2);
                    for l in map.landmarks() {
                        let (_, d2) = lookup.nearest(common::Vec2::new(l.x_m, l.y_m)).expect("a landmark");
                        assert_eq!(d2, 0.0, "a landmark is its own nearest: {l:?}");
                    }
                }
            }
            Err(error) => assert_located(&error, text),
        },
        1 => match parse_controls(text, FILE) {
            Ok(controls) => {
                let rows: Vec<[f64; 2]> = controls.iter().map(|c| [c.speed_mps, c.yaw_rate_radps]).collect();
                let again = parse_controls(&write_rows(rows.iter().copied(), " "), FILE).expect("reads back");
                let again: Vec<[f64; 2]> = again.iter().map(|c| [c.speed_mps, c.yaw_rate_radps]).collect();
                assert_eq!(bits(&again), bits(&rows));
            }
            Err(error) => assert_located(&error, text),
        },
        2 => match parse_ground_truth(text, FILE) {
            Ok(poses) => {
                let rows: Vec<[f64; 3]> = poses.iter().map(|p| [p.x_m, p.y_m, p.heading_rad]).collect();
                let again = parse_ground_truth(&write_rows(rows.iter().copied(), " "), FILE).expect("reads back");
                let again: Vec<[f64; 3]> = again.iter().map(|p| [p.x_m, p.y_m, p.heading_rad]).collect();
                assert_eq!(bits(&again), bits(&rows));
            }
            Err(error) => assert_located(&error, text),
        },
        _ => match parse_observations(text, FILE) {
            Ok(observations) => {
                let rows: Vec<[f64; 2]> = observations.iter().map(|o| [o.x, o.y]).collect();
                let again = parse_observations(&write_rows(rows.iter().copied(), " "), FILE).expect("reads back");
                let again: Vec<[f64; 2]> = again.iter().map(|o| [o.x, o.y]).collect();
                assert_eq!(bits(&again), bits(&rows));
            }
            Err(error) => assert_located(&error, text),
        },
    }
});
