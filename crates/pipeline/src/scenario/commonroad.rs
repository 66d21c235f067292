//! The `commonroad` part of a scenario: drive a CommonRoad planning problem (see
//! `runtime/commonroad.rs`), and the built-in scenario the `pipeline commonroad FILE.xml`
//! command runs it with.

use super::{LoadedScenario, ScenarioError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A CommonRoad run: which file, which planning problem, which vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommonRoadSpec {
    /// The scenario XML (2018b or 2020a), relative to the scenario file.
    pub file: String,
    /// The vehicle type of the KS model: 1 Ford Escort, 2 BMW 320i (default), 3 VW Vanagon.
    #[serde(default = "default_vehicle_type")]
    pub vehicle_type: u8,
    /// The planning problem to solve (default: the file's first).
    #[serde(default)]
    pub planning_problem: Option<u64>,
}

fn default_vehicle_type() -> u8 {
    2
}

impl CommonRoadSpec {
    /// The vehicle type, `None` for an id outside 1..=3.
    #[must_use]
    pub fn vehicle(&self) -> Option<::commonroad::VehicleType> {
        ::commonroad::VehicleType::ALL.into_iter().find(|vehicle| vehicle.id() == self.vehicle_type)
    }
}

/// The scenario `pipeline commonroad` runs: the stack's stage rates and latencies for a CommonRoad
/// problem (prediction, behavior and trajectory at 10 Hz, the scenario's 0.1 s step; the KS
/// ego under the tracking controller; the Frenet planner with the KS vehicle's jerk and curvature
/// and a lattice that reaches evasive offsets of a lane and more: end offsets from -3.5 to 2.5 m,
/// lateral moves of 2 to 4 s, and a budget of 600 checked candidates, since evasions cost more than
/// braking and are checked after it; DEU_Test needs more than 64, 600 bounds the worst cycle). The run ends when the goal is reached or its last window
/// closes; `max_duration_s` only bounds it.
const TEMPLATE: &str = r#"Scenario(
    name: "commonroad",
    seed: 1,
    stop: Stop(max_duration_s: 600.0),
    sensors: SensorSpec(object_range_m: 200.0, object_sigma_m: 0.05),
    rates: RateSpec(prediction_hz: 10.0, behavior_hz: 10.0, trajectory_hz: 10.0),
    latency: LatencySpec(prediction_ms: 10.0, behavior_ms: 10.0, trajectory_ms: 20.0),
    planner: FrenetPlannerConfig(
        max_jerk_mps3: 40.0,
        max_curvature_1pm: 0.35,
        lateral_offsets_m: [-3.5, -3.0, -2.5, -2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5],
        lateral_horizons_s: [2.0, 3.0, 4.0],
        max_checked: 600,
    ),
    clock: Sim,
    commonroad: Some(CommonRoadSpec(file: "")),
)"#;

/// The built-in CommonRoad scenario for `file` (vehicle type `vehicle_type`, planning problem
/// `problem` or the first).
///
/// # Errors
/// The template's own errors (none unless it was edited badly).
pub fn scenario_for(file: &Path, vehicle_type: u8, problem: Option<u64>) -> Result<LoadedScenario, Vec<ScenarioError>> {
    let mut loaded = super::parse(TEMPLATE, "<built-in commonroad scenario>", Path::new("."))?;
    let name = file.file_stem().map_or_else(|| "commonroad".to_owned(), |stem| stem.to_string_lossy().into_owned());
    loaded.scenario.name = name;
    loaded.scenario.commonroad =
        Some(CommonRoadSpec { file: file.display().to_string(), vehicle_type, planning_problem: problem });
    loaded.base_dir = PathBuf::from(".");
    let errors = check(&loaded, "", "<command line>");
    if errors.is_empty() { Ok(loaded) } else { Err(errors) }
}

/// The checks a CommonRoad part needs beyond its types: a known vehicle type.
pub(super) fn check(loaded: &LoadedScenario, text: &str, file: &str) -> Vec<ScenarioError> {
    let Some(spec) = &loaded.scenario.commonroad else { return Vec::new() };
    let mut errors = Vec::new();
    if spec.vehicle().is_none() {
        let (line, column) = super::position_of(text, "vehicle_type");
        errors.push(ScenarioError {
            file: file.to_owned(),
            line,
            column,
            message: format!("commonroad.vehicle_type: {} is not 1, 2 or 3", spec.vehicle_type),
        });
    }
    errors
}
