//! The discovery run's trajectory stage ([`ExplorePlanner`]): maps each scan at the estimate of
//! its instant, hands the changed cells to Hybrid A* (which repairs its heuristic incrementally)
//! and decides whether to replan, from the car's estimated pose and its direction of travel.
//!
//! Replanning rules, in order: the first plan; a retry after a failed plan (every `retry_s`);
//! the rest of the plan crosses a cell now known occupied (`Blocked`); the estimate is off the
//! plan by more than `deviation_m` (`OffPlan`); a cheaper way opened (`CheaperWay`). The last
//! compares the plan's excess over the heuristic: the rest of the plan's cost minus the
//! holonomic distance from the car. Turns keep the excess above zero all along, but it only
//! grows when the distance drops without the plan getting shorter, that is when cells on a
//! shorter way were seen free; a growth over `cheaper_by_m` (at most every `min_interval_s`)
//! replans.

use super::{LocalizationStage, StackError};
use crate::ports::{ExplorePlan, ExplorePlanInput, LocalizationOutput};
use crate::runtime::stage_thread::Stage;
use crate::scenario::LoadedScenario;
use crate::scenario::explore::{ReplanSpec, UnknownSpec};
use common::geometry::{Pose2, Vec2};
use common::messages::{Health, Trajectory};
use common::scan::CellState;
use common::time::{Duration, Stamp};
use localization::mapping::{GridGeometry, InverseSensorModel, OccupancyMapper};
use output::sections::{ReplanEvent, ReplanReason};
use sim::TICK_S;
use sim::explore::ExploreWorld;
use sim::sensors::LocalizationInput;
use std::sync::Arc;
use trajectory::hybrid_astar::{
    CellMap, Direction, Goal, HybridAStar, HybridAStarConfig, HybridPath, HybridPlan, SpeedProfile, UnknownCells,
};

/// Log-odds of a cell a map known in advance calls free: p = 0.27, so two scans' hits (0.85
/// each) make it occupied (a road block on a known street).
const PRIOR_FREE_LOG_ODDS: f64 = -1.0;
/// Log-odds of a cell a map known in advance calls occupied.
const PRIOR_OCCUPIED_LOG_ODDS: f64 = 2.0;

/// The search's position cells, metres: the maps here are 100 m across, and a search on the
/// 0.25 m grid's cells expanded near-duplicates of every pose while it looked for a way round.
const STATE_CELL_M: f64 = 0.5;

/// The planner's car is this much larger on every side than the real one, metres: a wall's
/// corner post that no beam hit squarely stays unknown (and optimistic planning drives through
/// unknown cells), and the retimed path between Hybrid A*'s 0.25 m collision samples can cut
/// a corner by a few centimetres; both put a car planned without a margin into a wall.
const PLAN_MARGIN_M: f64 = 0.25;

/// `vehicle` grown by [`PLAN_MARGIN_M`] on every side (the rear axle stays where it is).
fn with_margin(vehicle: trajectory::hybrid_astar::VehicleConfig) -> trajectory::hybrid_astar::VehicleConfig {
    trajectory::hybrid_astar::VehicleConfig {
        length_m: vehicle.length_m + 2.0 * PLAN_MARGIN_M,
        rear_overhang_m: vehicle.rear_overhang_m + PLAN_MARGIN_M,
        width_m: vehicle.width_m + 2.0 * PLAN_MARGIN_M,
        ..vehicle
    }
}

/// The particle filter as the discovery run's localization stage.
pub struct ExploreLocalization(LocalizationStage);

impl Stage for ExploreLocalization {
    type Input = LocalizationInput;
    type Output = LocalizationOutput;
    fn step(&mut self, input: LocalizationInput) -> LocalizationOutput {
        self.0.step(input)
    }
}

/// The mapper and Hybrid A* as the discovery run's trajectory stage.
pub struct ExplorePlanner {
    mapper: OccupancyMapper,
    scanner: sim::scanner::ScannerSpec,
    planner: HybridAStar,
    goal: Vec2,
    profile: SpeedProfile,
    replan: ReplanSpec,
    handover: Duration,
    plans: u64,
    current: Option<Kept>,
    failed_at: Option<Stamp>,
}

/// The plan being followed and what the cheaper-way rule remembers of it.
struct Kept {
    plan: Arc<ExplorePlan>,
    path: HybridPath,
    /// The path pose nearest the car at the last step (the search for the next starts here).
    index: usize,
    made_at: Stamp,
    /// The smallest excess of the plan over the heuristic seen since it was made, metres.
    least_excess_m: f64,
}

impl ExplorePlanner {
    /// The map as the planner knows it now.
    #[must_use]
    pub fn known_cells(&self) -> &[CellState] {
        self.mapper.states()
    }

    /// The index of the path pose nearest `position`, searched from `from` over the rest of
    /// its driving direction's segment and the cusp that ends it (so the search never jumps
    /// across a cusp to the segment that drives back).
    fn nearest_index(path: &HybridPath, from: usize, position: Vec2) -> usize {
        let poses = &path.poses;
        let Some(direction) = poses.get(from).map(|p| p.direction) else { return from };
        let mut best = (from, f64::INFINITY);
        for (index, pose) in poses.iter().enumerate().skip(from) {
            let distance_m = pose.pose.position().distance(position);
            if distance_m < best.1 {
                best = (index, distance_m);
            }
            if pose.direction != direction {
                break;
            }
        }
        best.0
    }

    /// The rest of the kept plan's cost on the map as now known and its excess over the
    /// heuristic at the car (`None` when the rest is blocked).
    fn rest_and_excess_m(&mut self, estimate: Pose2) -> Option<(f64, f64)> {
        let kept = self.current.as_mut()?;
        kept.index = Self::nearest_index(&kept.path, kept.index, estimate.position());
        let rest_m = self.planner.path_cost(&kept.path, kept.index)?;
        let heuristic_m = self.planner.heuristic_m(&estimate).unwrap_or(f64::INFINITY);
        Some((rest_m, rest_m - heuristic_m))
    }

    fn reason_to_replan(&mut self, stamp: Stamp, estimate: Pose2) -> Option<ReplanReason> {
        let Some(kept) = &self.current else {
            return Some(if self.failed_at.is_some() { ReplanReason::Retry } else { ReplanReason::First });
        };
        let made_at = kept.made_at;
        let Some((_, excess_m)) = self.rest_and_excess_m(estimate) else {
            return Some(ReplanReason::Blocked);
        };
        // Off the path, not off the plan's timing: the bicycle's controller keeps its own clock.
        let kept = self.current.as_ref()?;
        let nearest = kept.path.poses.get(kept.index).map_or(estimate.position(), |p| p.pose.position());
        if nearest.distance(estimate.position()) > self.replan.deviation_m.get() {
            return Some(ReplanReason::OffPlan);
        }
        let kept = self.current.as_mut()?;
        kept.least_excess_m = kept.least_excess_m.min(excess_m);
        let old_enough = (stamp - made_at).as_secs_f64() >= self.replan.min_interval_s.get();
        (excess_m.is_finite() && excess_m - kept.least_excess_m > self.replan.cheaper_by_m.get() && old_enough)
            .then_some(ReplanReason::CheaperWay)
    }

    fn plan(
        &mut self,
        input: &ExplorePlanInput,
        estimate: Pose2,
        reason: ReplanReason,
    ) -> (ExplorePlan, Option<HybridPath>) {
        self.plans += 1;
        let start = input.stamp + self.handover;
        let direction = if input.speed_mps > 0.05 {
            Some(Direction::Forward)
        } else if input.speed_mps < -0.05 {
            Some(Direction::Reverse)
        } else {
            None
        };
        let goal = Goal::position(self.goal.x, self.goal.y);
        // The search alone (the step's wall time, map update included, is the runtime's).
        let started = crate::runtime::wall_clock_now();
        let planned = self.planner.plan_from(&estimate, direction, &goal);
        let search_ms = started.elapsed().as_secs_f64() * 1e3;
        let heuristic_repairs = self.planner.last_heuristic_repairs() as u64;
        let event = |found: bool, expansions: usize, length_m: f64| ReplanEvent {
            time_s: input.stamp.as_secs_f64(),
            reason,
            expansions: expansions as u64,
            found,
            length_m,
            planning_ms: 0.0,
            search_ms,
            heuristic_repairs,
        };
        let failed = |reason_text: String, event: ReplanEvent, id: u64| {
            let plan = ExplorePlan {
                id,
                trajectory: Arc::new(Trajectory {
                    stamp: start,
                    points: Vec::new(),
                    health: Health::degraded(reason_text.clone()),
                }),
                length_m: 0.0,
                failure: Some(reason_text),
                replan: Some(event),
                changes: Arc::from([]),
            };
            (plan, None)
        };
        match planned {
            Ok(HybridPlan { path: Some(path), expansions }) => {
                let first = path.poses.get(1).map(|p| p.direction);
                let rolling_mps = match (direction, first) {
                    (Some(now), Some(next)) if now == next => input.speed_mps.abs(),
                    _ => 0.0,
                };
                let trajectory = trajectory::hybrid_astar::retime_from(&path, start, rolling_mps, self.profile, TICK_S);
                let plan = ExplorePlan {
                    id: self.plans,
                    trajectory: Arc::new(trajectory),
                    length_m: path.length_m,
                    failure: None,
                    replan: Some(event(true, expansions, path.length_m)),
                    changes: Arc::from([]),
                };
                (plan, Some(path))
            }
            Ok(HybridPlan { path: None, expansions }) => failed(
                format!(
                    "Hybrid A* found no path from ({:.2}, {:.2}) to the goal ({:.2}, {:.2}) after {expansions} expansions",
                    estimate.x_m, estimate.y_m, self.goal.x, self.goal.y
                ),
                event(false, expansions, 0.0),
                self.plans,
            ),
            Err(error) => failed(format!("Hybrid A* cannot plan: {error}"), event(false, 0, 0.0), self.plans),
        }
    }
}

impl Stage for ExplorePlanner {
    type Input = ExplorePlanInput;
    type Output = Arc<ExplorePlan>;
    fn step(&mut self, input: ExplorePlanInput) -> Arc<ExplorePlan> {
        let mut changes: Vec<(usize, usize, CellState)> = Vec::new();
        for (scan, pose) in &input.scans {
            // A rejected scan (a non-finite pose or range) maps nothing; the next one will.
            if let Ok(changed) = self.mapper.integrate(scan, self.scanner.sensor_pose(pose)) {
                changes.extend(changed);
            }
        }
        if !changes.is_empty()
            && let Err(error) = self.planner.update_cells(&changes)
        {
            // The mapper's grid is the planner's, so this cannot happen; say so if it does.
            tracing::error!("the planner rejected the map's changes: {error}");
        }
        let changes: Arc<[(usize, usize, CellState)]> = Arc::from(changes);
        let kept =
            |plan: &Arc<ExplorePlan>, changes| Arc::new(ExplorePlan { replan: None, changes, ..(**plan).clone() });
        let Some(estimate) = input.estimate else {
            let idle = ExplorePlan {
                id: 0,
                trajectory: Arc::new(Trajectory { stamp: input.stamp, points: Vec::new(), health: Health::Nominal }),
                length_m: 0.0,
                failure: None,
                replan: None,
                changes,
            };
            return Arc::new(idle);
        };
        let retry_due = self.failed_at.is_none_or(|at| (input.stamp - at).as_secs_f64() >= self.replan.retry_s.get());
        let reason = self.reason_to_replan(input.stamp, estimate);
        let Some(reason) = reason.filter(|r| *r != ReplanReason::Retry || retry_due) else {
            return match &self.current {
                Some(current) => kept(&current.plan, changes),
                None => Arc::new(ExplorePlan {
                    id: self.plans,
                    trajectory: Arc::new(Trajectory {
                        stamp: input.stamp,
                        points: Vec::new(),
                        health: Health::Nominal,
                    }),
                    length_m: 0.0,
                    failure: Some("waiting to retry".into()),
                    replan: None,
                    changes,
                }),
            };
        };
        let (mut plan, path) = self.plan(&input, estimate, reason);
        plan.changes = changes;
        let plan = Arc::new(plan);
        match path {
            None => {
                self.failed_at = Some(input.stamp);
                self.current = None;
            }
            Some(path) => {
                self.failed_at = None;
                self.current = Some(Kept {
                    plan: Arc::clone(&plan),
                    path,
                    index: 0,
                    made_at: input.stamp,
                    least_excess_m: f64::INFINITY,
                });
                if let Some((_, excess_m)) = self.rest_and_excess_m(estimate)
                    && let Some(kept) = self.current.as_mut()
                {
                    kept.least_excess_m = excess_m;
                }
            }
        }
        plan
    }
}

/// Builds the discovery stages for a scenario and its world, and the length of the path Hybrid
/// A* finds from the start with the whole map known (the yardstick of the driven distance).
pub fn build_explore_stack(
    loaded: &LoadedScenario,
    world: &ExploreWorld,
) -> Result<(ExploreLocalization, ExplorePlanner, Option<f64>), StackError> {
    let scenario = &loaded.scenario;
    let spec = crate::scenario::explore::spec_of(loaded)?;
    let config_error = |message: String| StackError::Config { stage: "trajectory", message };
    let localization = ExploreLocalization(LocalizationStage::new(scenario, world.base.landmarks.clone())?);
    let truth = world.truth();
    let unknown_cells = match spec.unknown {
        UnknownSpec::Optimistic { cost_factor } => UnknownCells::Traversable { cost_factor },
        UnknownSpec::Pessimistic => UnknownCells::Blocked,
    };
    let planner_config = HybridAStarConfig {
        vehicle: with_margin(world.base.vehicle),
        heading_bins: 36,
        step_m: 1.0,
        sample_step_m: 0.25,
        steer_samples: 5,
        max_expansions: spec.max_expansions,
        unknown_cells,
        state_cell_m: Some(STATE_CELL_M),
        // A car whose estimate drifted into its margin is led out of it rather than refused.
        start_slack_m: PLAN_MARGIN_M,
        ..HybridAStarConfig::default()
    };
    // The yardstick: the whole map known from the start.
    let shortest_known_m = HybridAStar::new(planner_config, truth.clone())
        .map_err(|e| config_error(e.to_string()))?
        .plan(&world.base.pose, &Goal::position(world.goal.x, world.goal.y))
        .ok()
        .and_then(|plan| plan.path)
        .map(|path| path.length_m);
    let mut mapper = OccupancyMapper::new(GridGeometry::of(truth), InverseSensorModel::default())
        .map_err(|e| config_error(e.to_string()))?;
    if let Some(prior) = &world.prior {
        mapper
            .seed_known(prior, PRIOR_FREE_LOG_ODDS, PRIOR_OCCUPIED_LOG_ODDS)
            .map_err(|e| config_error(e.to_string()))?;
    }
    // The car stands on free ground.
    mapper.seed_free(&world.base.footprint());
    let map = CellMap {
        columns: truth.columns(),
        rows: truth.rows(),
        cell_size_m: truth.cell_size_m(),
        origin: truth.origin(),
        states: mapper.states().to_vec(),
    };
    let planner = HybridAStar::from_cell_states(planner_config, map).map_err(|e| config_error(e.to_string()))?;
    Ok((
        localization,
        ExplorePlanner {
            mapper,
            scanner: *world.scanner(),
            planner,
            goal: world.goal,
            profile: SpeedProfile {
                speed_mps: spec.speed_mps.get(),
                accel_mps2: spec.accel_mps2.get(),
                switch_pause_s: spec.switch_pause_s.get(),
            },
            replan: spec.replan,
            handover: Duration::from_secs_f64(scenario.latency.trajectory_ms.get() / 1000.0),
            plans: 0,
            current: None,
            failed_at: None,
        },
        shortest_known_m,
    ))
}
