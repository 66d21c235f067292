//! The command line on a closed standard output (`pipeline ... | head -1`): no panic, the same
//! exit code.

use std::path::Path;
use std::process::{Command, Stdio};

#[test]
fn a_closed_standard_output_is_not_a_panic() {
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/parking.ron");
    let mut child = Command::new(env!("CARGO_BIN_EXE_pipeline"))
        .arg("validate")
        .arg(&scenario)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts");
    // Close the reading end before the binary prints: its write fails with a broken pipe.
    drop(child.stdout.take());
    let output = child.wait_with_output().expect("the binary ends");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(output.status.success(), "{:?}: {stderr}", output.status);
}
