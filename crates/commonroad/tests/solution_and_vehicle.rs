//! The solution writer's exact text and refusals, the solution reader's located errors, the
//! benchmark-id names (vehicle models, cost functions, vehicle types) and the published vehicle
//! parameters with the wheelbase and the speed-dependent acceleration limit.

use commonroad::{
    CostFunction, Error, FormatVersion, KsState, Solution, VehicleModel, VehicleParameters, VehicleType, load_solution,
    parse_solution, write_solution,
};

const FILE: &str = "solution.xml";

fn ks(time_step: u32, x_m: f64) -> KsState {
    KsState { time_step, x_m, y_m: -1.5, steering_angle_rad: 0.125, velocity_mps: 10.0, orientation_rad: -0.0625 }
}

fn solution() -> Solution {
    Solution {
        scenario_id: "USA_Peach-2_1_T-1".to_owned(),
        format_version: FormatVersion::V2018b,
        vehicle_model: VehicleModel::Ks,
        vehicle_type: VehicleType::VwVanagon,
        cost_function: CostFunction::Tr1,
        planning_problem_id: 42,
        states: vec![ks(0, 0.0), ks(1, 1.0e-7)],
    }
}

/// A solution document around `body` (the trajectories) with this benchmark id.
fn document(benchmark_id: &str, body: &str) -> String {
    format!("<CommonRoadSolution benchmark_id=\"{benchmark_id}\">\n{body}\n</CommonRoadSolution>\n")
}

const STATE: &str = "<ksState><x>0</x><y>0</y><steeringAngle>0</steeringAngle><velocity>1</velocity>\
                     <orientation>0</orientation><time>0</time></ksState>";

fn trajectory(states: &str) -> String {
    format!("<ksTrajectory planningProblem=\"3\">\n{states}\n</ksTrajectory>")
}

#[test]
fn a_solution_is_written_as_commonroad_io_reads_it() {
    let text = write_solution(&solution()).expect("a KS solution");
    let expected = "<?xml version=\"1.0\" encoding=\"utf-8\"?>
<CommonRoadSolution benchmark_id=\"KS3:TR1:USA_Peach-2_1_T-1:2018b\">
  <ksTrajectory planningProblem=\"42\">
    <ksState>
      <x>0.0</x>
      <y>-1.5</y>
      <steeringAngle>0.125</steeringAngle>
      <velocity>10.0</velocity>
      <orientation>-0.0625</orientation>
      <time>0</time>
    </ksState>
    <ksState>
      <x>1e-7</x>
      <y>-1.5</y>
      <steeringAngle>0.125</steeringAngle>
      <velocity>10.0</velocity>
      <orientation>-0.0625</orientation>
      <time>1</time>
    </ksState>
  </ksTrajectory>
</CommonRoadSolution>
";
    assert_eq!(text, expected);
    assert_eq!(parse_solution(&text, FILE).expect("reads back"), solution());
    assert_eq!(solution().benchmark_id(), "KS3:TR1:USA_Peach-2_1_T-1:2018b");
}

#[test]
fn xml_special_characters_of_the_scenario_id_are_escaped_and_read_back() {
    let mut odd = solution();
    odd.scenario_id = "A&B<C>\"D\"".to_owned();
    let text = write_solution(&odd).expect("writable");
    assert!(text.contains("benchmark_id=\"KS3:TR1:A&amp;B&lt;C&gt;&quot;D&quot;:2018b\""), "{text}");
    assert_eq!(parse_solution(&text, FILE).expect("reads back"), odd);
}

#[test]
fn the_writer_refuses_what_it_cannot_write() {
    let refusal = |solution: &Solution| match write_solution(solution) {
        Err(error @ Error::Write { .. }) => {
            assert_eq!((error.file(), error.line(), error.element()), (None, None, None));
            error.to_string()
        }
        other => panic!("expected a write error, got {other:?}"),
    };
    for model in [VehicleModel::Pm, VehicleModel::St, VehicleModel::Mb] {
        let message = refusal(&Solution { vehicle_model: model, ..solution() });
        assert_eq!(
            message,
            format!(
                "cannot write: vehicle model {}: the states are KS states, which only a KS solution holds",
                model.as_str()
            )
        );
    }
    let message = refusal(&Solution { states: Vec::new(), ..solution() });
    assert_eq!(message, "cannot write: a trajectory needs at least one state");
    for (id, problem) in [
        ("", "is empty"),
        ("A:B", "holds one of : [ ] ,"),
        ("A[1]", "holds one of : [ ] ,"),
        ("A,B", "holds one of : [ ] ,"),
        ("A B", "holds whitespace or a control character"),
        ("A\u{7}B", "holds whitespace or a control character"),
        ("A\u{a0}B", "holds whitespace or a control character"),
    ] {
        let message = refusal(&Solution { scenario_id: id.to_owned(), ..solution() });
        assert_eq!(message, format!("cannot write: scenario id {id:?} cannot be part of a benchmark id: it {problem}"));
    }
    let mut states = solution().states;
    states[1].orientation_rad = f64::NAN;
    assert_eq!(refusal(&Solution { states, ..solution() }), "cannot write: orientation is NaN at time step 1");
    let mut states = solution().states;
    states[0].x_m = f64::NEG_INFINITY;
    assert_eq!(refusal(&Solution { states, ..solution() }), "cannot write: x is -inf at time step 0");
}

#[test]
fn collaborative_solutions_are_unsupported_on_either_part() {
    for benchmark_id in ["[KS2,KS3]:SM1:A:2020a", "KS2:[SM1,SM2]:A:2020a", "[KS2,KS3]:[SM1,SM2]:A:2020a"] {
        let error = parse_solution(&document(benchmark_id, &trajectory(STATE)), FILE).expect_err(benchmark_id);
        assert!(matches!(error, Error::Unsupported { line: 1, column: 1, .. }), "{error:?}");
        assert!(error.to_string().contains("collaborative solutions (several vehicles)"), "{error}");
    }
}

#[test]
fn the_reader_locates_what_is_wrong() {
    let located = |text: &str, line: u32, element: &str, fragment: &str| {
        let error = parse_solution(text, FILE).expect_err(fragment);
        let message = error.to_string();
        assert_eq!((error.file(), error.line(), error.element()), (Some(FILE), Some(line), Some(element)), "{message}");
        assert!(message.contains(fragment), "{message:?} should hold {fragment:?}");
        error
    };
    let error = located("<Solution benchmark_id=\"KS2:SM1:A:2020a\"/>", 1, "Solution", "is <CommonRoadSolution>");
    assert!(matches!(error, Error::Invalid { .. }), "{error}");
    located(&document("KS2:SM1:A:2020a", ""), 1, "CommonRoadSolution", "missing element <ksTrajectory>");
    let pm = "<pmTrajectory planningProblem=\"3\"/>";
    let error =
        located(&document("PM2:SM1:A:2020a", pm), 2, "pmTrajectory", "trajectory kinds other than <ksTrajectory>");
    assert!(matches!(error, Error::Unsupported { .. }), "{error}");
    let two = format!("{}\n{}", trajectory(STATE), trajectory(STATE));
    let error = located(&document("KS2:SM1:A:2020a", &two), 5, "ksTrajectory", "more than one trajectory");
    assert!(matches!(error, Error::Unsupported { .. }), "{error}");
    located(&document("ST2:SM1:A:2020a", &trajectory(STATE)), 2, "ksTrajectory", "a ksTrajectory in a ST solution");
    located(&document("KS2:SM1:A:2020a", &trajectory("")), 2, "ksTrajectory", "missing element <ksState>");
    let wrong = format!("{STATE}<pmState/>");
    located(&document("KS2:SM1:A:2020a", &trajectory(&wrong)), 3, "pmState", "holds <ksState> elements only");
    let no_id = "<ksTrajectory>\n</ksTrajectory>";
    located(&document("KS2:SM1:A:2020a", no_id), 2, "ksTrajectory", "missing attribute `planningProblem`");
    let state = STATE.replace("<velocity>1</velocity>", "");
    located(&document("KS2:SM1:A:2020a", &trajectory(&state)), 3, "ksState", "missing element <velocity>");
    for (benchmark_id, what) in [
        ("KS2:SM1:A:2020a:extra", "is not MODEL:COST:SCENARIO:VERSION"),
        ("KS:SM1:A:2020a", "unknown vehicle model"),
        ("KSx:SM1:A:2020a", "unknown vehicle type (1, 2 or 3)"),
        ("K:SM1:A:2020a", "unknown vehicle model"),
        (":SM1:A:2020a", "unknown vehicle model"),
        ("KS4:SM1:A:2020a", "unknown vehicle type (1, 2 or 3)"),
        ("KS2:sm1:A:2020a", "unknown cost function"),
        ("KS2:SM1:A:2020A", "unknown format version"),
        ("KS2:SM1::2020a", "the scenario id is empty"),
    ] {
        let error = located(&document(benchmark_id, &trajectory(STATE)), 1, "CommonRoadSolution", what);
        assert!(error.to_string().contains(&format!("benchmark_id {benchmark_id:?}")), "{error}");
    }
}

#[test]
fn a_solution_file_loads_and_a_missing_one_is_an_io_error() {
    let path = std::env::temp_dir().join(format!("commonroad-solution-test-{}.xml", std::process::id()));
    std::fs::write(&path, write_solution(&solution()).expect("writable")).expect("the temporary folder is writable");
    let loaded = load_solution(&path);
    std::fs::remove_file(&path).expect("remove the temporary file");
    assert_eq!(loaded.expect("reads back"), solution());
    let error = load_solution(&path).expect_err("removed");
    assert!(matches!(error, Error::Io { .. }), "{error}");
    assert!(error.to_string().starts_with(&format!("{}: cannot read: ", path.display())), "{error}");
}

#[test]
fn benchmark_id_names_round_trip() {
    let models: Vec<&str> = VehicleModel::ALL.iter().map(|model| model.as_str()).collect();
    assert_eq!(models, ["PM", "ST", "KS", "MB"]);
    for model in VehicleModel::ALL {
        assert_eq!(VehicleModel::from_name(model.as_str()), Some(model));
    }
    assert_eq!(VehicleModel::from_name("ks"), None);
    let costs: Vec<&str> = CostFunction::ALL.iter().map(|cost| cost.as_str()).collect();
    assert_eq!(costs, ["JB1", "SA1", "WX1", "SM1", "SM2", "SM3", "MW1", "TR1", "TR2"]);
    for cost in CostFunction::ALL {
        assert_eq!(CostFunction::from_name(cost.as_str()), Some(cost));
    }
    assert_eq!(CostFunction::from_name("SM4"), None);
    let ids: Vec<u8> = VehicleType::ALL.iter().map(|vehicle| vehicle.id()).collect();
    assert_eq!(ids, [1, 2, 3]);
    for vehicle in VehicleType::ALL {
        assert_eq!(VehicleType::from_id(vehicle.id()), Some(vehicle));
    }
    assert_eq!((VehicleType::from_id(0), VehicleType::from_id(4)), (None, None));
    assert_eq!(
        (FormatVersion::from_name("2018b"), FormatVersion::from_name("2020a")),
        (Some(FormatVersion::V2018b), Some(FormatVersion::V2020a))
    );
    assert_eq!((FormatVersion::V2018b.as_str(), FormatVersion::V2020a.as_str()), ("2018b", "2020a"));
    assert_eq!(FormatVersion::from_name("2023a"), None);
}

#[test]
fn the_published_parameters_of_the_three_vehicle_types() {
    let escort = VehicleType::FordEscort.parameters();
    assert_eq!(
        escort,
        VehicleParameters {
            length_m: 4.298,
            width_m: 1.674,
            cog_to_front_axle_m: 0.88392,
            cog_to_rear_axle_m: 1.50876,
            steering_angle_min_rad: -0.91,
            steering_angle_max_rad: 0.91,
            steering_rate_min_radps: -0.4,
            steering_rate_max_radps: 0.4,
            velocity_min_mps: -13.9,
            velocity_max_mps: 45.8,
            switching_velocity_mps: 4.755,
            acceleration_max_mps2: 11.5,
        }
    );
    let bmw = VehicleType::Bmw320i.parameters();
    assert_eq!(
        bmw,
        VehicleParameters {
            length_m: 4.508,
            width_m: 1.61,
            cog_to_front_axle_m: 1.1561957064,
            cog_to_rear_axle_m: 1.4227170936,
            steering_angle_min_rad: -1.066,
            steering_angle_max_rad: 1.066,
            steering_rate_min_radps: -0.4,
            steering_rate_max_radps: 0.4,
            velocity_min_mps: -13.9,
            velocity_max_mps: 50.8,
            switching_velocity_mps: 7.319,
            acceleration_max_mps2: 11.5,
        }
    );
    let vanagon = VehicleType::VwVanagon.parameters();
    assert_eq!(
        vanagon,
        VehicleParameters {
            length_m: 4.569,
            width_m: 1.844,
            cog_to_front_axle_m: 1.1507916024,
            cog_to_rear_axle_m: 1.3211363976000001,
            steering_angle_min_rad: -1.023,
            steering_angle_max_rad: 1.023,
            steering_rate_min_radps: -0.4,
            steering_rate_max_radps: 0.4,
            velocity_min_mps: -11.2,
            velocity_max_mps: 41.7,
            switching_velocity_mps: 7.824,
            acceleration_max_mps2: 11.5,
        }
    );
    assert_eq!(escort.wheelbase_m(), 0.88392 + 1.50876);
    assert!((escort.wheelbase_m() - 2.39268).abs() < 1e-12);
    assert!((bmw.wheelbase_m() - 2.5789128).abs() < 1e-12);
    assert!((vanagon.wheelbase_m() - 2.471928).abs() < 1e-12);
}

#[test]
fn the_acceleration_limit_falls_above_the_switching_velocity() {
    let bmw = VehicleType::Bmw320i.parameters();
    for v in [-5.0, 0.0, 3.0, 7.319] {
        assert_eq!(bmw.acceleration_limit_mps2(v), 11.5, "at {v} m/s");
    }
    assert!((bmw.acceleration_limit_mps2(14.638) - 5.75).abs() < 1e-12);
    assert!((bmw.acceleration_limit_mps2(20.0) - 11.5 * 7.319 / 20.0).abs() < 1e-12);
    // Up to and including the switching velocity the limit is a_max itself, not
    // a_max * v_switch / v (which rounds to 0.6999999999999998 for these values).
    let custom = VehicleParameters { acceleration_max_mps2: 0.7, switching_velocity_mps: 3.0, ..bmw };
    assert_eq!(custom.acceleration_limit_mps2(3.0), 0.7);
    assert!((custom.acceleration_limit_mps2(6.0) - 0.35).abs() < 1e-15);
}
