//! MCAP recordings that Foxglove opens without plugins: Foxglove's well-known schemas
//! (`foxglove.SceneUpdate`, `foxglove.PoseInFrame`, `foxglove.PointCloud`) in JSON encoding,
//! plus one JSON topic per stage with its decision, health and timings (one message per step of
//! the stage: its output's summary, its step time and the age of its input). Log time is the
//! simulated time.
//!
//! The JSON Schemas below are written from Foxglove's published message definitions and cover the
//! fields this recorder writes. Messages are written as JSON text straight into one reused buffer
//! ([`crate::json_text`]), positions rounded to centimetres, and streamed to disk in
//! zstd-compressed chunks, so memory does not grow with the drive. The static map (lane lines,
//! landmarks) is written once on `/map`; the scene at 10 Hz (see `runtime::run`).

use crate::json_text::{push_fixed, push_str};
use behavior::planner::Explanation;
use common::frenet::FrenetRoad;
use common::geometry::{OrientedBox, Pose2};
use common::maps::LandmarkMap;
use common::messages::{BehaviorDecision, Health, PoseEstimate, Predictions, Trajectory};
use common::time::Stamp;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// Topics written, with their schema names.
pub const TOPICS: [(&str, &str); 10] = [
    ("/map", "foxglove.SceneUpdate"),
    ("/scene", "foxglove.SceneUpdate"),
    ("/ego/pose", "foxglove.PoseInFrame"),
    ("/localization/estimate", "foxglove.PoseInFrame"),
    ("/localization/particles", "foxglove.PointCloud"),
    ("/localization/status", "drive_stack.LocalizationStatus"),
    ("/prediction/status", "drive_stack.PredictionStatus"),
    ("/behavior/decision", "drive_stack.BehaviorDecision"),
    ("/trajectory/status", "drive_stack.TrajectoryStatus"),
    ("/map/known", "foxglove.Grid"),
];

/// Index of each topic in [`TOPICS`].
#[derive(Debug, Clone, Copy)]
enum Topic {
    Map = 0,
    Scene,
    EgoPose,
    Estimate,
    Particles,
    LocalizationStatus,
    PredictionStatus,
    BehaviorDecision,
    TrajectoryStatus,
    KnownMap,
}

/// zstd level 1: on this JSON it compresses within a few percent of level 3 at a fraction of the
/// time (the recording must cost the run less than 20%).
const ZSTD_LEVEL: u32 = 1;
/// At most this many points of the plan are drawn (evenly spaced, ends kept; the plan's
/// 0.02 s points are smooth curves, a viewer cannot tell).
const PLAN_POINTS: usize = 20;
/// The particle cloud goes with every second frame (5 Hz): it is the largest message after the
/// scene and barely changes in 0.1 s.
const PARTICLE_EVERY_FRAMES: u64 = 2;
/// At most this many points of each predicted trajectory are drawn (0.5 s apart on the 5 s
/// horizon: chords of 10 m, a few centimetres off the curve on the tightest bends).
const PREDICTION_POINTS: usize = 10;
/// Predicted trajectories less likely than this are not drawn (most objects have one likely
/// hypothesis and several at 0.1%; drawn at 20% opacity they were most of the scene's bytes).
pub const MIN_DRAWN_PROBABILITY: f64 = 0.01;

/// Evenly spaced elements of `points`, at most about `max` of them, always the first and last.
pub fn decimated<T>(points: &[T], max: usize) -> impl Iterator<Item = &T> {
    let stride = points.len().div_ceil(max.max(1)).max(1);
    let last = points.len().saturating_sub(1);
    points.iter().enumerate().filter(move |(k, _)| k % stride == 0 || *k == last).map(|(_, point)| point)
}

const TIME_SCHEMA: &str =
    r#"{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0}}}"#;
const VECTOR_SCHEMA: &str =
    r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}}"#;
const COLOR_SCHEMA: &str = r#"{"type":"object","properties":{"r":{"type":"number"},"g":{"type":"number"},"b":{"type":"number"},"a":{"type":"number"}}}"#;

fn pose_schema() -> String {
    format!(
        r#"{{"type":"object","properties":{{"position":{VECTOR_SCHEMA},"orientation":{{"type":"object","properties":{{"x":{{"type":"number"}},"y":{{"type":"number"}},"z":{{"type":"number"}},"w":{{"type":"number"}}}}}}}}}}"#
    )
}

fn scene_update_schema() -> String {
    let pose = pose_schema();
    let primitive =
        |extra: &str| format!(r#"{{"type":"object","properties":{{"pose":{pose},"color":{COLOR_SCHEMA}{extra}}}}}"#);
    let cube = primitive(&format!(r#","size":{VECTOR_SCHEMA}"#));
    let line = primitive(&format!(
        r#","type":{{"type":"integer"}},"thickness":{{"type":"number"}},"scale_invariant":{{"type":"boolean"}},"points":{{"type":"array","items":{VECTOR_SCHEMA}}},"colors":{{"type":"array","items":{COLOR_SCHEMA}}},"indices":{{"type":"array","items":{{"type":"integer"}}}}"#
    ));
    let text = primitive(
        r#","billboard":{"type":"boolean"},"font_size":{"type":"number"},"scale_invariant":{"type":"boolean"},"text":{"type":"string"}"#,
    );
    let entity = format!(
        r#"{{"type":"object","properties":{{"timestamp":{TIME_SCHEMA},"frame_id":{{"type":"string"}},"id":{{"type":"string"}},"lifetime":{TIME_SCHEMA},"frame_locked":{{"type":"boolean"}},"metadata":{{"type":"array"}},"arrows":{{"type":"array"}},"cubes":{{"type":"array","items":{cube}}},"spheres":{{"type":"array","items":{cube}}},"cylinders":{{"type":"array"}},"lines":{{"type":"array","items":{line}}},"triangles":{{"type":"array"}},"texts":{{"type":"array","items":{text}}},"models":{{"type":"array"}}}}}}"#
    );
    format!(
        r#"{{"title":"foxglove.SceneUpdate","type":"object","properties":{{"deletions":{{"type":"array"}},"entities":{{"type":"array","items":{entity}}}}}}}"#
    )
}

fn pose_in_frame_schema() -> String {
    format!(
        r#"{{"title":"foxglove.PoseInFrame","type":"object","properties":{{"timestamp":{TIME_SCHEMA},"frame_id":{{"type":"string"}},"pose":{}}}}}"#,
        pose_schema()
    )
}

fn point_cloud_schema() -> String {
    format!(
        r#"{{"title":"foxglove.PointCloud","type":"object","properties":{{"timestamp":{TIME_SCHEMA},"frame_id":{{"type":"string"}},"pose":{},"point_stride":{{"type":"integer","minimum":0}},"fields":{{"type":"array","items":{{"type":"object","properties":{{"name":{{"type":"string"}},"offset":{{"type":"integer","minimum":0}},"type":{{"type":"integer"}}}}}}}},"data":{{"type":"string","contentEncoding":"base64"}}}}}}"#,
        pose_schema()
    )
}

/// The particle cloud's points: x, y, z and heading as little-endian `f32`, relative to the
/// estimate (so `f32` keeps sub-millimetre precision anywhere on the map).
const PARTICLE_FIELDS: &str = r#"[{"name":"x","offset":0,"type":7},{"name":"y","offset":4,"type":7},{"name":"z","offset":8,"type":7},{"name":"heading","offset":12,"type":7}]"#;
/// Bytes per particle point.
pub const PARTICLE_STRIDE: usize = 16;

const BASE64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Appends `bytes` in standard base64 with padding (how Foxglove's JSON encoding carries `bytes`).
fn push_base64(out: &mut String, bytes: &[u8]) {
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], chunk.get(1).copied().unwrap_or(0), chunk.get(2).copied().unwrap_or(0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(char::from(BASE64[((n >> (18 - 6 * k)) & 63) as usize]));
            } else {
                out.push('=');
            }
        }
    }
}

const HEALTH_SCHEMA: &str =
    r#"{"type":"object","properties":{"nominal":{"type":"boolean"},"reason":{"type":"string"}}}"#;
const STEP_PROPERTIES: &str =
    r#""stamp":{"type":"integer"},"step_us":{"type":"number"},"input_age_ms":{"type":"number"}"#;

fn status_schema(title: &str, properties: &str) -> String {
    format!(
        r#"{{"title":"{title}","type":"object","properties":{{{STEP_PROPERTIES},"health":{HEALTH_SCHEMA}{properties}}}}}"#
    )
}

fn localization_schema() -> String {
    status_schema(
        "drive_stack.LocalizationStatus",
        r#","x_m":{"type":"number"},"y_m":{"type":"number"},"heading_rad":{"type":"number"},"error_m":{"type":"number"},"heading_error_rad":{"type":"number"},"sigma_x_m":{"type":"number"},"sigma_y_m":{"type":"number"},"particles":{"type":"integer"}"#,
    )
}

fn prediction_schema() -> String {
    status_schema("drive_stack.PredictionStatus", r#","objects":{"type":"integer"},"hypotheses":{"type":"integer"}"#)
}

fn behavior_schema() -> String {
    status_schema(
        "drive_stack.BehaviorDecision",
        r#","state":{"type":"string"},"target_lane":{"type":"integer"},"target_speed_mps":{"type":"number"},"horizon_s":{"type":"number"},"follow_object":{"type":"integer"},"follow_gap_m":{"type":"number"},"chosen":{"type":"integer"},"candidates":{"type":"array","items":{"type":"object","properties":{"state":{"type":"string"},"total":{"type":"number"},"terms":{"type":"object","additionalProperties":{"type":"number"}}}}}"#,
    )
}

fn trajectory_schema() -> String {
    status_schema(
        "drive_stack.TrajectoryStatus",
        r#","points":{"type":"integer"},"horizon_s":{"type":"number"},"end_speed_mps":{"type":"number"}"#,
    )
}

fn schema_for(name: &str) -> String {
    match name {
        "foxglove.SceneUpdate" => scene_update_schema(),
        "foxglove.PoseInFrame" => pose_in_frame_schema(),
        "foxglove.PointCloud" => point_cloud_schema(),
        "drive_stack.LocalizationStatus" => localization_schema(),
        "drive_stack.PredictionStatus" => prediction_schema(),
        "drive_stack.BehaviorDecision" => behavior_schema(),
        "foxglove.Grid" => grid::grid_schema(),
        _ => trajectory_schema(),
    }
}

/// An RGBA colour, components in [0, 1].
#[derive(Debug, Clone, Copy)]
struct Rgba(f64, f64, f64, f64);

fn push_time(out: &mut String, stamp: Stamp) {
    let nanos = stamp.nanos.max(0);
    out.push_str(r#"{"sec":"#);
    push_fixed(out, (nanos / 1_000_000_000) as f64, 0);
    out.push_str(r#","nsec":"#);
    push_fixed(out, (nanos % 1_000_000_000) as f64, 0);
    out.push('}');
}

/// Positions to centimetres, the quaternion to 1e-4.
fn push_pose(out: &mut String, x_m: f64, y_m: f64, heading_rad: f64) {
    let (sin, cos) = (0.5 * heading_rad).sin_cos();
    out.push_str(r#"{"position":{"x":"#);
    push_fixed(out, x_m, 2);
    out.push_str(r#","y":"#);
    push_fixed(out, y_m, 2);
    out.push_str(r#","z":0},"orientation":{"x":0,"y":0,"z":"#);
    push_fixed(out, sin, 4);
    out.push_str(r#","w":"#);
    push_fixed(out, cos, 4);
    out.push_str("}}");
}

fn push_color(out: &mut String, color: Rgba) {
    out.push_str(r#"{"r":"#);
    push_fixed(out, color.0, 3);
    out.push_str(r#","g":"#);
    push_fixed(out, color.1, 3);
    out.push_str(r#","b":"#);
    push_fixed(out, color.2, 3);
    out.push_str(r#","a":"#);
    push_fixed(out, color.3, 3);
    out.push('}');
}

/// Opens an entity up to its `cubes` array: write the cubes, then [`entity_lines`] and
/// [`entity_end`].
fn entity_begin(out: &mut String, stamp: Stamp, id: &str, lifetime_ns: i64) {
    out.push_str(r#"{"timestamp":"#);
    push_time(out, stamp);
    out.push_str(r#","frame_id":"map","id":"#);
    push_str(out, id);
    out.push_str(r#","lifetime":"#);
    push_time(out, Stamp::from_nanos(lifetime_ns));
    out.push_str(
        r#","frame_locked":false,"metadata":[],"arrows":[],"cylinders":[],"triangles":[],"texts":[],"models":[],"cubes":["#,
    );
}

/// Closes the cubes and opens the spheres.
fn entity_spheres(out: &mut String) {
    out.push_str(r#"],"spheres":["#);
}

/// Closes the spheres and opens the lines.
fn entity_lines(out: &mut String) {
    out.push_str(r#"],"lines":["#);
}

/// Closes the lines and the entity.
fn entity_end(out: &mut String) {
    out.push_str("]}");
}

fn push_cube(out: &mut String, footprint: &OrientedBox, height_m: f64, color: Rgba) {
    out.push_str(r#"{"pose":"#);
    push_pose(out, footprint.center.x, footprint.center.y, footprint.heading_rad);
    out.push_str(r#","size":{"x":"#);
    push_fixed(out, 2.0 * footprint.half_length_m, 2);
    out.push_str(r#","y":"#);
    push_fixed(out, 2.0 * footprint.half_width_m, 2);
    out.push_str(r#","z":"#);
    push_fixed(out, height_m, 2);
    out.push_str(r#"},"color":"#);
    push_color(out, color);
    out.push('}');
}

fn push_line_strip(out: &mut String, points: impl Iterator<Item = (f64, f64)>, thickness_m: f64, color: Rgba) {
    out.push_str(r#"{"type":0,"pose":"#);
    push_pose(out, 0.0, 0.0, 0.0);
    out.push_str(r#","thickness":"#);
    push_fixed(out, thickness_m, 3);
    out.push_str(r#","scale_invariant":false,"color":"#);
    push_color(out, color);
    out.push_str(r#","colors":[],"indices":[],"points":["#);
    for (k, (x, y)) in points.enumerate() {
        if k > 0 {
            out.push(',');
        }
        out.push_str(r#"{"x":"#);
        push_fixed(out, x, 2);
        out.push_str(r#","y":"#);
        push_fixed(out, y, 2);
        out.push_str(r#","z":0.05}"#);
    }
    out.push_str("]}");
}

fn push_health(out: &mut String, health: &Health) {
    match health {
        Health::Nominal => out.push_str(r#"{"nominal":true}"#),
        Health::Degraded { reason } => {
            out.push_str(r#"{"nominal":false,"reason":"#);
            push_str(out, reason);
            out.push('}');
        }
    }
}

pub use common::maps::MapLine;

/// The static map a run draws under its scene: a highway's lane lines sampled along its Frenet
/// road, or the polylines of a map without one.
#[derive(Debug, Clone, Copy)]
pub enum StaticMap<'a> {
    /// The road's lane lines (a highway run).
    Road(&'a FrenetRoad),
    /// Polylines as they are (a parking or an intersection run).
    Lines(&'a [MapLine]),
}

/// One frame of the run, as the recorder and the report see it.
pub struct Frame<'a> {
    /// Simulated time.
    pub stamp: Stamp,
    /// The ego's footprint.
    pub ego: OrientedBox,
    /// The ego's speed, m/s.
    pub speed_mps: f64,
    /// Other vehicles: id and footprint.
    pub vehicles: &'a [(u32, OrientedBox)],
    /// The plan the ego follows.
    pub plan: Option<&'a Trajectory>,
    /// The latest predictions.
    pub predictions: Option<&'a Predictions>,
    /// The latest localization estimate.
    pub estimate: Option<&'a PoseEstimate>,
    /// A sample of the localization particles behind that estimate.
    pub particles: &'a [Pose2],
}

/// How one stage step went: wall-clock step time and the age of its input.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepTiming {
    /// Wall-clock step time, microseconds.
    pub step_us: f64,
    /// Age of the input the step used, milliseconds of run time.
    pub input_age_ms: f64,
}

/// An MCAP recording being written.
pub struct Recorder {
    writer: mcap::Writer<BufWriter<File>>,
    channels: [u16; TOPICS.len()],
    sequence: u32,
    buffer: String,
    points: Vec<u8>,
    estimates_recorded: u64,
    counts: [u64; TOPICS.len()],
}

impl Recorder {
    /// Creates the file and registers every channel with its schema.
    pub fn create(path: &Path) -> Result<Self, mcap::McapError> {
        let file = File::create(path)?;
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(ZSTD_LEVEL)
            .compression_threads(0)
            .profile("")
            .library("drive-stack pipeline")
            .create(BufWriter::new(file))?;
        let mut channels = [0; TOPICS.len()];
        for (channel, (topic, schema_name)) in channels.iter_mut().zip(TOPICS) {
            let schema_id = writer.add_schema(schema_name, "jsonschema", schema_for(schema_name).as_bytes())?;
            *channel = writer.add_channel(schema_id, topic, "json", &BTreeMap::new())?;
        }
        Ok(Self {
            writer,
            channels,
            sequence: 0,
            buffer: String::with_capacity(64 * 1024),
            points: Vec::new(),
            estimates_recorded: 0,
            counts: [0; TOPICS.len()],
        })
    }

    /// Writes the message in the buffer on `topic`.
    fn write_buffer(&mut self, topic: Topic, stamp: Stamp) -> Result<(), mcap::McapError> {
        let log_time = stamp.nanos.max(0) as u64;
        self.sequence = self.sequence.wrapping_add(1);
        self.writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: self.channels[topic as usize],
                sequence: self.sequence,
                log_time,
                publish_time: log_time,
            },
            self.buffer.as_bytes(),
        )?;
        self.counts[topic as usize] += 1;
        Ok(())
    }

    /// Writes the static map: lane lines (or the map's own lines) and landmarks (once, at the
    /// start).
    pub fn record_map(
        &mut self,
        stamp: Stamp,
        map: StaticMap<'_>,
        landmarks: &LandmarkMap,
    ) -> Result<(), mcap::McapError> {
        let out = &mut self.buffer;
        out.clear();
        out.push_str(r#"{"deletions":[],"entities":["#);
        entity_begin(out, stamp, "map", 0);
        entity_spheres(out);
        for (k, landmark) in landmarks.landmarks().iter().enumerate() {
            if k > 0 {
                out.push(',');
            }
            out.push_str(r#"{"pose":"#);
            push_pose(out, landmark.x_m, landmark.y_m, 0.0);
            out.push_str(r#","size":{"x":1,"y":1,"z":1},"color":"#);
            push_color(out, Rgba(0.2, 0.8, 1.0, 1.0));
            out.push('}');
        }
        entity_lines(out);
        let edge_color = |edge: bool| Rgba(1.0, 1.0, if edge { 0.2 } else { 1.0 }, 0.9);
        let thickness_m = |edge: bool| if edge { 0.2 } else { 0.1 };
        match map {
            StaticMap::Road(road) => {
                let lanes = road.lanes();
                let samples = (road.length_m() / 2.0).ceil().max(1.0) as usize;
                for line in 0..=lanes.count {
                    if line > 0 {
                        out.push(',');
                    }
                    let d = line as f64 * lanes.width_m;
                    let points = (0..=samples).map(|k| {
                        let p = road.to_cartesian(road.length_m() * k as f64 / samples as f64, d);
                        (p.x, p.y)
                    });
                    let edge = line == 0 || line == lanes.count;
                    push_line_strip(out, points, thickness_m(edge), edge_color(edge));
                }
            }
            StaticMap::Lines(lines) => {
                for (k, line) in lines.iter().enumerate() {
                    if k > 0 {
                        out.push(',');
                    }
                    let points = line.points.iter().map(|p| (p.x, p.y));
                    push_line_strip(out, points, thickness_m(line.edge), edge_color(line.edge));
                }
            }
        }
        entity_end(out);
        out.push_str("]}");
        self.write_buffer(Topic::Map, stamp)
    }

    /// Writes one frame: the scene, the poses and the particle sample.
    pub fn record_frame(&mut self, frame: &Frame<'_>) -> Result<(), mcap::McapError> {
        let lifetime_ns = 250_000_000;
        let out = &mut self.buffer;
        out.clear();
        out.push_str(r#"{"deletions":[],"entities":["#);
        entity_begin(out, frame.stamp, "ego", lifetime_ns);
        push_cube(out, &frame.ego, 1.5, Rgba(0.1, 0.9, 0.2, 1.0));
        entity_spheres(out);
        entity_lines(out);
        entity_end(out);
        // All other vehicles in one entity: one cube each (an entity per vehicle repeated the
        // entity's fields a dozen times per message).
        out.push(',');
        entity_begin(out, frame.stamp, "traffic", lifetime_ns);
        for (k, (_, footprint)) in frame.vehicles.iter().enumerate() {
            if k > 0 {
                out.push(',');
            }
            push_cube(out, footprint, 1.5, Rgba(0.9, 0.3, 0.2, 1.0));
        }
        entity_spheres(out);
        entity_lines(out);
        entity_end(out);
        if let Some(plan) = frame.plan {
            out.push(',');
            entity_begin(out, frame.stamp, "plan", lifetime_ns);
            entity_spheres(out);
            entity_lines(out);
            let points = decimated(&plan.points, PLAN_POINTS).map(|p| (p.x_m, p.y_m));
            push_line_strip(out, points, 0.3, Rgba(0.1, 1.0, 0.1, 0.9));
            entity_end(out);
        }
        if let Some(predictions) = frame.predictions {
            out.push(',');
            entity_begin(out, frame.stamp, "predictions", lifetime_ns);
            entity_spheres(out);
            entity_lines(out);
            let trajectories = predictions
                .objects
                .iter()
                .flat_map(|object| object.trajectories.iter())
                .filter(|trajectory| trajectory.probability >= MIN_DRAWN_PROBABILITY);
            for (k, trajectory) in trajectories.enumerate() {
                if k > 0 {
                    out.push(',');
                }
                let p = trajectory.probability.clamp(0.0, 1.0);
                let points = decimated(&trajectory.points, PREDICTION_POINTS).map(|point| (point.x_m, point.y_m));
                // Coloured by probability: faint blue (unlikely) to opaque magenta (likely).
                push_line_strip(out, points, 0.15, Rgba(p, 0.2, 1.0 - 0.5 * p, 0.2 + 0.8 * p));
            }
            entity_end(out);
        }
        out.push_str("]}");
        self.write_buffer(Topic::Scene, frame.stamp)?;

        let out = &mut self.buffer;
        out.clear();
        out.push_str(r#"{"timestamp":"#);
        push_time(out, frame.stamp);
        out.push_str(r#","frame_id":"map","pose":"#);
        push_pose(out, frame.ego.center.x, frame.ego.center.y, frame.ego.heading_rad);
        out.push('}');
        self.write_buffer(Topic::EgoPose, frame.stamp)?;

        if let Some(estimate) = frame.estimate {
            let out = &mut self.buffer;
            out.clear();
            out.push_str(r#"{"timestamp":"#);
            push_time(out, estimate.stamp);
            out.push_str(r#","frame_id":"map","pose":"#);
            push_pose(out, estimate.pose.x_m, estimate.pose.y_m, estimate.pose.heading_rad);
            out.push('}');
            self.write_buffer(Topic::Estimate, frame.stamp)?;
            self.estimates_recorded += 1;
            if (self.estimates_recorded - 1).is_multiple_of(PARTICLE_EVERY_FRAMES) {
                self.record_particles(frame, estimate)?;
            }
        }
        Ok(())
    }

    /// Writes the particle cloud around `estimate`.
    fn record_particles(&mut self, frame: &Frame<'_>, estimate: &PoseEstimate) -> Result<(), mcap::McapError> {
        self.points.clear();
        // Quantised to 1/1024 m and 1/4096 rad: the low mantissa bits are zero, so zstd
        // compresses the points instead of storing noise.
        let quantise = |value: f64, steps: f64| ((value * steps).round() / steps) as f32;
        for particle in frame.particles {
            let dx_m = quantise(particle.x_m - estimate.pose.x_m, 1024.0);
            let dy_m = quantise(particle.y_m - estimate.pose.y_m, 1024.0);
            for value in [dx_m, dy_m, 0.0, quantise(particle.heading_rad, 4096.0)] {
                self.points.extend_from_slice(&value.to_le_bytes());
            }
        }
        let out = &mut self.buffer;
        out.clear();
        out.push_str(r#"{"timestamp":"#);
        push_time(out, estimate.stamp);
        out.push_str(r#","frame_id":"map","pose":"#);
        push_pose(out, estimate.pose.x_m, estimate.pose.y_m, 0.0);
        out.push_str(r#","point_stride":16,"fields":"#);
        out.push_str(PARTICLE_FIELDS);
        out.push_str(r#","data":""#);
        push_base64(out, &self.points);
        out.push_str(r#""}"#);
        self.write_buffer(Topic::Particles, frame.stamp)
    }

    fn begin_status(&mut self, stamp: Stamp, timing: StepTiming, health: &Health) {
        let out = &mut self.buffer;
        out.clear();
        out.push_str(r#"{"stamp":"#);
        push_fixed(out, stamp.nanos as f64, 0);
        out.push_str(r#","step_us":"#);
        push_fixed(out, timing.step_us, 1);
        out.push_str(r#","input_age_ms":"#);
        push_fixed(out, timing.input_age_ms, 2);
        out.push_str(r#","health":"#);
        push_health(out, health);
    }

    /// Writes one localization step: the estimate, its error against the ground truth (when
    /// known), its health and the number of particles.
    pub fn record_localization(
        &mut self,
        stamp: Stamp,
        estimate: &PoseEstimate,
        particles: usize,
        error: Option<(f64, f64)>,
        timing: StepTiming,
    ) -> Result<(), mcap::McapError> {
        self.begin_status(estimate.stamp, timing, &estimate.health);
        let out = &mut self.buffer;
        out.push_str(r#","x_m":"#);
        push_fixed(out, estimate.pose.x_m, 3);
        out.push_str(r#","y_m":"#);
        push_fixed(out, estimate.pose.y_m, 3);
        out.push_str(r#","heading_rad":"#);
        push_fixed(out, estimate.pose.heading_rad, 4);
        if let Some((error_m, heading_error_rad)) = error {
            out.push_str(r#","error_m":"#);
            push_fixed(out, error_m, 3);
            out.push_str(r#","heading_error_rad":"#);
            push_fixed(out, heading_error_rad, 4);
        }
        out.push_str(r#","sigma_x_m":"#);
        push_fixed(out, estimate.covariance[0][0].max(0.0).sqrt(), 3);
        out.push_str(r#","sigma_y_m":"#);
        push_fixed(out, estimate.covariance[1][1].max(0.0).sqrt(), 3);
        out.push_str(r#","particles":"#);
        push_fixed(out, particles as f64, 0);
        out.push('}');
        self.write_buffer(Topic::LocalizationStatus, stamp)
    }

    /// Writes one prediction step.
    pub fn record_prediction(
        &mut self,
        stamp: Stamp,
        predictions: &Predictions,
        timing: StepTiming,
    ) -> Result<(), mcap::McapError> {
        self.begin_status(predictions.stamp, timing, &predictions.health);
        let out = &mut self.buffer;
        out.push_str(r#","objects":"#);
        push_fixed(out, predictions.objects.len() as f64, 0);
        out.push_str(r#","hypotheses":"#);
        let hypotheses: usize = predictions.objects.iter().map(|object| object.trajectories.len()).sum();
        push_fixed(out, hypotheses as f64, 0);
        out.push('}');
        self.write_buffer(Topic::PredictionStatus, stamp)
    }

    /// Writes a behavior decision with the cost of every candidate it weighed.
    pub fn record_decision(
        &mut self,
        stamp: Stamp,
        decision: &BehaviorDecision,
        explanation: Option<&Explanation>,
        timing: StepTiming,
    ) -> Result<(), mcap::McapError> {
        self.begin_status(decision.stamp, timing, &decision.health);
        let out = &mut self.buffer;
        out.push_str(r#","state":"#);
        push_str(out, &format!("{:?}", decision.state));
        out.push_str(r#","target_lane":"#);
        push_fixed(out, decision.target_lane as f64, 0);
        out.push_str(r#","target_speed_mps":"#);
        push_fixed(out, decision.target_speed_mps, 3);
        out.push_str(r#","horizon_s":"#);
        push_fixed(out, decision.horizon_s, 3);
        if let Some(follow) = decision.follow {
            out.push_str(r#","follow_object":"#);
            push_fixed(out, f64::from(follow.object_id), 0);
            out.push_str(r#","follow_gap_m":"#);
            push_fixed(out, follow.gap_m, 2);
        }
        if let Some(explanation) = explanation {
            if let Some(chosen) = explanation.chosen {
                out.push_str(r#","chosen":"#);
                push_fixed(out, chosen as f64, 0);
            }
            out.push_str(r#","candidates":["#);
            for (k, candidate) in explanation.candidates.iter().enumerate() {
                if k > 0 {
                    out.push(',');
                }
                out.push_str(r#"{"state":"#);
                push_str(out, &format!("{:?}", candidate.state));
                out.push_str(r#","total":"#);
                push_fixed(out, candidate.total, 4);
                out.push_str(r#","terms":{"#);
                for (j, (name, value)) in candidate.terms.named().iter().enumerate() {
                    if j > 0 {
                        out.push(',');
                    }
                    push_str(out, name);
                    out.push(':');
                    push_fixed(out, *value, 4);
                }
                out.push_str("}}");
            }
            out.push(']');
        }
        out.push('}');
        self.write_buffer(Topic::BehaviorDecision, stamp)
    }

    /// Writes one trajectory step.
    pub fn record_plan(&mut self, stamp: Stamp, plan: &Trajectory, timing: StepTiming) -> Result<(), mcap::McapError> {
        self.begin_status(plan.stamp, timing, &plan.health);
        let out = &mut self.buffer;
        out.push_str(r#","points":"#);
        push_fixed(out, plan.points.len() as f64, 0);
        let (horizon_s, end_speed_mps) =
            plan.points.last().map_or((0.0, 0.0), |last| (last.stamp.since(plan.stamp).as_secs_f64(), last.speed_mps));
        out.push_str(r#","horizon_s":"#);
        push_fixed(out, horizon_s, 3);
        out.push_str(r#","end_speed_mps":"#);
        push_fixed(out, end_speed_mps, 3);
        out.push('}');
        self.write_buffer(Topic::TrajectoryStatus, stamp)
    }

    /// Messages written so far per topic.
    #[must_use]
    pub fn counts(&self) -> BTreeMap<&'static str, u64> {
        TOPICS
            .iter()
            .zip(self.counts)
            .filter(|(_, count)| *count > 0)
            .map(|((topic, _), count)| (*topic, count))
            .collect()
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<BTreeMap<&'static str, u64>, mcap::McapError> {
        self.writer.finish()?;
        Ok(self.counts())
    }
}

mod grid;
#[cfg(test)]
mod tests;

/// What a recording at `path` holds, from its summary: the message count and the topics that
/// have messages.
///
/// # Errors
/// The file cannot be read, or it is not an MCAP file with a summary and statistics.
pub fn recorded_topics(path: &std::path::Path) -> std::io::Result<(u64, std::collections::BTreeSet<String>)> {
    let bytes = std::fs::read(path)?;
    let invalid =
        |what: String| std::io::Error::new(std::io::ErrorKind::InvalidData, format!("{}: {what}", path.display()));
    let summary = mcap::Summary::read(&bytes)
        .map_err(|e| invalid(e.to_string()))?
        .ok_or_else(|| invalid("no summary section".into()))?;
    let stats = summary.stats.ok_or_else(|| invalid("no statistics record".into()))?;
    let topics = summary
        .channels
        .values()
        .filter(|channel| stats.channel_message_counts.get(&channel.id).is_some_and(|count| *count > 0))
        .map(|channel| channel.topic.clone())
        .collect();
    Ok((stats.message_count, topics))
}
