//! The ego as a kinematic bicycle driven by a path-tracking controller, the scenario's
//! `ego.motion: Bicycle(...)` option (the default, `FollowPoints`, puts the ego on the plan's
//! point for each tick as the Udacity simulator does; see [`crate::highway`]).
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

use crate::spec::EgoMotion;
use common::geometry::Pose2;
use common::histogram::LogHistogram;
use common::messages::Trajectory;
use common::time::{Duration, Stamp};
use serde::{Deserialize, Serialize};
use trajectory::tracking::{
    BicycleParams, BicycleState, PathTracker, TrackingInput, TrackingState, path_error, step_bicycle,
};

/// The tracking errors of a bicycle run, in `report.json` (left out of other runs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
        let Some(reference) = plan.point_at(next) else { return };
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
        let planned = plan.and_then(|plan| plan.sample_at(now));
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
