//! The four reference scenarios of the shared data folder (`commonroad/`): counts, spot values
//! checked against the XML text, every reference resolved, the planning problems.
//! Skipped with a message when the data folder is missing (see `common::testdata`).

use std::collections::HashSet;

use commonroad::{FormatVersion, GoalPosition, Interval, Scenario, Shape, load_scenario};

fn load(name: &str) -> Option<Scenario> {
    let path = common::testdata::data_path(&format!("commonroad/{name}"))?;
    Some(load_scenario(&path).unwrap_or_else(|error| panic!("{name} should load: {error}")))
}

/// Every lanelet reference of a loaded scenario names a lanelet of it, and bounds are paired.
fn assert_consistent(scenario: &Scenario) {
    let ids: HashSet<u64> = scenario.lanelets.iter().map(|lanelet| lanelet.id).collect();
    for lanelet in &scenario.lanelets {
        assert_eq!(lanelet.left_bound.len(), lanelet.right_bound.len(), "lanelet {}", lanelet.id);
        let adjacent = lanelet.adjacent_left.iter().chain(&lanelet.adjacent_right).map(|a| &a.id);
        for id in lanelet.predecessors.iter().chain(&lanelet.successors).chain(adjacent) {
            assert!(ids.contains(id), "lanelet {} refers to {id}", lanelet.id);
        }
        for sign in &lanelet.traffic_sign_refs {
            assert!(scenario.traffic_sign(*sign).is_some(), "lanelet {} refers to sign {sign}", lanelet.id);
        }
        assert_eq!(lanelet.centre_line().len(), lanelet.left_bound.len());
    }
    for problem in &scenario.planning_problems {
        for goal in &problem.goal_states {
            if let Some(GoalPosition::Lanelets(lanelets)) = &goal.position {
                assert!(lanelets.iter().all(|id| ids.contains(id)));
            }
        }
    }
    for obstacle in &scenario.dynamic_obstacles {
        let first = obstacle.initial_state.time_step;
        for step in first..=obstacle.final_time_step() {
            assert_eq!(obstacle.state_at(step).map(|state| state.time_step), Some(step));
        }
        assert_eq!(obstacle.state_at(obstacle.final_time_step() + 1), None);
    }
}

#[test]
fn zam_over_2018b_rural_road_with_a_static_obstacle() {
    let Some(scenario) = load("ZAM_Over-1_1.xml") else { return };
    assert_consistent(&scenario);
    assert_eq!(scenario.id, "ZAM_Over-1_1");
    assert_eq!(scenario.version, FormatVersion::V2018b);
    assert!((scenario.time_step_s - 0.1).abs() < 1e-12);
    assert_eq!(scenario.lanelets.len(), 2);
    let lanelet = scenario.lanelet(1000).expect("lanelet 1000");
    assert_eq!(lanelet.left_bound.len(), 201);
    assert_eq!(lanelet.left_bound[2], [2.0, 0.001]);
    assert_eq!(lanelet.right_bound[200], [197.199, 29.7125]);
    assert_eq!(lanelet.speed_limit_mps, Some(23.0));
    let adjacent = lanelet.adjacent_left.expect("adjacent left");
    assert_eq!((adjacent.id, adjacent.same_direction), (1001, false));
    assert_eq!((scenario.static_obstacles.len(), scenario.dynamic_obstacles.len()), (1, 0));
    let obstacle = &scenario.static_obstacles[0];
    assert_eq!(obstacle.id, 1402);
    assert_eq!(obstacle.initial_state.position_m, [59.948, 0.48323]);
    assert_eq!(obstacle.initial_state.orientation_rad, 0.07759);
    assert!(matches!(obstacle.shape, Shape::Rectangle { length_m: 6.0, width_m: 3.5, .. }));
    let problem = &scenario.planning_problems[0];
    assert_eq!(problem.id, 1);
    assert_eq!(problem.initial_state.position_m, [29.9948, -1.1501]);
    assert_eq!(problem.initial_state.velocity_mps, 20.0);
    assert_eq!(problem.initial_state.orientation_rad, 0.03495);
    let goal = &problem.goal_states[0];
    assert_eq!(goal.time_step, Interval { start: 0, end: 30 });
    assert_eq!(goal.orientation_rad, Some(Interval { start: -0.5, end: 0.5 }));
    assert_eq!(goal.velocity_mps, None);
    let expected = Shape::Rectangle { length_m: 11.7, width_m: 2.925, center_m: [87.8, 3.3], orientation_rad: 0.12648 };
    assert_eq!(goal.position, Some(GoalPosition::Shapes(vec![expected])));
}

#[test]
fn deu_test_2020a_highway_speed_limit_from_the_sign() {
    let Some(scenario) = load("DEU_Test-1_1_T-1.xml") else { return };
    assert_consistent(&scenario);
    assert_eq!(scenario.version, FormatVersion::V2020a);
    assert_eq!(scenario.lanelets.len(), 4);
    assert_eq!(scenario.traffic_signs.len(), 1);
    assert_eq!(scenario.lanelet(3).and_then(|l| l.speed_limit_mps), Some(16.666666666666668));
    assert_eq!(scenario.lanelet(1).and_then(|l| l.speed_limit_mps), None);
    let first = scenario.lanelet(1).expect("lanelet 1");
    assert_eq!(first.left_bound[0], [0.0, 4.0]);
    assert_eq!(first.right_bound[75], [75.0, 0.0]);
    assert_eq!(first.successors, vec![3]);
    assert_eq!(first.centre_line()[0], [0.0, 2.0]);
    assert_eq!(first.lanelet_types, vec![commonroad::LaneletType::Highway]);
    assert_eq!(first.left_line_marking, Some(commonroad::LineMarking::NoMarking));
    assert_eq!((scenario.static_obstacles.len(), scenario.dynamic_obstacles.len()), (1, 1));
    assert_eq!(scenario.static_obstacles[0].initial_state.position_m, [65.0, 2.25]);
    let car = scenario.dynamic_obstacle(6).expect("obstacle 6");
    assert_eq!(car.trajectory.len(), 69);
    assert_eq!(car.final_time_step(), 69);
    let state = car.state_at(5).expect("state at step 5");
    assert_eq!(state.position_m, [22.0, 2.0]);
    assert_eq!(car.state_at(0).and_then(|s| s.velocity_mps), Some(10.0));
    let problem = &scenario.planning_problems[0];
    assert_eq!(problem.id, 8);
    assert_eq!(problem.initial_state.position_m, [35.1, 2.1]);
    assert_eq!(problem.initial_state.velocity_mps, 12.0);
    assert_eq!(problem.goal_states[0].time_step, Interval { start: 35, end: 40 });
    assert_eq!(problem.goal_states[0].position, Some(GoalPosition::Lanelets(vec![3])));
}

#[test]
fn usa_us101_2018b_recorded_highway_traffic() {
    let Some(scenario) = load("USA_US101-3_3_T-1.xml") else { return };
    assert_consistent(&scenario);
    assert_eq!(scenario.version, FormatVersion::V2018b);
    assert_eq!(scenario.lanelets.len(), 12);
    assert_eq!((scenario.static_obstacles.len(), scenario.dynamic_obstacles.len()), (0, 12));
    let lanelet = scenario.lanelet(31).expect("lanelet 31");
    assert_eq!(lanelet.left_bound[0], [-44.8542, 41.9582]);
    assert_eq!(lanelet.right_bound.last(), Some(&[84.6977, -76.2359]));
    let car = scenario.dynamic_obstacle(363).expect("obstacle 363");
    assert_eq!(car.initial_state.velocity_mps, Some(10.6621));
    assert_eq!(car.state_at(5).map(|s| s.position_m), Some([24.0798, -22.0025]));
    assert_eq!(car.final_time_step(), 31);
    let problem = &scenario.planning_problems[0];
    assert_eq!(problem.id, 396);
    assert_eq!(problem.initial_state.orientation_rad, -0.72);
    assert_eq!(problem.initial_state.velocity_mps, 9.65);
    let goal = &problem.goal_states[0];
    assert_eq!(goal.time_step, Interval { start: 30, end: 31 });
    assert_eq!(goal.velocity_mps, Some(Interval { start: 0.0, end: 8.6007 }));
    assert_eq!(goal.position, Some(GoalPosition::Lanelets(vec![31])));
}

#[test]
fn zam_tjunction_2020a_intersection_with_oncoming_traffic() {
    let Some(scenario) = load("ZAM_Tjunction-1_42_T-1.xml") else { return };
    assert_consistent(&scenario);
    assert_eq!(scenario.lanelets.len(), 12);
    assert_eq!(scenario.traffic_signs.len(), 12);
    assert_eq!(scenario.intersections.len(), 1);
    assert_eq!(scenario.intersections[0].incomings.len(), 3);
    assert!(scenario.lanelets.iter().all(|l| l.speed_limit_mps == Some(14.0)));
    let lanelet = scenario.lanelet(50195).expect("lanelet 50195");
    assert_eq!(lanelet.successors, vec![50209, 50211]);
    assert_eq!(lanelet.left_bound[0], [-131.4131, -35.0495]);
    assert_eq!((scenario.static_obstacles.len(), scenario.dynamic_obstacles.len()), (0, 5));
    let car = scenario.dynamic_obstacle(1).expect("obstacle 1");
    assert_eq!(car.initial_state.acceleration_mps2, Some(0.0));
    assert_eq!(car.state_at(5).map(|s| s.position_m), Some([52.946154, -4.1390844]));
    assert_eq!(car.final_time_step(), 147);
    let problem = &scenario.planning_problems[0];
    assert_eq!(problem.id, 60000);
    assert_eq!(problem.initial_state.position_m, [-10.071488, 0.40359501]);
    let goal = &problem.goal_states[0];
    assert_eq!(goal.time_step, Interval { start: 146, end: 147 });
    assert_eq!(goal.velocity_mps, Some(Interval { start: -2.3652294, end: 10.634771 }));
    assert_eq!(goal.position, Some(GoalPosition::Lanelets(vec![50203])));
}
