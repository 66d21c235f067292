//! Tests of the intersection section's checks.

fn shipped_errors(replace: (&str, &str)) -> Vec<String> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let text = std::fs::read_to_string(dir.join("intersection.ron")).unwrap();
    assert!(text.contains(replace.0), "{}", replace.0);
    match crate::scenario::parse(&text.replace(replace.0, replace.1), "i.ron", &dir) {
        Ok(_) => Vec::new(),
        Err(errors) => errors.iter().map(ToString::to_string).collect(),
    }
}

#[test]
fn bad_intersection_sections_are_located() {
    assert_eq!(shipped_errors(("", "")), Vec::<String>::new());
    let found = shipped_errors(("straight: 0.5", "straight: 0.6"));
    assert!(found.len() == 1 && found[0].contains("sum to 1.1") && found[0].starts_with("i.ron:"), "{found:?}");
    let found = shipped_errors((
        "north: 4.0, east: 4.0, south: 2.0, west: 4.0",
        "north: 0.0, east: 0.0, south: 0.0, west: 0.0",
    ));
    assert!(found.len() == 1 && found[0].contains("zero arrivals"), "{found:?}");
    let found = shipped_errors(("north: 4.0,", "north: 30.0,"));
    assert!(found.len() == 1 && found[0].contains("min_headway_s"), "{found:?}");
    let found = shipped_errors(("crossings: 3", "crossings: 0"));
    assert!(found.len() == 1 && found[0].contains("crossings must be at least 1"), "{found:?}");
    let found = shipped_errors(("left: 0.25", "left: 1.25"));
    assert!(found[0].contains("expected a probability in [0, 1]"), "{found:?}");
    let found = shipped_errors(("corner_radius_m: 8.0", "corner_radius: 8.0"));
    assert!(found.len() == 1 && found[0].contains("corner_radius"), "{found:?}");
    let found = shipped_errors(("routes: [Left, Straight, Right]", "routes: [Left, UTurn]"));
    assert!(found.len() == 1 && found[0].contains("UTurn"), "{found:?}");
}
