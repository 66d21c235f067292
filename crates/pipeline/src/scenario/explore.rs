//! Discovery runs ("a map that is discovered on the way"): the scenario's `explore` section
//! ([`ExploreSpec`]), the map it generates (a maze unknown at the start, or a street network
//! known without its road block), the checks that locate a bad layout, start or goal in the
//! scenario text, and the world it builds.
//!
//! The world is `sim::explore` ([`world_of`] builds it), the stages `runtime::stages::explore`,
//! the kind of run `runtime::explore`. Poses are rear-axle poses, as in a parking run.

use crate::scenario::{LoadedScenario, ScenarioError, position_of};
use common::checked::{NonNegative, Positive};
use serde::{Deserialize, Serialize};
use sim::explore::layout::{BuiltMap, MazeLayout, StreetLayout};
use trajectory::collision::CollisionChecker;
use trajectory::hybrid_astar::VehicleConfig;

/// A discovery run: drive from the map's start to its goal, seeing the map only through the
/// range scanner (and, for a street network, the known streets).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExploreSpec {
    /// The map.
    pub map: ExploreMap,
    /// Seed of a generated maze; `None` draws it from the run's seed (another maze per seed).
    #[serde(default)]
    pub layout_seed: Option<u64>,
    /// The goal counts as reached with the rear axle this close to it, metres.
    #[serde(default = "default_goal_tolerance_m")]
    pub goal_tolerance_m: Positive,
    /// Cruise speed along the path (in either direction), m/s.
    #[serde(default = "default_speed_mps")]
    pub speed_mps: Positive,
    /// Acceleration and deceleration of the speed profile, m/s^2.
    #[serde(default = "default_accel_mps2")]
    pub accel_mps2: Positive,
    /// Standstill at every change of driving direction, seconds.
    #[serde(default = "default_switch_pause_s")]
    pub switch_pause_s: NonNegative,
    /// Distance between the axles, metres (length and width are the ego's).
    #[serde(default = "default_wheelbase_m")]
    pub wheelbase_m: Positive,
    /// Rear axle to rear bumper, metres.
    #[serde(default = "default_rear_overhang_m")]
    pub rear_overhang_m: NonNegative,
    /// Largest steering angle of the front wheels, radians.
    #[serde(default = "default_max_steer_rad")]
    pub max_steer_rad: Positive,
    /// Hybrid A* gives up on one plan after this many expansions.
    #[serde(default = "default_max_expansions")]
    pub max_expansions: usize,
    /// The range scanner that discovers the map (it fires with every localization input).
    pub scanner: sim::scanner::ScannerSpec,
    /// How the planner treats cells nobody has seen.
    #[serde(default)]
    pub unknown: UnknownSpec,
    /// Landmark posts are moved by up to this much per axis (drawn from the run's seed), metres.
    #[serde(default = "default_landmark_jitter_m")]
    pub landmark_jitter_m: NonNegative,
    /// When the planner replans.
    #[serde(default)]
    pub replan: ReplanSpec,
}

/// The map of a discovery run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ExploreMap {
    /// A grid maze, unknown at the start.
    Maze(MazeLayout),
    /// A street network, known at the start but for its road block.
    Streets(StreetLayout),
}

/// Cells nobody has seen, as the planner sees them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum UnknownSpec {
    /// Free to plan through, each metre over them costing `cost_factor` metres (>= 1).
    Optimistic {
        /// Cost of a metre over unknown cells, in metres of known free space.
        cost_factor: f64,
    },
    /// Blocked until seen free.
    Pessimistic,
}

impl Default for UnknownSpec {
    fn default() -> Self {
        Self::Optimistic { cost_factor: 1.5 }
    }
}

/// When the planner replans (besides the first plan and a failed one).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplanSpec {
    /// Replan when the estimate is farther than this from the plan's point for now, metres.
    #[serde(default = "default_deviation_m")]
    pub deviation_m: Positive,
    /// Replan when the way to the goal over the map as now known is this much cheaper than the
    /// rest of the plan, metres ...
    #[serde(default = "default_cheaper_by_m")]
    pub cheaper_by_m: Positive,
    /// ... and at most this often, seconds.
    #[serde(default = "default_min_interval_s")]
    pub min_interval_s: NonNegative,
    /// Retry a failed plan after this long, seconds.
    #[serde(default = "default_retry_s")]
    pub retry_s: Positive,
}

impl Default for ReplanSpec {
    fn default() -> Self {
        Self {
            deviation_m: default_deviation_m(),
            cheaper_by_m: default_cheaper_by_m(),
            min_interval_s: default_min_interval_s(),
            retry_s: default_retry_s(),
        }
    }
}

fn positive(value: f64) -> Positive {
    Positive::new(value).expect("a positive default")
}
fn non_negative(value: f64) -> NonNegative {
    NonNegative::new(value).expect("a non-negative default")
}
fn default_goal_tolerance_m() -> Positive {
    positive(1.5)
}
fn default_speed_mps() -> Positive {
    positive(2.0)
}
fn default_accel_mps2() -> Positive {
    positive(0.5)
}
fn default_switch_pause_s() -> NonNegative {
    non_negative(0.5)
}
fn default_wheelbase_m() -> Positive {
    positive(3.0)
}
fn default_rear_overhang_m() -> NonNegative {
    non_negative(1.0)
}
fn default_max_steer_rad() -> Positive {
    positive(0.6)
}
fn default_max_expansions() -> usize {
    200_000
}
fn default_landmark_jitter_m() -> NonNegative {
    non_negative(0.3)
}
fn default_deviation_m() -> Positive {
    positive(0.5)
}
fn default_cheaper_by_m() -> Positive {
    positive(5.0)
}
fn default_min_interval_s() -> NonNegative {
    non_negative(1.0)
}
fn default_retry_s() -> Positive {
    positive(0.5)
}

impl ExploreSpec {
    /// The vehicle the planner and the collision check use: the ego's length and width with this
    /// section's wheelbase, overhang and steering.
    #[must_use]
    pub fn vehicle(&self, length_m: f64, width_m: f64) -> VehicleConfig {
        VehicleConfig {
            wheelbase_m: self.wheelbase_m.get(),
            length_m,
            rear_overhang_m: self.rear_overhang_m.get(),
            width_m,
            max_steer_rad: self.max_steer_rad.get(),
        }
    }

    /// The map for a run with `seed`.
    pub fn build_map(&self, seed: u64) -> Result<BuiltMap, String> {
        match &self.map {
            ExploreMap::Maze(layout) => layout.build(self.layout_seed.unwrap_or(seed)),
            ExploreMap::Streets(layout) => layout.build(),
        }
    }
}

/// The scenario's explore section (an error for a scenario without one).
pub fn spec_of(loaded: &LoadedScenario) -> Result<&ExploreSpec, sim::WorldError> {
    loaded.scenario.explore.as_ref().ok_or_else(|| sim::WorldError::Road("the scenario has no explore section".into()))
}

/// The checks of an explore section, each located at the field it is about: the map builds, the
/// vehicle is sane, the car fits at the start and the goal is on free ground.
pub fn check(loaded: &LoadedScenario, text: &str, file: &str) -> Vec<ScenarioError> {
    let Some(spec) = &loaded.scenario.explore else { return Vec::new() };
    let mut errors = Vec::new();
    let mut error_at = |needle: &str, message: String| {
        let (line, column) = position_of(text, needle);
        errors.push(ScenarioError { file: file.to_owned(), line, column, message });
    };
    let kinds = [
        loaded.scenario.parking.is_some(),
        loaded.scenario.intersection.is_some(),
        loaded.scenario.commonroad.is_some(),
    ];
    if kinds.iter().any(|&other| other) {
        error_at("explore:", "a scenario has one kind of run: explore with parking, intersection or commonroad".into());
        return errors;
    }
    if let Err(error) = spec.scanner.validate() {
        error_at(error.field(), format!("scanner: {error}"));
    }
    let localization_hz = loaded.scenario.rates.localization_hz.get();
    if (spec.scanner.rate_hz - localization_hz).abs() > 1e-9 {
        error_at(
            "rate_hz",
            format!(
                "the scanner fires with the localization input: rate_hz must be the localization rate ({localization_hz} Hz), found {}",
                spec.scanner.rate_hz
            ),
        );
    }
    let map_needle = match spec.map {
        ExploreMap::Maze(_) => "Maze",
        ExploreMap::Streets(_) => "Streets",
    };
    let built = match spec.build_map(loaded.scenario.seed) {
        Ok(built) => built,
        Err(message) => {
            error_at(map_needle, format!("the map cannot be built: {message}"));
            return errors;
        }
    };
    if let UnknownSpec::Optimistic { cost_factor } = spec.unknown
        && !(cost_factor.is_finite() && cost_factor >= 1.0)
    {
        error_at("cost_factor", format!("cost_factor must be at least 1, found {cost_factor}"));
    }
    let ego = loaded.scenario.ego;
    if spec.rear_overhang_m.get() >= ego.length_m.get() {
        error_at("rear_overhang_m", "rear_overhang_m must be less than the ego's length_m".into());
        return errors;
    }
    if spec.max_steer_rad.get() >= 1.5 {
        error_at("max_steer_rad", "max_steer_rad must be below 1.5 rad".into());
    }
    let vehicle = spec.vehicle(ego.length_m.get(), ego.width_m.get());
    let checker = CollisionChecker::new(&built.truth, vehicle.footprint());
    if !checker.is_free(&built.start) {
        error_at(
            map_needle,
            format!(
                "the car does not fit at the map's start ({:.2}, {:.2}): make the corridors or streets wider",
                built.start.x_m, built.start.y_m
            ),
        );
    }
    let goal_free = built.truth.cell_of(built.goal).is_some_and(|(column, row)| !built.truth.is_occupied(column, row));
    if !goal_free {
        error_at(
            map_needle,
            format!("the map's goal ({:.2}, {:.2}) is not on free ground", built.goal.x, built.goal.y),
        );
    }
    errors
}

/// The discovery world of a scenario on the run's seed.
pub fn world_of(loaded: &LoadedScenario) -> Result<sim::explore::ExploreWorld, sim::WorldError> {
    let scenario = &loaded.scenario;
    let spec = spec_of(loaded)?;
    let built = spec.build_map(scenario.seed).map_err(|e| sim::WorldError::Road(format!("explore map: {e}")))?;
    sim::explore::ExploreWorld::new(sim::explore::ExploreSetup {
        map: built,
        vehicle: spec.vehicle(scenario.ego.length_m.get(), scenario.ego.width_m.get()),
        landmark_jitter_m: spec.landmark_jitter_m.get(),
        sensors: scenario.sensors,
        scanner: spec.scanner,
        seed: scenario.seed,
        bicycle: crate::scenario::parking::grid_bicycle(
            &scenario.ego.motion,
            spec.wheelbase_m.get(),
            spec.max_steer_rad.get(),
        ),
    })
    .map_err(|e| sim::WorldError::Road(format!("explore world: {e}")))
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    const MAZE: &str = r#"Scenario(
    name: "maze-test",
    stop: Stop(max_duration_s: 60.0),
    explore: Some(ExploreSpec(
        map: Maze(MazeLayout(cells_x: 3, cells_y: 3, corridor_m: 11.0, wall_m: 0.5, cell_size_m: 0.25)),
        scanner: ScannerSpec(),
    )),
)"#;

    fn errors(text: &str) -> Vec<String> {
        match crate::scenario::parse(text, "m.ron", Path::new(".")) {
            Ok(_) => Vec::new(),
            Err(errors) => errors.iter().map(ToString::to_string).collect(),
        }
    }

    #[test]
    fn a_valid_explore_section_parses_with_defaults_and_builds_its_world() {
        let loaded = crate::scenario::parse(MAZE, "m.ron", Path::new(".")).expect("valid");
        let spec = loaded.scenario.explore.as_ref().expect("an explore section");
        assert_eq!(spec.unknown, super::UnknownSpec::Optimistic { cost_factor: 1.5 });
        let world = super::world_of(&loaded).expect("a world");
        assert!(world.prior.is_none(), "a maze is unknown at the start");
        assert!(world.truth().is_occupied(0, 0));
    }

    #[test]
    fn bad_explore_sections_are_located_errors() {
        let cases = [
            (MAZE.replace("cells_x: 3", "cells_x: 1"), "the map cannot be built: cells_x must be 2 to 40", 5),
            (MAZE.replace("corridor_m: 11.0", "corridor_m: 1.5"), "the car does not fit at the map's start", 5),
            (MAZE.replace("ScannerSpec()", "ScannerSpec(rate_hz: 5.0)"), "rate_hz must be the localization rate", 6),
            (MAZE.replace("ScannerSpec()", "ScannerSpec(beams: 0)"), "scanner:", 6),
            (
                MAZE.replace(
                    "scanner: ScannerSpec(),",
                    "scanner: ScannerSpec(),\n        unknown: Optimistic(cost_factor: 0.5),",
                ),
                "cost_factor must be at least 1",
                7,
            ),
        ];
        for (text, expected, line) in cases {
            let found = errors(&text);
            assert!(
                found.iter().any(|e| e.contains(expected) && e.contains(&format!("m.ron:{line}:"))),
                "{expected} at line {line}: {found:?}"
            );
        }
        let with_wheelbase = MAZE.replace(
            "stop: Stop(max_duration_s: 60.0),",
            "stop: Stop(max_duration_s: 60.0),\n    ego: EgoSpec(motion: Bicycle(wheelbase_m: 2.5)),",
        );
        let found = errors(&with_wheelbase);
        assert!(found.iter().any(|e| e.contains("set by explore.wheelbase_m")), "{found:?}");
    }
}
