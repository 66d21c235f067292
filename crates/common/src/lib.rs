//! `common`: the vocabulary that crosses stage boundaries.
//!
//! Every stage crate (localization, prediction, behavior, trajectory) depends on this crate and
//! speaks through its types; only `pipeline` wires them together. Start with [`geometry`] (poses
//! and rigid transforms), [`frenet`] (the road), and [`messages`] (what flows between stages).
//!
//! Architecture invariant: no IO besides the explicit file loaders in [`maps`] and [`frenet`], no
//! threads, no clocks, no randomness. Public geometry is `glam::DVec2` (see ARCHITECTURE.md,
//! "Geometry vocabulary").

pub mod checked;
pub mod error;
pub mod frenet;
pub mod gaussian;
pub mod geometry;
pub mod histogram;
pub mod idm;
pub mod maps;
pub mod messages;
pub mod motion;
pub mod polynomial;
pub mod road_geometry;
pub mod scan;
pub mod testdata;
pub mod time;
pub mod units;

#[cfg(feature = "proptest-support")]
pub mod strategies;

pub use error::{DataError, DataErrorKind};
pub use geometry::{OrientedBox, Pose2, Transform2, Vec2};
pub use time::{Duration, Stamp, Stamped};
