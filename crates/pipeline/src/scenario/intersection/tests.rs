//! Tests of the junction's geometry and the intersection section's checks.

use super::*;

fn spec() -> IntersectionSpec {
    ron::from_str("IntersectionSpec()").unwrap()
}

#[test]
fn paths_join_the_lanes_and_conflicts_are_geometric() {
    let geometry = JunctionGeometry::new(&spec());
    let h = geometry.half_size_m;
    assert_eq!(geometry.paths.len(), 12);
    for path in &geometry.paths {
        assert!((path.stop_line_s_m - 60.0).abs() < 0.5, "{:?} {}", path.kind, path.stop_line_s_m);
        // Consecutive points 0.2 m apart, heading continuous.
        for w in path.points.windows(2) {
            assert!((w[0].distance(w[1]) - 0.2).abs() < 0.02, "{:?}", path.kind);
        }
        for w in path.heading_rad.windows(2) {
            assert!(common::units::angle_diff(w[1], w[0]).abs() < 0.1, "{:?}", path.kind);
        }
        let end = *path.points.last().unwrap();
        assert!((end.x.abs().max(end.y.abs()) - (h + 60.0)).abs() < 0.3, "{:?} ends at {end}", path.kind);
    }
    let south_left = geometry.path(PathKind { approach: Approach::South, turn: Turn::Left });
    let end = *south_left.points.last().unwrap();
    assert!(end.x < 0.0 && (end.y - 1.75).abs() < 0.05, "exits west on the north lane: {end}");
    let south_right = geometry.path(PathKind { approach: Approach::South, turn: Turn::Right });
    let end = *south_right.points.last().unwrap();
    assert!(end.x > 0.0 && (end.y + 1.75).abs() < 0.05, "exits east on the south lane: {end}");
    assert!(south_right.speed_limit_mps.iter().any(|v| *v < 6.0), "slows for the turn");
    let index = |approach, turn| PathKind { approach, turn }.index();
    let c = &geometry.conflicts;
    assert!(c[index(Approach::South, Turn::Left)][index(Approach::North, Turn::Straight)]);
    assert!(c[index(Approach::South, Turn::Straight)][index(Approach::West, Turn::Straight)]);
    assert!(c[index(Approach::South, Turn::Right)][index(Approach::West, Turn::Straight)], "merge");
    assert!(!c[index(Approach::South, Turn::Straight)][index(Approach::North, Turn::Straight)]);
    assert!(!c[index(Approach::South, Turn::Right)][index(Approach::North, Turn::Right)]);
    assert_eq!(PathKind { approach: Approach::South, turn: Turn::Left }.exit(), Approach::West);
    assert_eq!(PathKind { approach: Approach::East, turn: Turn::Right }.exit(), Approach::North);
}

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
