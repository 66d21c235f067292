//! The rough trajectory of one successor state: kinematic, constant acceleration over each
//! `step_s` up to `horizon_s`, sampled every `check_dt_s`, with the lanes the ego occupies at each
//! sample.
//!
//! Its speed follows the lesson's leader logic: as fast as the reference speed allows while the
//! gap to the leader of every lane it occupies ends the step at the desired gap (standstill +
//! headway * speed) and can still be braked to the leader's speed ([`allowed_speed`]); it does not
//! brake into a closing follower harder than the leader makes necessary ([`follower_floor`]). Keep
//! lane drives in the ego's lane; a prepare state stays in it too but may go slower to line up
//! with its gap (`gap.rs`); a lane change occupies both lanes for the whole move
//! (`lane_change_duration_s` per lane width), then the target lane.

use super::frame::Frame;
use super::gap::GapPlan;
use super::road::{footprint_mask, lane_mask};
use super::scene::{Scene, follower, leader};
use super::states::{is_change, is_prepare};
use common::messages::{BehaviorState, FollowTarget};

#[derive(Debug, Clone, Copy, Default)]
pub(super) struct EgoSample {
    pub(super) s_m: f64,
    pub(super) speed_mps: f64,
    pub(super) lanes: u64,
}

/// A rough trajectory for one successor.
#[derive(Debug, Default)]
pub(super) struct Rough {
    pub(super) samples: Vec<EgoSample>,
    pub(super) accels: Vec<f64>,
    pub(super) brake_excess_mps2: f64,
    pub(super) follow: Option<FollowTarget>,
    /// The speed the first step aims at before the acceleration bound, m/s.
    pub(super) first_target_mps: f64,
}

/// The lateral plan of one successor: which lanes it aims at, drives in and occupies when.
pub(super) struct Maneuver {
    pub(super) state: BehaviorState,
    pub(super) is_prepare: bool,
    pub(super) is_change: bool,
    /// The lane the maneuver aims at.
    pub(super) intended_lane: usize,
    /// The lane the ego drives in: its own for keep lane and prepare, the target for a change
    /// (the lane the rough trajectory ends in).
    pub(super) drive_lane: usize,
    pub(super) start_mask: u64,
    pub(super) drive_mask: u64,
    /// Time the lateral move takes, seconds (0 when already in the drive lane's centre).
    pub(super) move_s: f64,
}

/// A leader slower than this stands, m/s.
const STANDING_MPS: f64 = 0.5;

impl Maneuver {
    pub(super) fn new(frame: &Frame<'_>, state: BehaviorState, target_lane: usize) -> Self {
        let config = frame.config;
        let lanes = frame.lanes;
        let half_width = 0.5 * config.ego_width_m;
        let start_mask = footprint_mask(frame.ego.d_m, half_width, lanes) | lane_mask(frame.ego_lane);
        let is_change = is_change(state);
        let drive_lane = if is_change { target_lane } else { frame.ego_lane };
        let move_s = (lanes.center_d(drive_lane) - frame.ego.d_m).abs() / lanes.width_m * config.lane_change_duration_s;
        Self {
            state,
            is_prepare: is_prepare(state),
            is_change,
            intended_lane: target_lane,
            drive_lane,
            start_mask,
            drive_mask: lane_mask(drive_lane),
            move_s,
        }
    }

    /// The lanes occupied at time `t` (both while moving, then the drive lane).
    pub(super) fn occupancy(&self, t: f64) -> u64 {
        if t <= self.move_s + 1e-9 { self.start_mask | self.drive_mask } else { self.drive_mask }
    }
}

/// The speed one step aims at, and why.
struct StepTarget {
    /// What the step aims at after every rule.
    target_mps: f64,
    /// What the leader rule alone allows (the bound of feasibility).
    leader_target_mps: f64,
    /// The leader that binds (gap, id); the drive lane's leader on the first step.
    binding: Option<(f64, u32)>,
}

/// Builds the rough trajectory of `maneuver` into `rough`.
pub(super) fn build_rough(
    frame: &Frame<'_>,
    scene: &Scene,
    rough: &mut Rough,
    maneuver: &Maneuver,
    gap_plan: Option<&GapPlan>,
) {
    let config = frame.config;
    rough.samples.clear();
    rough.accels.clear();
    rough.brake_excess_mps2 = 0.0;
    rough.follow = None;
    let mut s_m = frame.ego.s_m;
    let mut speed = frame.ego.speed_mps;
    rough.samples.push(EgoSample { s_m, speed_mps: speed, lanes: maneuver.start_mask | maneuver.drive_mask });
    for step in 0..frame.steps {
        let k0 = step * frame.per_step;
        let t0 = k0 as f64 * frame.dt_s;
        let target = step_target(frame, scene, maneuver, gap_plan, (step, k0, t0), s_m, speed);
        let accel = step_accel(frame, rough, &target, speed);
        if step == 0 {
            let aim = if maneuver.is_change { change_aim(frame, scene, maneuver, k0, s_m, target) } else { target };
            rough.first_target_mps = aim.target_mps;
            let end_speed = speed + accel * config.step_s;
            rough.follow = aim.binding.map(|(_, id)| FollowTarget {
                object_id: id,
                gap_m: frame.standstill_gap_m + config.time_headway_s * end_speed,
            });
        }
        rough.accels.push(accel);
        for i in 1..=frame.per_step {
            let t = i as f64 * frame.dt_s;
            let s = s_m + speed * t + 0.5 * accel * t * t;
            let v = speed + accel * t;
            rough.samples.push(EgoSample { s_m: s, speed_mps: v, lanes: maneuver.occupancy(t0 + t) });
        }
        s_m += speed * config.step_s + 0.5 * accel * config.step_s * config.step_s;
        speed = (speed + accel * config.step_s).max(0.0);
    }
}

/// The speed a step starting at `(step, k0, t0)`, `s_m`, `speed` aims at.
fn step_target(
    frame: &Frame<'_>,
    scene: &Scene,
    maneuver: &Maneuver,
    gap_plan: Option<&GapPlan>,
    (step, k0, t0): (usize, usize, f64),
    s_m: f64,
    speed: f64,
) -> StepTarget {
    let mask = maneuver.occupancy(t0);
    let mut target = frame.reference_speed_mps;
    let mut binding: Option<(f64, u32)> = None;
    if let Some((gap, leader_speed, id)) = leader(frame, scene, mask, k0, s_m) {
        let allowed = allowed_speed(frame, gap, leader_speed, speed);
        if allowed < target {
            target = allowed;
            binding = Some((gap, id));
        }
        if step == 0 && binding.is_none() && mask == maneuver.drive_mask {
            binding = Some((f64::INFINITY, id));
        }
    }
    // The leader rule bounds what is feasible; a prepare state may choose to go slower to
    // line up with its gap, which is a choice and not a feasibility problem.
    let leader_target = target;
    if let Some(plan) = gap_plan {
        target = target.min(plan.speed_mps);
    }
    let target = follower_rule(frame, scene, mask, k0, s_m, speed, target);
    StepTarget { target_mps: target, leader_target_mps: leader_target, binding }
}

/// What a change's decision hands the planner when its first step's leader stands in the lane
/// it leaves: not that car's time gap for the whole move (which slowed the change down beside
/// it until the target lane's traffic closed in from behind: stopped-vehicle seeds 5082, 9 and
/// 36), only the speed from which braking at `max_decel_mps2` still stops the standstill gap
/// short of it (a change given up comes back to a lane it can stop in); the drive lane's
/// leader binds as usual. The rough trajectory, which prices the change, is not changed.
fn change_aim(
    frame: &Frame<'_>,
    scene: &Scene,
    maneuver: &Maneuver,
    k0: usize,
    s_m: f64,
    target: StepTarget,
) -> StepTarget {
    let leaving_mask = maneuver.start_mask & !maneuver.drive_mask;
    let Some((gap, leader_speed, id)) =
        (leaving_mask != 0).then(|| leader(frame, scene, leaving_mask, k0, s_m)).flatten()
    else {
        return target;
    };
    if leader_speed >= STANDING_MPS || target.binding.is_none_or(|(_, binding)| binding != id) {
        return target;
    }
    let mut aim = frame.reference_speed_mps;
    let mut binding = None;
    if let Some((drive_gap, drive_speed, drive_id)) = leader(frame, scene, maneuver.drive_mask, k0, s_m) {
        let allowed = allowed_speed(frame, drive_gap, drive_speed, frame.ego.speed_mps);
        if allowed < aim {
            aim = allowed;
            binding = Some((drive_gap, drive_id));
        }
    }
    let stoppable_mps = (2.0 * frame.config.max_decel_mps2 * (gap - frame.standstill_gap_m).max(0.0)).sqrt();
    if stoppable_mps < aim {
        aim = stoppable_mps;
        binding = Some((gap, id));
    }
    StepTarget { target_mps: aim.max(target.target_mps), leader_target_mps: target.leader_target_mps, binding }
}

/// Do not brake into a closing follower harder than the leader makes necessary: the least speed
/// that keeps half the standstill gap behind, capped by the speed that keeps half of it in front.
fn follower_rule(frame: &Frame<'_>, scene: &Scene, mask: u64, k0: usize, s_m: f64, speed: f64, target: f64) -> f64 {
    let step_s = frame.config.step_s;
    let margin = 0.5 * frame.standstill_gap_m;
    let mut target = target;
    if let Some((rear_gap, rear_speed, _)) = follower(frame, scene, mask, k0, s_m) {
        let rear_floor = follower_floor(frame, rear_gap, rear_speed, speed, margin);
        let front_ceiling = leader(frame, scene, mask, k0, s_m)
            .map_or(f64::INFINITY, |(gap, v_l, _)| 2.0 * (gap + v_l * step_s - margin) / step_s - speed);
        if rear_floor > target {
            target = rear_floor.min(front_ceiling).max(target);
        }
    }
    target
}

/// The step's acceleration towards its target within the car's limits (never below standstill);
/// records braking the leader demands beyond `max_decel_mps2`.
fn step_accel(frame: &Frame<'_>, rough: &mut Rough, target: &StepTarget, speed: f64) -> f64 {
    let config = frame.config;
    let demanded = (target.target_mps - speed) / config.step_s;
    let mut accel = demanded.clamp(-config.max_decel_mps2, config.max_accel_mps2);
    let leader_demand = (target.leader_target_mps - speed) / config.step_s;
    rough.brake_excess_mps2 = rough.brake_excess_mps2.max(-leader_demand - config.max_decel_mps2);
    if speed + accel * config.step_s < 0.0 {
        accel = -speed / config.step_s;
    }
    accel
}

/// The least speed at the end of a step that keeps `margin` to a closing follower (assumed to
/// keep its speed) and leaves room to accelerate back to its speed at `max_accel_mps2`.
fn follower_floor(frame: &Frame<'_>, rear_gap_m: f64, rear_speed_mps: f64, speed_mps: f64, margin_m: f64) -> f64 {
    let step = frame.config.step_s;
    let accel = frame.config.max_accel_mps2;
    // f(x) = gap + (v + x) T / 2 - v_f T - margin - (v_f - x)^2 / (2 a) >= 0, with y = v_f - x >= 0:
    // y^2 + a T y - 2 a D = 0, D = gap + v T / 2 - v_f T / 2 - margin (= f(v_f)).
    let d = rear_gap_m + 0.5 * speed_mps * step - 0.5 * rear_speed_mps * step - margin_m;
    if d < 0.0 {
        // Even matching the follower's speed is too slow: the one-step bound.
        return 2.0 * (margin_m + rear_speed_mps * step - rear_gap_m) / step - speed_mps;
    }
    let y = 0.5 * (-accel * step + (accel * accel * step * step + 8.0 * accel * d).sqrt());
    rear_speed_mps - y
}

/// The speed the leader rule allows at the end of a step: the gap after `step_s` is at least the
/// desired gap (standstill + headway * speed), and, when faster than the leader, what is left
/// beyond it suffices to brake to the leader's speed at `max_decel_mps2`. The leader is assumed to
/// keep its speed.
fn allowed_speed(frame: &Frame<'_>, gap_m: f64, leader_speed_mps: f64, speed_mps: f64) -> f64 {
    let step = frame.config.step_s;
    let slope = 0.5 * step + frame.config.time_headway_s;
    let slack = gap_m + leader_speed_mps * step - 0.5 * speed_mps * step - frame.standstill_gap_m;
    let one_step = slack / slope;
    if one_step <= leader_speed_mps {
        return one_step;
    }
    // slack - slope x - (x - v_l)^2 / (2 b) >= 0: the larger root of the quadratic in x.
    let brake = frame.config.max_decel_mps2;
    let a = -0.5 / brake;
    let b = leader_speed_mps / brake - slope;
    let c = slack - leader_speed_mps * leader_speed_mps * 0.5 / brake;
    let discriminant = b * b - 4.0 * a * c;
    if discriminant < 0.0 {
        return leader_speed_mps;
    }
    let root = (-b - discriminant.sqrt()) / (2.0 * a);
    one_step.min(root.max(leader_speed_mps))
}
