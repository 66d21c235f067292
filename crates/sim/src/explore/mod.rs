//! The discovery worlds: a maze or a street network the car does not know (or knows without
//! its road block), a 2-D range scanner that discovers it, landmark posts for the particle
//! filter, and the ego as in a parking lot ([`crate::parking::ParkingWorld`]: the rear-axle
//! ego on its plan, the same sensors).
//!
//! The scanner fires with every localization input, at the same instant, so the mapper can
//! place each scan at the estimate the particle filter gives for that input. Its noise comes
//! from a stream of its own (the run's seed, salted), so adding or changing the scanner leaves
//! the landmarks, the odometry and the GPS of a run as they were.

pub mod layout;
mod world;

pub use world::{ExploreSetup, ExploreWorld};
