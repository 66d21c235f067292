//! The report's sections of the kinds of run that have one: parking, discovery and intersection
//! outcomes.

use serde::{Deserialize, Serialize};

/// The parking part of the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParkingReport {
    /// True when the car stopped in the slot within the tolerances.
    pub reached: bool,
    /// Why the car did not park (no path, time limit, stage failure); `None` when it parked.
    pub message: Option<String>,
    /// Distance from the rear axle to the slot pose at the end, metres.
    pub final_position_error_m: f64,
    /// Heading error at the end, radians.
    pub final_heading_error_rad: f64,
    /// Simulated time until the car stopped in the slot, seconds (`None`: never).
    pub time_to_park_s: Option<f64>,
    /// Changes of driving direction the car made.
    pub direction_switches: u64,
    /// Plans made (1 when the first plan was followed to the end).
    pub plans: u64,
    /// Length of the last plan, metres.
    pub path_length_m: f64,
    /// Hybrid A* expansions over all plans.
    pub planning_expansions: u64,
    /// Wall time spent planning, milliseconds (not deterministic).
    pub planning_ms: f64,
}

/// Why a discovery run's planner made a new plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ReplanReason {
    /// The first plan of the run.
    First,
    /// Newly seen cells block the rest of the plan.
    Blocked,
    /// The estimate left the plan by more than the deviation limit.
    OffPlan,
    /// A way that is cheaper by the replan margin opened (cells seen free).
    CheaperWay,
    /// The previous attempt found no path; tried again.
    Retry,
}

/// One replan of a discovery run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplanEvent {
    /// Simulated time of the plan, seconds.
    pub time_s: f64,
    /// Why.
    pub reason: ReplanReason,
    /// Hybrid A* expansions.
    pub expansions: u64,
    /// Whether a path was found.
    pub found: bool,
    /// Length of the new path, metres (0 when none was found).
    pub length_m: f64,
    /// Wall time of the trajectory stage's step that made the plan, map update included,
    /// milliseconds (not deterministic).
    pub planning_ms: f64,
    /// Wall time of the Hybrid A* search alone, with the heuristic repair it asked for,
    /// milliseconds (not deterministic; 0 in reports that did not keep it).
    #[serde(default)]
    pub search_ms: f64,
    /// Cells the holonomic heuristic's deferred repair expanded during the search.
    #[serde(default)]
    pub heuristic_repairs: u64,
}

/// The discovery part of the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct ExploreReport {
    /// True when the car reached the goal within the tolerance.
    pub reached: bool,
    /// Why it did not, when it did not.
    pub message: Option<String>,
    /// Simulated time until the goal, seconds (`None`: never).
    pub time_to_goal_s: Option<f64>,
    /// Distance from the rear axle to the goal at the end, metres.
    pub final_goal_distance_m: f64,
    /// Distance driven, metres.
    pub driven_m: f64,
    /// Length of the path Hybrid A* finds from the start with the whole map known, metres
    /// (`None`: it found none).
    pub shortest_known_m: Option<f64>,
    /// `driven_m / shortest_known_m` (`None` without a shortest path or before the goal).
    pub distance_ratio: Option<f64>,
    /// Changes of driving direction the car made.
    pub direction_switches: u64,
    /// Every plan, in order.
    pub replans: Vec<ReplanEvent>,
    /// Median and largest wall time of a plan, milliseconds (not deterministic).
    pub planning_ms_p50: f64,
    /// See `planning_ms_p50`.
    pub planning_ms_max: f64,
    /// Median and largest wall time of a search alone (`ReplanEvent::search_ms`), milliseconds.
    #[serde(default)]
    pub search_ms_p50: f64,
    /// See `search_ms_p50`.
    #[serde(default)]
    pub search_ms_max: f64,
    /// Cells the map knows (free or occupied) at the end, and the grid's cells.
    pub known_cells: (u64, u64),
    /// Cells the map got wrong at the end: known free but occupied, and known occupied but free.
    pub wrong_cells: (u64, u64),
}

impl ExploreReport {
    /// A copy with the planning and search times (wall clock) set to 0, in the totals and in
    /// every replan; see `Report::without_wall_clock`.
    #[must_use]
    pub fn without_wall_clock(&self) -> Self {
        Self {
            replans: self
                .replans
                .iter()
                .map(|replan| ReplanEvent { planning_ms: 0.0, search_ms: 0.0, ..replan.clone() })
                .collect(),
            planning_ms_p50: 0.0,
            planning_ms_max: 0.0,
            search_ms_p50: 0.0,
            search_ms_max: 0.0,
            ..self.clone()
        }
    }
}

/// The intersection part of the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct IntersectionReport {
    /// True when the ego completed all its crossings.
    pub completed: bool,
    /// Why not, when it did not.
    pub message: Option<String>,
    /// Crossings required.
    pub crossings_required: usize,
    /// Crossings completed (the ego reached the end of its exit leg).
    pub crossings_completed: usize,
    /// Simulated time at which each crossing was completed, seconds.
    pub crossing_times_s: Vec<f64>,
    /// Time the ego stood (below 0.2 m/s) before the stop line, seconds.
    pub time_waited_s: f64,
    /// Planner ticks that decided to yield, and to go.
    pub yield_decisions: u64,
    /// Planner ticks that decided to go.
    pub go_decisions: u64,
    /// Smallest distance between the ego's box and another vehicle's, metres (0 on contact).
    pub min_gap_m: f64,
    /// Other vehicles that entered during the run.
    pub traffic_vehicles: u64,
    /// Overlaps between two other vehicles (the traffic's own yield rule; should be 0).
    pub traffic_collisions: u64,
    /// Tracks the clustering was trained on.
    pub training_tracks: usize,
    /// Clusters learned.
    pub clusters_learned: usize,
    /// Fraction of training tracks whose cluster's label (its members' majority manoeuvre) is
    /// their own.
    pub cluster_purity: f64,
    /// Vehicles scored for the manoeuvre accuracy (those that entered the junction).
    pub vehicles_scored: u64,
    /// Fraction of those whose most probable cluster, in the last prediction before their front
    /// crossed the stop line, has their true approach and manoeuvre.
    pub maneuver_accuracy: f64,
    /// Mean displacement of the most probable hypothesis over its first second, metres.
    pub ade_1s_m: f64,
    /// Displacement of the most probable hypothesis after 1 s, metres.
    pub fde_1s_m: f64,
    /// Mean displacement over the first 3 s, metres.
    pub ade_3s_m: f64,
    /// Displacement after 3 s, metres.
    pub fde_3s_m: f64,
    /// Predictions scored at 1 s and at 3 s.
    pub displacement_samples: (u64, u64),
    /// Wall time of the training simulation and the clustering, seconds (not deterministic).
    pub training_wall_s: f64,
}

/// The CommonRoad part of the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct CommonRoadReport {
    /// The solution's benchmark id, e.g. "KS2:SM1:DEU_Test-1_1_T-1:2020a".
    pub benchmark_id: String,
    /// The route's lanelets.
    pub route: Vec<u64>,
    /// Lanes on the stack's road and their width (the mean), metres.
    pub lanes: usize,
    /// The road's lane width, metres.
    pub lane_width_m: f64,
    /// The narrowest and widest lane on the route's cross-sections, metres.
    pub lane_width_range_m: (f64, f64),
    /// True when a goal state held at some step (by the world's own check of the judge's rule).
    pub goal_reached: bool,
    /// The first step at which it held.
    pub goal_reached_step: Option<u32>,
    /// Why the run failed its task (goal not reached or not reachable, a collision, off road).
    pub message: Option<String>,
    /// Steps at which the ego overlapped an obstacle.
    pub collision_steps: Vec<u32>,
    /// Steps at which a corner of the ego was on no lanelet.
    pub off_road_steps: Vec<u32>,
    /// States in the solution.
    pub solution_states: usize,
    /// Steps at which the goal speed law said the goal was not reachable by speed alone.
    pub unreachable_steps: u64,
    /// The predictor against constant velocity on the recorded obstacles, per horizon.
    pub prediction_errors: Vec<HorizonErrors>,
}

/// ADE and FDE at one horizon of the stack's most probable prediction and of constant velocity
/// from the same (noisy) object state, over every prediction the recording covers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct HorizonErrors {
    /// The horizon, seconds.
    pub horizon_s: f64,
    /// Predictions scored.
    pub samples: u64,
    /// The predictor's mean ADE, metres.
    pub ade_m: f64,
    /// The predictor's mean FDE, metres.
    pub fde_m: f64,
    /// Constant velocity's mean ADE, metres.
    pub cv_ade_m: f64,
    /// Constant velocity's mean FDE, metres.
    pub cv_fde_m: f64,
}
