//! A discovery run as a kind of run: the particle filter on the landmark posts, the mapper and
//! Hybrid A* in the trajectory stage, the ego on its plan in a maze or a street network it
//! discovers with its scanner. The run ends when the rear axle is within the goal tolerance, at
//! `max_duration_s`, on Ctrl-C or when a stage panics; a failed plan stops the car and is
//! retried, it does not end the run.
//!
//! The scanner fires with every localization input; the scan waits here until the filter's
//! estimate for the same instant arrives, then goes to the planner with it, so the map is built
//! on the estimate, never on the true pose. The report gets the known map's quality at the end
//! (cells known, cells wrong against the truth).

use super::stages::StackError;
use super::stages::explore::build_explore_stack;
use super::{Drive, Ending, Flow, Inlets, RunOptions, RunOutcome, Sinks, Stages, run};
use crate::ports::{ExplorePlan, ExplorePlanInput, LocalizationOutput};
use crate::scenario::LoadedScenario;
use common::frenet::Lanes;
use common::geometry::{Pose2, Vec2};
use common::maps::LandmarkMap;
use common::messages::{Health, PoseEstimate, Predictions, Trajectory};
use common::scan::{CellState, RangeScan};
use common::time::{Duration, Stamp};
use common::units::angle_diff;
use output::metrics::MotionMetrics;
use output::recording::{MapLine, StaticMap};
use output::report::Report;
use output::run_log::OwnedFrame;
use output::sections::ExploreReport;
use sim::TICK_S;
use sim::explore::ExploreWorld;
use std::sync::Arc;

/// No lanes off the road: one lane as wide as the world, so the lane metrics stay zero.
const NO_LANES: Lanes = Lanes { count: 1, width_m: 1e9 };

/// A discovery run: the world, the map as the planner knows it, the latest plan and estimate.
pub struct Explore {
    world: ExploreWorld,
    motion: MotionMetrics,
    outcome: ExploreReport,
    goal: Vec2,
    goal_tolerance_m: f64,
    speed_mps: f64,
    map_lines: Vec<MapLine>,
    /// The map as the planner knows it (mirrored from each step's changes).
    known: Vec<CellState>,
    plan: Option<Arc<ExplorePlan>>,
    /// Scans waiting for the estimate of their instant.
    pending_scans: Vec<(Stamp, RangeScan)>,
    /// Scans with their estimate, for the planner's next step.
    ready_scans: Vec<(RangeScan, Pose2)>,
    last_speed_mps: f64,
    truth_at_localization: Option<Pose2>,
    estimate: Option<PoseEstimate>,
    particles: Arc<[Pose2]>,
    no_predictions: Arc<Predictions>,
    in_collision: bool,
    /// When the last snapshot of the known map went to the run log.
    last_snapshot: Option<Stamp>,
}

/// Snapshots of the known map go to the run log at most this often, seconds.
const SNAPSHOT_EVERY_S: f64 = 1.0;

impl Explore {
    /// The discovery run of a scenario in `world`; `shortest_known_m` is the yardstick path.
    pub fn new(
        loaded: &LoadedScenario,
        world: ExploreWorld,
        known: Vec<CellState>,
        shortest_known_m: Option<f64>,
    ) -> Result<Self, sim::WorldError> {
        let spec = crate::scenario::explore::spec_of(loaded)?;
        Ok(Self {
            map_lines: crate::scenario::parking::lot_lines(world.truth()),
            goal: world.goal,
            world,
            motion: MotionMetrics::default(),
            outcome: ExploreReport { shortest_known_m, ..ExploreReport::default() },
            goal_tolerance_m: spec.goal_tolerance_m.get(),
            speed_mps: spec.speed_mps.get(),
            known,
            plan: None,
            pending_scans: Vec::new(),
            ready_scans: Vec::new(),
            last_speed_mps: 0.0,
            truth_at_localization: None,
            estimate: None,
            particles: Arc::from([]),
            no_predictions: Arc::new(Predictions {
                health: Health::degraded("no prediction in a discovery run"),
                ..Predictions::default()
            }),
            in_collision: false,
            last_snapshot: None,
        })
    }

    fn record_collisions(&mut self, report: &mut Report) {
        // The map has no vehicle ids: 0 stands for the map.
        let colliding_with: &[u32] = if self.world.base.in_collision() { &[0] } else { &[] };
        self.in_collision =
            report.record_collisions(self.world.base.now.as_secs_f64(), colliding_with, self.in_collision);
    }

    fn frame(&self) -> OwnedFrame {
        OwnedFrame::new(
            self.world.base.now,
            self.world.base.footprint(),
            self.world.base.speed_mps,
            Vec::new(),
            self.plan.as_ref().map(|p| Arc::clone(&p.trajectory)),
            Arc::clone(&self.no_predictions),
            self.estimate.clone(),
            Arc::clone(&self.particles),
        )
    }

    fn goal_distance_m(&self) -> f64 {
        self.world.base.pose.position().distance(self.goal)
    }

    /// Cells the map knows, and the known cells it got wrong (free but occupied, occupied but free).
    fn map_quality(&self) -> ((u64, u64), (u64, u64)) {
        let truth = self.world.truth();
        let (mut known, mut wrong_free, mut wrong_occupied) = (0, 0, 0);
        for (index, state) in self.known.iter().enumerate() {
            let occupied = truth.cells()[index];
            match state {
                CellState::Free => {
                    known += 1;
                    wrong_free += u64::from(occupied);
                }
                CellState::Occupied => {
                    known += 1;
                    wrong_occupied += u64::from(!occupied);
                }
                CellState::Unknown => {}
            }
        }
        ((known, self.known.len() as u64), (wrong_free, wrong_occupied))
    }
}

impl Drive for Explore {
    type PlanInput = ExplorePlanInput;
    type Plan = Arc<ExplorePlan>;

    fn now(&self) -> Stamp {
        self.world.base.now
    }

    fn speed_limit_mps(&self) -> f64 {
        self.speed_mps
    }

    fn static_map(&self) -> (StaticMap<'_>, &LandmarkMap) {
        (StaticMap::Lines(&self.map_lines), &self.world.base.landmarks)
    }

    fn on_localization(&mut self, now: Stamp, output: LocalizationOutput, sinks: &mut Sinks<'_>) -> Flow {
        let estimate = &output.estimate;
        let error = self.truth_at_localization.map(|truth| {
            let error_m = (estimate.pose.x_m - truth.x_m).hypot(estimate.pose.y_m - truth.y_m);
            (error_m, angle_diff(estimate.pose.heading_rad, truth.heading_rad).abs())
        });
        if let Some((error_m, heading_error_rad)) = error {
            sinks.report.record_localization(estimate.stamp.as_secs_f64(), error_m, heading_error_rad);
        }
        // The scans of this instant go to the planner with this estimate; older ones lost theirs.
        let stamp = estimate.stamp;
        let pose = estimate.pose;
        for (scan_stamp, scan) in std::mem::take(&mut self.pending_scans) {
            if scan_stamp == stamp {
                self.ready_scans.push((scan, pose));
            } else if scan_stamp > stamp {
                self.pending_scans.push((scan_stamp, scan));
            }
        }
        if sinks.log.is_active() {
            sinks.log.localization(now, &output.estimate, output.particles.len(), error);
            self.particles = output.particles;
        }
        self.estimate = Some(output.estimate);
        Flow::Continue
    }

    fn on_plan(&mut self, now: Stamp, plan: Arc<ExplorePlan>, step_us: f64, sinks: &mut Sinks<'_>) -> Flow {
        let columns = self.world.truth().columns();
        for &(column, row, state) in plan.changes.iter() {
            if let Some(cell) = self.known.get_mut(row * columns + column) {
                *cell = state;
            }
        }
        if let Some(event) = &plan.replan {
            let mut event = event.clone();
            event.planning_ms = step_us / 1000.0;
            self.outcome.replans.push(event);
            if sinks.log.is_active() {
                sinks.log.replan(self.world.base.pose.position());
            }
        }
        let snapshot_due = self.last_snapshot.is_none_or(|at| (now - at).as_secs_f64() >= SNAPSHOT_EVERY_S - 1e-9);
        if sinks.log.is_active() && snapshot_due && (!plan.changes.is_empty() || self.last_snapshot.is_none()) {
            let truth = self.world.truth();
            let map = output::known_map::KnownMap::of_states(
                now,
                truth.columns(),
                truth.cell_size_m(),
                truth.origin(),
                &self.known,
            );
            sinks.log.known_map(Arc::new(map));
            self.last_snapshot = Some(now);
        }
        if sinks.log.is_active() && !plan.trajectory.points.is_empty() {
            sinks.log.plan(now, &plan.trajectory);
        }
        if let Some(reason) = &plan.failure {
            self.outcome.message = Some(reason.clone());
        }
        self.plan = Some(plan);
        Flow::Continue
    }

    fn submit(&mut self, now: Stamp, inlets: &mut Inlets<'_, ExplorePlanInput, Arc<ExplorePlan>>) {
        inlets.localization(Duration::ZERO, || {
            self.truth_at_localization = Some(self.world.base.pose);
            let (input, scan) = self.world.sense();
            self.last_speed_mps = input.speed_mps;
            self.pending_scans.push((input.stamp, scan));
            input
        });
        inlets.trajectory(Duration::ZERO, || ExplorePlanInput {
            stamp: now,
            estimate: self.estimate.as_ref().map(|e| e.pose),
            speed_mps: self.last_speed_mps,
            scans: std::mem::take(&mut self.ready_scans),
            current: self.plan.clone(),
        });
    }

    fn advance(&mut self, tick: u64, sinks: &mut Sinks<'_>) -> Flow {
        let plan: Option<&Trajectory> = self.plan.as_ref().map(|p| p.trajectory.as_ref());
        self.world.step(plan);
        self.motion.record(self.world.base.pose.position(), TICK_S, self.speed_mps * 1.01, 0.5e9, NO_LANES);
        self.record_collisions(sinks.report);
        if sinks.log.is_active() {
            let frame = sinks.log.wants_frame(tick).then(|| self.frame());
            sinks.log.tick(tick, self.world.base.now, self.world.base.pose.position(), TICK_S, frame);
        }
        if self.goal_distance_m() <= self.goal_tolerance_m {
            self.outcome.reached = true;
            self.outcome.message = None;
            self.outcome.time_to_goal_s = Some(self.world.base.now.as_secs_f64());
            return Flow::Stop;
        }
        Flow::Continue
    }

    fn finish(mut self, ending: &Ending, report: &mut Report) {
        let (known_cells, wrong_cells) = self.map_quality();
        let base = &self.world.base;
        let outcome = &mut self.outcome;
        if !outcome.reached {
            let why = match ending {
                Ending::StageFailed(reason) => format!("the run ended early: {reason}"),
                Ending::Interrupted => "interrupted before the car reached the goal".into(),
                Ending::Completed => {
                    let last = outcome.message.as_deref().map_or(String::new(), |m| format!(" (last plan: {m})"));
                    format!("not at the goal after {:.1} s (the time limit){last}", base.now.as_secs_f64())
                }
            };
            outcome.message = Some(why);
        }
        outcome.final_goal_distance_m = base.pose.position().distance(self.goal);
        outcome.driven_m = base.distance_m;
        outcome.distance_ratio = outcome.shortest_known_m.filter(|_| outcome.reached).map(|s| base.distance_m / s);
        outcome.direction_switches = base.direction_switches;
        let mut times_ms: Vec<f64> = outcome.replans.iter().map(|r| r.planning_ms).collect();
        times_ms.sort_by(f64::total_cmp);
        outcome.planning_ms_p50 = times_ms.get(times_ms.len() / 2).copied().unwrap_or(0.0);
        outcome.planning_ms_max = times_ms.last().copied().unwrap_or(0.0);
        let mut search_ms: Vec<f64> = outcome.replans.iter().map(|r| r.search_ms).collect();
        search_ms.sort_by(f64::total_cmp);
        outcome.search_ms_p50 = search_ms.get(search_ms.len() / 2).copied().unwrap_or(0.0);
        outcome.search_ms_max = search_ms.last().copied().unwrap_or(0.0);
        outcome.known_cells = known_cells;
        outcome.wrong_cells = wrong_cells;
        report.finish_motion(&self.motion, base.distance_m, base.starved_ticks);
        report.tracking = base.tracking_report();
        report.explore = Some(self.outcome);
    }
}

/// Runs a discovery scenario with the particle filter, the mapper and Hybrid A*.
pub fn run_explore_with_stack(loaded: &LoadedScenario, options: &RunOptions) -> Result<RunOutcome, StackError> {
    let world = crate::scenario::explore::world_of(loaded)?;
    let (localization, planner, shortest_known_m) = build_explore_stack(loaded, &world)?;
    let known = planner.known_cells().to_vec();
    let explore = Explore::new(loaded, world, known, shortest_known_m)?;
    Ok(run(loaded, explore, Stages::none().localization(localization).trajectory(planner), options)?)
}
