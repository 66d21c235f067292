//! The scenario as plain data: lanelets, traffic signs and lights, obstacles and planning problems,
//! in SI units (metres, seconds, radians, m/s) with integer time steps. Every reference in a loaded
//! [`Scenario`] resolves (the reader checks). Read next: `read/mod.rs`, which builds these.

/// The CommonRoad scenario format version (`commonRoadVersion`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FormatVersion {
    /// 2018b: speed limits inside lanelets, obstacles as `<obstacle>` with a `<role>`.
    V2018b,
    /// 2020a: traffic signs, `staticObstacle` / `dynamicObstacle`, `location`, `scenarioTags`.
    V2020a,
}

impl FormatVersion {
    /// The version as written in files and benchmark ids: "2018b" or "2020a".
    #[must_use]
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::V2018b => "2018b",
            Self::V2020a => "2020a",
        }
    }

    /// Parses "2018b" or "2020a".
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "2018b" => Some(Self::V2018b),
            "2020a" => Some(Self::V2020a),
            _ => None,
        }
    }
}

/// A closed interval `[start, end]` with `start <= end` (goal times, velocities, orientations).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval<T> {
    /// Lower end, included.
    pub start: T,
    /// Upper end, included.
    pub end: T,
}

impl<T: PartialOrd> Interval<T> {
    /// Whether `value` lies in the interval (ends included).
    pub fn contains(&self, value: T) -> bool {
        self.start <= value && value <= self.end
    }
}

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The benchmark id (`benchmarkID`), e.g. "DEU_Test-1_1_T-1".
    pub id: String,
    /// The format version of the file.
    pub version: FormatVersion,
    /// The duration of one time step (`timeStepSize`).
    pub time_step_s: f64,
    /// The road network.
    pub lanelets: Vec<Lanelet>,
    /// Traffic signs (2020a; empty for 2018b, whose speed limits sit in the lanelets).
    pub traffic_signs: Vec<TrafficSign>,
    /// Traffic lights (2020a).
    pub traffic_lights: Vec<TrafficLight>,
    /// Intersections (2020a).
    pub intersections: Vec<Intersection>,
    /// Obstacles that do not move.
    pub static_obstacles: Vec<StaticObstacle>,
    /// Obstacles with a known trajectory.
    pub dynamic_obstacles: Vec<DynamicObstacle>,
    /// Buildings, pillars, median strips (2020a `environmentObstacle`).
    pub environment_obstacles: Vec<EnvironmentObstacle>,
    /// The planning problems (at least one).
    pub planning_problems: Vec<PlanningProblem>,
    /// The file name the scenario was read from (or the label given to the parser).
    pub source_file: String,
}

impl Scenario {
    /// The lanelet with this id.
    #[must_use]
    pub fn lanelet(&self, id: u64) -> Option<&Lanelet> {
        self.lanelets.iter().find(|lanelet| lanelet.id == id)
    }

    /// The traffic sign with this id.
    #[must_use]
    pub fn traffic_sign(&self, id: u64) -> Option<&TrafficSign> {
        self.traffic_signs.iter().find(|sign| sign.id == id)
    }

    /// The dynamic obstacle with this id.
    #[must_use]
    pub fn dynamic_obstacle(&self, id: u64) -> Option<&DynamicObstacle> {
        self.dynamic_obstacles.iter().find(|obstacle| obstacle.id == id)
    }

    /// The country code that starts the benchmark id ("DEU", "USA", "ZAM", ...).
    #[must_use]
    pub fn country_code(&self) -> &str {
        self.id.split('_').next().unwrap_or("")
    }
}

/// Whether an adjacent lanelet is driven in the same direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Adjacent {
    /// The neighbour's id.
    pub id: u64,
    /// `drivingDir="same"` (true) or `"opposite"` (false).
    pub same_direction: bool,
}

/// A lane segment: two bounds paired point by point, in driving direction.
#[derive(Debug, Clone, PartialEq)]
pub struct Lanelet {
    /// Unique id.
    pub id: u64,
    /// Left bound points `[x, y]` in metres (at least 2).
    pub left_bound: Vec<[f64; 2]>,
    /// Right bound points, as many as the left bound's.
    pub right_bound: Vec<[f64; 2]>,
    /// The left bound's marking, if given.
    pub left_line_marking: Option<LineMarking>,
    /// The right bound's marking, if given.
    pub right_line_marking: Option<LineMarking>,
    /// Lanelets leading into this one.
    pub predecessors: Vec<u64>,
    /// Lanelets this one leads into.
    pub successors: Vec<u64>,
    /// The neighbour on the left.
    pub adjacent_left: Option<Adjacent>,
    /// The neighbour on the right.
    pub adjacent_right: Option<Adjacent>,
    /// The stop line, if any (2020a).
    pub stop_line: Option<StopLine>,
    /// The speed limit: 2018b `<speedLimit>`; 2020a the lowest max-speed sign among the
    /// lanelet's `trafficSignRef`s (see [`max_speed_sign_id`]).
    pub speed_limit_mps: Option<f64>,
    /// The lanelet's types (2020a; empty for 2018b).
    pub lanelet_types: Vec<LaneletType>,
    /// Traffic signs on the lanelet (2020a).
    pub traffic_sign_refs: Vec<u64>,
    /// Traffic lights on the lanelet (2020a).
    pub traffic_light_refs: Vec<u64>,
    /// The line of the `<lanelet>` start tag in the source file.
    pub source_line: u32,
}

impl Lanelet {
    /// A lanelet of only its id and bounds: no neighbours, markings, stop line, signs or
    /// speed limit, source line 0. The start of a network built by hand (tests, examples).
    #[must_use]
    pub fn with_bounds(id: u64, left_bound: Vec<[f64; 2]>, right_bound: Vec<[f64; 2]>) -> Self {
        Self {
            id,
            left_bound,
            right_bound,
            left_line_marking: None,
            right_line_marking: None,
            predecessors: Vec::new(),
            successors: Vec::new(),
            adjacent_left: None,
            adjacent_right: None,
            stop_line: None,
            speed_limit_mps: None,
            lanelet_types: Vec::new(),
            traffic_sign_refs: Vec::new(),
            traffic_light_refs: Vec::new(),
            source_line: 0,
        }
    }

    /// The centre line: the mean of the paired bound points.
    #[must_use]
    pub fn centre_line(&self) -> Vec<[f64; 2]> {
        self.left_bound
            .iter()
            .zip(&self.right_bound)
            .map(|(left, right)| [0.5 * (left[0] + right[0]), 0.5 * (left[1] + right[1])])
            .collect()
    }
}

/// A stop line across a lanelet.
#[derive(Debug, Clone, PartialEq)]
pub struct StopLine {
    /// Its two end points; `None` means the lanelet's end (the file gave no points).
    pub points: Option<[[f64; 2]; 2]>,
    /// Its marking.
    pub line_marking: LineMarking,
}

macro_rules! string_enum {
    ($(#[$meta:meta])* $name:ident { $($(#[$vmeta:meta])* $variant:ident = $text:literal,)+ }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name {
            $($(#[$vmeta])* $variant,)+
        }

        impl $name {
            /// Every value, in the order of the XSD.
            pub const ALL: &[Self] = &[$(Self::$variant,)+];

            /// The name as written in CommonRoad files.
            #[must_use]
            pub const fn as_str(self) -> &'static str {
                match self {
                    $(Self::$variant => $text,)+
                }
            }

            /// Parses the name written in CommonRoad files.
            #[must_use]
            pub fn from_name(name: &str) -> Option<Self> {
                match name {
                    $($text => Some(Self::$variant),)+
                    _ => None,
                }
            }
        }
    };
}

string_enum! {
    /// A bound's marking (`lineMarking`).
    LineMarking {
        /// dashed
        Dashed = "dashed",
        /// solid
        Solid = "solid",
        /// solid_solid
        SolidSolid = "solid_solid",
        /// dashed_dashed
        DashedDashed = "dashed_dashed",
        /// solid_dashed
        SolidDashed = "solid_dashed",
        /// dashed_solid
        DashedSolid = "dashed_solid",
        /// curb
        Curb = "curb",
        /// lowered_curb
        LoweredCurb = "lowered_curb",
        /// broad_dashed
        BroadDashed = "broad_dashed",
        /// broad_solid
        BroadSolid = "broad_solid",
        /// unknown
        Unknown = "unknown",
        /// no_marking
        NoMarking = "no_marking",
    }
}

string_enum! {
    /// A lanelet's type (`laneletType`, 2020a).
    LaneletType {
        /// urban
        Urban = "urban",
        /// interstate
        Interstate = "interstate",
        /// country
        Country = "country",
        /// highway
        Highway = "highway",
        /// sidewalk
        Sidewalk = "sidewalk",
        /// crosswalk
        Crosswalk = "crosswalk",
        /// busLane
        BusLane = "busLane",
        /// bicycleLane
        BicycleLane = "bicycleLane",
        /// exitRamp
        ExitRamp = "exitRamp",
        /// mainCarriageWay
        MainCarriageWay = "mainCarriageWay",
        /// accessRamp
        AccessRamp = "accessRamp",
        /// shoulder
        Shoulder = "shoulder",
        /// driveWay
        DriveWay = "driveWay",
        /// busStop
        BusStop = "busStop",
        /// intersection
        Intersection = "intersection",
        /// border
        Border = "border",
        /// parking
        Parking = "parking",
        /// restricted
        Restricted = "restricted",
        /// restricted_area
        RestrictedArea = "restricted_area",
        /// unknown
        Unknown = "unknown",
    }
}

string_enum! {
    /// An obstacle's type (static, dynamic and environment types of both versions).
    ObstacleType {
        /// unknown
        Unknown = "unknown",
        /// parkedVehicle
        ParkedVehicle = "parkedVehicle",
        /// constructionZone
        ConstructionZone = "constructionZone",
        /// roadBoundary
        RoadBoundary = "roadBoundary",
        /// car
        Car = "car",
        /// truck
        Truck = "truck",
        /// bus
        Bus = "bus",
        /// motorcycle
        Motorcycle = "motorcycle",
        /// bicycle
        Bicycle = "bicycle",
        /// pedestrian
        Pedestrian = "pedestrian",
        /// priorityVehicle
        PriorityVehicle = "priorityVehicle",
        /// train
        Train = "train",
        /// taxi
        Taxi = "taxi",
        /// building
        Building = "building",
        /// pillar
        Pillar = "pillar",
        /// median_strip
        MedianStrip = "median_strip",
    }
}

/// The id of the max-speed sign for a country code of a benchmark id, as listed in commonroad-io
/// 2024.3 (`scenario/traffic_sign.py`, `TrafficSignID<Country>.MAX_SPEED`); countries without
/// their own list (Zamunda, "ZAM", and unknown codes) use the German ids.
#[must_use]
pub fn max_speed_sign_id(country_code: &str) -> &'static str {
    match country_code {
        "USA" | "PRI" => "R2-1",
        "ESP" => "r301",
        "RUS" => "3.24",
        "ARG" => "R15",
        "BEL" => "C43",
        "FRA" => "B14",
        "GRC" => "Ρ-32",
        "HRV" => "B31",
        _ => "274",
    }
}

/// One sign of a traffic sign post.
#[derive(Debug, Clone, PartialEq)]
pub struct TrafficSignElement {
    /// The country-specific sign id, e.g. "274" (German max speed).
    pub sign_id: String,
    /// Its additional values as written (a max-speed value is in m/s).
    pub additional_values: Vec<String>,
}

/// A traffic sign post (2020a `trafficSign`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrafficSign {
    /// Unique id.
    pub id: u64,
    /// Its signs.
    pub elements: Vec<TrafficSignElement>,
    /// Where it stands, if given.
    pub position_m: Option<[f64; 2]>,
    /// Whether it is virtual (not physically present).
    pub is_virtual: bool,
    /// The line of the `<trafficSign>` start tag.
    pub source_line: u32,
}

/// One phase of a traffic light cycle.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrafficLightPhase {
    /// How many time steps it lasts.
    pub duration_steps: u32,
    /// The colour as written: red, redYellow, green, yellow, inactive.
    pub color: String,
}

/// A traffic light (2020a `trafficLight`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrafficLight {
    /// Unique id.
    pub id: u64,
    /// The cycle's phases, in order.
    pub cycle: Vec<TrafficLightPhase>,
    /// The cycle's offset in time steps (0 when absent).
    pub time_offset_steps: u32,
    /// Where it stands, if given.
    pub position_m: Option<[f64; 2]>,
    /// Whether it is active (true when absent).
    pub active: bool,
    /// The line of the `<trafficLight>` start tag.
    pub source_line: u32,
}

/// One incoming road of an intersection.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Incoming {
    /// Unique id.
    pub id: u64,
    /// The lanelets entering the intersection.
    pub incoming_lanelets: Vec<u64>,
    /// Lanelets reached turning right.
    pub successors_right: Vec<u64>,
    /// Lanelets reached going straight.
    pub successors_straight: Vec<u64>,
    /// Lanelets reached turning left.
    pub successors_left: Vec<u64>,
    /// The incoming this one is left of (as written; not checked, files differ in what it names).
    pub is_left_of: Option<u64>,
}

/// An intersection (2020a).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Intersection {
    /// Unique id.
    pub id: u64,
    /// Its incoming roads.
    pub incomings: Vec<Incoming>,
    /// The line of the `<intersection>` start tag.
    pub source_line: u32,
}

/// A shape in the plane. Offsets default to zero; an obstacle's shape is relative to its state's
/// position and orientation, a goal's shape is absolute.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A rectangle around `center_m`, its length along `orientation_rad`.
    Rectangle {
        /// Extent along the orientation.
        length_m: f64,
        /// Extent across it.
        width_m: f64,
        /// The centre.
        center_m: [f64; 2],
        /// The direction of the length.
        orientation_rad: f64,
    },
    /// A circle.
    Circle {
        /// Its radius.
        radius_m: f64,
        /// Its centre.
        center_m: [f64; 2],
    },
    /// A polygon (at least 3 vertices, as written).
    Polygon {
        /// Its vertices.
        vertices_m: Vec<[f64; 2]>,
    },
}

impl Shape {
    /// The outline as a polygon: a rectangle's four corners, a circle as `circle_points`
    /// points (at least 4), a polygon's vertices.
    #[must_use]
    pub fn outline(&self, circle_points: usize) -> Vec<[f64; 2]> {
        match self {
            Shape::Rectangle { length_m, width_m, center_m, orientation_rad } => {
                let (sin, cos) = orientation_rad.sin_cos();
                let (a, b) = (0.5 * length_m, 0.5 * width_m);
                [(a, b), (-a, b), (-a, -b), (a, -b)]
                    .iter()
                    .map(|(u, v)| [center_m[0] + u * cos - v * sin, center_m[1] + u * sin + v * cos])
                    .collect()
            }
            Shape::Circle { radius_m, center_m } => {
                let count = circle_points.max(4);
                (0..count)
                    .map(|k| {
                        let angle = std::f64::consts::TAU * k as f64 / count as f64;
                        [center_m[0] + radius_m * angle.cos(), center_m[1] + radius_m * angle.sin()]
                    })
                    .collect()
            }
            Shape::Polygon { vertices_m } => vertices_m.clone(),
        }
    }
}

/// An exact state of an obstacle at a time step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// The time step.
    pub time_step: u32,
    /// Reference point (the centre for vehicles).
    pub position_m: [f64; 2],
    /// Heading, counter-clockwise from +x.
    pub orientation_rad: f64,
    /// Speed, if given.
    pub velocity_mps: Option<f64>,
    /// Acceleration, if given.
    pub acceleration_mps2: Option<f64>,
    /// Yaw rate, if given.
    pub yaw_rate_radps: Option<f64>,
    /// Slip angle, if given.
    pub slip_angle_rad: Option<f64>,
}

/// An obstacle that stays where it is.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticObstacle {
    /// Unique id.
    pub id: u64,
    /// Its type.
    pub obstacle_type: ObstacleType,
    /// Its shape, relative to the state.
    pub shape: Shape,
    /// Where it is.
    pub initial_state: State,
    /// The line of the obstacle's start tag.
    pub source_line: u32,
}

/// An obstacle with a known trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct DynamicObstacle {
    /// Unique id.
    pub id: u64,
    /// Its type.
    pub obstacle_type: ObstacleType,
    /// Its shape, relative to each state.
    pub shape: Shape,
    /// Its first state.
    pub initial_state: State,
    /// The following states, at consecutive time steps after the initial one.
    pub trajectory: Vec<State>,
    /// The line of the obstacle's start tag.
    pub source_line: u32,
}

impl DynamicObstacle {
    /// The state at `time_step`: the obstacle exists from its initial time step to its last state
    /// and is `None` outside that span.
    #[must_use]
    pub fn state_at(&self, time_step: u32) -> Option<State> {
        if time_step == self.initial_state.time_step {
            return Some(self.initial_state);
        }
        let first = self.trajectory.first()?;
        let index = time_step.checked_sub(first.time_step)?;
        self.trajectory.get(usize::try_from(index).ok()?).copied()
    }

    /// The last time step at which the obstacle exists.
    #[must_use]
    pub fn final_time_step(&self) -> u32 {
        self.trajectory.last().map_or(self.initial_state.time_step, |state| state.time_step)
    }
}

/// A building, pillar or median strip (2020a `environmentObstacle`): a shape in absolute
/// coordinates, no state.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvironmentObstacle {
    /// Unique id.
    pub id: u64,
    /// Its type.
    pub obstacle_type: ObstacleType,
    /// Its shape.
    pub shape: Shape,
    /// The line of the start tag.
    pub source_line: u32,
}

/// The ego vehicle's exact initial state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialState {
    /// The time step (0 in the XSD).
    pub time_step: u32,
    /// The vehicle centre.
    pub position_m: [f64; 2],
    /// Heading.
    pub orientation_rad: f64,
    /// Speed.
    pub velocity_mps: f64,
    /// Yaw rate.
    pub yaw_rate_radps: f64,
    /// Slip angle.
    pub slip_angle_rad: f64,
    /// Acceleration, if given.
    pub acceleration_mps2: Option<f64>,
}

/// Where a goal is.
#[derive(Debug, Clone, PartialEq)]
pub enum GoalPosition {
    /// Inside any of these shapes (absolute coordinates).
    Shapes(Vec<Shape>),
    /// On any of these lanelets.
    Lanelets(Vec<u64>),
}

/// One goal state: reached when every given part holds at once.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalState {
    /// The time steps in which the goal must be reached.
    pub time_step: Interval<u32>,
    /// Where, if constrained.
    pub position: Option<GoalPosition>,
    /// Heading, if constrained.
    pub orientation_rad: Option<Interval<f64>>,
    /// Speed, if constrained.
    pub velocity_mps: Option<Interval<f64>>,
}

/// A planning problem: start here, reach any of the goal states.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanningProblem {
    /// Unique id (the solution's `planningProblem`).
    pub id: u64,
    /// The ego's initial state.
    pub initial_state: InitialState,
    /// The goal states (at least one).
    pub goal_states: Vec<GoalState>,
    /// The line of the `<planningProblem>` start tag.
    pub source_line: u32,
}
