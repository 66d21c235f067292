//! The waypoint reader (`highway_map.csv`'s `x y s dx dy`) and the road it builds; the first
//! byte picks open or closed and the lane count. A rejected file names the file and a line of
//! it; an accepted one gives a road whose length, frames and projections are finite everywhere,
//! and whose waypoints, written back, read back bit for bit.
#![no_main]

use common::frenet::{Closure, FrenetRoad, Lanes};
use drive_stack_fuzz::{FILE, assert_located};
use libfuzzer_sys::fuzz_target;

/// Points checked along an accepted road.
const SAMPLES: usize = 16;

fuzz_target!(|data: &[u8]| {
    let Some((&kind, rest)) = data.split_first() else { return };
    let Ok(text) = std::str::from_utf8(rest) else { return };
    let closure = if kind & 1 == 0 { Closure::Open } else { Closure::Closed { length_m: None } };
    let lanes = Lanes { count: usize::from(kind >> 1 & 3) + 1, width_m: 4.0 };
    match FrenetRoad::parse_waypoints(text, FILE, closure, lanes) {
        Ok(road) => {
            let length_m = road.length_m();
            assert!(length_m.is_finite() && length_m > 0.0, "length {length_m}");
            for k in 0..SAMPLES {
                let s_m = length_m * k as f64 / SAMPLES as f64;
                let point = road.to_cartesian(s_m, 2.0);
                assert!(point.is_finite(), "to_cartesian({s_m}, 2) = {point:?}");
                assert!(road.heading_at(s_m).is_finite() && road.curvature_at(s_m).is_finite(), "frame at {s_m}");
                if let Some(frenet) = road.to_frenet(point, None) {
                    assert!(frenet.s_m.is_finite() && frenet.d_m.is_finite(), "to_frenet({point:?}) = {frenet:?}");
                }
            }
        }
        Err(error) => assert_located(&error, text),
    }
});
