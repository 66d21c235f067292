//! Properties of the `common` types through the `proptest-support` strategies: the Frenet round
//! trip on generated loops, transforms and oriented boxes.

use common::strategies::{generated_loop, oriented_box, pose, transform};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn frenet_round_trip_on_generated_loops(road in generated_loop(), fraction in 0.0f64..1.0, d in -12.0f64..12.0) {
        let s = road.length_m() * fraction;
        let point = road.to_cartesian(s, d);
        for hint in [None, Some(s - 4.0), Some(s + 4.0)] {
            let back = road.to_frenet(point, hint).unwrap();
            prop_assert!(road.s_delta(back.s_m, s).abs() < 1e-3, "s {} -> {:?}", s, back);
            prop_assert!((back.d_m - d).abs() < 1e-3, "d {} -> {:?}", d, back);
        }
    }

    #[test]
    fn inverse_transform_composes_to_identity(t in transform(1e4), p in pose(1e4)) {
        let round_trip = (t.inverse() * t).transform_pose(&p);
        prop_assert!((round_trip.x_m - p.x_m).abs() < 1e-6 && (round_trip.y_m - p.y_m).abs() < 1e-6);
        prop_assert!(common::units::angle_diff(round_trip.heading_rad, p.heading_rad).abs() < 1e-9);
    }

    #[test]
    fn a_box_overlaps_itself_moved_by_less_than_its_half_width(b in oriented_box(50.0), nudge in 0.0f64..0.99) {
        let (_, across) = b.axes();
        let moved = common::OrientedBox { center: b.center + across * b.half_width_m * nudge, ..b };
        prop_assert!(b.overlaps(&moved));
        let far = common::OrientedBox { center: b.center + across * (2.0 * b.half_length_m.max(b.half_width_m) * 2.1), ..b };
        prop_assert!(!b.overlaps(&far));
    }
}
