//! Scenario inputs the fuzzer found accepted although they cannot be driven or written back:
//! each must be an error located at its field.

use std::path::Path;

fn errors_of(text: &str) -> Vec<String> {
    match pipeline::scenario::parse(text, "fuzzed.ron", Path::new("scenarios")) {
        Ok(_) => Vec::new(),
        Err(errors) => errors.iter().map(ToString::to_string).collect(),
    }
}

fn shipped(name: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name))
        .expect("a shipped scenario")
}

/// `tools/fuzz.sh` (scenario_ron, in CI): cut-in.ron with the road's start heading NaN was
/// accepted, and the round trip failed because NaN is not equal to itself.
#[test]
fn a_road_start_that_is_not_finite_is_an_error_at_its_field() {
    let text = shipped("cut-in.ron");
    assert!(errors_of(&text).is_empty(), "the shipped file is valid");
    let fuzzed = text.replacen("heading_rad: 0.0", "heading_rad: NaN", 1);
    assert_ne!(fuzzed, text);
    let errors = errors_of(&fuzzed);
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0].starts_with("fuzzed.ron:") && errors[0].contains("start pose must be finite"), "{errors:?}");
}

#[test]
fn a_road_segment_that_is_not_finite_is_an_error_at_the_segments() {
    let fuzzed = shipped("cut-in.ron").replacen("Straight(length_m: 800.0)", "Straight(length_m: inf)", 1);
    let errors = errors_of(&fuzzed);
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0].contains("road segment 0 has a value that is not finite"), "{errors:?}");
}
