//! Drives the demo car across `scenarios::discovery_boxes` (100 m x 100 m at 0.25 m cells, all
//! unknown at the start, unknown cells traversable at cost 1.5): every 2 m it applies the cells
//! its 15 m scanner sees for the first time with `HybridAStar::update_cells` and replans with
//! `plan_from`, and prints the median and maximum wall-clock time of the update, the replan and
//! both, with the heuristic cells repaired per replan. The holonomic field for the goal is
//! computed before the drive by `prepare_heuristic` (timed separately).
//!
//! ```text
//! cargo run --release -p drive-stack-trajectory --features fixtures --example discovered_replan
//! cargo run --release -p drive-stack-trajectory --features fixtures --example discovered_replan -- --maze
//! ```
//!
//! `--maze` drives `scenarios::discovery_maze` (8 m corridors) instead of the box world.

use common::geometry::Pose2;
use std::time::Duration;
use trajectory::collision::collides_brute_force;
use trajectory::grid_search::weighted_distance_field;
use trajectory::hybrid_astar::{HybridAStar, HybridPlan};
use trajectory::scenarios::{self, Scanner};

/// Median and maximum, milliseconds.
fn median_max_ms(times: &[Duration]) -> (f64, f64) {
    let mut sorted = times.to_vec();
    sorted.sort_unstable();
    let ms = |d: &Duration| d.as_secs_f64() * 1e3;
    (sorted.get(sorted.len() / 2).map_or(0.0, ms), sorted.last().map_or(0.0, ms))
}

/// Update and replan, timed.
#[expect(clippy::disallowed_methods, reason = "the example times the updates and replans it runs")]
fn timed_step(
    planner: &mut HybridAStar,
    seen: &[(usize, usize, common::scan::CellState)],
    pose: &Pose2,
    direction: Option<trajectory::hybrid_astar::Direction>,
    goal: &trajectory::hybrid_astar::Goal,
) -> Result<(HybridPlan, Duration, Duration), String> {
    let began = std::time::Instant::now();
    planner.update_cells(seen).map_err(|e| e.to_string())?;
    let updated = std::time::Instant::now();
    let plan = planner.plan_from(pose, direction, goal).map_err(|e| e.to_string())?;
    Ok((plan, updated - began, updated.elapsed()))
}

/// The holonomic field for the goal before the drive (`prepare_heuristic`), timed, milliseconds.
#[expect(clippy::disallowed_methods, reason = "the example times the field it computes")]
fn timed_prepare(planner: &mut HybridAStar, goal: &trajectory::hybrid_astar::Goal) -> Result<f64, String> {
    let began = std::time::Instant::now();
    planner.prepare_heuristic(goal).map_err(|e| e.to_string())?;
    Ok(began.elapsed().as_secs_f64() * 1e3)
}

fn main() -> Result<(), String> {
    let maze = std::env::args().any(|a| a == "--maze");
    let scenario = if maze { scenarios::discovery_maze() } else { scenarios::discovery_boxes() };
    let mut planner =
        HybridAStar::from_cell_states(scenario.config, scenario.unknown_map()).map_err(|e| e.to_string())?;
    let prepare_ms = timed_prepare(&mut planner, &scenario.goal)?;
    let mut scanner = Scanner::new(&scenario.truth, 15.0, 6.0);
    let footprint = scenario.config.vehicle.footprint();
    let (mut pose, mut direction) = (scenario.start, None);
    let (mut updates, mut plans, mut both, mut repairs, mut seen_cells) = (vec![], vec![], vec![], vec![], vec![]);
    let mut max_expansions = 0;
    let mut reached = false;
    for _ in 0..200 {
        let seen = scanner.scan(&scenario.truth, &pose);
        seen_cells.push(seen.len());
        let (plan, update_time, plan_time) = timed_step(&mut planner, &seen, &pose, direction, &scenario.goal)?;
        updates.push(update_time);
        plans.push(plan_time);
        both.push(update_time + plan_time);
        repairs.push(planner.last_heuristic_repairs());
        max_expansions = max_expansions.max(plan.expansions);
        let Some(path) = plan.path else {
            return Err(format!("no path from {pose:?} after {} expansions", plan.expansions));
        };
        let next = 8.min(path.poses.len() - 1);
        for p in &path.poses[..=next] {
            if collides_brute_force(&scenario.truth, &footprint.at(&p.pose)) {
                return Err(format!("drove into an obstacle at {:?}", p.pose));
            }
        }
        (pose, direction) = (path.poses[next].pose, Some(path.poses[next].direction));
        if next + 1 == path.poses.len() {
            reached = true;
            break;
        }
    }
    let replans = both.len();
    let (update_median, update_max) = median_max_ms(&updates);
    let (plan_median, plan_max) = median_max_ms(&plans);
    let (both_median, both_max) = median_max_ms(&both);
    let (later_median, later_max) = median_max_ms(&both[1..]);
    repairs.sort_unstable();
    let cells = seen_cells.iter().sum::<usize>() as f64 / replans as f64;
    println!(
        "{replans} replans, reached the goal: {reached}, {cells:.0} new cells per scan, at most {max_expansions} expansions"
    );
    println!("update_cells: median {update_median:.2} ms, max {update_max:.2} ms");
    println!("plan_from:    median {plan_median:.2} ms, max {plan_max:.2} ms");
    println!("both:         median {both_median:.2} ms, max {both_max:.2} ms");
    println!("both without the first replan: median {later_median:.2} ms, max {later_max:.2} ms");
    let over = both.iter().filter(|d| d.as_secs_f64() > 0.020).count();
    let mut sorted = both.clone();
    sorted.sort_unstable();
    let p90 = sorted.get(replans * 9 / 10).map_or(0.0, |d| d.as_secs_f64() * 1e3);
    println!("both: 90th percentile {p90:.2} ms, {over} of {replans} over 20 ms");
    println!("prepare_heuristic before the drive (the holonomic field from scratch): {prepare_ms:.2} ms");
    println!(
        "heuristic cells repaired per replan: median {}, max {}",
        repairs.get(replans / 2).copied().unwrap_or(0),
        repairs.last().copied().unwrap_or(0)
    );
    let known = scanner.known();
    let costs: Vec<f64> = (0..known.len())
        .map(|i| match (known[i], scenario.truth.cells()[i]) {
            (false, _) => 1.5,
            (true, true) => f64::INFINITY,
            (true, false) => 1.0,
        })
        .collect();
    let goal_cell = scenario.truth.cell_of(scenario.goal.position).ok_or("the goal is outside")?;
    let (columns, rows) = (scenario.truth.columns(), scenario.truth.rows());
    let scratch = weighted_distance_field(columns, rows, &costs, goal_cell, 0.25).map_err(|e| e.to_string())?;
    println!("a from-scratch holonomic field on the final map expands {} cells", scratch.expanded_cells);
    Ok(())
}
