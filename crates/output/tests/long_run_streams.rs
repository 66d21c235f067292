//! The report streams of a long run are thinned evenly: up to `FULL_RATE_S` of planned driving
//! at the full rates, a whole factor fewer lines beyond (a 24 h drive at a twelfth of them).

use common::Vec2;
use common::maps::LandmarkMap;
use common::time::Stamp;
use output::recording::StaticMap;
use output::replay::{FULL_RATE_S, REPLAY_EVERY_TICKS, ReplayHeader, ReplayWriter, SERIES_EVERY_TICKS, strides};

#[test]
fn runs_up_to_the_full_rate_span_keep_the_full_rates() {
    assert_eq!(strides(600.0), (SERIES_EVERY_TICKS, REPLAY_EVERY_TICKS));
    assert_eq!(strides(FULL_RATE_S), (SERIES_EVERY_TICKS, REPLAY_EVERY_TICKS));
    assert_eq!(strides(f64::NAN), (SERIES_EVERY_TICKS, REPLAY_EVERY_TICKS));
    assert_eq!(strides(f64::INFINITY), (SERIES_EVERY_TICKS, REPLAY_EVERY_TICKS));
    assert_eq!(strides(FULL_RATE_S + 1.0), (2 * SERIES_EVERY_TICKS, 2 * REPLAY_EVERY_TICKS));
    assert_eq!(strides(86_400.0), (12 * SERIES_EVERY_TICKS, 12 * REPLAY_EVERY_TICKS));
}

/// Series lines a writer for a run planned to last `planned_s` writes over 1200 world ticks.
fn series_lines(planned_s: f64) -> (usize, u64) {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("long-run-streams-{planned_s}"));
    let header = ReplayHeader {
        scenario: "long",
        seed: 1,
        speed_limit_mps: 20.0,
        max_accel_mps2: 3.0,
        max_jerk_mps3: 5.0,
        behavior: false,
        planned_duration_s: planned_s,
    };
    let mut writer =
        ReplayWriter::create(&dir, &header, StaticMap::Lines(&[]), &LandmarkMap::new(Vec::new())).expect("the streams");
    let every = writer.replay_every_ticks();
    for tick in 1..=1200u64 {
        let position = Vec2::new(0.02 * tick as f64, 0.0);
        writer.tick(tick, Stamp::from_secs_f64(0.02 * tick as f64), position, 0.02).expect("written");
    }
    writer.finish().expect("flushed");
    let series = std::fs::read_to_string(dir.join(output::replay::SERIES_FILE)).expect("the series file");
    (series.lines().count(), every)
}

#[test]
fn a_day_long_run_writes_a_twelfth_of_the_lines() {
    let (full, full_every) = series_lines(600.0);
    let (thinned, thinned_every) = series_lines(86_400.0);
    assert_eq!((full, full_every), (1200 / SERIES_EVERY_TICKS as usize, REPLAY_EVERY_TICKS));
    assert_eq!((thinned, thinned_every), (full / 12, 12 * REPLAY_EVERY_TICKS));
}
