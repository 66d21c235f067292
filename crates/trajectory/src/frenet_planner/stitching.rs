//! Stitching: where a plan starts. The previous plan's Frenet state at `now` while the ego still
//! follows it (consecutive plans then share position, velocity and acceleration), else the ego's
//! own state, propagated to `now`; and the time left in the previous plan's lateral manoeuvre.
//!
//! Read next: `obstacles.rs` (what the plan must avoid).

use super::lane_table::nearest_lane;
use super::lateral::{DistancePath, LateralPath};
use super::lattice::LongitudinalPath;
use super::{FrenetPlanner, PlannerInput};
use crate::jmt::AxisState;
use common::frenet::{FrenetRoad, Lanes};
use common::messages::EgoState;
use common::time::Stamp;
use common::units::angle_diff;

/// A Frenet state: longitudinal and lateral position, velocity and acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct FrenetState {
    pub(super) s: AxisState,
    pub(super) d: AxisState,
}

impl FrenetState {
    pub(super) fn is_finite(&self) -> bool {
        [self.s.position, self.s.velocity, self.s.acceleration, self.d.position, self.d.velocity, self.d.acceleration]
            .iter()
            .all(|v| v.is_finite())
    }
}

/// The plan kept for stitching: the chosen motions from the plan's start.
#[derive(Debug, Clone, Copy)]
pub(super) struct Plan {
    pub(super) start: Stamp,
    pub(super) s: LongitudinalPath,
    pub(super) d: LateralPath,
}

impl Plan {
    pub(super) fn state(&self, t_s: f64) -> FrenetState {
        FrenetState { s: self.s.state(t_s), d: self.d.state(t_s, &self.s) }
    }

    /// How far the plan's own state at its start is from `start`, the state it replaces the
    /// previous plan at: the largest difference of either axis in position (m), velocity (m/s)
    /// and acceleration (m/s^2). The stitching invariant is that all three are (nearly) zero;
    /// see [`STITCH_TOLERANCE`].
    pub(super) fn start_mismatch(&self, start: FrenetState) -> (f64, f64, f64) {
        let own = self.state(0.0);
        let gap = |a: AxisState, b: AxisState| {
            ((a.position - b.position).abs(), (a.velocity - b.velocity).abs(), (a.acceleration - b.acceleration).abs())
        };
        let (s, d) = (gap(own.s, start.s), gap(own.d, start.d));
        (s.0.max(d.0), s.1.max(d.1), s.2.max(d.2))
    }
}

/// The stitching invariant's tolerance (position m, velocity m/s, acceleration m/s^2): a new
/// plan starts where the ego is, as fast and accelerating as it is. The velocity and
/// acceleration allow only the pull-out's "at rest sideways" bound; a step that size in one
/// 0.02 s tick is at most 2.5 + 0.5 m/s^3 of jerk.
pub(super) const STITCH_TOLERANCE: (f64, f64, f64) =
    (1e-6, super::lattice::PULL_OUT_REST_MPS + 1e-9, super::lattice::PULL_OUT_REST_MPS2 + 1e-9);

/// Whether a mismatch from [`Plan::start_mismatch`] is within [`STITCH_TOLERANCE`].
pub(super) fn within_stitch_tolerance(mismatch: (f64, f64, f64)) -> bool {
    mismatch.0 <= STITCH_TOLERANCE.0 && mismatch.1 <= STITCH_TOLERANCE.1 && mismatch.2 <= STITCH_TOLERANCE.2
}

impl FrenetPlanner {
    /// The previous plan's state at `now`, if the ego still follows it.
    ///
    /// Stitching joins the plans in position, velocity and acceleration at `now`, so the
    /// follower must switch to the new plan at `now`: a caller whose plan takes effect later
    /// (compute latency) passes that later time as `now`. Switching later than `now` leaves a
    /// seam of about `jerk change * latency^3 / 6` in position, which a 0.02 s finite difference
    /// turns into a jerk spike (seen as 10.2 m/s^3 with a 20 ms latency before the pipeline
    /// planned for the handover time).
    pub(super) fn stitch_state(&self, plan: &Plan, input: &PlannerInput<'_>) -> Option<FrenetState> {
        let t_s = (input.now - plan.start).as_secs_f64();
        if !(t_s >= 0.0 && t_s <= self.config.horizon_s) {
            return None;
        }
        let ego = input.ego;
        if ego.pose.is_finite() {
            let ego_t_s = (ego.stamp - plan.start).as_secs_f64();
            if ego_t_s >= 0.0 && ego_t_s <= self.config.horizon_s {
                let state = plan.state(ego_t_s);
                let planned = input.road.to_cartesian(state.s.position, state.d.position);
                if planned.distance(ego.pose.position()) > self.config.stitch_tolerance_m {
                    return None;
                }
            }
        }
        let state = plan.state(t_s);
        state.is_finite().then_some(state)
    }

    /// The ego's Frenet state, propagated to `now`.
    pub(super) fn ego_start_state(&self, input: &PlannerInput<'_>, reasons: &mut Vec<String>) -> Option<FrenetState> {
        let Some(mut state) = ego_frenet(input.ego, input.road) else {
            reasons.push("the ego state is not finite".into());
            return None;
        };
        let age_s = (input.now - input.ego.stamp).as_secs_f64();
        if age_s > self.config.max_ego_age_s {
            reasons.push(format!("the ego state is {age_s:.2} s old"));
        }
        if age_s > 0.0 {
            // Constant acceleration (not below standstill) up to the age limit.
            let dt = age_s.min(self.config.max_ego_age_s);
            let v_end = (state.s.velocity + state.s.acceleration * dt).max(0.0);
            state.s.position += 0.5 * (state.s.velocity + v_end) * dt;
            state.s.velocity = v_end;
            state.d.position += state.d.velocity * dt;
        }
        // Never start reversing, and cap what the vehicle could physically be doing.
        state.s.velocity = state.s.velocity.max(0.0);
        let accel_cap = self.config.max_accel_mps2;
        state.s.acceleration = state.s.acceleration.clamp(-accel_cap, accel_cap);
        state.d.acceleration = state.d.acceleration.clamp(-accel_cap, accel_cap);
        Some(state)
    }

    /// When stitched: the time left in the previous plan's lateral manoeuvre and its end lane.
    pub(super) fn lateral_commitment_at(&self, stitched: bool, now: Stamp, lanes: Lanes) -> Option<(f64, usize)> {
        match (stitched, self.previous) {
            (true, Some(previous)) => {
                let elapsed_s = (now - previous.start).as_secs_f64();
                let left_s = match previous.d {
                    LateralPath::Time(path) => path.duration_s() - elapsed_s,
                    LateralPath::Distance(path) => {
                        let s = previous.s.state(elapsed_s);
                        path.left_m(s.position) / s.velocity.max(1.0)
                    }
                };
                let end_d = previous.d.end_position();
                (left_s > 0.0).then(|| (left_s, nearest_lane(lanes, end_d)))
            }
            _ => None,
        }
    }

    /// When stitched, the previous plan's lateral move along the distance that is not done yet,
    /// shifted to the new plan's road coordinate (`start_s_m`, the previous plan's `s` at `now`
    /// wrapped onto the road).
    pub(super) fn distance_continuation_at(&self, stitched: bool, now: Stamp, start_s_m: f64) -> Option<DistancePath> {
        let previous = self.previous.filter(|_| stitched)?;
        let LateralPath::Distance(path) = previous.d else { return None };
        let s_m = previous.s.position((now - previous.start).as_secs_f64());
        (path.left_m(s_m) > 0.0).then(|| path.shifted(start_s_m - s_m))
    }
}

/// The ego's Frenet state: the message's own Frenet fields when they agree with its pose, else
/// derived from the pose, speed and acceleration.
fn ego_frenet(ego: &EgoState, road: &FrenetRoad) -> Option<FrenetState> {
    let given = FrenetState {
        s: AxisState::new(ego.s_m, ego.s_dot_mps, ego.s_ddot_mps2),
        d: AxisState::new(ego.d_m, ego.d_dot_mps, ego.d_ddot_mps2),
    };
    if !(ego.pose.is_finite() && ego.speed_mps.is_finite()) {
        return given.is_finite().then_some(given);
    }
    // A wrong hint (e.g. a message whose Frenet fields were never filled) can make the hinted
    // projection converge on another part of the road: keep whichever of the hinted and the
    // global projections is closer to the reference line.
    let global = road.to_frenet(ego.pose.position(), None)?;
    let hinted = ego.s_m.is_finite().then(|| road.to_frenet(ego.pose.position(), Some(ego.s_m))).flatten();
    let projected = match hinted {
        Some(hinted) if hinted.d_m.abs() <= global.d_m.abs() + 1e-6 => hinted,
        _ => global,
    };
    let frame = road.frame_at(projected.s_m);
    let factor = (frame.speed_scale * (1.0 + frame.curvature_1pm * projected.d_m)).max(0.1);
    if given.is_finite()
        && road.s_delta(projected.s_m, ego.s_m).abs() < 0.5
        && (projected.d_m - ego.d_m).abs() < 0.5
        && ((ego.s_dot_mps * factor).hypot(ego.d_dot_mps) - ego.speed_mps).abs() < 0.5_f64.max(0.05 * ego.speed_mps)
    {
        return Some(given);
    }
    let relative = angle_diff(ego.pose.heading_rad, frame.heading_rad);
    let (sin, cos) = relative.sin_cos();
    let accel = if ego.accel_mps2.is_finite() { ego.accel_mps2 } else { 0.0 };
    Some(FrenetState {
        s: AxisState::new(projected.s_m, ego.speed_mps * cos / factor, accel * cos / factor),
        d: AxisState::new(projected.d_m, -ego.speed_mps * sin, -accel * sin),
    })
}
