//! The run report (`report.json`): what the run did, aggregated as it went.
//!
//! Wall-clock fields (`wall_time_s`, `realtime_factor`, step times) differ between runs; every
//! other field is a deterministic function of the scenario and seed.

use crate::metrics::{MotionMetrics, StageReport};
use common::messages::{BehaviorDecision, BehaviorState};
use serde::{Deserialize, Serialize};

/// Per-stage statistics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct StagesReport {
    /// Localization.
    pub localization: Option<StageReport>,
    /// Prediction.
    pub prediction: Option<StageReport>,
    /// Behavior.
    pub behavior: Option<StageReport>,
    /// Trajectory.
    pub trajectory: Option<StageReport>,
}

/// The report of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// Simulated time, seconds.
    pub sim_time_s: f64,
    /// Wall time of the loop, first tick to last, seconds (not deterministic).
    pub wall_time_s: f64,
    /// Wall time from the start of building the run (world, maps, stages and their lookups,
    /// threads, output files) to its first tick, seconds (not deterministic; 0 when the caller
    /// did not say when the build began).
    #[serde(default)]
    pub startup_s: f64,
    /// Simulated seconds per wall second (not deterministic).
    pub realtime_factor: f64,
    /// Peak resident memory of the process so far, MB (`VmHWM`; `None` off Linux; not
    /// deterministic, and shared by the runs of a sweep).
    pub peak_rss_mb: Option<f64>,
    /// Distance driven, metres.
    pub distance_m: f64,
    /// Mean speed, m/s.
    pub mean_speed_mps: f64,
    /// Mean of the speed traffic allowed, m/s (`World::traffic_allowed_speed_mps`: the limit
    /// unless every lane the ego could use has a slower vehicle close ahead, or, for a
    /// neighbouring lane, beside or close behind the ego); the highway
    /// criterion "mean speed within 10% of the limit where traffic allows" compares
    /// `mean_speed_mps` with it. 0 in runs without traffic lanes (parking).
    pub traffic_allowed_speed_mps: f64,
    /// Collisions (entries into an overlap with another vehicle).
    pub collisions: u64,
    /// The first few collisions: (simulated time in seconds, the other vehicle's id).
    pub collision_events: Vec<(f64, u32)>,
    /// Largest total acceleration over 0.02 s, m/s^2.
    pub max_accel_mps2: f64,
    /// When the largest acceleration happened, seconds of simulated time.
    pub max_accel_at_s: f64,
    /// Largest jerk over 0.02 s, m/s^3.
    pub max_jerk_mps3: f64,
    /// When the largest jerk happened, seconds of simulated time.
    pub max_jerk_at_s: f64,
    /// Largest speed, m/s.
    pub max_speed_mps: f64,
    /// Time above the speed limit, seconds.
    pub speed_limit_exceeded_s: f64,
    /// Time outside the carriageway, seconds.
    pub outside_lane_s: f64,
    /// Longest time straddling a lane line, seconds.
    pub longest_lane_change_s: f64,
    /// When the longest lane change ended, seconds of simulated time.
    pub longest_lane_change_at_s: f64,
    /// Completed lane changes.
    pub lane_changes: u64,
    /// Root-mean-square localization position error, metres.
    pub localization_rmse_m: f64,
    /// Largest localization position error, metres.
    pub localization_max_error_m: f64,
    /// Largest localization error while localized, i.e. outside the time between a kidnapping
    /// and the recovery, metres.
    pub localization_settled_max_error_m: f64,
    /// Root-mean-square localization error while localized (as the settled maximum), metres.
    pub localization_settled_rmse_m: f64,
    /// 99th percentile of the localization error over every estimate while localized (within
    /// 1%: a log-bucket histogram), metres.
    pub localization_p99_m: f64,
    /// Largest localization error while localized after the first 10 s (the filter's start-up),
    /// metres.
    pub localization_max_after_10s_m: f64,
    /// Each kidnapping and how long localization needed to be within 1 m again.
    pub kidnaps: Vec<KidnapReport>,
    /// Ticks on which the ego had no planned point.
    pub starved_ticks: u64,
    /// Decisions per behavior state.
    pub behavior_states: Vec<(BehaviorState, u64)>,
    /// Per-stage statistics.
    pub stages: StagesReport,
    /// Messages written to the MCAP recording (0 without `--record`).
    pub recorded_messages: u64,
    /// The parking outcome, in parking runs only (left out of highway reports).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub parking: Option<crate::sections::ParkingReport>,
    /// The discovery outcome, in discovery runs only (left out of other reports).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub explore: Option<crate::sections::ExploreReport>,
    /// The path-tracking errors, in runs with a bicycle ego only (left out of the others).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tracking: Option<sim::bicycle::TrackingReport>,
    /// The intersection outcome, in intersection runs only (left out of other reports).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub intersection: Option<crate::sections::IntersectionReport>,
    /// The CommonRoad outcome, in CommonRoad runs only (left out of other reports).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub commonroad: Option<crate::sections::CommonRoadReport>,
    /// A highway run's deadlock: it stood for more than 10 s while a neighbouring lane was free
    /// for a pull-out (`output::deadlock`); left out when there was none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deadlock: Option<crate::deadlock::DeadlockReport>,
    /// The CommonRoad solution (the ego's states), written by `pipeline commonroad --solution`.
    #[serde(skip)]
    pub commonroad_solution: Option<commonroad::Solution>,
    #[serde(skip)]
    localization_squared_sum: f64,
    #[serde(skip)]
    traffic_allowed_sum: (f64, u64),
    #[serde(skip)]
    localization_samples: u64,
    #[serde(skip)]
    settled_squared_sum: f64,
    #[serde(skip)]
    settled_samples: u64,
    #[serde(skip)]
    settled_errors: common::histogram::LogHistogram,
}

/// A kidnapping of the ego and the recovery of localization.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KidnapReport {
    /// When, seconds of simulated time.
    pub at_s: f64,
    /// Time until an estimate was within [`RECOVERED_M`] again, seconds (`None`: never).
    pub recovery_s: Option<f64>,
}

/// Error under which localization counts as recovered after a kidnapping, metres.
pub const RECOVERED_M: f64 = 1.0;

impl Report {
    /// Why a run that completed still failed its task, if it did: a parking run that did not
    /// park, a discovery run that did not reach its goal, an intersection run that did not complete its crossings, a highway run that
    /// deadlocked. The command line exits
    /// with 1 and a sweep counts the seed as failed (keeping its report line).
    #[must_use]
    pub fn task_failure(&self) -> Option<String> {
        if let Some(parking) = self.parking.as_ref().filter(|parking| !parking.reached) {
            return Some(format!("did not park: {}", parking.message.as_deref().unwrap_or("unknown reason")));
        }
        if let Some(explore) = self.explore.as_ref().filter(|explore| !explore.reached) {
            return Some(format!("did not reach the goal: {}", explore.message.as_deref().unwrap_or("unknown reason")));
        }
        if let Some(section) = &self.commonroad
            && let Some(message) = &section.message
        {
            return Some(message.clone());
        }
        if let Some(deadlock) = self.deadlock {
            return Some(format!(
                "deadlock: stood {:.1} s from {:.1} s while a neighbouring lane was free",
                deadlock.standing_s, deadlock.from_s
            ));
        }
        let section = self.intersection.as_ref().filter(|section| !section.completed)?;
        Some(section.message.clone().unwrap_or_else(|| {
            format!("completed {} of {} crossings", section.crossings_completed, section.crossings_required)
        }))
    }

    /// A copy with every wall-clock measurement set to 0 (`None` for the peak memory): the
    /// loop's and the start-up's wall time, the realtime factor, each stage's step times and the
    /// sections' planning and training times. Two runs of one scenario and seed give equal
    /// copies, bit for bit; this is the one list of what differs between them.
    #[must_use]
    pub fn without_wall_clock(&self) -> Self {
        let stage = |stage: &Option<StageReport>| stage.as_ref().map(StageReport::without_wall_clock);
        let StagesReport { localization, prediction, behavior, trajectory } = &self.stages;
        Self {
            wall_time_s: 0.0,
            startup_s: 0.0,
            realtime_factor: 0.0,
            peak_rss_mb: None,
            stages: StagesReport {
                localization: stage(localization),
                prediction: stage(prediction),
                behavior: stage(behavior),
                trajectory: stage(trajectory),
            },
            parking: self
                .parking
                .as_ref()
                .map(|parking| crate::sections::ParkingReport { planning_ms: 0.0, ..parking.clone() }),
            explore: self.explore.as_ref().map(crate::sections::ExploreReport::without_wall_clock),
            intersection: self
                .intersection
                .as_ref()
                .map(|section| crate::sections::IntersectionReport { training_wall_s: 0.0, ..section.clone() }),
            ..self.clone()
        }
    }

    /// An empty report for the run of scenario `name` with `seed`.
    #[must_use]
    pub fn new(name: &str, seed: u64) -> Self {
        Self {
            scenario: name.to_owned(),
            seed,
            sim_time_s: 0.0,
            wall_time_s: 0.0,
            startup_s: 0.0,
            realtime_factor: 0.0,
            peak_rss_mb: None,
            distance_m: 0.0,
            mean_speed_mps: 0.0,
            traffic_allowed_speed_mps: 0.0,
            collisions: 0,
            collision_events: Vec::new(),
            max_accel_mps2: 0.0,
            max_accel_at_s: 0.0,
            max_jerk_mps3: 0.0,
            max_jerk_at_s: 0.0,
            max_speed_mps: 0.0,
            speed_limit_exceeded_s: 0.0,
            outside_lane_s: 0.0,
            longest_lane_change_s: 0.0,
            longest_lane_change_at_s: 0.0,
            lane_changes: 0,
            localization_rmse_m: 0.0,
            localization_max_error_m: 0.0,
            localization_settled_max_error_m: 0.0,
            localization_settled_rmse_m: 0.0,
            localization_p99_m: 0.0,
            localization_max_after_10s_m: 0.0,
            kidnaps: Vec::new(),
            starved_ticks: 0,
            behavior_states: Vec::new(),
            stages: StagesReport::default(),
            recorded_messages: 0,
            parking: None,
            explore: None,
            tracking: None,
            intersection: None,
            commonroad: None,
            deadlock: None,
            commonroad_solution: None,
            localization_squared_sum: 0.0,
            traffic_allowed_sum: (0.0, 0),
            localization_samples: 0,
            settled_squared_sum: 0.0,
            settled_samples: 0,
            settled_errors: common::histogram::LogHistogram::default(),
        }
    }

    /// Records the error of the localization estimate for the input taken at `at_s` (simulated
    /// time).
    pub fn record_localization(&mut self, at_s: f64, error_m: f64, _heading_error_rad: f64) {
        self.localization_squared_sum += error_m * error_m;
        self.localization_samples += 1;
        self.localization_max_error_m = self.localization_max_error_m.max(error_m);
        match self.kidnaps.last_mut() {
            // An estimate from an input before the kidnapping says nothing about the recovery.
            Some(kidnap) if kidnap.recovery_s.is_none() => {
                if at_s > kidnap.at_s && error_m < RECOVERED_M {
                    kidnap.recovery_s = Some(at_s - kidnap.at_s);
                }
            }
            _ => {
                self.localization_settled_max_error_m = self.localization_settled_max_error_m.max(error_m);
                self.settled_squared_sum += error_m * error_m;
                self.settled_samples += 1;
                self.settled_errors.record(error_m);
                if at_s > 10.0 {
                    self.localization_max_after_10s_m = self.localization_max_after_10s_m.max(error_m);
                }
            }
        }
    }

    /// Notes the ego's overlaps at simulated time `at_s`: `colliding_with` are the ids of what it
    /// overlaps now; entering an overlap (none the tick before, `was_colliding` false) counts as
    /// a collision and the first few are kept with the other's id. Returns whether it overlaps now.
    pub fn record_collisions(&mut self, at_s: f64, colliding_with: &[u32], was_colliding: bool) -> bool {
        let colliding = !colliding_with.is_empty();
        if colliding && !was_colliding {
            self.collisions += 1;
            if self.collision_events.len() < 10 {
                self.collision_events.push((at_s, colliding_with[0]));
            }
        }
        colliding
    }

    /// Records a kidnapping of the ego at simulated time `at_s`.
    pub fn record_kidnap(&mut self, at_s: f64) {
        self.kidnaps.push(KidnapReport { at_s, recovery_s: None });
    }

    /// Records one behavior decision.
    pub fn record_decision(&mut self, decision: &BehaviorDecision) {
        match self.behavior_states.iter_mut().find(|(state, _)| *state == decision.state) {
            Some((_, count)) => *count += 1,
            None => self.behavior_states.push((decision.state, 1)),
        }
    }

    /// Adds one tick's speed allowed by traffic (see `traffic_allowed_speed_mps`).
    pub fn record_traffic_allowed_speed(&mut self, speed_mps: f64) {
        if speed_mps.is_finite() {
            self.traffic_allowed_sum.0 += speed_mps;
            self.traffic_allowed_sum.1 += 1;
        }
    }

    /// Fills in the motion totals at the end of the run: `motion` as measured, the distance
    /// driven, the ticks without a planned point and the localization and traffic averages
    /// recorded along the way. The loop fills in the times and the stage statistics.
    pub fn finish_motion(&mut self, motion: &MotionMetrics, distance_m: f64, starved_ticks: u64) {
        self.distance_m = distance_m;
        self.mean_speed_mps = motion.mean_speed_mps();
        let (allowed_sum, allowed_samples) = self.traffic_allowed_sum;
        self.traffic_allowed_speed_mps = if allowed_samples > 0 { allowed_sum / allowed_samples as f64 } else { 0.0 };
        self.max_accel_mps2 = motion.max_accel_mps2;
        self.max_jerk_mps3 = motion.max_jerk_mps3;
        self.max_accel_at_s = motion.max_accel_tick as f64 * sim::TICK_S;
        self.max_jerk_at_s = motion.max_jerk_tick as f64 * sim::TICK_S;
        self.max_speed_mps = motion.max_speed_mps;
        self.speed_limit_exceeded_s = motion.speed_limit_exceeded_s;
        self.outside_lane_s = motion.outside_lane_s;
        self.longest_lane_change_s = motion.longest_lane_change_s;
        self.longest_lane_change_at_s = motion.longest_lane_change_tick as f64 * sim::TICK_S;
        self.lane_changes = motion.lane_changes;
        self.starved_ticks = starved_ticks;
        if self.localization_samples > 0 {
            self.localization_rmse_m = (self.localization_squared_sum / self.localization_samples as f64).sqrt();
        }
        if self.settled_samples > 0 {
            self.localization_settled_rmse_m = (self.settled_squared_sum / self.settled_samples as f64).sqrt();
            self.localization_p99_m = self.settled_errors.quantile(0.99);
        }
    }
}

/// The process's peak resident set (`VmHWM` in `/proc/self/status`), MB; `None` where there is
/// no such file.
#[must_use]
pub fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|line| line.starts_with("VmHWM:"))?;
    let kilobytes: f64 = line.trim_start_matches("VmHWM:").trim().trim_end_matches("kB").trim().parse().ok()?;
    Some(kilobytes / 1024.0)
}
