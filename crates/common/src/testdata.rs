//! Where the reference data sets live (`../shared/data` beside the workspace by default), for
//! tests, benches and examples.
//!
//! `STACK_DATA_DIR` overrides the location. When the folder is missing, data-dependent tests print
//! that they were skipped, unless `STACK_REQUIRE_DATA=1` (set by `.ci/run`), which makes a
//! missing folder a failure.

use std::path::PathBuf;

/// Environment variable naming the data folder.
pub const DATA_DIR_VAR: &str = "STACK_DATA_DIR";
/// Environment variable that turns a missing data folder into a test failure.
pub const REQUIRE_DATA_VAR: &str = "STACK_REQUIRE_DATA";

/// The data folder: `$STACK_DATA_DIR`, or `../shared/data` next to the workspace root.
#[must_use]
pub fn data_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os(DATA_DIR_VAR) {
        return PathBuf::from(dir);
    }
    // crates/common -> workspace root -> its parent.
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
}

/// The path of a data set below the data folder if it exists.
///
/// When it does not exist this prints a "skipped" line and returns `None`, or panics when
/// `STACK_REQUIRE_DATA=1` (CI always has the data). Meant for tests and benches only.
#[must_use]
pub fn data_path(relative: &str) -> Option<PathBuf> {
    let path = data_dir().join(relative);
    if path.exists() {
        return Some(path);
    }
    let required = std::env::var(REQUIRE_DATA_VAR).is_ok_and(|v| v == "1" || v == "true");
    assert!(!required, "{REQUIRE_DATA_VAR} is set but the reference data is missing: {}", path.display());
    println!("skipped: reference data not found at {} (set {DATA_DIR_VAR})", path.display());
    None
}
