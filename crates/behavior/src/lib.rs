//! `behavior`: the behavior planner, a lane-change finite state machine whose transitions pick the
//! cheapest successor state by a weighted sum of bounded cost functions over rough trajectories.
//!
//! Start with [`planner`] ([`BehaviorPlanner::step`]: successors -> rough trajectory per state ->
//! weighted costs -> minimum), then [`cost`] (the cost functions, each in [0, 1]), [`cost_terms`]
//! (one value per cost function: the weights and a candidate's costs; how to add a term) and
//! [`config`] (weights and parameters, RON). [`crossing`] is the junction's go/yield rule
//! ([`crossing::decide`], a pure function of the ego's swept footprints and the predictions).
//! `road_exercise` (behind the `fixtures` feature, off by default) is the lesson's road exercise
//! as a deterministic simulation, a fixture for the `road` example, the `step` bench and the
//! tests; the crate's self dev-dependency turns the feature on for them, so a plain
//! `cargo test -p drive-stack-behavior` runs every test.
//!
//! Architecture invariant: no IO, no threads, no clock reads; `step` never fails and never panics
//! (bad input gives a documented safe decision with degraded health). Depends on `common` only.

pub mod config;
pub mod cost;
pub mod cost_terms;
pub mod crossing;
pub mod goal;
pub mod planner;
#[cfg(feature = "fixtures")]
pub mod road_exercise;

pub use config::{ConfigError, CostParams, PlannerConfig, Situation, WeightSets, Weights};
pub use cost_terms::{BadWeight, Category, CostTerms};
pub use planner::{
    Abort, BehaviorInput, BehaviorPlanner, CandidateCost, Explanation, Goal, is_legal_transition, successor_states,
};
