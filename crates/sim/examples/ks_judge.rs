//! Drives the KS model (vehicle type 2, BMW 320i) along a CommonRoad scenario's route with a
//! pure-pursuit steering law on the reference line and a speed-holding acceleration, writes the
//! states as a KS solution, and, with `--judge`, runs the official checker on it
//! (`tools/commonroad-judge/judge.sh`). Not a planner: it ignores obstacles and the goal's time
//! window; it shows that states from `sim::ks::step_ks` pass the checker's kinematic
//! feasibility test.
//!
//! `cargo run -p drive-stack-sim --example ks_judge -- SCENARIO.xml OUT.xml [--judge]`

use commonroad::route::ReferencePoint;
use commonroad::{CostFunction, Solution, VehicleModel, VehicleType, load_scenario, plan_route, write_solution};
use sim::ks::{KsInput, KsState, input_admissible, step_ks};

/// Pure pursuit from the rear axle: the steering angle that puts the axle on an arc through the
/// reference-line point `lookahead_m` ahead of the point nearest to it.
fn pure_pursuit_steering_rad(state: &KsState, line: &[ReferencePoint], params: &commonroad::VehicleParameters) -> f64 {
    let nearest = line
        .iter()
        .enumerate()
        .min_by(|(_, a), (_, b)| {
            let d = |p: &ReferencePoint| (p.position_m[0] - state.x_m).hypot(p.position_m[1] - state.y_m);
            d(a).total_cmp(&d(b))
        })
        .map_or(0, |(at, _)| at);
    let lookahead_m = (1.2 * state.velocity_mps).max(6.0);
    let start_s = line.get(nearest).map_or(0.0, |p| p.arc_length_m);
    let target = line
        .iter()
        .skip(nearest)
        .find(|p| p.arc_length_m - start_s >= lookahead_m)
        .or(line.last())
        .map_or([state.x_m, state.y_m], |p| p.position_m);
    // Between reference points the target is interpolated by distance from the axle.
    let (dx, dy) = (target[0] - state.x_m, target[1] - state.y_m);
    let distance_m = dx.hypot(dy).max(1e-3);
    let alpha = dy.atan2(dx) - state.orientation_rad;
    (2.0 * params.wheelbase_m() * alpha.sin() / distance_m).atan()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arguments: Vec<String> = std::env::args().skip(1).collect();
    let (Some(scenario_path), Some(output_path)) = (arguments.first(), arguments.get(1)) else {
        return Err("usage: ks_judge SCENARIO.xml OUT.xml [--judge]".into());
    };
    let scenario = load_scenario(scenario_path)?;
    let problem = scenario.planning_problems.first().ok_or("no planning problem")?;
    let route = plan_route(&scenario.lanelets, problem)?;
    let line = route.reference_line();
    println!(
        "route {:?}: {} points, {:.1} m",
        route.lanelet_ids(),
        line.len(),
        line.last().map_or(0.0, |p| p.arc_length_m)
    );
    let vehicle_type = VehicleType::Bmw320i;
    let params = vehicle_type.parameters();
    let start = problem.initial_state;
    let dt_s = scenario.time_step_s;
    let mut state = KsState::from_centre(start.position_m, 0.0, start.velocity_mps, start.orientation_rad, &params);
    let last_step = problem.goal_states.iter().map(|goal| goal.time_step.end).max().unwrap_or(start.time_step + 30);
    let mut states = vec![state.to_solution(start.time_step, &params)];
    let mut max_steer_rad: f64 = 0.0;
    for step in start.time_step..last_step {
        let wanted_rad = pure_pursuit_steering_rad(&state, &line, &params);
        let mut input = KsInput {
            steering_rate_radps: ((wanted_rad - state.steering_angle_rad) / dt_s)
                .clamp(params.steering_rate_min_radps, params.steering_rate_max_radps),
            acceleration_mps2: (0.5 * (start.velocity_mps - state.velocity_mps)).clamp(-3.0, 2.0),
        };
        if !input_admissible(&state, input, &params) {
            input.acceleration_mps2 = 0.0;
        }
        state = step_ks(state, input, dt_s, &params);
        max_steer_rad = max_steer_rad.max(state.steering_angle_rad.abs());
        states.push(state.to_solution(step + 1, &params));
    }
    let solution = Solution {
        scenario_id: scenario.id.clone(),
        format_version: scenario.version,
        vehicle_model: VehicleModel::Ks,
        vehicle_type,
        cost_function: CostFunction::Sm1,
        planning_problem_id: problem.id,
        states,
    };
    std::fs::write(output_path, write_solution(&solution)?)?;
    println!(
        "{}: {} states written to {output_path}, largest steering angle {max_steer_rad:.3} rad",
        solution.benchmark_id(),
        solution.states.len()
    );
    if arguments.iter().any(|argument| argument == "--judge") {
        let judge = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tools/commonroad-judge/judge.sh");
        let status = std::process::Command::new(judge).arg(scenario_path).arg(output_path).status()?;
        println!("judge exit status: {}", status.code().map_or("killed".to_owned(), |code| code.to_string()));
    }
    Ok(())
}
