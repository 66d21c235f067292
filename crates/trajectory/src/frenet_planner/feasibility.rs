//! Feasibility: the Frenet-domain pre-check of a polynomial, and the checks of a candidate
//! sampled in Cartesian coordinates: speed, total acceleration, jerk and curvature by finite
//! differences ([`MeasuredLimits`]), no reversing, and the obstacles (oriented boxes and the
//! headway gap).
//!
//! Read next: `fallback.rs` (how failures are ranked).

use super::FrenetPlanner;
use super::config::FrenetPlannerConfig;
use super::fallback::Failure;
use super::lateral::LateralPath;
use super::lattice::LongitudinalPath;
use super::obstacles::{ObjectSample, Track};
use crate::jmt::Polynomial;
use common::frenet::FrenetRoad;
use common::geometry::{OrientedBox, Vec2};
use common::messages::Trajectory;
use serde::{Deserialize, Serialize};

/// Kinematic figures of a sampled path, by finite differences over the sample spacing.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MeasuredLimits {
    /// Largest `|p(k+1) - p(k)| / dt`, m/s.
    pub max_speed_mps: f64,
    /// Largest `|p(k+1) - 2 p(k) + p(k-1)| / dt^2`, m/s^2.
    pub max_accel_mps2: f64,
    /// Largest |third difference| / dt^3, m/s^3.
    pub max_jerk_mps3: f64,
    /// Largest |v x a| / |v|^3 where the (central) speed exceeds 0.5 m/s, 1/m.
    pub max_curvature_1pm: f64,
}

impl MeasuredLimits {
    /// Measures a path sampled every `dt_s` (fewer than 2/3/4 points leave speed/accel/jerk at 0).
    /// Non-finite positions give infinite figures.
    #[must_use]
    pub fn measure(positions: &[Vec2], dt_s: f64) -> Self {
        // Maxima of squared magnitudes, one square root each at the end.
        let inv = 1.0 / dt_s;
        let (mut speed2, mut accel2, mut jerk2, mut curvature2) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
        let mut non_finite = false;
        for w in positions.windows(2) {
            let v2 = (w[1] - w[0]).length_squared();
            non_finite |= v2.is_nan();
            speed2 = speed2.max(v2);
        }
        for w in positions.windows(3) {
            let accel = w[2] - 2.0 * w[1] + w[0];
            accel2 = accel2.max(accel.length_squared());
            let velocity = (w[2] - w[0]) * 0.5;
            let v2 = velocity.length_squared();
            // |v x a| / |v|^3 with both in per-step units; speed above 0.5 m/s.
            if v2 * inv * inv > 0.25 {
                let cross = velocity.perp_dot(accel);
                curvature2 = curvature2.max(cross * cross / (v2 * v2 * v2));
            }
        }
        for w in positions.windows(4) {
            jerk2 = jerk2.max((w[3] - 3.0 * w[2] + 3.0 * w[1] - w[0]).length_squared());
        }
        if non_finite {
            return Self {
                max_speed_mps: f64::INFINITY,
                max_accel_mps2: f64::INFINITY,
                max_jerk_mps3: f64::INFINITY,
                max_curvature_1pm: f64::INFINITY,
            };
        }
        Self {
            max_speed_mps: speed2.sqrt() * inv,
            max_accel_mps2: accel2.sqrt() * inv * inv,
            max_jerk_mps3: jerk2.sqrt() * inv * inv * inv,
            max_curvature_1pm: curvature2.sqrt(),
        }
    }

    /// Measures a trajectory's points (spacing taken from the first two stamps).
    #[must_use]
    pub fn of_trajectory(trajectory: &Trajectory) -> Self {
        let positions: Vec<Vec2> = trajectory.points.iter().map(|p| Vec2::new(p.x_m, p.y_m)).collect();
        let dt_s = match trajectory.points.as_slice() {
            [first, second, ..] => (second.stamp - first.stamp).as_secs_f64(),
            _ => return Self::default(),
        };
        if !(dt_s > 0.0) {
            return Self { max_speed_mps: f64::INFINITY, ..Self::default() };
        }
        Self::measure(&positions, dt_s)
    }
}

fn nan_to_inf(value: f64) -> f64 {
    if value.is_nan() { f64::INFINITY } else { value }
}

/// Per-cycle context shared by the checks.
pub(super) struct Context<'a> {
    pub(super) road: &'a FrenetRoad,
    pub(super) start_lane: usize,
    /// The decision's lane.
    pub(super) target_lane: usize,
}

/// The Frenet-domain pre-check: a polynomial whose own acceleration or jerk (sampled every
/// 0.2 s up to its duration or the horizon) exceeds 1.1 x the checked limits cannot meet them in
/// Cartesian coordinates (the road's speed factor is within a few per cent of 1), nor can a
/// longitudinal one that reverses or whose `s_dot` exceeds `max_velocity` (the speed limit over the
/// smallest speed factor of the stretch).
pub(super) fn within_frenet_limits(
    polynomial: &Polynomial,
    config: &FrenetPlannerConfig,
    longitudinal: bool,
    max_velocity: f64,
) -> bool {
    let accel_limit = 1.1 * config.limit_safety_factor * config.max_accel_mps2;
    let jerk_limit = 1.1 * config.limit_safety_factor * config.max_jerk_mps3;
    let end = polynomial.duration_s.min(config.horizon_s);
    let samples = (end / 0.2).ceil().max(1.0) as usize;
    (0..=samples).all(|i| {
        let t = end * i as f64 / samples as f64;
        polynomial.acceleration(t).abs() <= accel_limit
            && polynomial.jerk(t).abs() <= jerk_limit
            && (!longitudinal || (polynomial.velocity(t) >= -0.1 && polynomial.velocity(t) <= max_velocity))
    })
}

/// Below this speed a path's heading is undefined and kept from the last step, m/s.
const HEADING_SPEED_MPS: f64 = 0.1;
/// The travel a heading change is always granted per step, metres (so that creeping turns are
/// not refused for their centimetres).
const HEADING_SLACK_M: f64 = 0.05;

/// The turn rate of the path's heading relative to the road, per metre travelled (at least
/// [`HEADING_SLACK_M`] per step), from the Frenet velocities; the heading starts along the road
/// when the path starts at rest. The Cartesian curvature is only measured above 0.5 m/s, and a
/// sideways move is a straight line: without this a pull-out paired with a stop moved the car
/// sideways at a standstill, and a lane change paired with a stop came to rest still moving
/// sideways (stopped-vehicle seeds 9 and 90 then crept into a gap no pull-out fits).
fn heading_turn_rate_1pm(s: &LongitudinalPath, d: &LateralPath, steps: usize, dt_s: f64) -> f64 {
    let heading_at = |t: f64, last: f64| {
        let (s_dot, d_dot) = (s.velocity(t), d.velocity(t, s));
        if s_dot.hypot(d_dot) > HEADING_SPEED_MPS { d_dot.atan2(s_dot) } else { last }
    };
    let mut heading = heading_at(0.0, 0.0);
    let mut worst = 0.0_f64;
    for k in 1..=steps {
        let (t0, t1) = ((k - 1) as f64 * dt_s, k as f64 * dt_s);
        let next = heading_at(t1, heading);
        let travel_m = (s.position(t1) - s.position(t0)).hypot(d.position(t1, s) - d.position(t0, s));
        worst = worst.max((next - heading).abs() / travel_m.max(HEADING_SLACK_M));
        heading = next;
    }
    worst
}

impl FrenetPlanner {
    /// Samples a candidate at every step from -dt to horizon + dt into the scratch buffers.
    pub(super) fn sample_candidate(&mut self, road: &FrenetRoad, s: &LongitudinalPath, d: &LateralPath) {
        self.positions.clear();
        self.frenet.clear();
        let dt = self.config.dt_s;
        for k in 0..self.steps + 3 {
            let t = (k as f64 - 1.0) * dt;
            let s_m = s.position(t);
            let d_m = d.position(t, s);
            self.frenet.push((s_m, d_m));
            self.positions.push(self.lane_table.point(road, s_m, d_m));
        }
    }

    /// Checks one pair; `None` when it passes.
    pub(super) fn check(&mut self, context: &Context<'_>, index: usize) -> Option<Failure> {
        let pair = self.pairs[index];
        let s = self.longitudinal[pair.longitudinal as usize].path;
        let d = self.lateral[pair.lateral as usize].path;
        self.sample_candidate(context.road, &s, &d);
        let config = &self.config;
        let dt = config.dt_s;
        // No reversing (checked on the polynomial: the Cartesian speed has no sign).
        let mut reverse = false;
        for k in 0..=self.steps {
            if s.velocity(k as f64 * dt) < -0.1 {
                reverse = true;
                break;
            }
        }
        let measured = MeasuredLimits::measure(&self.positions, dt);
        // The samples start at -dt: the speed at the start is the central difference around 0.
        let start_speed_mps = match self.positions.as_slice() {
            [before, _, after, ..] => (*after - *before).length() / (2.0 * dt),
            _ => 0.0,
        };
        let speed_ceiling_mps = (config.speed_limit_mps - config.speed_tracking_margin_mps)
            .max(start_speed_mps.min(config.speed_limit_mps));
        let ratios = [
            measured.max_speed_mps / speed_ceiling_mps,
            measured.max_accel_mps2 / (config.limit_safety_factor * config.max_accel_mps2),
            measured.max_jerk_mps3 / (config.limit_safety_factor * config.max_jerk_mps3),
            measured.max_curvature_1pm / config.max_curvature_1pm,
            heading_turn_rate_1pm(&s, &d, self.steps, dt) / config.max_curvature_1pm,
        ];
        let excess = ratios.iter().fold(if reverse { 1.0_f64 } else { 0.0 }, |worst, r| worst.max(r - 1.0));
        let excess = nan_to_inf(excess).max(0.0);
        // The lane the candidate ends in (an offset around the target lane may end in the next
        // one: passing a standing vehicle without changing lanes).
        let planned_lane = self.lateral[pair.lateral as usize].lane;
        let end_lane =
            self.frenet.get(self.steps + 1).map_or(planned_lane, |&(_, d_m)| context.road.lanes().nearest_lane(d_m));
        let along_distance = matches!(d, LateralPath::Distance(_));
        match self.collision(context, end_lane, along_distance) {
            Some(Failure::Headway { step, object_id, deficit_m_s, closest_m, .. }) => {
                Some(Failure::Headway { step, object_id, deficit_m_s, closest_m, excess })
            }
            Some(Failure::Collision { step, object_id, .. }) => Some(Failure::Collision { step, object_id, excess }),
            Some(limits @ Failure::Limits { .. }) => Some(limits),
            None => (excess > 0.0).then_some(Failure::Limits { excess }),
        }
    }

    /// The first collision (box overlap) or else the headway violation of the sampled candidate.
    /// After a headway violation the scan goes on, so that failures can be ranked (the first
    /// overlap, the integrated headway shortfall).
    fn collision(&self, context: &Context<'_>, candidate_lane: usize, along_distance: bool) -> Option<Failure> {
        if self.tracks.is_empty() {
            return None;
        }
        let footprint = Footprint::new(&self.config);
        let mut headway = HeadwayLog { first: None, deficit_m_s: 0.0, closest_m: f64::INFINITY };
        // The ego's heading, kept from the last step that could compute it.
        let mut heading = 0.0;
        for k in 0..=self.steps {
            let ego = self.ego_step(context, candidate_lane, along_distance, k);
            if let Some(failure) = self.collision_at(context, &ego, &footprint, &mut headway, &mut heading) {
                return Some(failure);
            }
        }
        headway.first.map(|(step, object_id)| Failure::Headway {
            step,
            object_id,
            deficit_m_s: headway.deficit_m_s,
            closest_m: headway.closest_m,
            excess: 0.0,
        })
    }

    /// The sampled ego at step `k` (scratch index k + 1 is time k * dt).
    fn ego_step(&self, context: &Context<'_>, candidate_lane: usize, along_distance: bool, k: usize) -> EgoStep {
        let (s_m, d_m) = self.frenet[k + 1];
        EgoStep {
            k,
            s_m,
            d_m,
            velocity: self.positions[k + 2] - self.positions[k],
            speed_mps: (self.frenet[k + 2].0 - self.frenet[k].0) / (2.0 * self.config.dt_s),
            in_start_lane: context.road.lanes().lane_of(d_m) == Some(context.start_lane),
            candidate_lane,
            along_distance,
        }
    }

    /// Checks one step against every track: records headway shortfalls, returns an overlap.
    fn collision_at(
        &self,
        context: &Context<'_>,
        ego: &EgoStep,
        footprint: &Footprint,
        headway: &mut HeadwayLog,
        heading: &mut f64,
    ) -> Option<Failure> {
        let config = &self.config;
        let k = ego.k;
        // The heading (an atan2) is computed only when a box test needs it.
        let mut ego_box: Option<OrientedBox> = None;
        for (index, track) in self.tracks.iter().enumerate() {
            let sample = self.sample(index, k);
            let ahead = sample.s_m - ego.s_m;
            let half_lengths = 0.5 * (track.length_m + config.ego_length_m);
            // Far enough for the headway at the limit and for a standing vehicle's gap (with a
            // low speed limit the headway's reach fell short of `min_stationary_gap_m`, and a
            // standing vehicle 12-15 m ahead was never checked against it).
            let headway_reach_m = config.collision_margin_long_m
                + config.min_gap_m
                + config.min_time_gap_s * ego.speed_mps.abs().max(config.speed_limit_mps);
            let reach = half_lengths + headway_reach_m.max(config.min_stationary_gap_m) + 1.0;
            if ahead.abs() > reach + 0.5 * (track.width_m + footprint.width_m) {
                continue;
            }
            if track.follower && ego.in_start_lane && ahead < 0.0 {
                continue;
            }
            let (deficit, gap_m) = self.headway_shortfall(context.road, ego, index, track, sample);
            if deficit > 0.0 {
                headway.deficit_m_s += deficit * config.dt_s;
                headway.closest_m = headway.closest_m.min(gap_m);
                headway.first.get_or_insert((k, track.object_id));
            }
            // Bounding circles first: the heading (an atan2) only when they meet.
            let reach_m = footprint.radius_m + track.radius_m;
            if (sample.center - self.positions[k + 1]).length_squared() > reach_m * reach_m {
                continue;
            }
            let ego_box = *ego_box.get_or_insert_with(|| {
                if ego.velocity.length_squared() > 1e-8 {
                    *heading = ego.velocity.y.atan2(ego.velocity.x);
                } else if k == 0 {
                    *heading = context.road.frame_at(ego.s_m).heading_rad;
                }
                OrientedBox::new(self.positions[k + 1], *heading, footprint.length_m, footprint.width_m)
            });
            let object_box = OrientedBox::new(sample.center, sample.heading_rad, track.length_m, track.width_m);
            if ego_box.overlaps(&object_box) {
                return Some(Failure::Collision { step: k, object_id: track.object_id, excess: 0.0 });
            }
        }
        None
    }

    /// How far short of the headway gap the ego is to one track at one step, and the bumper gap
    /// (0 and infinity when there is no headway to keep). Ahead, the ego's speed sets the gap
    /// (and a standing vehicle in the candidate's lane `min_stationary_gap_m`; one outside it
    /// that a low-speed move along the distance leaves, only its box); behind, once the ego has
    /// left its start lane, the other vehicle's speed sets it (no cutting in).
    fn headway_shortfall(
        &self,
        road: &FrenetRoad,
        ego: &EgoStep,
        index: usize,
        track: &Track,
        sample: ObjectSample,
    ) -> (f64, f64) {
        let config = &self.config;
        let lanes = road.lanes();
        let k = ego.k;
        let ahead = sample.s_m - ego.s_m;
        let half_lengths = 0.5 * (track.length_m + config.ego_length_m);
        let lateral_overlap =
            (sample.d_m - ego.d_m).abs() < 0.5 * (track.width_m + config.ego_width_m) + config.collision_margin_lat_m;
        if !lateral_overlap || self.crosses_the_road(road, index, k, sample) {
            (0.0, f64::INFINITY)
        } else if ahead > 0.0 {
            let gap_m = ahead - half_lengths;
            let later = self.sample(index, (k + 1).min(self.steps));
            let stationary = k < self.steps && (later.s_m - sample.s_m).abs() < 0.5 * config.dt_s;
            let in_candidate_lane = lanes.lane_of(sample.d_m) == Some(ego.candidate_lane);
            if stationary && !in_candidate_lane && ego.along_distance {
                // A headway is room to react to a leader's braking; a standing vehicle that a
                // low-speed move leaves (a pull-out around it) cannot brake, and its box with the
                // margins is what must be kept. Demanding 2 m while steering round it kept a car
                // that stood 6 m behind a stopped one from any pull-out (stopped-vehicle seed 961).
                return (0.0, f64::INFINITY);
            }
            let mut wanted_m = config.min_gap_m + config.min_time_gap_s * ego.speed_mps.max(0.0);
            if stationary && in_candidate_lane {
                wanted_m = wanted_m.max(config.min_stationary_gap_m.min(self.room_to_stop_m(index, half_lengths)));
            }
            (wanted_m - gap_m, gap_m)
        } else if !ego.in_start_lane {
            let later = self.sample(index, k + 1);
            let object_speed = if k < self.steps { (later.s_m - sample.s_m) / config.dt_s } else { ego.speed_mps };
            let gap_m = -ahead - half_lengths;
            (config.min_gap_m + config.min_time_gap_s * object_speed.max(0.0) - gap_m, gap_m)
        } else {
            (0.0, f64::INFINITY)
        }
    }
}

impl FrenetPlanner {
    /// The bumper gap to track `index` that stopping from the start state still keeps: the gap
    /// at the start less the shortest lattice stop's distance (`v0 * T / 2 + a0 * T^2 / 12` over
    /// the shortest longitudinal horizon) and 0.1 m. A car already inside `min_stationary_gap_m`
    /// of a standing vehicle cannot win that room back (it never reverses): demanding it made
    /// every candidate fail, and the least bad of them crept on towards the standing vehicle
    /// until no pull-out fitted (stopped-vehicle seeds 22, 58, 90, 99, 111, 117 stood for the
    /// rest of the run 2 to 7 m behind it). Capped at this room, stopping passes and rolling on
    /// does not.
    fn room_to_stop_m(&self, index: usize, half_lengths_m: f64) -> f64 {
        let dt = self.config.dt_s;
        let start_s = self.frenet[1].0;
        let speed_mps = ((self.frenet[2].0 - self.frenet[0].0) / (2.0 * dt)).max(0.0);
        let accel_mps2 = ((self.frenet[2].0 - 2.0 * start_s + self.frenet[0].0) / (dt * dt)).max(0.0);
        let shortest_s = self.config.longitudinal_horizons_s.iter().copied().fold(f64::INFINITY, f64::min);
        let shortest_s = if shortest_s.is_finite() { shortest_s } else { 0.0 };
        let stop_m = speed_mps * shortest_s / 2.0 + accel_mps2 * shortest_s * shortest_s / 12.0;
        self.sample(index, 0).s_m - start_s - half_lengths_m - stop_m - 0.1
    }
}

/// Above this angle between a moving object's course and the road, the object is crossing or
/// oncoming: it has no headway to keep (a time gap is a same-direction notion, and its Frenet
/// `s` on a curve says little about where it goes), only its box to avoid.
const CROSSING_RAD: f64 = std::f64::consts::FRAC_PI_3;

impl FrenetPlanner {
    /// Whether the track's motion from step `k` to the next runs across or against the road.
    /// A standing or slow object (below 0.5 m/s) never does.
    fn crosses_the_road(&self, road: &FrenetRoad, index: usize, k: usize, sample: ObjectSample) -> bool {
        if k >= self.steps {
            return false;
        }
        let motion = self.sample(index, k + 1).center - sample.center;
        if motion.length() <= 0.5 * self.config.dt_s {
            return false;
        }
        let course_rad = motion.y.atan2(motion.x);
        common::units::angle_diff(course_rad, road.heading_at(sample.s_m)).abs() > CROSSING_RAD
    }
}

/// The ego's box for the collision check, inflated by the margins.
struct Footprint {
    length_m: f64,
    width_m: f64,
    /// Radius of the circle around it.
    radius_m: f64,
}

impl Footprint {
    fn new(config: &FrenetPlannerConfig) -> Self {
        let length_m = config.ego_length_m + 2.0 * config.collision_margin_long_m;
        let width_m = config.ego_width_m + 2.0 * config.collision_margin_lat_m;
        Self { length_m, width_m, radius_m: 0.5 * length_m.hypot(width_m) }
    }
}

/// The sampled ego at one step of a candidate.
struct EgoStep {
    k: usize,
    s_m: f64,
    d_m: f64,
    /// Position difference over two steps (central), metres.
    velocity: Vec2,
    speed_mps: f64,
    in_start_lane: bool,
    /// The lane the candidate ends in.
    candidate_lane: usize,
    /// The candidate moves sideways along the distance (a low-speed move such as a pull-out).
    along_distance: bool,
}

/// The headway shortfalls of one candidate so far.
struct HeadwayLog {
    /// The first step and object short of the headway.
    first: Option<(usize, u32)>,
    /// The integrated shortfall, metre-seconds.
    deficit_m_s: f64,
    /// The smallest bumper gap to an object it was short of, metres.
    closest_m: f64,
}
