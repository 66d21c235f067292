//! Scenario files (RON): the documented format (see `scenarios/README.md`), loading with errors
//! that name the file, line and column, and the checks that need more than one field.
//!
//! Numbers with constraints use the validated types of [`common::checked`], so the RON parser
//! reports a negative rate or a NaN at its position. Paths are relative to the scenario file.

use common::checked::{NonNegative, Positive};
use common::maps::Landmark;
use common::road_geometry::RoadGeometry;
use serde::{Deserialize, Serialize};
pub use sim::spec::{
    ControllerSpec, EgoDriver, EgoMotion, EgoSpec, Event, IdmSpec, MobilSpec, SensorSpec, TrafficSpec,
};
use std::path::{Path, PathBuf};

pub mod commonroad;
pub mod explore;
pub mod intersection;
pub mod parking;

/// A complete scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name shown in reports.
    pub name: String,
    /// Seed of every random number in the run.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// When the run ends.
    pub stop: Stop,
    /// The road (parking and intersection runs do not drive on it and may leave it out).
    #[serde(default = "crate::scenario::parking::unused_road")]
    pub road: RoadSpec,
    /// Landmarks for localization.
    #[serde(default)]
    pub landmarks: LandmarkSpec,
    /// The ego vehicle.
    #[serde(default)]
    pub ego: EgoSpec,
    /// Other vehicles.
    #[serde(default)]
    pub traffic: TrafficSpec,
    /// Sensor noise and ranges.
    #[serde(default)]
    pub sensors: SensorSpec,
    /// Stage rates.
    #[serde(default)]
    pub rates: RateSpec,
    /// Modelled compute latency per stage (simulated clock).
    #[serde(default)]
    pub latency: LatencySpec,
    /// Simulated or wall clock.
    #[serde(default)]
    pub clock: ClockMode,
    /// Behavior's cost weights.
    #[serde(default)]
    pub behavior: BehaviorSpec,
    /// The Frenet planner's own configuration (highway and CommonRoad runs): its limits, gaps,
    /// lattice and weights, validated by the planner itself. The speed limit is the road's and
    /// the vehicle size the ego's; the scenario check rejects a `planner` that sets them.
    #[serde(default)]
    pub planner: trajectory::frenet_planner::FrenetPlannerConfig,
    /// A parking run instead of a highway run (see `parking.rs`); `None` for the highway.
    #[serde(default)]
    pub parking: Option<crate::scenario::parking::ParkingSpec>,
    /// A discovery run (a maze or a street network found on the way, see `explore.rs`) instead
    /// of a highway run; `None` for the highway.
    #[serde(default)]
    pub explore: Option<crate::scenario::explore::ExploreSpec>,
    /// An intersection run instead of a highway run (see `intersection.rs`); `None` for the highway.
    #[serde(default)]
    pub intersection: Option<sim::intersection::IntersectionSpec>,
    /// A CommonRoad planning problem instead of a highway run (see `commonroad.rs`).
    #[serde(default)]
    pub commonroad: Option<crate::scenario::commonroad::CommonRoadSpec>,
}

fn default_seed() -> u64 {
    1
}

/// When the run ends: after a simulated duration or after the ego drove a number of laps (or,
/// on an open road, the road's length that many times); whichever `max_duration_s` allows.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stop {
    /// Laps of the road to drive (fractions allowed); `None` runs for `max_duration_s`.
    #[serde(default)]
    pub laps: Option<Positive>,
    /// Upper bound on simulated time, seconds.
    pub max_duration_s: Positive,
}

/// The road: reference line, lanes and speed limit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadSpec {
    /// Where the reference line comes from.
    pub reference: Reference,
    /// Number of lanes (1 to 8).
    pub lanes: LaneCount,
    /// Lane width, metres.
    #[serde(default = "default_lane_width")]
    pub lane_width_m: Positive,
    /// Speed limit, m/s (22.352 m/s is 50 mph).
    pub speed_limit_mps: Positive,
}

fn default_lane_width() -> Positive {
    Positive::new(4.0).expect("4 is positive")
}

/// A lane count between 1 and 8.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(transparent)]
pub struct LaneCount(usize);

impl LaneCount {
    /// A count, or `None` outside 1 to 8.
    #[must_use]
    pub fn new(count: usize) -> Option<Self> {
        (1..=8).contains(&count).then_some(Self(count))
    }

    /// The count.
    #[must_use]
    pub fn get(self) -> usize {
        self.0
    }
}

impl<'de> Deserialize<'de> for LaneCount {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let count = usize::deserialize(deserializer)?;
        if (1..=8).contains(&count) {
            Ok(Self(count))
        } else {
            Err(serde::de::Error::custom(format!("expected 1 to 8 lanes, found {count}")))
        }
    }
}

/// The road's reference line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Reference {
    /// Straight and arc segments written inline.
    Segments(RoadGeometry),
    /// A waypoint file in the Udacity `highway_map.csv` format, relative to the scenario file.
    Waypoints {
        /// Path of the waypoint file.
        file: String,
        /// Loop length, metres, for a closed loop (6945.554 for the Udacity map); `None` is open.
        loop_length_m: Option<Positive>,
    },
}

/// Landmarks for localization.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub enum LandmarkSpec {
    /// No landmarks (localization reports degraded health).
    None,
    /// Generated on both sides of the road, deterministic for the seed.
    Generated {
        /// Mean spacing along the road, metres.
        spacing_m: Positive,
        /// Distance beyond the road's edges, metres.
        offset_m: NonNegative,
    },
    /// Written inline.
    Inline(Vec<Landmark>),
    /// A file in the Udacity `map_data.txt` format, relative to the scenario file.
    File(String),
    /// The default: generated every 25 m, 5 m beyond the edges.
    #[default]
    Default,
}

/// The behavior layer's settings a scenario may change.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BehaviorSpec {
    /// The cruise weights of the cost functions, one per `behavior::cost_terms::CostTerms` term
    /// (each checked on parsing; a missing one keeps its cruise weight); the approaching-goal and
    /// degraded-input sets are derived from them as `behavior::config::WeightSets::from_cruise`
    /// does.
    pub weights: behavior::cost_terms::CostTerms<NonNegative>,
}

/// Stage rates, Hz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RateSpec {
    /// Localization.
    pub localization_hz: Positive,
    /// Prediction.
    pub prediction_hz: Positive,
    /// Behavior.
    pub behavior_hz: Positive,
    /// Trajectory.
    pub trajectory_hz: Positive,
}

impl Default for RateSpec {
    fn default() -> Self {
        let hz = |v| Positive::new(v).expect("positive");
        Self { localization_hz: hz(10.0), prediction_hz: hz(10.0), behavior_hz: hz(2.0), trajectory_hz: hz(10.0) }
    }
}

/// Modelled compute latency per stage on the simulated clock, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LatencySpec {
    /// Localization.
    pub localization_ms: NonNegative,
    /// Prediction.
    pub prediction_ms: NonNegative,
    /// Behavior.
    pub behavior_ms: NonNegative,
    /// Trajectory.
    pub trajectory_ms: NonNegative,
}

impl Default for LatencySpec {
    fn default() -> Self {
        let ms = |v| NonNegative::new(v).expect("non-negative");
        Self { localization_ms: ms(20.0), prediction_ms: ms(20.0), behavior_ms: ms(20.0), trajectory_ms: ms(20.0) }
    }
}

/// Which clock drives the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ClockMode {
    /// Virtual time, as fast as the machine allows, deterministic.
    #[default]
    Sim,
    /// Real time, threads sleeping to their rates.
    Wall,
}

/// A problem with a scenario, located in its file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}:{column}: {message}")]
pub struct ScenarioError {
    /// The scenario file.
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// What is wrong.
    pub message: String,
}

/// A scenario together with where it came from (for resolving relative paths).
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedScenario {
    /// The parsed scenario.
    pub scenario: Scenario,
    /// The folder relative paths are resolved against.
    pub base_dir: PathBuf,
}

impl LoadedScenario {
    /// Resolves a path written in the scenario.
    #[must_use]
    pub fn resolve(&self, relative: &str) -> PathBuf {
        self.base_dir.join(relative)
    }
}

/// Most errors one parse reports before it gives up.
const MAX_ERRORS: usize = 50;

/// Parses and checks scenario text; `file` names it in errors, `base_dir` resolves its paths.
///
/// Every bad value is reported, not only the first: a value the checked numbers reject is
/// replaced by a neutral one (`1` or `1.0`) and parsing goes on. Any other error (a syntax error,
/// an unknown or missing field) ends the parse, after the bad values found before it. Checks
/// across fields run only when every value parsed, since a neutral stand-in could trip them.
pub fn parse(text: &str, file: &str, base_dir: &Path) -> Result<LoadedScenario, Vec<ScenarioError>> {
    let mut errors = Vec::new();
    let mut current = text.to_owned();
    loop {
        match ron::Options::default().from_str::<Scenario>(&current) {
            Ok(scenario) => {
                if !errors.is_empty() {
                    return Err(errors);
                }
                let loaded = LoadedScenario { scenario, base_dir: base_dir.to_path_buf() };
                let errors = check(&loaded, text, file);
                return if errors.is_empty() { Ok(loaded) } else { Err(errors) };
            }
            Err(error) => {
                errors.push(ScenarioError {
                    file: file.to_owned(),
                    line: error.span.start.line,
                    column: error.span.start.col,
                    message: error.code.to_string(),
                });
                let repaired = match error.code {
                    ron::Error::Message(_) if errors.len() < MAX_ERRORS => {
                        replace_value(&current, error.span.start.line, error.span.start.col)
                    }
                    _ => None,
                };
                match repaired {
                    Some(next) => current = next,
                    None => return Err(errors),
                }
            }
        }
    }
}

/// `text` with the number literal that starts at `line`:`column` (1-based) replaced by a neutral
/// value, or `None` when there is no number there.
fn replace_value(text: &str, line: usize, column: usize) -> Option<String> {
    let line_start: usize = text.split_inclusive('\n').take(line.checked_sub(1)?).map(str::len).sum();
    let start = line_start + text[line_start..].char_indices().nth(column.checked_sub(1)?)?.0;
    let token_len = text[start..]
        .find(|c: char| !(c.is_ascii_alphanumeric() || matches!(c, '-' | '+' | '.' | '_')))
        .unwrap_or(text.len() - start);
    let token = &text[start..start + token_len];
    let is_number = token.starts_with(|c: char| c.is_ascii_digit() || matches!(c, '-' | '+' | '.'))
        || matches!(token, "NaN" | "inf");
    if token.is_empty() || !is_number {
        return None;
    }
    let integer = token.chars().all(|c| c.is_ascii_digit() || c == '-' || c == '+');
    let neutral = if integer { "1" } else { "1.0" };
    Some(format!("{}{neutral}{}", &text[..start], &text[start + token_len..]))
}

/// Loads a scenario file.
pub fn load(path: &Path) -> Result<LoadedScenario, Vec<ScenarioError>> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| {
        vec![ScenarioError { file: file.clone(), line: 1, column: 1, message: format!("cannot read: {e}") }]
    })?;
    let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parse(&text, &file, &base_dir)
}

/// The line and column of the first occurrence of `needle` in `text` (1-based), or (1, 1).
pub(crate) fn position_of(text: &str, needle: &str) -> (usize, usize) {
    text.find(needle).map_or((1, 1), |offset| line_column(text, offset))
}

/// The 1-based line and column of byte `offset` in `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// Checks that need more than one field or the file system; each error is located at the field.
fn check(loaded: &LoadedScenario, text: &str, file: &str) -> Vec<ScenarioError> {
    let scenario = &loaded.scenario;
    let mut errors = Vec::new();
    let mut error_at = |needle: &str, message: String| {
        let (line, column) = position_of(text, needle);
        errors.push(ScenarioError { file: file.to_owned(), line, column, message });
    };
    let lanes = scenario.road.lanes.get();
    if scenario.ego.start_lane >= lanes {
        error_at(
            "start_lane",
            format!("start_lane {} does not exist: the road has {lanes} lanes", scenario.ego.start_lane),
        );
    }
    if let Reference::Segments(geometry) = &scenario.road.reference {
        use common::road_geometry::Segment;
        if !geometry.start.is_finite() {
            error_at("start", "the road's start pose must be finite (x_m, y_m, heading_rad)".into());
        }
        for (index, segment) in geometry.segments.iter().enumerate() {
            let finite = match *segment {
                Segment::Straight { length_m } => length_m.is_finite(),
                Segment::Arc { radius_m, turn_deg } => radius_m.is_finite() && turn_deg.is_finite(),
                Segment::Clothoid { length_m, start_curvature_1pm, end_curvature_1pm } => {
                    length_m.is_finite() && start_curvature_1pm.is_finite() && end_curvature_1pm.is_finite()
                }
            };
            if !finite {
                error_at("segments", format!("road segment {index} has a value that is not finite"));
            }
        }
    }
    if scenario.traffic.speed_min_mps > scenario.traffic.speed_max_mps {
        error_at("speed_min_mps", "traffic speed_min_mps exceeds speed_max_mps".into());
    }
    if let Reference::Waypoints { file: waypoints, .. } = &scenario.road.reference
        && !loaded.resolve(waypoints).is_file()
    {
        error_at(waypoints, format!("waypoint file {} does not exist", loaded.resolve(waypoints).display()));
    }
    if let LandmarkSpec::File(landmarks) = &scenario.landmarks
        && !loaded.resolve(landmarks).is_file()
    {
        error_at(landmarks, format!("landmark file {} does not exist", loaded.resolve(landmarks).display()));
    }
    for event in &scenario.traffic.events {
        let (name, lane) = match event {
            Event::StoppedVehicle { lane, .. } => ("StoppedVehicle", *lane),
            Event::SlowTruck { lane, .. } => ("SlowTruck", *lane),
            Event::CutIn { .. } | Event::HardBrake { .. } | Event::Kidnap { .. } => continue,
        };
        if lane >= lanes {
            error_at(name, format!("{name} lane {lane} does not exist: the road has {lanes} lanes"));
        }
    }
    let lane_follow = matches!(scenario.ego.driver, EgoDriver::LaneFollow { .. });
    if lane_follow && (scenario.traffic.vehicles > 0 || scenario.traffic.events.iter().any(|e| e.is_traffic())) {
        error_at("LaneFollow", "the LaneFollow driver ignores traffic: the scenario must have none".into());
    }
    if !lane_follow && scenario.traffic.events.iter().any(|e| matches!(e, Event::Kidnap { .. })) {
        error_at("Kidnap", "Kidnap needs ego driver LaneFollow (a plan would carry the ego back)".into());
    }
    if let Some((start, end)) = scenario.sensors.gps_outage_s
        && start > end
    {
        error_at("gps_outage_s", "gps_outage_s starts after it ends".into());
    }
    errors.extend(crate::scenario::parking::check(loaded, text, file));
    errors.extend(crate::scenario::explore::check(loaded, text, file));
    errors.extend(check_bicycle(loaded, text, file));
    errors.extend(check_planner(loaded, text, file));
    errors.extend(crate::scenario::intersection::check(loaded, text, file));
    errors.extend(crate::scenario::commonroad::check(loaded, text, file));
    errors
}

/// The `planner` section: the planner's own validation, located at the offending field, and the
/// fields other sections own (the road's speed limit, the ego's size, and a bicycle ego's stitch
/// tolerance) left at their defaults, since the stack sets them.
fn check_planner(loaded: &LoadedScenario, text: &str, file: &str) -> Vec<ScenarioError> {
    let planner = &loaded.scenario.planner;
    let section = text.find("planner:").unwrap_or(0);
    let mut errors = Vec::new();
    let mut error_at = |field: &str, message: String| {
        let offset = text[section..].find(field).map_or(section, |found| section + found);
        let (line, column) = line_column(text, offset);
        errors.push(ScenarioError { file: file.to_owned(), line, column, message });
    };
    if let Err(trajectory::frenet_planner::ConfigError { field, problem }) = planner.validate() {
        error_at(field.split(['/', '.']).next().unwrap_or(field), format!("planner {field} {problem}"));
    }
    let defaults = trajectory::frenet_planner::FrenetPlannerConfig::default();
    let bicycle = loaded.scenario.ego.motion.replan_error_m().is_some();
    for (field, value, default, owner) in [
        ("speed_limit_mps", planner.speed_limit_mps, defaults.speed_limit_mps, Some("road.speed_limit_mps")),
        ("ego_length_m", planner.ego_length_m, defaults.ego_length_m, Some("ego.length_m")),
        ("ego_width_m", planner.ego_width_m, defaults.ego_width_m, Some("ego.width_m")),
        (
            "stitch_tolerance_m",
            planner.stitch_tolerance_m,
            defaults.stitch_tolerance_m,
            bicycle.then_some("ego.motion"),
        ),
    ] {
        if let Some(owner) = owner
            && value.to_bits() != default.to_bits()
        {
            error_at(field, format!("planner {field} is set by {owner}; leave it out of the planner section"));
        }
    }
    errors
}

/// Checks of the `motion` option that need other fields; each error is located at the field.
fn check_bicycle(loaded: &LoadedScenario, text: &str, file: &str) -> Vec<ScenarioError> {
    let ego = &loaded.scenario.ego;
    let mut errors = Vec::new();
    let Some((params, config)) = ego.motion.bicycle() else { return errors };
    let mut error_at = |needle: &str, message: String| {
        let (line, column) = position_of(text, needle);
        errors.push(ScenarioError { file: file.to_owned(), line, column, message });
    };
    if ego.driver != EgoDriver::Planner {
        error_at("Bicycle", "motion Bicycle needs ego driver Planner (LaneFollow places the ego itself)".into());
    }
    let grid_section = if loaded.scenario.parking.is_some() {
        Some("parking")
    } else if loaded.scenario.explore.is_some() {
        Some("explore")
    } else {
        None
    };
    if let Some(section) = grid_section {
        // A grid run's car is its section's: the wheelbase and the steering lock are set there.
        let defaults = trajectory::tracking::BicycleParams::default();
        for (field, value, default) in [
            ("wheelbase_m", params.wheelbase_m, defaults.wheelbase_m),
            ("max_steer_rad", params.max_steer_rad, defaults.max_steer_rad),
        ] {
            if value.to_bits() != default.to_bits() {
                error_at(field, format!("motion Bicycle {field} is set by {section}.{field}; leave it out of motion"));
            }
        }
    }
    if let Err(trajectory::tracking::TrackingConfigError { field, problem }) =
        params.validate().and_then(|()| config.validate())
    {
        error_at(field, format!("Bicycle {field} {problem}"));
    }
    errors
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"Scenario(
    name: "test",
    stop: Stop(laps: Some(1.0), max_duration_s: 100.0),
    road: RoadSpec(
        reference: Segments(RoadGeometry(
            start: Pose2(x_m: 0.0, y_m: 0.0, heading_rad: 0.0),
            segments: [Straight(length_m: 500.0)],
            closed: false,
        )),
        lanes: 3,
        speed_limit_mps: 22.0,
    ),
)"#;

    fn errors(text: &str) -> Vec<String> {
        match parse(text, "s.ron", Path::new(".")) {
            Ok(_) => Vec::new(),
            Err(errors) => errors.iter().map(ToString::to_string).collect(),
        }
    }

    #[test]
    fn minimal_scenario_parses_with_defaults() {
        let loaded = parse(MINIMAL, "s.ron", Path::new(".")).unwrap();
        assert_eq!(loaded.scenario.seed, 1);
        assert_eq!(loaded.scenario.rates.behavior_hz.get(), 2.0);
        assert_eq!(loaded.scenario.road.lane_width_m.get(), 4.0);
    }

    #[test]
    fn bad_values_are_located() {
        let negative_rate =
            MINIMAL.replace("name: \"test\",", "name: \"test\",\n    rates: RateSpec(behavior_hz: -1.0),");
        let found = errors(&negative_rate);
        assert_eq!(found.len(), 1);
        assert!(found[0].starts_with("s.ron:3:"), "{found:?}");
        assert!(found[0].contains("expected a positive finite number, found -1"), "{found:?}");
        let zero_lanes = MINIMAL.replace("lanes: 3", "lanes: 0");
        assert!(errors(&zero_lanes)[0].contains("expected 1 to 8 lanes, found 0"));
        let nan = MINIMAL.replace("speed_limit_mps: 22.0", "speed_limit_mps: NaN");
        assert!(errors(&nan)[0].contains("found NaN"), "{:?}", errors(&nan));
        let unknown = MINIMAL.replace("name: \"test\",", "name: \"test\", colour: 3,");
        assert!(errors(&unknown)[0].contains("colour"), "{:?}", errors(&unknown));
        let missing_file = MINIMAL.replace(
            "Segments(RoadGeometry(\n            start: Pose2(x_m: 0.0, y_m: 0.0, heading_rad: 0.0),\n            segments: [Straight(length_m: 500.0)],\n            closed: false,\n        ))",
            "Waypoints(file: \"no/such/map.csv\", loop_length_m: None)",
        );
        let found = errors(&missing_file);
        assert!(found[0].starts_with("s.ron:5:") && found[0].contains("does not exist"), "{found:?}");
        let bad_lane = MINIMAL.replace("name: \"test\",", "name: \"test\",\n    ego: EgoSpec(start_lane: 3),");
        assert!(errors(&bad_lane)[0].contains("start_lane 3 does not exist"));
        let bad_event = MINIMAL.replace(
            "name: \"test\",",
            "name: \"test\",\n    ego: EgoSpec(start_lane: 0),\n    traffic: TrafficSpec(events: [SlowTruck(s_m: 10.0, lane: 5, speed_mps: 8.0)]),",
        );
        let found = errors(&bad_event);
        assert_eq!(found.len(), 1, "{found:?}");
        assert!(found[0].starts_with("s.ron:4:") && found[0].contains("SlowTruck lane 5 does not exist"), "{found:?}");
    }

    #[test]
    fn behavior_weights_and_planner_limits_are_scenario_fields() {
        let defaults = parse(MINIMAL, "s.ron", Path::new(".")).unwrap().scenario;
        assert_eq!(defaults.behavior.weights.weights(), behavior::config::Weights::cruise());
        assert_eq!(defaults.planner, trajectory::frenet_planner::FrenetPlannerConfig::default());
        let text = MINIMAL.replace(
            "name: \"test\",",
            "name: \"test\",\n    behavior: BehaviorSpec(weights: CostTerms(lane_change: 300.0)),\n    planner: FrenetPlannerConfig(max_jerk_mps3: 6.0, min_stationary_gap_m: 12.0, max_checked: 80),",
        );
        let scenario = parse(&text, "s.ron", Path::new(".")).unwrap().scenario;
        assert_eq!(scenario.behavior.weights.lane_change.get(), 300.0);
        assert_eq!(
            scenario.behavior.weights.collision,
            behavior::cost_terms::CostTerms::<NonNegative>::default().collision
        );
        let defaults = trajectory::frenet_planner::FrenetPlannerConfig::default();
        assert_eq!(scenario.planner.max_jerk_mps3, 6.0);
        assert_eq!(scenario.planner.min_stationary_gap_m, 12.0);
        assert_eq!(scenario.planner.max_checked, 80);
        assert_eq!(scenario.planner.max_accel_mps2, defaults.max_accel_mps2);
        assert_eq!(scenario.planner.weights, defaults.weights);
        let bad = MINIMAL
            .replace("name: \"test\",", "name: \"test\",\n    behavior: BehaviorSpec(weights: CostTerms(jerk: -1.0)),");
        let found = errors(&bad);
        assert_eq!(found.len(), 1, "{found:?}");
        assert!(
            found[0].starts_with("s.ron:3:") && found[0].contains("expected a finite number >= 0, found -1"),
            "{found:?}"
        );
        let bad = MINIMAL.replace(
            "name: \"test\",",
            "name: \"test\",\n    planner: FrenetPlannerConfig(limit_safety_factor: 0.5, max_accel_mps2: inf),",
        );
        let found = errors(&bad);
        assert_eq!(found.len(), 1, "{found:?}");
        assert!(
            found[0].starts_with("s.ron:3:60:")
                && found[0].contains("planner max_accel_mps2 must be positive and finite, got inf"),
            "{found:?}"
        );
    }

    #[test]
    fn planner_fields_are_the_planners_and_other_sections_own_theirs() {
        let with = |planner: &str| {
            errors(&MINIMAL.replace("name: \"test\",", &format!("name: \"test\",\n    planner: {planner},")))
        };
        let unknown = with("FrenetPlannerConfig(colour: 1)");
        assert_eq!(unknown.len(), 1, "{unknown:?}");
        assert!(unknown[0].starts_with("s.ron:3:") && unknown[0].contains("colour"), "{unknown:?}");
        let owned = with("(\n        speed_limit_mps: 30.0,\n        ego_width_m: 2.5,\n    )");
        assert_eq!(owned.len(), 2, "{owned:?}");
        assert!(owned[0].starts_with("s.ron:4:") && owned[0].contains("set by road.speed_limit_mps"), "{owned:?}");
        assert!(owned[1].starts_with("s.ron:5:") && owned[1].contains("set by ego.width_m"), "{owned:?}");
        let lattice = with("(lateral_offsets_m: [])");
        assert_eq!(lattice.len(), 1, "{lattice:?}");
        assert!(lattice[0].contains("planner lateral_offsets_m must not be empty"), "{lattice:?}");
        let old_name = with("PlannerSpec(max_jerk_mps3: 6.0)");
        assert_eq!(old_name.len(), 1, "{old_name:?}");
        assert!(old_name[0].starts_with("s.ron:3:") && old_name[0].contains("PlannerSpec"), "{old_name:?}");
    }

    #[test]
    fn every_bad_value_is_reported_in_one_parse() {
        let text = MINIMAL
            .replace("name: \"test\",", "name: \"test\",\n    rates: RateSpec(behavior_hz: -1.0, prediction_hz: NaN),")
            .replace("lanes: 3", "lanes: 0")
            .replace("speed_limit_mps: 22.0", "speed_limit_mps: -22");
        let found = errors(&text);
        assert_eq!(found.len(), 4, "{found:?}");
        assert!(found[0].starts_with("s.ron:3:") && found[0].contains("found -1"), "{found:?}");
        assert!(found[1].starts_with("s.ron:3:") && found[1].contains("found NaN"), "{found:?}");
        assert!(found[2].contains("expected 1 to 8 lanes, found 0"), "{found:?}");
        assert!(found[3].contains("found -22"), "{found:?}");
        // A syntax error ends the list, after the bad values before it.
        let broken = text.replace("speed_limit_mps: -22", "speed_limit_mps: -22 ]");
        let found = errors(&broken);
        assert_eq!(found.len(), 5, "{found:?}");
        assert!(found[4].starts_with("s.ron:12:") && found[4].contains("Expected comma"), "{found:?}");
    }
}

#[cfg(test)]
mod shipped {
    use super::*;

    #[test]
    fn kidnapping_needs_the_lane_follow_driver_and_no_traffic() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let text = std::fs::read_to_string(dir.join("kidnapped.ron")).unwrap();
        let errors = |text: &str| match parse(text, "k.ron", &dir) {
            Ok(_) => Vec::new(),
            Err(errors) => errors.iter().map(ToString::to_string).collect::<Vec<_>>(),
        };
        assert!(errors(&text).is_empty(), "{:?}", errors(&text));
        let planner = text.replace("driver: LaneFollow(speed_mps: 15.0)", "driver: Planner");
        let found = errors(&planner);
        assert!(found.len() == 1 && found[0].contains("Kidnap needs ego driver LaneFollow"), "{found:?}");
        let traffic = text.replace("vehicles: 0,", "vehicles: 5,");
        let found = errors(&traffic);
        assert!(found.len() == 1 && found[0].contains("LaneFollow driver ignores traffic"), "{found:?}");
    }

    #[test]
    fn every_shipped_scenario_validates() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let mut count = 0;
        for entry in std::fs::read_dir(&dir).unwrap().flatten() {
            let path = entry.path();
            if path.extension().is_some_and(|e| e == "ron") {
                if let Err(errors) = load(&path) {
                    let needs_data = errors.iter().all(|e| e.message.contains("shared/data"));
                    assert!(needs_data && common::testdata::data_path("").is_none(), "{errors:#?}");
                }
                count += 1;
            }
        }
        assert!(count >= 2, "found {count} scenarios in {}", dir.display());
    }
}
