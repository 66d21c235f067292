//! The report's streams, written while the run goes so memory stays flat however long the drive:
//! `replay.jsonl` (a header with the map and limits, then one scene frame per 0.2 s) and
//! `series.jsonl` (one line of time series per 0.1 s: speed, acceleration and jerk maxima,
//! localization error, behavior state, per-stage step times and input ages). Coordinates are
//! rounded to centimetres. `html_report.rs` assembles `report.html` and the SVG plots from these
//! files at the end, streaming them again.
//!
//! Line formats (all JSON, keys short because there are many lines):
//! - header: `{"scenario","seed","speed_limit_mps","max_accel_mps2","max_jerk_mps3","states":[..],
//!   "stages":[..],"lanes":[[x,y,x,y..]..],"landmarks":[x,y,..]}` (`states` empty without a
//!   behavior stage; `lanes` the map's own lines without a road, see `recording::StaticMap`);
//! - frame: `{"t":s,"b":state,"e":[x,y,heading,speed],"v":[[id,x,y,heading,length,width]..],"p":[x,y..],
//!   "q":[[probability,x,y,x,y..]..],"m":[x,y,heading],"k":[dx_cm,dy_cm,..]}` (`p` plan, `q`
//!   predictions, `m` estimate, `k` particles relative to the estimate, in centimetres);
//! - series: `{"t":s,"v":mps,"a":mps2,"j":mps3,"le":m|null,"b":state,"s":[us|null;4],"g":[ms|null;4]}`.

use crate::json_text::{push_fixed, push_str};
use crate::recording::{Frame, MIN_DRAWN_PROBABILITY, StaticMap, StepTiming, decimated};
use common::geometry::Vec2;
use common::maps::LandmarkMap;
use common::messages::BehaviorState;
use common::time::Stamp;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The replay file's name in the report folder.
pub const REPLAY_FILE: &str = "replay.jsonl";
/// The time-series file's name in the report folder.
pub const SERIES_FILE: &str = "series.jsonl";
/// Stage names, in the order of the series' per-stage arrays.
pub const STAGE_NAMES: [&str; 4] = ["localization", "prediction", "behavior", "trajectory"];
/// Behavior states, in the order of the series' state index.
pub const BEHAVIOR_STATES: [BehaviorState; 5] = [
    BehaviorState::KeepLane,
    BehaviorState::PrepareLaneChangeLeft,
    BehaviorState::PrepareLaneChangeRight,
    BehaviorState::LaneChangeLeft,
    BehaviorState::LaneChangeRight,
];

/// World ticks (0.02 s) per series line: 10 Hz.
pub const SERIES_EVERY_TICKS: u64 = 5;
/// World ticks per replay frame: 5 Hz.
pub const REPLAY_EVERY_TICKS: u64 = 10;
/// Simulated time a report keeps at the full rates above. A longer planned run thins both
/// streams evenly, by the whole factor that keeps them about as long as this much driving
/// would: a 24-hour drive writes a series line every 1.2 s and a frame every 2.4 s, not 2 GB of
/// report (measured at the full rates: 957 MB each for `replay.jsonl` and `report.html`).
pub const FULL_RATE_S: f64 = 7200.0;

/// The series' and the replay's strides in world ticks, [`SERIES_EVERY_TICKS`] and
/// [`REPLAY_EVERY_TICKS`] times the thinning factor of a run planned to last `duration_s` (see
/// [`FULL_RATE_S`]; 1 for a run that short or shorter, or for a duration that is not finite).
#[must_use]
pub fn strides(duration_s: f64) -> (u64, u64) {
    let factor =
        if duration_s.is_finite() && duration_s > FULL_RATE_S { (duration_s / FULL_RATE_S).ceil() as u64 } else { 1 };
    (SERIES_EVERY_TICKS * factor, REPLAY_EVERY_TICKS * factor)
}

/// Lane lines are sampled every this many metres.
const LANE_SAMPLE_M: f64 = 4.0;
/// At most this many points per predicted trajectory in the replay.
const PREDICTION_POINTS: usize = 12;
/// At most this many points of the plan in the replay.
const PLAN_POINTS: usize = 25;

/// The limits the plots are drawn against, and what the header names.
#[derive(Debug, Clone)]
pub struct ReplayHeader<'a> {
    /// Scenario name.
    pub scenario: &'a str,
    /// Seed.
    pub seed: u64,
    /// Speed limit, m/s.
    pub speed_limit_mps: f64,
    /// Acceleration limit, m/s^2.
    pub max_accel_mps2: f64,
    /// Jerk limit, m/s^3.
    pub max_jerk_mps3: f64,
    /// Whether the run has a behavior stage (without one the header lists no states, so the
    /// page names none).
    pub behavior: bool,
    /// How long the run may last (the scenario's `max_duration_s`), seconds: a run planned
    /// longer than [`FULL_RATE_S`] is written thinned (see [`strides`]).
    pub planned_duration_s: f64,
}

/// Index of a behavior state in [`BEHAVIOR_STATES`].
#[must_use]
pub fn state_index(state: BehaviorState) -> usize {
    BEHAVIOR_STATES.iter().position(|s| *s == state).unwrap_or(0)
}

/// Per-tick motion, as `metrics.rs` measures it (finite differences over 0.02 s).
#[derive(Debug, Clone, Default)]
struct Motion {
    last_position: Option<Vec2>,
    last_velocity: Option<Vec2>,
    last_accel: Option<Vec2>,
    speed_mps: f64,
    window_accel_mps2: f64,
    window_jerk_mps3: f64,
}

impl Motion {
    fn record(&mut self, position: Vec2, dt_s: f64) {
        if let Some(last) = self.last_position {
            let velocity = (position - last) / dt_s;
            self.speed_mps = velocity.length();
            if let Some(last_velocity) = self.last_velocity {
                let accel = (velocity - last_velocity) / dt_s;
                self.window_accel_mps2 = self.window_accel_mps2.max(accel.length());
                if let Some(last_accel) = self.last_accel {
                    self.window_jerk_mps3 = self.window_jerk_mps3.max(((accel - last_accel) / dt_s).length());
                }
                self.last_accel = Some(accel);
            }
            self.last_velocity = Some(velocity);
        }
        self.last_position = Some(position);
    }
}

/// The two report streams being written.
pub struct ReplayWriter {
    replay: BufWriter<File>,
    series: BufWriter<File>,
    line: String,
    motion: Motion,
    window_error_m: Option<f64>,
    state: usize,
    window_step_us: [Option<f64>; 4],
    window_input_age_ms: [Option<f64>; 4],
    dir: PathBuf,
    trail: crate::known_map::Trail,
    /// World ticks per series line and per frame ([`strides`]).
    strides: (u64, u64),
}

fn push_xy(out: &mut String, x: f64, y: f64) {
    push_fixed(out, x, 2);
    out.push(',');
    push_fixed(out, y, 2);
}

fn push_optional(out: &mut String, value: Option<f64>, decimals: usize) {
    match value {
        Some(value) => push_fixed(out, value, decimals),
        None => out.push_str("null"),
    }
}

impl ReplayWriter {
    /// Creates `dir` (if needed) and the two files, and writes the header with the static map.
    pub fn create(
        dir: &Path,
        header: &ReplayHeader<'_>,
        map: StaticMap<'_>,
        landmarks: &LandmarkMap,
    ) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let mut writer = Self {
            replay: BufWriter::new(File::create(dir.join(REPLAY_FILE))?),
            series: BufWriter::new(File::create(dir.join(SERIES_FILE))?),
            line: String::with_capacity(16 * 1024),
            motion: Motion::default(),
            window_error_m: None,
            state: 0,
            window_step_us: [None; 4],
            window_input_age_ms: [None; 4],
            dir: dir.to_path_buf(),
            trail: crate::known_map::Trail::default(),
            strides: strides(header.planned_duration_s),
        };
        let out = &mut writer.line;
        out.push_str(r#"{"scenario":"#);
        push_str(out, header.scenario);
        out.push_str(r#","seed":"#);
        push_fixed(out, header.seed as f64, 0);
        out.push_str(r#","speed_limit_mps":"#);
        push_fixed(out, header.speed_limit_mps, 3);
        out.push_str(r#","max_accel_mps2":"#);
        push_fixed(out, header.max_accel_mps2, 3);
        out.push_str(r#","max_jerk_mps3":"#);
        push_fixed(out, header.max_jerk_mps3, 3);
        out.push_str(r#","states":["#);
        let states: &[BehaviorState] = if header.behavior { &BEHAVIOR_STATES } else { &[] };
        for (k, state) in states.iter().enumerate() {
            if k > 0 {
                out.push(',');
            }
            push_str(out, &format!("{state:?}"));
        }
        out.push_str(r#"],"stages":["#);
        for (k, stage) in STAGE_NAMES.iter().enumerate() {
            if k > 0 {
                out.push(',');
            }
            push_str(out, stage);
        }
        out.push_str(r#"],"lanes":["#);
        match map {
            StaticMap::Road(road) => {
                let lanes = road.lanes();
                let samples = (road.length_m() / LANE_SAMPLE_M).ceil().max(1.0) as usize;
                for line in 0..=lanes.count {
                    if line > 0 {
                        out.push(',');
                    }
                    out.push('[');
                    let d = line as f64 * lanes.width_m;
                    for k in 0..=samples {
                        if k > 0 {
                            out.push(',');
                        }
                        let p = road.to_cartesian(road.length_m() * k as f64 / samples as f64, d);
                        push_xy(out, p.x, p.y);
                    }
                    out.push(']');
                }
            }
            // The page draws the first and the last line as boundaries, the others dashed (see
            // `MapLine`: a map's lines come in that order).
            StaticMap::Lines(lines) => {
                for (line, map_line) in lines.iter().enumerate() {
                    if line > 0 {
                        out.push(',');
                    }
                    out.push('[');
                    for (k, p) in map_line.points.iter().enumerate() {
                        if k > 0 {
                            out.push(',');
                        }
                        push_xy(out, p.x, p.y);
                    }
                    out.push(']');
                }
            }
        }
        out.push_str(r#"],"landmarks":["#);
        for (k, landmark) in landmarks.landmarks().iter().enumerate() {
            if k > 0 {
                out.push(',');
            }
            push_xy(out, landmark.x_m, landmark.y_m);
        }
        out.push_str("]}\n");
        writer.replay.write_all(writer.line.as_bytes())?;
        Ok(writer)
    }

    /// The report folder.
    #[must_use]
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// World ticks per replay frame: [`REPLAY_EVERY_TICKS`], or more for a long run
    /// ([`strides`]); [`Self::frame`] is called on the multiples.
    #[must_use]
    pub fn replay_every_ticks(&self) -> u64 {
        self.strides.1
    }

    /// Records the ego's position after a world tick of `dt_s`; every [`SERIES_EVERY_TICKS`]
    /// ticks (or more for a long run, see [`strides`]) writes a series line stamped `now`,
    /// whose maxima cover the ticks since the last one.
    pub fn tick(&mut self, tick: u64, now: Stamp, position: Vec2, dt_s: f64) -> std::io::Result<()> {
        self.motion.record(position, dt_s);
        self.trail.position(position);
        if !tick.is_multiple_of(self.strides.0) {
            return Ok(());
        }
        let out = &mut self.line;
        out.clear();
        out.push_str(r#"{"t":"#);
        push_fixed(out, now.as_secs_f64(), 2);
        out.push_str(r#","v":"#);
        push_fixed(out, self.motion.speed_mps, 3);
        out.push_str(r#","a":"#);
        push_fixed(out, self.motion.window_accel_mps2, 3);
        out.push_str(r#","j":"#);
        push_fixed(out, self.motion.window_jerk_mps3, 3);
        out.push_str(r#","le":"#);
        push_optional(out, self.window_error_m, 3);
        out.push_str(r#","b":"#);
        push_fixed(out, self.state as f64, 0);
        out.push_str(r#","s":["#);
        for (k, value) in self.window_step_us.iter().enumerate() {
            if k > 0 {
                out.push(',');
            }
            push_optional(out, *value, 1);
        }
        out.push_str(r#"],"g":["#);
        for (k, value) in self.window_input_age_ms.iter().enumerate() {
            if k > 0 {
                out.push(',');
            }
            push_optional(out, *value, 2);
        }
        out.push_str("]}\n");
        self.series.write_all(self.line.as_bytes())?;
        self.motion.window_accel_mps2 = 0.0;
        self.motion.window_jerk_mps3 = 0.0;
        self.window_error_m = None;
        self.window_step_us = [None; 4];
        self.window_input_age_ms = [None; 4];
        Ok(())
    }

    /// Forgets the previous positions, so a jump of the ego (a new start) is not a speed.
    pub fn restart_motion(&mut self) {
        self.motion.last_position = None;
        self.motion.last_velocity = None;
        self.motion.last_accel = None;
    }

    /// Records one localization error (the window keeps the largest).
    pub fn localization_error(&mut self, error_m: f64) {
        self.window_error_m = Some(self.window_error_m.map_or(error_m, |e| e.max(error_m)));
    }

    /// Records the behavior state of a decision.
    pub fn decision(&mut self, state: BehaviorState) {
        self.state = state_index(state);
    }

    /// Records one step of stage `index` (the window keeps the largest).
    pub fn stage_step(&mut self, index: usize, timing: StepTiming) {
        let keep_max = |slot: &mut Option<f64>, value: f64| *slot = Some(slot.map_or(value, |v| v.max(value)));
        keep_max(&mut self.window_step_us[index], timing.step_us);
        keep_max(&mut self.window_input_age_ms[index], timing.input_age_ms);
    }

    /// Writes one replay frame.
    pub fn frame(&mut self, frame: &Frame<'_>) -> std::io::Result<()> {
        let out = &mut self.line;
        out.clear();
        out.push_str(r#"{"t":"#);
        push_fixed(out, frame.stamp.as_secs_f64(), 2);
        out.push_str(r#","b":"#);
        push_fixed(out, self.state as f64, 0);
        out.push_str(r#","e":["#);
        push_xy(out, frame.ego.center.x, frame.ego.center.y);
        out.push(',');
        push_fixed(out, frame.ego.heading_rad, 3);
        out.push(',');
        push_fixed(out, frame.speed_mps, 2);
        out.push_str(r#"],"v":["#);
        for (k, (id, footprint)) in frame.vehicles.iter().enumerate() {
            if k > 0 {
                out.push(',');
            }
            out.push('[');
            push_fixed(out, f64::from(*id), 0);
            out.push(',');
            push_xy(out, footprint.center.x, footprint.center.y);
            out.push(',');
            push_fixed(out, footprint.heading_rad, 3);
            out.push(',');
            push_fixed(out, 2.0 * footprint.half_length_m, 2);
            out.push(',');
            push_fixed(out, 2.0 * footprint.half_width_m, 2);
            out.push(']');
        }
        out.push_str(r#"],"p":["#);
        if let Some(plan) = frame.plan {
            for (k, point) in decimated(&plan.points, PLAN_POINTS).enumerate() {
                if k > 0 {
                    out.push(',');
                }
                push_xy(out, point.x_m, point.y_m);
            }
        }
        out.push_str(r#"],"q":["#);
        if let Some(predictions) = frame.predictions {
            let mut first_trajectory = true;
            for trajectory in predictions.objects.iter().flat_map(|object| object.trajectories.iter()) {
                if trajectory.points.is_empty() || trajectory.probability < MIN_DRAWN_PROBABILITY {
                    continue;
                }
                if !first_trajectory {
                    out.push(',');
                }
                first_trajectory = false;
                out.push('[');
                push_fixed(out, trajectory.probability.clamp(0.0, 1.0), 3);
                for point in decimated(&trajectory.points, PREDICTION_POINTS) {
                    out.push(',');
                    push_xy(out, point.x_m, point.y_m);
                }
                out.push(']');
            }
        }
        out.push(']');
        if let Some(estimate) = frame.estimate {
            out.push_str(r#","m":["#);
            push_xy(out, estimate.pose.x_m, estimate.pose.y_m);
            out.push(',');
            push_fixed(out, estimate.pose.heading_rad, 3);
            out.push_str(r#"],"k":["#);
            for (k, particle) in frame.particles.iter().enumerate() {
                if k > 0 {
                    out.push(',');
                }
                push_fixed(out, (particle.x_m - estimate.pose.x_m) * 100.0, 0);
                out.push(',');
                push_fixed(out, (particle.y_m - estimate.pose.y_m) * 100.0, 0);
            }
            out.push(']');
        }
        out.push_str("}\n");
        self.replay.write_all(self.line.as_bytes())
    }

    /// A snapshot of a discovery run's known map.
    pub fn known_map(&mut self, map: std::sync::Arc<crate::known_map::KnownMap>) {
        self.trail.map(map);
    }

    /// A discovery run replanned at `position`.
    pub fn replan(&mut self, position: Vec2) {
        self.trail.replan(position);
    }

    /// Flushes both files and writes the known map's figure (discovery runs).
    pub fn finish(mut self) -> std::io::Result<()> {
        self.trail.write(&self.dir)?;
        self.replay.flush()?;
        self.series.flush()
    }
}
