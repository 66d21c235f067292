//! `report.html`: one self-contained page per run (inline CSS and script, no network) with a
//! top-down canvas replay (play, pause, scrub), and the SVG plots (`*.svg` next to it and inline):
//! speed, acceleration and jerk against their limits, localization error, the behavior state,
//! per-stage step times and input ages.
//!
//! The page is assembled at the end of the run from the streams `replay.rs` wrote during it,
//! streaming them again: the series are binned into the plots' pixel columns and the replay file
//! is copied into the page line by line, so memory does not grow with the drive. The script and
//! style sheet are `assets/report.js` and `assets/report.css`.

use crate::replay::{BEHAVIOR_STATES, REPLAY_FILE, SERIES_FILE, STAGE_NAMES};
use crate::report::Report;
use crate::svg::{Combine, Plot, escape};
use serde::Deserialize;
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

/// The page's name in the report folder.
pub const REPORT_FILE: &str = "report.html";

const SCRIPT: &str = include_str!("../assets/report.js");
const STYLE: &str = include_str!("../assets/report.css");

/// Stage colours, in [`STAGE_NAMES`] order.
const STAGE_COLORS: [&str; 4] = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728"];

#[derive(Debug, Deserialize)]
struct Header {
    speed_limit_mps: f64,
    max_accel_mps2: f64,
    max_jerk_mps3: f64,
}

#[derive(Debug, Deserialize)]
struct SeriesLine {
    t: f64,
    v: f64,
    a: f64,
    j: f64,
    le: Option<f64>,
    b: usize,
    s: [Option<f64>; 4],
    g: [Option<f64>; 4],
}

fn invalid(message: String) -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::InvalidData, message)
}

/// Which stages ran, in [`STAGE_NAMES`] order (a parking run has no prediction or behavior, an
/// intersection run no localization or behavior).
fn stages_run(report: &Report) -> [bool; 4] {
    let stages = &report.stages;
    [stages.localization.is_some(), stages.prediction.is_some(), stages.behavior.is_some(), stages.trajectory.is_some()]
}

/// Builds the plots from the streams in `dir`: only those that apply to the run (no localization
/// error without localization, no behavior state without behavior, only the stages that ran).
fn plots(dir: &Path, report: &Report) -> std::io::Result<Vec<Plot>> {
    let duration_s = report.sim_time_s;
    let ran = stages_run(report);
    let mut replay = BufReader::new(File::open(dir.join(REPLAY_FILE))?);
    let mut first = String::new();
    replay.read_line(&mut first)?;
    let header: Header =
        serde_json::from_str(&first).map_err(|e| invalid(format!("{REPLAY_FILE}: bad header: {e}")))?;
    let mut speed = Plot::new("speed", "Speed", "m/s", duration_s, Combine::Max)
        .with_series("speed", "#1f77b4")
        .with_reference(&format!("limit {:.1}", header.speed_limit_mps), header.speed_limit_mps);
    let mut accel = Plot::new("acceleration", "Acceleration (largest per column)", "m/s²", duration_s, Combine::Max)
        .with_series("|a|", "#9467bd")
        .with_reference(&format!("limit {:.0}", header.max_accel_mps2), header.max_accel_mps2);
    let mut jerk = Plot::new("jerk", "Jerk (largest per column)", "m/s³", duration_s, Combine::Max)
        .with_series("|j|", "#8c564b")
        .with_reference(&format!("limit {:.0}", header.max_jerk_mps3), header.max_jerk_mps3);
    let mut localization = Plot::new("localization", "Localization position error", "m", duration_s, Combine::Max)
        .with_series("error", "#17becf")
        .with_reference("target 0.1", 0.1);
    let mut behavior = Plot::new("behavior", "Behavior state", "", duration_s, Combine::Last)
        .with_series("state", "#2ca02c")
        .with_categories(BEHAVIOR_STATES.iter().map(|s| format!("{s:?}")));
    let mut steps = Plot::new("step-times", "Stage step times (wall clock)", "µs", duration_s, Combine::Max);
    let mut ages = Plot::new("input-ages", "Stage input ages", "ms", duration_s, Combine::Max);
    // The series index of each stage that ran.
    let mut series_of = [None; 4];
    for (stage, (name, color)) in STAGE_NAMES.iter().zip(STAGE_COLORS).enumerate() {
        if ran[stage] {
            series_of[stage] = Some(steps.series.len());
            steps = steps.with_series(name, color);
            ages = ages.with_series(name, color);
        }
    }
    let series = BufReader::new(File::open(dir.join(SERIES_FILE))?);
    for (number, line) in series.lines().enumerate() {
        let line = line?;
        let sample: SeriesLine =
            serde_json::from_str(&line).map_err(|e| invalid(format!("{SERIES_FILE}:{}: {e}", number + 1)))?;
        speed.add(0, sample.t, sample.v);
        accel.add(0, sample.t, sample.a);
        jerk.add(0, sample.t, sample.j);
        if let Some(error_m) = sample.le {
            localization.add(0, sample.t, error_m);
        }
        behavior.add(0, sample.t, sample.b as f64);
        for (stage, series) in series_of.iter().enumerate() {
            let Some(series) = *series else { continue };
            if let Some(step_us) = sample.s[stage] {
                steps.add(series, sample.t, step_us);
            }
            if let Some(age_ms) = sample.g[stage] {
                ages.add(series, sample.t, age_ms);
            }
        }
    }
    let mut plots = vec![speed, accel, jerk];
    if ran[0] {
        plots.push(localization);
    }
    if ran[2] {
        plots.push(behavior);
    }
    plots.extend([steps, ages]);
    Ok(plots)
}

fn summary_rows(report: &Report) -> String {
    let value = serde_json::to_value(report).unwrap_or_default();
    let mut rows = String::new();
    let text_of = |field: &serde_json::Value| match field {
        serde_json::Value::Number(number) => match number.as_f64() {
            Some(x) if number.is_f64() => format!("{x:.3}"),
            _ => number.to_string(),
        },
        serde_json::Value::String(text) => text.clone(),
        other => other.to_string(),
    };
    if let Some(object) = value.as_object() {
        for (key, field) in object {
            match field {
                // The bicycle's tracking errors: one row per field.
                serde_json::Value::Object(fields) if key == "tracking" => {
                    for (name, field) in fields {
                        let text = text_of(field);
                        rows.push_str(&format!(
                            "<tr><th>tracking.{}</th><td>{}</td></tr>",
                            escape(name),
                            escape(&text)
                        ));
                    }
                }
                serde_json::Value::Object(_) => {}
                field => {
                    let text = text_of(field);
                    rows.push_str(&format!("<tr><th>{}</th><td>{}</td></tr>", escape(key), escape(&text)));
                }
            }
        }
    }
    rows
}

fn stage_rows(report: &Report) -> String {
    let stages = [
        ("localization", &report.stages.localization),
        ("prediction", &report.stages.prediction),
        ("behavior", &report.stages.behavior),
        ("trajectory", &report.stages.trajectory),
    ];
    let mut rows = String::new();
    for (name, stage) in stages {
        if let Some(s) = stage {
            rows.push_str(&format!(
                "<tr><th>{name}</th><td>{:.1}</td><td>{}</td><td>{:.0}</td><td>{:.0}</td><td>{:.1}</td><td>{:.1}</td><td>{}</td><td>{}</td></tr>",
                s.rate_hz, s.steps, s.step_p50_us, s.step_p99_us, s.input_age_p50_ms, s.input_age_max_ms, s.skipped_ticks, s.stalls
            ));
        }
    }
    rows
}

/// Writes `report.html` and the SVG plots into `dir`, from the streams the run wrote there and
/// the finished report. Returns the files written.
pub fn write(dir: &Path, report: &Report) -> std::io::Result<Vec<PathBuf>> {
    let plots = plots(dir, report)?;
    let mut written = Vec::new();
    let mut svgs = Vec::with_capacity(plots.len());
    for plot in &plots {
        let svg = plot.to_svg();
        let path = dir.join(format!("{}.svg", plot.id));
        std::fs::write(&path, &svg)?;
        written.push(path);
        svgs.push(svg);
    }
    let path = dir.join(REPORT_FILE);
    let mut out = BufWriter::new(File::create(&path)?);
    let title = format!("{} (seed {})", report.scenario, report.seed);
    write!(
        out,
        r#"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>Run report: {title}</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>{STYLE}</style></head>
<body data-js-errors="0" data-replay-drawn="false">
<script>(function () {{ var errors = 0; function count() {{ errors += 1; document.body.setAttribute('data-js-errors', String(errors)); }} window.addEventListener('error', count); window.addEventListener('unhandledrejection', count); }})();</script>
<header><h1>Run report: {title}</h1>
<p>{distance:.0} m in {sim:.1} s simulated, {collisions} collisions, max accel {accel:.2} m/s², max jerk {jerk:.2} m/s³{rmse}. Plots: <a href="speed.svg">SVG files</a> next to this page.</p></header>
<section id="replay-section"><h2>Replay</h2>
<div id="controls"><button id="play" type="button">Play</button>
<input id="scrub" type="range" min="0" max="0" value="0" step="1" aria-label="time">
<span id="clock">0.0 s</span>
<label>speed <select id="rate"><option value="1">1x</option><option value="4" selected>4x</option><option value="16">16x</option></select></label>
<label>zoom <select id="zoom"><option value="2">2 px/m</option><option value="5" selected>5 px/m</option><option value="10">10 px/m</option><option value="0">whole map</option></select></label></div>
<div id="stage"><canvas id="replay" width="1100" height="560"></canvas>
<div id="legend"><span class="ego">ego</span><span class="traffic">traffic</span><span class="plan">plan</span><span class="pred">predictions (opacity = probability)</span><span class="particles">particles (inset, 1 px = 1 cm)</span><span class="lanes">lane lines</span></div>
<div id="status"></div></div></section>
<section id="plots"><h2>Plots</h2>
"#,
        title = escape(&title),
        distance = report.distance_m,
        sim = report.sim_time_s,
        collisions = report.collisions,
        accel = report.max_accel_mps2,
        jerk = report.max_jerk_mps3,
        rmse = if stages_run(report)[0] {
            format!(", localization RMSE {:.3} m", report.localization_rmse_m)
        } else {
            String::new()
        },
    )?;
    for svg in &svgs {
        writeln!(out, "<figure>{svg}</figure>")?;
    }
    // A discovery run's known map over time, written by the report streams at the end.
    let known_map = dir.join(crate::known_map::KNOWN_MAP_FILE);
    if let Ok(svg) = std::fs::read_to_string(&known_map) {
        writeln!(
            out,
            "<figure>{svg}<figcaption>The map as known over time (white free, black occupied, grey unknown); the last panel with the path driven (blue) and each replan (red).</figcaption></figure>"
        )?;
        written.push(known_map);
    }
    write!(
        out,
        r#"</section>
<section id="tables"><h2>Summary</h2><table class="summary">{summary}</table>
<h2>Stages</h2><table class="stages"><tr><th>stage</th><th>rate, Hz</th><th>steps</th><th>step p50, µs</th><th>step p99, µs</th><th>input age p50, ms</th><th>input age max, ms</th><th>skipped ticks</th><th>stalls</th></tr>{stages}</table></section>
<script type="application/x-ndjson" id="replay-data">
"#,
        summary = summary_rows(report),
        stages = stage_rows(report),
    )?;
    let mut replay = BufReader::new(File::open(dir.join(REPLAY_FILE))?);
    std::io::copy(&mut replay, &mut out)?;
    write!(out, "</script>\n<script>\n{SCRIPT}\n</script>\n</body></html>\n")?;
    out.flush()?;
    written.push(path);
    Ok(written)
}
