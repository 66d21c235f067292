//! The HTML report in a real browser: a short run writes `report.html`, headless Chromium loads
//! it twice (`--dump-dom` to read what the page's script set on `<body>`, `--screenshot` for a CI
//! artefact at `target/report-screenshot.png`).
//!
//! Without `/usr/bin/chromium` the browser part is skipped (the test says so and passes) unless
//! `STACK_REQUIRE_BROWSER=1`, which `.ci/run` sets after installing Debian's `chromium`.

use common::checked::Positive;
use pipeline::runtime::RunOptions;
use pipeline::scenario::LoadedScenario;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const CHROMIUM: &str = "/usr/bin/chromium";

fn short_highway() -> LoadedScenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/highway.ron");
    let mut loaded = pipeline::scenario::load(&path).expect("the shipped scenario loads");
    loaded.scenario.stop.laps = None;
    loaded.scenario.stop.max_duration_s = Positive::new(40.0).expect("positive");
    loaded
}

/// Runs chromium headless on `page` with `extra` arguments; returns its stdout.
fn chromium(page: &Path, profile: &Path, extra: &[String]) -> String {
    let _ = std::fs::remove_dir_all(profile);
    std::fs::create_dir_all(profile).expect("a fresh chromium profile folder");
    let mut command = Command::new(CHROMIUM);
    command
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-dev-shm-usage",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(extra)
        .arg(format!("file://{}", page.display()))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let output = command.output().expect("chromium starts");
    assert!(
        output.status.success(),
        "chromium failed ({}): {}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

fn body_attribute(dom: &str, name: &str) -> Option<String> {
    let start = dom.find("<body")?;
    let tag = &dom[start..start + dom[start..].find('>')?];
    let key = format!("{name}=\"");
    let value_start = tag.find(&key)? + key.len();
    Some(tag[value_start..value_start + tag[value_start..].find('"')?].to_owned())
}

#[test]
fn the_html_report_draws_its_replay_in_a_browser_without_errors() {
    let tmp = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let dir = tmp.join("browser-report");
    let _ = std::fs::remove_dir_all(&dir);
    let options = RunOptions { report_dir: Some(dir.clone()), ..RunOptions::default() };
    let outcome = pipeline::runtime::stages::run_with_stack(&short_highway(), &options).expect("the run starts");
    pipeline::output::write_report(&dir, &outcome.report).expect("the report is written");

    let page = dir.join("report.html");
    let html = std::fs::read_to_string(&page).unwrap();
    // Self-contained: no external scripts, styles or images (the only URL is SVG's namespace).
    assert!(!html.contains("<link") && !html.contains(" src="), "external resources in report.html");
    assert_eq!(html.matches("http").count(), html.matches("http://www.w3.org/2000/svg").count());
    for plot in ["speed", "acceleration", "jerk", "localization", "behavior", "step-times", "input-ages"] {
        let svg = std::fs::read_to_string(dir.join(format!("{plot}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"), "{plot}.svg");
        assert!(html.contains(&format!("id=\"plot-{plot}\"")), "{plot} is inline in the page");
    }

    if !Path::new(CHROMIUM).exists() {
        assert!(
            std::env::var("STACK_REQUIRE_BROWSER").as_deref() != Ok("1"),
            "STACK_REQUIRE_BROWSER=1 but {CHROMIUM} is missing"
        );
        println!("skipped: {CHROMIUM} not found (set STACK_REQUIRE_BROWSER=1 to require it)");
        return;
    }
    let dom = chromium(
        &page,
        &tmp.join("chromium-profile-dom"),
        &["--virtual-time-budget=10000".into(), "--dump-dom".into()],
    );
    assert_eq!(body_attribute(&dom, "data-js-errors").as_deref(), Some("0"), "script errors in the page");
    assert_eq!(body_attribute(&dom, "data-replay-drawn").as_deref(), Some("true"), "the replay canvas is blank");
    let frames: usize = body_attribute(&dom, "data-frames").and_then(|f| f.parse().ok()).unwrap_or(0);
    // 40 s at 5 Hz.
    assert!((195..=201).contains(&frames), "{frames} replay frames");

    let screenshot = tmp.parent().expect("target/tmp has a parent").join("report-screenshot.png");
    let _ = std::fs::remove_file(&screenshot);
    chromium(
        &page,
        &tmp.join("chromium-profile-screenshot"),
        &[
            "--virtual-time-budget=10000".into(),
            "--hide-scrollbars".into(),
            format!("--screenshot={}", screenshot.display()),
            "--window-size=1280,900".into(),
        ],
    );
    let png = std::fs::read(&screenshot).expect("the screenshot is written");
    assert!(png.starts_with(b"\x89PNG") && png.len() > 10_000, "{} bytes", png.len());
    println!("screenshot: {}", screenshot.display());
}
