//! Synthetic kidnapped-vehicle logs: a seeded generator of [`KidnappedVehicleData`] with
//! controllable dynamics (the documented row semantics, Udacity-like speed lag and heading lead,
//! odometry scale, yaw-rate bias, wheel slip, dropped and spurious control rows, sparse or dense
//! maps, a chosen observation range), written by [`crate::data::write_kidnapped_vehicle`] in the
//! same files the loaders read. [`family`] is the fixed set of variants the tests and the
//! `synthetic_family` example use.
//!
//! The vehicle drives a closed-curvature course: the curvature along the arc length is `2 pi / L`
//! plus three seeded harmonics of the lap length `L`, so the heading turns once per lap and the
//! vehicle stays within a few hundred metres; the speed ramps (at most 2 m/s^2) between seeded
//! targets of 3-14 m/s. Every step the true pose moves by CTRV with the true speed and yaw rate
//! (plus the heading lead, if any). What the control file says differs from that truth exactly
//! as the [`SynthSpec`] asks, and [`SynthLog::truth`] records the values a calibrated filter
//! should find ([`TrueMotion`]). Observations are noise free, in the vehicle frame, of every
//! landmark within the range (as in the Udacity files; the evaluation protocol adds the noise).

use crate::data::KidnappedVehicleData;
use crate::particle_filter::Control;
use common::geometry::{Pose2, Vec2};
use common::maps::{Landmark, LandmarkMap};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Which control row drives the motion between two ground-truth rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RowTiming {
    /// The documented semantics: row i's speed drives step i -> i + 1.
    Documented,
    /// As measured on the Udacity log: the displacement of step i -> i + 1 is row i + 1's
    /// speed times dt (the speed column is one row late).
    SpeedRowAhead,
}

/// What to generate (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SynthSpec {
    /// Ground-truth rows.
    pub steps: usize,
    /// Time step, seconds.
    pub dt_s: f64,
    /// Landmarks per square kilometre of the map's extent.
    pub landmarks_per_km2: f64,
    /// Landmarks farther than this are not observed, metres.
    pub observation_range_m: f64,
    /// Which row's speed drives a step.
    pub timing: RowTiming,
    /// The direction of motion leads the heading by `yaw_rate * heading_lead_s`, seconds.
    pub heading_lead_s: f64,
    /// The logged speed is the true one divided by a scale drawn from this range: the factor
    /// that a calibrated filter multiplies the logged speed by.
    pub odometry_scale_range: (f64, f64),
    /// The logged yaw rate is the true one minus a bias drawn from +-this range (either sign),
    /// rad/s: the bias a calibrated filter adds.
    pub yaw_rate_bias_range_radps: (f64, f64),
    /// Wheel-slip episodes: in each, for 10-40 steps, the vehicle moves 5-15% less than its
    /// odometry says.
    pub slip_episodes: usize,
    /// Rows whose control says the vehicle moved while it stood still for the step (a dropped
    /// odometry update); the heading still turns.
    pub dropped_controls: usize,
    /// Rows whose speed is wrong by a factor in [0.5, 0.7] or [1.3, 2.0] while the vehicle moved
    /// as usual.
    pub spurious_controls: usize,
}

impl SynthSpec {
    /// The documented semantics, exact CTRV, a dense map, 50 m range, 2000 steps.
    #[must_use]
    pub fn documented() -> Self {
        Self {
            steps: 2000,
            dt_s: 0.1,
            landmarks_per_km2: 1000.0,
            observation_range_m: 50.0,
            timing: RowTiming::Documented,
            heading_lead_s: 0.0,
            odometry_scale_range: (1.0, 1.0),
            yaw_rate_bias_range_radps: (0.0, 0.0),
            slip_episodes: 0,
            dropped_controls: 0,
            spurious_controls: 0,
        }
    }
}

/// The motion a calibrated filter should find on a generated log (what
/// [`crate::particle_filter::MotionCalibration`] estimates).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrueMotion {
    /// Actual speed over logged speed (outside slip episodes).
    pub odometry_scale: f64,
    /// The speed lookahead that reproduces the row timing: 0 documented, 1 one row ahead.
    pub speed_lookahead_steps: f64,
    /// Heading lead, seconds.
    pub heading_lead_s: f64,
    /// Actual yaw rate minus logged yaw rate, rad/s.
    pub yaw_rate_bias_radps: f64,
}

/// A generated log and the truth about its motion.
#[derive(Debug, Clone)]
pub struct SynthLog {
    /// The log, as [`crate::data::load_kidnapped_vehicle`] would return it.
    pub data: KidnappedVehicleData,
    /// The motion parameters used.
    pub truth: TrueMotion,
    /// Rows (0-based, row i drives step i -> i + 1) whose control was dropped or spurious.
    pub glitch_rows: Vec<usize>,
    /// Steps in a slip episode.
    pub slip_steps: Vec<usize>,
}

/// The named variants of [`family`].
pub const FAMILY: [&str; 6] =
    ["documented", "udacity_timing", "scale_and_bias", "slip_and_glitches", "sparse_short_range", "everything"];

/// The spec of one of the [`FAMILY`] variants; `None` for another name.
#[must_use]
pub fn family(name: &str) -> Option<SynthSpec> {
    let base = SynthSpec::documented();
    let spec = match name {
        "documented" => base,
        "udacity_timing" => SynthSpec { timing: RowTiming::SpeedRowAhead, heading_lead_s: 0.15, ..base },
        "scale_and_bias" => SynthSpec {
            odometry_scale_range: (0.95, 1.05),
            yaw_rate_bias_range_radps: (0.005, 0.02),
            observation_range_m: 40.0,
            ..base
        },
        "slip_and_glitches" => SynthSpec { slip_episodes: 4, dropped_controls: 4, spurious_controls: 4, ..base },
        "sparse_short_range" => SynthSpec {
            landmarks_per_km2: 1500.0,
            observation_range_m: 30.0,
            odometry_scale_range: (0.97, 1.03),
            ..base
        },
        "everything" => SynthSpec {
            timing: RowTiming::SpeedRowAhead,
            heading_lead_s: 0.1,
            odometry_scale_range: (0.95, 1.05),
            yaw_rate_bias_range_radps: (0.005, 0.02),
            slip_episodes: 3,
            dropped_controls: 3,
            spurious_controls: 3,
            landmarks_per_km2: 700.0,
            observation_range_m: 40.0,
            ..base
        },
        _ => return None,
    };
    Some(spec)
}

/// The course: curvature along the arc length, per metre.
struct Course {
    lap_m: f64,
    harmonics: [(f64, f64); 3],
}

impl Course {
    fn new(rng: &mut ChaCha8Rng) -> Self {
        let lap_m = rng.random_range(500.0..800.0);
        let base = 2.0 * PI / lap_m;
        let harmonics =
            [2.0, 3.0, 5.0].map(|k| (rng.random_range(0.5..1.2) * base * k / 2.0, rng.random_range(-PI..PI)));
        Self { lap_m, harmonics }
    }

    fn curvature_1pm(&self, s_m: f64) -> f64 {
        let mut kappa = 2.0 * PI / self.lap_m;
        for (k, &(amplitude, phase)) in [2.0, 3.0, 5.0].iter().zip(&self.harmonics) {
            kappa += amplitude * (2.0 * PI * k * s_m / self.lap_m + phase).cos();
        }
        kappa
    }
}

/// The true speed at every step: ramps at most 2 m/s^2 between targets of 3-14 m/s.
fn speed_profile(rng: &mut ChaCha8Rng, steps: usize, dt_s: f64) -> Vec<f64> {
    let mut speeds = Vec::with_capacity(steps);
    let mut speed_mps: f64 = rng.random_range(4.0..8.0);
    let mut target_mps: f64 = speed_mps;
    let mut hold = 0usize;
    for _ in 0..steps {
        if hold == 0 {
            target_mps = rng.random_range(3.0..14.0);
            hold = rng.random_range(60..250);
        }
        hold -= 1;
        let accel_mps2 = rng.random_range(1.0..2.0);
        let change = (target_mps - speed_mps).clamp(-accel_mps2 * dt_s, accel_mps2 * dt_s);
        speed_mps += change;
        speeds.push(speed_mps);
    }
    speeds
}

/// CTRV with the direction of motion turned by `lead_rad`.
fn ctrv_step(pose: Pose2, speed_mps: f64, yaw_rate_radps: f64, dt_s: f64, lead_rad: f64) -> Pose2 {
    let dtheta = yaw_rate_radps * dt_s;
    let distance = speed_mps * dt_s;
    let (dx, dy) = if dtheta.abs() < 1e-9 {
        (distance, 0.0)
    } else {
        let radius = distance / dtheta;
        (radius * dtheta.sin(), radius * (1.0 - dtheta.cos()))
    };
    let (s, c) = (pose.heading_rad + lead_rad).sin_cos();
    Pose2 { x_m: pose.x_m + c * dx - s * dy, y_m: pose.y_m + s * dx + c * dy, heading_rad: pose.heading_rad + dtheta }
}

/// `count` rows in `from..to`, at least 20 apart, sorted.
fn distinct_rows(rng: &mut ChaCha8Rng, count: usize, from: usize, to: usize) -> Vec<usize> {
    let mut rows: Vec<usize> = Vec::new();
    // A short log gets fewer (at most one per 20 rows).
    let count = count.min(to.saturating_sub(from) / 20);
    for _ in 0..1000 {
        if rows.len() >= count {
            break;
        }
        let row = rng.random_range(from..to);
        if !rows.iter().any(|r| r.abs_diff(row) < 20) {
            rows.push(row);
        }
    }
    rows.sort_unstable();
    rows
}

/// Every fifth pose of the trajectory has at least this many landmarks within 90% of the range.
pub const MIN_VISIBLE: usize = 3;

/// Generates a log from `spec` and `seed` (see the module docs).
#[must_use]
pub fn generate(spec: &SynthSpec, seed: u64) -> SynthLog {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5e17_7e57_0000_0001);
    let steps = spec.steps.max(2);
    let dt_s = spec.dt_s;
    let course = Course::new(&mut rng);
    let speeds = speed_profile(&mut rng, steps, dt_s);
    let draw = |rng: &mut ChaCha8Rng, (lo, hi): (f64, f64)| if hi > lo { rng.random_range(lo..hi) } else { lo };
    let odometry_scale = draw(&mut rng, spec.odometry_scale_range);
    let bias_sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
    let yaw_rate_bias_radps = bias_sign * draw(&mut rng, spec.yaw_rate_bias_range_radps);
    // Glitches and slips avoid the first 150 steps (the filter's start) and each other.
    let glitches = distinct_rows(&mut rng, spec.dropped_controls + spec.spurious_controls, 150, steps - 1);
    let mut slip_steps = Vec::new();
    let slip_episodes = if steps >= 250 { spec.slip_episodes } else { 0 };
    for _ in 0..slip_episodes {
        let start = rng.random_range(150..steps - 50);
        let length = rng.random_range(10..40);
        let slip = rng.random_range(0.05..0.15);
        slip_steps.extend((start..start + length).map(|s| (s, slip)));
    }
    let slip_of = |row: usize| slip_steps.iter().find(|(s, _)| *s == row).map_or(0.0, |(_, slip)| *slip);
    // The truth: row i's true (wheel) speed and yaw rate drive step i -> i + 1.
    let mut truth = Vec::with_capacity(steps);
    let mut wheel = Vec::with_capacity(steps);
    let mut pose = Pose2::new(0.0, 0.0, rng.random_range(-PI..PI));
    let mut s_m = 0.0;
    for (row, &speed_mps) in speeds.iter().enumerate() {
        truth.push(pose);
        let yaw_rate_radps = speed_mps * course.curvature_1pm(s_m);
        wheel.push(Control { speed_mps, yaw_rate_radps });
        let dropped = glitches[..spec.dropped_controls.min(glitches.len())].contains(&row);
        let moved_mps = if dropped { 0.0 } else { speed_mps * (1.0 - slip_of(row)) };
        pose = ctrv_step(pose, moved_mps, yaw_rate_radps, dt_s, yaw_rate_radps * spec.heading_lead_s);
        s_m += speed_mps * dt_s;
    }
    // What the log says: the wheel speed over the scale, one row late if asked, the yaw rate
    // minus the bias; spurious rows scaled wrongly.
    let mut controls: Vec<Control> = (0..steps)
        .map(|row| {
            let speed_row = match spec.timing {
                RowTiming::Documented => row,
                RowTiming::SpeedRowAhead => row.saturating_sub(1),
            };
            Control {
                speed_mps: wheel[speed_row].speed_mps / odometry_scale,
                yaw_rate_radps: wheel[row].yaw_rate_radps - yaw_rate_bias_radps,
            }
        })
        .collect();
    for &row in &glitches[spec.dropped_controls.min(glitches.len())..] {
        let factor = if rng.random::<bool>() { rng.random_range(0.5..0.7) } else { rng.random_range(1.3..2.0) };
        // The row that drives this step: with the speed one row ahead, the next one.
        let logged = match spec.timing {
            RowTiming::Documented => row,
            RowTiming::SpeedRowAhead => (row + 1).min(steps - 1),
        };
        controls[logged].speed_mps *= factor;
    }
    let map = landmark_map(&mut rng, &truth, spec);
    let observations = truth.iter().map(|pose| observe(&map, pose, spec.observation_range_m)).collect();
    let ground_truth = truth.iter().map(|p| Pose2 { heading_rad: p.heading_rad.rem_euclid(2.0 * PI), ..*p }).collect();
    let speed_lookahead_steps = match spec.timing {
        RowTiming::Documented => 0.0,
        RowTiming::SpeedRowAhead => 1.0,
    };
    SynthLog {
        data: KidnappedVehicleData { map, controls, ground_truth, observations },
        truth: TrueMotion {
            odometry_scale,
            speed_lookahead_steps,
            heading_lead_s: spec.heading_lead_s,
            yaw_rate_bias_radps,
        },
        glitch_rows: glitches,
        slip_steps: slip_steps.iter().map(|(s, _)| *s).collect(),
    }
}

/// Landmarks uniform over the trajectory's extent plus the observation range, at the spec's
/// density (at least 3); then, wherever the vehicle would see fewer than [`MIN_VISIBLE`], one
/// more within range of it (a map is made for localising along its roads: a sparse map has few
/// landmarks in view, not none).
fn landmark_map(rng: &mut ChaCha8Rng, truth: &[Pose2], spec: &SynthSpec) -> LandmarkMap {
    let margin_m = spec.observation_range_m;
    let (mut lo, mut hi) = (Vec2::new(f64::INFINITY, f64::INFINITY), Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY));
    for p in truth {
        lo = Vec2::new(lo.x.min(p.x_m), lo.y.min(p.y_m));
        hi = Vec2::new(hi.x.max(p.x_m), hi.y.max(p.y_m));
    }
    let (lo, hi) = (lo - Vec2::new(margin_m, margin_m), hi + Vec2::new(margin_m, margin_m));
    let area_km2 = (hi.x - lo.x) * (hi.y - lo.y) * 1e-6;
    let count = ((spec.landmarks_per_km2 * area_km2).round() as usize).max(3);
    // Round to the centimetre, as the Udacity map is written.
    let round = |v: f64| (v * 100.0).round() / 100.0;
    let mut landmarks: Vec<Landmark> = (0..count)
        .map(|i| Landmark {
            id: i as u32 + 1,
            x_m: round(rng.random_range(lo.x..hi.x)),
            y_m: round(rng.random_range(lo.y..hi.y)),
        })
        .collect();
    let range_m = spec.observation_range_m;
    for pose in truth.iter().step_by(5) {
        let visible = |landmarks: &[Landmark]| {
            landmarks.iter().filter(|l| (l.x_m - pose.x_m).hypot(l.y_m - pose.y_m) <= range_m * 0.9).count()
        };
        while visible(&landmarks) < MIN_VISIBLE {
            let (angle, distance) = (rng.random_range(-PI..PI), range_m * 0.9 * rng.random::<f64>().sqrt());
            landmarks.push(Landmark {
                id: landmarks.len() as u32 + 1,
                x_m: round(pose.x_m + distance * angle.cos()),
                y_m: round(pose.y_m + distance * angle.sin()),
            });
        }
    }
    LandmarkMap::new(landmarks)
}

/// The landmarks within `range_m` of `pose`, in its frame (x forward, y left).
fn observe(map: &LandmarkMap, pose: &Pose2, range_m: f64) -> Vec<Vec2> {
    let (s, c) = pose.heading_rad.sin_cos();
    map.landmarks()
        .iter()
        .filter_map(|l| {
            let (dx, dy) = (l.x_m - pose.x_m, l.y_m - pose.y_m);
            (dx * dx + dy * dy <= range_m * range_m).then(|| Vec2::new(c * dx + s * dy, -s * dx + c * dy))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_family_variant_generates_a_consistent_log() {
        for name in FAMILY {
            let spec = SynthSpec { steps: 400, ..family(name).expect("a family name") };
            let log = generate(&spec, 3);
            let data = &log.data;
            assert_eq!(data.steps(), 400, "{name}");
            assert_eq!(data.controls.len(), 400, "{name}");
            assert!(data.map.len() >= 20, "{name}: {} landmarks", data.map.len());
            let seen = data.observations.iter().map(Vec::len).sum::<usize>() as f64 / 400.0;
            assert!(seen >= 2.0, "{name}: {seen} landmarks seen per step");
            assert!(data.ground_truth.iter().all(|p| p.is_finite()), "{name}");
        }
        assert!(family("nope").is_none());
    }

    #[test]
    fn documented_rows_drive_the_next_step_exactly() {
        let log = generate(&SynthSpec { steps: 300, ..SynthSpec::documented() }, 1);
        let data = &log.data;
        for i in 0..299 {
            let c = data.controls[i];
            let predicted = ctrv_step(data.ground_truth[i], c.speed_mps, c.yaw_rate_radps, 0.1, 0.0);
            let next = data.ground_truth[i + 1];
            assert!(predicted.position().distance(next.position()) < 1e-9, "row {i}");
        }
        let same = generate(&SynthSpec { steps: 300, ..SynthSpec::documented() }, 1);
        assert_eq!(same.data.controls, data.controls);
    }
}
