//! The RON configuration files shipped with the crate parse, validate and match the built-in
//! defaults (set `UPDATE_CONFIG=1` to rewrite them from the code, then review the diff).

use behavior::PlannerConfig;
use behavior::road_exercise::{ExerciseConfig, exercise_planner_config};
use std::path::Path;

fn check(file: &str, expected: &PlannerConfig) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config").join(file);
    if std::env::var_os("UPDATE_CONFIG").is_some() {
        let text = ron::ser::to_string_pretty(expected, ron::ser::PrettyConfig::default()).expect("configs serialise");
        std::fs::write(&path, text + "\n").expect("the config folder is writable");
    }
    let loaded = PlannerConfig::load_ron(&path).expect("the config file is valid");
    assert_eq!(&loaded, expected, "{file} is out of date; rerun with UPDATE_CONFIG=1");
}

#[test]
fn highway_config_file_matches_the_default() {
    check("highway.ron", &PlannerConfig::default());
}

#[test]
fn road_exercise_config_file_matches_the_built_in_one() {
    check("road_exercise.ron", &exercise_planner_config(&ExerciseConfig::default()));
}

#[test]
fn a_missing_file_is_an_error_naming_it() {
    let error = PlannerConfig::load_ron(Path::new("no/such/behavior.ron")).unwrap_err();
    assert!(error.to_string().starts_with("no/such/behavior.ron:"), "{error}");
}
