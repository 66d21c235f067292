//! The transition function's cost side: one successor's rough trajectory ([`super::rough`]) scored
//! by every cost function of [`crate::cost`], each term computed by its own helper here and summed
//! with the situation's weights into a [`CandidateCost`].

use super::explain::CandidateCost;
use super::frame::Frame;
use super::gap::{GapPlan, plan_gap};
use super::road::{goal_remaining_m, lane_mask, s_delta};
use super::rough::{EgoSample, Maneuver, Rough, build_rough};
use super::scene::Scene;
use super::states::side_of;
use crate::config::{CostParams, Weights};
use crate::cost::{self, CostTerms};
use common::messages::BehaviorState;

/// Builds the rough trajectory of one successor into `rough` and returns its cost breakdown.
pub(super) fn evaluate(
    frame: &Frame<'_>,
    scene: &Scene,
    rough: &mut Rough,
    state: BehaviorState,
    target_lane: usize,
    weights: &Weights,
) -> CandidateCost {
    let params = &frame.config.costs;
    let maneuver = Maneuver::new(frame, state, target_lane);
    let gap_plan = maneuver.is_prepare.then(|| plan_gap(frame, scene, target_lane));
    build_rough(frame, scene, rough, &maneuver, gap_plan.as_ref());

    let proximity = proximity_terms(frame, scene, rough, &maneuver);
    let (target_gap, min_target_gap) = match &gap_plan {
        Some(plan) => (plan.deficit, gap_plan_blocking(plan)),
        None => (proximity.target_gap, proximity.min_target_gap),
    };
    let ego_first = rough.samples[frame.per_step];
    let max_speed = rough.samples.iter().map(|s| s.speed_mps).fold(frame.ego.speed_mps, f64::max);
    let (intended_lane, final_lane) = (maneuver.intended_lane, maneuver.drive_lane);
    let lanes = frame.lanes;
    // A struct literal: a new term fails to compile here until it is computed.
    let terms = CostTerms {
        collision: proximity.collision,
        acceleration: cost::acceleration_cost(rough.brake_excess_mps2.max(0.0), params),
        buffer: proximity.buffer,
        time_to_collision: proximity.time_to_collision,
        traffic_speed: traffic_speed_term(frame, scene, ego_first, maneuver.drive_mask),
        target_gap,
        speed_limit: cost::speed_limit_cost(max_speed, frame.speed_limit_mps, params),
        off_road: if intended_lane < lanes.count && final_lane < lanes.count { 0.0 } else { 1.0 },
        jerk: jerk_term(frame, rough),
        lane_change: lane_change_term(params, &maneuver),
        reversal: reversal_term(frame, &maneuver),
        lane_speed: lane_speed_term(frame, scene, &maneuver),
        goal_distance: goal_distance_term(frame, &maneuver, ego_first.s_m),
    };
    for (_, value) in terms.named() {
        debug_assert!((0.0..=1.0).contains(&value));
    }
    let total = terms.weighted_sum(weights);
    CandidateCost {
        state,
        intended_lane,
        final_lane,
        target_speed_mps: decision_speed(rough, ego_first),
        terms,
        total,
        target_gap_m: min_target_gap.map(|(gap, _)| gap),
        target_gap_object: min_target_gap.map(|(_, id)| id),
    }
}

/// Speeding up, the decision names the speed aimed at (the trajectory planner ramps to it within
/// its own limits; the rough trajectory's first-step speed would hold it to the rough model's
/// acceleration, 0 to 22 m/s in 25 s); slowing down, the first step's speed.
fn decision_speed(rough: &Rough, ego_first: EgoSample) -> f64 {
    if rough.first_target_mps > ego_first.speed_mps && rough.first_target_mps.is_finite() {
        rough.first_target_mps
    } else {
        ego_first.speed_mps
    }
}

/// A prepare state's gap: its length and the vehicle that bounds it, when it is not acceptable.
fn gap_plan_blocking(plan: &GapPlan) -> Option<(f64, u32)> {
    plan.blocking.map(|id| (plan.length_m, id)).filter(|(gap, _)| gap.is_finite())
}

/// The terms priced by the gaps to other vehicles along the rough trajectory.
#[derive(Debug, Default)]
struct Proximity {
    collision: f64,
    buffer: f64,
    time_to_collision: f64,
    target_gap: f64,
    /// The smallest gap in the aimed-at lane while moving there, and its object.
    min_target_gap: Option<(f64, u32)>,
}

/// The collision, buffer and time-to-collision terms against every vehicle sharing a lane with the
/// ego at a sample, and a lane change's target-gap term against the vehicles of the lane it moves
/// into while it moves (with the smallest such gap and its object).
fn proximity_terms(frame: &Frame<'_>, scene: &Scene, rough: &Rough, maneuver: &Maneuver) -> Proximity {
    let config = frame.config;
    let params = &config.costs;
    let half_ego = 0.5 * config.ego_length_m;
    let headway = config.time_headway_s;
    let mut terms = Proximity::default();
    // Where the aimed-at lane matters: while moving for a change, after the prepare step for a prepare.
    let (gap_from_s, gap_to_s) =
        if maneuver.is_change { (0.0, maneuver.move_s) } else { (f64::INFINITY, f64::NEG_INFINITY) };
    let target_mask = lane_mask(maneuver.intended_lane);
    for (k, ego_sample) in rough.samples.iter().enumerate().skip(1) {
        let t = k as f64 * frame.dt_s;
        let in_gap_window = t >= gap_from_s - 1e-9 && t <= gap_to_s + 1e-9;
        for (track, info) in scene.tracks.iter().enumerate() {
            let sample = scene.sample(track, k);
            let shares = sample.lanes & ego_sample.lanes != 0;
            let in_target = in_gap_window && sample.lanes & target_mask != 0;
            if !shares && !in_target {
                continue;
            }
            let delta = s_delta(ego_sample.s_m, sample.s_m, frame.loop_length_m);
            let gap = delta.abs() - info.half_length_m - half_ego;
            let (desired, closing) = if delta > 0.0 {
                (frame.standstill_gap_m + headway * ego_sample.speed_mps, ego_sample.speed_mps - sample.speed_mps)
            } else {
                (frame.standstill_gap_m + headway * sample.speed_mps, sample.speed_mps - ego_sample.speed_mps)
            };
            if shares {
                if gap < 0.0 {
                    terms.collision = 1.0;
                }
                terms.buffer = terms.buffer.max(cost::gap_deficit(gap, params.buffer_fraction * desired));
                terms.time_to_collision = terms.time_to_collision.max(cost::ttc_cost(gap, closing, params));
            }
            if in_target {
                terms.target_gap = terms.target_gap.max(cost::gap_deficit(gap, params.buffer_fraction * desired));
                if terms.min_target_gap.is_none_or(|(g, _)| gap < g) {
                    terms.min_target_gap = Some((gap, info.id));
                }
            }
        }
    }
    terms
}

/// Traffic speed: closing on vehicles in the final lane near the ego at the end of the first step
/// (ahead: the ego faster; behind: the other faster).
fn traffic_speed_term(frame: &Frame<'_>, scene: &Scene, ego_first: EgoSample, drive_mask: u64) -> f64 {
    let params = &frame.config.costs;
    let k_first = frame.per_step;
    let mut closing: Option<f64> = None;
    for track in 0..scene.tracks.len() {
        let sample = scene.sample(track, k_first);
        let delta = s_delta(ego_first.s_m, sample.s_m, frame.loop_length_m);
        if sample.lanes & drive_mask != 0 && delta.abs() <= params.traffic_window_m {
            let closing_mps = if delta >= 0.0 {
                ego_first.speed_mps - sample.speed_mps
            } else {
                sample.speed_mps - ego_first.speed_mps
            };
            closing = Some(closing.map_or(closing_mps, |worst: f64| worst.max(closing_mps)));
        }
    }
    cost::traffic_speed_cost(closing, params)
}

/// The largest step-to-step jerk, the ego's current acceleration first.
fn jerk_term(frame: &Frame<'_>, rough: &Rough) -> f64 {
    let config = frame.config;
    let mut jerk = 0.0;
    let mut previous_accel = frame.ego.accel_mps2;
    for accel in &rough.accels {
        jerk = f64::max(jerk, cost::jerk_cost((accel - previous_accel) / config.step_s, &config.costs));
        previous_accel = *accel;
    }
    jerk
}

fn lane_change_term(params: &CostParams, maneuver: &Maneuver) -> f64 {
    if maneuver.is_change {
        params.lane_change_penalty
    } else if maneuver.is_prepare {
        params.prepare_penalty
    } else {
        0.0
    }
}

fn reversal_term(frame: &Frame<'_>, maneuver: &Maneuver) -> f64 {
    let params = &frame.config.costs;
    match (side_of(maneuver.state), frame.since_last_change) {
        (Some(side), Some((last_side, since))) if maneuver.intended_lane != frame.ego_lane || maneuver.is_change => {
            cost::reversal_cost(side != last_side, since, params)
        }
        // Commitment: turning back from a lane change under way is a reversal at time zero.
        (None, _) if frame.abandoning_change => cost::reversal_cost(true, 0.0, params),
        _ => 0.0,
    }
}

/// The lesson's lane-speed cost over the prospects of the intended and final lanes.
fn lane_speed_term(frame: &Frame<'_>, scene: &Scene, maneuver: &Maneuver) -> f64 {
    cost::lane_speed_cost(
        frame.reference_speed_mps,
        prospect_speed(frame, scene, maneuver.intended_lane),
        prospect_speed(frame, scene, maneuver.drive_lane),
    )
}

/// The speed of the slowest vehicle ahead in `lane` within `lane_speed_lookahead_m` (one
/// alongside counts), at most the reference speed.
fn lane_speed(frame: &Frame<'_>, scene: &Scene, lane: usize) -> f64 {
    let params = &frame.config.costs;
    let half_ego = 0.5 * frame.config.ego_length_m;
    let mask = lane_mask(lane);
    let mut speed_cap = frame.reference_speed_mps;
    for (track, info) in scene.tracks.iter().enumerate() {
        let sample = scene.sample(track, 0);
        if sample.lanes & mask == 0 {
            continue;
        }
        let delta = s_delta(frame.ego.s_m, sample.s_m, frame.loop_length_m);
        if delta >= -(info.half_length_m + half_ego) && delta <= params.lane_speed_lookahead_m {
            speed_cap = speed_cap.min(sample.speed_mps);
        }
    }
    speed_cap
}

/// A lane to the side also opens the lane beyond it (a second change, hence the discount).
fn prospect_speed(frame: &Frame<'_>, scene: &Scene, lane: usize) -> f64 {
    let beyond = match lane.cmp(&frame.ego_lane) {
        std::cmp::Ordering::Less => lane.checked_sub(1),
        std::cmp::Ordering::Greater => Some(lane + 1).filter(|beyond| *beyond < frame.lanes.count),
        std::cmp::Ordering::Equal => None,
    };
    let speed = lane_speed(frame, scene, lane);
    beyond.map_or(speed, |beyond| speed.max(frame.config.costs.next_lane_discount * lane_speed(frame, scene, beyond)))
}

/// The lesson's goal-distance cost from where the first step ends, `s_first_m`.
fn goal_distance_term(frame: &Frame<'_>, maneuver: &Maneuver, s_first_m: f64) -> f64 {
    let params = &frame.config.costs;
    let lanes = frame.lanes;
    let (intended_lane, final_lane) = (maneuver.intended_lane, maneuver.drive_lane);
    match frame.goal {
        Some(goal) => {
            let goal_d = lanes.center_d(goal.lane);
            let lateral = (goal_d - lanes.center_d(intended_lane)).abs() + (goal_d - lanes.center_d(final_lane)).abs();
            let lanes_left = goal.lane.abs_diff(final_lane) as f64;
            let remaining = goal_remaining_m(s_first_m, goal.s_m, frame.loop_length_m)
                - lanes_left * params.goal_lane_change_allowance_s * frame.reference_speed_mps;
            cost::goal_distance_cost(lateral, remaining, params)
        }
        None => 0.0,
    }
}
