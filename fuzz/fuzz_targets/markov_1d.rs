//! The 1-D Markov localization files (map `id x`, moves, ranges); the first byte picks the file.
//! A rejected file names the file and a line of it. An accepted map, moves or ranges file,
//! written back, reads back bit for bit, and drives the lesson's filter: its belief stays a
//! finite distribution that sums to 1 (a degraded step says why).
#![no_main]

use drive_stack_fuzz::{FILE, assert_located, write_rows};
use libfuzzer_sys::fuzz_target;
use localization::markov::{LESSON_MAP_M, Markov1dConfig, MarkovLocalizer1d, parse_map_1d, parse_moves, parse_ranges};

/// Most steps an input drives (one input stays fast).
const MAX_STEPS: usize = 64;

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

fn assert_distribution(filter: &MarkovLocalizer1d) {
    let belief = filter.belief();
    assert!(belief.iter().all(|p| p.is_finite() && *p >= 0.0), "a finite, non-negative belief");
    let total: f64 = belief.iter().sum();
    assert!((total - 1.0).abs() < 1e-9, "the belief sums to {total}");
}

fuzz_target!(|data: &[u8]| {
    let Some((&kind, rest)) = data.split_first() else { return };
    let Ok(text) = std::str::from_utf8(rest) else { return };
    match kind % 3 {
        0 => match parse_map_1d(text, FILE) {
            Ok(landmarks) => {
                let written = write_rows(landmarks.iter().enumerate().map(|(i, &x)| [i as f64, x]), "\t");
                assert_eq!(bits(&parse_map_1d(&written, FILE).expect("reads back")), bits(&landmarks));
                if let Ok(mut filter) = MarkovLocalizer1d::new(Markov1dConfig::lesson(), &landmarks) {
                    assert_distribution(&filter);
                    for step in 0..MAX_STEPS.min(landmarks.len()) {
                        let _ = filter.step(1.0, &landmarks[step..(step + 2).min(landmarks.len())]);
                        assert_distribution(&filter);
                    }
                }
            }
            Err(error) => assert_located(&error, text),
        },
        1 => match parse_moves(text, FILE) {
            Ok(moves) => {
                let written = write_rows(moves.iter().map(|&m| [m]), " ");
                assert_eq!(bits(&parse_moves(&written, FILE).expect("reads back")), bits(&moves));
                let mut filter = MarkovLocalizer1d::new(Markov1dConfig::lesson(), &LESSON_MAP_M).expect("the lesson");
                for &move_m in moves.iter().take(MAX_STEPS) {
                    let _ = filter.predict(move_m);
                    assert_distribution(&filter);
                }
            }
            Err(error) => assert_located(&error, text),
        },
        _ => match parse_ranges(text, FILE) {
            Ok(ranges) => {
                let written = write_rows(ranges.iter().map(|&r| [r]), " ");
                assert_eq!(bits(&parse_ranges(&written, FILE).expect("reads back")), bits(&ranges));
                let mut filter = MarkovLocalizer1d::new(Markov1dConfig::lesson(), &LESSON_MAP_M).expect("the lesson");
                let _ = filter.update(&ranges[..ranges.len().min(MAX_STEPS)]);
                assert_distribution(&filter);
            }
            Err(error) => assert_located(&error, text),
        },
    }
});
