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
        // A crate may be its own dev-dependency (to turn on its `fixtures` feature for its tests).
        for dependency in stage_dependencies(&manifest).into_iter().filter(|dependency| *dependency != stage) {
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

/// The `.rs` files under `dir` with their text, comment lines dropped (a doc link is not an
/// import).
fn code_of(dir: &Path) -> Vec<(PathBuf, String)> {
    let mut files = Vec::new();
    rust_files(dir, &mut files);
    files.sort();
    files
        .into_iter()
        .map(|path| {
            let text = fs::read_to_string(&path).unwrap_or_default();
            let code: Vec<&str> = text.lines().filter(|line| !line.trim_start().starts_with("//")).collect();
            (path, code.join("\n"))
        })
        .collect()
}

/// The names `text` reaches as `crate::NAME`.
fn crate_paths(text: &str) -> std::collections::BTreeSet<String> {
    let mut found = std::collections::BTreeSet::new();
    let mut rest = text;
    while let Some(at) = rest.find("crate::") {
        let after = &rest[at + "crate::".len()..];
        let name: String = after.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
        // `crate::{a, b}` imports several at once.
        if name.is_empty() && after.starts_with('{') {
            let group = &after[1..after.find('}').unwrap_or(after.len())];
            for item in group.split(',') {
                let item: String = item.trim().chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                if !item.is_empty() {
                    found.insert(item);
                }
            }
        } else if !name.is_empty() {
            found.insert(name);
        }
        rest = after;
    }
    found
}

/// Pipeline's top-level modules (a folder or a file under `src/`) and which of them each one
/// imports.
fn pipeline_module_graph(src: &Path) -> std::collections::BTreeMap<String, std::collections::BTreeSet<String>> {
    let mut graph: std::collections::BTreeMap<String, std::collections::BTreeSet<String>> = Default::default();
    for (path, code) in code_of(src) {
        let relative = path.strip_prefix(src).expect("under src");
        let first = relative.components().next().expect("a file").as_os_str().to_string_lossy().to_string();
        let module = first.trim_end_matches(".rs").to_owned();
        if module == "main" || module == "lib" {
            continue;
        }
        let edges = graph.entry(module.clone()).or_default();
        edges.extend(crate_paths(&code).into_iter().filter(|target| *target != module));
    }
    graph
}

/// A cycle in `graph`, as the modules along it, if there is one.
fn find_cycle(graph: &std::collections::BTreeMap<String, std::collections::BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &std::collections::BTreeMap<String, std::collections::BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut std::collections::BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(at) = path.iter().position(|n| n == node) {
            let mut cycle = path[at..].to_vec();
            cycle.push(node.to_owned());
            return Some(cycle);
        }
        if done.contains(node) {
            return None;
        }
        path.push(node.to_owned());
        for next in graph.get(node).into_iter().flatten() {
            if graph.contains_key(next.as_str())
                && let Some(cycle) = visit(next, graph, path, done)
            {
                return Some(cycle);
            }
        }
        path.pop();
        done.insert(node.to_owned());
        None
    }
    let mut done = std::collections::BTreeSet::new();
    graph.keys().find_map(|node| visit(node, graph, &mut Vec::new(), &mut done))
}

#[test]
fn pipeline_modules_import_each_other_without_a_cycle() {
    let graph = pipeline_module_graph(&workspace_root().join("crates/pipeline/src"));
    for module in ["scenario", "runtime", "cli", "ports"] {
        assert!(graph.contains_key(module), "pipeline has no `{module}` module: {:?}", graph.keys());
    }
    assert_eq!(find_cycle(&graph), None, "an import cycle between pipeline's modules");
    assert!(
        graph["ports"].is_empty() || graph["ports"].iter().all(|m| m == "scenario"),
        "ports import {:?}",
        graph["ports"]
    );
}

#[test]
fn output_is_a_crate_below_the_pipeline() {
    // What a run leaves behind is read and written without the runtime, the scenario format or
    // the command line: the output crate depends on no pipeline code, and pipeline has no output
    // module of its own besides the re-export.
    let root = workspace_root();
    let manifest = fs::read_to_string(root.join("crates/output/Cargo.toml")).expect("crates/output/Cargo.toml");
    assert!(!manifest.lines().any(|line| line.trim_start().starts_with("pipeline")), "output depends on pipeline");
    assert!(!root.join("crates/pipeline/src/output").exists(), "pipeline has an output module again");
    let found = offenders(&root.join("crates/output/src"), &["pipeline::", "crate::runtime", "crate::scenario"], &root);
    assert!(found.is_empty(), "output names pipeline code: {found:#?}");
}

#[test]
fn the_cycle_finder_finds_a_cycle_and_only_a_cycle() {
    let edges = |list: &[(&str, &[&str])]| {
        list.iter()
            .map(|(from, to)| ((*from).to_owned(), to.iter().map(|t| (*t).to_owned()).collect()))
            .collect::<std::collections::BTreeMap<String, std::collections::BTreeSet<String>>>()
    };
    assert_eq!(find_cycle(&edges(&[("a", &["b"]), ("b", &["c"]), ("c", &[])])), None);
    let cycle = find_cycle(&edges(&[("a", &["b"]), ("b", &["c"]), ("c", &["a"])])).expect("a cycle");
    assert_eq!(cycle.first(), cycle.last());
    assert_eq!(
        crate_paths("use crate::{output::report, ports};\nlet x = crate::runtime::run;"),
        ["output", "ports", "runtime"].iter().map(|s| (*s).to_owned()).collect()
    );
}

/// Files under `dir` whose code contains one of `needles`, with the needle.
fn offenders(dir: &Path, needles: &[&str], root: &Path) -> Vec<String> {
    code_of(dir)
        .into_iter()
        .flat_map(|(path, code)| {
            needles
                .iter()
                .filter(|needle| code.contains(**needle))
                .map(|needle| format!("{}: {needle}", path.strip_prefix(root).unwrap_or(&path).display()))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// How a thread or a channel is created (a channel type named in a signature is fine).
const THREADS_AND_CHANNELS: [&str; 9] = [
    "thread::spawn",
    "thread::Builder",
    "thread::scope",
    "spawn_scoped",
    "crossbeam_channel::bounded",
    "crossbeam_channel::unbounded",
    ", bounded}",
    "mpsc::channel",
    "sync_channel",
];
const CLOCKS_AND_THREADS: [&str; 6] =
    ["Instant::now", "SystemTime", "thread::sleep", "thread::spawn", "thread::Builder", "thread::scope"];

#[test]
fn threads_and_channels_are_created_only_in_pipelines_runtime() {
    let root = workspace_root();
    let src = root.join("crates/pipeline/src");
    let mut found = Vec::new();
    for entry in fs::read_dir(&src).expect("pipeline/src").flatten() {
        if entry.file_name() != "runtime" {
            let path = entry.path();
            if path.is_dir() {
                found.extend(offenders(&path, &THREADS_AND_CHANNELS, &root));
            } else if path.extension().is_some_and(|e| e == "rs") {
                let code = fs::read_to_string(&path).unwrap_or_default();
                found.extend(
                    THREADS_AND_CHANNELS
                        .iter()
                        .filter(|n| code.contains(**n))
                        .map(|n| format!("{}: {n}", path.display())),
                );
            }
        }
    }
    assert!(found.is_empty(), "threads or channels created outside pipeline's runtime/: {found:#?}");
    let runtime = offenders(&src.join("runtime"), &["thread::Builder"], &root);
    assert!(!runtime.is_empty(), "the runtime starts no named thread? the check is looking in the wrong place");
}

#[test]
fn stage_crates_the_simulation_and_output_read_no_clock_and_start_no_thread() {
    let root = workspace_root();
    let mut crates: Vec<&str> = STAGE_CRATES.to_vec();
    crates.extend(["common", "sim", "commonroad", "output"]);
    let mut found = Vec::new();
    for name in crates {
        let src = root.join("crates").join(name).join("src");
        assert!(src.is_dir(), "crates/{name}/src is missing");
        found.extend(offenders(&src, &CLOCKS_AND_THREADS, &root));
        found.extend(offenders(&src, &THREADS_AND_CHANNELS, &root));
    }
    assert!(found.is_empty(), "clock reads or threads in a stage crate, the simulation or output: {found:#?}");
}

#[test]
fn the_simulation_reads_no_file() {
    let root = workspace_root();
    let found = offenders(
        &root.join("crates/sim/src"),
        &["std::fs", "File::open", "fs::read", "read_to_string", "BufReader"],
        &root,
    );
    assert!(found.is_empty(), "the simulated worlds read files (the scenario loader hands them data): {found:#?}");
}

#[test]
fn no_source_file_is_longer_than_800_lines() {
    let root = workspace_root();
    let mut files = Vec::new();
    for entry in fs::read_dir(root.join("crates")).expect("crates/").flatten() {
        rust_files(&entry.path().join("src"), &mut files);
    }
    assert!(files.len() > 20, "found only {} source files", files.len());
    let long: Vec<String> = files
        .iter()
        .filter_map(|path| {
            let lines = fs::read_to_string(path).ok()?.lines().count();
            (lines > 800).then(|| format!("{}: {lines} lines", path.strip_prefix(&root).unwrap_or(path).display()))
        })
        .collect();
    assert!(long.is_empty(), "source files over 800 lines: {long:#?}");
}
