//! CommonRoad scenarios as a world: the route as the stack's road ([`road`]) and the replay of
//! the recorded obstacles with the KS ego and the judge's rules ([`world`]).

pub mod road;
pub mod world;

pub use road::{GoalSpan, RoadError, RouteRoad, RouteSection};
pub use world::{ObstacleAt, ReplayError, ReplaySetup, ReplayWorld};
