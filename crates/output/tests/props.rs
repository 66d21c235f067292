//! Property tests of the output crate: every motion metric over a generated tick series matches
//! a direct computation over the whole series (the metrics aggregate as they go, in constant
//! memory), and the stage timings' histogram quantiles match the sorted values.

use common::frenet::Lanes;
use common::geometry::Vec2;
use common::histogram::LogHistogram;
use output::metrics::MotionMetrics;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Speed, time above the limit, acceleration and jerk (with the ticks they happened at),
    /// time outside the carriageway, the longest straddle, lane changes and the mean speed, each
    /// computed directly over the whole series, equal what `MotionMetrics` aggregated tick by tick.
    #[test]
    fn every_motion_metric_matches_a_direct_computation(
        steps in prop::collection::vec((-3.0f64..3.0, -3.0f64..3.0, -1.5f64..1.5), 1..300),
        speed_limit_mps in 5.0f64..40.0,
        start_d_m in -2.0f64..14.0,
    ) {
        const DT_S: f64 = 0.02;
        let lanes = Lanes { count: 3, width_m: 4.0 };
        // A wandering path: each tick's velocity changes by a bounded random amount.
        let (mut positions, mut ds) = (vec![Vec2::ZERO], vec![start_d_m]);
        let mut velocity = Vec2::new(15.0, 0.0);
        for &(ax, ay, dd) in &steps {
            velocity += Vec2::new(ax, ay);
            let last = *positions.last().expect("non-empty");
            positions.push(last + velocity * DT_S);
            ds.push(ds.last().expect("non-empty") + dd);
        }
        let mut metrics = MotionMetrics::default();
        for (position, d_m) in positions.iter().zip(&ds) {
            metrics.record(*position, DT_S, speed_limit_mps, *d_m, lanes);
        }
        let velocities: Vec<Vec2> = positions.windows(2).map(|w| (w[1] - w[0]) / DT_S).collect();
        let accels: Vec<Vec2> = velocities.windows(2).map(|w| (w[1] - w[0]) / DT_S).collect();
        let jerks: Vec<f64> = accels.windows(2).map(|w| ((w[1] - w[0]) / DT_S).length()).collect();
        let speeds: Vec<f64> = velocities.iter().map(|v| v.length()).collect();
        let max_speed = speeds.iter().copied().fold(0.0, f64::max);
        prop_assert_eq!(metrics.max_speed_mps, max_speed);
        let above = speeds.iter().filter(|s| **s > speed_limit_mps).count();
        prop_assert!((metrics.speed_limit_exceeded_s - above as f64 * DT_S).abs() < 1e-9);
        let mean = if speeds.is_empty() { 0.0 } else { speeds.iter().sum::<f64>() / speeds.len() as f64 };
        prop_assert!((metrics.mean_speed_mps() - mean).abs() < 1e-9 * mean.max(1.0));
        // The first strict maximum and the tick (1-based sample count) it was recorded at.
        let first_max = |values: &[f64], first_tick: u64| {
            values.iter().enumerate().fold((0.0f64, 0u64), |(best, tick), (k, v)| {
                if *v > best { (*v, first_tick + k as u64) } else { (best, tick) }
            })
        };
        let accel_lengths: Vec<f64> = accels.iter().map(|a| a.length()).collect();
        prop_assert_eq!((metrics.max_accel_mps2, metrics.max_accel_tick), first_max(&accel_lengths, 3));
        prop_assert_eq!((metrics.max_jerk_mps3, metrics.max_jerk_tick), first_max(&jerks, 4));
        let outside = ds.iter().filter(|d| lanes.lane_of(**d).is_none()).count();
        prop_assert!((metrics.outside_lane_s - outside as f64 * DT_S).abs() < 1e-9);
        // Straddling runs (inside the carriageway, off the lane centre by more than half a lane
        // minus a half car width) and lane changes between the lanes seen.
        let (mut run, mut longest, mut changes, mut last_lane) = (0u64, 0u64, 0u64, None);
        for d in &ds {
            if let Some(lane) = lanes.lane_of(*d) {
                if (d - lanes.center_d(lane)).abs() > 0.5 * lanes.width_m - 1.0 {
                    run += 1;
                    longest = longest.max(run);
                } else {
                    run = 0;
                }
                if last_lane.is_some_and(|l| l != lane) {
                    changes += 1;
                }
                last_lane = Some(lane);
            }
        }
        prop_assert!((metrics.longest_lane_change_s - longest as f64 * DT_S).abs() < 1e-9);
        prop_assert_eq!(metrics.lane_changes, changes);
    }

    /// The histogram's quantiles are within its 1% bucket width of the exact ones (sorted), for
    /// values in its range, and its maximum and count are exact.
    #[test]
    fn histogram_quantiles_match_the_sorted_values(
        values in prop::collection::vec(0.01f64..1e6, 1..500),
        quantile in 0.0f64..1.0,
    ) {
        let mut histogram = LogHistogram::default();
        for v in &values {
            histogram.record(*v);
        }
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        let rank = ((quantile * sorted.len() as f64).ceil() as usize).max(1);
        let exact = sorted[rank - 1];
        let estimate = histogram.quantile(quantile);
        prop_assert!(estimate <= exact * 1.0101 && estimate >= exact / 1.0101, "{estimate} vs {exact}");
        prop_assert_eq!(histogram.max(), *sorted.last().expect("non-empty"));
        prop_assert_eq!(histogram.count(), values.len() as u64);
    }
}
