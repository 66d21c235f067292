//! Parking runs ("Hybrid A* into a slot"): the scenario's `parking` section ([`ParkingSpec`]),
//! the lot as an occupancy grid (generated or read from a CSV file), the checks that locate a bad
//! start, slot or lot file in the scenario text, and the report's parking section.
//!
//! The world is `sim::parking` ([`world_of`] builds it), the stages
//! `runtime::stages::parking`, the kind of run `runtime::parking`. Poses in a parking run are rear-axle poses (the Hybrid A* reference
//! point): the ego's pose, the plan, the odometry and the localization estimate all describe the
//! middle of the rear axle.

use crate::scenario::{LoadedScenario, ScenarioError};
use common::checked::{Finite, NonNegative, Positive};
use common::geometry::{Pose2, Vec2};
use common::maps::MapLine;
use common::maps::OccupancyGrid;
use serde::{Deserialize, Serialize};
use trajectory::collision::CollisionChecker;
use trajectory::hybrid_astar::VehicleConfig;

/// A parking run: drive from `start` into `slot` on the lot, forward and in reverse.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParkingSpec {
    /// The lot.
    pub lot: LotSpec,
    /// Start pose of the rear axle (map frame), metres and radians.
    pub start: Pose2,
    /// Pose of the rear axle in the slot, metres and radians.
    pub slot: Pose2,
    /// Largest final distance from the slot pose that counts as parked, metres.
    #[serde(default = "default_tolerance_m")]
    pub tolerance_m: Positive,
    /// Largest final heading error that counts as parked, radians.
    #[serde(default = "default_tolerance_rad")]
    pub tolerance_rad: Positive,
    /// Cruise speed along the path (in either direction), m/s.
    #[serde(default = "default_speed_mps")]
    pub speed_mps: Positive,
    /// Acceleration and deceleration of the speed profile (from and to a stop at every
    /// direction switch), m/s^2.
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
    /// Hybrid A* gives up (no path) after this many expansions.
    #[serde(default = "default_max_expansions")]
    pub max_expansions: usize,
    /// The planner replans when the ego is farther than this from its plan, metres.
    #[serde(default = "default_replan_deviation_m")]
    pub replan_deviation_m: Positive,
    /// Landmarks on a ring around the lot (jittered by the seed), for the particle filter.
    #[serde(default = "default_landmarks")]
    pub landmarks: usize,
}

fn positive(value: f64) -> Positive {
    Positive::new(value).expect("a positive default")
}
fn default_tolerance_m() -> Positive {
    positive(0.3)
}
fn default_tolerance_rad() -> Positive {
    positive(5f64.to_radians())
}
fn default_speed_mps() -> Positive {
    positive(1.5)
}
fn default_accel_mps2() -> Positive {
    positive(0.5)
}
fn default_switch_pause_s() -> NonNegative {
    NonNegative::new(0.5).expect("a non-negative default")
}
fn default_wheelbase_m() -> Positive {
    positive(3.0)
}
fn default_rear_overhang_m() -> NonNegative {
    NonNegative::new(1.0).expect("a non-negative default")
}
fn default_max_steer_rad() -> Positive {
    positive(0.6)
}
fn default_max_expansions() -> usize {
    100_000
}
fn default_replan_deviation_m() -> Positive {
    positive(0.5)
}
fn default_landmarks() -> usize {
    24
}
fn default_cell_size_m() -> Positive {
    positive(0.25)
}
fn zero() -> Finite {
    Finite::new(0.0).expect("0 is finite")
}

/// Where the lot comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum LotSpec {
    /// Two facing rows of perpendicular slots with parked cars, one aisle between them and one
    /// free slot in the lower row; the lot's lower-left corner is the map origin.
    Generated {
        /// Slots per row (1 to 50).
        #[serde(default = "default_slots_per_row")]
        slots_per_row: usize,
        /// The free slot of the lower row, counted from 0 at the west end.
        #[serde(default = "default_free_slot")]
        free_slot: usize,
        /// Slot pitch, metres.
        #[serde(default = "default_slot_width_m")]
        slot_width_m: Positive,
        /// Length of a parked car (slot depth), metres.
        #[serde(default = "default_car_length_m")]
        car_length_m: Positive,
        /// Width of a parked car, metres.
        #[serde(default = "default_car_width_m")]
        car_width_m: Positive,
        /// Width of the aisle between the rows, metres.
        #[serde(default = "default_aisle_width_m")]
        aisle_width_m: Positive,
        /// Free space west of the first slot, metres.
        #[serde(default = "default_west_margin_m")]
        west_margin_m: NonNegative,
        /// Free space east of the last slot, metres.
        #[serde(default = "default_east_margin_m")]
        east_margin_m: NonNegative,
        /// Cell size of the grid, metres.
        #[serde(default = "default_cell_size_m")]
        cell_size_m: Positive,
    },
    /// A CSV grid (`0` free, `1` occupied, line 1 is the lowest row), relative to the scenario.
    File {
        /// Path of the CSV file.
        path: String,
        /// Cell size, metres.
        #[serde(default = "default_cell_size_m")]
        cell_size_m: Positive,
        /// Map x of the grid's lower-left corner, metres.
        #[serde(default = "zero")]
        origin_x_m: Finite,
        /// Map y of the grid's lower-left corner, metres.
        #[serde(default = "zero")]
        origin_y_m: Finite,
    },
}

fn default_slots_per_row() -> usize {
    8
}
fn default_free_slot() -> usize {
    4
}
fn default_slot_width_m() -> Positive {
    positive(2.6)
}
fn default_car_length_m() -> Positive {
    positive(4.8)
}
fn default_car_width_m() -> Positive {
    positive(2.0)
}
fn default_aisle_width_m() -> Positive {
    positive(6.7)
}
fn default_west_margin_m() -> NonNegative {
    NonNegative::new(3.0).expect("a non-negative default")
}
fn default_east_margin_m() -> NonNegative {
    NonNegative::new(8.0).expect("a non-negative default")
}

/// Kerb-to-car clearance at the bottom and top of a generated lot, metres.
const LOT_EDGE_M: f64 = 0.5;

impl ParkingSpec {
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
}

/// The scenario's parking section (an error for a scenario without one).
pub fn spec_of(loaded: &LoadedScenario) -> Result<&ParkingSpec, sim::WorldError> {
    loaded.scenario.parking.as_ref().ok_or_else(|| sim::WorldError::Road("the scenario has no parking section".into()))
}

/// The parking world of a scenario: its lot (generated, or read from its file), the start and
/// the ego's geometry, on the run's seed.
pub fn world_of(loaded: &LoadedScenario) -> Result<sim::parking::ParkingWorld, sim::WorldError> {
    let scenario = &loaded.scenario;
    let spec = spec_of(loaded)?;
    let lot = build_lot(&spec.lot, loaded).map_err(|e| sim::WorldError::Road(format!("parking lot: {e}")))?;
    sim::parking::ParkingWorld::new(sim::parking::ParkingSetup {
        lot,
        start: Pose2::new(spec.start.x_m, spec.start.y_m, spec.start.heading_rad),
        vehicle: spec.vehicle(scenario.ego.length_m.get(), scenario.ego.width_m.get()),
        landmarks: sim::parking::Landmarks::Ring(spec.landmarks),
        sensors: scenario.sensors,
        seed: scenario.seed,
        bicycle: grid_bicycle(&scenario.ego.motion, spec.wheelbase_m.get(), spec.max_steer_rad.get()),
    })
    .map_err(|e| sim::WorldError::Road(format!("ego bicycle: {e}")))
}

/// The bicycle of a grid run (parking, explore) from the scenario's `ego.motion`: its actuator
/// limits and gains with the section's wheelbase and steering lock (the section owns those;
/// the scenario check rejects `motion` values for them). `None` follows the plan's points.
#[must_use]
pub fn grid_bicycle(
    motion: &sim::spec::EgoMotion,
    wheelbase_m: f64,
    max_steer_rad: f64,
) -> Option<(trajectory::tracking::BicycleParams, trajectory::tracking::StanleyConfig)> {
    let (params, config) = motion.bicycle()?;
    Some((trajectory::tracking::BicycleParams { wheelbase_m, max_steer_rad, ..params }, config))
}

/// Builds the lot grid; `loaded` resolves a CSV path.
pub fn build_lot(lot: &LotSpec, loaded: &LoadedScenario) -> Result<OccupancyGrid, String> {
    match lot {
        LotSpec::File { path, cell_size_m, origin_x_m, origin_y_m } => {
            let origin = Vec2::new(origin_x_m.get(), origin_y_m.get());
            OccupancyGrid::load_csv(&loaded.resolve(path), cell_size_m.get(), origin).map_err(|e| e.to_string())
        }
        LotSpec::Generated {
            slots_per_row,
            free_slot,
            slot_width_m,
            car_length_m,
            car_width_m,
            aisle_width_m,
            west_margin_m,
            east_margin_m,
            cell_size_m,
        } => {
            if !(1..=50).contains(slots_per_row) {
                return Err(format!("slots_per_row must be 1 to 50, found {slots_per_row}"));
            }
            if free_slot >= slots_per_row {
                return Err(format!("free_slot {free_slot} does not exist: the rows have {slots_per_row} slots"));
            }
            let (pitch_m, car_length_m, car_width_m) = (slot_width_m.get(), car_length_m.get(), car_width_m.get());
            if car_width_m >= pitch_m {
                return Err(format!("car_width_m {car_width_m} must be less than slot_width_m {pitch_m}"));
            }
            let width_m = west_margin_m.get() + *slots_per_row as f64 * pitch_m + east_margin_m.get();
            let height_m = 2.0 * (LOT_EDGE_M + car_length_m) + aisle_width_m.get();
            let cell_m = cell_size_m.get();
            let columns = (width_m / cell_m).ceil() as usize;
            let rows = (height_m / cell_m).ceil() as usize;
            if columns.saturating_mul(rows) > 4_000_000 {
                return Err(format!("the lot would have {columns} x {rows} cells (at most 4 million)"));
            }
            let mut grid = OccupancyGrid::new_free(columns, rows, cell_m, Vec2::ZERO)
                .ok_or_else(|| format!("cannot build a {columns} x {rows} grid of {cell_m} m cells"))?;
            grid.occupy_border();
            let upper_y_m = LOT_EDGE_M + car_length_m + aisle_width_m.get();
            for slot in 0..*slots_per_row {
                let x_m = west_margin_m.get() + (slot as f64 + 0.5) * pitch_m;
                let x_range = (x_m - 0.5 * car_width_m, x_m + 0.5 * car_width_m);
                if slot != *free_slot {
                    fill(&mut grid, x_range, (LOT_EDGE_M, LOT_EDGE_M + car_length_m));
                }
                fill(&mut grid, x_range, (upper_y_m, upper_y_m + car_length_m));
            }
            Ok(grid)
        }
    }
}

/// Occupies every cell whose centre lies in [x0, x1] x [y0, y1].
fn fill(grid: &mut OccupancyGrid, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) {
    for row in 0..grid.rows() {
        for column in 0..grid.columns() {
            let centre = grid.cell_center(column, row);
            if centre.x >= x0 && centre.x <= x1 && centre.y >= y0 && centre.y <= y1 {
                grid.set_occupied(column, row, true);
            }
        }
    }
}

/// The lot as map lines for the recording and the report: its outline (split in two halves,
/// the first and the last line, drawn as boundaries) and, between them, the outlines of the
/// occupied cells (the parked cars), merged into straight runs along the grid's rows and
/// columns.
#[must_use]
pub fn lot_lines(grid: &OccupancyGrid) -> Vec<MapLine> {
    let origin = grid.origin();
    let size = grid.size_m();
    let cell_m = grid.cell_size_m();
    let (columns, rows) = (grid.columns(), grid.rows());
    let occupied = |column: usize, row: usize| column < columns && row < rows && grid.is_occupied(column, row);
    let corner = |column: usize, row: usize| origin + Vec2::new(column as f64, row as f64) * cell_m;
    let mut lines = vec![MapLine { points: vec![origin, origin + Vec2::new(size.x, 0.0), origin + size], edge: true }];
    // The runs of `0..len` where `boundary` holds, as (start, end) with `end` exclusive.
    let runs = |len: usize, boundary: &dyn Fn(usize) -> bool| {
        let mut found = Vec::new();
        let mut run_start: Option<usize> = None;
        for i in 0..=len {
            match (i < len && boundary(i), run_start) {
                (true, None) => run_start = Some(i),
                (false, Some(start)) => {
                    found.push((start, i));
                    run_start = None;
                }
                _ => {}
            }
        }
        found
    };
    // Horizontal boundaries: between row r - 1 and row r, over the runs of columns where exactly
    // one side is occupied (outside the grid counts as free).
    for row in 0..=rows {
        let boundary = |column: usize| (row > 0 && occupied(column, row - 1)) != occupied(column, row);
        for (start, end) in runs(columns, &boundary) {
            lines.push(MapLine { points: vec![corner(start, row), corner(end, row)], edge: false });
        }
    }
    // Vertical boundaries: between column c - 1 and column c.
    for column in 0..=columns {
        let boundary = |row: usize| (column > 0 && occupied(column - 1, row)) != occupied(column, row);
        for (start, end) in runs(rows, &boundary) {
            lines.push(MapLine { points: vec![corner(column, start), corner(column, end)], edge: false });
        }
    }
    lines.push(MapLine { points: vec![origin + size, origin + Vec2::new(0.0, size.y), origin], edge: true });
    lines
}

/// The road a parking scenario gets when it leaves `road` out (it is not driven): 100 m, three
/// lanes, so the ego's default lane exists.
#[must_use]
pub fn unused_road() -> crate::scenario::RoadSpec {
    let geometry = common::road_geometry::RoadGeometry {
        start: Pose2::new(0.0, 0.0, 0.0),
        segments: vec![common::road_geometry::Segment::Straight { length_m: 100.0 }],
        closed: false,
    };
    crate::scenario::RoadSpec {
        reference: crate::scenario::Reference::Segments(geometry),
        lanes: crate::scenario::LaneCount::new(3).expect("3 lanes are allowed"),
        lane_width_m: positive(4.0),
        speed_limit_mps: positive(5.0),
    }
}

/// True unless the scenario text is a struct without a top-level `field` (so a defaulted field
/// can be told from a written one); true when the text cannot be read as a RON value.
fn has_top_level_field(text: &str, field: &str) -> bool {
    match ron::from_str::<ron::Value>(text) {
        Ok(ron::Value::Map(map)) => map.iter().any(|(key, _)| matches!(key, ron::Value::String(name) if name == field)),
        _ => true,
    }
}

/// The checks of a `parking` section: the lot builds (its CSV exists and parses), and the start
/// and the slot are finite, on the grid and collision-free for the ego's footprint. Each error is
/// located at its field inside the `parking` section.
pub fn check(loaded: &LoadedScenario, text: &str, file: &str) -> Vec<ScenarioError> {
    let Some(spec) = &loaded.scenario.parking else {
        if has_top_level_field(text, "road")
            || loaded.scenario.intersection.is_some()
            || loaded.scenario.commonroad.is_some()
            || loaded.scenario.explore.is_some()
        {
            return Vec::new();
        }
        let message =
            "missing field `road` (only parking, explore, intersection and CommonRoad scenarios may leave it out)"
                .to_owned();
        return vec![ScenarioError { file: file.to_owned(), line: 1, column: 1, message }];
    };
    let mut errors = Vec::new();
    let section = text.find("ParkingSpec").or_else(|| text.find("parking:")).unwrap_or(0);
    let mut error_at = |needle: &str, message: String| {
        // The first `needle` after the section's start that is a whole word (`slot:`, not `free_slot:`).
        let is_word_char = |c: char| c.is_ascii_alphanumeric() || c == '_';
        let offset = text[section..]
            .match_indices(needle)
            .map(|(at, _)| section + at)
            .find(|&at| !text[..at].chars().next_back().is_some_and(is_word_char))
            .unwrap_or(section);
        let before = &text[..offset];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        errors.push(ScenarioError { file: file.to_owned(), line, column, message });
    };
    let lot_needle = match &spec.lot {
        LotSpec::File { path, .. } => path.as_str(),
        LotSpec::Generated { .. } => "Generated",
    };
    if let LotSpec::File { path, .. } = &spec.lot
        && !loaded.resolve(path).is_file()
    {
        error_at(lot_needle, format!("lot file {} does not exist", loaded.resolve(path).display()));
        return errors;
    }
    let grid = match build_lot(&spec.lot, loaded) {
        Ok(grid) => grid,
        Err(message) => {
            error_at(lot_needle, format!("the lot cannot be built: {message}"));
            return errors;
        }
    };
    let ego = loaded.scenario.ego;
    let vehicle = spec.vehicle(ego.length_m.get(), ego.width_m.get());
    if spec.rear_overhang_m.get() >= ego.length_m.get() {
        error_at("rear_overhang_m", "rear_overhang_m must be less than the ego's length_m".into());
        return errors;
    }
    if spec.max_steer_rad.get() >= 1.5 {
        error_at("max_steer_rad", "max_steer_rad must be below 1.5 rad".into());
    }
    let checker = CollisionChecker::new(&grid, vehicle.footprint());
    for (name, pose) in [("start", spec.start), ("slot", spec.slot)] {
        let needle = format!("{name}:");
        let size = grid.size_m();
        if !pose.is_finite() {
            error_at(&needle, format!("the {name} pose is not finite"));
        } else if grid.cell_of(pose.position()).is_none() {
            error_at(
                &needle,
                format!(
                    "the {name} ({:.2}, {:.2}) is off the lot, which covers x {:.2}..{:.2} m and y {:.2}..{:.2} m",
                    pose.x_m,
                    pose.y_m,
                    grid.origin().x,
                    grid.origin().x + size.x,
                    grid.origin().y,
                    grid.origin().y + size.y
                ),
            );
        } else if !checker.is_free(&Pose2::new(pose.x_m, pose.y_m, pose.heading_rad)) {
            error_at(
                &needle,
                format!(
                    "the car at the {name} ({:.2}, {:.2}, {:.1} deg) overlaps an obstacle or the lot's edge",
                    pose.x_m,
                    pose.y_m,
                    pose.heading_rad.to_degrees()
                ),
            );
        }
    }
    errors
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    const PARKING: &str = r#"Scenario(
    name: "parking-test",
    stop: Stop(max_duration_s: 60.0),
    road: RoadSpec(
        reference: Segments(RoadGeometry(
            start: Pose2(x_m: 0.0, y_m: 0.0, heading_rad: 0.0),
            segments: [Straight(length_m: 100.0)],
            closed: false,
        )),
        lanes: 1,
        speed_limit_mps: 5.0,
    ),
    ego: EgoSpec(start_lane: 0, length_m: 4.3, width_m: 2.0),
    parking: Some(ParkingSpec(
        lot: Generated(),
        start: Pose2(x_m: 3.0, y_m: 8.65, heading_rad: 0.0),
        slot: Pose2(x_m: 14.7, y_m: 2.0, heading_rad: 1.5707963),
    )),
)"#;

    fn errors(text: &str) -> Vec<String> {
        match crate::scenario::parse(text, "p.ron", Path::new(".")) {
            Ok(_) => Vec::new(),
            Err(errors) => errors.iter().map(ToString::to_string).collect(),
        }
    }

    #[test]
    fn a_valid_parking_section_parses_with_defaults() {
        let loaded = crate::scenario::parse(PARKING, "p.ron", Path::new(".")).unwrap();
        let spec = loaded.scenario.parking.as_ref().unwrap();
        assert_eq!(spec.tolerance_m.get(), 0.3);
        let grid = build_lot(&spec.lot, &loaded).unwrap();
        // 3 + 8 * 2.6 + 8 m by 2 * (0.5 + 4.8) + 6.7 m at 0.25 m.
        assert_eq!((grid.columns(), grid.rows()), (128, 70));
        let vehicle = spec.vehicle(4.3, 2.0);
        let slot_box = common::geometry::OrientedBox::from_reference_pose(&spec.slot, 3.3, 1.0, 2.0);
        assert!(!trajectory::collision::footprint_collides(&grid, &slot_box));
        let neighbour = Pose2::new(spec.slot.x_m - 2.6, spec.slot.y_m, spec.slot.heading_rad);
        assert!(trajectory::collision::footprint_collides(&grid, &vehicle.footprint().at(&neighbour)));
    }

    #[test]
    fn a_slot_in_a_parked_car_and_a_start_off_the_lot_are_located() {
        let text = PARKING
            .replace("x_m: 14.7, y_m: 2.0", "x_m: 12.1, y_m: 2.0")
            .replace("x_m: 3.0, y_m: 8.65", "x_m: -3.0, y_m: 8.65");
        let found = errors(&text);
        assert_eq!(found.len(), 2, "{found:?}");
        assert!(
            found[0].starts_with("p.ron:16:9:") && found[0].contains("the start (-3.00, 8.65) is off the lot"),
            "{found:?}"
        );
        assert!(found[1].starts_with("p.ron:17:9:") && found[1].contains("overlaps an obstacle"), "{found:?}");
    }

    #[test]
    fn only_a_parking_scenario_may_leave_the_road_out() {
        let start = PARKING.find("    road: RoadSpec(").unwrap();
        let end = start + PARKING[start..].find("\n    ),\n").unwrap() + "\n    ),\n".len();
        let without_road = format!("{}{}", &PARKING[..start], &PARKING[end..]);
        assert_eq!(errors(&without_road), Vec::<String>::new());
        let section = without_road.find("    parking: Some(").unwrap();
        let highway_without_road = format!("{})", &without_road[..section]);
        let found = errors(&highway_without_road);
        assert_eq!(
            found,
            [
                "p.ron:1:1: missing field `road` (only parking, explore, intersection and CommonRoad scenarios may leave it out)"
            ]
        );
    }

    #[test]
    fn a_missing_lot_file_and_bad_numbers_are_located() {
        let text = PARKING.replace("lot: Generated()", "lot: File(path: \"no/such/lot.csv\")");
        let found = errors(&text);
        assert_eq!(found.len(), 1, "{found:?}");
        assert!(
            found[0].starts_with("p.ron:15:") && found[0].contains("lot file") && found[0].contains("does not exist")
        );
        let text = PARKING.replace("heading_rad: 1.5707963),", "heading_rad: 1.5707963), tolerance_m: -0.3,");
        let found = errors(&text);
        assert!(
            found[0].starts_with("p.ron:17:") && found[0].contains("expected a positive finite number"),
            "{found:?}"
        );
        let dir = std::env::temp_dir().join(format!("parking-bad-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("bad.csv"), "0,0,0\n0,x,0\n").unwrap();
        let text = PARKING.replace("lot: Generated()", "lot: File(path: \"bad.csv\")");
        let found = match crate::scenario::parse(&text, "p.ron", &dir) {
            Ok(_) => Vec::new(),
            Err(errors) => errors.iter().map(ToString::to_string).collect(),
        };
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(found.len(), 1, "{found:?}");
        assert!(found[0].starts_with("p.ron:15:") && found[0].contains("the lot cannot be built"), "{found:?}");
        assert!(found[0].contains("bad.csv:2:"), "the CSV's own line is named: {found:?}");
        let text = PARKING.replace("lot: Generated()", "lot: Generated(free_slot: 9)");
        let found = errors(&text);
        assert!(found[0].starts_with("p.ron:15:") && found[0].contains("free_slot 9 does not exist"), "{found:?}");
    }

    #[test]
    fn lot_lines_outline_the_lot_and_each_occupied_block() {
        let mut grid = OccupancyGrid::new_free(8, 6, 0.5, Vec2::new(10.0, 20.0)).unwrap();
        // One block of 2 x 3 cells: columns 2..4, rows 1..4.
        for column in 2..4 {
            for row in 1..4 {
                grid.set_occupied(column, row, true);
            }
        }
        let lines = lot_lines(&grid);
        assert!(lines[0].edge && lines[lines.len() - 1].edge);
        let mut outline: Vec<Vec2> = lines[0].points.clone();
        outline.extend(&lines[lines.len() - 1].points);
        for corner in [Vec2::new(10.0, 20.0), Vec2::new(14.0, 20.0), Vec2::new(14.0, 23.0), Vec2::new(10.0, 23.0)] {
            assert!(outline.iter().any(|p| p.distance(corner) < 1e-9), "{corner:?} on the outline");
        }
        // The block's four sides, each one straight segment.
        let block: Vec<&MapLine> = lines[1..lines.len() - 1].iter().collect();
        assert_eq!(block.len(), 4, "{block:?}");
        assert!(block.iter().all(|line| !line.edge && line.points.len() == 2));
        let length_m: f64 = block.iter().map(|line| line.points[0].distance(line.points[1])).sum();
        assert!((length_m - 2.0 * (1.0 + 1.5)).abs() < 1e-9, "{length_m}");
        let bottom = [Vec2::new(11.0, 20.5), Vec2::new(12.0, 20.5)];
        assert!(block.iter().any(|line| line.points == bottom), "{block:?}");
    }
}
