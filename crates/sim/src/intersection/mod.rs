//! The intersection world ("turning traffic, trajectory clustering"): the scenario's
//! `intersection` section ([`IntersectionSpec`]), the junction's geometry ([`geometry`]: twelve
//! lane paths, one per approach and manoeuvre, with the conflict table between them) and the
//! simulated junction ([`world`]: Poisson arrivals, IDM car following, a reservation rule at the
//! stop line, the ego on its route, the noisy object list, the training simulation).
//!
//! Frame: the junction's centre is the map origin, one road runs east-west along x, the other
//! north-south along y, one lane per direction, right-hand traffic. A path is built for a vehicle
//! coming from the south (heading +y) and rotated for the other approaches. Before the stop line a
//! vehicle that will turn drifts `0.15 lane_width_m` towards the side it turns to (left turners
//! towards the centre line, right turners towards the kerb) over the last 25 m: the cue the
//! prediction can see before the vehicle enters the junction. A turn is a curve whose heading
//! follows a smoothstep in arc length (curvature zero at both ends, continuous in between, so no
//! lateral-acceleration step), scaled so that it joins the entry and exit lane centre lines.
//!
//! The scenario's located checks of the section are the loader's (`pipeline::scenario`); the
//! go/yield rule is `behavior::crossing::decide`, the ego's speed profile
//! `trajectory::speed_profile`.

use common::checked::{NonNegative, Positive, Probability};
pub use common::messages::JunctionTurn;
use serde::{Deserialize, Serialize};

pub mod geometry;
pub mod world;

pub use geometry::{JunctionGeometry, LanePath};
pub use world::{
    Car, IntersectionEgo, IntersectionWorld, TrainingTrack, box_distance, can_stop_before, training_tracks,
};

/// Where a vehicle comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Approach {
    /// From the north, heading south.
    North,
    /// From the east, heading west.
    East,
    /// From the south, heading north.
    South,
    /// From the west, heading east.
    West,
}

impl Approach {
    /// The four approaches in path-table order.
    pub const ALL: [Approach; 4] = [Approach::North, Approach::East, Approach::South, Approach::West];

    /// Rotation from the path frame (coming from the south) to this approach, radians.
    #[must_use]
    pub fn rotation_rad(self) -> f64 {
        match self {
            Approach::South => 0.0,
            Approach::East => std::f64::consts::FRAC_PI_2,
            Approach::North => std::f64::consts::PI,
            Approach::West => -std::f64::consts::FRAC_PI_2,
        }
    }

    fn index(self) -> usize {
        Approach::ALL.iter().position(|a| *a == self).unwrap_or(0)
    }
}

/// One of the twelve lane paths: an approach and a manoeuvre.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct PathKind {
    /// Where it comes from.
    pub approach: Approach,
    /// What it does.
    pub turn: JunctionTurn,
}

impl PathKind {
    /// Index into [`JunctionGeometry::paths`].
    #[must_use]
    pub fn index(self) -> usize {
        self.approach.index() * 3 + JunctionTurn::ALL.iter().position(|t| *t == self.turn).unwrap_or(0)
    }

    /// The leg it leaves the junction on (named by where that leg lies).
    #[must_use]
    pub fn exit(self) -> Approach {
        let order = [Approach::North, Approach::East, Approach::South, Approach::West];
        let from = self.approach.index();
        // Heading away from `from`: straight exits opposite, a left turn one leg clockwise further.
        let steps = match self.turn {
            JunctionTurn::Straight => 2,
            JunctionTurn::Left => 1,
            JunctionTurn::Right => 3,
        };
        order[(from + steps) % 4]
    }
}

/// The ego's approach, route and start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntersectionEgoSpec {
    /// Where the ego comes from.
    #[serde(default = "default_ego_approach")]
    pub approach: Approach,
    /// The manoeuvre of each crossing, cycled when there are more crossings than entries.
    #[serde(default = "default_routes")]
    pub routes: Vec<JunctionTurn>,
    /// Speed at the start of the approach (each crossing), m/s.
    #[serde(default = "default_ego_start_speed")]
    pub start_speed_mps: NonNegative,
}

impl Default for IntersectionEgoSpec {
    fn default() -> Self {
        Self { approach: default_ego_approach(), routes: default_routes(), start_speed_mps: default_ego_start_speed() }
    }
}

fn default_ego_approach() -> Approach {
    Approach::South
}
fn default_routes() -> Vec<JunctionTurn> {
    vec![JunctionTurn::Left, JunctionTurn::Straight, JunctionTurn::Right]
}
fn default_ego_start_speed() -> NonNegative {
    NonNegative::new(8.0).expect("a non-negative default")
}

/// Arrivals per minute on each approach.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ApproachRates {
    /// From the north, vehicles per minute.
    pub north: NonNegative,
    /// From the east, vehicles per minute.
    pub east: NonNegative,
    /// From the south (behind the ego), vehicles per minute.
    pub south: NonNegative,
    /// From the west, vehicles per minute.
    pub west: NonNegative,
}

impl ApproachRates {
    /// The rate of one approach, vehicles per minute.
    #[must_use]
    pub fn of(&self, approach: Approach) -> f64 {
        match approach {
            Approach::North => self.north.get(),
            Approach::East => self.east.get(),
            Approach::South => self.south.get(),
            Approach::West => self.west.get(),
        }
    }
}

impl Default for ApproachRates {
    fn default() -> Self {
        let rate = |v| NonNegative::new(v).expect("a non-negative default");
        Self { north: rate(4.0), east: rate(4.0), south: rate(2.0), west: rate(4.0) }
    }
}

/// The mix of manoeuvres of the other vehicles (probabilities summing to 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurnMix {
    /// Probability of a left turn.
    pub left: Probability,
    /// Probability of going straight.
    pub straight: Probability,
    /// Probability of a right turn.
    pub right: Probability,
}

impl Default for TurnMix {
    fn default() -> Self {
        let p = |v| Probability::new(v).expect("a probability");
        Self { left: p(0.25), straight: p(0.5), right: p(0.25) }
    }
}

/// An intersection run: the ego crosses a four-way junction `crossings` times among turning
/// traffic, deciding go or yield from predictions made by learned trajectory clusters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntersectionSpec {
    /// Length of each approach (and exit) leg from the junction's edge, metres.
    #[serde(default = "default_approach_length")]
    pub approach_length_m: Positive,
    /// Lane width, metres.
    #[serde(default = "default_lane_width")]
    pub lane_width_m: Positive,
    /// Kerb radius at the corners: the junction's half-size is `lane_width_m + corner_radius_m`, metres.
    #[serde(default = "default_corner_radius")]
    pub corner_radius_m: Positive,
    /// Speed limit on both roads, m/s.
    #[serde(default = "default_speed_limit")]
    pub speed_limit_mps: Positive,
    /// Lateral acceleration the speed profiles allow in the turns (ego and traffic), m/s^2.
    #[serde(default = "default_lateral_accel")]
    pub max_lateral_accel_mps2: Positive,
    /// The ego.
    #[serde(default)]
    pub ego: IntersectionEgoSpec,
    /// Crossings the ego must complete (the run ends after the last one).
    #[serde(default = "default_crossings")]
    pub crossings: usize,
    /// Arrivals per minute on each approach (a Poisson process with a minimum headway).
    #[serde(default)]
    pub arrivals_per_min: ApproachRates,
    /// Smallest time between two arrivals on one approach, seconds.
    #[serde(default = "default_min_headway")]
    pub min_headway_s: Positive,
    /// The manoeuvre mix of the other vehicles.
    #[serde(default)]
    pub mix: TurnMix,
    /// Lowest desired speed of the other vehicles, m/s.
    #[serde(default = "default_traffic_speed_min")]
    pub traffic_speed_min_mps: Positive,
    /// Highest desired speed of the other vehicles, m/s (capped at the speed limit).
    #[serde(default = "default_traffic_speed_max")]
    pub traffic_speed_max_mps: Positive,
    /// Simulated traffic (own seed stream, no ego) whose tracks train the clustering, seconds.
    #[serde(default = "default_training")]
    pub training_s: Positive,
    /// Clusters closer than this (average linkage) are merged, metres.
    #[serde(default = "default_merge_threshold")]
    pub merge_threshold_m: Positive,
    /// One-sigma point error of the online prototype matching, metres.
    #[serde(default = "default_matcher_sigma")]
    pub matcher_sigma_m: Positive,
    /// Horizon of the predicted trajectories, seconds.
    #[serde(default = "default_horizon")]
    pub prediction_horizon_s: Positive,
    /// A predicted object whose conflicting hypotheses have at least this total probability
    /// makes the ego yield.
    #[serde(default = "default_yield_probability")]
    pub yield_probability: Probability,
    /// Time added before and after the ego's crossing window, seconds.
    #[serde(default = "default_margin")]
    pub margin_s: NonNegative,
}

fn positive(value: f64) -> Positive {
    Positive::new(value).expect("a positive default")
}
fn default_approach_length() -> Positive {
    positive(60.0)
}
fn default_lane_width() -> Positive {
    positive(3.5)
}
fn default_corner_radius() -> Positive {
    positive(8.0)
}
fn default_speed_limit() -> Positive {
    positive(11.0)
}
fn default_lateral_accel() -> Positive {
    positive(2.0)
}
fn default_crossings() -> usize {
    3
}
fn default_min_headway() -> Positive {
    positive(2.5)
}
fn default_traffic_speed_min() -> Positive {
    positive(8.0)
}
fn default_traffic_speed_max() -> Positive {
    positive(11.0)
}
fn default_training() -> Positive {
    positive(900.0)
}
fn default_merge_threshold() -> Positive {
    positive(4.0)
}
fn default_matcher_sigma() -> Positive {
    positive(0.35)
}
fn default_horizon() -> Positive {
    positive(10.0)
}
fn default_yield_probability() -> Probability {
    Probability::new(0.05).expect("a probability")
}
fn default_margin() -> NonNegative {
    NonNegative::new(1.0).expect("a non-negative default")
}

/// The ego's route of crossing `index` (0-based), cycling through `routes`.
#[must_use]
pub fn route_of(spec: &IntersectionSpec, index: usize) -> PathKind {
    let turn = if spec.ego.routes.is_empty() {
        JunctionTurn::Straight
    } else {
        spec.ego.routes[index % spec.ego.routes.len()]
    };
    PathKind { approach: spec.ego.approach, turn }
}
