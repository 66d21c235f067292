//! Tidy checks on the repository itself (after rust-analyzer's): every `.rs` file opens with a
//! `//!` line, and a stage crate may depend on another stage crate only when ARCHITECTURE.md
//! records the edge as "`from -> to`".

use std::fs;
use std::path::{Path, PathBuf};

const STAGE_CRATES: [&str; 4] = ["localization", "prediction", "behavior", "trajectory"];

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ sits in the workspace root").to_path_buf()
}

fn rust_files(dir: &Path, found: &mut Vec<PathBuf>) {
    let Ok(entries) = fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if path.is_dir() {
            if name != "target" && !name.starts_with('.') {
                rust_files(&path, found);
            }
        } else if name.ends_with(".rs") {
            found.push(path);
        }
    }
}

#[test]
fn every_rust_file_opens_with_a_module_doc_line() {
    let root = workspace_root();
    let mut files = Vec::new();
    rust_files(&root.join("crates"), &mut files);
    rust_files(&root.join("tests"), &mut files);
    assert!(files.len() > 10, "found only {} files; is the root right?", files.len());
    let offenders: Vec<String> = files
        .iter()
        .filter(|path| !fs::read_to_string(path).is_ok_and(|text| text.starts_with("//!")))
        .map(|path| path.strip_prefix(&root).unwrap_or(path).display().to_string())
        .collect();
    assert!(offenders.is_empty(), "these files do not open with a `//!` line: {offenders:#?}");
}

/// The stage crates named as dependencies in a manifest (any dependency table).
fn stage_dependencies(manifest: &str) -> Vec<&'static str> {
    let mut in_dependencies = false;
    let mut found = Vec::new();
    for line in manifest.lines().map(str::trim) {
        if line.starts_with('[') {
            in_dependencies = line.contains("dependencies");
            continue;
        }
        if !in_dependencies {
            continue;
        }
        let key = line.split(['=', '.', ' ']).next().unwrap_or_default();
        if let Some(stage) = STAGE_CRATES.iter().find(|s| **s == key) {
            found.push(*stage);
        }
    }
    found
}

#[test]
fn stage_crates_depend_on_each_other_only_where_architecture_says_so() {
    let root = workspace_root();
    let architecture = fs::read_to_string(root.join("ARCHITECTURE.md")).expect("ARCHITECTURE.md exists");
    let mut missing = Vec::new();
    for stage in STAGE_CRATES {
        let manifest = fs::read_to_string(root.join("crates").join(stage).join("Cargo.toml")).expect("manifest");
        for dependency in stage_dependencies(&manifest) {
            let edge = format!("`{stage} -> {dependency}`");
            if !architecture.contains(&edge) {
                missing.push(edge);
            }
        }
    }
    assert!(missing.is_empty(), "stage-to-stage edges not recorded in ARCHITECTURE.md: {missing:?}");
}

#[test]
fn the_manifest_parser_sees_every_form() {
    let manifest = "[package]\nname = \"behavior\"\n[dependencies]\ncommon.workspace = true\ntrajectory = { path = \"../trajectory\" }\n[dev-dependencies]\nprediction.workspace = true\n";
    assert_eq!(stage_dependencies(manifest), vec!["trajectory", "prediction"]);
}
