//! The CommonRoad vehicle types and their published parameters (the constraints the solution
//! checker applies to a kinematic single-track trajectory).
//!
//! Source: the `commonroad-vehicle-models` package, version 3.0.2 on PyPI,
//! `vehiclemodels/parameters/parameters_vehicle{1,2,3}.yaml` (after Althoff and Würsching,
//! "CommonRoad: Vehicle Models", 2020, Tab. 6). The values are copied as published; only the
//! names follow this crate's unit convention.

/// The vehicle types of the CommonRoad benchmark (the digit in a vehicle id like "KS2").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VehicleType {
    /// 1: Ford Escort.
    FordEscort,
    /// 2: BMW 320i.
    Bmw320i,
    /// 3: VW Vanagon.
    VwVanagon,
}

impl VehicleType {
    /// Every type, in id order.
    pub const ALL: [Self; 3] = [Self::FordEscort, Self::Bmw320i, Self::VwVanagon];

    /// The type's number in benchmark ids (1, 2, 3).
    #[must_use]
    pub const fn id(self) -> u8 {
        match self {
            Self::FordEscort => 1,
            Self::Bmw320i => 2,
            Self::VwVanagon => 3,
        }
    }

    /// The type with this number.
    #[must_use]
    pub const fn from_id(id: u8) -> Option<Self> {
        match id {
            1 => Some(Self::FordEscort),
            2 => Some(Self::Bmw320i),
            3 => Some(Self::VwVanagon),
            _ => None,
        }
    }

    /// The published parameters of this type.
    #[must_use]
    pub const fn parameters(self) -> VehicleParameters {
        match self {
            Self::FordEscort => VehicleParameters {
                length_m: 4.298,
                width_m: 1.674,
                cog_to_front_axle_m: 0.88392,
                cog_to_rear_axle_m: 1.50876,
                steering_angle_min_rad: -0.91,
                steering_angle_max_rad: 0.91,
                steering_rate_min_radps: -0.4,
                steering_rate_max_radps: 0.4,
                velocity_min_mps: -13.9,
                velocity_max_mps: 45.8,
                switching_velocity_mps: 4.755,
                acceleration_max_mps2: 11.5,
            },
            Self::Bmw320i => VehicleParameters {
                length_m: 4.508,
                width_m: 1.61,
                cog_to_front_axle_m: 1.1561957064,
                cog_to_rear_axle_m: 1.4227170936,
                steering_angle_min_rad: -1.066,
                steering_angle_max_rad: 1.066,
                steering_rate_min_radps: -0.4,
                steering_rate_max_radps: 0.4,
                velocity_min_mps: -13.9,
                velocity_max_mps: 50.8,
                switching_velocity_mps: 7.319,
                acceleration_max_mps2: 11.5,
            },
            Self::VwVanagon => VehicleParameters {
                length_m: 4.569,
                width_m: 1.844,
                cog_to_front_axle_m: 1.1507916024,
                cog_to_rear_axle_m: 1.3211363976000001,
                steering_angle_min_rad: -1.023,
                steering_angle_max_rad: 1.023,
                steering_rate_min_radps: -0.4,
                steering_rate_max_radps: 0.4,
                velocity_min_mps: -11.2,
                velocity_max_mps: 41.7,
                switching_velocity_mps: 7.824,
                acceleration_max_mps2: 11.5,
            },
        }
    }
}

/// The parameters of one vehicle type that a kinematic single-track model uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleParameters {
    /// Body length (`l`).
    pub length_m: f64,
    /// Body width (`w`).
    pub width_m: f64,
    /// Centre of gravity to front axle (`a`).
    pub cog_to_front_axle_m: f64,
    /// Centre of gravity to rear axle (`b`).
    pub cog_to_rear_axle_m: f64,
    /// Lowest steering angle (`steering.min`).
    pub steering_angle_min_rad: f64,
    /// Highest steering angle (`steering.max`).
    pub steering_angle_max_rad: f64,
    /// Lowest steering rate (`steering.v_min`).
    pub steering_rate_min_radps: f64,
    /// Highest steering rate (`steering.v_max`).
    pub steering_rate_max_radps: f64,
    /// Lowest velocity (`longitudinal.v_min`, negative: reversing).
    pub velocity_min_mps: f64,
    /// Highest velocity (`longitudinal.v_max`).
    pub velocity_max_mps: f64,
    /// Velocity above which the acceleration limit falls with speed (`longitudinal.v_switch`).
    pub switching_velocity_mps: f64,
    /// Highest absolute longitudinal acceleration (`longitudinal.a_max`).
    pub acceleration_max_mps2: f64,
}

impl VehicleParameters {
    /// The wheelbase, `a + b`.
    #[must_use]
    pub fn wheelbase_m(&self) -> f64 {
        self.cog_to_front_axle_m + self.cog_to_rear_axle_m
    }

    /// The longitudinal acceleration limit at `velocity_mps` as the CommonRoad models apply it:
    /// `a_max` up to the switching velocity, `a_max * v_switch / v` above it (the engine's power
    /// limit), for accelerating; braking is always allowed up to `a_max`.
    #[must_use]
    pub fn acceleration_limit_mps2(&self, velocity_mps: f64) -> f64 {
        if velocity_mps > self.switching_velocity_mps {
            self.acceleration_max_mps2 * self.switching_velocity_mps / velocity_mps
        } else {
            self.acceleration_max_mps2
        }
    }
}
