//! The ego as a kinematic bicycle driven by a path-tracking controller, the scenario's
//! `ego.motion: Bicycle(...)` option (the default, `FollowPoints`, puts the ego on the plan's
//! point for each tick as the Udacity simulator does; see `world.rs`).
//!
//! Each world tick [`BicycleDriver::drive`] runs one step of `trajectory::tracking`'s
//! [`PathTracker`] on the latest plan and the true vehicle state, then integrates the bicycle
//! over the tick. The world's ego pose is the vehicle centre with its direction of travel as
//! heading (the convention of the planned points), so the planners, the sensors and the motion
//! metrics see the bicycle's actual motion; the footprint for collisions is turned to the body
//! heading (`World::ego_box`).
//!
//! Replanning: the trajectory stage stitches each plan onto the previous one while the ego is
//! within `replan_error_m` of it (the Frenet planner's `stitch_tolerance_m`), and plans from the
//! measured state otherwise (as Apollo and Autoware replan on a large deviation). The driver
//! counts the plan requests made off the plan ([`BicycleDriver::note_plan_request`]).
//!
//! The tracking errors go into `report.json` as [`TrackingReport`] (bicycle runs only).

use crate::output::metrics::LogHistogram;
use crate::scenario::units::{NonNegative, Positive};
use crate::scenario::{EgoDriver, LoadedScenario, ScenarioError};
use crate::world::point_at;
use common::geometry::Pose2;
use common::messages::Trajectory;
use common::time::{Duration, Stamp};
use serde::{Deserialize, Serialize};
use trajectory::tracking::{
    BicycleParams, BicycleState, PathTracker, StanleyConfig, TrackingConfigError, TrackingInput, TrackingState,
    path_error, reference_at, step_bicycle,
};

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

/// Checks of the `motion` option that need other fields; each error is located at the field.
pub(crate) fn check(loaded: &LoadedScenario, text: &str, file: &str) -> Vec<ScenarioError> {
    let ego = &loaded.scenario.ego;
    let mut errors = Vec::new();
    let Some((params, config)) = ego.motion.bicycle() else { return errors };
    let mut error_at = |needle: &str, message: String| {
        let (line, column) = crate::scenario::position_of(text, needle);
        errors.push(ScenarioError { file: file.to_owned(), line, column, message });
    };
    if ego.driver != EgoDriver::Planner {
        error_at("Bicycle", "motion Bicycle needs ego driver Planner (LaneFollow places the ego itself)".into());
    }
    if loaded.scenario.parking.is_some() {
        error_at("Bicycle", "motion Bicycle is for highway runs; a parking run follows its plan's points".into());
    }
    if let Err(TrackingConfigError { field, problem }) = params.validate().and_then(|()| config.validate()) {
        error_at(field, format!("Bicycle {field} {problem}"));
    }
    errors
}

/// The tracking errors of a bicycle run, in `report.json` (left out of other runs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackingReport {
    /// Median distance of the vehicle centre from its plan's path, metres (within 1%).
    pub cross_track_p50_m: f64,
    /// Largest distance of the vehicle centre from its plan's path, metres.
    pub cross_track_max_m: f64,
    /// When the largest cross-track error happened, seconds of simulated time.
    pub cross_track_max_at_s: f64,
    /// Largest difference between the centre's direction of travel and the path's heading, rad.
    pub heading_error_max_rad: f64,
    /// Largest distance of the centre from the plan's point for the time along the path
    /// (behind or ahead), metres.
    pub along_track_max_m: f64,
    /// Largest front-wheel angle, radians.
    pub max_steer_rad: f64,
    /// Plan requests made while the ego was farther than `replan_error_m` from its plan (the
    /// trajectory stage plans those from the measured state).
    pub replans_off_plan: u64,
    /// Ticks with a plan that did not cover the tick (the controller braked).
    pub ticks_without_plan: u64,
}

/// The bicycle ego: vehicle, controller and their state, and the tracking metrics.
#[derive(Debug, Clone)]
pub struct BicycleDriver {
    params: BicycleParams,
    tracker: PathTracker,
    vehicle: BicycleState,
    tracking: TrackingState,
    replan_error_m: f64,
    /// |Cross-track error| in micrometres (the histogram resolves 1e-3 units and up).
    cross_track_um: LogHistogram,
    cross_track_max_at_s: f64,
    heading_error_max_rad: f64,
    along_track_max_m: f64,
    max_steer_rad: f64,
    replans_off_plan: u64,
    ticks_without_plan: u64,
}

impl BicycleDriver {
    /// The driver for a scenario's `motion`, with the vehicle centre at `centre` (straight
    /// wheels); `None` when the ego follows points. The scenario was checked on loading, so the
    /// parameters are valid.
    #[must_use]
    pub fn new(motion: &EgoMotion, centre: Pose2, speed_mps: f64) -> Option<Self> {
        let (params, config) = motion.bicycle()?;
        let tracker = PathTracker::new(config, params).ok()?;
        let vehicle = BicycleState::from_centre(centre, speed_mps, &params);
        Some(Self {
            params,
            tracker,
            vehicle,
            tracking: TrackingState::for_vehicle(&vehicle),
            replan_error_m: motion.replan_error_m().unwrap_or(f64::INFINITY),
            cross_track_um: LogHistogram::default(),
            cross_track_max_at_s: 0.0,
            heading_error_max_rad: 0.0,
            along_track_max_m: 0.0,
            max_steer_rad: 0.0,
            replans_off_plan: 0,
            ticks_without_plan: 0,
        })
    }

    /// One world tick from `now`: the controller's command on the latest plan (braking when
    /// there is none), the bicycle integrated over `dt_s`, and the errors of the new state
    /// against the plan recorded.
    pub fn drive(&mut self, plan: Option<&Trajectory>, now: Stamp, dt_s: f64) {
        let empty = Trajectory::default();
        let input = TrackingInput { now, dt_s, plan: plan.unwrap_or(&empty), vehicle: self.vehicle };
        let (output, tracking) = self.tracker.step(self.tracking, &input);
        if plan.is_some() && !output.on_plan {
            self.ticks_without_plan += 1;
        }
        self.tracking = tracking;
        self.vehicle = step_bicycle(&self.params, &self.vehicle, output.command, dt_s);
        self.max_steer_rad = self.max_steer_rad.max(self.vehicle.steer_rad.abs());
        let next = now + Duration::from_secs_f64(dt_s);
        let centre = self.centre_pose();
        let Some(plan) = plan else { return };
        let Some(reference) = reference_at(plan, next) else { return };
        if let Some(error) = path_error(plan, centre.position(), centre.heading_rad) {
            let cross_track_um = error.cross_track_m.abs() * 1e6;
            if cross_track_um > self.cross_track_um.max() {
                self.cross_track_max_at_s = next.as_secs_f64();
            }
            self.cross_track_um.record(cross_track_um);
            self.heading_error_max_rad = self.heading_error_max_rad.max(error.heading_error_rad.abs());
        }
        let along_m = (reference.pose().position() - centre.position()).dot(reference.pose().direction());
        self.along_track_max_m = self.along_track_max_m.max(along_m.abs());
    }

    /// The vehicle centre with its direction of travel as heading.
    #[must_use]
    pub fn centre_pose(&self) -> Pose2 {
        self.vehicle.centre_pose(&self.params)
    }

    /// The vehicle centre's speed, m/s.
    #[must_use]
    pub fn centre_speed_mps(&self) -> f64 {
        self.vehicle.centre_speed_mps()
    }

    /// The bicycle's own state (rear axle, speed, steering angle).
    #[must_use]
    pub fn state(&self) -> BicycleState {
        self.vehicle
    }

    /// Notes a plan request at `now` with `plan` the latest plan: counts it as made off the plan
    /// when the centre is farther than `replan_error_m` from the plan's point for `now` (the
    /// Frenet planner's stitching test, which then starts from the measured state).
    pub fn note_plan_request(&mut self, plan: Option<&Trajectory>, now: Stamp) {
        let planned = plan.and_then(|plan| point_at(plan, now));
        if let Some((pose, _)) = planned
            && pose.position().distance(self.centre_pose().position()) > self.replan_error_m
        {
            self.replans_off_plan += 1;
        }
    }

    /// The report section.
    #[must_use]
    pub fn report(&self) -> TrackingReport {
        TrackingReport {
            cross_track_p50_m: self.cross_track_um.quantile(0.5) * 1e-6,
            cross_track_max_m: self.cross_track_um.max() * 1e-6,
            cross_track_max_at_s: self.cross_track_max_at_s,
            heading_error_max_rad: self.heading_error_max_rad,
            along_track_max_m: self.along_track_max_m,
            max_steer_rad: self.max_steer_rad,
            replans_off_plan: self.replans_off_plan,
            ticks_without_plan: self.ticks_without_plan,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    const MINIMAL: &str = r#"Scenario(
    name: "test",
    stop: Stop(laps: Some(1.0), max_duration_s: 100.0),
    road: RoadSpec(
        reference: Segments(RoadGeometry(
            start: Pose2(x_m: 0.0, y_m: 0.0, heading_rad: 0.0),
            segments: [Straight(length_m: 500.0)],
            closed: false,
        )),
        lanes: 3,
        speed_limit_mps: 22.0,
    ),
    ego: EgoSpec(MOTION),
)"#;

    fn parse(motion: &str) -> Result<EgoMotion, Vec<String>> {
        let text = MINIMAL.replace("MOTION", motion);
        crate::scenario::parse(&text, "s.ron", Path::new("."))
            .map(|loaded| loaded.scenario.ego.motion)
            .map_err(|errors| errors.iter().map(ToString::to_string).collect())
    }

    #[test]
    fn the_motion_option_parses_with_defaults_and_is_checked() {
        assert_eq!(parse(""), Ok(EgoMotion::FollowPoints));
        assert_eq!(parse("motion: FollowPoints"), Ok(EgoMotion::FollowPoints));
        let bicycle = parse("motion: Bicycle()").unwrap();
        let (params, config) = bicycle.bicycle().unwrap();
        assert_eq!(params, BicycleParams::default());
        assert_eq!(config, StanleyConfig::default());
        assert_eq!(bicycle.replan_error_m(), Some(0.5));
        let tuned = parse(
            "motion: Bicycle(wheelbase_m: 3.0, max_steer_rate_radps: 0.3, controller: Stanley(cross_track_gain_1ps: 2.0))",
        )
        .unwrap();
        let (params, config) = tuned.bicycle().unwrap();
        assert!(params.wheelbase_m == 3.0 && params.max_steer_rate_radps == 0.3 && config.cross_track_gain_1ps == 2.0);
        let errors = parse("motion: Bicycle(wheelbase_m: -1.0)").unwrap_err();
        assert!(errors[0].starts_with("s.ron:13:") && errors[0].contains("positive"), "{errors:?}");
        let errors = parse("motion: Bicycle(max_steer_rad: 1.6)").unwrap_err();
        assert!(errors.len() == 1 && errors[0].contains("max_steer_rad must be below 1.5"), "{errors:?}");
        let errors = parse("motion: Bicycle(colour: 3)").unwrap_err();
        assert!(errors[0].contains("colour"), "{errors:?}");
        let errors = parse("driver: LaneFollow(speed_mps: 10.0), motion: Bicycle()").unwrap_err();
        assert!(errors.len() == 1 && errors[0].contains("needs ego driver Planner"), "{errors:?}");
    }

    /// `highway-bicycle.ron` for a tenth of a lap with edits applied.
    fn short_bicycle_run(edits: &[(&str, &str)]) -> crate::output::report::Report {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let mut text = std::fs::read_to_string(dir.join("highway-bicycle.ron")).unwrap();
        for (from, to) in [("laps: Some(1.0)", "laps: Some(0.1)")].iter().chain(edits) {
            assert!(text.contains(from), "{from}");
            text = text.replace(from, to);
        }
        let loaded = crate::scenario::parse(&text, "bicycle.ron", &dir).unwrap();
        let outcome = crate::runtime::stages::run_with_stack(&loaded, &crate::runtime::RunOptions::default()).unwrap();
        assert_eq!(outcome.ending, crate::runtime::Ending::Completed);
        outcome.report
    }

    #[test]
    fn a_bicycle_that_cannot_keep_up_is_replanned_from_its_state() {
        // At 1 m/s^2 the bicycle cannot follow the plan's start from standstill (the planner
        // ramps at 2.5 m/s^2). Stitching onto plans it no longer sits on, it fell 133 m behind
        // and then drove 7.5 s above the limit to catch up (seed 1); replanning from the
        // measured state past 0.5 m keeps it within 0.61 m of its plans and under the limit.
        let weak = ("max_accel_mps2: 3.0", "max_accel_mps2: 1.0");
        let replanned = short_bicycle_run(&[weak]);
        let tracking = replanned.tracking.unwrap();
        assert!(tracking.replans_off_plan > 0, "{tracking:?}");
        assert!(tracking.along_track_max_m < 0.7, "{tracking:?}");
        assert_eq!(replanned.speed_limit_exceeded_s, 0.0);
        assert_eq!(replanned.collisions, 0);
        let stitched = short_bicycle_run(&[weak, ("replan_error_m: 0.5", "replan_error_m: 10000.0")]);
        let tracking = stitched.tracking.unwrap();
        assert_eq!(tracking.replans_off_plan, 0);
        assert!(tracking.along_track_max_m > 3.0, "{tracking:?}");
        assert!(stitched.speed_limit_exceeded_s > 0.0);
    }

    #[test]
    fn only_a_bicycle_run_reports_tracking() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let highway = crate::world::World::new(&crate::scenario::load(&dir.join("highway.ron")).unwrap()).unwrap();
        assert!(highway.tracking_report().is_none());
        let report = short_bicycle_run(&[]);
        let tracking = report.tracking.unwrap();
        assert!(tracking.cross_track_max_m < 0.05 && tracking.ticks_without_plan == 0, "{tracking:?}");
        let json = serde_json::to_value(&report).unwrap();
        assert!(json["tracking"]["cross_track_p50_m"].is_number());
    }

    #[test]
    fn the_driver_brakes_without_a_plan_and_counts_requests_off_the_plan() {
        let motion = parse("motion: Bicycle()").unwrap();
        let mut driver = BicycleDriver::new(&motion, Pose2::new(0.0, 0.0, 0.0), 10.0).unwrap();
        driver.drive(None, Stamp::ZERO, 0.02);
        assert!(driver.centre_speed_mps() < 10.0);
        assert!((driver.centre_pose().x_m - 0.2).abs() < 0.01);
        let point = |x_m: f64| common::messages::TrajectoryPoint {
            stamp: Stamp::from_secs_f64(0.02),
            x_m,
            y_m: 0.0,
            heading_rad: 0.0,
            speed_mps: 10.0,
            accel_mps2: 0.0,
            curvature_1pm: 0.0,
        };
        let near = Trajectory { points: vec![point(0.3)], ..Trajectory::default() };
        driver.note_plan_request(Some(&near), Stamp::from_secs_f64(0.02));
        assert_eq!(driver.report().replans_off_plan, 0);
        let far = Trajectory { points: vec![point(1.0)], ..Trajectory::default() };
        driver.note_plan_request(Some(&far), Stamp::from_secs_f64(0.02));
        assert_eq!(driver.report().replans_off_plan, 1);
    }
}
