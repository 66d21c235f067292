//! The discovery world: the generated map, the scanner and the ego on its plan (see the
//! module above).

use super::layout::BuiltMap;
use crate::parking::{Landmarks, ParkingSetup, ParkingWorld};
use crate::scanner::{Scanner, ScannerSpec};
use crate::sensors::LocalizationInput;
use crate::spec::SensorSpec;
use common::maps::OccupancyGrid;
use common::messages::Trajectory;
use common::scan::RangeScan;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use trajectory::hybrid_astar::VehicleConfig;

/// Salt of the scanner's noise stream.
const SCANNER_SALT: u64 = 0x5CA7_7E55_0F1D_A7A0;

/// What a discovery world is made of.
#[derive(Debug, Clone)]
pub struct ExploreSetup {
    /// The generated map.
    pub map: BuiltMap,
    /// The ego's geometry.
    pub vehicle: VehicleConfig,
    /// Landmark posts are moved by up to this much per axis, metres.
    pub landmark_jitter_m: f64,
    /// The localization sensors.
    pub sensors: SensorSpec,
    /// The range scanner.
    pub scanner: ScannerSpec,
    /// The run's seed.
    pub seed: u64,
    /// The bicycle and its controller's gains; `None`: the ego follows the plan's points.
    pub bicycle: Option<(trajectory::tracking::BicycleParams, trajectory::tracking::StanleyConfig)>,
}

/// A discovery world with the ego in it.
pub struct ExploreWorld {
    /// The map and the ego (the map is the world's `lot`).
    pub base: ParkingWorld,
    /// What the car knows at the start (`None`: nothing).
    pub prior: Option<OccupancyGrid>,
    /// The goal position.
    pub goal: common::geometry::Vec2,
    scanner: Scanner,
    scanner_rng: ChaCha8Rng,
}

impl ExploreWorld {
    /// The world of a generated map; the ego stands at the map's start. Fails on an invalid
    /// scanner or bicycle.
    pub fn new(setup: ExploreSetup) -> Result<Self, String> {
        let scanner = Scanner::new(setup.scanner).map_err(|e| format!("scanner: {e}"))?;
        let map = setup.map;
        let base = ParkingWorld::new(ParkingSetup {
            lot: map.truth,
            start: map.start,
            vehicle: setup.vehicle,
            landmarks: Landmarks::At(map.posts, setup.landmark_jitter_m),
            sensors: setup.sensors,
            seed: setup.seed,
            bicycle: setup.bicycle,
        })
        .map_err(|e| format!("bicycle: {e}"))?;
        Ok(Self {
            base,
            prior: map.prior,
            goal: map.goal,
            scanner,
            scanner_rng: ChaCha8Rng::seed_from_u64(setup.seed ^ SCANNER_SALT),
        })
    }

    /// The true map.
    #[must_use]
    pub fn truth(&self) -> &OccupancyGrid {
        &self.base.lot
    }

    /// Advances one tick on `plan` (see [`ParkingWorld::step`]).
    pub fn step(&mut self, plan: Option<&Trajectory>) {
        self.base.step(plan);
    }

    /// The scanner.
    #[must_use]
    pub fn scanner(&self) -> &ScannerSpec {
        self.scanner.spec()
    }

    /// The localization input and the scan taken at the same instant from the true pose.
    pub fn sense(&mut self) -> (LocalizationInput, RangeScan) {
        let input = self.base.localization_input();
        let sensor_pose = self.scanner.spec().sensor_pose(&self.base.pose);
        let scan = self.scanner.scan(&self.base.lot, sensor_pose, self.base.now, &mut self.scanner_rng);
        (input, scan)
    }
}
