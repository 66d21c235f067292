//! The cross-crate integration test binary: one binary so the workspace links it once.
//!
//! Modules: [`tidy`] (repository conventions), [`common_props`] (the common types' properties as
//! seen by other crates, through the `proptest-support` strategies).

mod common_props;
mod tidy;
