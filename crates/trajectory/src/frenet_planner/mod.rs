//! The Frenet highway planner the pipeline drives with (Werling et al. 2010, "Optimal trajectory
//! generation for dynamic street scenarios in a Frenet frame").
//!
//! One [`FrenetPlanner::plan`] call (the stage's `step`):
//! 1. **Start state**: the previous plan's Frenet state at `now` when the ego still follows it
//!    (stitching: consecutive plans share position, velocity and acceleration), else the ego state.
//! 2. **Time-indexed obstacles**: every predicted trajectory (hypotheses above a probability) is
//!    sampled at the plan's own 0.02 s stamps, so stale predictions are read at the right time.
//! 3. **Lattice**: lateral quintics to every lane centre (and offsets around the target lane)
//!    times longitudinal quartics (speed keeping, stopping) and quintics (following a leader) over
//!    several horizons. Each candidate's cost is closed-form (jerk integral, horizon, end-state
//!    deviations), so hundreds are scored in microseconds.
//! 4. **Lazy checks**: candidates in cost order are sampled in Cartesian coordinates through the
//!    road and checked on that output (speed, total acceleration and jerk by finite differences
//!    over 0.02 s, curvature, no reversing) and against the obstacles (oriented boxes plus a
//!    headway gap); the first that passes is the plan.
//! 5. **Fallback**: if none passes, braking in the start lane is always checked: the lattice's
//!    stopping candidates, then the emergency profiles of [`crate::braking`] (as hard as the
//!    limits allow, to a stop or to a leader's speed). The least-bad candidate is returned with
//!    [`Health::Degraded`](common::messages::Health::Degraded) and the reason: a small limit excess first, then short of the headway
//!    but keeping `min_gap_m` within the limits (the cheapest such: no harder than needed), then
//!    closer within the limits (largest gap first), larger excesses, and collisions last (later
//!    first). The output is never empty and never NaN.
//!
//! All `s` inside one plan are unwrapped from the start `s` (the road wraps them when mapping to
//! Cartesian). Trajectory points are vehicle-centre positions.
//!
//! Where each step lives (read in this order):
//! - `config`: [`FrenetPlannerConfig`], [`CostWeights`] and their validation.
//! - `plan`: the [`FrenetPlanner::plan`] driver, [`PlannerInput`] and [`PlanStats`].
//! - `stitching`: the start state (the previous plan's, or the ego's).
//! - `obstacles`: predicted trajectories sampled at the plan's stamps.
//! - `lattice`: the lateral and longitudinal candidates per lane, paired; `cost`: their cost terms;
//!   `lateral`: a lateral move in time, or below the low speed along the distance travelled.
//! - `search`: the lazy checks in cost order; `feasibility`: the checks themselves
//!   ([`MeasuredLimits`], collisions and headway).
//! - `fallback`: the ranking of failures and the braking fallback.
//! - `output`: the chosen plan as a [`Trajectory`], or holding still.
//! - `lane_table`: [`lane_point`] and its per-cycle table.

mod config;
mod cost;
mod fallback;
mod feasibility;
mod lane_table;
mod lateral;
mod lattice;
mod obstacles;
mod output;
mod plan;
mod search;
mod stitching;
#[cfg(test)]
mod stitching_tests;
#[cfg(test)]
mod tests;

pub use config::{ConfigError, CostWeights, FrenetPlannerConfig};
pub use feasibility::MeasuredLimits;
pub use lane_table::lane_point;
pub use plan::{PlanStats, PlannerInput};

use common::geometry::Vec2;
use common::messages::Trajectory;
use common::time::Duration;
use fallback::Failure;
use lane_table::LaneTable;
use lattice::{LateralCandidate, LongitudinalCandidate, Pair};
use obstacles::{ObjectSample, Track};
use search::Ranked;
use stitching::Plan;

/// The Frenet lattice planner. See the module documentation.
///
/// ```
/// use common::frenet::Lanes;
/// use common::messages::{BehaviorDecision, BehaviorState, EgoState, Health, Predictions, TurnSignal};
/// use common::road_geometry::RoadGeometry;
/// use common::{Pose2, Stamp};
/// use trajectory::frenet_planner::{FrenetPlanner, FrenetPlannerConfig, PlannerInput};
///
/// let road = RoadGeometry::stadium(400.0, 150.0).build(Lanes::default()).unwrap();
/// let mut planner = FrenetPlanner::new(FrenetPlannerConfig::default()).unwrap();
/// // Only the pose and speed are needed; the Frenet fields are used when they agree with them.
/// let p = road.to_cartesian(10.0, 6.0);
/// let ego = EgoState { pose: Pose2::new(p.x, p.y, road.heading_at(10.0)), speed_mps: 12.0, ..EgoState::default() };
/// let decision = BehaviorDecision {
///     stamp: Stamp::ZERO,
///     state: BehaviorState::KeepLane,
///     target_lane: 1,
///     target_speed_mps: 20.0,
///     follow: None,
///     horizon_s: 5.0,
///     turn_signal: TurnSignal::Off,
///     health: Health::Nominal,
/// };
/// let predictions = Predictions::default();
/// let input = PlannerInput { now: Stamp::ZERO, ego: &ego, decision: &decision, predictions: &predictions, road: &road };
/// let trajectory = planner.plan(&input);
/// assert!(trajectory.health.is_nominal());
/// assert_eq!(trajectory.points.len(), 251); // 5 s every 0.02 s, from `now`
/// ```
#[derive(Debug, Clone)]
pub struct FrenetPlanner {
    config: FrenetPlannerConfig,
    steps: usize,
    dt_nanos: i64,
    previous: Option<Plan>,
    stats: PlanStats,
    lateral: Vec<LateralCandidate>,
    longitudinal: Vec<LongitudinalCandidate>,
    pairs: Vec<Pair>,
    lateral_failures: Vec<u8>,
    longitudinal_failures: Vec<u8>,
    tried: Vec<bool>,
    order: Vec<Ranked>,
    /// Scratch: the checked candidates short of the headway that keep the distance, within the limits.
    keeping_distance: Vec<(usize, Failure)>,
    tracks: Vec<Track>,
    samples: Vec<ObjectSample>,
    positions: Vec<Vec2>,
    frenet: Vec<(f64, f64)>,
    lane_table: LaneTable,
    /// When stitched: the time left in the previous plan's lateral manoeuvre and its end lane.
    lateral_commitment: Option<(f64, usize)>,
    /// When stitched: the previous plan's lateral move along the distance, in this plan's road
    /// coordinate, while it is not done.
    distance_continuation: Option<lateral::DistancePath>,
    /// The last plan's [`stitching::Plan::start_mismatch`] (position, velocity, acceleration).
    last_start_mismatch: (f64, f64, f64),
}

impl FrenetPlanner {
    /// A planner with a validated config and no previous plan.
    pub fn new(config: FrenetPlannerConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let steps = (config.horizon_s / config.dt_s).round() as usize;
        let dt_nanos = Duration::from_secs_f64(config.dt_s).nanos.max(1);
        Ok(Self {
            config,
            steps,
            dt_nanos,
            previous: None,
            stats: PlanStats::default(),
            lateral: Vec::new(),
            longitudinal: Vec::new(),
            pairs: Vec::new(),
            lateral_failures: Vec::new(),
            longitudinal_failures: Vec::new(),
            tried: Vec::new(),
            order: Vec::new(),
            keeping_distance: Vec::new(),
            tracks: Vec::new(),
            samples: Vec::new(),
            positions: Vec::with_capacity(steps + 3),
            frenet: Vec::with_capacity(steps + 3),
            lane_table: LaneTable::default(),
            lateral_commitment: None,
            distance_continuation: None,
            last_start_mismatch: (0.0, 0.0, 0.0),
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &FrenetPlannerConfig {
        &self.config
    }

    /// What the last [`plan`](Self::plan) call did.
    #[must_use]
    pub fn last_stats(&self) -> PlanStats {
        self.stats
    }

    /// How far the last plan's own start state was from the state it started from (the previous
    /// plan's at `now`, or the ego's): the largest position (m), velocity (m/s) and acceleration
    /// (m/s^2) difference over both Frenet axes; zero (within 1e-6 m, 1e-3 m/s, 1e-2 m/s^2) by
    /// the stitching invariant, which debug builds assert on every plan.
    #[must_use]
    pub fn last_start_mismatch(&self) -> (f64, f64, f64) {
        self.last_start_mismatch
    }

    /// Forgets the previous plan (the next plan starts from the ego state).
    pub fn reset(&mut self) {
        self.previous = None;
    }

    /// The stage's `step`: the same as [`plan`](Self::plan).
    pub fn step(&mut self, input: &PlannerInput<'_>) -> Trajectory {
        self.plan(input)
    }
}
