//! The sensor models: what localization receives from a vehicle's motion through the world
//! (odometry, landmark observations in the vehicle frame, a GPS-like fix), each with the
//! scenario's noise, drawn from the world's seeded stream.

use crate::spec::SensorSpec;
use common::geometry::{Pose2, Vec2};
use common::maps::LandmarkMap;
use common::time::Stamp;
use common::units::angle_diff;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// What localization receives at one of its steps.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalizationInput {
    /// Time of the measurements.
    pub stamp: Stamp,
    /// Time since the previous localization input, seconds.
    pub dt_s: f64,
    /// Odometry: speed, m/s (noisy).
    pub speed_mps: f64,
    /// Odometry: yaw rate, rad/s (noisy).
    pub yaw_rate_radps: f64,
    /// Landmark observations in the vehicle frame (x forward, y left), noisy, no ids.
    pub observations: Vec<Vec2>,
    /// A GPS-like fix, unless in an outage.
    pub gps: Option<Pose2>,
}

/// The sensors' view of a vehicle at `pose` moving at `speed_mps` (signed) at `now`: odometry
/// since `last` (which it updates), landmark observations within range in the vehicle frame, and
/// a GPS fix unless in an outage, each with the scenario's noise. Shared by the highway and the
/// parking worlds.
pub fn simulate_localization_input(
    sensors: &SensorSpec,
    landmarks: &LandmarkMap,
    rng: &mut ChaCha8Rng,
    last: &mut Option<(Stamp, Pose2)>,
    now: Stamp,
    pose: Pose2,
    speed_mps: f64,
) -> LocalizationInput {
    let (dt_s, yaw_rate_radps) = match *last {
        Some((stamp, previous)) => {
            let dt = now.since(stamp).as_secs_f64().max(1e-6);
            (dt, angle_diff(pose.heading_rad, previous.heading_rad) / dt)
        }
        None => (0.0, 0.0),
    };
    *last = Some((now, pose));
    let gauss = |rng: &mut ChaCha8Rng, sigma: f64| Normal::new(0.0, sigma).map_or(0.0, |n| n.sample(rng));
    let speed_mps = speed_mps + gauss(rng, sensors.odometry_speed_sigma_mps.get());
    let yaw_rate_radps = yaw_rate_radps + gauss(rng, sensors.odometry_yaw_rate_sigma_radps.get());
    let vehicle_from_map = pose.to_transform().inverse();
    let range = sensors.landmark_range_m.get();
    let sigma = sensors.landmark_sigma_m.get();
    let mut observations = Vec::new();
    for index in landmarks.within(pose.position(), range) {
        let in_vehicle = vehicle_from_map * landmarks.landmarks()[index].position();
        observations.push(in_vehicle + Vec2::new(gauss(rng, sigma), gauss(rng, sigma)));
    }
    let now_s = now.as_secs_f64();
    let in_outage = sensors.gps_outage_s.is_some_and(|(start, end)| now_s >= start.get() && now_s < end.get());
    let gps = (!in_outage).then(|| {
        let sigma = sensors.gps_sigma_m.get();
        Pose2::new(
            pose.x_m + gauss(rng, sigma),
            pose.y_m + gauss(rng, sigma),
            pose.heading_rad + gauss(rng, sensors.gps_heading_sigma_rad.get()),
        )
    });
    LocalizationInput { stamp: now, dt_s, speed_mps, yaw_rate_radps, observations, gps }
}
