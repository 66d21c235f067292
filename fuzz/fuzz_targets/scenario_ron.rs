//! The RON scenario loader, through the same parse and checks as `pipeline validate`: an
//! accepted scenario written back as RON loads again to the same scenario; a rejected one gets
//! errors that name the file and a line and column inside the text.
#![no_main]

use drive_stack_fuzz::{FILE, line_count};
use libfuzzer_sys::fuzz_target;
use pipeline::scenario::{ScenarioError, parse};
use std::path::Path;

/// No file beside the input: a scenario naming a waypoint or landmark file is rejected.
const BASE_DIR: &str = "/nonexistent-fuzz-base";

fn assert_located(errors: &[ScenarioError], text: &str) {
    assert!(!errors.is_empty(), "a rejection says why");
    for error in errors {
        assert_eq!(error.file, FILE);
        assert!(
            error.line >= 1 && error.line <= line_count(text),
            "line {} of {}: {error:?}",
            error.line,
            line_count(text)
        );
        assert!(error.column >= 1, "{error:?}");
        assert!(!error.message.is_empty(), "{error:?}");
    }
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match parse(text, FILE, Path::new(BASE_DIR)) {
        Ok(loaded) => {
            let written = ron::ser::to_string(&loaded.scenario).expect("an accepted scenario serialises");
            match parse(&written, FILE, Path::new(BASE_DIR)) {
                Ok(again) => assert_eq!(again.scenario, loaded.scenario, "the written scenario reads back equal"),
                Err(errors) => panic!("the written scenario is rejected: {errors:?}\n{written}"),
            }
        }
        Err(errors) => assert_located(&errors, text),
    }
});
