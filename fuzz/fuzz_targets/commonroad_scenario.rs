//! The CommonRoad scenario reader (2018b and 2020a XML). A rejected file names the file, a line
//! of it and the element; an accepted one has finite geometry and, for each planning problem,
//! a route through the successor graph or a clear reason why there is none, whose reference line
//! is finite.
#![no_main]

use commonroad::route::plan_route;
use drive_stack_fuzz::{FILE, assert_commonroad_located};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match commonroad::parse_scenario(text, FILE) {
        Ok(scenario) => {
            for lanelet in &scenario.lanelets {
                let finite = |points: &[[f64; 2]]| points.iter().flatten().all(|v| v.is_finite());
                assert!(finite(&lanelet.left_bound) && finite(&lanelet.right_bound), "lanelet {}", lanelet.id);
                assert!(finite(&lanelet.centre_line()), "lanelet {}'s centre line", lanelet.id);
            }
            for obstacle in &scenario.dynamic_obstacles {
                assert!(
                    obstacle.state_at(obstacle.final_time_step()).is_some(),
                    "obstacle {}'s last state",
                    obstacle.id
                );
            }
            for problem in &scenario.planning_problems {
                match plan_route(&scenario.lanelets, problem) {
                    Ok(route) => {
                        assert!(!route.lanelet_ids().is_empty());
                        for point in route.reference_line() {
                            let values = [point.position_m[0], point.position_m[1], point.arc_length_m];
                            assert!(values.iter().all(|v| v.is_finite()), "a finite reference line: {point:?}");
                        }
                    }
                    Err(error) => assert!(!error.to_string().is_empty()),
                }
            }
        }
        Err(error) => assert_commonroad_located(&error, text),
    }
});
