//! Adapters that put each stage crate behind the runtime's [`Stage`] trait, and
//! [`run_with_stack`], which runs a scenario with the real stack.
//!
//! Each adapter only translates types (the world's sensor frames into the stage's inputs, the
//! road handed over once at construction); the algorithms live in the stage crates.

use super::highway::Highway;
use super::stage_thread::Stage;
use super::{RunOptions, RunOutcome, Stages, run};
use crate::ports::{BehaviorOutput, BehaviorStageInput, LocalizationOutput, TrajectoryStageInput};
use crate::scenario::{LoadedScenario, Scenario};
use common::frenet::FrenetRoad;
use common::maps::LandmarkMap;
use common::messages::{ObjectList, PoseEstimate, Predictions, Trajectory};
use sim::WorldError;
use sim::highway::World;
use sim::sensors::LocalizationInput;
use std::sync::Arc;

pub mod commonroad;
pub mod explore;
pub mod intersection;
pub mod parking;

/// The particle filter as the localization stage.
pub struct LocalizationStage {
    filter: localization::particle_filter::ParticleFilter,
    gps_sigma: localization::particle_filter::PoseSigma,
}

impl LocalizationStage {
    /// The particle filter for a scenario's sensors on a landmark map. The simulated odometry
    /// describes the pose the worlds report (the vehicle's centre, or the rear axle when
    /// parking), so the filter's reference offset is 0.
    pub fn new(scenario: &Scenario, landmarks: LandmarkMap) -> Result<Self, StackError> {
        let landmark_sigma_m = scenario.sensors.landmark_sigma_m.get().max(0.05);
        let filter_config = localization::particle_filter::ParticleFilterConfig {
            sensor_range_m: scenario.sensors.landmark_range_m.get(),
            observation_sigma_x_m: landmark_sigma_m,
            observation_sigma_y_m: landmark_sigma_m,
            reference_offset_m: 0.0,
            ..localization::particle_filter::ParticleFilterConfig::default()
        };
        let filter = localization::particle_filter::ParticleFilter::new(filter_config, landmarks, scenario.seed)
            .map_err(|e| StackError::Config { stage: "localization", message: e.to_string() })?;
        let gps_sigma = localization::particle_filter::PoseSigma::new(
            scenario.sensors.gps_sigma_m.get().max(0.05),
            scenario.sensors.gps_sigma_m.get().max(0.05),
            scenario.sensors.gps_heading_sigma_rad.get().max(0.005),
        );
        Ok(Self { filter, gps_sigma })
    }

    /// One filter step: the estimate only.
    pub fn estimate(&mut self, input: LocalizationInput) -> PoseEstimate {
        let step_input = localization::particle_filter::StepInput {
            stamp: input.stamp,
            dt_s: input.dt_s,
            control: localization::particle_filter::Control {
                speed_mps: input.speed_mps,
                yaw_rate_radps: input.yaw_rate_radps,
            },
            observations: input.observations,
            gps: input.gps.map(|pose| localization::particle_filter::GpsFix { pose, sigma: self.gps_sigma }),
        };
        self.filter.step(&step_input)
    }
}

impl Stage for LocalizationStage {
    type Input = LocalizationInput;
    type Output = LocalizationOutput;
    fn step(&mut self, input: LocalizationInput) -> LocalizationOutput {
        let estimate = self.estimate(input);
        let particles = self.filter.particles().map(|(pose, _weight)| pose);
        LocalizationOutput::with_particle_sample(estimate, particles, self.filter.particle_count())
    }
}

/// The multiple-model predictor as the prediction stage.
pub struct PredictionStage {
    predictor: prediction::predictor::Predictor,
    road: Arc<FrenetRoad>,
}

impl Stage for PredictionStage {
    type Input = ObjectList;
    type Output = Arc<Predictions>;
    fn step(&mut self, input: ObjectList) -> Arc<Predictions> {
        Arc::new(self.predictor.step(&input, &self.road))
    }
}

/// The lane-change state machine as the behavior stage.
pub struct BehaviorStage {
    planner: behavior::planner::BehaviorPlanner,
    road: Arc<FrenetRoad>,
    speed_limit_mps: f64,
}

impl Stage for BehaviorStage {
    type Input = BehaviorStageInput;
    type Output = BehaviorOutput;
    fn step(&mut self, input: BehaviorStageInput) -> BehaviorOutput {
        let behavior_input = behavior::planner::BehaviorInput {
            stamp: input.ego.stamp,
            ego: input.ego,
            predictions: &input.predictions,
            lanes: self.road.lanes(),
            closed_road_length_m: self.road.is_closed().then(|| self.road.length_m()),
            speed_limit_mps: self.speed_limit_mps,
            goal: None,
        };
        let decision = self.planner.step(&behavior_input);
        BehaviorOutput { decision, explanation: Some(Arc::new(self.planner.explanation().clone())) }
    }
}

/// The Frenet lattice planner as the trajectory stage.
pub struct TrajectoryStage {
    planner: trajectory::frenet_planner::FrenetPlanner,
    road: Arc<FrenetRoad>,
    /// How long after its input a plan takes effect (the modelled compute latency): the planner
    /// plans from that moment, so the ego switches plans where they join seamlessly.
    handover: common::time::Duration,
}

impl Stage for TrajectoryStage {
    type Input = TrajectoryStageInput;
    type Output = Arc<Trajectory>;
    fn step(&mut self, input: TrajectoryStageInput) -> Arc<Trajectory> {
        let planner_input = trajectory::frenet_planner::PlannerInput {
            now: input.ego.stamp + self.handover,
            ego: &input.ego,
            decision: &input.decision,
            predictions: &input.predictions,
            road: &self.road,
        };
        Arc::new(self.planner.plan(&planner_input))
    }
}

/// Why the stack could not be built for a scenario.
#[derive(Debug, thiserror::Error)]
pub enum StackError {
    /// The world could not be built.
    #[error(transparent)]
    World(#[from] WorldError),
    /// The run's input data is unusable (a CommonRoad file that does not load, no route).
    #[error("{0}")]
    Input(String),
    /// A stage rejected its configuration.
    #[error("{stage}: {message}")]
    Config {
        /// The stage.
        stage: &'static str,
        /// What it said.
        message: String,
    },
}

/// Builds the four highway stages for a scenario on `world`'s road and landmarks.
pub fn build_stack(
    loaded: &LoadedScenario,
    world: &World,
) -> Result<Stages<TrajectoryStageInput, Arc<Trajectory>>, StackError> {
    let scenario = &loaded.scenario;
    let road = Arc::new(world.road.clone());
    let speed_limit_mps = scenario.road.speed_limit_mps.get();
    let config_error =
        |stage: &'static str| move |e: &dyn std::fmt::Display| StackError::Config { stage, message: e.to_string() };

    let localization = LocalizationStage::new(scenario, world.landmarks.clone())?;

    let predictor = prediction::predictor::Predictor::new(prediction::predictor::PredictorConfig::default())
        .map_err(|e| config_error("prediction")(&e))?;

    // Predictions are expected to be up to one prediction period plus its latency old; behavior
    // treats anything older than that (plus a margin) as missing and falls back to a safe decision.
    let expected_prediction_age_s =
        1.0 / scenario.rates.prediction_hz.get() + scenario.latency.prediction_ms.get() / 1000.0 + 0.5;
    let behavior_config = behavior::config::PlannerConfig {
        desired_speed_mps: speed_limit_mps,
        max_prediction_age_s: expected_prediction_age_s.max(1.0),
        ego_length_m: scenario.ego.length_m.get(),
        ego_width_m: scenario.ego.width_m.get(),
        weights: behavior::config::WeightSets::from_cruise(scenario.behavior.weights.weights()),
        ..behavior::config::PlannerConfig::default()
    };
    let planner =
        behavior::planner::BehaviorPlanner::try_new(behavior_config).map_err(|e| config_error("behavior")(&e))?;

    // A bicycle ego is off its plan by its tracking error: past `replan_error_m` the planner
    // starts from the measured state instead of stitching (see `sim::bicycle`).
    let trajectory_config = trajectory::frenet_planner::FrenetPlannerConfig {
        speed_limit_mps,
        stitch_tolerance_m: scenario.ego.motion.replan_error_m().unwrap_or(scenario.planner.stitch_tolerance_m),
        ego_length_m: scenario.ego.length_m.get(),
        ego_width_m: scenario.ego.width_m.get(),
        ..scenario.planner.clone()
    };
    let frenet_planner = trajectory::frenet_planner::FrenetPlanner::new(trajectory_config)
        .map_err(|e| config_error("trajectory")(&e))?;

    Ok(Stages::none()
        .localization(localization)
        .prediction(PredictionStage { predictor, road: Arc::clone(&road) })
        .behavior(BehaviorStage { planner, road: Arc::clone(&road), speed_limit_mps })
        .trajectory(TrajectoryStage {
            planner: frenet_planner,
            road,
            handover: common::time::Duration::from_secs_f64(scenario.latency.trajectory_ms.get() / 1000.0),
        }))
}

/// Runs a scenario with the real stack.
pub fn run_with_stack(loaded: &LoadedScenario, options: &RunOptions) -> Result<RunOutcome, StackError> {
    let options = &RunOptions { build_started: Some(super::wall_clock_now()), ..options.clone() };
    if loaded.scenario.parking.is_some() {
        return super::parking::run_parking_with_stack(loaded, options);
    }
    if loaded.scenario.explore.is_some() {
        return super::explore::run_explore_with_stack(loaded, options);
    }
    if loaded.scenario.commonroad.is_some() {
        return super::commonroad::run_commonroad_with_stack(loaded, options);
    }
    if loaded.scenario.intersection.is_some() {
        return super::intersection::run_intersection_with_stack(loaded, options);
    }
    let highway = Highway::new(loaded)?;
    let stages = build_stack(loaded, highway.world())?;
    Ok(run(loaded, highway, stages, options)?)
}
