//! The 2020a reader on one small scenario that holds every element it represents (line markings,
//! neighbours, stop lines, signs with positions and `virtual`, traffic lights, intersections,
//! static, dynamic and environment obstacles, goal shapes and intervals): the whole `Scenario`
//! is compared with the expected value, source lines included.

use commonroad::{
    Adjacent, DynamicObstacle, EnvironmentObstacle, FormatVersion, GoalPosition, GoalState, Incoming, InitialState,
    Intersection, Interval, Lanelet, LaneletType, LineMarking, ObstacleType, PlanningProblem, Scenario, Shape, State,
    StaticObstacle, StopLine, TrafficLight, TrafficLightPhase, TrafficSign, TrafficSignElement, parse_scenario,
};

const FILE: &str = "full.xml";

const FULL: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<commonRoad commonRoadVersion="2020a" benchmarkID="DEU_Full-1_1_T-1" timeStepSize="0.04">
  <location><geoNameId>2867714</geoNameId><gpsLatitude>48.1</gpsLatitude><gpsLongitude>11.6</gpsLongitude></location>
  <scenarioTags><urban/><intersection/></scenarioTags>
  <lanelet id="1">
    <leftBound><point><x>0</x><y>3</y></point><point><x>20</x><y>3</y></point><lineMarking>solid</lineMarking></leftBound>
    <rightBound><point><x>0</x><y>0</y></point><point><x>20</x><y>0</y></point><lineMarking>dashed</lineMarking></rightBound>
    <successor ref="2"/>
    <adjacentLeft ref="3" drivingDir="opposite"/>
    <stopLine><point><x>20</x><y>3</y></point><point><x>20</x><y>0</y></point><lineMarking>broad_solid</lineMarking><trafficLightRef ref="40"/></stopLine>
    <laneletType>urban</laneletType>
    <laneletType>intersection</laneletType>
    <trafficSignRef ref="30"/>
    <trafficLightRef ref="40"/>
  </lanelet>
  <lanelet id="2">
    <leftBound><point><x>20</x><y>3</y></point><point><x>30</x><y>3</y></point><point><x>40</x><y>3</y></point></leftBound>
    <rightBound><point><x>20</x><y>0</y></point><point><x>30</x><y>0</y></point><point><x>40</x><y>0</y></point></rightBound>
    <predecessor ref="1"/>
    <adjacentRight ref="3" drivingDir="same"/>
    <stopLine><lineMarking>solid</lineMarking><trafficSignRef ref="31"/></stopLine>
    <laneletType>country</laneletType>
    <trafficSignRef ref="31"/>
    <trafficSignRef ref="32"/>
  </lanelet>
  <lanelet id="3">
    <leftBound><point><x>20</x><y>0</y></point><point><x>0</x><y>0</y></point></leftBound>
    <rightBound><point><x>20</x><y>-3</y></point><point><x>0</x><y>-3</y></point></rightBound>
    <adjacentLeft ref="1" drivingDir="opposite"/>
    <laneletType>urban</laneletType>
    <trafficSignRef ref="32"/>
  </lanelet>
  <trafficSign id="30">
    <trafficSignElement><trafficSignID>274</trafficSignID><additionalValue>13.9</additionalValue></trafficSignElement>
    <trafficSignElement><trafficSignID>206</trafficSignID></trafficSignElement>
    <trafficSignElement><trafficSignID>274</trafficSignID><additionalValue>8.25</additionalValue></trafficSignElement>
    <position><point><x>20.5</x><y>3.5</y></point></position>
    <virtual>true</virtual>
  </trafficSign>
  <trafficSign id="31">
    <trafficSignElement><trafficSignID>274</trafficSignID><additionalValue>22.5</additionalValue></trafficSignElement>
    <virtual>0</virtual>
  </trafficSign>
  <trafficSign id="32">
    <trafficSignElement><trafficSignID>274</trafficSignID><additionalValue>16.75</additionalValue></trafficSignElement>
    <trafficSignElement><trafficSignID>1020-30</trafficSignID><additionalValue> a </additionalValue><additionalValue>b</additionalValue></trafficSignElement>
  </trafficSign>
  <trafficLight id="40">
    <cycle>
      <cycleElement><duration>30</duration><color>red</color></cycleElement>
      <cycleElement><duration>25</duration><color>green</color></cycleElement>
      <cycleElement><duration>5</duration><color>yellow</color></cycleElement>
      <timeOffset>7</timeOffset>
    </cycle>
    <position><point><x>20</x><y>-1</y></point></position>
    <active>false</active>
  </trafficLight>
  <trafficLight id="41">
    <cycle><cycleElement><duration>12</duration><color>inactive</color></cycleElement></cycle>
  </trafficLight>
  <trafficLight id="42">
    <cycle><cycleElement><duration>3</duration><color>redYellow</color></cycleElement></cycle>
    <active>1</active>
  </trafficLight>
  <intersection id="50">
    <incoming id="51">
      <incomingLanelet ref="1"/>
      <successorsRight ref="3"/>
      <successorsStraight ref="2"/>
      <successorsLeft ref="3"/>
      <successorsLeft ref="2"/>
      <isLeftOf ref="52"/>
    </incoming>
    <incoming id="52">
      <incomingLanelet ref="3"/>
    </incoming>
  </intersection>
  <staticObstacle id="60">
    <type>parkedVehicle</type>
    <shape><circle><radius>1.5</radius><center><x>0.5</x><y>-0.25</y></center></circle></shape>
    <initialState><position><point><x>10</x><y>1.5</y></point></position><orientation><exact>0.2</exact></orientation><time><exact>0</exact></time></initialState>
  </staticObstacle>
  <dynamicObstacle id="61">
    <type>bicycle</type>
    <shape><polygon><point><x>-1</x><y>-0.5</y></point><point><x>1</x><y>-0.5</y></point><point><x>0</x><y>0.5</y></point></polygon></shape>
    <initialState><position><point><x>2</x><y>1</y></point></position><orientation><exact>0.1</exact></orientation><time><exact>2</exact></time><velocity><exact>4</exact></velocity><acceleration><exact>0.5</exact></acceleration><yawRate><exact>0.01</exact></yawRate><slipAngle><exact>-0.02</exact></slipAngle></initialState>
    <trajectory>
      <state><time><exact>3</exact></time><orientation><exact>0.125</exact></orientation><position><point><x>2.25</x><y>1</y><z>7</z></point></position><velocity><exact>4.5</exact></velocity></state>
      <state><position><point><x>2.5</x><y>1.125</y></point></position><orientation><exact>0.15</exact></orientation><time><exact>4</exact></time><yawRate><exact>0.03</exact></yawRate><slipAngle><exact>0.04</exact></slipAngle><acceleration><exact>-1.5</exact></acceleration></state>
    </trajectory>
  </dynamicObstacle>
  <environmentObstacle id="70">
    <type>building</type>
    <shape><rectangle><length>8</length><width>6</width><center><x>30</x><y>10</y></center><orientation>0.5</orientation></rectangle></shape>
  </environmentObstacle>
  <planningProblem id="80">
    <initialState><position><point><x>1</x><y>1.5</y></point></position><orientation><exact>0.05</exact></orientation><time><exact>0</exact></time><velocity><exact>8</exact></velocity><acceleration><exact>0.75</exact></acceleration></initialState>
    <goalState>
      <time><exact>60</exact></time>
      <position><polygon><point><x>30</x><y>0</y></point><point><x>40</x><y>0</y></point><point><x>40</x><y>3</y></point></polygon><circle><radius>2</radius><center><x>35</x><y>1.5</y></center></circle></position>
      <orientation><exact>0.25</exact></orientation>
      <velocity><intervalStart>2</intervalStart><intervalEnd>9.5</intervalEnd></velocity>
    </goalState>
    <goalState><time><intervalStart>40</intervalStart><intervalEnd>80</intervalEnd></time><position><lanelet ref="2"/><lanelet ref="1"/></position></goalState>
  </planningProblem>
</commonRoad>
"#;

/// The 1-based line of the first occurrence of `needle`.
fn line_of(needle: &str) -> u32 {
    let at = FULL.find(needle).unwrap_or_else(|| panic!("{needle:?} is in the text"));
    u32::try_from(FULL[..at].matches('\n').count() + 1).expect("a short text")
}

fn bound(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    points.to_vec()
}

fn state(time_step: u32, position_m: [f64; 2], orientation_rad: f64) -> State {
    State {
        time_step,
        position_m,
        orientation_rad,
        velocity_mps: None,
        acceleration_mps2: None,
        yaw_rate_radps: None,
        slip_angle_rad: None,
    }
}

fn sign_element(sign_id: &str, values: &[&str]) -> TrafficSignElement {
    TrafficSignElement {
        sign_id: sign_id.to_owned(),
        additional_values: values.iter().map(|v| (*v).to_owned()).collect(),
    }
}

fn phase(duration_steps: u32, color: &str) -> TrafficLightPhase {
    TrafficLightPhase { duration_steps, color: color.to_owned() }
}

fn lanelets() -> Vec<Lanelet> {
    let lanelet_1 = Lanelet {
        id: 1,
        left_bound: bound(&[[0.0, 3.0], [20.0, 3.0]]),
        right_bound: bound(&[[0.0, 0.0], [20.0, 0.0]]),
        left_line_marking: Some(LineMarking::Solid),
        right_line_marking: Some(LineMarking::Dashed),
        predecessors: vec![],
        successors: vec![2],
        adjacent_left: Some(Adjacent { id: 3, same_direction: false }),
        adjacent_right: None,
        stop_line: Some(StopLine { points: Some([[20.0, 3.0], [20.0, 0.0]]), line_marking: LineMarking::BroadSolid }),
        // Sign 30 carries two max-speed elements: the lower one counts.
        speed_limit_mps: Some(8.25),
        lanelet_types: vec![LaneletType::Urban, LaneletType::Intersection],
        traffic_sign_refs: vec![30],
        traffic_light_refs: vec![40],
        source_line: line_of(r#"<lanelet id="1">"#),
    };
    let lanelet_2 = Lanelet {
        id: 2,
        left_bound: bound(&[[20.0, 3.0], [30.0, 3.0], [40.0, 3.0]]),
        right_bound: bound(&[[20.0, 0.0], [30.0, 0.0], [40.0, 0.0]]),
        left_line_marking: None,
        right_line_marking: None,
        predecessors: vec![1],
        successors: vec![],
        adjacent_left: None,
        adjacent_right: Some(Adjacent { id: 3, same_direction: true }),
        stop_line: Some(StopLine { points: None, line_marking: LineMarking::Solid }),
        // Signs 31 (22.5) and 32 (16.75): the lowest of the lanelet's signs.
        speed_limit_mps: Some(16.75),
        lanelet_types: vec![LaneletType::Country],
        traffic_sign_refs: vec![31, 32],
        traffic_light_refs: vec![],
        source_line: line_of(r#"<lanelet id="2">"#),
    };
    let lanelet_3 = Lanelet {
        id: 3,
        left_bound: bound(&[[20.0, 0.0], [0.0, 0.0]]),
        right_bound: bound(&[[20.0, -3.0], [0.0, -3.0]]),
        left_line_marking: None,
        right_line_marking: None,
        predecessors: vec![],
        successors: vec![],
        adjacent_left: Some(Adjacent { id: 1, same_direction: false }),
        adjacent_right: None,
        stop_line: None,
        speed_limit_mps: Some(16.75),
        lanelet_types: vec![LaneletType::Urban],
        traffic_sign_refs: vec![32],
        traffic_light_refs: vec![],
        source_line: line_of(r#"<lanelet id="3">"#),
    };
    vec![lanelet_1, lanelet_2, lanelet_3]
}

fn signs_and_lights() -> (Vec<TrafficSign>, Vec<TrafficLight>) {
    let signs = vec![
        TrafficSign {
            id: 30,
            elements: vec![sign_element("274", &["13.9"]), sign_element("206", &[]), sign_element("274", &["8.25"])],
            position_m: Some([20.5, 3.5]),
            is_virtual: true,
            source_line: line_of(r#"<trafficSign id="30">"#),
        },
        TrafficSign {
            id: 31,
            elements: vec![sign_element("274", &["22.5"])],
            position_m: None,
            is_virtual: false,
            source_line: line_of(r#"<trafficSign id="31">"#),
        },
        TrafficSign {
            id: 32,
            elements: vec![sign_element("274", &["16.75"]), sign_element("1020-30", &["a", "b"])],
            position_m: None,
            is_virtual: false,
            source_line: line_of(r#"<trafficSign id="32">"#),
        },
    ];
    let lights = vec![
        TrafficLight {
            id: 40,
            cycle: vec![phase(30, "red"), phase(25, "green"), phase(5, "yellow")],
            time_offset_steps: 7,
            position_m: Some([20.0, -1.0]),
            active: false,
            source_line: line_of(r#"<trafficLight id="40">"#),
        },
        TrafficLight {
            id: 41,
            cycle: vec![phase(12, "inactive")],
            time_offset_steps: 0,
            position_m: None,
            active: true,
            source_line: line_of(r#"<trafficLight id="41">"#),
        },
        TrafficLight {
            id: 42,
            cycle: vec![phase(3, "redYellow")],
            time_offset_steps: 0,
            position_m: None,
            active: true,
            source_line: line_of(r#"<trafficLight id="42">"#),
        },
    ];
    (signs, lights)
}

fn obstacles() -> (Vec<StaticObstacle>, Vec<DynamicObstacle>, Vec<EnvironmentObstacle>) {
    let parked = StaticObstacle {
        id: 60,
        obstacle_type: ObstacleType::ParkedVehicle,
        shape: Shape::Circle { radius_m: 1.5, center_m: [0.5, -0.25] },
        initial_state: state(0, [10.0, 1.5], 0.2),
        source_line: line_of(r#"<staticObstacle id="60">"#),
    };
    let bicycle = DynamicObstacle {
        id: 61,
        obstacle_type: ObstacleType::Bicycle,
        shape: Shape::Polygon { vertices_m: vec![[-1.0, -0.5], [1.0, -0.5], [0.0, 0.5]] },
        initial_state: State {
            velocity_mps: Some(4.0),
            acceleration_mps2: Some(0.5),
            yaw_rate_radps: Some(0.01),
            slip_angle_rad: Some(-0.02),
            ..state(2, [2.0, 1.0], 0.1)
        },
        trajectory: vec![
            State { velocity_mps: Some(4.5), ..state(3, [2.25, 1.0], 0.125) },
            State {
                acceleration_mps2: Some(-1.5),
                yaw_rate_radps: Some(0.03),
                slip_angle_rad: Some(0.04),
                ..state(4, [2.5, 1.125], 0.15)
            },
        ],
        source_line: line_of(r#"<dynamicObstacle id="61">"#),
    };
    let building = EnvironmentObstacle {
        id: 70,
        obstacle_type: ObstacleType::Building,
        shape: Shape::Rectangle { length_m: 8.0, width_m: 6.0, center_m: [30.0, 10.0], orientation_rad: 0.5 },
        source_line: line_of(r#"<environmentObstacle id="70">"#),
    };
    (vec![parked], vec![bicycle], vec![building])
}

fn planning_problem() -> PlanningProblem {
    PlanningProblem {
        id: 80,
        initial_state: InitialState {
            time_step: 0,
            position_m: [1.0, 1.5],
            orientation_rad: 0.05,
            velocity_mps: 8.0,
            // Left out in the file: 0, as commonroad-io fills them.
            yaw_rate_radps: 0.0,
            slip_angle_rad: 0.0,
            acceleration_mps2: Some(0.75),
        },
        goal_states: vec![
            GoalState {
                time_step: Interval { start: 60, end: 60 },
                position: Some(GoalPosition::Shapes(vec![
                    Shape::Polygon { vertices_m: vec![[30.0, 0.0], [40.0, 0.0], [40.0, 3.0]] },
                    Shape::Circle { radius_m: 2.0, center_m: [35.0, 1.5] },
                ])),
                orientation_rad: Some(Interval { start: 0.25, end: 0.25 }),
                velocity_mps: Some(Interval { start: 2.0, end: 9.5 }),
            },
            GoalState {
                time_step: Interval { start: 40, end: 80 },
                position: Some(GoalPosition::Lanelets(vec![2, 1])),
                orientation_rad: None,
                velocity_mps: None,
            },
        ],
        source_line: line_of(r#"<planningProblem id="80">"#),
    }
}

fn expected() -> Scenario {
    let (traffic_signs, traffic_lights) = signs_and_lights();
    let (static_obstacles, dynamic_obstacles, environment_obstacles) = obstacles();
    let incoming_51 = Incoming {
        id: 51,
        incoming_lanelets: vec![1],
        successors_right: vec![3],
        successors_straight: vec![2],
        successors_left: vec![3, 2],
        is_left_of: Some(52),
    };
    let incoming_52 = Incoming {
        id: 52,
        incoming_lanelets: vec![3],
        successors_right: vec![],
        successors_straight: vec![],
        successors_left: vec![],
        is_left_of: None,
    };
    Scenario {
        id: "DEU_Full-1_1_T-1".to_owned(),
        version: FormatVersion::V2020a,
        time_step_s: 0.04,
        lanelets: lanelets(),
        traffic_signs,
        traffic_lights,
        intersections: vec![Intersection {
            id: 50,
            incomings: vec![incoming_51, incoming_52],
            source_line: line_of(r#"<intersection id="50">"#),
        }],
        static_obstacles,
        dynamic_obstacles,
        environment_obstacles,
        planning_problems: vec![planning_problem()],
        source_file: FILE.to_owned(),
    }
}

#[test]
fn every_element_of_a_2020a_scenario_is_read_as_written() {
    let scenario = parse_scenario(FULL, FILE).unwrap_or_else(|error| panic!("{error}"));
    let expected = expected();
    // Field by field first, so that a failure names the part that differs.
    assert_eq!(scenario.lanelets, expected.lanelets);
    assert_eq!(scenario.traffic_signs, expected.traffic_signs);
    assert_eq!(scenario.traffic_lights, expected.traffic_lights);
    assert_eq!(scenario.intersections, expected.intersections);
    assert_eq!(scenario.static_obstacles, expected.static_obstacles);
    assert_eq!(scenario.dynamic_obstacles, expected.dynamic_obstacles);
    assert_eq!(scenario.environment_obstacles, expected.environment_obstacles);
    assert_eq!(scenario.planning_problems, expected.planning_problems);
    assert_eq!(scenario, expected);
}

#[test]
fn source_lines_are_the_start_tag_lines() {
    let scenario = parse_scenario(FULL, FILE).expect("valid");
    let lines: Vec<u32> = scenario.lanelets.iter().map(|l| l.source_line).collect();
    assert_eq!(lines, vec![5, 16, 26]);
    assert_eq!(scenario.traffic_signs[0].source_line, 33);
    assert_eq!(scenario.planning_problems[0].source_line, line_of("<planningProblem"));
}

#[test]
fn a_byte_order_mark_before_the_declaration_is_skipped() {
    let with_bom = format!("\u{feff}{FULL}");
    assert_eq!(parse_scenario(&with_bom, FILE).expect("valid"), expected());
}

#[test]
fn the_dynamic_obstacle_exists_from_its_initial_to_its_last_state() {
    let scenario = parse_scenario(FULL, FILE).expect("valid");
    let bicycle = scenario.dynamic_obstacle(61).expect("obstacle 61");
    assert_eq!(bicycle.final_time_step(), 4);
    assert_eq!(bicycle.state_at(1), None, "before its initial time step");
    assert_eq!(bicycle.state_at(2).map(|s| s.position_m), Some([2.0, 1.0]));
    assert_eq!(bicycle.state_at(3).map(|s| s.position_m), Some([2.25, 1.0]));
    assert_eq!(bicycle.state_at(4).map(|s| s.position_m), Some([2.5, 1.125]));
    assert_eq!(bicycle.state_at(5), None, "after its last state");
    assert_eq!(scenario.country_code(), "DEU");
    assert_eq!(scenario.lanelet(2).map(|l| l.source_line), Some(16));
    assert!(scenario.lanelet(4).is_none());
}
