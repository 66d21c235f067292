//! The parking world and its stages: the lot ([`crate::scenario::parking`]), the ego as a rear-axle pose
//! that follows the planned trajectory point by point every 0.02 s (forward and in reverse, as the
//! highway world does), landmarks on a ring around the lot, and the sensors; the particle filter
//! and the Hybrid A* planner as stages; [`run_parking_with_stack`] runs them through
//! `runtime::parking`.
//!
//! Hybrid A* gives a geometric path; [`retime`] turns it into a trajectory with a smooth,
//! jerk-bounded speed profile per driving direction (from and to a standstill, with a pause at
//! every switch), sampled every 0.02 s exactly on the path's arcs. The path's curvature still
//! steps between arcs, so the lateral jerk does (13.7 m/s^3 at 1.5 m/s on the shipped lot).

use crate::ports::LocalizationOutput;
use crate::runtime::stage_thread::Stage;
use crate::runtime::stages::{LocalizationStage, StackError};
use crate::runtime::{RunOptions, RunOutcome, Stages, run};
use crate::scenario::parking::{ParkingSpec, build_lot, footprint_collides};
use crate::scenario::{LoadedScenario, SensorSpec};
use common::geometry::{OrientedBox, Pose2};
use common::maps::{Landmark, LandmarkMap, OccupancyGrid};
use common::messages::{Health, Trajectory};
use common::time::{Duration, Stamp};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim::sensors::{LocalizationInput, simulate_localization_input};
use sim::{TICK_S, WorldError};
use std::sync::Arc;
use trajectory::hybrid_astar::{
    Direction, Goal, HybridAStar, HybridAStarConfig, HybridPath, HybridPlan, SpeedProfile, VehicleConfig,
};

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
}

impl ParkingWorld {
    /// Builds the world of a parking scenario.
    pub fn new(loaded: &LoadedScenario) -> Result<Self, WorldError> {
        let scenario = &loaded.scenario;
        let spec = parking_spec(loaded)?;
        let lot = build_lot(&spec.lot, loaded).map_err(|e| WorldError::Road(format!("parking lot: {e}")))?;
        let mut rng = ChaCha8Rng::seed_from_u64(scenario.seed);
        let landmarks = ring_landmarks(&lot, spec.landmarks, &mut rng);
        Ok(Self {
            lot,
            landmarks,
            pose: Pose2::new(spec.start.x_m, spec.start.y_m, spec.start.heading_rad),
            speed_mps: 0.0,
            vehicle: spec.vehicle(scenario.ego.length_m.get(), scenario.ego.width_m.get()),
            now: Stamp::ZERO,
            distance_m: 0.0,
            starved_ticks: 0,
            direction_switches: 0,
            last_direction: None,
            sensors: scenario.sensors,
            rng,
            last_localization: None,
        })
    }

    /// Advances one tick: the ego moves to the plan's point for the new time, or stands still.
    pub fn step(&mut self, plan: Option<&Trajectory>) {
        let next = self.now + Duration::from_secs_f64(TICK_S);
        let previous = self.pose;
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
        footprint_collides(&self.lot, &self.footprint())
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

fn parking_spec(loaded: &LoadedScenario) -> Result<&ParkingSpec, WorldError> {
    loaded.scenario.parking.as_ref().ok_or_else(|| WorldError::Road("the scenario has no parking section".into()))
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

/// The parking retiming: `trajectory::hybrid_astar::retime` at the world's tick.
pub fn retime(path: &HybridPath, start: Stamp, profile: SpeedProfile) -> Trajectory {
    trajectory::hybrid_astar::retime(path, start, profile, TICK_S)
}

/// The trajectory stage's input: the ego's true pose (the point-following world tracks the plan
/// perfectly; see ARCHITECTURE.md, "Which pose each stage sees") and the plan it follows.
#[derive(Debug, Clone)]
pub struct ParkingPlanInput {
    /// Time of the input.
    pub stamp: Stamp,
    /// The ego's rear-axle pose.
    pub ego: Pose2,
    /// The plan the ego is following, if any.
    pub current: Option<Arc<ParkingPlan>>,
}

/// The trajectory stage's output.
#[derive(Debug, Clone, PartialEq)]
pub struct ParkingPlan {
    /// Increases with every new plan (1 for the first).
    pub id: u64,
    /// The timed path (empty when planning failed).
    pub trajectory: Trajectory,
    /// Hybrid A* expansions of this plan.
    pub expansions: u64,
    /// Changes of driving direction in the plan.
    pub direction_switches: u64,
    /// Length of the path, metres.
    pub length_m: f64,
    /// Why there is no plan, when planning failed.
    pub failure: Option<String>,
}

/// Hybrid A* as the trajectory stage: plans once from the ego to the slot and keeps the plan
/// while the ego is on it; replans when the ego is farther than the deviation limit from the
/// plan's point for now (or the plan failed).
pub struct ParkingPlanner {
    planner: HybridAStar,
    slot: Pose2,
    profile: SpeedProfile,
    handover: Duration,
    replan_deviation_m: f64,
    plans: u64,
}

impl ParkingPlanner {
    fn on_plan(&self, plan: &ParkingPlan, input: &ParkingPlanInput) -> bool {
        let points = &plan.trajectory.points;
        let (Some(first), Some(last)) = (points.first(), points.last()) else { return false };
        let expected = match Trajectory::sample_at(&plan.trajectory, input.stamp) {
            Some((pose, _)) => pose,
            None if input.stamp < first.stamp => first.pose(),
            None => last.pose(),
        };
        expected.position().distance(input.ego.position()) <= self.replan_deviation_m
    }
}

impl Stage for ParkingPlanner {
    type Input = ParkingPlanInput;
    type Output = Arc<ParkingPlan>;
    fn step(&mut self, input: ParkingPlanInput) -> Arc<ParkingPlan> {
        if let Some(current) = &input.current
            && current.failure.is_none()
            && self.on_plan(current, &input)
        {
            return Arc::clone(current);
        }
        self.plans += 1;
        let start = input.stamp + self.handover;
        let failed = |reason: String, expansions: u64| ParkingPlan {
            id: self.plans,
            trajectory: Trajectory { stamp: start, points: Vec::new(), health: Health::degraded(reason.clone()) },
            expansions,
            direction_switches: 0,
            length_m: 0.0,
            failure: Some(reason),
        };
        let plan = match self.planner.plan(&input.ego, &Goal::pose(self.slot)) {
            Ok(HybridPlan { path: Some(path), expansions }) => ParkingPlan {
                id: self.plans,
                trajectory: retime(&path, start, self.profile),
                expansions: expansions as u64,
                direction_switches: path.direction_switches() as u64,
                length_m: path.length_m,
                failure: None,
            },
            Ok(HybridPlan { path: None, expansions }) => failed(
                format!(
                    "Hybrid A* found no path from ({:.2}, {:.2}) to the slot ({:.2}, {:.2}) after {expansions} expansions",
                    input.ego.x_m, input.ego.y_m, self.slot.x_m, self.slot.y_m
                ),
                expansions as u64,
            ),
            Err(error) => failed(format!("Hybrid A* cannot plan: {error}"), 0),
        };
        Arc::new(plan)
    }
}

/// The particle filter as the parking run's localization stage (the highway's stage: the
/// estimate and a sample of its particles, for the recording and the report).
pub struct ParkingLocalization(LocalizationStage);

impl Stage for ParkingLocalization {
    type Input = LocalizationInput;
    type Output = LocalizationOutput;
    fn step(&mut self, input: LocalizationInput) -> LocalizationOutput {
        self.0.step(input)
    }
}

/// Builds the parking stages for a scenario and its world.
pub fn build_parking_stack(
    loaded: &LoadedScenario,
    world: &ParkingWorld,
) -> Result<(ParkingLocalization, ParkingPlanner), StackError> {
    let scenario = &loaded.scenario;
    let spec = parking_spec(loaded)?;
    let config_error = |stage: &'static str, message: String| StackError::Config { stage, message };
    let localization = ParkingLocalization(LocalizationStage::new(scenario, world.landmarks.clone())?);
    // The reference parking settings: 5 degree headings, 1 m primitives, checks every cell.
    let planner_config = HybridAStarConfig {
        vehicle: world.vehicle,
        heading_bins: 72,
        step_m: 1.0,
        sample_step_m: 0.25,
        steer_samples: 5,
        max_expansions: spec.max_expansions,
        ..HybridAStarConfig::default()
    };
    let planner =
        HybridAStar::new(planner_config, world.lot.clone()).map_err(|e| config_error("trajectory", e.to_string()))?;
    Ok((
        localization,
        ParkingPlanner {
            planner,
            slot: Pose2::new(spec.slot.x_m, spec.slot.y_m, spec.slot.heading_rad),
            profile: SpeedProfile {
                speed_mps: spec.speed_mps.get(),
                accel_mps2: spec.accel_mps2.get(),
                switch_pause_s: spec.switch_pause_s.get(),
            },
            handover: Duration::from_secs_f64(scenario.latency.trajectory_ms.get() / 1000.0),
            replan_deviation_m: spec.replan_deviation_m.get(),
            plans: 0,
        },
    ))
}

/// Runs a parking scenario with the particle filter and Hybrid A*.
pub fn run_parking_with_stack(loaded: &LoadedScenario, options: &RunOptions) -> Result<RunOutcome, StackError> {
    let world = ParkingWorld::new(loaded)?;
    let (localization, planner) = build_parking_stack(loaded, &world)?;
    let parking = crate::runtime::parking::Parking::new(loaded, world)?;
    Ok(run(loaded, parking, Stages::none().localization(localization).trajectory(planner), options)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::Ending;
    use common::geometry::Vec2;
    use std::path::Path;

    fn shipped_text() -> String {
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/parking.ron")).unwrap()
    }

    fn load(text: &str, base_dir: &Path) -> LoadedScenario {
        crate::scenario::parse(text, "parking-test.ron", base_dir).unwrap()
    }

    /// The shipped scenario with its generated lot replaced by `lot` (RON).
    fn with_lot(lot: &str) -> String {
        let text = shipped_text();
        let start = text.find("lot: Generated(").unwrap();
        let end = start + text[start..].find("\n        ),\n").unwrap() + "\n        ),\n".len();
        format!("{}lot: {lot},\n{}", &text[..start], &text[end..])
    }

    #[test]
    fn retimed_paths_start_and_end_at_rest_and_respect_the_profile() {
        let loaded = load(&shipped_text(), Path::new("."));
        let world = ParkingWorld::new(&loaded).unwrap();
        let (_, mut planner) = build_parking_stack(&loaded, &world).unwrap();
        let plan = planner.step(ParkingPlanInput { stamp: Stamp::ZERO, ego: world.pose, current: None });
        assert!(plan.failure.is_none(), "{plan:?}");
        let points = &plan.trajectory.points;
        assert_eq!(points[0].stamp, Stamp::from_secs_f64(0.02), "the plan takes over after the latency");
        assert!(points[0].pose().position().distance(world.pose.position()) < 1e-9);
        let last = points.last().unwrap();
        assert!(last.pose().position().distance(Vec2::new(14.7, 2.0)) < 1e-6 && last.speed_mps == 0.0);
        assert!(points.windows(2).all(|w| w[0].stamp <= w[1].stamp));
        assert!(points.iter().all(|p| p.speed_mps.abs() <= 1.5 + 1e-9 && p.accel_mps2.abs() <= 0.5 + 1e-9));
        assert!(points.iter().any(|p| p.speed_mps < -0.3), "it backs into the slot");
        // A step in curvature between arcs steps the lateral acceleration within one tick: the
        // speed there keeps that jerk within the bound (13.7 m/s^3 in the report before).
        for w in points.windows(2) {
            let speed_mps = w[0].speed_mps.abs().max(w[1].speed_mps.abs());
            let step_jerk_mps3 = speed_mps * speed_mps * (w[1].curvature_1pm - w[0].curvature_1pm).abs() / TICK_S;
            assert!(
                step_jerk_mps3 <= trajectory::hybrid_astar::PARKING_STEP_JERK_MPS3 + 1e-6,
                "{step_jerk_mps3} m/s^3 at {:?}",
                w[1].stamp
            );
        }
        // Consecutive points are at most one tick of cruise apart along the path.
        for w in points.windows(2) {
            let dt_s = w[1].stamp.since(w[0].stamp).as_secs_f64();
            let step_m = w[0].pose().position().distance(w[1].pose().position());
            assert!(step_m <= 1.5 * dt_s + 1e-6, "{step_m} m in {dt_s} s");
        }
        // On the plan the stage keeps it instead of planning again.
        let again = planner.step(ParkingPlanInput {
            stamp: Stamp::from_secs_f64(1.0),
            ego: Trajectory::sample_at(&plan.trajectory, Stamp::from_secs_f64(1.0)).unwrap().0,
            current: Some(Arc::clone(&plan)),
        });
        assert!(Arc::ptr_eq(&plan, &again));
        // Off the plan it replans from where the ego is.
        let moved = Pose2::new(world.pose.x_m + 1.0, world.pose.y_m, 0.0);
        let replanned = planner.step(ParkingPlanInput { stamp: Stamp::ZERO, ego: moved, current: Some(plan) });
        assert_eq!(replanned.id, 2);
        assert!(replanned.trajectory.points[0].pose().position().distance(moved.position()) < 1e-9);
    }

    // Bad input: a slot no path reaches must end the run cleanly with `reached: false`.
    #[test]
    fn a_walled_off_slot_ends_the_run_without_parking() {
        let dir = std::env::temp_dir().join(format!("parking-walled-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let generated = load(&shipped_text(), Path::new("."));
        let spec = generated.scenario.parking.clone().unwrap();
        let mut grid = build_lot(&spec.lot, &generated).unwrap();
        // A wall across the free slot's mouth, between its neighbours: the slot is still reachable
        // holonomically (behind the parked cars), so Hybrid A* searches until its expansion limit.
        for column in 0..grid.columns() {
            for row in 0..grid.rows() {
                let centre = grid.cell_center(column, row);
                if (centre.x - 14.7).abs() <= 1.7 && (5.8..=6.1).contains(&centre.y) {
                    grid.set_occupied(column, row, true);
                }
            }
        }
        std::fs::write(dir.join("walled.csv"), trajectory::scenarios::grid_to_csv(&grid)).unwrap();
        let loaded = load(&with_lot(r#"File(path: "walled.csv", cell_size_m: 0.25)"#), &dir);
        let outcome = run_parking_with_stack(&loaded, &RunOptions::default()).unwrap();
        let parking = outcome.report.parking.as_ref().unwrap();
        assert_eq!(outcome.ending, Ending::Completed);
        assert!(!parking.reached && parking.time_to_park_s.is_none());
        assert!(parking.message.as_deref().unwrap().contains("found no path"), "{parking:?}");
        assert!(outcome.report.sim_time_s < 1.0, "it ends at the failed plan: {}", outcome.report.sim_time_s);
        assert_eq!(outcome.report.distance_m, 0.0);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_expansion_limit_ends_the_run_without_parking() {
        let text = shipped_text().replace("max_expansions: 100000", "max_expansions: 3");
        let outcome = run_parking_with_stack(&load(&text, Path::new(".")), &RunOptions::default()).unwrap();
        let parking = outcome.report.parking.as_ref().unwrap();
        assert!(!parking.reached);
        assert!(parking.message.as_deref().unwrap().contains("after 3 expansions"), "{parking:?}");
    }

    #[test]
    fn a_recorded_run_writes_every_message_it_counts_and_the_report_streams() {
        let (dir, options) = crate::runtime::recording_options("parking-record");
        let outcome = run_parking_with_stack(&load(&shipped_text(), Path::new(".")), &options).unwrap();
        assert!(outcome.report.parking.as_ref().unwrap().reached);
        let (messages, topics) = crate::output::run_log::recorded_topics(&dir.join("run.mcap"));
        assert!(messages > 0);
        assert_eq!(messages, outcome.report.recorded_messages, "the count printed is the count written");
        for topic in [
            "/map",
            "/scene",
            "/ego/pose",
            "/localization/estimate",
            "/localization/particles",
            "/localization/status",
            "/trajectory/status",
        ] {
            assert!(topics.contains(topic), "{topic} in {topics:?}");
        }
        // Stages that do not run in a lot have no topic.
        assert!(!topics.contains("/prediction/status") && !topics.contains("/behavior/decision"), "{topics:?}");
        assert!(dir.join("report").join(crate::output::replay::REPLAY_FILE).is_file());
        assert!(dir.join("report").join(crate::output::replay::SERIES_FILE).is_file());
        std::fs::remove_dir_all(&dir).ok();
    }

    /// A planner that panics: the run ends with an error naming the stage, and a report.
    struct PanickingPlanner;
    impl Stage for PanickingPlanner {
        type Input = ParkingPlanInput;
        type Output = Arc<ParkingPlan>;
        fn step(&mut self, _: ParkingPlanInput) -> Arc<ParkingPlan> {
            panic!("deliberate test panic")
        }
    }

    #[test]
    fn a_panicking_planner_is_named_and_the_report_kept() {
        let loaded = load(&shipped_text(), Path::new("."));
        let world = ParkingWorld::new(&loaded).unwrap();
        let (localization, _) = build_parking_stack(&loaded, &world).unwrap();
        let parking = crate::runtime::parking::Parking::new(&loaded, world).unwrap();
        let stages = Stages::none().localization(localization).trajectory(PanickingPlanner);
        let outcome = run(&loaded, parking, stages, &RunOptions::default()).unwrap();
        assert_eq!(outcome.ending, Ending::StageFailed("stage 'trajectory' panicked".into()));
        let parking = outcome.report.parking.unwrap();
        assert!(!parking.reached && parking.message.unwrap().contains("panicked"));
    }
}
