//! A parking lot as a kind of run: localization and the Hybrid A* planner, the ego following the
//! plan in the lot. Prediction and behavior do not run (no traffic). The run ends when the ego
//! stands in the slot within the tolerances at the end of its plan, when planning fails (no
//! path: not parked, with the reason), at `max_duration_s`, on Ctrl-C or when a stage panics.

use super::stages::StackError;
use super::stages::parking::build_parking_stack;
use super::{Drive, Ending, Flow, Inlets, RunOptions, RunOutcome, Sinks, Stages, run};
use crate::ports::{LocalizationOutput, ParkingPlan, ParkingPlanInput};
use crate::scenario::LoadedScenario;
use common::frenet::Lanes;
use common::geometry::Pose2;
use common::maps::LandmarkMap;
use common::messages::{Health, PoseEstimate, Predictions, Trajectory};
use common::time::{Duration, Stamp};
use common::units::angle_diff;
use output::metrics::MotionMetrics;
use output::recording::{MapLine, StaticMap};
use output::report::Report;
use output::run_log::OwnedFrame;
use output::sections::ParkingReport;
use sim::parking::ParkingWorld;
use sim::{TICK_S, WorldError};
use std::sync::Arc;

/// Below this speed the car stands, m/s.
const STANDING_MPS: f64 = 0.01;

/// No lanes in a lot: one lane as wide as the world, so the lane metrics stay zero.
const NO_LANES: Lanes = Lanes { count: 1, width_m: 1e9 };

/// A parking run: the lot's world, the latest plan and estimate, the outcome so far.
pub struct Parking {
    world: ParkingWorld,
    motion: MotionMetrics,
    outcome: ParkingReport,
    slot: Pose2,
    tolerance_m: f64,
    tolerance_rad: f64,
    speed_mps: f64,
    map_lines: Vec<MapLine>,
    plan: Option<Arc<ParkingPlan>>,
    /// The plan's trajectory as the log shares it (one copy per new plan).
    plan_trajectory: Option<Arc<Trajectory>>,
    truth_at_localization: Option<Pose2>,
    estimate: Option<PoseEstimate>,
    particles: Arc<[Pose2]>,
    no_predictions: Arc<Predictions>,
    in_collision: bool,
}

impl Parking {
    /// The parking run of a scenario in `world`.
    pub fn new(loaded: &LoadedScenario, world: ParkingWorld) -> Result<Self, WorldError> {
        let spec = loaded
            .scenario
            .parking
            .clone()
            .ok_or_else(|| WorldError::Road("the scenario has no parking section".into()))?;
        Ok(Self {
            map_lines: crate::scenario::parking::lot_lines(&world.lot),
            world,
            motion: MotionMetrics::default(),
            outcome: ParkingReport {
                reached: false,
                message: None,
                final_position_error_m: 0.0,
                final_heading_error_rad: 0.0,
                time_to_park_s: None,
                direction_switches: 0,
                plans: 0,
                path_length_m: 0.0,
                planning_expansions: 0,
                planning_ms: 0.0,
            },
            slot: Pose2::new(spec.slot.x_m, spec.slot.y_m, spec.slot.heading_rad),
            tolerance_m: spec.tolerance_m.get(),
            tolerance_rad: spec.tolerance_rad.get(),
            speed_mps: spec.speed_mps.get(),
            plan: None,
            plan_trajectory: None,
            truth_at_localization: None,
            estimate: None,
            particles: Arc::from([]),
            no_predictions: Arc::new(Predictions {
                health: Health::degraded("no prediction in a parking run"),
                ..Predictions::default()
            }),
            in_collision: false,
        })
    }

    fn record_collisions(&mut self, report: &mut Report) {
        // The lot has no vehicle ids: 0 stands for the lot.
        let colliding_with: &[u32] = if self.world.in_collision() { &[0] } else { &[] };
        self.in_collision = report.record_collisions(self.world.now.as_secs_f64(), colliding_with, self.in_collision);
    }

    fn frame(&self) -> OwnedFrame {
        OwnedFrame::new(
            self.world.now,
            self.world.footprint(),
            self.world.speed_mps,
            Vec::new(),
            self.plan_trajectory.clone(),
            Arc::clone(&self.no_predictions),
            self.estimate.clone(),
            Arc::clone(&self.particles),
        )
    }

    fn parked(&self) -> bool {
        let plan_done = self
            .plan
            .as_ref()
            .and_then(|p| p.trajectory.points.last())
            .is_some_and(|last| self.world.now >= last.stamp);
        let position_error_m = self.world.pose.position().distance(self.slot.position());
        let heading_error_rad = angle_diff(self.world.pose.heading_rad, self.slot.heading_rad).abs();
        // At rest: a bicycle's controller runs behind the plan's clock, so the plan's end can
        // pass while the car still rolls into the slot.
        let standing = self.world.speed_mps.abs() < STANDING_MPS;
        plan_done && standing && position_error_m <= self.tolerance_m && heading_error_rad <= self.tolerance_rad
    }
}

impl Drive for Parking {
    type PlanInput = ParkingPlanInput;
    type Plan = Arc<ParkingPlan>;

    fn now(&self) -> Stamp {
        self.world.now
    }

    fn speed_limit_mps(&self) -> f64 {
        self.speed_mps
    }

    fn static_map(&self) -> (StaticMap<'_>, &LandmarkMap) {
        (StaticMap::Lines(&self.map_lines), &self.world.landmarks)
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
        if sinks.log.is_active() {
            sinks.log.localization(now, &output.estimate, output.particles.len(), error);
            self.particles = output.particles;
        }
        self.estimate = Some(output.estimate);
        Flow::Continue
    }

    fn on_plan(&mut self, now: Stamp, plan: Arc<ParkingPlan>, step_us: f64, sinks: &mut Sinks<'_>) -> Flow {
        if self.plan.as_ref().is_none_or(|old| old.id != plan.id) {
            self.outcome.plans += 1;
            self.outcome.planning_expansions += plan.expansions;
            self.outcome.planning_ms += step_us / 1000.0;
            self.outcome.path_length_m = plan.length_m;
            if sinks.log.is_active() {
                self.plan_trajectory = Some(Arc::new(plan.trajectory.clone()));
            }
        }
        if let Some(trajectory) = self.plan_trajectory.as_ref().filter(|_| sinks.log.is_active()) {
            sinks.log.plan(now, trajectory);
        }
        if let Some(reason) = &plan.failure {
            self.outcome.message = Some(reason.clone());
            return Flow::Stop;
        }
        self.plan = Some(plan);
        Flow::Continue
    }

    fn submit(&mut self, now: Stamp, inlets: &mut Inlets<'_, ParkingPlanInput, Arc<ParkingPlan>>) {
        inlets.localization(Duration::ZERO, || {
            self.truth_at_localization = Some(self.world.pose);
            self.world.localization_input()
        });
        // The planner plans from the estimate (the true pose only until the first estimate).
        let ego = self.estimate.as_ref().map_or(self.world.pose, |estimate| estimate.pose);
        inlets.trajectory(Duration::ZERO, || ParkingPlanInput { stamp: now, ego, current: self.plan.clone() });
    }

    fn advance(&mut self, tick: u64, sinks: &mut Sinks<'_>) -> Flow {
        self.world.step(self.plan.as_ref().map(|p| &p.trajectory));
        self.motion.record(self.world.pose.position(), TICK_S, self.speed_mps * 1.01, 0.5e9, NO_LANES);
        self.record_collisions(sinks.report);
        if sinks.log.is_active() {
            let frame = sinks.log.wants_frame(tick).then(|| self.frame());
            sinks.log.tick(tick, self.world.now, self.world.pose.position(), TICK_S, frame);
        }
        if self.parked() {
            self.outcome.reached = true;
            self.outcome.time_to_park_s = Some(self.world.now.as_secs_f64());
            return Flow::Stop;
        }
        Flow::Continue
    }

    fn finish(mut self, ending: &Ending, report: &mut Report) {
        let outcome = &mut self.outcome;
        if !outcome.reached && outcome.message.is_none() {
            outcome.message = Some(match ending {
                Ending::StageFailed(reason) => format!("the run ended early: {reason}"),
                Ending::Interrupted => "interrupted before the car parked".into(),
                Ending::Completed => {
                    format!("not in the slot after {:.1} s (the time limit)", self.world.now.as_secs_f64())
                }
            });
        }
        outcome.final_position_error_m = self.world.pose.position().distance(self.slot.position());
        outcome.final_heading_error_rad = angle_diff(self.world.pose.heading_rad, self.slot.heading_rad).abs();
        outcome.direction_switches = self.world.direction_switches;
        report.finish_motion(&self.motion, self.world.distance_m, self.world.starved_ticks);
        report.tracking = self.world.tracking_report();
        report.parking = Some(self.outcome);
    }
}

/// Runs a parking scenario with the particle filter and Hybrid A*.
pub fn run_parking_with_stack(loaded: &LoadedScenario, options: &RunOptions) -> Result<RunOutcome, StackError> {
    let world = crate::scenario::parking::world_of(loaded)?;
    let (localization, planner) = build_parking_stack(loaded, &world)?;
    let parking = Parking::new(loaded, world)?;
    Ok(run(loaded, parking, Stages::none().localization(localization).trajectory(planner), options)?)
}
