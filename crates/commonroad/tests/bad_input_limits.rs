//! Bad input at the reader's limits: elements of the other format version, non-positive and
//! non-finite values, too few points, sets where a point or exact value is needed, duplicate ids
//! and unknown references. Every error is checked for its kind and its whole location prefix
//! (`file:line:column: <element>: `, the column counted in characters) and a fragment of its text.

use commonroad::{Error, load_scenario, parse_scenario};

const FILE: &str = "limits.xml";

/// A small valid scenario of `version` with `body` after its lanelet, before its planning
/// problem, whose goal state holds `goal`.
fn scenario_with_goal(version: &str, body: &str, goal: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<commonRoad commonRoadVersion="{version}" benchmarkID="ZAM_Bad-1_1_T-1" timeStepSize="0.1">
  <lanelet id="1">
    <leftBound><point><x>0</x><y>2</y></point><point><x>10</x><y>2</y></point></leftBound>
    <rightBound><point><x>0</x><y>-2</y></point><point><x>10</x><y>-2</y></point></rightBound>
  </lanelet>
{body}
  <planningProblem id="9">
    <initialState><position><point><x>1</x><y>0</y></point></position><orientation><exact>0</exact></orientation><time><exact>0</exact></time><velocity><exact>5</exact></velocity></initialState>
    <goalState><time><intervalStart>1</intervalStart><intervalEnd>9</intervalEnd></time>{goal}</goalState>
  </planningProblem>
</commonRoad>
"#
    )
}

fn scenario(version: &str, body: &str) -> String {
    scenario_with_goal(version, body, "")
}

/// The 1-based line and column (in characters) where `marker` first starts in `text`.
fn position_of(text: &str, marker: &str) -> (usize, usize) {
    let at = text.find(marker).unwrap_or_else(|| panic!("{marker:?} is in the text"));
    let line_start = text[..at].rfind('\n').map_or(0, |newline| newline + 1);
    (text[..at].matches('\n').count() + 1, text[line_start..at].chars().count() + 1)
}

/// Parses `text` and expects an error located at the start of `marker`, about `element`, whose
/// message holds `fragment`.
fn check(text: &str, marker: &str, element: &str, fragment: &str) -> Error {
    let error = parse_scenario(text, FILE).expect_err("the scenario is broken");
    let (line, column) = position_of(text, marker);
    let message = error.to_string();
    assert!(message.starts_with(&format!("{FILE}:{line}:{column}: <{element}>: ")), "{message}");
    assert!(message.contains(fragment), "{message:?} should hold {fragment:?}");
    assert_eq!(error.file(), Some(FILE));
    assert_eq!(error.line(), u32::try_from(line).ok());
    assert_eq!(error.element(), Some(element));
    error
}

#[test]
fn the_skeleton_is_valid_in_both_versions() {
    for version in ["2018b", "2020a"] {
        let scenario = parse_scenario(&scenario(version, ""), FILE).unwrap_or_else(|error| panic!("{error}"));
        assert_eq!(scenario.version.as_str(), version);
        assert_eq!(scenario.lanelets.len(), 1);
        assert_eq!(scenario.planning_problems[0].id, 9);
    }
}

#[test]
fn root_elements_of_2020a_are_unsupported_in_2018b() {
    let state = "<initialState><position><point><x>5</x><y>0</y></point></position>\
                 <orientation><exact>0</exact></orientation><time><exact>0</exact></time></initialState>";
    let rectangle = "<shape><rectangle><length>2</length><width>1</width></rectangle></shape>";
    let elements = [
        ("location", "<location><geoNameId>1</geoNameId></location>".to_owned()),
        ("scenarioTags", "<scenarioTags><urban/></scenarioTags>".to_owned()),
        (
            "trafficSign",
            "<trafficSign id=\"5\"><trafficSignElement><trafficSignID>206</trafficSignID></trafficSignElement></trafficSign>"
                .to_owned(),
        ),
        (
            "trafficLight",
            "<trafficLight id=\"6\"><cycle><cycleElement><duration>5</duration><color>red</color></cycleElement></cycle></trafficLight>"
                .to_owned(),
        ),
        ("intersection", "<intersection id=\"7\"><incoming id=\"8\"/></intersection>".to_owned()),
        ("staticObstacle", format!("<staticObstacle id=\"5\"><type>unknown</type>{rectangle}{state}</staticObstacle>")),
        ("dynamicObstacle", format!("<dynamicObstacle id=\"5\"><type>car</type>{rectangle}{state}</dynamicObstacle>")),
        (
            "environmentObstacle",
            format!("<environmentObstacle id=\"5\"><type>building</type>{rectangle}</environmentObstacle>"),
        ),
    ];
    for (name, element) in elements {
        // The element is valid 2020a content.
        let in_2020a = parse_scenario(&scenario("2020a", &format!("  {element}")), FILE);
        assert!(in_2020a.is_ok(), "{name} in 2020a: {in_2020a:?}");
        let text = scenario("2018b", &format!("  {element}"));
        let error = check(
            &text,
            &format!("<{name}"),
            name,
            &format!("unsupported: element <{name}> is not part of a CommonRoad 2018b scenario"),
        );
        assert!(matches!(error, Error::Unsupported { .. }), "{error}");
    }
    let text = scenario("2020a", "  <pedestrianCrossing id=\"3\"/>");
    check(&text, "<pedestrianCrossing", "pedestrianCrossing", "is not part of a CommonRoad 2020a scenario");
}

#[test]
fn phantom_obstacles_are_unsupported_and_columns_count_characters() {
    let text = scenario("2020a", "  <!-- Zürich, Łódź --><phantomObstacle id=\"4\"/>");
    let error = check(&text, "<phantomObstacle", "phantomObstacle", "unsupported: phantom obstacles");
    assert!(matches!(error, Error::Unsupported { line: 7, column: 24, .. }), "{error:?}");
}

#[test]
fn the_2018b_speed_limit_is_refused_in_2020a() {
    let text = scenario("2020a", "").replacen("</rightBound>", "</rightBound>\n    <speedLimit>10</speedLimit>", 1);
    let error = check(&text, "<speedLimit>", "speedLimit", "<speedLimit> is 2018b; 2020a uses traffic signs");
    assert!(matches!(error, Error::Unsupported { .. }), "{error}");
    let text = scenario("2018b", "").replacen("</rightBound>", "</rightBound>\n    <speedLimit>10</speedLimit>", 1);
    let read = parse_scenario(&text, FILE).expect("a 2018b speed limit");
    assert_eq!(read.lanelets[0].speed_limit_mps, Some(10.0));
}

#[test]
fn the_time_step_size_must_be_positive_and_finite() {
    for bad in ["0", "-0.1", "inf", "-inf", "NaN", "fast", ""] {
        let text = scenario("2020a", "").replacen("timeStepSize=\"0.1\"", &format!("timeStepSize=\"{bad}\""), 1);
        let error = check(
            &text,
            "<commonRoad ",
            "commonRoad",
            &format!("timeStepSize {bad:?} is not a positive finite number"),
        );
        assert!(matches!(error, Error::Invalid { .. }), "{error}");
    }
    let text = scenario("2020a", "").replacen("timeStepSize=\"0.1\"", "timeStepSize=\" 0.25 \"", 1);
    assert_eq!(parse_scenario(&text, FILE).expect("valid").time_step_s, 0.25);
}

#[test]
fn a_bound_needs_two_points() {
    let text = scenario("2020a", "").replacen("<point><x>10</x><y>2</y></point>", "", 1).replacen(
        "<point><x>10</x><y>-2</y></point>",
        "",
        1,
    );
    check(&text, "<leftBound>", "leftBound", "a bound needs at least 2 points, this one has 1");
}

#[test]
fn zero_or_negative_sizes_and_speeds_are_invalid() {
    let text = scenario("2018b", "").replacen("</rightBound>", "</rightBound><speedLimit>0</speedLimit>", 1);
    check(&text, "<speedLimit>", "speedLimit", "0 must be > 0");
    let sign = "  <trafficSign id=\"5\"><trafficSignElement><trafficSignID>274</trafficSignID>\
                <additionalValue>0</additionalValue></trafficSignElement></trafficSign>";
    check(&scenario("2020a", sign), "<additionalValue>", "additionalValue", "0 must be > 0");
    let state = "<initialState><position><point><x>5</x><y>0</y></point></position>\
                 <orientation><exact>0</exact></orientation><time><exact>0</exact></time></initialState>";
    for (shape, element, value) in [
        ("<rectangle><length>0</length><width>1</width></rectangle>", "length", "0"),
        ("<rectangle><length>2</length><width>-1.5</width></rectangle>", "width", "-1.5"),
        ("<circle><radius>0</radius></circle>", "radius", "0"),
    ] {
        let body =
            format!("  <staticObstacle id=\"5\"><type>unknown</type><shape>{shape}</shape>{state}</staticObstacle>");
        let error = check(&scenario("2020a", &body), &format!("<{element}>"), element, &format!("{value} must be > 0"));
        assert!(matches!(error, Error::Invalid { .. }), "{error}");
    }
}

#[test]
fn polygons_need_three_points_and_stop_lines_zero_or_two() {
    let state = "<initialState><position><point><x>5</x><y>0</y></point></position>\
                 <orientation><exact>0</exact></orientation><time><exact>0</exact></time></initialState>";
    let two = "<polygon><point><x>0</x><y>0</y></point><point><x>1</x><y>0</y></point></polygon>";
    let body = format!("  <staticObstacle id=\"5\"><type>unknown</type><shape>{two}</shape>{state}</staticObstacle>");
    check(&scenario("2020a", &body), "<polygon>", "polygon", "a polygon needs 3 points or more, not 2");
    let point = "<point><x>10</x><y>2</y></point>";
    for count in [1, 3] {
        let points = point.repeat(count);
        let stop = format!("</rightBound><stopLine>{points}<lineMarking>solid</lineMarking></stopLine>");
        let text = scenario("2020a", "").replacen("</rightBound>", &stop, 1);
        check(&text, "<stopLine>", "stopLine", &format!("a stop line has 0 or 2 points, not {count}"));
    }
}

#[test]
fn a_state_needs_a_point_and_an_exact_time_step() {
    let body = |position: &str, time: &str| {
        format!(
            "  <staticObstacle id=\"5\"><type>unknown</type><shape><circle><radius>1</radius></circle></shape>\
             <initialState><position>{position}</position><orientation><exact>0</exact></orientation>\
             <time>{time}</time></initialState></staticObstacle>"
        )
    };
    let point = "<point><x>5</x><y>0</y></point>";
    let text = scenario("2020a", &body("", "<exact>0</exact>"));
    let error = check(&text, "<position></position>", "position", "missing element <point>");
    assert!(matches!(error, Error::Missing { .. }), "{error}");
    let text = scenario("2020a", &body(point, ""));
    let error = check(&text, "<time></time>", "time", "missing element <exact>");
    assert!(matches!(error, Error::Missing { .. }), "{error}");
    let text = scenario("2020a", &body(point, "<intervalStart>0</intervalStart><intervalEnd>2</intervalEnd>"));
    let error = check(&text, "<time><intervalStart>", "time", "an interval time where an exact time step is needed");
    assert!(matches!(error, Error::Unsupported { .. }), "{error}");
    let text = scenario("2020a", &body(point, "<exact>-1</exact>"));
    check(&text, "<exact>-1", "exact", "\"-1\" is not a non-negative integer");
}

#[test]
fn the_ego_needs_an_exact_velocity_and_orientation() {
    let text =
        scenario("2020a", "").replacen("<velocity><exact>5</exact></velocity></initialState>", "</initialState>", 1);
    let error = check(&text, "<initialState>", "initialState", "missing element <velocity>");
    assert!(matches!(error, Error::Missing { .. }), "{error}");
    let text = scenario("2020a", "").replacen(
        "<orientation><exact>0</exact></orientation>",
        "<orientation><intervalStart>-1</intervalStart><intervalEnd>1</intervalEnd></orientation>",
        1,
    );
    let error = check(&text, "<orientation>", "orientation", "an interval where an exact value is needed");
    assert!(matches!(error, Error::Unsupported { .. }), "{error}");
}

#[test]
fn a_goal_position_is_an_area_of_one_kind() {
    let text = scenario_with_goal("2020a", "", "<position></position>");
    let error = check(&text, "<position></position>", "position", "missing a rectangle, circle, polygon or lanelet");
    assert!(matches!(error, Error::Missing { .. }), "{error}");
    let text = scenario_with_goal("2020a", "", "<position><point><x>3</x><y>0</y></point></position>");
    let error = check(&text, "<position><point><x>3", "position", "must be an area (shapes or lanelets), not a point");
    assert!(matches!(error, Error::Invalid { .. }), "{error}");
    let mixed = "<position><lanelet ref=\"1\"/><circle><radius>1</radius></circle></position>";
    let error =
        check(&scenario_with_goal("2020a", "", mixed), "<position><lanelet", "position", "mixing lanelets and shapes");
    assert!(matches!(error, Error::Unsupported { .. }), "{error}");
}

#[test]
fn goal_values_are_exact_or_ordered_intervals() {
    let text = scenario_with_goal("2020a", "", "<velocity></velocity>");
    check(&text, "<velocity></velocity>", "velocity", "missing element <exact> or <intervalStart> and <intervalEnd>");
    let reversed = "<velocity><intervalStart>9</intervalStart><intervalEnd>2</intervalEnd></velocity>";
    check(
        &scenario_with_goal("2020a", "", reversed),
        "<velocity><intervalStart>9",
        "velocity",
        "interval start 9 is above its end 2",
    );
    let equal = "<velocity><intervalStart>3</intervalStart><intervalEnd>3</intervalEnd></velocity>";
    let read = parse_scenario(&scenario_with_goal("2020a", "", equal), FILE).expect("an interval of one value");
    let velocity = read.planning_problems[0].goal_states[0].velocity_mps.expect("a velocity");
    assert_eq!((velocity.start, velocity.end), (3.0, 3.0));
    let text = scenario("2020a", "").replacen("<intervalEnd>9</intervalEnd>", "", 1);
    check(&text, "<time><intervalStart>1", "time", "missing element <intervalEnd>");
}

#[test]
fn obstacle_shapes_are_exactly_one_known_shape() {
    let state = "<initialState><position><point><x>5</x><y>0</y></point></position>\
                 <orientation><exact>0</exact></orientation><time><exact>0</exact></time></initialState>";
    let body = |shape: &str| {
        format!("  <staticObstacle id=\"5\"><type>unknown</type><shape>{shape}</shape>{state}</staticObstacle>")
    };
    let circle = "<circle><radius>1</radius></circle>";
    let error = check(&scenario("2020a", &body(&circle.repeat(2))), "<shape>", "shape", "several shapes");
    assert!(matches!(error, Error::Unsupported { .. }), "{error}");
    let error = check(&scenario("2020a", &body("")), "<shape>", "shape", "missing a rectangle, circle or polygon");
    assert!(matches!(error, Error::Missing { .. }), "{error}");
    let text = scenario("2020a", &body("<ellipse><a>1</a></ellipse>"));
    check(&text, "<ellipse>", "ellipse", "<ellipse> as a shape; expected rectangle, circle or polygon");
}

#[test]
fn ids_are_unique_per_kind() {
    let lanelet = "  <lanelet id=\"1\"><leftBound><point><x>0</x><y>9</y></point><point><x>1</x><y>9</y></point></leftBound>\
                   <rightBound><point><x>0</x><y>8</y></point><point><x>1</x><y>8</y></point></rightBound></lanelet>";
    check(&scenario("2020a", lanelet), "<commonRoad ", "commonRoad", "two lanelets have the id 1");
    let sign = "  <trafficSign id=\"5\"><trafficSignElement><trafficSignID>206</trafficSignID></trafficSignElement></trafficSign>";
    check(
        &scenario("2020a", &format!("{sign}\n{sign}")),
        "<commonRoad ",
        "commonRoad",
        "two traffic signs have the id 5",
    );
    let light = "  <trafficLight id=\"1\"><cycle><cycleElement><duration>5</duration><color>red</color></cycleElement></cycle></trafficLight>";
    let error = check(
        &scenario("2020a", &format!("{light}\n{light}")),
        "<commonRoad ",
        "commonRoad",
        "two traffic lights have the id 1",
    );
    assert!(matches!(error, Error::Invalid { .. }), "{error}");
    // Ids of different kinds may coincide.
    assert!(parse_scenario(&scenario("2020a", &format!("{sign}\n{light}")), FILE).is_ok());
}

#[test]
fn references_name_their_kind() {
    let text = scenario("2020a", "").replacen("</rightBound>", "</rightBound><trafficLightRef ref=\"77\"/>", 1);
    let error =
        check(&text, "<trafficLightRef", "trafficLightRef", "reference to traffic light 77, which does not exist");
    assert!(matches!(error, Error::UnknownReference { kind: "traffic light", id: 77, .. }), "{error}");
    let stop = "</rightBound><stopLine><lineMarking>solid</lineMarking><trafficSignRef ref=\"78\"/></stopLine>";
    let text = scenario("2020a", "").replacen("</rightBound>", stop, 1);
    check(&text, "<trafficSignRef", "trafficSignRef", "reference to traffic sign 78, which does not exist");
    let text = scenario("2020a", "").replacen(
        "</rightBound>",
        "</rightBound><adjacentLeft ref=\"79\" drivingDir=\"same\"/>",
        1,
    );
    check(&text, "<adjacentLeft", "adjacentLeft", "reference to lanelet 79, which does not exist");
    let incoming = "  <intersection id=\"7\"><incoming id=\"8\"><successorsLeft ref=\"80\"/></incoming></intersection>";
    check(&scenario("2020a", incoming), "<successorsLeft", "successorsLeft", "reference to lanelet 80");
}

#[test]
fn enumerations_and_booleans_are_checked() {
    let text =
        scenario("2020a", "").replacen("</rightBound>", "</rightBound><adjacentLeft ref=\"1\" drivingDir=\"up\"/>", 1);
    check(&text, "<adjacentLeft", "adjacentLeft", "drivingDir is \"up\", expected \"same\" or \"opposite\"");
    let marking = "<lineMarking>zigzag</lineMarking></rightBound>";
    check(
        &scenario("2020a", "").replacen("</rightBound>", marking, 1),
        "<lineMarking>",
        "lineMarking",
        "unknown line marking \"zigzag\"",
    );
    let sign = "  <trafficSign id=\"5\"><trafficSignElement><trafficSignID>206</trafficSignID></trafficSignElement>\
                <virtual>yes</virtual></trafficSign>";
    check(&scenario("2020a", sign), "<virtual>", "virtual", "\"yes\" is not a boolean");
    let light = "  <trafficLight id=\"6\"><cycle><cycleElement><duration>5</duration><color>red</color></cycleElement></cycle>\
                 <active>on</active></trafficLight>";
    check(&scenario("2020a", light), "<active>", "active", "\"on\" is not a boolean");
    let obstacle = "  <obstacle id=\"5\"><role>parked</role></obstacle>";
    check(&scenario("2018b", obstacle), "<role>", "role", "role \"parked\", expected \"static\" or \"dynamic\"");
}

#[test]
fn traffic_signs_need_an_element_and_a_max_speed_its_value() {
    let text = scenario("2020a", "  <trafficSign id=\"5\"><virtual>false</virtual></trafficSign>");
    let error = check(&text, "<trafficSign", "trafficSign", "missing element <trafficSignElement>");
    assert!(matches!(error, Error::Missing { .. }), "{error}");
    let sign = "  <trafficSign id=\"5\"><trafficSignElement><trafficSignID>274</trafficSignID></trafficSignElement></trafficSign>";
    check(&scenario("2020a", sign), "<trafficSignElement>", "trafficSignElement", "missing element <additionalValue>");
}

#[test]
fn a_document_type_declaration_is_refused() {
    let text =
        scenario("2020a", "").replacen("<commonRoad ", "<!DOCTYPE commonRoad [<!ENTITY a \"b\">]>\n<commonRoad ", 1);
    let error = parse_scenario(&text, FILE).expect_err("a DTD");
    assert!(matches!(error, Error::Xml { line: 1, column: 1, .. }), "{error:?}");
    assert!(error.to_string().starts_with(&format!("{FILE}:1:1: malformed XML: ")), "{error}");
    assert!(error.to_string().contains("DTD"), "{error}");
    assert_eq!(error.element(), None);
}

#[test]
fn an_unreadable_file_is_an_io_error_naming_it() {
    let path = std::env::temp_dir().join("commonroad-limits-test-no-such-file.xml");
    let error = load_scenario(&path).expect_err("no such file");
    let name = path.display().to_string();
    assert!(matches!(&error, Error::Io { file, .. } if *file == name), "{error:?}");
    assert!(error.to_string().starts_with(&format!("{name}: cannot read: ")), "{error}");
    assert_eq!((error.file(), error.line(), error.element()), (Some(name.as_str()), None, None));
}

#[test]
fn a_scenario_file_loads_with_its_path_as_source() {
    let path = std::env::temp_dir().join(format!("commonroad-limits-test-{}.xml", std::process::id()));
    let text = scenario("2018b", "");
    std::fs::write(&path, &text).expect("the temporary folder is writable");
    let loaded = load_scenario(&path);
    std::fs::remove_file(&path).expect("remove the temporary file");
    let loaded = loaded.expect("a valid scenario");
    assert_eq!(loaded.source_file, path.display().to_string());
    let mut parsed = parse_scenario(&text, "other.xml").expect("valid");
    parsed.source_file.clone_from(&loaded.source_file);
    assert_eq!(loaded, parsed);
}
