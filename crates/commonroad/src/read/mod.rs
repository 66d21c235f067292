//! The scenario reader: the root element and its version, the road network (lanelets, traffic
//! signs and lights, intersections), then the obstacles (`obstacles.rs`) and planning problems
//! (`planning.rs`), and last the check that every reference resolves.
//!
//! Unknown but harmless root elements of 2020a (`location`, `scenarioTags`) are skipped; unknown
//! children inside an element (`userOneWay`, signal states, higher-order state fields) are
//! ignored; root elements this crate cannot represent are [`Error::Unsupported`].

mod obstacles;
mod planning;

use std::collections::{HashMap, HashSet};

use roxmltree::Node;

use crate::error::{Error, Result};
use crate::model::{
    Adjacent, FormatVersion, Incoming, Intersection, Lanelet, LaneletType, LineMarking, Scenario, StopLine,
    TrafficLight, TrafficLightPhase, TrafficSign, TrafficSignElement, max_speed_sign_id,
};
use crate::xml::{self, Doc, child, children, elements};

/// What a reference points at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RefKind {
    Lanelet,
    TrafficSign,
    TrafficLight,
}

impl RefKind {
    const fn name(self) -> &'static str {
        match self {
            Self::Lanelet => "lanelet",
            Self::TrafficSign => "traffic sign",
            Self::TrafficLight => "traffic light",
        }
    }
}

/// A reference seen while reading, checked once everything is read.
struct PendingRef {
    kind: RefKind,
    id: u64,
    line: u32,
    column: u32,
    element: String,
}

/// Reading state: the document, the scenario's country and the references to check.
pub(crate) struct Reader<'a, 'input> {
    doc: Doc<'a, 'input>,
    version: FormatVersion,
    country_code: String,
    pending: Vec<PendingRef>,
    /// The lowest max-speed value of each traffic sign that has one.
    sign_max_speed_mps: HashMap<u64, f64>,
}

/// Parses a scenario from its text; `file` names it in errors.
pub(crate) fn parse(text: &str, file: &str) -> Result<Scenario> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let document = xml::parse_document(file, text)?;
    let doc = Doc::new(file, &document);
    let root = document.root_element();
    if !root.has_tag_name("commonRoad") {
        return Err(doc.unsupported(
            root,
            "root element; a CommonRoad 2018b/2020a scenario's root is <commonRoad> \
             (the 2023+ split map/scenario formats are not read)",
        ));
    }
    let version_text = doc.attribute(root, "commonRoadVersion")?;
    let version = FormatVersion::from_name(version_text)
        .ok_or_else(|| doc.unsupported(root, format!("format version {version_text:?}; supported: 2018b, 2020a")))?;
    let id = doc.attribute(root, "benchmarkID")?.to_owned();
    if id.contains("_S-") {
        return Err(doc.unsupported(root, format!("set-based scenario {id:?} (`_S-` in the benchmark id)")));
    }
    let step_text = doc.attribute(root, "timeStepSize")?;
    let time_step_s = step_text
        .trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite() && *v > 0.0)
        .ok_or_else(|| doc.invalid(root, format!("timeStepSize {step_text:?} is not a positive finite number")))?;
    let country_code = id.split('_').next().unwrap_or("").to_owned();
    let mut reader = Reader { doc, version, country_code, pending: Vec::new(), sign_max_speed_mps: HashMap::new() };
    let mut scenario = Scenario {
        id,
        version,
        time_step_s,
        lanelets: Vec::new(),
        traffic_signs: Vec::new(),
        traffic_lights: Vec::new(),
        intersections: Vec::new(),
        static_obstacles: Vec::new(),
        dynamic_obstacles: Vec::new(),
        environment_obstacles: Vec::new(),
        planning_problems: Vec::new(),
        source_file: file.to_owned(),
    };
    for node in elements(root) {
        reader.read_root_child(node, &mut scenario)?;
    }
    if scenario.planning_problems.is_empty() {
        return Err(reader
            .doc
            .invalid(root, "the planning problem set is empty: a scenario needs at least one <planningProblem>"));
    }
    reader.check_unique_ids(root, &scenario)?;
    reader.check_references(&scenario)?;
    reader.resolve_speed_limits(&mut scenario);
    Ok(scenario)
}

impl<'a, 'input> Reader<'a, 'input> {
    fn read_root_child(&mut self, node: Node<'_, 'input>, scenario: &mut Scenario) -> Result<()> {
        let name = node.tag_name().name();
        let is_2020a = self.version == FormatVersion::V2020a;
        match name {
            "location" | "scenarioTags" if is_2020a => {}
            "lanelet" => scenario.lanelets.push(self.read_lanelet(node)?),
            "trafficSign" if is_2020a => scenario.traffic_signs.push(self.read_traffic_sign(node)?),
            "trafficLight" if is_2020a => scenario.traffic_lights.push(self.read_traffic_light(node)?),
            "intersection" if is_2020a => scenario.intersections.push(self.read_intersection(node)?),
            "obstacle" if !is_2020a => self.read_obstacle_2018b(node, scenario)?,
            "staticObstacle" if is_2020a => scenario.static_obstacles.push(self.read_static_obstacle(node)?),
            "dynamicObstacle" if is_2020a => scenario.dynamic_obstacles.push(self.read_dynamic_obstacle(node)?),
            "environmentObstacle" if is_2020a => {
                scenario.environment_obstacles.push(self.read_environment_obstacle(node)?);
            }
            "phantomObstacle" => {
                return Err(self.doc.unsupported(node, "phantom obstacles (occupancy sets, set-based content)"));
            }
            "planningProblem" => scenario.planning_problems.push(self.read_planning_problem(node)?),
            _ => {
                return Err(self.doc.unsupported(
                    node,
                    format!("element <{name}> is not part of a CommonRoad {} scenario", self.version.as_str()),
                ));
            }
        }
        Ok(())
    }

    /// Records a reference of `node` (its `ref` attribute) for the final check and returns the id.
    fn reference(&mut self, node: Node<'_, '_>, kind: RefKind) -> Result<u64> {
        let id = self.doc.reference(node)?;
        let (line, column) = self.doc.position(node);
        self.pending.push(PendingRef { kind, id, line, column, element: node.tag_name().name().to_owned() });
        Ok(id)
    }

    /// Records all references among the children named `name`.
    fn references(&mut self, node: Node<'_, '_>, name: &str, kind: RefKind) -> Result<Vec<u64>> {
        children(node, name).map(|reference| self.reference(reference, kind)).collect()
    }

    fn read_lanelet(&mut self, node: Node<'_, 'input>) -> Result<Lanelet> {
        let doc = &self.doc;
        let id = doc.id_attribute(node, "id")?;
        let (left_node, right_node) = (doc.require(node, "leftBound")?, doc.require(node, "rightBound")?);
        let left_bound = self.read_bound(left_node)?;
        let right_bound = self.read_bound(right_node)?;
        if left_bound.len() != right_bound.len() {
            return Err(self.doc.invalid(
                node,
                format!(
                    "lanelet {id}: the left bound has {} points and the right bound {}; \
                     bounds are paired point by point",
                    left_bound.len(),
                    right_bound.len()
                ),
            ));
        }
        let left_line_marking = self.optional_marking(left_node)?;
        let right_line_marking = self.optional_marking(right_node)?;
        let predecessors = self.references(node, "predecessor", RefKind::Lanelet)?;
        let successors = self.references(node, "successor", RefKind::Lanelet)?;
        let adjacent_left = child(node, "adjacentLeft").map(|n| self.read_adjacent(n)).transpose()?;
        let adjacent_right = child(node, "adjacentRight").map(|n| self.read_adjacent(n)).transpose()?;
        let stop_line = child(node, "stopLine").map(|n| self.read_stop_line(n)).transpose()?;
        let lanelet_types = children(node, "laneletType")
            .map(|type_node| {
                let text = type_node.text().unwrap_or("").trim();
                LaneletType::from_name(text)
                    .ok_or_else(|| self.doc.invalid(type_node, format!("unknown lanelet type {text:?}")))
            })
            .collect::<Result<Vec<_>>>()?;
        let traffic_sign_refs = self.references(node, "trafficSignRef", RefKind::TrafficSign)?;
        let traffic_light_refs = self.references(node, "trafficLightRef", RefKind::TrafficLight)?;
        let speed_limit_mps = match child(node, "speedLimit") {
            Some(limit) if self.version == FormatVersion::V2018b => Some(self.positive(limit)?),
            Some(limit) => {
                return Err(self.doc.unsupported(limit, "<speedLimit> is 2018b; 2020a uses traffic signs"));
            }
            None => None,
        };
        Ok(Lanelet {
            id,
            left_bound,
            right_bound,
            left_line_marking,
            right_line_marking,
            predecessors,
            successors,
            adjacent_left,
            adjacent_right,
            stop_line,
            speed_limit_mps,
            lanelet_types,
            traffic_sign_refs,
            traffic_light_refs,
            source_line: self.doc.line(node),
        })
    }

    fn read_bound(&self, node: Node<'_, 'input>) -> Result<Vec<[f64; 2]>> {
        let points = self.doc.points(node)?;
        if points.len() < 2 {
            return Err(self
                .doc
                .invalid(node, format!("a bound needs at least 2 points, this one has {}", points.len())));
        }
        Ok(points)
    }

    fn positive(&self, node: Node<'_, '_>) -> Result<f64> {
        let value = self.doc.number(node)?;
        if value > 0.0 { Ok(value) } else { Err(self.doc.invalid(node, format!("{value} must be > 0"))) }
    }

    fn marking(&self, node: Node<'_, '_>) -> Result<LineMarking> {
        let text = node.text().unwrap_or("").trim();
        LineMarking::from_name(text).ok_or_else(|| self.doc.invalid(node, format!("unknown line marking {text:?}")))
    }

    fn optional_marking(&self, bound: Node<'_, '_>) -> Result<Option<LineMarking>> {
        child(bound, "lineMarking").map(|node| self.marking(node)).transpose()
    }

    fn read_adjacent(&mut self, node: Node<'_, '_>) -> Result<Adjacent> {
        let id = self.reference(node, RefKind::Lanelet)?;
        let same_direction = match self.doc.attribute(node, "drivingDir")? {
            "same" => true,
            "opposite" => false,
            other => {
                return Err(self
                    .doc
                    .invalid(node, format!("drivingDir is {other:?}, expected \"same\" or \"opposite\"")));
            }
        };
        Ok(Adjacent { id, same_direction })
    }

    fn read_stop_line(&mut self, node: Node<'_, 'input>) -> Result<StopLine> {
        let points = self.doc.points(node)?;
        let points = match points.as_slice() {
            [] => None,
            [start, end] => Some([*start, *end]),
            _ => return Err(self.doc.invalid(node, format!("a stop line has 0 or 2 points, not {}", points.len()))),
        };
        let line_marking = self.marking(self.doc.require(node, "lineMarking")?)?;
        self.references(node, "trafficSignRef", RefKind::TrafficSign)?;
        self.references(node, "trafficLightRef", RefKind::TrafficLight)?;
        Ok(StopLine { points, line_marking })
    }

    fn read_traffic_sign(&mut self, node: Node<'_, 'input>) -> Result<TrafficSign> {
        let id = self.doc.id_attribute(node, "id")?;
        let max_speed_id = max_speed_sign_id(&self.country_code);
        let mut elements = Vec::new();
        for element in children(node, "trafficSignElement") {
            let sign_node = self.doc.require(element, "trafficSignID")?;
            let sign_id = sign_node.text().unwrap_or("").trim().to_owned();
            let additional_values: Vec<String> = children(element, "additionalValue")
                .map(|value| value.text().unwrap_or("").trim().to_owned())
                .collect();
            if sign_id == max_speed_id {
                let value_node = self.doc.require(element, "additionalValue")?;
                let speed_mps = self.positive(value_node)?;
                let entry = self.sign_max_speed_mps.entry(id).or_insert(speed_mps);
                *entry = entry.min(speed_mps);
            }
            elements.push(TrafficSignElement { sign_id, additional_values });
        }
        if elements.is_empty() {
            return Err(self.doc.missing(node, "element <trafficSignElement>"));
        }
        let position_m = self.optional_point_position(node)?;
        let is_virtual = child(node, "virtual").map(|v| self.boolean(v)).transpose()?.unwrap_or(false);
        Ok(TrafficSign { id, elements, position_m, is_virtual, source_line: self.doc.line(node) })
    }

    /// An optional `<position><point>` child.
    fn optional_point_position(&self, node: Node<'_, 'input>) -> Result<Option<[f64; 2]>> {
        child(node, "position").map(|position| self.doc.point(self.doc.require(position, "point")?)).transpose()
    }

    fn boolean(&self, node: Node<'_, '_>) -> Result<bool> {
        match node.text().unwrap_or("").trim() {
            "true" | "1" => Ok(true),
            "false" | "0" => Ok(false),
            other => Err(self.doc.invalid(node, format!("{other:?} is not a boolean"))),
        }
    }

    fn read_traffic_light(&mut self, node: Node<'_, 'input>) -> Result<TrafficLight> {
        let id = self.doc.id_attribute(node, "id")?;
        let cycle_node = self.doc.require(node, "cycle")?;
        let cycle = children(cycle_node, "cycleElement")
            .map(|phase| {
                Ok(TrafficLightPhase {
                    duration_steps: self.doc.integer(self.doc.require(phase, "duration")?)?,
                    color: self.doc.require(phase, "color")?.text().unwrap_or("").trim().to_owned(),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let time_offset_steps =
            child(cycle_node, "timeOffset").map(|offset| self.doc.integer(offset)).transpose()?.unwrap_or(0);
        let position_m = self.optional_point_position(node)?;
        let active = child(node, "active").map(|a| self.boolean(a)).transpose()?.unwrap_or(true);
        Ok(TrafficLight { id, cycle, time_offset_steps, position_m, active, source_line: self.doc.line(node) })
    }

    fn read_intersection(&mut self, node: Node<'_, 'input>) -> Result<Intersection> {
        let id = self.doc.id_attribute(node, "id")?;
        let mut incomings = Vec::new();
        for incoming in children(node, "incoming") {
            incomings.push(Incoming {
                id: self.doc.id_attribute(incoming, "id")?,
                incoming_lanelets: self.references(incoming, "incomingLanelet", RefKind::Lanelet)?,
                successors_right: self.references(incoming, "successorsRight", RefKind::Lanelet)?,
                successors_straight: self.references(incoming, "successorsStraight", RefKind::Lanelet)?,
                successors_left: self.references(incoming, "successorsLeft", RefKind::Lanelet)?,
                is_left_of: child(incoming, "isLeftOf").map(|n| self.doc.reference(n)).transpose()?,
            });
        }
        Ok(Intersection { id, incomings, source_line: self.doc.line(node) })
    }

    /// Lanelet ids, sign ids and light ids must each be unique.
    fn check_unique_ids(&self, root: Node<'_, '_>, scenario: &Scenario) -> Result<()> {
        let groups: [(&str, Vec<u64>); 3] = [
            ("lanelet", scenario.lanelets.iter().map(|l| l.id).collect()),
            ("traffic sign", scenario.traffic_signs.iter().map(|s| s.id).collect()),
            ("traffic light", scenario.traffic_lights.iter().map(|l| l.id).collect()),
        ];
        for (kind, ids) in groups {
            let mut seen = HashSet::new();
            if let Some(duplicate) = ids.iter().find(|id| !seen.insert(**id)) {
                return Err(self.doc.invalid(root, format!("two {kind}s have the id {duplicate}")));
            }
        }
        Ok(())
    }

    fn check_references(&self, scenario: &Scenario) -> Result<()> {
        let lanelets: HashSet<u64> = scenario.lanelets.iter().map(|l| l.id).collect();
        let signs: HashSet<u64> = scenario.traffic_signs.iter().map(|s| s.id).collect();
        let lights: HashSet<u64> = scenario.traffic_lights.iter().map(|l| l.id).collect();
        for pending in &self.pending {
            let known = match pending.kind {
                RefKind::Lanelet => &lanelets,
                RefKind::TrafficSign => &signs,
                RefKind::TrafficLight => &lights,
            };
            if !known.contains(&pending.id) {
                return Err(Error::UnknownReference {
                    file: self.doc.file.to_owned(),
                    line: pending.line,
                    column: pending.column,
                    element: pending.element.clone(),
                    kind: pending.kind.name(),
                    id: pending.id,
                });
            }
        }
        Ok(())
    }

    /// 2020a: a lanelet's limit is the lowest max-speed sign it refers to.
    fn resolve_speed_limits(&self, scenario: &mut Scenario) {
        for lanelet in &mut scenario.lanelets {
            let from_signs = lanelet
                .traffic_sign_refs
                .iter()
                .filter_map(|sign| self.sign_max_speed_mps.get(sign).copied())
                .reduce(f64::min);
            if from_signs.is_some() {
                lanelet.speed_limit_mps = from_signs;
            }
        }
    }
}
