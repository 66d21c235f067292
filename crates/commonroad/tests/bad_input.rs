//! Bad input: each case breaks a small valid scenario in one place and checks that the error
//! names the file, the line and the element (and is the right kind), never a panic.

use commonroad::{Error, parse_scenario, parse_solution};

const FILE: &str = "bad.xml";

/// A small valid 2020a scenario: two lanelets, a sign, a static and a dynamic obstacle, one
/// planning problem. Each test replaces one piece of it.
const VALID: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<commonRoad commonRoadVersion="2020a" benchmarkID="ZAM_Test-1_1_T-1" timeStepSize="0.1" date="2020-01-01" author="a" affiliation="b" source="c">
  <location><geoNameId>-999</geoNameId><gpsLatitude>999</gpsLatitude><gpsLongitude>999</gpsLongitude></location>
  <scenarioTags><urban/></scenarioTags>
  <lanelet id="1">
    <leftBound><point><x>0</x><y>2</y></point><point><x>10</x><y>2</y></point></leftBound>
    <rightBound><point><x>0</x><y>-2</y></point><point><x>10</x><y>-2</y></point></rightBound>
    <successor ref="2"/>
    <laneletType>urban</laneletType>
    <trafficSignRef ref="10"/>
  </lanelet>
  <lanelet id="2">
    <leftBound><point><x>10</x><y>2</y></point><point><x>20</x><y>2</y></point></leftBound>
    <rightBound><point><x>10</x><y>-2</y></point><point><x>20</x><y>-2</y></point></rightBound>
    <predecessor ref="1"/>
    <laneletType>urban</laneletType>
  </lanelet>
  <trafficSign id="10">
    <trafficSignElement><trafficSignID>274</trafficSignID><additionalValue>13.9</additionalValue></trafficSignElement>
  </trafficSign>
  <staticObstacle id="20">
    <type>parkedVehicle</type>
    <shape><rectangle><length>4.5</length><width>2</width></rectangle></shape>
    <initialState><position><point><x>15</x><y>0</y></point></position><orientation><exact>0</exact></orientation><time><exact>0</exact></time></initialState>
  </staticObstacle>
  <dynamicObstacle id="21">
    <type>car</type>
    <shape><rectangle><length>4.5</length><width>2</width></rectangle></shape>
    <initialState><position><point><x>1</x><y>0</y></point></position><orientation><exact>0</exact></orientation><time><exact>0</exact></time><velocity><exact>5</exact></velocity></initialState>
    <trajectory>
      <state><position><point><x>1.5</x><y>0</y></point></position><orientation><exact>0</exact></orientation><time><exact>1</exact></time><velocity><exact>5</exact></velocity></state>
    </trajectory>
  </dynamicObstacle>
  <planningProblem id="30">
    <initialState><position><point><x>0</x><y>0</y></point></position><orientation><exact>0</exact></orientation><time><exact>0</exact></time><velocity><exact>8</exact></velocity><yawRate><exact>0</exact></yawRate><slipAngle><exact>0</exact></slipAngle></initialState>
    <goalState><position><lanelet ref="2"/></position><time><intervalStart>10</intervalStart><intervalEnd>20</intervalEnd></time></goalState>
  </planningProblem>
</commonRoad>
"#;

/// The 1-based line of the first occurrence of `needle` in `text`.
fn line_of(text: &str, needle: &str) -> u32 {
    let at = text.find(needle).unwrap_or_else(|| panic!("{needle:?} is in the text"));
    let line = text[..at].matches('\n').count() + 1;
    u32::try_from(line).expect("a short text")
}

/// `VALID` with `from` replaced by `to` (which must occur).
fn broken(from: &str, to: &str) -> String {
    assert!(VALID.contains(from), "{from:?} is in the valid scenario");
    VALID.replacen(from, to, 1)
}

/// Parses `text`, expects an error at the line where `marker` is, about `element`.
fn check(text: &str, marker: &str, element: &str) -> Error {
    let error = parse_scenario(text, FILE).expect_err("the scenario is broken");
    assert_eq!(error.file(), Some(FILE), "{error}");
    assert_eq!(error.line(), Some(line_of(text, marker)), "{error}");
    assert_eq!(error.element(), Some(element), "{error}");
    let message = error.to_string();
    assert!(message.starts_with(&format!("{FILE}:")), "{message}");
    assert!(message.contains(&format!("<{element}>")), "{message}");
    error
}

#[test]
fn the_valid_scenario_loads() {
    let scenario = parse_scenario(VALID, FILE).expect("valid");
    assert_eq!(scenario.lanelets.len(), 2);
    assert_eq!(scenario.lanelet(1).and_then(|l| l.speed_limit_mps), Some(13.9));
    assert_eq!(scenario.dynamic_obstacles[0].state_at(1).map(|s| s.position_m), Some([1.5, 0.0]));
    assert_eq!(scenario.source_file, FILE);
    assert_eq!(scenario.country_code(), "ZAM");
    assert_eq!(scenario.traffic_sign(10).map(|s| s.id), Some(10));
    assert!(scenario.traffic_sign(11).is_none());
    assert_eq!(scenario.dynamic_obstacle(21).map(|o| o.id), Some(21));
    assert!(scenario.dynamic_obstacle(20).is_none(), "20 is the static obstacle");
}

#[test]
fn malformed_xml_names_the_line_and_the_open_element() {
    let text = broken("    <laneletType>urban</laneletType>\n  </lanelet>", "  </lanelett>");
    let error = parse_scenario(&text, FILE).expect_err("malformed");
    assert!(matches!(error, Error::Xml { .. }), "{error}");
    assert_eq!(error.file(), Some(FILE));
    assert_eq!(error.line(), Some(line_of(&text, "</lanelett>")), "{error}");
    assert!(error.to_string().contains("lanelet"), "{error}");
}

#[test]
fn missing_lanelet_reference() {
    let text = broken(r#"<successor ref="2"/>"#, r#"<successor ref="99"/>"#);
    let error = check(&text, r#"<successor ref="99"/>"#, "successor");
    assert!(matches!(error, Error::UnknownReference { kind: "lanelet", id: 99, .. }), "{error}");
}

#[test]
fn missing_goal_lanelet_and_traffic_sign_references() {
    let text = broken(r#"<lanelet ref="2"/>"#, r#"<lanelet ref="7"/>"#);
    check(&text, r#"<lanelet ref="7"/>"#, "lanelet");
    let text = broken(r#"<trafficSignRef ref="10"/>"#, r#"<trafficSignRef ref="11"/>"#);
    let error = check(&text, r#"<trafficSignRef ref="11"/>"#, "trafficSignRef");
    assert!(matches!(error, Error::UnknownReference { kind: "traffic sign", .. }), "{error}");
}

#[test]
fn unpaired_bounds() {
    let text = broken(
        r#"<point><x>10</x><y>2</y></point></leftBound>"#,
        r#"<point><x>10</x><y>2</y></point><point><x>11</x><y>2</y></point></leftBound>"#,
    );
    let error = check(&text, r#"<lanelet id="1">"#, "lanelet");
    assert!(matches!(error, Error::Invalid { .. }), "{error}");
    assert!(error.to_string().contains("paired point by point"), "{error}");
}

#[test]
fn nan_and_infinite_and_non_numbers() {
    for bad in ["NaN", "inf", "-infinity", "1.2.3", ""] {
        let text = broken("<x>15</x>", &format!("<x>{bad}</x>"));
        let error = check(&text, &format!("<x>{bad}</x>"), "x");
        assert!(matches!(error, Error::Invalid { .. }), "{error}");
    }
}

#[test]
fn empty_planning_problem_set() {
    let start = VALID.find("  <planningProblem").expect("has one");
    let end = VALID.find("</commonRoad>").expect("has an end");
    let text = format!("{}{}", &VALID[..start], &VALID[end..]);
    let error = check(&text, "<commonRoad ", "commonRoad");
    assert!(error.to_string().contains("planning problem set is empty"), "{error}");
}

#[test]
fn a_goal_state_is_required() {
    let start = VALID.find("    <goalState>").expect("has one");
    let end = VALID.find("  </planningProblem>").expect("has an end");
    let text = format!("{}{}", &VALID[..start], &VALID[end..]);
    let error = check(&text, "<planningProblem", "planningProblem");
    assert!(matches!(error, Error::Missing { .. }), "{error}");
}

#[test]
fn set_based_content_is_unsupported() {
    let text = broken("ZAM_Test-1_1_T-1", "ZAM_Test-1_1_S-1");
    let error = check(&text, "<commonRoad ", "commonRoad");
    assert!(matches!(error, Error::Unsupported { .. }), "{error}");

    let occupancy = "<occupancySet><occupancy><shape><circle><radius>1</radius></circle></shape>\
                     <time><exact>1</exact></time></occupancy></occupancySet>";
    let start = VALID.find("    <trajectory>").expect("has one");
    let end = VALID.find("  </dynamicObstacle>").expect("has an end");
    let text = format!("{}    {occupancy}\n{}", &VALID[..start], &VALID[end..]);
    let error = check(&text, "<occupancySet>", "occupancySet");
    assert!(matches!(error, Error::Unsupported { .. }), "{error}");

    let interval = "<velocity><intervalStart>4</intervalStart><intervalEnd>6</intervalEnd></velocity></initialState>";
    let text = broken("<velocity><exact>5</exact></velocity></initialState>", interval);
    let error = check(&text, interval, "velocity");
    assert!(matches!(error, Error::Unsupported { .. }), "{error}");

    let text = broken(
        "<position><point><x>15</x><y>0</y></point></position>",
        "<position><circle><radius>2</radius></circle></position>",
    );
    let error = check(&text, "<position><circle>", "position");
    assert!(matches!(error, Error::Unsupported { .. }), "{error}");
}

#[test]
fn unknown_version_and_wrong_root() {
    let text = broken(r#"commonRoadVersion="2020a""#, r#"commonRoadVersion="2017a""#);
    let error = check(&text, "<commonRoad ", "commonRoad");
    assert!(matches!(error, Error::Unsupported { .. }), "{error}");
    assert!(error.to_string().contains("2017a"), "{error}");

    let text = "<?xml version=\"1.0\"?>\n<commonRoadScenario/>\n";
    check(text, "<commonRoadScenario", "commonRoadScenario");
}

#[test]
fn the_2018b_obstacle_form_in_a_2020a_file() {
    let text =
        broken("<staticObstacle id=\"20\">", "<obstacle id=\"20\">").replacen("</staticObstacle>", "</obstacle>", 1);
    let error = check(&text, "<obstacle id=\"20\">", "obstacle");
    assert!(matches!(error, Error::Unsupported { .. }), "{error}");
}

#[test]
fn missing_attribute_and_element() {
    let text = broken(r#"<lanelet id="2">"#, "<lanelet>");
    let error = check(&text, "<lanelet>", "lanelet");
    assert!(matches!(error, Error::Missing { .. }), "{error}");
    assert!(error.to_string().contains("`id`"), "{error}");

    let text = broken("<type>car</type>", "");
    check(&text, r#"<dynamicObstacle id="21">"#, "dynamicObstacle");
}

#[test]
fn non_consecutive_trajectory_and_unknown_enumerations() {
    let text = broken(
        "<time><exact>1</exact></time><velocity><exact>5</exact></velocity></state>",
        "<time><exact>3</exact></time></state>",
    );
    check(&text, "<state>", "state");
    let text = broken("<laneletType>urban</laneletType>", "<laneletType>motorway</laneletType>");
    check(&text, "<laneletType>motorway", "laneletType");
    let text = broken("<type>car</type>", "<type>spaceship</type>");
    check(&text, "<type>spaceship", "type");
}

#[test]
fn reversed_goal_interval() {
    let text = broken(
        "<intervalStart>10</intervalStart><intervalEnd>20</intervalEnd>",
        "<intervalStart>20</intervalStart><intervalEnd>10</intervalEnd>",
    );
    check(&text, "<intervalStart>20", "time");
}

#[test]
fn bad_solutions() {
    let state = "<ksState><x>0</x><y>0</y><steeringAngle>0</steeringAngle><velocity>1</velocity>\
                 <orientation>0</orientation><time>0</time></ksState>";
    let solution = |benchmark: &str, body: &str| {
        format!(
            "<CommonRoadSolution benchmark_id=\"{benchmark}\">\n<ksTrajectory planningProblem=\"1\">\n{body}\n</ksTrajectory>\n</CommonRoadSolution>"
        )
    };
    let ok = solution("KS2:SM1:ZAM_Test-1_1_T-1:2020a", state);
    assert_eq!(parse_solution(&ok, FILE).expect("valid").states.len(), 1);
    for benchmark in ["KS9:SM1:A:2020a", "KS2:XX1:A:2020a", "KS2:SM1:A", "QQ2:SM1:A:2020a", "KS2:SM1:A:2019x"] {
        let error = parse_solution(&solution(benchmark, state), FILE).expect_err(benchmark);
        assert_eq!((error.file(), error.line(), error.element()), (Some(FILE), Some(1), Some("CommonRoadSolution")));
    }
    let error = parse_solution(&solution("[KS2,KS3]:[SM1,SM1]:A:2020a", state), FILE).expect_err("collaborative");
    assert!(matches!(error, Error::Unsupported { .. }), "{error}");
    let error =
        parse_solution(&solution("KS2:SM1:A:2020a", &state.replace("<x>0</x>", "<x>NaN</x>")), FILE).expect_err("NaN");
    assert_eq!((error.line(), error.element()), (Some(3), Some("x")), "{error}");
    let error =
        parse_solution(&solution("KS2:SM1:A:2020a", &state.replace("<time>0</time>", "")), FILE).expect_err("no time");
    assert_eq!((error.line(), error.element()), (Some(3), Some("ksState")), "{error}");
}

/// Found by the `commonroad_solution` fuzz target: the reader took a scenario id with a space,
/// which the writer (rightly) refuses, so an accepted solution could not be written back. Ids
/// with whitespace, control characters or the id grammar's separators are now rejected on read.
#[test]
fn a_solution_whose_scenario_id_the_writer_refuses_is_rejected() {
    let state = "<ksState><x>0</x><y>0</y><steeringAngle>0</steeringAngle><velocity>1</velocity>\
                 <orientation>0</orientation><time>0</time></ksState>";
    for id in ["ZAM_Te t-2_1_T-1", "ZAM&#9;Tab", "A,B", "A]"] {
        let text = format!(
            "<CommonRoadSolution benchmark_id=\"KS2:SM1:{id}:2020a\">\n<ksTrajectory planningProblem=\"1\">\n{state}\n</ksTrajectory>\n</CommonRoadSolution>"
        );
        let error = parse_solution(&text, FILE).expect_err(id);
        assert_eq!((error.file(), error.line(), error.element()), (Some(FILE), Some(1), Some("CommonRoadSolution")));
        assert!(error.to_string().contains("the scenario id holds"), "{error}");
    }
}
