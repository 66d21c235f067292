//! The CommonRoad solution reader: a rejected file names the file, a line of it and the
//! element; an accepted solution, written by the stack's writer, reads back equal.
#![no_main]

use drive_stack_fuzz::{FILE, assert_commonroad_located};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match commonroad::parse_solution(text, FILE) {
        Ok(solution) => {
            let written = commonroad::write_solution(&solution).expect("an accepted solution is written");
            let again = commonroad::parse_solution(&written, FILE).expect("the written solution reads back");
            assert_eq!(again, solution, "the written solution reads back equal");
        }
        Err(error) => assert_commonroad_located(&error, text),
    }
});
