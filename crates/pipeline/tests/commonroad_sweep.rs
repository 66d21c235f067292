//! `pipeline commonroad-sweep` and `pipeline sweep-merge` end to end: a folder with a shared
//! scenario and a malformed file gives one row each (a load error is a row, not an abort), the
//! shards of a folder merge into the unsharded sweep's rows, and a bad `runs.jsonl` is an error
//! naming its file and line.

use pipeline::cli::commonroad_sweep::{CommonRoadSweepPlan, run_commonroad_sweep};
use pipeline::cli::sweep_merge::{MergeError, merge};
use pipeline::output::commonroad_sweep::{CommonRoadRow, CommonRoadSummary};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("a temp folder");
    dir
}

fn sweep(folder: &Path, shard: Option<&str>, out: &Path, solutions: bool) -> ExitCode {
    let plan = CommonRoadSweepPlan::new(folder, shard, 2, 2).expect("a valid plan");
    run_commonroad_sweep(&plan, out, solutions)
}

/// The rows of `dir/runs.jsonl` without their wall-clock fields.
fn rows(dir: &Path) -> Vec<CommonRoadRow> {
    let text = std::fs::read_to_string(dir.join("runs.jsonl")).expect("runs.jsonl");
    text.lines()
        .map(|line| {
            let mut row: CommonRoadRow = serde_json::from_str(line).expect("a row");
            (row.wall_time_s, row.planning_p50_us, row.planning_p99_us) = (0.0, None, None);
            row
        })
        .collect()
}

fn summary(dir: &Path) -> CommonRoadSummary {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary.json")).expect("JSON")
}

#[test]
fn a_folder_sweep_gives_one_row_per_file_and_its_shards_merge_into_it() {
    let Some(us101) = common::testdata::data_path("commonroad/USA_US101-3_3_T-1.xml") else { return };
    let root = temp_dir("cr-folder-sweep");
    let folder = root.join("scenarios");
    std::fs::create_dir_all(&folder).expect("a folder");
    std::fs::copy(&us101, folder.join("USA_US101-3_3_T-1.xml")).expect("copies");
    std::fs::write(folder.join("malformed.xml"), "<commonRoad><lanelet id=\"1\">").expect("writes");

    let whole = root.join("whole");
    assert_eq!(sweep(&folder, None, &whole, true), ExitCode::from(1), "one file cannot be run");
    let all = rows(&whole);
    assert_eq!(all.len(), 2, "{all:?}");
    let (reached, broken) = (&all[0], &all[1]);
    assert_eq!(reached.file, "USA_US101-3_3_T-1.xml");
    assert!(reached.goal_reached && reached.succeeded(), "{reached:?}");
    assert_eq!(reached.benchmark_id.as_deref(), Some("KS2:SM1:USA_US101-3_3_T-1:2018b"));
    assert_eq!(reached.collisions, 0);
    assert!(reached.solution_states > 0);
    assert_eq!(broken.file, "malformed.xml");
    assert!(broken.error.as_deref().is_some_and(|e| e.contains("malformed.xml")), "{broken:?}");
    let counts = summary(&whole);
    assert_eq!((counts.scenarios, counts.goal_reached, counts.failed, counts.load_errors), (2, 1, 0, 1));
    assert_eq!(counts.worst_planning_p99.map(|w| w.file).as_deref(), Some("USA_US101-3_3_T-1.xml"));
    assert!(whole.join("solutions/USA_US101-3_3_T-1.xml").is_file());
    assert!(std::fs::read_to_string(whole.join("index.html")).expect("index.html").contains("malformed.xml"));

    let shards = [root.join("shard-0"), root.join("shard-1")];
    for (i, shard) in shards.iter().enumerate() {
        let _ = sweep(&folder, Some(&format!("{i}/2")), shard, false);
        assert_eq!(rows(shard).len(), 1, "one file per shard");
    }
    let merged = root.join("merged");
    assert!(!merge(&merged, &shards).expect("merges"), "the malformed file fails the merge's verdict");
    assert_eq!(rows(&merged), all);
    let merged_counts = summary(&merged);
    assert_eq!(
        (merged_counts.scenarios, merged_counts.goal_reached, merged_counts.failed, merged_counts.load_errors),
        (2, 1, 0, 1)
    );
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_malformed_line_or_a_missing_folder_is_an_error_naming_it() {
    let root = temp_dir("cr-merge-bad");
    let shard = root.join("shard-0");
    std::fs::create_dir_all(&shard).expect("a folder");
    let row = CommonRoadRow::load_error("a.xml", "a.xml: not XML".into());
    let line = serde_json::to_string(&row).expect("serialises");
    std::fs::write(shard.join("runs.jsonl"), format!("{line}\n{{\"file\": \"b.xml\", \"goal\n")).expect("writes");
    match merge(&root.join("out"), std::slice::from_ref(&shard)) {
        Err(error @ MergeError::Malformed { line: 2, .. }) => {
            let message = error.to_string();
            assert!(message.contains(&format!("{}:2:", shard.join("runs.jsonl").display())), "{message}");
        }
        other => panic!("not a malformed-line error: {other:?}"),
    }
    let missing = root.join("shard-9");
    match merge(&root.join("out"), &[shard.clone(), missing.clone()]) {
        Err(MergeError::Malformed { .. }) => {}
        other => panic!("the first shard's error comes first: {other:?}"),
    }
    std::fs::write(shard.join("runs.jsonl"), format!("{line}\n")).expect("writes");
    match merge(&root.join("out"), &[shard.clone(), missing.clone()]) {
        Err(MergeError::NoFolder(path)) => assert_eq!(path, missing),
        other => panic!("not a missing-folder error: {other:?}"),
    }
    match merge(&root.join("out"), &[shard.clone(), shard.clone()]) {
        Err(error @ MergeError::Duplicate { .. }) => assert!(error.to_string().contains("a.xml"), "{error}"),
        other => panic!("not a duplicate error: {other:?}"),
    }
    let _ = std::fs::remove_dir_all(&root);
}
