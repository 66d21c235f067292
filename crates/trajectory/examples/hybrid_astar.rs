//! Hybrid A* on a grid CSV from the command line.
//!
//! ```text
//! cargo run --release -p drive-stack-trajectory --example hybrid_astar -- \
//!     --grid crates/trajectory/examples/data/reference_demo.csv --cell-size 2 \
//!     --start 10,10,1.5708 --goal 50,50,-1.5708 --heading-bins 24 --step 3 --json
//! cargo run --release -p drive-stack-trajectory --example hybrid_astar -- \
//!     --grid crates/trajectory/examples/data/parking_lot.csv --cell-size 0.25 \
//!     --start 3,8.6,0 --goal 14.9,2,1.5708 --heading-bins 72 --step 1 --json
//! cargo run --release -p drive-stack-trajectory --example hybrid_astar -- \
//!     --grid crates/trajectory/examples/data/maze.csv --start 2,2,0 --goal 14,14,1.5708 \
//!     --wheelbase 0.5 --length 0.8 --width 0.5 --rear-overhang 0.15 --steer-samples 7 --step 1 \
//!     --heading-bins 36 --json
//! ```
//!
//! The grid CSV is `0` free / `1` occupied, line 1 is row 0 (lowest y), origin at (0, 0).
//! `planning_ms` covers building the planner (distance transform) and planning (holonomic
//! Dijkstra and search). With `--json` the last line is `{"found", "path": [[x, y, heading, direction], ...],
//! "length_m", "expansions", "planning_ms"}` with direction 1 forward and -1 in reverse.
//! No path is `found: false` and exit code 0; a bad argument, a bad grid, or a start or goal
//! outside the grid or in collision exits with code 2.

use clap::Parser;
use common::geometry::{Pose2, Vec2};
use common::maps::OccupancyGrid;
use std::path::PathBuf;
use std::process::ExitCode;
use trajectory::hybrid_astar::{Goal, HybridAStar, HybridAStarConfig, HybridPlan, VehicleConfig};

/// Plan a path for a car-like vehicle on an occupancy grid with Hybrid A*.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Grid CSV (0 free, 1 occupied; line 1 is row 0, the lowest y).
    #[arg(long)]
    grid: PathBuf,
    /// Start rear-axle pose `x,y,heading` (metres, radians).
    #[arg(long, allow_hyphen_values = true)]
    start: String,
    /// Goal `x,y` or `x,y,heading` (metres, radians).
    #[arg(long, allow_hyphen_values = true)]
    goal: String,
    /// Edge length of a grid cell, metres (also the search resolution in x and y).
    #[arg(long, default_value_t = 1.0)]
    cell_size: f64,
    /// Wheelbase, metres.
    #[arg(long, default_value_t = 3.0)]
    wheelbase: f64,
    /// Body length, metres.
    #[arg(long, default_value_t = 4.3)]
    length: f64,
    /// Body width, metres.
    #[arg(long, default_value_t = 2.0)]
    width: f64,
    /// Rear axle to rear bumper, metres.
    #[arg(long, default_value_t = 1.0)]
    rear_overhang: f64,
    /// Largest steering angle, radians.
    #[arg(long, default_value_t = 0.6)]
    max_steer: f64,
    /// Steering angles per direction.
    #[arg(long, default_value_t = 5)]
    steer_samples: usize,
    /// Length of a motion primitive, metres (default 1.5 cell sizes).
    #[arg(long)]
    step: Option<f64>,
    /// Heading cells per full turn.
    #[arg(long, default_value_t = 72)]
    heading_bins: usize,
    /// Forward driving only (Dubins instead of Reeds-Shepp).
    #[arg(long)]
    no_reverse: bool,
    /// Print one JSON object as the last line.
    #[arg(long)]
    json: bool,
}

fn parse_numbers(text: &str, what: &str, counts: &[usize]) -> Result<Vec<f64>, String> {
    let values: Result<Vec<f64>, _> = text.split(',').map(|v| v.trim().parse::<f64>()).collect();
    let values = values.map_err(|e| format!("--{what} '{text}': {e}"))?;
    if !counts.contains(&values.len()) {
        return Err(format!("--{what} '{text}': expected {counts:?} comma-separated numbers"));
    }
    if values.iter().any(|v| !v.is_finite()) {
        return Err(format!("--{what} '{text}': values must be finite"));
    }
    Ok(values)
}

/// Builds the planner (collision tables) and plans (holonomic heuristic and search), timed.
#[expect(clippy::disallowed_methods, reason = "the example reports its planning time")]
fn timed_plan(
    config: HybridAStarConfig,
    grid: OccupancyGrid,
    start: &Pose2,
    goal: &Goal,
) -> (Result<HybridPlan, String>, f64) {
    let began = std::time::Instant::now();
    let plan =
        HybridAStar::new(config, grid).and_then(|mut planner| planner.plan(start, goal)).map_err(|e| e.to_string());
    (plan, began.elapsed().as_secs_f64() * 1e3)
}

fn run(args: &Args) -> Result<(), String> {
    let start = parse_numbers(&args.start, "start", &[3])?;
    let goal = parse_numbers(&args.goal, "goal", &[2, 3])?;
    let grid = OccupancyGrid::load_csv(&args.grid, args.cell_size, Vec2::ZERO).map_err(|e| e.to_string())?;
    let config = HybridAStarConfig {
        vehicle: VehicleConfig {
            wheelbase_m: args.wheelbase,
            length_m: args.length,
            rear_overhang_m: args.rear_overhang,
            width_m: args.width,
            max_steer_rad: args.max_steer,
        },
        heading_bins: args.heading_bins,
        steer_samples: args.steer_samples,
        step_m: args.step.unwrap_or(1.5 * args.cell_size),
        sample_step_m: 0.5,
        allow_reverse: !args.no_reverse,
        ..HybridAStarConfig::default()
    };
    let start = Pose2::new(start[0], start[1], start[2]);
    let goal = match goal.as_slice() {
        [x, y, heading] => Goal::pose(Pose2::new(*x, *y, *heading)),
        [x, y] => Goal::position(*x, *y),
        _ => unreachable!("parse_numbers checked the count"),
    };
    let (plan, planning_ms) = timed_plan(config, grid, &start, &goal);
    let plan = plan?;
    let (found, path, length_m) = match &plan.path {
        Some(path) => {
            let poses: Vec<[f64; 4]> =
                path.poses.iter().map(|p| [p.pose.x_m, p.pose.y_m, p.pose.heading_rad, p.direction.sign()]).collect();
            (true, poses, path.length_m)
        }
        None => (false, Vec::new(), 0.0),
    };
    println!(
        "found: {found}, {} poses, {length_m:.2} m, {} direction switches, {} expansions, {planning_ms:.3} ms",
        path.len(),
        plan.path.as_ref().map_or(0, |p| p.direction_switches()),
        plan.expansions
    );
    if args.json {
        let json = serde_json::json!({
            "found": found,
            "path": path,
            "length_m": length_m,
            "expansions": plan.expansions,
            "planning_ms": planning_ms,
        });
        println!("{json}");
    }
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::from(2)
        }
    }
}
