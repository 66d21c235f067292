//! The cross-crate integration test binary: one binary so the workspace links it once.
//!
//! Modules: [`tidy`] (repository conventions), [`common_props`] (the common types' properties as
//! seen by other crates, through the `proptest-support` strategies), [`scenarios`] (end-to-end
//! runs of the shipped scenarios with the whole stack), [`seed_sweeps`] (every highway scenario on
//! seeds chosen per commit, and the worst seeds of sweeps as named regressions).

mod common_props;
mod scenarios;
mod seed_sweeps;
mod tidy;
