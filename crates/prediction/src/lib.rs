//! `prediction`: what the other road users will do next.
//!
//! The stage entry point is [`predictor::Predictor`]: every cycle it takes the object list and the
//! road and returns, per object, several predicted trajectories with probabilities summing to 1
//! (one per applicable [`process::ProcessModel`], weighted by autonomous multiple-model estimation
//! fused with the lane-change intent filter's posterior, [`predictor::IntentFusion`]).
//!
//! Alongside, data-driven tools: [`gnb`] (a Gaussian Naive Bayes lane-change intent classifier
//! with the lesson's data loaders and k-fold cross-validation), [`intent`] (the classifier
//! combined over time with a discrete Bayes filter), [`clustering`] (agglomerative trajectory
//! clustering with prototype matching of partial trajectories) and [`evaluation`] (ADE/FDE and
//! lane-change lead time, precision and recall, and [`evaluation::evaluate_run`] for a whole run).
//! [`synthetic`] generates seeded data: the four-way intersection of the clustering demonstration,
//! noisy highway traffic with lane changes and ground truth, and the same traffic as labelled
//! Frenet observations (the built-in intent classifier's training set).
//!
//! Examples: `gnb` (train, cross-validate and test the classifier on the lesson's files),
//! `intersection_clustering` (12 maneuvers found, online accuracy vs fraction seen) and
//! `highway_prediction` (the predictor on generated traffic on the Udacity loop: ADE/FDE,
//! lane-change lead time, precision, recall, cycle time, with and without the intent fusion) and
//! `intent_filter` (the hybrid intent filter against the snapshot classifier). Bench:
//! `prediction/step/50`.
//!
//! Architecture invariant: no threads, no clocks, no randomness except seeded generators passed
//! in (cross-validation shuffles); the only IO is the explicit loaders in [`gnb`].

pub mod clustering;
pub mod evaluation;
pub mod gnb;
pub mod intent;
pub mod predictor;
pub mod process;
pub mod synthetic;

pub use predictor::{ConfigError, IntentFusion, ModelSpec, ObservationNoise, Predictor, PredictorConfig};
pub use process::{FrenetState, ModelParameters, ProcessModel, ProcessNoise};
