//! The parking run's stages: the particle filter ([`ParkingLocalization`]) and Hybrid A*
//! ([`ParkingPlanner`]: plan once, keep the plan while the ego is on it, replan on deviation),
//! built for a scenario by [`build_parking_stack`].
//!
//! Hybrid A* gives a geometric path; [`retime`] turns it into a trajectory with a smooth,
//! jerk-bounded speed profile per driving direction (`trajectory::hybrid_astar::retime`: from
//! and to a standstill, with a pause at every switch), sampled every 0.02 s exactly on the path's
//! arcs. The path's curvature still steps between arcs, so the lateral jerk does (13.7 m/s^3 at
//! 1.5 m/s on the shipped lot).

use super::{LocalizationStage, StackError};
use crate::ports::{LocalizationOutput, ParkingPlan, ParkingPlanInput};
use crate::runtime::stage_thread::Stage;
use crate::scenario::LoadedScenario;
use common::geometry::Pose2;
use common::messages::{Health, Trajectory};
use common::time::{Duration, Stamp};
use sim::TICK_S;
use sim::parking::ParkingWorld;
use sim::sensors::LocalizationInput;
use std::sync::Arc;
use trajectory::hybrid_astar::{Goal, HybridAStar, HybridAStarConfig, HybridPath, HybridPlan, SpeedProfile};

/// The parking retiming: `trajectory::hybrid_astar::retime` at the world's tick.
pub fn retime(path: &HybridPath, start: Stamp, profile: SpeedProfile) -> Trajectory {
    trajectory::hybrid_astar::retime(path, start, profile, TICK_S)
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
    /// True while the ego is within the deviation limit of the plan's path. The path, not the
    /// plan's point for now: a bicycle's controller keeps its own clock (it waits for its wheels
    /// at a cusp), so it runs behind the plan's timing while it is on the path.
    fn on_plan(&self, plan: &ParkingPlan, input: &ParkingPlanInput) -> bool {
        trajectory::tracking::path_error(&plan.trajectory, input.ego.position(), input.ego.heading_rad)
            .is_some_and(|error| error.cross_track_m.abs() <= self.replan_deviation_m)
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
    let spec = crate::scenario::parking::spec_of(loaded)?;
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
