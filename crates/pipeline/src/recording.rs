//! MCAP recordings that Foxglove opens without plugins: Foxglove's well-known schemas
//! (`foxglove.SceneUpdate`, `foxglove.PoseInFrame`) in JSON encoding, plus one JSON topic per
//! stage with its decision and timings. Log time is the simulated time.
//!
//! The JSON Schemas below are written from Foxglove's published message definitions and cover the
//! fields this recorder writes. Messages are streamed to disk in zstd-compressed chunks, so memory
//! does not grow with the drive.

use common::frenet::FrenetRoad;
use common::geometry::OrientedBox;
use common::maps::LandmarkMap;
use common::messages::{BehaviorDecision, PoseEstimate, Predictions, Trajectory};
use common::time::Stamp;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// Topics written, with their schema names.
pub const TOPICS: [(&str, &str); 6] = [
    ("/map", "foxglove.SceneUpdate"),
    ("/scene", "foxglove.SceneUpdate"),
    ("/ego/pose", "foxglove.PoseInFrame"),
    ("/localization/estimate", "foxglove.PoseInFrame"),
    ("/behavior/decision", "drive_stack.BehaviorDecision"),
    ("/stages/timing", "drive_stack.StageTiming"),
];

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

const BEHAVIOR_SCHEMA: &str = r#"{"title":"drive_stack.BehaviorDecision","type":"object","properties":{"stamp":{"type":"integer"},"state":{"type":"string"},"target_lane":{"type":"integer"},"target_speed_mps":{"type":"number"},"horizon_s":{"type":"number"}}}"#;
const TIMING_SCHEMA: &str = r#"{"title":"drive_stack.StageTiming","type":"object","properties":{"stage":{"type":"string"},"step_us":{"type":"number"},"input_age_ms":{"type":"number"}}}"#;

fn time(stamp: Stamp) -> Value {
    let nanos = stamp.nanos.max(0);
    json!({ "sec": nanos / 1_000_000_000, "nsec": nanos % 1_000_000_000 })
}

fn pose_json(x: f64, y: f64, heading_rad: f64) -> Value {
    let half = 0.5 * heading_rad;
    json!({ "position": { "x": x, "y": y, "z": 0.0 }, "orientation": { "x": 0.0, "y": 0.0, "z": half.sin(), "w": half.cos() } })
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({ "r": r, "g": g, "b": b, "a": a })
}

fn entity(stamp: Stamp, id: &str, lifetime_ns: i64) -> serde_json::Map<String, Value> {
    let mut map = serde_json::Map::new();
    map.insert("timestamp".into(), time(stamp));
    map.insert("frame_id".into(), json!("map"));
    map.insert("id".into(), json!(id));
    map.insert("lifetime".into(), time(Stamp::from_nanos(lifetime_ns)));
    map.insert("frame_locked".into(), json!(false));
    for key in ["metadata", "arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"] {
        map.insert(key.into(), json!([]));
    }
    map
}

fn cube(footprint: &OrientedBox, height_m: f64, rgba: Value) -> Value {
    json!({
        "pose": pose_json(footprint.center.x, footprint.center.y, footprint.heading_rad),
        "size": { "x": 2.0 * footprint.half_length_m, "y": 2.0 * footprint.half_width_m, "z": height_m },
        "color": rgba,
    })
}

fn line_strip(points: impl Iterator<Item = (f64, f64)>, thickness_m: f64, rgba: Value) -> Value {
    let points: Vec<Value> = points.map(|(x, y)| json!({ "x": x, "y": y, "z": 0.05 })).collect();
    json!({
        "type": 0, "pose": pose_json(0.0, 0.0, 0.0), "thickness": thickness_m, "scale_invariant": false,
        "points": points, "color": rgba, "colors": [], "indices": [],
    })
}

/// One frame of the run, as the recorder sees it.
pub struct Frame<'a> {
    /// Simulated time.
    pub stamp: Stamp,
    /// The ego's footprint.
    pub ego: OrientedBox,
    /// Other vehicles: id and footprint.
    pub vehicles: &'a [(u32, OrientedBox)],
    /// The plan the ego follows.
    pub plan: Option<&'a Trajectory>,
    /// The latest predictions.
    pub predictions: Option<&'a Predictions>,
    /// The latest localization estimate.
    pub estimate: Option<&'a PoseEstimate>,
}

/// An MCAP recording being written.
pub struct Recorder {
    writer: mcap::Writer<BufWriter<File>>,
    channels: BTreeMap<&'static str, u16>,
    sequence: u32,
    /// Messages written per topic.
    pub counts: BTreeMap<&'static str, u64>,
}

impl Recorder {
    /// Creates the file and registers every channel with its schema.
    pub fn create(path: &Path) -> Result<Self, mcap::McapError> {
        let file = File::create(path)?;
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("")
            .library("drive-stack pipeline")
            .create(BufWriter::new(file))?;
        let mut channels = BTreeMap::new();
        for (topic, schema_name) in TOPICS {
            let schema = match schema_name {
                "foxglove.SceneUpdate" => scene_update_schema(),
                "foxglove.PoseInFrame" => pose_in_frame_schema(),
                "drive_stack.BehaviorDecision" => BEHAVIOR_SCHEMA.to_owned(),
                _ => TIMING_SCHEMA.to_owned(),
            };
            let schema_id = writer.add_schema(schema_name, "jsonschema", schema.as_bytes())?;
            let channel_id = writer.add_channel(schema_id, topic, "json", &BTreeMap::new())?;
            channels.insert(topic, channel_id);
        }
        Ok(Self { writer, channels, sequence: 0, counts: BTreeMap::new() })
    }

    fn write(&mut self, topic: &'static str, stamp: Stamp, message: &Value) -> Result<(), mcap::McapError> {
        let Some(&channel_id) = self.channels.get(topic) else { return Ok(()) };
        let log_time = stamp.nanos.max(0) as u64;
        let data = serde_json::to_vec(message).map_err(std::io::Error::other)?;
        self.sequence += 1;
        self.writer.write_to_known_channel(
            &mcap::records::MessageHeader { channel_id, sequence: self.sequence, log_time, publish_time: log_time },
            &data,
        )?;
        *self.counts.entry(topic).or_insert(0) += 1;
        Ok(())
    }

    /// Writes the static map: lane lines and landmarks (once, at the start).
    pub fn record_map(
        &mut self,
        stamp: Stamp,
        road: &FrenetRoad,
        landmarks: &LandmarkMap,
    ) -> Result<(), mcap::McapError> {
        let lanes = road.lanes();
        let samples = (road.length_m() / 2.0).ceil() as usize;
        let mut map_entity = entity(stamp, "map", 0);
        let lines: Vec<Value> = (0..=lanes.count)
            .map(|line| {
                let d = line as f64 * lanes.width_m;
                let points = (0..=samples).map(|k| {
                    let p = road.to_cartesian(road.length_m() * k as f64 / samples as f64, d);
                    (p.x, p.y)
                });
                let edge = line == 0 || line == lanes.count;
                line_strip(points, if edge { 0.2 } else { 0.1 }, color(1.0, 1.0, if edge { 0.2 } else { 1.0 }, 0.9))
            })
            .collect();
        map_entity.insert("lines".into(), Value::Array(lines));
        let spheres: Vec<Value> = landmarks
            .landmarks()
            .iter()
            .map(|l| json!({ "pose": pose_json(l.x_m, l.y_m, 0.0), "size": { "x": 1.0, "y": 1.0, "z": 1.0 }, "color": color(0.2, 0.8, 1.0, 1.0) }))
            .collect();
        map_entity.insert("spheres".into(), Value::Array(spheres));
        self.write("/map", stamp, &json!({ "deletions": [], "entities": [Value::Object(map_entity)] }))
    }

    /// Writes one frame: the scene and the poses.
    pub fn record_frame(&mut self, frame: &Frame<'_>) -> Result<(), mcap::McapError> {
        let lifetime_ns = 250_000_000;
        let mut entities = Vec::new();
        let mut ego = entity(frame.stamp, "ego", lifetime_ns);
        ego.insert("cubes".into(), json!([cube(&frame.ego, 1.5, color(0.1, 0.9, 0.2, 1.0))]));
        entities.push(Value::Object(ego));
        for (id, footprint) in frame.vehicles {
            let mut vehicle = entity(frame.stamp, &format!("vehicle-{id}"), lifetime_ns);
            vehicle.insert("cubes".into(), json!([cube(footprint, 1.5, color(0.9, 0.3, 0.2, 1.0))]));
            entities.push(Value::Object(vehicle));
        }
        if let Some(plan) = frame.plan {
            let mut planned = entity(frame.stamp, "plan", lifetime_ns);
            let points = plan.points.iter().map(|p| (p.x_m, p.y_m));
            planned.insert("lines".into(), json!([line_strip(points, 0.3, color(0.1, 1.0, 0.1, 0.9))]));
            entities.push(Value::Object(planned));
        }
        if let Some(predictions) = frame.predictions {
            let mut predicted = entity(frame.stamp, "predictions", lifetime_ns);
            let lines: Vec<Value> = predictions
                .objects
                .iter()
                .flat_map(|object| object.trajectories.iter())
                .map(|trajectory| {
                    let p = trajectory.probability.clamp(0.0, 1.0);
                    let points = trajectory.points.iter().map(|point| (point.x_m, point.y_m));
                    // Coloured by probability: faint blue (unlikely) to opaque magenta (likely).
                    line_strip(points, 0.15, color(p, 0.2, 1.0 - 0.5 * p, 0.2 + 0.8 * p))
                })
                .collect();
            predicted.insert("lines".into(), Value::Array(lines));
            entities.push(Value::Object(predicted));
        }
        self.write("/scene", frame.stamp, &json!({ "deletions": [], "entities": entities }))?;
        let ego_pose = pose_json(frame.ego.center.x, frame.ego.center.y, frame.ego.heading_rad);
        self.write(
            "/ego/pose",
            frame.stamp,
            &json!({ "timestamp": time(frame.stamp), "frame_id": "map", "pose": ego_pose }),
        )?;
        if let Some(estimate) = frame.estimate {
            let pose = pose_json(estimate.pose.x_m, estimate.pose.y_m, estimate.pose.heading_rad);
            self.write(
                "/localization/estimate",
                frame.stamp,
                &json!({ "timestamp": time(estimate.stamp), "frame_id": "map", "pose": pose }),
            )?;
        }
        Ok(())
    }

    /// Writes a behavior decision.
    pub fn record_decision(&mut self, stamp: Stamp, decision: &BehaviorDecision) -> Result<(), mcap::McapError> {
        let message = serde_json::to_value(decision).map_err(std::io::Error::other)?;
        self.write("/behavior/decision", stamp, &message)
    }

    /// Writes one stage step's timing.
    pub fn record_timing(
        &mut self,
        stamp: Stamp,
        stage: &str,
        step_us: f64,
        input_age_ms: f64,
    ) -> Result<(), mcap::McapError> {
        self.write(
            "/stages/timing",
            stamp,
            &json!({ "stage": stage, "step_us": step_us, "input_age_ms": input_age_ms }),
        )
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<BTreeMap<&'static str, u64>, mcap::McapError> {
        self.writer.finish()?;
        Ok(self.counts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::frenet::Lanes;
    use common::geometry::Vec2;
    use common::road_geometry::RoadGeometry;

    #[test]
    fn a_recording_reads_back_with_schemas_counts_and_times() {
        let dir = std::env::temp_dir().join(format!("recording-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.mcap");
        let road = RoadGeometry::stadium(200.0, 50.0).build(Lanes::default()).unwrap();
        let landmarks = LandmarkMap::new(vec![common::maps::Landmark { id: 1, x_m: 5.0, y_m: 5.0 }]);
        let mut recorder = Recorder::create(&path).unwrap();
        recorder.record_map(Stamp::ZERO, &road, &landmarks).unwrap();
        let vehicles = [(3, OrientedBox::new(Vec2::new(10.0, 0.0), 0.0, 4.5, 2.0))];
        for k in 0..10 {
            let frame = Frame {
                stamp: Stamp::from_nanos(k * 100_000_000),
                ego: OrientedBox::new(Vec2::new(k as f64, 0.0), 0.0, 4.5, 2.0),
                vehicles: &vehicles,
                plan: None,
                predictions: None,
                estimate: None,
            };
            recorder.record_frame(&frame).unwrap();
        }
        let counts = recorder.finish().unwrap();
        assert_eq!(counts.get("/scene"), Some(&10));
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().expect("the file has a summary");
        for channel in summary.channels.values() {
            let schema = channel.schema.as_ref().expect("every channel has a schema");
            assert_eq!(schema.encoding, "jsonschema");
            assert!(serde_json::from_slice::<Value>(&schema.data).is_ok(), "schema of {} is JSON", channel.topic);
        }
        let stats = summary.stats.expect("statistics are written");
        assert_eq!(stats.message_count, 21);
        assert_eq!(stats.message_end_time, 900_000_000);
        let mut scene_messages = 0;
        for message in mcap::MessageStream::new(&bytes).unwrap() {
            let message = message.unwrap();
            let value: Value = serde_json::from_slice(&message.data).unwrap();
            if message.channel.topic == "/scene" {
                scene_messages += 1;
                assert_eq!(value["entities"].as_array().unwrap().len(), 2);
            }
        }
        assert_eq!(scene_messages, 10);
        std::fs::remove_dir_all(&dir).ok();
    }
}
