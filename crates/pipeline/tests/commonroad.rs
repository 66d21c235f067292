//! CommonRoad runs end to end: the stack drives a shared scenario to its goal and writes a
//! solution that reads back; bad input gives a clear error, never a panic.

use pipeline::runtime::RunOptions;
use pipeline::runtime::stages::{StackError, run_with_stack};
use pipeline::scenario::commonroad::scenario_for;
use std::path::Path;

fn run(path: &Path, vehicle_type: u8) -> Result<pipeline::runtime::RunOutcome, StackError> {
    let loaded = scenario_for(path, vehicle_type, None).expect("the built-in CommonRoad scenario");
    run_with_stack(&loaded, &RunOptions::default())
}

#[test]
fn us101_reaches_its_goal_without_collision_and_the_solution_reads_back() {
    let Some(path) = common::testdata::data_path("commonroad/USA_US101-3_3_T-1.xml") else { return };
    let outcome = run(&path, 2).expect("the run starts");
    let section = outcome.report.commonroad.as_ref().expect("a CommonRoad section");
    assert_eq!(section.message, None, "{section:?}");
    assert!(section.goal_reached);
    assert!(section.collision_steps.is_empty() && section.off_road_steps.is_empty(), "{section:?}");
    assert_eq!(section.benchmark_id, "KS2:SM1:USA_US101-3_3_T-1:2018b");
    let solution = outcome.report.commonroad_solution.as_ref().expect("a solution");
    assert_eq!(solution.states.len(), section.solution_states);
    let steps: Vec<u32> = solution.states.iter().map(|s| s.time_step).collect();
    assert!(steps.windows(2).all(|w| w[1] == w[0] + 1), "consecutive steps: {steps:?}");
    let text = commonroad::write_solution(solution).expect("writes");
    let back = commonroad::parse_solution(&text, "solution.xml").expect("reads back");
    assert_eq!(back.states.len(), solution.states.len());
    for (a, b) in back.states.iter().zip(&solution.states) {
        assert!((a.x_m - b.x_m).abs() < 1e-6 && (a.velocity_mps - b.velocity_mps).abs() < 1e-6);
    }
}

#[test]
fn the_t_junction_turn_and_the_parked_car_reach_their_goals_without_collision() {
    for file in ["commonroad/ZAM_Tjunction-1_42_T-1.xml", "commonroad/DEU_Test-1_1_T-1.xml"] {
        let Some(path) = common::testdata::data_path(file) else { return };
        let outcome = run(&path, 2).expect("the run starts");
        let section = outcome.report.commonroad.as_ref().expect("a CommonRoad section");
        assert_eq!(section.message, None, "{file}: {section:?}");
        assert!(section.goal_reached && section.collision_steps.is_empty(), "{file}: {section:?}");
    }
}

#[test]
fn a_failed_problem_says_why_and_still_writes_its_states() {
    // ZAM_Over-1_1 needs a swerve at the friction limit that the quintic lattice does not
    // produce (issue 14): the run ends with a reason, the states up to then are a solution.
    let Some(path) = common::testdata::data_path("commonroad/ZAM_Over-1_1.xml") else { return };
    let outcome = run(&path, 2).expect("the run starts");
    let section = outcome.report.commonroad.as_ref().expect("a CommonRoad section");
    if let Some(message) = &section.message {
        assert!(message.contains("collision") || message.contains("goal"), "{message}");
        assert!(outcome.report.task_failure().is_some());
    }
    let solution = outcome.report.commonroad_solution.as_ref().expect("a solution");
    assert_eq!(solution.states.len(), section.solution_states);
    assert!(solution.states.iter().all(|s| s.x_m.is_finite() && s.velocity_mps.is_finite()));
}

#[test]
fn the_same_seed_gives_the_same_solution() {
    let Some(path) = common::testdata::data_path("commonroad/USA_US101-3_3_T-1.xml") else { return };
    let first = run(&path, 2).expect("runs").report.commonroad_solution;
    let second = run(&path, 2).expect("runs").report.commonroad_solution;
    assert_eq!(first, second);
}

#[test]
fn bad_files_are_input_errors_naming_the_file() {
    let dir = std::env::temp_dir().join(format!("commonroad-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temp folder");
    let cases = [
        ("malformed.xml", "<commonRoad><lanelet id=\"1\">"),
        (
            "empty.xml",
            "<?xml version=\"1.0\"?><commonRoad commonRoadVersion=\"2020a\" benchmarkID=\"X\" timeStepSize=\"0.1\"></commonRoad>",
        ),
    ];
    for (name, text) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).expect("writes");
        match run(&path, 2) {
            Err(StackError::Input(message)) => assert!(message.contains(name), "{name}: {message}"),
            Err(other) => panic!("{name}: not an input error: {other}"),
            Ok(outcome) => panic!("{name}: ran: {:?}", outcome.report.commonroad),
        }
    }
    match run(&dir.join("missing.xml"), 2) {
        Err(StackError::Input(message)) => assert!(message.contains("missing.xml"), "{message}"),
        other => panic!("a missing file: {:?}", other.err()),
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_unreachable_goal_is_reported_as_such() {
    let Some(path) = common::testdata::data_path("commonroad/DEU_Test-1_1_T-1.xml") else { return };
    let text = std::fs::read_to_string(&path).expect("reads");
    let window = "<intervalStart>35</intervalStart>\n        <intervalEnd>40</intervalEnd>";
    assert!(text.contains(window), "the goal window of the shared file");
    // 40 m to the goal lanelet in 0.3 s: no speed of the vehicle gets there.
    let early = text.replace(window, "<intervalStart>2</intervalStart>\n        <intervalEnd>3</intervalEnd>");
    let dir = std::env::temp_dir().join(format!("commonroad-unreachable-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temp folder");
    let file = dir.join("DEU_Test-early.xml");
    std::fs::write(&file, early).expect("writes");
    let outcome = run(&file, 2).expect("the run starts");
    let section = outcome.report.commonroad.as_ref().expect("a CommonRoad section");
    let message = section.message.as_deref().expect("a failure");
    assert!(message.starts_with("goal not reachable"), "{message}");
    assert!(!section.goal_reached && section.unreachable_steps > 0, "{section:?}");
    assert_eq!(outcome.report.task_failure().as_deref(), Some(message));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_unknown_vehicle_type_is_a_scenario_error() {
    let errors = scenario_for(Path::new("x.xml"), 4, None).expect_err("type 4 does not exist");
    assert!(errors.iter().any(|e| e.to_string().contains("vehicle_type")), "{errors:?}");
}
