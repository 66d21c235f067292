//! `localization`: where is the car on a given landmark map, to 10 cm, when GPS alone is off by
//! metres?
//!
//! - [`particle_filter`]: the 2-D particle filter stage ([`ParticleFilter::new`] /
//!   [`ParticleFilter::step`] -> [`common::messages::PoseEstimate`]), with GPS or global
//!   initialisation, KLD-adaptive particle count and augmented-MCL kidnap recovery.
//! - [`association`]: exact nearest-landmark queries through a sparse grid of the cells near the
//!   landmarks (build time and memory grow with the landmark count, not the map area).
//! - [`resample`]: effective sample size, systematic resampling, the KLD bound.
//! - [`noise`]: table-driven Gaussian noise for the prediction hot loop.
//! - [`markov`]: 1-D and 2-D Markov (histogram) localization.
//! - [`mapping`]: occupancy mapping of a world discovered on the way: range scans at the
//!   estimated pose into a log-odds grid of free, occupied and unknown cells.
//! - [`data`]: loaders for the Udacity kidnapped-vehicle files; [`evaluation`]: the upstream
//!   evaluation protocol on them; [`synth`]: generated logs in the same format with
//!   controllable dynamics.
//!
//! Architecture invariant: no IO besides the loaders and the writer in [`data`], no threads, no
//! clocks; all randomness comes from RNGs seeded by the caller, so a seed reproduces a run bit for
//! bit.

pub mod association;
pub mod data;
pub mod evaluation;
pub mod mapping;
pub mod markov;
pub mod noise;
pub mod particle_filter;
pub mod resample;
pub mod synth;

pub use particle_filter::{
    AdaptiveNoiseConfig, CalibrationConfig, ConfigError, Control, GpsFix, KldConfig, MotionCalibration,
    MotionComponent, ParticleFilter, ParticleFilterConfig, PoseSigma, RecoveryConfig, StepDiagnostics, StepInput,
    observation_in_map,
};
