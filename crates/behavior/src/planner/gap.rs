//! The gap a prepare state lines up with: the nearest acceptable gap in the target lane (ego
//! length plus the desired gaps both sides, now and at the horizon) within `gap_search_m`, and the
//! speed that moves the ego alongside it (the lesson's "match the speed of the gap"). When no gap
//! is acceptable, the least deficient one is named, with a vehicle that bounds it.

use super::frame::Frame;
use super::road::{lane_mask, s_delta};
use super::scene::{Scene, follower, leader};
use crate::config::PlannerConfig;
use crate::cost;

/// The gap a prepare state lines up with in the target lane.
#[derive(Debug, Clone, Copy)]
pub(super) struct GapPlan {
    /// Speed that moves the ego towards the gap (and matches it once there), m/s.
    pub(super) speed_mps: f64,
    /// 0 when an acceptable gap is within reach, else 1 - length / needed of the best one.
    pub(super) deficit: f64,
    /// Length of the chosen gap (bumper to bumper between its vehicles), metres.
    pub(super) length_m: f64,
    /// A vehicle bounding the chosen gap when it is not acceptable.
    pub(super) blocking: Option<u32>,
}

#[derive(Debug, Clone, Copy)]
struct LaneVehicle {
    id: u32,
    rel_now_m: f64,
    rel_end_m: f64,
    half_length_m: f64,
    speed_mps: f64,
}

/// What is fixed while the gaps of one lane are compared.
struct GapContext<'a> {
    config: &'a PlannerConfig,
    half_ego: f64,
    reach: f64,
    g0: f64,
    h: f64,
    v_ref: f64,
    /// Line up at most half the traffic-speed tolerance away from the gap's speed.
    tolerance: f64,
    /// The own lane's leader's speed, at most the reference speed.
    speed_cap: f64,
    own_leader: Option<(f64, f64, u32)>,
    own_follower: Option<(f64, f64, u32)>,
}

/// One gap between two neighbouring vehicles of the lane (either may be missing).
enum GapOption {
    /// Acceptable: the time to line up with it and the speed that does.
    Acceptable { time_s: f64, speed_mps: f64 },
    /// Too short.
    Short(GapPlan),
}

/// Picks the nearest acceptable gap in `lane` (ego length plus the desired gaps both sides, now
/// and at the horizon) within `gap_search_m`, and the speed that lines the ego up with it.
pub(super) fn plan_gap(frame: &Frame<'_>, scene: &Scene, lane: usize) -> GapPlan {
    let context = gap_context(frame, scene);
    let vehicles = lane_vehicles(frame, scene, lane);
    let mut best_ok: Option<(f64, f64)> = None; // (time to reach, speed)
    let mut best_bad: Option<GapPlan> = None;
    for i in 0..=vehicles.len() {
        let rear = i.checked_sub(1).map(|j| vehicles[j]);
        let front = vehicles.get(i).copied();
        match consider_gap(&context, rear, front) {
            Some(GapOption::Acceptable { time_s, speed_mps }) if best_ok.is_none_or(|(t, _)| time_s < t) => {
                best_ok = Some((time_s, speed_mps));
            }
            Some(GapOption::Short(plan)) if best_bad.is_none_or(|b| plan.deficit < b.deficit) => {
                best_bad = Some(plan);
            }
            _ => {}
        }
    }
    match (best_ok, best_bad) {
        (Some((_, speed_mps)), _) => GapPlan { speed_mps, deficit: 0.0, length_m: f64::INFINITY, blocking: None },
        (None, Some(bad)) => bad,
        (None, None) => GapPlan { speed_mps: frame.ego.speed_mps, deficit: 1.0, length_m: 0.0, blocking: None },
    }
}

fn gap_context<'a>(frame: &Frame<'a>, scene: &Scene) -> GapContext<'a> {
    let config = frame.config;
    // The ego cannot pass its own lane's leader: gaps ahead are reachable only as far as the
    // leader lets it get (now, plus what the leader gains on the gap while preparing).
    let own_leader = leader(frame, scene, lane_mask(frame.ego_lane), 0, frame.ego.s_m);
    let own_follower = follower(frame, scene, lane_mask(frame.ego_lane), 0, frame.ego.s_m);
    let v_ref = frame.reference_speed_mps;
    GapContext {
        config,
        half_ego: 0.5 * config.ego_length_m,
        reach: config.gap_search_m,
        g0: frame.standstill_gap_m,
        h: config.time_headway_s,
        v_ref,
        tolerance: 0.5 * config.costs.traffic_speed_tolerance_mps.max(0.2),
        speed_cap: own_leader.map_or(v_ref, |(_, leader_speed, _)| leader_speed.min(v_ref)),
        own_leader,
        own_follower,
    }
}

/// The vehicles of `lane` near enough to bound a gap within reach, sorted along the road.
fn lane_vehicles(frame: &Frame<'_>, scene: &Scene, lane: usize) -> Vec<LaneVehicle> {
    let config = frame.config;
    let mask = lane_mask(lane);
    let last = scene.per_track.saturating_sub(1);
    let reach = config.gap_search_m;
    let horizon = last as f64 * frame.dt_s;
    let mut vehicles: Vec<LaneVehicle> = Vec::new();
    for (track, info) in scene.tracks.iter().enumerate() {
        let now = scene.sample(track, 0);
        if now.lanes & mask == 0 {
            continue;
        }
        let rel_now_m = s_delta(frame.ego.s_m, now.s_m, frame.loop_length_m);
        if rel_now_m.abs() > reach + 2.0 * (config.standstill_gap_m + info.half_length_m) + 100.0 {
            continue;
        }
        let end = scene.sample(track, last);
        // Relative to where the ego would be at the horizon at its current speed.
        let rel_end_m = s_delta(frame.ego.s_m + frame.ego.speed_mps * horizon, end.s_m, frame.loop_length_m)
            + frame.ego.speed_mps * horizon;
        vehicles.push(LaneVehicle {
            id: info.id,
            rel_now_m,
            rel_end_m,
            half_length_m: info.half_length_m,
            speed_mps: now.speed_mps,
        });
    }
    vehicles.sort_by(|a, b| a.rel_now_m.total_cmp(&b.rel_now_m));
    vehicles
}

/// The gap between `rear` and `front`; `None` when it is out of reach (beyond `gap_search_m`, or
/// past the own lane's leader or follower).
fn consider_gap(c: &GapContext<'_>, rear: Option<LaneVehicle>, front: Option<LaneVehicle>) -> Option<GapOption> {
    let config = c.config;
    let gap_speed = match (rear, front) {
        (Some(r), _) => r.speed_mps,
        (None, Some(f)) => f.speed_mps.min(c.v_ref),
        (None, None) => c.v_ref,
    };
    let desired_rear = rear.map_or(0.0, |r| c.g0 + c.h * r.speed_mps);
    let desired_front = c.g0 + c.h * gap_speed;
    let low = rear.map_or(f64::NEG_INFINITY, |r| r.rel_now_m + r.half_length_m + c.half_ego + desired_rear);
    let high = front.map_or(f64::INFINITY, |f| f.rel_now_m - f.half_length_m - c.half_ego - desired_front);
    let length = gap_length(rear, front);
    let needed = config.ego_length_m + desired_rear + if front.is_some() { desired_front } else { 0.0 };
    // Aim at the middle of the gap (a car length inside an open-ended one).
    let displacement = match (low.is_finite(), high.is_finite()) {
        (true, true) => 0.5 * (low + high),
        (true, false) => (low + config.ego_length_m).max(0.0),
        (false, true) => (high - config.ego_length_m).min(0.0),
        (false, false) => 0.0,
    };
    if displacement.abs() > c.reach || !within_own_lane(c, displacement, gap_speed) {
        return None;
    }
    let speed = if front.is_none() && displacement <= 0.0 && low <= 0.0 {
        c.v_ref.max(gap_speed)
    } else {
        gap_speed + (displacement / config.gap_approach_time_s).clamp(-c.tolerance, c.tolerance)
    }
    .clamp(0.0, c.v_ref.max(0.0));
    if length >= needed && low <= high {
        // Time to line up: ahead as fast as the own lane allows, behind by slowing down.
        let closing_mps =
            if displacement > 0.0 { (c.speed_cap - gap_speed).min(c.tolerance) } else { gap_speed.min(c.tolerance) };
        let time_s = if displacement == 0.0 { 0.0 } else { displacement.abs() / closing_mps.max(0.1) };
        Some(GapOption::Acceptable { time_s, speed_mps: speed })
    } else {
        let deficit = cost::gap_deficit(length, config.costs.buffer_fraction * needed);
        let blocking = rear.or(front).map(|v| v.id);
        Some(GapOption::Short(GapPlan { speed_mps: speed, deficit, length_m: length, blocking }))
    }
}

/// Bumper-to-bumper length of the gap, the shorter of now and at the horizon (open-ended: infinite).
fn gap_length(rear: Option<LaneVehicle>, front: Option<LaneVehicle>) -> f64 {
    let length_now = match (rear, front) {
        (Some(r), Some(f)) => (f.rel_now_m - f.half_length_m) - (r.rel_now_m + r.half_length_m),
        _ => f64::INFINITY,
    };
    let length_end = match (rear, front) {
        (Some(r), Some(f)) => (f.rel_end_m - f.half_length_m) - (r.rel_end_m + r.half_length_m),
        _ => f64::INFINITY,
    };
    length_now.min(length_end)
}

/// Whether moving `displacement` metres along the own lane stays behind its leader (ahead) or in
/// front of its follower (behind), counting what each gains on the gap while preparing.
fn within_own_lane(c: &GapContext<'_>, displacement: f64, gap_speed: f64) -> bool {
    let max_prepare_s = c.config.max_prepare_s;
    if let Some((leader_gap, leader_speed, _)) = c.own_leader
        && displacement > 0.0
    {
        let room = leader_gap - (c.g0 + c.h * leader_speed) + (leader_speed - gap_speed).max(0.0) * max_prepare_s;
        if displacement > room {
            return false;
        }
    }
    if let Some((follower_gap, follower_speed, _)) = c.own_follower
        && displacement < 0.0
    {
        let room = follower_gap - (c.g0 + c.h * follower_speed) + (gap_speed - follower_speed).max(0.0) * max_prepare_s;
        if -displacement > room {
            return false;
        }
    }
    true
}
