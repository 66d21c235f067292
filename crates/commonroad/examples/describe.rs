//! Prints a CommonRoad scenario's planning problem, route and obstacles in a few lines:
//! `cargo run -p drive-stack-commonroad --example describe -- SCENARIO.xml`.

use commonroad::{load_scenario, plan_route};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).ok_or("usage: describe SCENARIO.xml")?;
    let scenario = load_scenario(&path)?;
    println!(
        "{} ({}), dt {} s, {} lanelets, {} static, {} dynamic obstacles",
        scenario.id,
        scenario.version.as_str(),
        scenario.time_step_s,
        scenario.lanelets.len(),
        scenario.static_obstacles.len(),
        scenario.dynamic_obstacles.len()
    );
    for problem in &scenario.planning_problems {
        let start = problem.initial_state;
        println!(
            "problem {}: start ({:.1}, {:.1}) heading {:.2} rad at {:.1} m/s",
            problem.id, start.position_m[0], start.position_m[1], start.orientation_rad, start.velocity_mps
        );
        for goal in &problem.goal_states {
            println!(
                "  goal steps {}..={}, position {:?}, orientation {:?}, velocity {:?}",
                goal.time_step.start, goal.time_step.end, goal.position, goal.orientation_rad, goal.velocity_mps
            );
        }
        match plan_route(&scenario.lanelets, problem) {
            Ok(route) => {
                let line = route.reference_line();
                println!(
                    "  route {:?}, {} lane changes, {:.1} m",
                    route.lanelet_ids(),
                    route.lane_changes(),
                    line.last().map_or(0.0, |p| p.arc_length_m)
                );
            }
            Err(error) => println!("  no route: {error}"),
        }
    }
    for obstacle in &scenario.static_obstacles {
        let s = obstacle.initial_state;
        println!(
            "static {} {:?} at ({:.1}, {:.1}) {:?}",
            obstacle.id, obstacle.obstacle_type, s.position_m[0], s.position_m[1], obstacle.shape
        );
    }
    for obstacle in &scenario.dynamic_obstacles {
        let first = obstacle.initial_state;
        let last = obstacle.trajectory.last().copied().unwrap_or(first);
        println!(
            "dynamic {} {:?}: steps {}..={}, ({:.1}, {:.1}) {:.1} m/s -> ({:.1}, {:.1}) {:.1} m/s",
            obstacle.id,
            obstacle.obstacle_type,
            first.time_step,
            last.time_step,
            first.position_m[0],
            first.position_m[1],
            first.velocity_mps.unwrap_or(f64::NAN),
            last.position_m[0],
            last.position_m[1],
            last.velocity_mps.unwrap_or(f64::NAN)
        );
    }
    Ok(())
}
