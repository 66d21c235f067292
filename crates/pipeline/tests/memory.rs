//! Memory stays flat over drive time: ten laps of the default scenario peak at no more resident
//! memory than one lap (metrics are aggregated as the run goes), and a lap stays under 100 MB.

use std::path::Path;
use std::process::Command;

/// Runs the pipeline binary on `scenario` and returns its report's peak resident memory, MB.
fn peak_rss_mb(scenario: &Path) -> f64 {
    let output =
        Command::new(env!("CARGO_BIN_EXE_pipeline")).arg(scenario).arg("--json").output().expect("the binary runs");
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let stdout = String::from_utf8_lossy(&output.stdout);
    let last = stdout.lines().last().expect("a JSON line");
    let report: serde_json::Value = serde_json::from_str(last).expect("the last line is the report");
    report["peak_rss_mb"].as_f64().expect("peak_rss_mb on Linux")
}

#[test]
fn ten_laps_peak_at_no_more_memory_than_one() {
    if !Path::new("/proc/self/status").exists() {
        println!("skipped: no /proc/self/status on this system");
        return;
    }
    let default = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/highway.ron");
    let text = std::fs::read_to_string(&default).expect("the default scenario");
    let ten = text.replace(
        "stop: Stop(laps: Some(1.0), max_duration_s: 600.0)",
        "stop: Stop(laps: Some(10.0), max_duration_s: 6000.0)",
    );
    assert_ne!(ten, text, "the default scenario's stop line changed; update this test");
    let dir = std::env::temp_dir().join(format!("pipeline-memory-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temp folder");
    let ten_path = dir.join("highway-10-laps.ron");
    std::fs::write(&ten_path, ten).expect("written");
    let one_lap = peak_rss_mb(&default);
    let ten_laps = peak_rss_mb(&ten_path);
    println!("peak resident memory: 1 lap {one_lap:.1} MB, 10 laps {ten_laps:.1} MB");
    assert!(one_lap < 100.0, "one lap peaks at {one_lap} MB");
    // Allocator noise is a few hundred kB; growth with drive time would be megabytes.
    assert!(ten_laps <= one_lap + 1.0, "10 laps {ten_laps} MB vs 1 lap {one_lap} MB");
    let _ = std::fs::remove_dir_all(&dir);
}
