//! Writes a trivial solution for a scenario's first planning problem: the initial state driven
//! straight on at its initial speed, zero steering, up to the goal's latest time step (or 30
//! steps). Meant to check that the solution file is accepted by the official tools
//! (`tools/commonroad-judge/judge.sh`); it is not a planner and will rarely reach the goal.
//!
//! `cargo run -p drive-stack-commonroad --example trivial_solution -- SCENARIO.xml OUT.xml [KS2:SM1]`

use commonroad::{CostFunction, KsState, Solution, VehicleModel, VehicleType, load_scenario, write_solution};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arguments: Vec<String> = std::env::args().skip(1).collect();
    let (Some(scenario_path), Some(output_path)) = (arguments.first(), arguments.get(1)) else {
        return Err("usage: trivial_solution SCENARIO.xml OUT.xml".into());
    };
    let scenario = load_scenario(scenario_path)?;
    let problem = scenario.planning_problems.first().ok_or("no planning problem")?;
    let start = problem.initial_state;
    let last_step = problem.goal_states.iter().map(|goal| goal.time_step.end).max().unwrap_or(30);
    let states = (start.time_step..=last_step)
        .map(|step| {
            let elapsed_s = f64::from(step - start.time_step) * scenario.time_step_s;
            let travelled_m = start.velocity_mps * elapsed_s;
            KsState {
                time_step: step,
                x_m: start.position_m[0] + travelled_m * start.orientation_rad.cos(),
                y_m: start.position_m[1] + travelled_m * start.orientation_rad.sin(),
                steering_angle_rad: 0.0,
                velocity_mps: start.velocity_mps,
                orientation_rad: start.orientation_rad,
            }
        })
        .collect();
    let solution = Solution {
        scenario_id: scenario.id.clone(),
        format_version: scenario.version,
        vehicle_model: VehicleModel::Ks,
        vehicle_type: VehicleType::Bmw320i,
        cost_function: CostFunction::Sm1,
        planning_problem_id: problem.id,
        states,
    };
    std::fs::write(output_path, write_solution(&solution)?)?;
    println!("{}: {} states written to {output_path}", solution.benchmark_id(), solution.states.len());
    Ok(())
}
