//! The lattice: per lane, lateral quintics (to the lane centre, offsets around the target lane;
//! below the low speed along the distance travelled, `lateral.rs`) and longitudinal quartics (speed keeping, stopping), quintics
//! (following a leader) and the emergency braking profiles, paired into candidates. Each
//! candidate gets its closed-form cost (`cost.rs`) and the Frenet-domain pre-check
//! (`feasibility.rs`); the Cartesian checks come later, lazily (`search.rs`).
//!
//! Read next: `cost.rs`, then `search.rs`.

use super::FrenetPlanner;
use super::cost::{
    Following, Lateral, SpeedKeeping, distance_lateral_cost, emergency_cost, following_cost, lateral_cost, pair_cost,
    speed_keeping_cost, straddle_s,
};
use super::feasibility::within_frenet_limits;
use super::lateral::{DistancePath, LateralPath};
use super::stitching::FrenetState;
use crate::braking::BrakingProfile;
use crate::jmt::{AxisState, ExtendedPolynomial, Polynomial};
use common::frenet::{FrenetRoad, Lanes};

/// A pull-out rolls to the low speed plus this, m/s ...
const PULL_OUT_EXTRA_MPS: f64 = 2.0;
/// ... or to these fractions of it (close behind a standing vehicle it must creep).
const PULL_OUT_SPEED_FRACTIONS: [f64; 3] = [0.4, 0.7, 1.0];
/// The share of the jerk limit a move along the distance may take at its pull-out's speed (the
/// rest is the longitudinal jerk's and the road's).
const DISTANCE_JERK_FRACTION: f64 = 0.8;
/// The lengths of the lateral moves along the distance, as multiples of the shortest one whose
/// quintic keeps [`DISTANCE_CURVATURE_FRACTION`] of the curvature limit.
const DISTANCE_LENGTH_FACTORS: [f64; 3] = [1.0, 1.5, 2.25];
/// The shortest lateral move along the distance bends at most this fraction of
/// `max_curvature_1pm` (the road's own curvature and the turn-in take the rest).
const DISTANCE_CURVATURE_FRACTION: f64 = 0.8;
/// The peak of `|q''| L^2 / h` for the quintic from rest to rest over length `L` and offset `h`
/// (`10 sqrt(3) / 3`).
const QUINTIC_PEAK_CURVATURE: f64 = 5.773_502_691_896_258;
/// Below this speed a lateral state is not converted to the distance (`d' / s'` is unreliable),
/// m/s; a lateral move along the distance then starts only from rest sideways.
const DISTANCE_FROM_MOTION_MPS: f64 = 0.3;
/// A pull-out (a lateral move from rest) starts only when the lateral velocity is at most this,
/// m/s: a step of `dv` in one 0.02 s tick is a jerk of `dv / 0.02^2` (0.2 m/s, an old bound, was
/// 500 m/s^3 at walking speed).
pub(super) const PULL_OUT_REST_MPS: f64 = 1e-3;
/// ... and the lateral acceleration at most this, m/s^2 (a step of `da` is `da / 0.02` m/s^3).
pub(super) const PULL_OUT_REST_MPS2: f64 = 1e-2;
/// A leader slower than this stands (the checks' standing-vehicle threshold), m/s.
const STANDING_MPS: f64 = 0.5;
/// Fractions of the checked limits the emergency braking profiles use.
const EMERGENCY_STRENGTHS: [f64; 2] = [0.95, 0.75];

/// A longitudinal motion: a lattice polynomial or the emergency braking profile.
#[derive(Debug, Clone, Copy)]
pub(super) enum LongitudinalPath {
    Polynomial(ExtendedPolynomial),
    Braking(BrakingProfile),
}

impl LongitudinalPath {
    pub(super) fn position(&self, t_s: f64) -> f64 {
        match self {
            Self::Polynomial(path) => path.position(t_s),
            Self::Braking(path) => path.position(t_s),
        }
    }

    pub(super) fn velocity(&self, t_s: f64) -> f64 {
        match self {
            Self::Polynomial(path) => path.velocity(t_s),
            Self::Braking(path) => path.velocity(t_s),
        }
    }

    pub(super) fn state(&self, t_s: f64) -> AxisState {
        match self {
            Self::Polynomial(path) => path.state(t_s),
            Self::Braking(path) => path.state(t_s),
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub(super) struct LateralCandidate {
    pub(super) path: LateralPath,
    pub(super) cost: f64,
    pub(super) lane: usize,
    /// Passes the Frenet-domain pre-check.
    pub(super) plausible: bool,
}

#[derive(Debug, Clone, Copy)]
pub(super) struct LongitudinalCandidate {
    pub(super) path: LongitudinalPath,
    pub(super) cost: f64,
    pub(super) stop: bool,
    /// The emergency braking profile (checked last, after the lattice's stopping candidates).
    pub(super) emergency: bool,
    /// Passes the Frenet-domain pre-check.
    pub(super) plausible: bool,
}

impl LongitudinalCandidate {
    /// A lattice polynomial (not the emergency profile).
    fn polynomial(polynomial: Polynomial, cost: f64, stop: bool, plausible: bool) -> Self {
        let path = LongitudinalPath::Polynomial(ExtendedPolynomial::new(polynomial));
        Self { path, cost, stop, emergency: false, plausible }
    }
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Pair {
    pub(super) cost: f64,
    pub(super) lateral: u32,
    pub(super) longitudinal: u32,
}

/// Leader the planner may follow in one lane.
#[derive(Debug, Clone, Copy)]
pub(super) struct Leader {
    pub(super) track: usize,
    pub(super) gap_m: f64,
}

/// What the whole lattice of one cycle is built for.
#[derive(Debug, Clone, Copy)]
pub(super) struct LatticeGoal {
    pub(super) start: FrenetState,
    pub(super) start_lane: usize,
    pub(super) target_lane: usize,
    pub(super) desired_mps: f64,
    /// The decision's leader, if it is among the tracks.
    pub(super) follow: Option<Leader>,
}

/// One lane's share of the lattice.
#[derive(Debug, Clone)]
struct LaneSetup {
    lane: usize,
    centre: f64,
    /// Lanes between this lane and the target lane.
    lane_gap: f64,
    /// Below the low speed, into the lane change that was asked for, from rest sideways.
    pull_out: bool,
    /// Below the low speed, into the lane change that was asked for: a pull-out, or a move into
    /// this lane under way (it rolls at most at the pull-out speed while it moves sideways).
    pulling_out: bool,
    /// Below the low speed: lateral moves along the distance travelled.
    low_speed: bool,
    /// The lateral end positions, metres.
    ends: Vec<f64>,
    /// The time left in the previous plan's manoeuvre to this lane, seconds.
    committed_left_s: Option<f64>,
    /// The previous plan's lateral move along the distance, when it ends in this lane (its
    /// continuation, in this plan's road coordinate).
    continuation: Option<DistancePath>,
}

/// How a Cartesian speed maps to `s_dot` in one lane over the reachable stretch.
#[derive(Debug, Clone, Copy)]
struct SpeedFactors {
    /// Cartesian speed per `s_dot` here, in the lane's centre.
    factor: f64,
    /// The largest end `s_dot` a speed-keeping candidate aims at (99 % of the limit over the
    /// largest factor ahead).
    max_s_dot: f64,
    /// The `s_dot` no candidate may exceed (the limit over the smallest factor ahead).
    s_dot_ceiling: f64,
}

/// The speed a lane's longitudinal candidates are priced against, and the leader that set it.
#[derive(Debug, Clone, Copy)]
struct Reference {
    speed_mps: f64,
    constraining: Option<Leader>,
}

impl FrenetPlanner {
    /// Builds the candidates and their pairs (cost and pre-check) for every lane.
    pub(super) fn build_lattice(&mut self, road: &FrenetRoad, goal: &LatticeGoal) {
        let lanes = road.lanes();
        self.lateral.clear();
        self.longitudinal.clear();
        self.pairs.clear();
        for lane in 0..lanes.count {
            let Some(setup) = self.lane_setup(lanes, goal, lane) else { continue };
            let first_lateral = self.lateral.len();
            self.push_laterals(lanes, goal, &setup);
            let speeds = speed_factors(road, &self.config, goal.start, &setup);
            let leaders = self.lane_leaders(lanes, goal, &setup);
            let pull_out_mps = self.pull_out_mps(first_lateral);
            let reference = self.reference_speed(goal, &setup, &leaders, speeds.factor, pull_out_mps);
            let follow_s_by_horizon = self.follow_positions(reference.constraining);
            let first_longitudinal = self.longitudinal.len();
            let reference_mps = reference.speed_mps;
            self.push_speed_keeping(goal, &setup, &speeds, (reference_mps, pull_out_mps), &follow_s_by_horizon);
            self.push_following(goal, &speeds, &leaders, reference.speed_mps);
            // Braking is always offered in the start lane, and in the lane a lane change under
            // way is committed to: a car cut in on half-way through its change brakes while it
            // finishes the change (turning back across the line is not always possible within
            // the limits: cut-in seeds 22 and 23 broke the jerk limit for want of it).
            let committed = lane != goal.start_lane && setup.committed_left_s.is_some();
            if lane == goal.start_lane || committed {
                self.push_emergency(goal, &leaders, speeds.factor, reference.speed_mps);
            }
            self.push_pairs(lane == goal.start_lane, committed, first_lateral, first_longitudinal);
        }
    }

    /// The lane's lateral ends, or `None` when the lane is not planned at all.
    ///
    /// Below the low speed only the start lane is planned, except a move into another lane
    /// that is under way, and a lane change that was asked for: it may pull out (a lateral move
    /// along the distance, priced against rolling to the pull-out speed, not following the
    /// vehicle it leaves behind).
    /// Without it a car that stopped behind a stopped vehicle, boxed in, could never
    /// leave: lateral moves need speed, and the stopped vehicle allows none in lane.
    fn lane_setup(&self, lanes: Lanes, goal: &LatticeGoal, lane: usize) -> Option<LaneSetup> {
        let config = &self.config;
        let start = goal.start;
        let low_speed = start.s.velocity < config.low_speed_mps;
        let into_target = lane == goal.target_lane && lane != goal.start_lane;
        // A pull-out starts from rest sideways: only there is the lateral state the same in time
        // and along the distance whatever the speed (stitching invariant). One still moving
        // sideways carries on from its state (its move along the distance, or quintics).
        let at_rest_sideways =
            start.d.velocity.abs() <= PULL_OUT_REST_MPS && start.d.acceleration.abs() <= PULL_OUT_REST_MPS2;
        let pull_out = low_speed && into_target && at_rest_sideways;
        // The previous manoeuvre to this lane: its remaining time is one more horizon, and
        // ending later than it costs.
        let committed_left_s = self.lateral_commitment.filter(|(_, end_lane)| *end_lane == lane).map(|(left, _)| left);
        // A move into another lane under way carries on below the low speed, whether into the
        // target lane or (evading) elsewhere: dropping the lane it moves into left only turns
        // back at walking speed, beyond the curvature limit (stopped-vehicle seed 484: 12.4 m/s^3
        // as it slowed through 3 m/s while swerving).
        let moving_sideways = low_speed && lane != goal.start_lane && !at_rest_sideways;
        let moving_on = moving_sideways && (into_target || committed_left_s.is_some());
        if low_speed && lane != goal.start_lane && !pull_out && !moving_on {
            return None;
        }
        let centre = lanes.center_d(lane);
        // An offset never ends with the body beyond the carriageway's outer lane lines.
        let half_width_m = 0.5 * config.ego_width_m + config.collision_margin_lat_m;
        let inside = half_width_m..=(lanes.total_width_m() - half_width_m);
        let mut ends: Vec<f64> = if lane == goal.target_lane && !low_speed {
            config
                .lateral_offsets_m
                .iter()
                .map(|offset| centre + offset)
                .filter(|d| *d == centre || inside.contains(d))
                .collect()
        } else {
            vec![centre]
        };
        if low_speed && lane == goal.start_lane {
            ends.push(start.d.position);
        }
        let lane_gap = lane.abs_diff(goal.target_lane) as f64;
        // The previous plan's move along the distance carries on as it was (without it every
        // cycle restarted the move from the state it had reached).
        let continuation = self
            .distance_continuation
            .filter(|path| lanes.nearest_lane(LateralPath::Distance(*path).end_position()) == lane);
        let pulling_out = pull_out || moving_on;
        Some(LaneSetup {
            lane,
            centre,
            lane_gap,
            pull_out,
            pulling_out,
            low_speed,
            ends,
            committed_left_s,
            continuation,
        })
    }

    /// The lane's lateral candidates: quintics to each end in time, and below the low speed
    /// along the distance (only those for a pull-out from rest).
    fn push_laterals(&mut self, lanes: Lanes, goal: &LatticeGoal, setup: &LaneSetup) {
        if setup.low_speed {
            self.push_distance_laterals(goal.start, setup);
        }
        if setup.pull_out {
            return;
        }
        let config = &self.config;
        let weights = &config.weights;
        let continuation = setup.committed_left_s.filter(|left| *left >= 0.3);
        for &d_end in &setup.ends {
            for duration in config.lateral_horizons_s.iter().copied().chain(continuation) {
                let Ok(polynomial) = Polynomial::quintic(goal.start.d, AxisState::new(d_end, 0.0, 0.0), duration)
                else {
                    continue;
                };
                let delay_s = setup.committed_left_s.map_or(0.0, |left| (duration - left).max(0.0));
                let straddle = straddle_s(&polynomial, lanes, config.ego_width_m);
                let terms = Lateral { duration, offset_m: d_end - setup.centre, lane_gap: setup.lane_gap, delay_s };
                let cost = lateral_cost(weights, &polynomial, &terms, straddle);
                let plausible = within_frenet_limits(&polynomial, config, false, f64::INFINITY);
                let path = LateralPath::Time(ExtendedPolynomial::new(polynomial));
                self.lateral.push(LateralCandidate { path, cost, lane: setup.lane, plausible });
            }
        }
    }

    /// Below the low speed, lateral moves along the distance travelled: the previous plan's
    /// (carried on), and quintics from the start state (converted to the distance: from rest
    /// sideways, or rolling at [`DISTANCE_FROM_MOTION_MPS`] or more) to each end over
    /// [`DISTANCE_LENGTH_FACTORS`] of the shortest length the curvature limit allows. A pull-out
    /// under way only carries on: its start moves sideways so slowly (a quintic along the
    /// distance leaves with zero slope and bend) that it still counts as at rest sideways, and a
    /// fresh pull-out from there, cheaper for its gentler start, replaced it at every cycle; the
    /// car rolled on without moving sideways until no pull-out cleared the stopped vehicle
    /// (stopped-vehicle seed 132 rolled from 7.3 m to 3.9 m behind it and stood there).
    fn push_distance_laterals(&mut self, start: FrenetState, setup: &LaneSetup) {
        let config = &self.config;
        let weights = &config.weights;
        let rolling_mps = config.low_speed_mps + PULL_OUT_EXTRA_MPS;
        let mut paths: Vec<DistancePath> = setup.continuation.into_iter().collect();
        let at_rest_sideways =
            start.d.velocity.abs() <= PULL_OUT_REST_MPS && start.d.acceleration.abs() <= PULL_OUT_REST_MPS2;
        let carrying_on = setup.pulling_out && setup.continuation.is_some();
        let from = if carrying_on {
            None
        } else if at_rest_sideways {
            Some(AxisState::new(start.d.position, 0.0, 0.0))
        } else if start.s.velocity >= DISTANCE_FROM_MOTION_MPS {
            let slope = start.d.velocity / start.s.velocity;
            let bend = (start.d.acceleration - slope * start.s.acceleration) / start.s.velocity.powi(2);
            Some(AxisState::new(start.d.position, slope, bend))
        } else {
            None
        };
        if let Some(from) = from {
            for &d_end in &setup.ends {
                let offset_m = (d_end - from.position).abs();
                if offset_m < 1e-3 && from.velocity.abs() < 1e-6 {
                    continue;
                }
                let shortest_m = (QUINTIC_PEAK_CURVATURE * offset_m
                    / (DISTANCE_CURVATURE_FRACTION * config.max_curvature_1pm))
                    .sqrt()
                    .max(1.0);
                for factor in DISTANCE_LENGTH_FACTORS {
                    let end = AxisState::new(d_end, 0.0, 0.0);
                    if let Ok(polynomial) = Polynomial::quintic(from, end, factor * shortest_m) {
                        paths.push(DistancePath { polynomial, s0_m: start.s.position });
                    }
                }
            }
        }
        for path in paths {
            let offset_m = path.polynomial.position(path.polynomial.duration_s) - setup.centre;
            let cost = distance_lateral_cost(weights, &path, rolling_mps, offset_m, setup.lane_gap, start.s.position);
            let lane = setup.lane;
            self.lateral.push(LateralCandidate { path: LateralPath::Distance(path), cost, lane, plausible: true });
        }
    }

    /// Leaders in this lane: the decision's (target lane only) and the nearest ahead.
    fn lane_leaders(&self, lanes: Lanes, goal: &LatticeGoal, setup: &LaneSetup) -> Vec<Leader> {
        let config = &self.config;
        let lane = setup.lane;
        let s0 = goal.start.s.position;
        let mut leaders: Vec<Leader> = Vec::with_capacity(2);
        // The decision's leader binds the target lane when it drives there, and otherwise only
        // when it moves: a standing vehicle in the lane being left is driven around, not
        // followed (followed, it priced every candidate of the change to stop beside it, while
        // the target lane's traffic closed in from behind: stopped-vehicle seed 3011 broke the
        // jerk limit when nothing was left that kept the limits).
        if lane == goal.target_lane
            && let Some(leader) = goal.follow
            && (lanes.lane_of(self.sample(leader.track, 0).d_m) == Some(lane)
                || !(setup.pulling_out || self.track_s_at(leader.track, 0.0).1.abs() < STANDING_MPS))
        {
            leaders.push(leader);
        }
        let nearest_ahead = (0..self.tracks.len())
            .filter(|&track| self.tracks[track].primary)
            .filter(|&track| {
                let sample = self.sample(track, 0);
                sample.s_m > s0 && lanes.lane_of(sample.d_m) == Some(lane)
            })
            .min_by(|&a, &b| self.sample(a, 0).s_m.total_cmp(&self.sample(b, 0).s_m));
        if let Some(track) = nearest_ahead
            && !leaders.iter().any(|l| self.tracks[l.track].object_id == self.tracks[track].object_id)
        {
            let (_, rate) = self.track_s_at(track, 0.0);
            leaders.push(Leader { track, gap_m: config.min_gap_m + config.follow_time_gap_s * rate.max(0.0) });
        }
        leaders
    }

    /// The speed a pull-out rolls at most at: the low speed plus [`PULL_OUT_EXTRA_MPS`], and no
    /// faster than the lane's moves along the distance (from `first_lateral` on) keep
    /// [`DISTANCE_JERK_FRACTION`] of the jerk limit at. Along the distance the lateral jerk is
    /// `d'''(s) v^3`, largest where the move ends, when the car is fastest: a 4 m move over its
    /// shortest 12 m ending at 4.9 m/s reached 15 m/s^3, every partner that rolled that fast
    /// failed, the pull-out was dropped after three of them, and the car stopped in its lane
    /// again, cycle after cycle, rolling on towards the stopped vehicle until no pull-out cleared
    /// it (stopped-vehicle seed 132 stood 3.9 m behind it for the rest of the run).
    fn pull_out_mps(&self, first_lateral: usize) -> f64 {
        let config = &self.config;
        let peak_third_derivative = self.lateral[first_lateral..]
            .iter()
            .filter_map(|candidate| match candidate.path {
                LateralPath::Distance(path) => Some(path.polynomial),
                LateralPath::Time(_) => None,
            })
            .map(|polynomial| {
                let length_m = polynomial.duration_s;
                [0.0, 0.5 * length_m, length_m].into_iter().map(|s_m| polynomial.jerk(s_m).abs()).fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        let jerk_mps3 = DISTANCE_JERK_FRACTION * config.limit_safety_factor * config.max_jerk_mps3;
        let jerk_bound_mps = (jerk_mps3 / peak_third_derivative).cbrt();
        let pull_out_mps = config.low_speed_mps + PULL_OUT_EXTRA_MPS;
        if jerk_bound_mps.is_finite() { pull_out_mps.min(jerk_bound_mps) } else { pull_out_mps }
    }

    /// The reference speed: the desired one, or a close leader's if slower; that leader's
    /// follow position then also prices the speed-keeping candidates' end positions.
    fn reference_speed(
        &self,
        goal: &LatticeGoal,
        setup: &LaneSetup,
        leaders: &[Leader],
        factor: f64,
        pull_out_mps: f64,
    ) -> Reference {
        let config = &self.config;
        let desired_mps = goal.desired_mps;
        let s0 = goal.start.s.position;
        let mut reference_mps = if setup.pulling_out { desired_mps.max(pull_out_mps) } else { desired_mps };
        let mut constraining: Option<Leader> = None;
        for leader in leaders {
            let (s_now, rate) = self.track_s_at(leader.track, 0.0);
            let within_m = desired_mps * config.horizon_s + leader.gap_m + 20.0;
            let leader_mps = (rate * factor).max(0.0);
            if s_now - s0 < within_m && leader_mps < reference_mps {
                reference_mps = leader_mps;
                constraining = Some(*leader);
            }
        }
        Reference { speed_mps: reference_mps, constraining }
    }

    /// The follow position behind the constraining leader at each longitudinal horizon.
    fn follow_positions(&self, constraining: Option<Leader>) -> Vec<Option<f64>> {
        let config = &self.config;
        config
            .longitudinal_horizons_s
            .iter()
            .map(|&duration| {
                constraining.map(|leader| {
                    let (s_leader, rate) = self.track_s_at(leader.track, duration);
                    // Behind a standing vehicle the follow position keeps the gap the checks
                    // demand. Aiming closer (behavior asks for 10 m) made the cheapest passing
                    // plan the one that only just kept the hard gap over its horizon, still
                    // rolling at its end; the gap was lost a little each cycle until the planner
                    // swerved into a lane behavior had not chosen (stopped-vehicle seed 487653
                    // came to rest 4 m behind the stopped car, too close to pull out, for good).
                    let standing = rate.abs() < STANDING_MPS;
                    let gap_m = if standing { leader.gap_m.max(config.min_stationary_gap_m) } else { leader.gap_m };
                    s_leader - gap_m - 0.5 * (self.tracks[leader.track].length_m + config.ego_length_m)
                })
            })
            .collect()
    }

    /// Speed keeping (quartics to each end speed, a pull-out's rolling speed) and stopping.
    ///
    /// Only candidates that stay in the start lane are ramped at the comfortable acceleration;
    /// a lane change may need to speed up into its gap, and a pull-out needs its speed by the
    /// time it moves sideways.
    fn push_speed_keeping(
        &mut self,
        goal: &LatticeGoal,
        setup: &LaneSetup,
        speeds: &SpeedFactors,
        (reference_mps, pull_out_mps): (f64, f64),
        follow_s_by_horizon: &[Option<f64>],
    ) {
        let config = &self.config;
        let start = goal.start;
        let start_speed_mps = start.s.velocity * speeds.factor;
        // (speed, a stopping candidate, ramped at the comfortable acceleration).
        let ramped = setup.lane == goal.start_lane;
        // A pull-out rolls at most at its pull-out speed while it moves sideways (the next plans
        // speed up once it moves), and slower the closer the standing vehicle: faster partners
        // reach it before the body is clear of it, and after three such failures the search
        // skipped the pull-out itself, so a car 11-16 m behind a stopped vehicle never left
        // (stopped-vehicle seeds 176, 183, 411).
        let end_speeds = config
            .speed_offsets_mps
            .iter()
            .map(|offset| ((goal.desired_mps + offset).max(0.0), false, ramped))
            .filter(|(speed_mps, _, _)| !setup.pulling_out || *speed_mps < pull_out_mps);
        let pull_out_speeds = PULL_OUT_SPEED_FRACTIONS
            .into_iter()
            .filter(|_| setup.pulling_out)
            .map(|fraction| (fraction * pull_out_mps, false, false));
        for (speed_mps, stop, ramped) in end_speeds.chain(pull_out_speeds).chain(std::iter::once((0.0, true, false))) {
            for (&duration, follow_s) in config.longitudinal_horizons_s.iter().zip(follow_s_by_horizon) {
                let ramp_mps = start_speed_mps + config.comfort_accel_mps2 * duration;
                let speed_mps = if ramped && speed_mps > start_speed_mps { speed_mps.min(ramp_mps) } else { speed_mps };
                let end_s_dot = (speed_mps / speeds.factor).min(speeds.max_s_dot);
                let Ok(polynomial) = Polynomial::quartic(start.s, end_s_dot, 0.0, duration) else {
                    continue;
                };
                let terms = SpeedKeeping { duration, speed_error_mps: speed_mps - reference_mps, follow_s: *follow_s };
                let cost = speed_keeping_cost(&config.weights, &polynomial, &terms);
                let plausible = stop || within_frenet_limits(&polynomial, config, true, speeds.s_dot_ceiling);
                self.longitudinal.push(LongitudinalCandidate::polynomial(polynomial, cost, stop, plausible));
            }
        }
    }

    /// Following each leader: quintics to its speed at each offset from its follow position.
    fn push_following(&mut self, goal: &LatticeGoal, speeds: &SpeedFactors, leaders: &[Leader], reference_mps: f64) {
        let config = &self.config;
        let start = goal.start;
        for leader in leaders {
            let leader_length = self.tracks[leader.track].length_m;
            for &duration in &config.longitudinal_horizons_s {
                let (s_leader, rate) = self.track_s_at(leader.track, duration);
                let end_speed = rate.max(0.0);
                if end_speed * speeds.factor > goal.desired_mps + 0.5 {
                    continue;
                }
                let follow_s = s_leader - leader.gap_m - 0.5 * (leader_length + config.ego_length_m);
                for &offset in &config.follow_offsets_m {
                    let s_end = follow_s + offset;
                    if s_end <= start.s.position {
                        continue;
                    }
                    let end = AxisState::new(s_end, end_speed, 0.0);
                    let Ok(polynomial) = Polynomial::quintic(start.s, end, duration) else { continue };
                    let speed_error_mps = end_speed * speeds.factor - reference_mps;
                    let cost =
                        following_cost(&config.weights, &polynomial, &Following { duration, offset, speed_error_mps });
                    let plausible = within_frenet_limits(&polynomial, config, true, speeds.s_dot_ceiling);
                    self.longitudinal.push(LongitudinalCandidate::polynomial(polynomial, cost, false, plausible));
                }
            }
        }
    }

    /// The emergency braking profiles: as hard as the limits allow (two strengths, since the
    /// road's curvature adds to the braking), to a stop and to each leader's speed. Priced like
    /// the rest plus `EMERGENCY_COST`: they are a last resort, and are checked after the
    /// lattice's own stopping candidates.
    fn push_emergency(&mut self, goal: &LatticeGoal, leaders: &[Leader], factor: f64, reference_mps: f64) {
        let config = &self.config;
        let start = goal.start;
        let mut targets = vec![0.0];
        targets.extend(leaders.iter().map(|leader| self.track_s_at(leader.track, 0.0).1.max(0.0)));
        for strength in EMERGENCY_STRENGTHS {
            let decel = strength * config.limit_safety_factor * config.max_accel_mps2;
            let jerk = strength * config.limit_safety_factor * config.max_jerk_mps3;
            for &target in &targets {
                if target >= start.s.velocity {
                    continue;
                }
                let profile = BrakingProfile::new(start.s, target, decel, jerk);
                let cost = emergency_cost(&config.weights, &profile, target * factor - reference_mps);
                self.longitudinal.push(LongitudinalCandidate {
                    path: LongitudinalPath::Braking(profile),
                    cost,
                    stop: true,
                    emergency: true,
                    plausible: true,
                });
            }
        }
    }

    /// Pairs the lane's lateral and longitudinal candidates: those that pass the pre-check,
    /// braking always in the start lane, and the emergency profiles always in the lane of a
    /// `committed` change.
    fn push_pairs(&mut self, in_start_lane: bool, committed: bool, first_lateral: usize, first_longitudinal: usize) {
        let weights = self.config.weights;
        for lateral in first_lateral..self.lateral.len() {
            for longitudinal in first_longitudinal..self.longitudinal.len() {
                self.stats.candidates += 1;
                let candidate = &self.longitudinal[longitudinal];
                let braking = candidate.stop && (in_start_lane || (committed && candidate.emergency));
                if !(braking || (self.lateral[lateral].plausible && self.longitudinal[longitudinal].plausible)) {
                    continue;
                }
                let cost = pair_cost(&weights, self.lateral[lateral].cost, self.longitudinal[longitudinal].cost);
                self.pairs.push(Pair { cost, lateral: lateral as u32, longitudinal: longitudinal as u32 });
            }
        }
    }
}

/// Cartesian speed = s_dot * speed_scale * (1 + curvature * d). The aimed speed converts with the
/// local factor; the limit with the largest factor over the reachable stretch, so that no curve
/// ahead pushes the output over it.
fn speed_factors(
    road: &FrenetRoad,
    config: &super::FrenetPlannerConfig,
    start: FrenetState,
    setup: &LaneSetup,
) -> SpeedFactors {
    let s0 = start.s.position;
    let d0 = start.d.position;
    let d_extremes = setup.ends.iter().fold((d0, d0), |(lo, hi), d| (lo.min(*d), hi.max(*d)));
    let reach_m = config.speed_limit_mps * config.horizon_s + 10.0;
    let here = road.frame_at(s0);
    let factor = (here.speed_scale * (1.0 + here.curvature_1pm * setup.centre)).max(0.1);
    let mut factor_max: f64 = factor;
    let mut factor_min: f64 = factor;
    let mut along = -5.0;
    while along <= reach_m {
        let frame = road.frame_at(s0 + along);
        for d in [d_extremes.0, d_extremes.1] {
            let f = frame.speed_scale * (1.0 + frame.curvature_1pm * d);
            factor_max = factor_max.max(f);
            factor_min = factor_min.min(f);
        }
        along += 10.0;
    }
    let max_s_dot = 0.99 * config.speed_limit_mps / factor_max;
    let s_dot_ceiling = config.speed_limit_mps / factor_min.max(0.1);
    SpeedFactors { factor, max_s_dot, s_dot_ceiling }
}
