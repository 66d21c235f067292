//! What a simulated world is made of, as a scenario file describes it: the ego and how it
//! moves, the traffic and its driver models, scripted events and the sensor models. Plain serde
//! types with validated numbers ([`common::checked`]); the scenario loader (in `pipeline`)
//! embeds them, the worlds read them.

use common::checked::{Finite, NonNegative, Positive, Probability};
use serde::{Deserialize, Serialize};
use trajectory::tracking::{BicycleParams, StanleyConfig};

/// The ego vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EgoSpec {
    /// Start position along the road, metres.
    pub start_s_m: NonNegative,
    /// Start lane.
    pub start_lane: usize,
    /// Start speed, m/s.
    pub start_speed_mps: NonNegative,
    /// Length, metres.
    pub length_m: Positive,
    /// Width, metres.
    pub width_m: Positive,
    /// Who drives the ego.
    pub driver: EgoDriver,
    /// How the ego moves under the planner: on the plan's points, or as a kinematic bicycle
    /// with a path-tracking controller (see [`crate::bicycle`]).
    pub motion: EgoMotion,
}

/// Who drives the ego.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum EgoDriver {
    /// The stack: prediction, behavior and trajectory run, and the ego follows the plan.
    #[default]
    Planner,
    /// The world keeps the ego on its lane centre at a steady speed and only localization runs
    /// (for localization scenarios; it ignores traffic, so the scenario may have none).
    LaneFollow {
        /// Cruise speed, m/s (reached at <= 1 m/s^2 with jerk <= 1 m/s^3).
        speed_mps: NonNegative,
    },
}

impl Default for EgoSpec {
    fn default() -> Self {
        Self {
            start_s_m: NonNegative::new(0.0).expect("0 >= 0"),
            start_lane: 1,
            start_speed_mps: NonNegative::new(0.0).expect("0 >= 0"),
            length_m: Positive::new(4.5).expect("positive"),
            width_m: Positive::new(2.0).expect("positive"),
            driver: EgoDriver::Planner,
            motion: EgoMotion::FollowPoints,
        }
    }
}

/// Other vehicles and their driver model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrafficSpec {
    /// Number of vehicles placed at random (deterministic for the seed).
    pub vehicles: usize,
    /// Lowest desired speed, m/s.
    pub speed_min_mps: NonNegative,
    /// Highest desired speed, m/s.
    pub speed_max_mps: NonNegative,
    /// Car-following model.
    pub idm: IdmSpec,
    /// Lane-change model.
    pub mobil: MobilSpec,
    /// Scripted events on top of the driver models.
    pub events: Vec<Event>,
}

impl Default for TrafficSpec {
    fn default() -> Self {
        Self {
            vehicles: 0,
            speed_min_mps: NonNegative::new(15.0).expect("positive"),
            speed_max_mps: NonNegative::new(22.0).expect("positive"),
            idm: IdmSpec::default(),
            mobil: MobilSpec::default(),
            events: Vec::new(),
        }
    }
}

/// Intelligent Driver Model parameters (Treiber, Hennecke and Helbing 2000; defaults from
/// Treiber and Kesting, "Traffic Flow Dynamics", table 11.2, highway).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IdmSpec {
    /// Desired time gap T, seconds.
    pub time_gap_s: Positive,
    /// Minimum gap s0, metres.
    pub min_gap_m: NonNegative,
    /// Maximum acceleration a, m/s^2.
    pub max_accel_mps2: Positive,
    /// Comfortable deceleration b, m/s^2.
    pub comfortable_decel_mps2: Positive,
    /// Acceleration exponent delta.
    pub exponent: Positive,
}

impl IdmSpec {
    /// The model with these parameters.
    #[must_use]
    pub fn model(&self) -> common::idm::Idm {
        common::idm::Idm {
            max_accel_mps2: self.max_accel_mps2.get(),
            comfortable_decel_mps2: self.comfortable_decel_mps2.get(),
            min_gap_m: self.min_gap_m.get(),
            time_gap_s: self.time_gap_s.get(),
            exponent: self.exponent.get(),
        }
    }
}

impl Default for IdmSpec {
    fn default() -> Self {
        Self {
            time_gap_s: Positive::new(1.5).expect("positive"),
            min_gap_m: NonNegative::new(2.0).expect("positive"),
            max_accel_mps2: Positive::new(1.0).expect("positive"),
            comfortable_decel_mps2: Positive::new(1.5).expect("positive"),
            exponent: Positive::new(4.0).expect("positive"),
        }
    }
}

/// MOBIL lane-change parameters (Kesting, Treiber and Helbing 2007).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MobilSpec {
    /// Politeness factor p.
    pub politeness: Probability,
    /// Switching threshold, m/s^2.
    pub threshold_mps2: NonNegative,
    /// Maximum safe deceleration imposed on the new follower, m/s^2.
    pub safe_decel_mps2: Positive,
    /// Duration of a lane change, seconds.
    pub lane_change_s: Positive,
}

impl Default for MobilSpec {
    fn default() -> Self {
        Self {
            politeness: Probability::new(0.3).expect("in range"),
            threshold_mps2: NonNegative::new(0.2).expect("positive"),
            safe_decel_mps2: Positive::new(4.0).expect("positive"),
            lane_change_s: Positive::new(3.0).expect("positive"),
        }
    }
}

/// A scripted traffic event.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Event {
    /// A vehicle cuts in front of the ego from an adjacent lane at `at_s`.
    CutIn {
        /// When, seconds.
        at_s: NonNegative,
        /// Gap ahead of the ego where it lands, metres.
        gap_m: Positive,
        /// Its speed, m/s.
        speed_mps: NonNegative,
    },
    /// The vehicle ahead of the ego brakes hard at `at_s`.
    HardBrake {
        /// When, seconds.
        at_s: NonNegative,
        /// Deceleration, m/s^2.
        decel_mps2: Positive,
        /// Speed it brakes down to, m/s.
        to_speed_mps: NonNegative,
    },
    /// At `at_s` the ego is carried `jump_m` along the road (same lane) without its sensors
    /// noticing: localization must find it again. Needs the `LaneFollow` driver.
    Kidnap {
        /// When, seconds.
        at_s: NonNegative,
        /// How far along the road, metres (negative carries it back).
        jump_m: Finite,
    },
    /// A vehicle stands still in a lane.
    StoppedVehicle {
        /// Position along the road, metres.
        s_m: Finite,
        /// Its lane.
        lane: usize,
    },
    /// A slow truck in a lane.
    SlowTruck {
        /// Start position along the road, metres.
        s_m: Finite,
        /// Its lane.
        lane: usize,
        /// Its speed, m/s.
        speed_mps: NonNegative,
    },
}

impl Event {
    /// When a timed event fires, seconds (`None` for the ones placed at the start).
    #[must_use]
    pub fn at_s(&self) -> Option<f64> {
        match self {
            Self::CutIn { at_s, .. } | Self::HardBrake { at_s, .. } | Self::Kidnap { at_s, .. } => Some(at_s.get()),
            Self::StoppedVehicle { .. } | Self::SlowTruck { .. } => None,
        }
    }

    /// Whether the event involves other vehicles.
    #[must_use]
    pub fn is_traffic(&self) -> bool {
        !matches!(self, Self::Kidnap { .. })
    }
}

/// Sensor models.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSpec {
    /// GPS fix noise (one sigma per axis), metres.
    pub gps_sigma_m: NonNegative,
    /// GPS heading noise, radians.
    pub gps_heading_sigma_rad: NonNegative,
    /// Simulated time range without GPS (start, end), seconds.
    pub gps_outage_s: Option<(NonNegative, NonNegative)>,
    /// Landmark observation range, metres.
    pub landmark_range_m: Positive,
    /// Landmark observation noise per axis, metres.
    pub landmark_sigma_m: NonNegative,
    /// Object-list range, metres.
    pub object_range_m: Positive,
    /// Object-list position noise, metres.
    pub object_sigma_m: NonNegative,
    /// Odometry speed noise, m/s.
    pub odometry_speed_sigma_mps: NonNegative,
    /// Odometry yaw-rate noise, rad/s.
    pub odometry_yaw_rate_sigma_radps: NonNegative,
}

impl Default for SensorSpec {
    fn default() -> Self {
        let non_negative = |v| NonNegative::new(v).expect("non-negative");
        Self {
            gps_sigma_m: non_negative(0.3),
            gps_heading_sigma_rad: non_negative(0.01),
            gps_outage_s: None,
            landmark_range_m: Positive::new(50.0).expect("positive"),
            landmark_sigma_m: non_negative(0.3),
            object_range_m: Positive::new(100.0).expect("positive"),
            object_sigma_m: non_negative(0.1),
            odometry_speed_sigma_mps: non_negative(0.05),
            odometry_yaw_rate_sigma_radps: non_negative(0.002),
        }
    }
}

/// How the ego moves when the planner drives it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum EgoMotion {
    /// On the planned trajectory's point for each 0.02 s tick (a perfect controller).
    #[default]
    FollowPoints,
    /// A kinematic bicycle about the rear axle, steered and accelerated by a path-tracking
    /// controller.
    Bicycle {
        /// Distance between the axles, metres; the centre is half of it ahead of the rear axle.
        #[serde(default = "default_wheelbase")]
        wheelbase_m: Positive,
        /// Largest front-wheel angle, radians (below 1.5).
        #[serde(default = "default_max_steer")]
        max_steer_rad: Positive,
        /// Largest front-wheel angle rate, rad/s.
        #[serde(default = "default_max_steer_rate")]
        max_steer_rate_radps: Positive,
        /// Largest acceleration, m/s^2.
        #[serde(default = "default_max_accel")]
        max_accel_mps2: Positive,
        /// Largest deceleration, m/s^2.
        #[serde(default = "default_max_decel")]
        max_decel_mps2: Positive,
        /// The trajectory stage plans from the measured state when the ego is farther than
        /// this from its plan, metres (else it stitches onto the previous plan).
        #[serde(default = "default_replan_error")]
        replan_error_m: Positive,
        /// The path-tracking controller.
        #[serde(default)]
        controller: ControllerSpec,
    },
}

/// The path-tracking controller of a bicycle ego.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ControllerSpec {
    /// Stanley steering at the front axle; feed-forward acceleration plus PI on speed and P on
    /// position along the path (see `trajectory::tracking`).
    Stanley {
        /// Stanley's gain k: the cross-track error decays at about this rate, 1/s.
        #[serde(default = "default_cross_track_gain")]
        cross_track_gain_1ps: NonNegative,
        /// Softening speed of `atan(k e / (v_soft + v))`, m/s.
        #[serde(default = "default_softening_speed")]
        softening_speed_mps: Positive,
        /// Yaw-rate damping gain, seconds (0: off).
        #[serde(default = "default_yaw_damping")]
        yaw_damping_s: NonNegative,
        /// P gain on the speed error, 1/s.
        #[serde(default = "default_speed_gain")]
        speed_gain_1ps: NonNegative,
        /// I gain on the speed error, 1/s^2.
        #[serde(default = "default_speed_integral_gain")]
        speed_integral_gain_1ps2: NonNegative,
        /// P gain on the position error along the path, 1/s^2.
        #[serde(default = "default_position_gain")]
        position_gain_1ps2: NonNegative,
        /// Time constant of each of the two first-order stages smoothing the steering command,
        /// seconds (0: unsmoothed).
        #[serde(default = "default_steer_smoothing")]
        steer_smoothing_s: NonNegative,
    },
}

impl Default for ControllerSpec {
    fn default() -> Self {
        Self::Stanley {
            cross_track_gain_1ps: default_cross_track_gain(),
            softening_speed_mps: default_softening_speed(),
            yaw_damping_s: default_yaw_damping(),
            speed_gain_1ps: default_speed_gain(),
            speed_integral_gain_1ps2: default_speed_integral_gain(),
            position_gain_1ps2: default_position_gain(),
            steer_smoothing_s: default_steer_smoothing(),
        }
    }
}

fn positive(value: f64) -> Positive {
    Positive::new(value).expect("the defaults are positive")
}

fn non_negative(value: f64) -> NonNegative {
    NonNegative::new(value).expect("the defaults are non-negative")
}

fn default_wheelbase() -> Positive {
    positive(BicycleParams::default().wheelbase_m)
}
fn default_max_steer() -> Positive {
    positive(BicycleParams::default().max_steer_rad)
}
fn default_max_steer_rate() -> Positive {
    positive(BicycleParams::default().max_steer_rate_radps)
}
fn default_max_accel() -> Positive {
    positive(BicycleParams::default().max_accel_mps2)
}
fn default_max_decel() -> Positive {
    positive(BicycleParams::default().max_decel_mps2)
}
fn default_replan_error() -> Positive {
    positive(0.5)
}
fn default_cross_track_gain() -> NonNegative {
    non_negative(StanleyConfig::default().cross_track_gain_1ps)
}
fn default_softening_speed() -> Positive {
    positive(StanleyConfig::default().softening_speed_mps)
}
fn default_yaw_damping() -> NonNegative {
    non_negative(StanleyConfig::default().yaw_damping_s)
}
fn default_speed_gain() -> NonNegative {
    non_negative(StanleyConfig::default().speed_gain_1ps)
}
fn default_speed_integral_gain() -> NonNegative {
    non_negative(StanleyConfig::default().speed_integral_gain_1ps2)
}
fn default_position_gain() -> NonNegative {
    non_negative(StanleyConfig::default().position_gain_1ps2)
}
fn default_steer_smoothing() -> NonNegative {
    non_negative(StanleyConfig::default().steer_smoothing_s)
}

impl EgoMotion {
    /// The deviation from the plan beyond which the trajectory stage plans from the measured
    /// state, metres; `None` when following points (the planner's own tolerance applies).
    #[must_use]
    pub fn replan_error_m(&self) -> Option<f64> {
        match self {
            Self::FollowPoints => None,
            Self::Bicycle { replan_error_m, .. } => Some(replan_error_m.get()),
        }
    }

    /// The vehicle and controller of a bicycle; `None` when following points.
    #[must_use]
    pub fn bicycle(&self) -> Option<(BicycleParams, StanleyConfig)> {
        let Self::Bicycle {
            wheelbase_m,
            max_steer_rad,
            max_steer_rate_radps,
            max_accel_mps2,
            max_decel_mps2,
            controller,
            ..
        } = *self
        else {
            return None;
        };
        let params = BicycleParams {
            wheelbase_m: wheelbase_m.get(),
            max_steer_rad: max_steer_rad.get(),
            max_steer_rate_radps: max_steer_rate_radps.get(),
            max_accel_mps2: max_accel_mps2.get(),
            max_decel_mps2: max_decel_mps2.get(),
        };
        let ControllerSpec::Stanley {
            cross_track_gain_1ps,
            softening_speed_mps,
            yaw_damping_s,
            speed_gain_1ps,
            speed_integral_gain_1ps2,
            position_gain_1ps2,
            steer_smoothing_s,
        } = controller;
        let config = StanleyConfig {
            cross_track_gain_1ps: cross_track_gain_1ps.get(),
            softening_speed_mps: softening_speed_mps.get(),
            yaw_damping_s: yaw_damping_s.get(),
            speed_gain_1ps: speed_gain_1ps.get(),
            speed_integral_gain_1ps2: speed_integral_gain_1ps2.get(),
            position_gain_1ps2: position_gain_1ps2.get(),
            steer_smoothing_s: steer_smoothing_s.get(),
            ..StanleyConfig::default()
        };
        Some((params, config))
    }
}
