//! The parking world: a lot (an occupancy grid the loader built or read), the ego as a rear-axle
//! pose that follows the planned trajectory point by point every 0.02 s (forward and in reverse,
//! as the highway world does) or as a kinematic bicycle under the tracking controller
//! ([`crate::grid_bicycle`]), landmarks on a ring around the lot (or at given posts), and the
//! sensors.

use crate::TICK_S;
use crate::sensors::{LocalizationInput, simulate_localization_input};
use crate::spec::SensorSpec;
use common::geometry::{OrientedBox, Pose2};
use common::maps::{Landmark, LandmarkMap, OccupancyGrid};
use common::messages::Trajectory;
use common::time::{Duration, Stamp};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trajectory::hybrid_astar::{Direction, VehicleConfig};

/// What the world of a lot is made of (parsed by the scenario loader).
#[derive(Debug, Clone)]
pub struct ParkingSetup {
    /// The lot.
    pub lot: OccupancyGrid,
    /// The ego's rear-axle pose at the start.
    pub start: Pose2,
    /// The ego's geometry.
    pub vehicle: VehicleConfig,
    /// The landmark map.
    pub landmarks: Landmarks,
    /// The sensors.
    pub sensors: SensorSpec,
    /// The run's seed.
    pub seed: u64,
    /// The bicycle and its controller's gains; `None`: the ego follows the plan's points.
    pub bicycle: Option<(trajectory::tracking::BicycleParams, trajectory::tracking::StanleyConfig)>,
}

/// Where the world's landmarks are.
#[derive(Debug, Clone)]
pub enum Landmarks {
    /// This many on a ring 5 to 10 m outside the lot's circumcircle, jittered by the seed.
    Ring(usize),
    /// At these positions (ids 1, 2, ... in order), jittered by up to this many metres per axis.
    At(Vec<common::geometry::Vec2>, f64),
}

/// The simulated parking lot with the ego in it.
pub struct ParkingWorld {
    /// The lot.
    pub lot: OccupancyGrid,
    /// The landmark map (known to localization).
    pub landmarks: LandmarkMap,
    /// The ego's rear-axle pose.
    pub pose: Pose2,
    /// Signed speed, m/s (negative in reverse).
    pub speed_mps: f64,
    /// The ego's geometry.
    pub vehicle: VehicleConfig,
    /// Simulated time.
    pub now: Stamp,
    /// Distance driven, metres.
    pub distance_m: f64,
    /// Ticks on which the ego had no planned point (it stands still).
    pub starved_ticks: u64,
    /// Changes of driving direction so far.
    pub direction_switches: u64,
    last_direction: Option<Direction>,
    sensors: SensorSpec,
    rng: ChaCha8Rng,
    last_localization: Option<(Stamp, Pose2)>,
    driver: Option<crate::grid_bicycle::RearAxleDriver>,
}

impl ParkingWorld {
    /// The world of a lot: the ego stands at `setup.start`; the landmarks are drawn first from
    /// the seed's stream, then the sensors' noise. Fails on invalid bicycle parameters.
    pub fn new(setup: ParkingSetup) -> Result<Self, trajectory::tracking::TrackingConfigError> {
        let driver = match setup.bicycle {
            Some((params, config)) => Some(crate::grid_bicycle::RearAxleDriver::new(params, config, setup.start)?),
            None => None,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(setup.seed);
        let landmarks = match setup.landmarks {
            Landmarks::Ring(count) => ring_landmarks(&setup.lot, count, &mut rng),
            Landmarks::At(posts, jitter_m) => jittered_landmarks(&posts, jitter_m, &mut rng),
        };
        Ok(Self {
            lot: setup.lot,
            landmarks,
            pose: setup.start,
            speed_mps: 0.0,
            vehicle: setup.vehicle,
            now: Stamp::ZERO,
            distance_m: 0.0,
            starved_ticks: 0,
            direction_switches: 0,
            last_direction: None,
            sensors: setup.sensors,
            rng,
            last_localization: None,
            driver,
        })
    }

    /// The bicycle's tracking errors (`None` when the ego follows the plan's points).
    #[must_use]
    pub fn tracking_report(&self) -> Option<crate::bicycle::TrackingReport> {
        self.driver.as_ref().map(crate::grid_bicycle::RearAxleDriver::report)
    }

    /// Advances one tick: the bicycle drives along the plan under its controller, or (without
    /// one) the ego moves to the plan's point for the new time, or stands still.
    pub fn step(&mut self, plan: Option<&Trajectory>) {
        let next = self.now + Duration::from_secs_f64(TICK_S);
        let previous = self.pose;
        if let Some(driver) = self.driver.as_mut() {
            let (pose, speed_mps) = driver.drive(plan, self.now, TICK_S);
            self.pose = pose;
            self.speed_mps = speed_mps;
        } else {
            match plan.and_then(|plan| Trajectory::sample_at(plan, next)) {
                Some((pose, speed_mps)) => {
                    self.pose = pose;
                    self.speed_mps = speed_mps;
                }
                None => {
                    self.starved_ticks += 1;
                    self.speed_mps = 0.0;
                }
            }
        }
        let moved = self.pose.position() - previous.position();
        self.distance_m += moved.length();
        if moved.length() > 1e-9 {
            let direction =
                if moved.dot(previous.direction()) >= 0.0 { Direction::Forward } else { Direction::Reverse };
            if self.last_direction.is_some_and(|last| last != direction) {
                self.direction_switches += 1;
            }
            self.last_direction = Some(direction);
        }
        self.now = next;
    }

    /// The ego's footprint.
    #[must_use]
    pub fn footprint(&self) -> OrientedBox {
        self.vehicle.footprint().at(&self.pose)
    }

    /// True when the footprint overlaps an occupied cell or leaves the lot.
    #[must_use]
    pub fn in_collision(&self) -> bool {
        trajectory::collision::footprint_collides(&self.lot, &self.footprint())
    }

    /// The localization stage's input, as the highway world makes it: odometry of the rear axle
    /// since the previous call (signed speed), landmark observations in the vehicle frame, a GPS
    /// fix unless in an outage.
    pub fn localization_input(&mut self) -> LocalizationInput {
        simulate_localization_input(
            &self.sensors,
            &self.landmarks,
            &mut self.rng,
            &mut self.last_localization,
            self.now,
            self.pose,
            self.speed_mps,
        )
    }
}

/// Landmarks at `posts`, each moved by up to `jitter_m` per axis.
fn jittered_landmarks(posts: &[common::geometry::Vec2], jitter_m: f64, rng: &mut ChaCha8Rng) -> LandmarkMap {
    let jitter_m = if jitter_m.is_finite() { jitter_m.abs() } else { 0.0 };
    let draw = |rng: &mut ChaCha8Rng| if jitter_m > 0.0 { rng.random_range(-jitter_m..jitter_m) } else { 0.0 };
    let landmarks = posts
        .iter()
        .enumerate()
        .map(|(i, p)| Landmark { id: i as u32 + 1, x_m: p.x + draw(rng), y_m: p.y + draw(rng) })
        .collect();
    LandmarkMap::new(landmarks)
}

/// `count` landmarks on a ring 5 to 10 m outside the lot's circumcircle, jittered by the seed.
fn ring_landmarks(lot: &OccupancyGrid, count: usize, rng: &mut ChaCha8Rng) -> LandmarkMap {
    let size = lot.size_m();
    let centre = lot.origin() + 0.5 * size;
    let radius_m = 0.5 * size.length() + 5.0;
    let spacing_rad = std::f64::consts::TAU / count.max(1) as f64;
    let landmarks = (0..count)
        .map(|i| {
            let angle = (i as f64 + rng.random_range(-0.25..0.25)) * spacing_rad;
            let r = radius_m + rng.random_range(0.0..5.0);
            Landmark { id: i as u32 + 1, x_m: centre.x + r * angle.cos(), y_m: centre.y + r * angle.sin() }
        })
        .collect();
    LandmarkMap::new(landmarks)
}
