//! Property tests: a solution written and read back is the same solution; a generated scenario
//! written by the small test-only writer below and read back is the same scenario (both
//! versions); and any perturbation of a valid file gives a result or an error, never a panic.

use std::fmt::Write as _;

use commonroad::{
    Adjacent, CostFunction, DynamicObstacle, FormatVersion, GoalPosition, GoalState, InitialState, Interval, KsState,
    Lanelet, LaneletType, LineMarking, ObstacleType, PlanningProblem, Scenario, Shape, Solution, State, StaticObstacle,
    TrafficSign, TrafficSignElement, VehicleModel, VehicleType, parse_scenario, parse_solution, write_solution,
};
use proptest::prelude::*;

fn coordinate() -> impl Strategy<Value = f64> {
    -1.0e4..1.0e4f64
}

fn point() -> impl Strategy<Value = [f64; 2]> {
    [coordinate(), coordinate()]
}

fn positive() -> impl Strategy<Value = f64> {
    0.01..100.0f64
}

fn ks_state() -> impl Strategy<Value = KsState> {
    (0u32..10_000, any::<f64>(), coordinate(), -1.0..1.0f64, -20.0..60.0f64, -7.0..7.0f64)
        .prop_filter("finite", |(_, x, ..)| x.is_finite())
        .prop_map(|(time_step, x_m, y_m, steering_angle_rad, velocity_mps, orientation_rad)| KsState {
            time_step,
            x_m,
            y_m,
            steering_angle_rad,
            velocity_mps,
            orientation_rad,
        })
}

fn solution() -> impl Strategy<Value = Solution> {
    (
        "[A-Z]{3}_[A-Za-z0-9]{1,10}-[0-9]{1,2}_[0-9]{1,2}_T-[0-9]{1,2}",
        prop::sample::select(vec![FormatVersion::V2018b, FormatVersion::V2020a]),
        prop::sample::select(VehicleType::ALL.to_vec()),
        prop::sample::select(CostFunction::ALL.to_vec()),
        any::<u64>(),
        prop::collection::vec(ks_state(), 1..30),
    )
        .prop_map(|(scenario_id, format_version, vehicle_type, cost_function, planning_problem_id, states)| {
            Solution {
                scenario_id,
                format_version,
                vehicle_model: VehicleModel::Ks,
                vehicle_type,
                cost_function,
                planning_problem_id,
                states,
            }
        })
}

/// A lanelet's geometry and attributes before ids are tied together.
fn lanelet(id: u64, count: usize, lanelet_count: u64, version: FormatVersion) -> impl Strategy<Value = Lanelet> {
    let is_2020a = version == FormatVersion::V2020a;
    let markings = prop::sample::select(LineMarking::ALL.to_vec());
    (
        prop::collection::vec(point(), count),
        prop::collection::vec(point(), count),
        prop::option::of((0..lanelet_count, any::<bool>())),
        prop::option::of(positive()),
        (prop::option::of(markings.clone()), prop::option::of(markings)),
        prop::sample::select(LaneletType::ALL.to_vec()),
    )
        .prop_map(
            move |(left_bound, right_bound, adjacent, speed, (left_marking, right_marking), lanelet_type)| Lanelet {
                id,
                left_bound,
                right_bound,
                left_line_marking: left_marking.filter(|_| is_2020a),
                right_line_marking: right_marking.filter(|_| is_2020a),
                predecessors: Vec::new(),
                successors: Vec::new(),
                adjacent_left: adjacent.map(|(index, same_direction)| Adjacent { id: index + 1, same_direction }),
                adjacent_right: None,
                stop_line: None,
                speed_limit_mps: speed,
                lanelet_types: if is_2020a { vec![lanelet_type] } else { Vec::new() },
                traffic_sign_refs: Vec::new(),
                traffic_light_refs: Vec::new(),
                source_line: 0,
            },
        )
}

fn shape() -> impl Strategy<Value = Shape> {
    prop_oneof![
        (positive(), positive(), point(), -3.0..3.0f64).prop_map(|(length_m, width_m, center_m, orientation_rad)| {
            Shape::Rectangle { length_m, width_m, center_m, orientation_rad }
        }),
        (positive(), point()).prop_map(|(radius_m, center_m)| Shape::Circle { radius_m, center_m }),
        prop::collection::vec(point(), 3..6).prop_map(|vertices_m| Shape::Polygon { vertices_m }),
    ]
}

fn state(time_step: u32, moving: bool) -> impl Strategy<Value = State> {
    (point(), -3.0..3.0f64, positive(), prop::option::of(-5.0..5.0f64)).prop_map(
        move |(position_m, orientation_rad, velocity, acceleration)| State {
            time_step,
            position_m,
            orientation_rad,
            velocity_mps: moving.then_some(velocity),
            acceleration_mps2: acceleration.filter(|_| moving),
            yaw_rate_radps: None,
            slip_angle_rad: None,
        },
    )
}

fn obstacle_type() -> impl Strategy<Value = ObstacleType> {
    prop::sample::select(vec![ObstacleType::Car, ObstacleType::Truck, ObstacleType::Unknown, ObstacleType::Bus])
}

fn dynamic_obstacle(id: u64) -> impl Strategy<Value = DynamicObstacle> {
    (obstacle_type(), shape(), state(0, true), prop::collection::vec(state(0, true), 0..6)).prop_map(
        move |(obstacle_type, shape, initial_state, mut trajectory)| {
            for (index, state) in trajectory.iter_mut().enumerate() {
                state.time_step = u32::try_from(index).expect("short") + 1;
            }
            DynamicObstacle { id, obstacle_type, shape, initial_state, trajectory, source_line: 0 }
        },
    )
}

fn goal(lanelet_count: u64) -> impl Strategy<Value = GoalState> {
    let position = prop_oneof![
        prop::collection::vec(shape(), 1..3).prop_map(GoalPosition::Shapes),
        prop::collection::vec(1..=lanelet_count, 1..3).prop_map(GoalPosition::Lanelets),
    ];
    let interval = |low: f64, high: f64| {
        (low..high, 0.0..10.0f64).prop_map(|(start, width)| Interval { start, end: start + width })
    };
    (
        (0u32..100, 0u32..50),
        prop::option::of(position),
        prop::option::of(interval(-3.0, 3.0)),
        prop::option::of(interval(0.0, 30.0)),
    )
        .prop_map(|((start, width), position, orientation_rad, velocity_mps)| GoalState {
            time_step: Interval { start, end: start + width },
            position,
            orientation_rad,
            velocity_mps,
        })
}

fn scenario() -> impl Strategy<Value = Scenario> {
    (prop::sample::select(vec![FormatVersion::V2018b, FormatVersion::V2020a]), 1usize..4, 2usize..6)
        .prop_flat_map(|(version, lanelet_count, points)| {
            let lanelets: Vec<_> =
                (1..=lanelet_count as u64).map(|id| lanelet(id, points, lanelet_count as u64, version)).collect();
            (
                Just(version),
                lanelets,
                prop::collection::vec((obstacle_type(), shape(), state(0, false)), 0..3),
                prop::collection::vec(Just(()), 0..3).prop_flat_map(|n| {
                    (0..n.len() as u64).map(|index| dynamic_obstacle(200 + index)).collect::<Vec<_>>()
                }),
                (point(), -3.0..3.0f64, 0.0..40.0f64, prop::collection::vec(goal(lanelet_count as u64), 1..3)),
            )
        })
        .prop_map(
            |(
                version,
                lanelets,
                statics,
                dynamic_obstacles,
                (position_m, orientation_rad, velocity_mps, goal_states),
            )| {
                let mut scenario = Scenario {
                    id: "ZAM_Prop-1_1_T-1".to_owned(),
                    version,
                    time_step_s: 0.1,
                    lanelets,
                    traffic_signs: Vec::new(),
                    traffic_lights: Vec::new(),
                    intersections: Vec::new(),
                    static_obstacles: statics
                        .into_iter()
                        .enumerate()
                        .map(|(index, (obstacle_type, shape, initial_state))| StaticObstacle {
                            id: 100 + index as u64,
                            obstacle_type,
                            shape,
                            initial_state,
                            source_line: 0,
                        })
                        .collect(),
                    dynamic_obstacles,
                    environment_obstacles: Vec::new(),
                    planning_problems: vec![PlanningProblem {
                        id: 1,
                        initial_state: InitialState {
                            time_step: 0,
                            position_m,
                            orientation_rad,
                            velocity_mps,
                            yaw_rate_radps: 0.0,
                            slip_angle_rad: 0.0,
                            acceleration_mps2: None,
                        },
                        goal_states,
                        source_line: 0,
                    }],
                    source_file: "generated.xml".to_owned(),
                };
                link(&mut scenario);
                scenario
            },
        )
}

/// Chains the lanelets (each leads into the next) and, in 2020a, turns speed limits into signs.
fn link(scenario: &mut Scenario) {
    let count = scenario.lanelets.len() as u64;
    for lanelet in &mut scenario.lanelets {
        if lanelet.id > 1 {
            lanelet.predecessors.push(lanelet.id - 1);
        }
        if lanelet.id < count {
            lanelet.successors.push(lanelet.id + 1);
        }
        if scenario.version == FormatVersion::V2020a
            && let Some(limit_mps) = lanelet.speed_limit_mps
        {
            let sign_id = 1000 + lanelet.id;
            lanelet.traffic_sign_refs.push(sign_id);
            scenario.traffic_signs.push(TrafficSign {
                id: sign_id,
                elements: vec![TrafficSignElement {
                    sign_id: "274".to_owned(),
                    additional_values: vec![format!("{limit_mps:?}")],
                }],
                position_m: None,
                is_virtual: false,
                source_line: 0,
            });
        }
    }
}

// ---- the test-only scenario writer -------------------------------------------------------

fn write_point(out: &mut String, tag: &str, [x, y]: [f64; 2]) {
    let _ = write!(out, "<{tag}><x>{x:?}</x><y>{y:?}</y></{tag}>");
}

fn write_shape(out: &mut String, shape: &Shape) {
    match shape {
        Shape::Rectangle { length_m, width_m, center_m, orientation_rad } => {
            let _ = write!(
                out,
                "<rectangle><length>{length_m:?}</length><width>{width_m:?}</width><orientation>{orientation_rad:?}</orientation>"
            );
            write_point(out, "center", *center_m);
            out.push_str("</rectangle>");
        }
        Shape::Circle { radius_m, center_m } => {
            let _ = write!(out, "<circle><radius>{radius_m:?}</radius>");
            write_point(out, "center", *center_m);
            out.push_str("</circle>");
        }
        Shape::Polygon { vertices_m } => {
            out.push_str("<polygon>");
            vertices_m.iter().for_each(|vertex| write_point(out, "point", *vertex));
            out.push_str("</polygon>");
        }
    }
}

fn write_state(out: &mut String, tag: &str, state: &State) {
    let _ = write!(out, "<{tag}><position>");
    write_point(out, "point", state.position_m);
    let _ = write!(
        out,
        "</position><orientation><exact>{:?}</exact></orientation><time><exact>{}</exact></time>",
        state.orientation_rad, state.time_step
    );
    if let Some(velocity) = state.velocity_mps {
        let _ = write!(out, "<velocity><exact>{velocity:?}</exact></velocity>");
    }
    if let Some(acceleration) = state.acceleration_mps2 {
        let _ = write!(out, "<acceleration><exact>{acceleration:?}</exact></acceleration>");
    }
    let _ = writeln!(out, "</{tag}>");
}

fn write_lanelet(out: &mut String, lanelet: &Lanelet, version: FormatVersion) {
    let _ = writeln!(out, "  <lanelet id=\"{}\">", lanelet.id);
    for (tag, bound, marking) in [
        ("leftBound", &lanelet.left_bound, lanelet.left_line_marking),
        ("rightBound", &lanelet.right_bound, lanelet.right_line_marking),
    ] {
        let _ = write!(out, "    <{tag}>");
        bound.iter().for_each(|point| write_point(out, "point", *point));
        if let Some(marking) = marking {
            let _ = write!(out, "<lineMarking>{}</lineMarking>", marking.as_str());
        }
        let _ = writeln!(out, "</{tag}>");
    }
    lanelet.predecessors.iter().for_each(|id| {
        let _ = writeln!(out, "    <predecessor ref=\"{id}\"/>");
    });
    lanelet.successors.iter().for_each(|id| {
        let _ = writeln!(out, "    <successor ref=\"{id}\"/>");
    });
    if let Some(Adjacent { id, same_direction }) = lanelet.adjacent_left {
        let direction = if same_direction { "same" } else { "opposite" };
        let _ = writeln!(out, "    <adjacentLeft ref=\"{id}\" drivingDir=\"{direction}\"/>");
    }
    lanelet.lanelet_types.iter().for_each(|kind| {
        let _ = writeln!(out, "    <laneletType>{}</laneletType>", kind.as_str());
    });
    lanelet.traffic_sign_refs.iter().for_each(|id| {
        let _ = writeln!(out, "    <trafficSignRef ref=\"{id}\"/>");
    });
    if let (FormatVersion::V2018b, Some(limit)) = (version, lanelet.speed_limit_mps) {
        let _ = writeln!(out, "    <speedLimit>{limit:?}</speedLimit>");
    }
    out.push_str("  </lanelet>\n");
}

fn write_goal(out: &mut String, goal: &GoalState) {
    out.push_str("    <goalState>");
    let _ = write!(
        out,
        "<time><intervalStart>{}</intervalStart><intervalEnd>{}</intervalEnd></time>",
        goal.time_step.start, goal.time_step.end
    );
    match &goal.position {
        Some(GoalPosition::Shapes(shapes)) => {
            out.push_str("<position>");
            shapes.iter().for_each(|shape| write_shape(out, shape));
            out.push_str("</position>");
        }
        Some(GoalPosition::Lanelets(ids)) => {
            out.push_str("<position>");
            ids.iter().for_each(|id| {
                let _ = write!(out, "<lanelet ref=\"{id}\"/>");
            });
            out.push_str("</position>");
        }
        None => {}
    }
    for (tag, interval) in [("orientation", goal.orientation_rad), ("velocity", goal.velocity_mps)] {
        if let Some(Interval { start, end }) = interval {
            let _ = write!(
                out,
                "<{tag}><intervalStart>{start:?}</intervalStart><intervalEnd>{end:?}</intervalEnd></{tag}>"
            );
        }
    }
    out.push_str("</goalState>\n");
}

/// Writes a scenario in its version's form (enough of the format for the generated scenarios).
fn write_scenario(scenario: &Scenario) -> String {
    let version = scenario.version;
    let is_2020a = version == FormatVersion::V2020a;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<commonRoad commonRoadVersion=\"{}\" benchmarkID=\"{}\" timeStepSize=\"{:?}\">",
        version.as_str(),
        scenario.id,
        scenario.time_step_s
    );
    if is_2020a {
        out.push_str("  <location><geoNameId>-999</geoNameId><gpsLatitude>999</gpsLatitude><gpsLongitude>999</gpsLongitude></location>\n  <scenarioTags><highway/></scenarioTags>\n");
    }
    scenario.lanelets.iter().for_each(|lanelet| write_lanelet(&mut out, lanelet, version));
    for sign in &scenario.traffic_signs {
        let _ = write!(out, "  <trafficSign id=\"{}\">", sign.id);
        for element in &sign.elements {
            let _ = write!(out, "<trafficSignElement><trafficSignID>{}</trafficSignID>", element.sign_id);
            element.additional_values.iter().for_each(|value| {
                let _ = write!(out, "<additionalValue>{value}</additionalValue>");
            });
            out.push_str("</trafficSignElement>");
        }
        out.push_str("</trafficSign>\n");
    }
    let (static_tag, dynamic_tag) =
        if is_2020a { ("staticObstacle", "dynamicObstacle") } else { ("obstacle", "obstacle") };
    let role = |role: &str| if is_2020a { String::new() } else { format!("<role>{role}</role>") };
    for obstacle in &scenario.static_obstacles {
        let _ = write!(
            out,
            "  <{static_tag} id=\"{}\">{}<type>{}</type><shape>",
            obstacle.id,
            role("static"),
            obstacle.obstacle_type.as_str()
        );
        write_shape(&mut out, &obstacle.shape);
        out.push_str("</shape>");
        write_state(&mut out, "initialState", &obstacle.initial_state);
        let _ = writeln!(out, "</{static_tag}>");
    }
    for obstacle in &scenario.dynamic_obstacles {
        let _ = write!(
            out,
            "  <{dynamic_tag} id=\"{}\">{}<type>{}</type><shape>",
            obstacle.id,
            role("dynamic"),
            obstacle.obstacle_type.as_str()
        );
        write_shape(&mut out, &obstacle.shape);
        out.push_str("</shape>");
        write_state(&mut out, "initialState", &obstacle.initial_state);
        out.push_str("<trajectory>\n");
        obstacle.trajectory.iter().for_each(|state| write_state(&mut out, "state", state));
        let _ = writeln!(out, "</trajectory></{dynamic_tag}>");
    }
    for problem in &scenario.planning_problems {
        let initial = &problem.initial_state;
        let _ = writeln!(out, "  <planningProblem id=\"{}\">", problem.id);
        let state = State {
            time_step: initial.time_step,
            position_m: initial.position_m,
            orientation_rad: initial.orientation_rad,
            velocity_mps: Some(initial.velocity_mps),
            acceleration_mps2: initial.acceleration_mps2,
            yaw_rate_radps: None,
            slip_angle_rad: None,
        };
        write_state(&mut out, "initialState", &state);
        let inject = format!(
            "<yawRate><exact>{:?}</exact></yawRate><slipAngle><exact>{:?}</exact></slipAngle></initialState>",
            initial.yaw_rate_radps, initial.slip_angle_rad
        );
        let at = out.rfind("</initialState>").expect("just written");
        out.replace_range(at.., &format!("{inject}\n"));
        problem.goal_states.iter().for_each(|goal| write_goal(&mut out, goal));
        out.push_str("  </planningProblem>\n");
    }
    out.push_str("</commonRoad>\n");
    out
}

/// The read scenario with its source lines cleared, to compare with a generated one.
fn without_lines(mut scenario: Scenario) -> Scenario {
    scenario.lanelets.iter_mut().for_each(|l| l.source_line = 0);
    scenario.traffic_signs.iter_mut().for_each(|s| s.source_line = 0);
    scenario.static_obstacles.iter_mut().for_each(|o| o.source_line = 0);
    scenario.dynamic_obstacles.iter_mut().for_each(|o| o.source_line = 0);
    scenario.planning_problems.iter_mut().for_each(|p| p.source_line = 0);
    scenario
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn solution_write_then_read_is_identity(solution in solution()) {
        let text = write_solution(&solution).expect("a KS solution with finite values writes");
        let read = parse_solution(&text, "solution.xml").expect("the written solution reads");
        prop_assert_eq!(read, solution);
    }

    #[test]
    fn generated_scenario_write_then_read_is_identity(scenario in scenario()) {
        let text = write_scenario(&scenario);
        let read = parse_scenario(&text, "generated.xml").map_err(|error| TestCaseError::fail(format!("{error}\n{text}")))?;
        prop_assert_eq!(without_lines(read), scenario);
    }

    #[test]
    fn perturbed_files_never_panic(
        scenario in scenario(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), 0usize..40, prop::sample::select(vec!["", "<", ">", "/", "\"", "NaN", "-", "<x>", "</point>", "&", "9e999", " ref=\"77\""])), 1..4),
    ) {
        let mut text = write_scenario(&scenario);
        for (at, length, insert) in edits {
            let start = at.index(text.len());
            let start = (0..=start).rev().find(|i| text.is_char_boundary(*i)).unwrap_or(0);
            let end = (start + length).min(text.len());
            let end = (end..=text.len()).find(|i| text.is_char_boundary(*i)).unwrap_or(text.len());
            text.replace_range(start..end, insert);
        }
        if let Err(error) = parse_scenario(&text, "perturbed.xml") {
            prop_assert_eq!(error.file(), Some("perturbed.xml"));
            prop_assert!(error.line().is_some());
        }
    }
}
