//! The CommonRoad solution format: one kinematic single-track (KS) trajectory for one planning
//! problem, written and read as the XML that commonroad-io 2024.3's `CommonRoadSolutionReader`
//! parses (`common/solution.py`): root `<CommonRoadSolution benchmark_id="KS2:SM1:ID:2020a">`,
//! one `<ksTrajectory planningProblem="ID">` of `<ksState>`s with `x`, `y`, `steeringAngle`,
//! `velocity`, `orientation` and `time`.

use std::fmt::Write as _;

use crate::error::{Error, Result};
use crate::model::FormatVersion;
use crate::vehicle::VehicleType;
use crate::xml::{self, Doc, child, elements};

/// The vehicle model of a solution (the letters of a vehicle id like "KS2").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VehicleModel {
    /// Point mass.
    Pm,
    /// Single track.
    St,
    /// Kinematic single track.
    Ks,
    /// Multi-body.
    Mb,
}

impl VehicleModel {
    /// Every model.
    pub const ALL: [Self; 4] = [Self::Pm, Self::St, Self::Ks, Self::Mb];

    /// The letters in benchmark ids.
    #[must_use]
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Pm => "PM",
            Self::St => "ST",
            Self::Ks => "KS",
            Self::Mb => "MB",
        }
    }

    /// Parses the letters of a benchmark id.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|model| model.as_str() == name)
    }
}

/// The cost function of a benchmark (commonroad-io's `CostFunction`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CostFunction {
    /// JB1
    Jb1,
    /// SA1
    Sa1,
    /// WX1
    Wx1,
    /// SM1
    Sm1,
    /// SM2
    Sm2,
    /// SM3
    Sm3,
    /// MW1
    Mw1,
    /// TR1
    Tr1,
    /// TR2
    Tr2,
}

impl CostFunction {
    /// Every cost function.
    pub const ALL: [Self; 9] =
        [Self::Jb1, Self::Sa1, Self::Wx1, Self::Sm1, Self::Sm2, Self::Sm3, Self::Mw1, Self::Tr1, Self::Tr2];

    /// The id in benchmark ids, e.g. "SM1".
    #[must_use]
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Jb1 => "JB1",
            Self::Sa1 => "SA1",
            Self::Wx1 => "WX1",
            Self::Sm1 => "SM1",
            Self::Sm2 => "SM2",
            Self::Sm3 => "SM3",
            Self::Mw1 => "MW1",
            Self::Tr1 => "TR1",
            Self::Tr2 => "TR2",
        }
    }

    /// Parses an id like "SM1".
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|cost| cost.as_str() == name)
    }
}

/// One state of a kinematic single-track trajectory; the position is the vehicle centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KsState {
    /// The time step.
    pub time_step: u32,
    /// x of the vehicle centre.
    pub x_m: f64,
    /// y of the vehicle centre.
    pub y_m: f64,
    /// Front-wheel steering angle.
    pub steering_angle_rad: f64,
    /// Speed.
    pub velocity_mps: f64,
    /// Heading, counter-clockwise from +x.
    pub orientation_rad: f64,
}

/// A solution to one planning problem of one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// The scenario's benchmark id, e.g. "DEU_Test-1_1_T-1".
    pub scenario_id: String,
    /// The scenario's format version (the last part of the benchmark id).
    pub format_version: FormatVersion,
    /// The vehicle model; only [`VehicleModel::Ks`] is written (the states are KS states).
    pub vehicle_model: VehicleModel,
    /// The vehicle type.
    pub vehicle_type: VehicleType,
    /// The cost function.
    pub cost_function: CostFunction,
    /// The planning problem solved.
    pub planning_problem_id: u64,
    /// The trajectory, from the initial state on.
    pub states: Vec<KsState>,
}

impl Solution {
    /// The solution's benchmark id, e.g. "KS2:SM1:DEU_Test-1_1_T-1:2020a".
    #[must_use]
    pub fn benchmark_id(&self) -> String {
        format!(
            "{}{}:{}:{}:{}",
            self.vehicle_model.as_str(),
            self.vehicle_type.id(),
            self.cost_function.as_str(),
            self.scenario_id,
            self.format_version.as_str()
        )
    }
}

/// Writes a solution as CommonRoad solution XML.
///
/// # Errors
/// [`Error::Write`] when the vehicle model is not KS, there are no states, a value is not finite,
/// or the scenario id cannot be part of a benchmark id (empty, or containing `:`).
pub fn write_solution(solution: &Solution) -> Result<String> {
    let fail = |what: String| Err(Error::Write { what });
    if solution.vehicle_model != VehicleModel::Ks {
        return fail(format!(
            "vehicle model {}: the states are KS states, which only a KS solution holds",
            solution.vehicle_model.as_str()
        ));
    }
    if let Some(problem) = scenario_id_problem(&solution.scenario_id) {
        return fail(format!("scenario id {:?} cannot be part of a benchmark id: it {problem}", solution.scenario_id));
    }
    if solution.states.is_empty() {
        return fail("a trajectory needs at least one state".to_owned());
    }
    let mut text = String::with_capacity(200 + 220 * solution.states.len());
    text.push_str("<?xml version=\"1.0\" encoding=\"utf-8\"?>\n");
    let _ = writeln!(text, "<CommonRoadSolution benchmark_id=\"{}\">", escape(&solution.benchmark_id()));
    let _ = writeln!(text, "  <ksTrajectory planningProblem=\"{}\">", solution.planning_problem_id);
    for state in &solution.states {
        let values = [
            ("x", state.x_m),
            ("y", state.y_m),
            ("steeringAngle", state.steering_angle_rad),
            ("velocity", state.velocity_mps),
            ("orientation", state.orientation_rad),
        ];
        text.push_str("    <ksState>\n");
        for (name, value) in values {
            if !value.is_finite() {
                return fail(format!("{name} is {value} at time step {}", state.time_step));
            }
            // `{:?}` is the shortest text that reads back to the same f64, and keeps a ".0".
            let _ = writeln!(text, "      <{name}>{value:?}</{name}>");
        }
        let _ = writeln!(text, "      <time>{}</time>", state.time_step);
        text.push_str("    </ksState>\n");
    }
    text.push_str("  </ksTrajectory>\n</CommonRoadSolution>\n");
    Ok(text)
}

/// Why `id` cannot be the scenario part of a benchmark id, if it cannot: it is empty, or holds a
/// separator of the id's grammar (`:`, and the `[`, `]`, `,` of collaborative ids), whitespace
/// (which XML attribute normalisation would turn into spaces) or a control character.
fn scenario_id_problem(id: &str) -> Option<&'static str> {
    if id.is_empty() {
        Some("is empty")
    } else if id.contains([':', '[', ']', ',']) {
        Some("holds one of : [ ] ,")
    } else if id.chars().any(|c| c.is_whitespace() || c.is_control()) {
        Some("holds whitespace or a control character")
    } else {
        None
    }
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Reads a solution file.
///
/// # Errors
/// [`Error::Io`] when the file cannot be read, otherwise as [`parse_solution`].
pub fn load_solution(path: impl AsRef<std::path::Path>) -> Result<Solution> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io { file: file.clone(), source })?;
    parse_solution(&text, &file)
}

/// Parses solution XML; `file` names it in errors.
///
/// # Errors
/// Located errors for malformed XML, a bad benchmark id, missing or bad state values;
/// [`Error::Unsupported`] for collaborative (several-vehicle) solutions and trajectory kinds
/// other than `ksTrajectory`.
pub fn parse_solution(text: &str, file: &str) -> Result<Solution> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let document = xml::parse_document(file, text)?;
    let doc = Doc::new(file, &document);
    let root = document.root_element();
    if !root.has_tag_name("CommonRoadSolution") {
        return Err(doc.invalid(root, "the root of a solution file is <CommonRoadSolution>"));
    }
    let benchmark_id = doc.attribute(root, "benchmark_id")?;
    let segments: Vec<&str> = benchmark_id.split(':').collect();
    let [vehicle, cost, scenario_id, version] = segments.as_slice() else {
        return Err(doc.invalid(root, format!("benchmark_id {benchmark_id:?} is not MODEL:COST:SCENARIO:VERSION")));
    };
    if vehicle.starts_with('[') || cost.starts_with('[') {
        return Err(doc.unsupported(root, "collaborative solutions (several vehicles)"));
    }
    let bad = |what: &str| doc.invalid(root, format!("benchmark_id {benchmark_id:?}: {what}"));
    if let Some(problem) = scenario_id_problem(scenario_id) {
        return Err(bad(&format!("the scenario id {problem}")));
    }
    let split = vehicle.len().checked_sub(1).filter(|at| vehicle.is_char_boundary(*at));
    let (model_text, type_text) = split.map_or(("", ""), |at| vehicle.split_at(at));
    let vehicle_model = VehicleModel::from_name(model_text).ok_or_else(|| bad("unknown vehicle model"))?;
    let vehicle_type = type_text
        .parse::<u8>()
        .ok()
        .and_then(VehicleType::from_id)
        .ok_or_else(|| bad("unknown vehicle type (1, 2 or 3)"))?;
    let cost_function = CostFunction::from_name(cost).ok_or_else(|| bad("unknown cost function"))?;
    let format_version = FormatVersion::from_name(version).ok_or_else(|| bad("unknown format version"))?;
    let mut trajectories = elements(root);
    let trajectory = trajectories.next().ok_or_else(|| doc.missing(root, "element <ksTrajectory>"))?;
    if !trajectory.has_tag_name("ksTrajectory") {
        return Err(doc.unsupported(trajectory, "trajectory kinds other than <ksTrajectory>"));
    }
    if let Some(second) = trajectories.next() {
        return Err(doc.unsupported(second, "more than one trajectory (collaborative solutions)"));
    }
    if vehicle_model != VehicleModel::Ks {
        return Err(doc.invalid(trajectory, format!("a ksTrajectory in a {model_text} solution")));
    }
    let planning_problem_id = doc.id_attribute(trajectory, "planningProblem")?;
    let states = elements(trajectory)
        .map(|node| {
            if !node.has_tag_name("ksState") {
                return Err(doc.invalid(node, "a ksTrajectory holds <ksState> elements only"));
            }
            let time = child(node, "time").ok_or_else(|| doc.missing(node, "element <time>"))?;
            Ok(KsState {
                time_step: doc.integer(time)?,
                x_m: doc.child_number(node, "x")?,
                y_m: doc.child_number(node, "y")?,
                steering_angle_rad: doc.child_number(node, "steeringAngle")?,
                velocity_mps: doc.child_number(node, "velocity")?,
                orientation_rad: doc.child_number(node, "orientation")?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    if states.is_empty() {
        return Err(doc.missing(trajectory, "element <ksState>"));
    }
    Ok(Solution {
        scenario_id: (*scenario_id).to_owned(),
        format_version,
        vehicle_model,
        vehicle_type,
        cost_function,
        planning_problem_id,
        states,
    })
}
