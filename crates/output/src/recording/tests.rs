//! Tests of the MCAP recording: schemas, topics and messages as Foxglove reads them.

use super::*;
use common::frenet::Lanes;
use common::geometry::Vec2;
use common::road_geometry::RoadGeometry;
use serde_json::Value;

fn decode_base64(text: &str) -> Vec<u8> {
    let value = |c: u8| BASE64.iter().position(|&b| b == c).unwrap() as u32;
    let mut bytes = Vec::new();
    for chunk in text.as_bytes().chunks(4) {
        let pad = chunk.iter().filter(|&&c| c == b'=').count();
        let n = chunk.iter().fold(0, |n, &c| (n << 6) | if c == b'=' { 0 } else { value(c) });
        bytes.extend_from_slice(&n.to_be_bytes()[1..4 - pad]);
    }
    bytes
}

#[test]
fn base64_matches_the_standard() {
    for (input, expected) in [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foobar", "Zm9vYmFy")] {
        let mut out = String::new();
        push_base64(&mut out, input.as_bytes());
        assert_eq!(out, expected);
        assert_eq!(decode_base64(&out), input.as_bytes());
    }
}

#[test]
fn a_recording_reads_back_with_schemas_counts_and_times() {
    let dir = std::env::temp_dir().join(format!("recording-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");
    let road = RoadGeometry::stadium(200.0, 50.0).build(Lanes::default()).unwrap();
    let landmarks = LandmarkMap::new(vec![common::maps::Landmark { id: 1, x_m: 5.0, y_m: 5.0 }]);
    let mut recorder = Recorder::create(&path).unwrap();
    recorder.record_map(Stamp::ZERO, StaticMap::Road(&road), &landmarks).unwrap();
    let vehicles = [(3, OrientedBox::new(Vec2::new(10.0, 0.0), 0.0, 4.5, 2.0))];
    let particles: Vec<Pose2> = (0..50).map(|k| Pose2::new(0.01 * f64::from(k), 0.0, 0.0)).collect();
    for k in 0..10 {
        let estimate = (k >= 5).then(|| PoseEstimate {
            stamp: Stamp::from_nanos(k * 100_000_000),
            pose: Pose2::new(k as f64, 0.0, 0.0),
            covariance: [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.001]],
            health: Health::Nominal,
        });
        let frame = Frame {
            stamp: Stamp::from_nanos(k * 100_000_000),
            ego: OrientedBox::new(Vec2::new(k as f64, 0.0), 0.0, 4.5, 2.0),
            speed_mps: 10.0,
            vehicles: &vehicles,
            plan: None,
            predictions: None,
            estimate: estimate.as_ref(),
            particles: &particles,
        };
        recorder.record_frame(&frame).unwrap();
    }
    let counts = recorder.finish().unwrap();
    assert_eq!(counts.get("/scene"), Some(&10));
    // Every second frame with an estimate (k = 5, 7, 9).
    assert_eq!(counts.get("/localization/particles"), Some(&3));
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("the file has a summary");
    for channel in summary.channels.values() {
        let schema = channel.schema.as_ref().expect("every channel has a schema");
        assert_eq!(schema.encoding, "jsonschema");
        assert!(serde_json::from_slice::<Value>(&schema.data).is_ok(), "schema of {} is JSON", channel.topic);
    }
    let stats = summary.stats.expect("statistics are written");
    // The map, 10 scenes and ego poses, 5 estimates, 3 particle clouds.
    assert_eq!(stats.message_count, 29);
    assert_eq!(stats.message_end_time, 900_000_000);
    assert_eq!(stats.message_start_time, 0);
    let mut scene_messages = 0;
    let mut particle_messages = 0;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let value: Value = serde_json::from_slice(&message.data).unwrap();
        if message.channel.topic == "/scene" {
            scene_messages += 1;
            assert_eq!(value["entities"].as_array().unwrap().len(), 2);
        }
        if message.channel.topic == "/localization/particles" {
            particle_messages += 1;
            let data = decode_base64(value["data"].as_str().unwrap());
            assert_eq!(data.len(), 50 * PARTICLE_STRIDE);
            let x = |k: usize| f32::from_le_bytes(data[k * PARTICLE_STRIDE..][..4].try_into().unwrap());
            // Relative to the estimate at (k, 0): particle 49 is at 0.49 m.
            let estimate_x = value["pose"]["position"]["x"].as_f64().unwrap();
            assert!((f64::from(x(49)) + estimate_x - 0.49).abs() < 1e-3, "{}", x(49));
            assert!(message.log_time >= 500_000_000);
        }
        if message.channel.topic == "/map" {
            let lines = value["entities"][0]["lines"].as_array().unwrap();
            assert_eq!(lines.len(), 4, "three lanes have four lines");
            assert_eq!(value["entities"][0]["spheres"].as_array().unwrap().len(), 1);
        }
    }
    assert_eq!(scene_messages, 10);
    assert_eq!(particle_messages, 3);
    std::fs::remove_dir_all(&dir).ok();
}
