//! The run command's overrides of the scenario: `--duration-s` replaces its stop (laps and
//! longest run), `--clock` its clock, and a bad value is a clear error with exit code 2.

use std::path::Path;
use std::process::Command;

fn run(args: &[&str]) -> std::process::Output {
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/highway.ron");
    Command::new(env!("CARGO_BIN_EXE_pipeline")).arg(&scenario).args(args).output().expect("the binary runs")
}

fn report(output: &std::process::Output) -> serde_json::Value {
    let stdout = String::from_utf8_lossy(&output.stdout);
    let line = stdout.lines().last().expect("the JSON line");
    serde_json::from_str(line).expect("the last line is the report")
}

#[test]
fn duration_replaces_the_stop_and_the_clock_can_be_wall() {
    // highway.ron stops after a lap (about 330 s); two seconds instead, on the wall clock.
    let output = run(&["--duration-s", "2", "--clock", "wall", "--json"]);
    assert!(output.status.success(), "{:?}: {}", output.status, String::from_utf8_lossy(&output.stderr));
    let report = report(&output);
    let sim_time_s = report["sim_time_s"].as_f64().expect("a simulated time");
    assert!((sim_time_s - 2.0).abs() < 0.05, "ran {sim_time_s} s");
    // In real time the run's wall time is at least its simulated time.
    assert!(report["wall_time_s"].as_f64().expect("a wall time") >= 1.9, "{report}");
}

#[test]
fn a_bad_override_is_an_error_naming_the_flag() {
    for bad in ["0", "-3", "NaN", "inf"] {
        let output = run(&[&format!("--duration-s={bad}")]);
        assert_eq!(output.status.code(), Some(2), "--duration-s {bad}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(stderr.contains("--duration-s") && stderr.contains("positive"), "{stderr}");
    }
    let output = run(&["--clock", "sundial"]);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("sundial"));
}
