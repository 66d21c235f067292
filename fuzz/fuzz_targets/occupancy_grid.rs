//! The occupancy-grid CSV reader (`0` free, `1` occupied, one row per line): a rejected file
//! names the file and a line of it; an accepted one has as many cells as its rows and columns
//! say and, written back, reads back to the same grid.
#![no_main]

use common::Vec2;
use common::maps::OccupancyGrid;
use drive_stack_fuzz::{FILE, assert_located};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match OccupancyGrid::parse_csv(text, FILE, 0.25, Vec2::new(-3.0, 5.0)) {
        Ok(grid) => {
            let (columns, rows) = (grid.columns(), grid.rows());
            assert!(columns > 0 && rows > 0);
            let mut written = String::new();
            for row in 0..rows {
                let line: Vec<&str> =
                    (0..columns).map(|column| if grid.is_occupied(column, row) { "1" } else { "0" }).collect();
                written.push_str(&line.join(","));
                written.push('\n');
            }
            let again = OccupancyGrid::parse_csv(&written, FILE, 0.25, Vec2::new(-3.0, 5.0)).expect("reads back");
            assert_eq!(again, grid);
        }
        Err(error) => assert_located(&error, text),
    }
});
