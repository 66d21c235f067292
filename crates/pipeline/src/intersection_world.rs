//! The intersection world and its stages: other vehicles arriving on each approach (a Poisson
//! process with a minimum headway), driving their lane paths with IDM car following and a
//! reservation rule at the stop line so that traffic does not collide with itself; the ego
//! following its planned speed profile along its route; the noisy object list. Then the learned
//! prediction ([`train`]: the same traffic simulated on its own seed stream, its tracks clustered
//! with `prediction::clustering`), the prediction stage ([`ClusterPrediction`]), the planner stage
//! ([`IntersectionPlanner`]: go/yield by [`behavior::crossing::decide`] and a jerk-limited speed
//! profile), the scoring of the prediction ([`PredictionScorer`]) and
//! [`run_intersection_with_stack`], which runs them through `runtime::run_intersection`.
//!
//! The traffic's yield rule: a vehicle within its braking distance (plus 12 m) of the stop line
//! asks for the junction; requests are served first come, first served, and one is granted when
//! no vehicle holding a conflicting path (see [`JunctionGeometry::conflicts`]) is still within
//! 8 m past the junction, when it is the first ungranted vehicle of its approach, and when the
//! ego neither holds a conflicting path nor waits ahead of it on the same approach; a grant is
//! given back while its vehicle, still before the stop line, is stuck behind an ungranted one (or
//! the waiting ego). A vehicle without a grant brakes (IDM) for a standing obstacle 1 m before
//! its stop line. The ego holds its path, as the traffic sees it, while it pulls away from its
//! stop line, approaches without braking within its stopping distance plus 10 m, is too fast to
//! stop, or is inside the junction ([`IntersectionWorld::ego_holds`]). The ego's own decision is
//! the stack's.

use crate::intersection::{
    Approach, IntersectionReport, IntersectionSpec, JunctionGeometry, LanePath, PathKind, Turn, route_of,
};
use crate::runtime::stage_thread::Stage;
use crate::runtime::stages::StackError;
use crate::runtime::{RunOptions, RunOutcome};
use behavior::crossing::{CrossingDecision, CrossingQuery, SweptBox, decide};
use crate::scenario::{IdmSpec, LoadedScenario, SensorSpec};
use common::geometry::{OrientedBox, Pose2, Vec2};
use common::messages::{
    Health, Maneuver, ObjectList, ObjectPrediction, PredictedPoint, PredictedTrajectory, Predictions, TrackedObject,
};
use common::time::{Duration, Stamp};
use prediction::clustering::{
    Clustering, ClusteringConfig, MatcherConfig, PrototypeMatcher, cluster_trajectories, projected_arc_length,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use sim::{TICK_S, WorldError};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

/// Length of the other vehicles, metres.
const CAR_LENGTH_M: f64 = 4.5;
/// Width of the other vehicles, metres.
const CAR_WIDTH_M: f64 = 1.8;
/// The ego's comfortable deceleration (its commitment point and the traffic's view of it), m/s^2.
pub const EGO_COMFORT_DECEL_MPS2: f64 = 2.5;
/// Largest acceleration of the ego's profile, m/s^2.
const EGO_MAX_ACCEL_MPS2: f64 = 1.5;
/// Hardest braking of the ego's profile, m/s^2.
const EGO_MAX_DECEL_MPS2: f64 = 4.0;
/// Jerk bound of the ego's profile, m/s^3.
const EGO_MAX_JERK_MPS3: f64 = 2.0;
/// The ego's conflict zone ends this far past the junction (merges onto its exit lane), metres.
const ZONE_AFTER_M: f64 = 10.0;
/// The ego stops its front this far before the stop line, metres.
const STOP_MARGIN_M: f64 = 1.0;
/// Grants are held until the rear is this far past the junction, metres.
const RELEASE_AFTER_M: f64 = 8.0;
/// Prediction and scoring time step, seconds.
const PREDICTION_STEP_S: f64 = 0.1;
/// The prediction matches the last this many metres of a track against the prototypes.
const MATCH_WINDOW_M: f64 = 30.0;
/// Tracks keep a point only after moving this far from the last one kept, metres.
const TRACK_SPACING_M: f64 = 0.5;

/// Another vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Car {
    /// Identifier (stable for the vehicle's life).
    pub id: u32,
    /// Its path, an index into the geometry's paths.
    pub path: usize,
    /// Arc length of its centre along the path, metres.
    pub s_m: f64,
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Acceleration, m/s^2.
    pub accel_mps2: f64,
    /// Desired speed, m/s.
    pub desired_mps: f64,
    /// True once it may enter the junction.
    pub granted: bool,
    requested_at_s: Option<f64>,
}

/// The ego in the intersection world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntersectionEgo {
    /// False between a completed crossing and the next start (the ego is off the map).
    pub active: bool,
    /// The crossing under way (0-based).
    pub crossing: usize,
    /// Its route.
    pub route: PathKind,
    /// Arc length of its centre along the route, metres.
    pub s_m: f64,
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Acceleration along the path, m/s^2.
    pub accel_mps2: f64,
    /// Pose of its centre.
    pub pose: Pose2,
    /// Length, metres.
    pub length_m: f64,
    /// Width, metres.
    pub width_m: f64,
}

/// One finished training track: the observed positions (every 0.5 m of travel) and speeds.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingTrack {
    /// The vehicle's true path.
    pub kind: PathKind,
    /// Observed positions.
    pub points: Vec<Vec2>,
    /// Speed at each point, m/s.
    pub speeds_mps: Vec<f64>,
}

/// The simulated junction.
pub struct IntersectionWorld {
    /// The geometry.
    pub geometry: Arc<JunctionGeometry>,
    /// The section.
    pub spec: IntersectionSpec,
    /// The other vehicles.
    pub cars: Vec<Car>,
    /// The ego (`None` in the training simulation).
    pub ego: Option<IntersectionEgo>,
    /// Simulated time.
    pub now: Stamp,
    /// Vehicles whose front crossed their stop line in the last step.
    pub entered: Vec<(u32, PathKind)>,
    /// Vehicles that entered the world.
    pub spawned: u64,
    /// Overlaps between two other vehicles (entries).
    pub traffic_collisions: u64,
    /// Crossings the ego completed, with the time of each.
    pub crossing_times_s: Vec<f64>,
    /// Distance the ego drove, metres.
    pub distance_m: f64,
    /// Ticks on which the ego had no planned point (it kept its speed).
    pub starved_ticks: u64,
    /// Set on the step the ego was put back at the start of its approach.
    pub teleported: bool,
    /// Finished tracks (recorded only by a training world).
    pub tracks: Vec<TrainingTrack>,
    recording: Option<BTreeMap<u32, TrainingTrack>>,
    next_arrival_s: [f64; 4],
    pending: [u32; 4],
    next_id: u32,
    overlapping: BTreeSet<(u32, u32)>,
    idm: IdmSpec,
    sensors: SensorSpec,
    rng: ChaCha8Rng,
    ticks: u64,
}

fn exponential(rng: &mut ChaCha8Rng, rate_per_s: f64) -> f64 {
    if rate_per_s <= 0.0 {
        return f64::INFINITY;
    }
    let u: f64 = rng.random_range(0.0..1.0);
    -(1.0 - u).ln() / rate_per_s
}

/// IDM acceleration towards `v0` with an optional obstacle `gap_m` ahead closing at `closing_mps`.
fn idm_accel(idm: &IdmSpec, speed_mps: f64, v0_mps: f64, obstacle: Option<(f64, f64)>) -> f64 {
    let a = idm.max_accel_mps2.get();
    let b = idm.comfortable_decel_mps2.get();
    let free = 1.0 - (speed_mps / v0_mps.max(0.1)).powf(idm.exponent.get());
    let interaction = obstacle.map_or(0.0, |(gap_m, closing_mps)| {
        let desired = idm.min_gap_m.get()
            + (speed_mps * idm.time_gap_s.get() + speed_mps * closing_mps / (2.0 * (a * b).sqrt())).max(0.0);
        (desired / gap_m.max(0.1)).powi(2)
    });
    a * (free - interaction)
}

impl IntersectionWorld {
    /// A world for `spec`; `seed` seeds its stream; `ego` places the ego (`None` trains).
    pub fn new(
        spec: &IntersectionSpec,
        geometry: Arc<JunctionGeometry>,
        seed: u64,
        ego: Option<(f64, f64)>,
        idm: IdmSpec,
        sensors: SensorSpec,
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut next_arrival_s = [0.0; 4];
        for (slot, approach) in next_arrival_s.iter_mut().zip(Approach::ALL) {
            *slot = exponential(&mut rng, spec.arrivals_per_min.of(approach) / 60.0);
        }
        let ego = ego.map(|(length_m, width_m)| {
            let route = route_of(spec, 0);
            let s_m = 0.5 * length_m;
            IntersectionEgo {
                active: true,
                crossing: 0,
                route,
                s_m,
                speed_mps: spec.ego.start_speed_mps.get(),
                accel_mps2: 0.0,
                pose: geometry.path(route).pose_at(s_m),
                length_m,
                width_m,
            }
        });
        let recording = ego.is_none().then(BTreeMap::new);
        Self {
            geometry,
            spec: spec.clone(),
            cars: Vec::new(),
            ego,
            now: Stamp::ZERO,
            entered: Vec::new(),
            spawned: 0,
            traffic_collisions: 0,
            crossing_times_s: Vec::new(),
            distance_m: 0.0,
            starved_ticks: 0,
            teleported: false,
            tracks: Vec::new(),
            recording,
            next_arrival_s,
            pending: [0; 4],
            next_id: 1,
            overlapping: BTreeSet::new(),
            idm,
            sensors,
            rng,
            ticks: 0,
        }
    }

    /// The world of an intersection scenario (with the ego), on the run's seed.
    pub fn for_scenario(loaded: &LoadedScenario) -> Result<Self, WorldError> {
        let scenario = &loaded.scenario;
        let spec = intersection_spec(loaded)?;
        let geometry = Arc::new(JunctionGeometry::new(spec));
        Ok(Self::new(
            spec,
            geometry,
            scenario.seed,
            Some((scenario.ego.length_m.get(), scenario.ego.width_m.get())),
            scenario.traffic.idm,
            scenario.sensors,
        ))
    }

    fn path(&self, index: usize) -> &LanePath {
        &self.geometry.paths[index]
    }

    /// The ego's footprint, when it is on the map.
    #[must_use]
    pub fn ego_box(&self) -> Option<OrientedBox> {
        let ego = self.ego.filter(|e| e.active)?;
        Some(OrientedBox::new(ego.pose.position(), ego.pose.heading_rad, ego.length_m, ego.width_m))
    }

    /// A car's footprint.
    #[must_use]
    pub fn car_box(&self, car: &Car) -> OrientedBox {
        let pose = self.path(car.path).pose_at(car.s_m);
        OrientedBox::new(pose.position(), pose.heading_rad, CAR_LENGTH_M, CAR_WIDTH_M)
    }

    /// A car's true position, if it is still in the world.
    #[must_use]
    pub fn car_position(&self, id: u32) -> Option<Vec2> {
        self.cars.iter().find(|c| c.id == id).map(|c| self.path(c.path).pose_at(c.s_m).position())
    }

    /// True when the ego holds its path, as the traffic sees it: pulling away from its stop line,
    /// approaching without braking (deceleration below 0.3 m/s^2) within its stopping distance
    /// plus 10 m, too fast to stop comfortably before the stop line (as the planner judges it,
    /// [`can_stop_before`]), or inside the junction (until its rear is 8 m past it).
    #[must_use]
    pub fn ego_holds(&self) -> bool {
        let Some(ego) = self.ego.filter(|e| e.active) else { return false };
        let path = self.geometry.path(ego.route);
        let front = ego.s_m + 0.5 * ego.length_m;
        let rear = ego.s_m - 0.5 * ego.length_m;
        let to_line_m = path.stop_line_s_m - front;
        // Pulling away from the stop line, approaching without braking within its stopping
        // distance plus 10 m, too fast to stop, or inside: what the traffic sees as entering.
        let pulling_away = to_line_m <= STOP_MARGIN_M + 1.0 && ego.accel_mps2 > 0.05;
        let stopping_m = ego.speed_mps * ego.speed_mps / (2.0 * EGO_COMFORT_DECEL_MPS2) + 0.3 * ego.speed_mps;
        let not_braking = ego.speed_mps > 0.5 && ego.accel_mps2 > -0.3 && to_line_m <= stopping_m + 10.0;
        let committed = pulling_away
            || not_braking
            || (ego.speed_mps > 0.5 && !can_stop_before(path, ego.s_m, ego.speed_mps, ego.length_m))
            || front >= path.stop_line_s_m;
        committed && rear <= path.box_exit_s_m + RELEASE_AFTER_M
    }

    /// Advances one tick; the ego follows `plan` (when it is for the current crossing).
    pub fn step(&mut self, plan: Option<&IntersectionPlan>) {
        let next = self.now + Duration::from_secs_f64(TICK_S);
        let now_s = self.now.as_secs_f64();
        self.entered.clear();
        self.teleported = false;
        self.arrivals(now_s);
        self.grant(now_s);
        self.move_cars();
        self.move_ego(plan, next);
        self.count_traffic_collisions();
        self.now = next;
        self.ticks += 1;
        if self.recording.is_some() && self.ticks.is_multiple_of(5) {
            self.record_tracks();
        }
    }

    fn arrivals(&mut self, now_s: f64) {
        for (a, approach) in Approach::ALL.into_iter().enumerate() {
            let rate_per_s = self.spec.arrivals_per_min.of(approach) / 60.0;
            while self.next_arrival_s[a] <= now_s {
                self.pending[a] += 1;
                let gap = exponential(&mut self.rng, rate_per_s).max(self.spec.min_headway_s.get());
                self.next_arrival_s[a] += gap;
            }
            if self.pending[a] == 0 {
                continue;
            }
            // Space at the entry: nothing of this approach within 12 m of the path's start.
            let mut nearest: Option<(f64, f64)> = None;
            for car in &self.cars {
                if self.geometry.paths[car.path].kind.approach == approach {
                    let rear = car.s_m - 0.5 * CAR_LENGTH_M;
                    if nearest.is_none_or(|(s, _)| rear < s) {
                        nearest = Some((rear, car.speed_mps));
                    }
                }
            }
            if let Some(ego) = self.ego.filter(|e| e.active && e.route.approach == approach) {
                let rear = ego.s_m - 0.5 * ego.length_m;
                if nearest.is_none_or(|(s, _)| rear < s) {
                    nearest = Some((rear, ego.speed_mps));
                }
            }
            if nearest.is_some_and(|(rear, _)| rear < 12.0 + CAR_LENGTH_M) {
                continue;
            }
            self.pending[a] -= 1;
            let mix = self.spec.mix;
            let u: f64 = self.rng.random_range(0.0..1.0);
            let turn = if u < mix.left.get() {
                Turn::Left
            } else if u < mix.left.get() + mix.straight.get() {
                Turn::Straight
            } else {
                Turn::Right
            };
            let limit = self.spec.speed_limit_mps.get();
            let (low, high) =
                (self.spec.traffic_speed_min_mps.get().min(limit), self.spec.traffic_speed_max_mps.get().min(limit));
            let desired_mps = if high > low { self.rng.random_range(low..high) } else { low };
            let speed_mps = match nearest {
                Some((rear, speed)) if rear < 50.0 => desired_mps.min(speed),
                _ => desired_mps,
            };
            let kind = PathKind { approach, turn };
            self.cars.push(Car {
                id: self.next_id,
                path: kind.index(),
                s_m: 0.5 * CAR_LENGTH_M,
                speed_mps,
                accel_mps2: 0.0,
                desired_mps,
                granted: false,
                requested_at_s: None,
            });
            self.next_id += 1;
            self.spawned += 1;
        }
    }

    fn grant(&mut self, now_s: f64) {
        let mut holders: Vec<usize> = self
            .cars
            .iter()
            .filter(|c| c.granted && c.s_m - 0.5 * CAR_LENGTH_M <= self.path(c.path).box_exit_s_m + RELEASE_AFTER_M)
            .map(|c| c.path)
            .collect();
        if self.ego_holds()
            && let Some(ego) = self.ego
        {
            holders.push(ego.route.index());
        }
        // The ego waiting ahead on an approach blocks grants behind it (they would hold while stuck).
        let ego_waiting = self.ego.filter(|e| {
            e.active && e.s_m + 0.5 * e.length_m < self.geometry.path(e.route).stop_line_s_m && !self.ego_holds()
        });
        // A grant is given back while the vehicle is still before its stop line and something
        // ungranted (a vehicle, or the ego waiting) is ahead of it on its approach: it would hold
        // the junction while stuck.
        let snapshot = self.cars.clone();
        for car in self.cars.iter_mut().filter(|c| c.granted) {
            let path = &self.geometry.paths[car.path];
            if car.s_m + 0.5 * CAR_LENGTH_M >= path.stop_line_s_m {
                continue;
            }
            let stuck_behind_car = snapshot.iter().any(|other| {
                !other.granted
                    && self.geometry.paths[other.path].kind.approach == path.kind.approach
                    && other.s_m > car.s_m
            });
            let stuck_behind_ego =
                ego_waiting.is_some_and(|e| e.route.approach == path.kind.approach && e.s_m > car.s_m);
            if stuck_behind_car || stuck_behind_ego {
                car.granted = false;
            }
        }
        holders.clear();
        holders.extend(
            self.cars
                .iter()
                .filter(|c| c.granted && c.s_m - 0.5 * CAR_LENGTH_M <= self.path(c.path).box_exit_s_m + RELEASE_AFTER_M)
                .map(|c| c.path),
        );
        if self.ego_holds()
            && let Some(ego) = self.ego
        {
            holders.push(ego.route.index());
        }
        let mut requests: Vec<(f64, u32, usize)> = Vec::new();
        for (index, car) in self.cars.iter_mut().enumerate() {
            let path = &self.geometry.paths[car.path];
            let to_line_m = path.stop_line_s_m - (car.s_m + 0.5 * CAR_LENGTH_M);
            let braking_m = car.speed_mps * car.speed_mps / (2.0 * self.idm.comfortable_decel_mps2.get()) + 12.0;
            if !car.granted && to_line_m <= braking_m {
                let at = *car.requested_at_s.get_or_insert(now_s);
                requests.push((at, car.id, index));
            }
        }
        requests.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for (_, _, index) in requests {
            let car = self.cars[index];
            let kind = self.path(car.path).kind;
            let conflicting = holders.iter().any(|h| self.geometry.conflicts[car.path][*h]);
            let blocked_ahead = self.cars.iter().any(|other| {
                other.id != car.id
                    && !other.granted
                    && self.path(other.path).kind.approach == kind.approach
                    && other.s_m > car.s_m
            });
            let behind_ego = ego_waiting.is_some_and(|e| e.route.approach == kind.approach && e.s_m > car.s_m);
            if !conflicting && !blocked_ahead && !behind_ego {
                self.cars[index].granted = true;
                holders.push(car.path);
            }
        }
    }

    /// Gap to and speed of the nearest vehicle ahead of a body on `path` at `s_m` (same approach
    /// before the leader has left the junction, or the same exit lane once the leader reached it).
    fn leader(&self, id: u32, path_index: usize, s_m: f64) -> Option<(f64, f64)> {
        let path = self.path(path_index);
        let mut best: Option<(f64, f64)> = None;
        let mut consider = |other_path: usize, other_s: f64, other_speed: f64, other_length: f64| {
            let other = self.path(other_path);
            let gap = if other.kind.approach == path.kind.approach {
                (other_s > s_m && other_s - 0.5 * other_length < other.box_exit_s_m + 2.0)
                    .then_some(other_s - s_m - 0.5 * (CAR_LENGTH_M + other_length))
            } else if other.kind.exit() == path.kind.exit() {
                let (mine, theirs) = (s_m - path.box_exit_s_m, other_s - other.box_exit_s_m);
                (theirs > mine && theirs > -5.0 && mine > -30.0)
                    .then_some(theirs - mine - 0.5 * (CAR_LENGTH_M + other_length))
            } else {
                None
            };
            if let Some(gap) = gap
                && best.is_none_or(|(g, _)| gap < g)
            {
                best = Some((gap, other_speed));
            }
        };
        for car in &self.cars {
            if car.id != id {
                consider(car.path, car.s_m, car.speed_mps, CAR_LENGTH_M);
            }
        }
        if let Some(ego) = self.ego.filter(|e| e.active) {
            consider(ego.route.index(), ego.s_m, ego.speed_mps, ego.length_m);
        }
        best
    }

    fn move_cars(&mut self) {
        let mut accels = Vec::with_capacity(self.cars.len());
        for car in &self.cars {
            let path = self.path(car.path);
            let v0 = car.desired_mps.min(path.speed_limit_at(car.s_m));
            let mut accel = idm_accel(&self.idm, car.speed_mps, v0, None);
            if let Some((gap_m, speed_mps)) = self.leader(car.id, car.path, car.s_m) {
                accel = accel.min(idm_accel(&self.idm, car.speed_mps, v0, Some((gap_m, car.speed_mps - speed_mps))));
            }
            if !car.granted {
                let gap_m = path.stop_line_s_m - STOP_MARGIN_M - (car.s_m + 0.5 * CAR_LENGTH_M);
                if gap_m > -1.0 {
                    accel = accel.min(idm_accel(&self.idm, car.speed_mps, v0, Some((gap_m.max(0.05), car.speed_mps))));
                }
            }
            accels.push(accel.clamp(-9.0, self.idm.max_accel_mps2.get()));
        }
        let mut finished = Vec::new();
        for (car, accel) in self.cars.iter_mut().zip(accels) {
            let path = &self.geometry.paths[car.path];
            let front_before = car.s_m + 0.5 * CAR_LENGTH_M;
            let mut speed = car.speed_mps + accel * TICK_S;
            car.accel_mps2 = accel;
            if speed < 0.0 {
                speed = 0.0;
                car.accel_mps2 = 0.0;
            }
            car.s_m += 0.5 * (car.speed_mps + speed) * TICK_S;
            car.speed_mps = speed;
            let front_after = car.s_m + 0.5 * CAR_LENGTH_M;
            if front_before < path.stop_line_s_m && front_after >= path.stop_line_s_m {
                self.entered.push((car.id, path.kind));
            }
            if car.s_m >= path.length_m() - 0.1 {
                finished.push(car.id);
            }
        }
        if !finished.is_empty() {
            self.cars.retain(|c| !finished.contains(&c.id));
            if let Some(recording) = &mut self.recording {
                for id in finished {
                    if let Some(track) = recording.remove(&id) {
                        self.tracks.push(track);
                    }
                }
            }
        }
    }

    fn move_ego(&mut self, plan: Option<&IntersectionPlan>, next: Stamp) {
        let Some(mut ego) = self.ego else { return };
        if !ego.active {
            // Back to the start of the approach once there is room (and crossings are left).
            if ego.crossing < self.spec.crossings {
                let approach = ego.route.approach;
                let clear = self
                    .cars
                    .iter()
                    .all(|c| self.path(c.path).kind.approach != approach || c.s_m - 0.5 * CAR_LENGTH_M > 25.0);
                if clear {
                    ego.route = route_of(&self.spec, ego.crossing);
                    ego.s_m = 0.5 * ego.length_m;
                    ego.speed_mps = self.spec.ego.start_speed_mps.get();
                    ego.accel_mps2 = 0.0;
                    ego.pose = self.geometry.path(ego.route).pose_at(ego.s_m);
                    ego.active = true;
                    self.teleported = true;
                }
            }
            self.ego = Some(ego);
            return;
        }
        let state = plan.filter(|p| p.crossing == ego.crossing).and_then(|p| p.state_at(next));
        match state {
            Some((s_m, speed_mps, accel_mps2)) => {
                ego.s_m = s_m;
                ego.speed_mps = speed_mps;
                ego.accel_mps2 = accel_mps2;
            }
            None => {
                self.starved_ticks += 1;
                ego.s_m += ego.speed_mps * TICK_S;
                ego.accel_mps2 = 0.0;
            }
        }
        let path = self.geometry.path(ego.route);
        let pose = path.pose_at(ego.s_m);
        self.distance_m += pose.position().distance(ego.pose.position());
        ego.pose = pose;
        if ego.s_m >= path.length_m() - 0.5 {
            self.crossing_times_s.push(next.as_secs_f64());
            ego.active = false;
            ego.crossing += 1;
        }
        self.ego = Some(ego);
    }

    fn count_traffic_collisions(&mut self) {
        let boxes: Vec<(u32, OrientedBox)> = self.cars.iter().map(|c| (c.id, self.car_box(c))).collect();
        let mut now_overlapping = BTreeSet::new();
        for i in 0..boxes.len() {
            for j in (i + 1)..boxes.len() {
                if boxes[i].1.overlaps(&boxes[j].1) {
                    let pair = (boxes[i].0.min(boxes[j].0), boxes[i].0.max(boxes[j].0));
                    if !self.overlapping.contains(&pair) {
                        self.traffic_collisions += 1;
                    }
                    now_overlapping.insert(pair);
                }
            }
        }
        self.overlapping = now_overlapping;
    }

    fn record_tracks(&mut self) {
        let sigma = self.sensors.object_sigma_m.get();
        let noise = Normal::new(0.0, sigma).expect("sigma is finite and non-negative");
        let observed: Vec<(u32, PathKind, Vec2, f64)> = self
            .cars
            .iter()
            .map(|c| {
                let path = self.path(c.path);
                (c.id, path.kind, path.pose_at(c.s_m).position(), c.speed_mps)
            })
            .collect();
        let Some(recording) = &mut self.recording else { return };
        for (id, kind, position, speed) in observed {
            let measured = position + Vec2::new(noise.sample(&mut self.rng), noise.sample(&mut self.rng));
            let track = recording.entry(id).or_insert_with(|| TrainingTrack {
                kind,
                points: Vec::new(),
                speeds_mps: Vec::new(),
            });
            if track.points.last().is_none_or(|last| last.distance(measured) >= TRACK_SPACING_M) {
                track.points.push(measured);
                track.speeds_mps.push(speed);
            }
        }
    }

    /// Ids of the vehicles whose footprint overlaps the ego's.
    #[must_use]
    pub fn ego_collisions(&self) -> Vec<u32> {
        let Some(ego_box) = self.ego_box() else { return Vec::new() };
        self.cars.iter().filter(|c| ego_box.overlaps(&self.car_box(c))).map(|c| c.id).collect()
    }

    /// The smallest distance between the ego's box and another vehicle's (0 on overlap; infinity
    /// with nobody within 20 m), metres.
    #[must_use]
    pub fn ego_min_gap_m(&self) -> f64 {
        let Some(ego_box) = self.ego_box() else { return f64::INFINITY };
        self.cars
            .iter()
            .map(|c| self.car_box(c))
            .filter(|b| b.center.distance(ego_box.center) < 20.0)
            .map(|b| box_distance(&ego_box, &b))
            .fold(f64::INFINITY, f64::min)
    }

    /// The object list: other vehicles within range of the ego, with position noise; `s_m` and
    /// `d_m` are 0 (there is no road frame at a junction).
    pub fn object_list(&mut self) -> ObjectList {
        let range = self.sensors.object_range_m.get();
        let sigma = self.sensors.object_sigma_m.get();
        let noise = Normal::new(0.0, sigma).expect("sigma is finite and non-negative");
        let centre = self.ego.map_or(Vec2::ZERO, |e| e.pose.position());
        let mut objects = Vec::new();
        for car in &self.cars {
            let pose = self.geometry.paths[car.path].pose_at(car.s_m);
            if pose.position().distance(centre) > range {
                continue;
            }
            let measured = pose.position() + Vec2::new(noise.sample(&mut self.rng), noise.sample(&mut self.rng));
            let velocity = pose.direction() * car.speed_mps;
            objects.push(TrackedObject {
                id: car.id,
                x_m: measured.x,
                y_m: measured.y,
                vx_mps: velocity.x,
                vy_mps: velocity.y,
                s_m: 0.0,
                d_m: 0.0,
                length_m: CAR_LENGTH_M,
                width_m: CAR_WIDTH_M,
            });
        }
        ObjectList { stamp: self.now, objects }
    }
}

/// True when a vehicle of `length_m` with its centre at `s_m` on `path`, at `speed_mps`, can
/// still stop (at 2.5 m/s^2, after 0.3 s of build-up) with its front 1 m before the stop line.
#[must_use]
pub fn can_stop_before(path: &LanePath, s_m: f64, speed_mps: f64, length_m: f64) -> bool {
    let stopping_m = speed_mps * speed_mps / (2.0 * EGO_COMFORT_DECEL_MPS2) + 0.3 * speed_mps;
    stopping_m <= path.stop_line_s_m - STOP_MARGIN_M - 0.5 * length_m - s_m + 1.0
}

/// The distance between two boxes (0 when they overlap), metres.
#[must_use]
pub fn box_distance(a: &OrientedBox, b: &OrientedBox) -> f64 {
    if a.overlaps(b) {
        return 0.0;
    }
    let segment_distance = |p: Vec2, from: Vec2, to: Vec2| {
        let d = to - from;
        let f = if d.length_squared() > 0.0 { ((p - from).dot(d) / d.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
        p.distance(from + d * f)
    };
    let edges = |c: [Vec2; 4]| [(c[0], c[1]), (c[1], c[2]), (c[2], c[3]), (c[3], c[0])];
    let (ca, cb) = (a.corners(), b.corners());
    let mut best = f64::INFINITY;
    for p in ca {
        for (from, to) in edges(cb) {
            best = best.min(segment_distance(p, from, to));
        }
    }
    for p in cb {
        for (from, to) in edges(ca) {
            best = best.min(segment_distance(p, from, to));
        }
    }
    best
}

fn intersection_spec(loaded: &LoadedScenario) -> Result<&IntersectionSpec, WorldError> {
    loaded
        .scenario
        .intersection
        .as_ref()
        .ok_or_else(|| WorldError::Road("the scenario has no intersection section".into()))
}

/// The learned prediction model: the clustering of the training tracks, each cluster's label and
/// mean speed along its prototype.
#[derive(Debug, Clone)]
pub struct LearnedModel {
    /// The clustering.
    pub clustering: Clustering,
    /// Each cluster's label: its members' most common true path.
    pub labels: Vec<PathKind>,
    /// Each cluster's mean speed at each prototype point, m/s.
    pub speeds_mps: Vec<Vec<f64>>,
    /// Each prototype's arc length at each point, metres.
    pub arcs_m: Vec<Vec<f64>>,
    /// Tracks trained on.
    pub tracks: usize,
    /// Fraction of tracks in a cluster labelled with their own path.
    pub purity: f64,
}

impl LearnedModel {
    /// Mean speed of cluster `k` at arc length `arc_m` of its prototype, m/s.
    #[must_use]
    pub fn speed_at(&self, k: usize, arc_m: f64) -> f64 {
        let (Some(arcs), Some(speeds)) = (self.arcs_m.get(k), self.speeds_mps.get(k)) else { return 0.0 };
        interpolate(arcs, speeds, arc_m)
    }
}

fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    if xs.is_empty() {
        return 0.0;
    }
    let after = xs.partition_point(|v| *v < x);
    if after == 0 {
        return ys[0];
    }
    if after >= xs.len() {
        return ys[ys.len() - 1];
    }
    let (x0, x1) = (xs[after - 1], xs[after]);
    let f = if x1 > x0 { (x - x0) / (x1 - x0) } else { 0.0 };
    ys[after - 1] + (ys[after] - ys[after - 1]) * f
}

fn cumulative(points: &[Vec2]) -> Vec<f64> {
    let mut arcs = Vec::with_capacity(points.len());
    let mut total = 0.0;
    for (i, p) in points.iter().enumerate() {
        if i > 0 {
            total += points[i - 1].distance(*p);
        }
        arcs.push(total);
    }
    arcs
}

/// Seed of the training stream: the run's seed mixed so that the two streams never coincide.
fn training_seed(seed: u64) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x7472_6169_6E69_6E67
}

/// Points per resampled training track.
const RESAMPLE_POINTS: usize = 48;

/// Simulates the scenario's traffic without the ego for `training_s` on the training seed
/// stream, records every finished track (observed positions with the sensor noise), clusters the
/// tracks and labels each cluster. Fails when there are too few tracks to learn from.
pub fn train(loaded: &LoadedScenario, geometry: &Arc<JunctionGeometry>) -> Result<LearnedModel, String> {
    let scenario = &loaded.scenario;
    let spec = scenario.intersection.as_ref().ok_or("the scenario has no intersection section")?;
    let mut world = IntersectionWorld::new(
        spec,
        Arc::clone(geometry),
        training_seed(scenario.seed),
        None,
        scenario.traffic.idm,
        scenario.sensors,
    );
    let ticks = (spec.training_s.get() / TICK_S).round() as u64;
    for _ in 0..ticks {
        world.step(None);
    }
    let tracks: Vec<TrainingTrack> = world.tracks.into_iter().filter(|t| t.points.len() >= 2).collect();
    if tracks.len() < 12 {
        return Err(format!(
            "training recorded {} tracks in {} s: too few to learn from (raise training_s or arrivals_per_min)",
            tracks.len(),
            spec.training_s.get()
        ));
    }
    let trajectories: Vec<Vec<Vec2>> = tracks.iter().map(|t| t.points.clone()).collect();
    let config = ClusteringConfig { resample_points: RESAMPLE_POINTS, merge_threshold_m: spec.merge_threshold_m.get() };
    let clustering = cluster_trajectories(&trajectories, &config).map_err(|e| e.to_string())?;
    let mut labels = Vec::with_capacity(clustering.clusters.len());
    let mut speeds_mps = Vec::with_capacity(clustering.clusters.len());
    let mut arcs_m = Vec::with_capacity(clustering.clusters.len());
    let mut pure = 0usize;
    for cluster in &clustering.clusters {
        let mut counts: BTreeMap<PathKind, usize> = BTreeMap::new();
        for member in &cluster.members {
            *counts.entry(tracks[*member].kind).or_default() += 1;
        }
        let (label, count) = counts
            .iter()
            .max_by_key(|(kind, count)| (**count, std::cmp::Reverse(**kind)))
            .map_or((PathKind { approach: Approach::South, turn: Turn::Straight }, 0), |(kind, count)| (*kind, *count));
        pure += count;
        labels.push(label);
        let arcs = cumulative(&cluster.prototype);
        let total = arcs.last().copied().unwrap_or(0.0).max(1e-9);
        let mut sums = vec![0.0; arcs.len()];
        for member in &cluster.members {
            let track = &tracks[*member];
            let track_arcs = cumulative(&track.points);
            let track_total = track_arcs.last().copied().unwrap_or(0.0);
            for (sum, arc) in sums.iter_mut().zip(&arcs) {
                *sum += interpolate(&track_arcs, &track.speeds_mps, arc / total * track_total);
            }
        }
        let scale = 1.0 / cluster.members.len().max(1) as f64;
        speeds_mps.push(sums.iter().map(|s| s * scale).collect());
        arcs_m.push(arcs);
    }
    let count = tracks.len();
    Ok(LearnedModel { clustering, labels, speeds_mps, arcs_m, tracks: count, purity: pure as f64 / count as f64 })
}

struct Track {
    points: Vec<Vec2>,
    last_seen: Stamp,
}

/// The prediction stage: per object, its track so far (a point per 0.5 m of travel), the belief
/// over the learned clusters from the track's last 30 m ([`PrototypeMatcher`]), and for each cluster with at least 2 %
/// (at most four, renormalised to sum to 1) the prototype's continuation from the object,
/// timed by the cluster's learned speed profile blended from the object's measured speed
/// (the difference decays with a 1.5 s time constant).
pub struct ClusterPrediction {
    model: Arc<LearnedModel>,
    matcher: PrototypeMatcher,
    tracks: BTreeMap<u32, Track>,
    horizon_s: f64,
    belief: Vec<f64>,
    log_priors: Vec<f64>,
}

impl ClusterPrediction {
    /// The stage for a learned model.
    #[must_use]
    pub fn new(model: Arc<LearnedModel>, sigma_m: f64, horizon_s: f64) -> Self {
        let matcher =
            PrototypeMatcher::new(&model.clustering, MatcherConfig { compare_points: 40, sigma_m: sigma_m.max(0.05) });
        let total: usize = model.clustering.clusters.iter().map(|c| c.members.len()).sum();
        let log_priors =
            model.clustering.clusters.iter().map(|c| (c.members.len() as f64 / total.max(1) as f64).ln()).collect();
        Self { model, matcher, tracks: BTreeMap::new(), horizon_s, belief: Vec::new(), log_priors }
    }

    fn hypothesis(
        &self,
        k: usize,
        partial: &[Vec2],
        object: &TrackedObject,
        stamp: Stamp,
        probability: f64,
    ) -> PredictedTrajectory {
        let continuation = self.matcher.continuation(k, partial);
        let arcs = cumulative(&continuation);
        let length_m = arcs.last().copied().unwrap_or(0.0);
        let start_arc_m =
            self.matcher.prototype(k).map_or(0.0, |p| projected_arc_length(p, partial[partial.len() - 1]));
        let speed_now = object.speed_mps();
        let offset = speed_now - self.model.speed_at(k, start_arc_m);
        let steps = (self.horizon_s / PREDICTION_STEP_S).round() as usize;
        let mut points = Vec::with_capacity(steps + 1);
        let mut along_m = 0.0;
        for n in 0..=steps {
            let t_s = n as f64 * PREDICTION_STEP_S;
            let speed_mps = (self.model.speed_at(k, start_arc_m + along_m) + offset * (-t_s / 1.5).exp()).max(0.0);
            let position = point_along(&continuation, &arcs, along_m);
            points.push(PredictedPoint {
                stamp: stamp + Duration::from_secs_f64(t_s),
                x_m: position.x,
                y_m: position.y,
                s_m: along_m,
                d_m: 0.0,
                speed_mps,
                sigma_m: 0.3 + 0.5 * t_s,
            });
            if along_m >= length_m {
                break;
            }
            along_m = (along_m + speed_mps * PREDICTION_STEP_S).min(length_m);
        }
        PredictedTrajectory { maneuver: Maneuver::Prototype(k as u32), probability, points }
    }
}

fn point_along(points: &[Vec2], arcs: &[f64], along_m: f64) -> Vec2 {
    if points.is_empty() {
        return Vec2::ZERO;
    }
    let after = arcs.partition_point(|a| *a < along_m);
    if after == 0 {
        return points[0];
    }
    if after >= points.len() {
        return points[points.len() - 1];
    }
    let span = arcs[after] - arcs[after - 1];
    let f = if span > 0.0 { (along_m - arcs[after - 1]) / span } else { 0.0 };
    points[after - 1].lerp(points[after], f)
}

impl Stage for ClusterPrediction {
    type Input = ObjectList;
    type Output = Arc<Predictions>;
    fn step(&mut self, input: ObjectList) -> Arc<Predictions> {
        let forget_before = Stamp::from_nanos(input.stamp.nanos - 1_000_000_000);
        self.tracks.retain(|_, track| track.last_seen >= forget_before);
        let mut objects = Vec::with_capacity(input.objects.len());
        for object in input.objects.iter().filter(|o| o.is_finite()) {
            let position = Vec2::new(object.x_m, object.y_m);
            let track =
                self.tracks.entry(object.id).or_insert_with(|| Track { points: Vec::new(), last_seen: input.stamp });
            track.last_seen = input.stamp;
            if track.points.last().is_none_or(|last| last.distance(position) >= TRACK_SPACING_M) {
                track.points.push(position);
            }
            // The recent part of the track: the manoeuvre shows there, and the matching does not
            // depend on where the track began.
            let recent = track.points.len().saturating_sub((MATCH_WINDOW_M / TRACK_SPACING_M) as usize);
            let mut partial = track.points[recent..].to_vec();
            if partial.last().is_some_and(|last| *last != position) {
                partial.push(position);
            }
            if partial.len() >= 2 {
                self.matcher.belief_into(&partial, &mut self.belief);
            } else {
                // One point: the priors, gated by the distance to each prototype.
                self.belief.clear();
                for (k, log_prior) in self.log_priors.iter().enumerate() {
                    let distance_m = self.matcher.prototype(k).map_or(f64::INFINITY, |p| {
                        p.iter().map(|q| q.distance(position)).fold(f64::INFINITY, f64::min)
                    });
                    self.belief.push(log_prior - 0.5 * (distance_m / 2.0).powi(2));
                }
                common::gaussian::normalize_log_weights(&mut self.belief);
            }
            let mut ranked: Vec<(usize, f64)> =
                self.belief.iter().copied().enumerate().filter(|(_, p)| p.is_finite()).collect();
            ranked.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            let mut kept: Vec<(usize, f64)> = ranked.iter().copied().filter(|(_, p)| *p >= 0.02).take(4).collect();
            if kept.is_empty() {
                kept = ranked.into_iter().take(1).map(|(k, _)| (k, 1.0)).collect();
            }
            let total: f64 = kept.iter().map(|(_, p)| p).sum();
            let trajectories = kept
                .iter()
                .map(|(k, p)| {
                    let probability = if total > 0.0 { p / total } else { 1.0 / kept.len() as f64 };
                    self.hypothesis(*k, &partial, object, input.stamp, probability)
                })
                .collect();
            objects.push(ObjectPrediction { object: *object, trajectories });
        }
        let health = if self.model.clustering.clusters.is_empty() {
            Health::degraded("no clusters learned")
        } else {
            Health::Nominal
        };
        Arc::new(Predictions { stamp: input.stamp, objects, health })
    }
}

/// The planner's input: the ego's state on its route (the world's truth; this run has no
/// localization) and the latest predictions.
#[derive(Debug, Clone)]
pub struct IntersectionPlanInput {
    /// Time of the state.
    pub stamp: Stamp,
    /// The crossing under way.
    pub crossing: usize,
    /// The ego's route.
    pub route: PathKind,
    /// Arc length of the ego's centre along the route, metres.
    pub s_m: f64,
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Acceleration, m/s^2.
    pub accel_mps2: f64,
    /// The latest predictions.
    pub predictions: Arc<Predictions>,
}

/// The planner's output: a speed profile along the route every 0.02 s from `stamp`.
#[derive(Debug, Clone, PartialEq)]
pub struct IntersectionPlan {
    /// The crossing it is for.
    pub crossing: usize,
    /// Time of the first sample.
    pub stamp: Stamp,
    /// Arc length of the ego's centre at each sample, metres.
    pub s_m: Vec<f64>,
    /// Speed at each sample, m/s.
    pub speed_mps: Vec<f64>,
    /// Acceleration at each sample, m/s^2.
    pub accel_mps2: Vec<f64>,
    /// The decision behind it.
    pub decision: CrossingDecision,
    /// True once the ego is committed to entering (it no longer reconsiders).
    pub committed: bool,
}

impl IntersectionPlan {
    /// The (arc length, speed, acceleration) the plan prescribes at `time`; `None` outside it.
    #[must_use]
    pub fn state_at(&self, time: Stamp) -> Option<(f64, f64, f64)> {
        let offset_s = time.since(self.stamp).as_secs_f64();
        if offset_s < 0.0 {
            return None;
        }
        let position = offset_s / TICK_S;
        let index = position.floor() as usize;
        if index + 1 >= self.s_m.len() {
            return None;
        }
        let f = position - index as f64;
        let lerp = |v: &[f64]| v[index] + (v[index + 1] - v[index]) * f;
        Some((lerp(&self.s_m), lerp(&self.speed_mps), lerp(&self.accel_mps2)))
    }

    /// The plan as a trajectory on the map along `path` (its route), every 0.1 s and its last
    /// sample: what the recording and the report draw.
    #[must_use]
    pub fn on_map(&self, path: &LanePath) -> common::messages::Trajectory {
        const EVERY_SAMPLES: usize = 5;
        let last = self.s_m.len().saturating_sub(1);
        let points = (0..self.s_m.len())
            .filter(|k| k % EVERY_SAMPLES == 0 || *k == last)
            .map(|k| {
                let pose = path.pose_at(self.s_m[k]);
                common::messages::TrajectoryPoint {
                    stamp: self.stamp + Duration::from_secs_f64(k as f64 * TICK_S),
                    x_m: pose.x_m,
                    y_m: pose.y_m,
                    heading_rad: pose.heading_rad,
                    speed_mps: self.speed_mps.get(k).copied().unwrap_or(0.0),
                    accel_mps2: self.accel_mps2.get(k).copied().unwrap_or(0.0),
                    curvature_1pm: 0.0,
                }
            })
            .collect();
        common::messages::Trajectory { stamp: self.stamp, points, health: Health::Nominal }
    }
}

/// One simulated speed profile along a path.
struct Profile {
    s_m: Vec<f64>,
    speed_mps: Vec<f64>,
    accel_mps2: Vec<f64>,
}

/// The ego's speed profile: the path's speed limit tracked by IDM's free-road term, IDM braking
/// for a leader (assumed at constant speed) and for a standing target at `stop_at_m`, the
/// acceleration jerk-limited and the braking faded near standstill, every 0.02 s for `horizon_s`.
fn simulate_profile(
    path: &LanePath,
    start: (f64, f64, f64),
    stop_at_m: Option<f64>,
    leader: Option<(f64, f64)>,
    horizon_s: f64,
) -> Profile {
    let steps = (horizon_s / TICK_S).round() as usize;
    let (mut s, mut v, mut a) = start;
    let mut profile = Profile {
        s_m: Vec::with_capacity(steps + 1),
        speed_mps: Vec::with_capacity(steps + 1),
        accel_mps2: Vec::with_capacity(steps + 1),
    };
    let s_start = s;
    let idm = |v: f64, v0: f64, gap: f64, closing: f64, min_gap: f64| {
        let desired =
            min_gap + (v * 1.2 + v * closing / (2.0 * (EGO_MAX_ACCEL_MPS2 * EGO_COMFORT_DECEL_MPS2).sqrt())).max(0.0);
        EGO_MAX_ACCEL_MPS2 * (1.0 - (v / v0.max(0.1)).powi(4) - (desired / gap.max(0.05)).powi(2))
    };
    for k in 0..=steps {
        profile.s_m.push(s);
        profile.speed_mps.push(v);
        profile.accel_mps2.push(a);
        let t = k as f64 * TICK_S;
        let v0 = path.speed_limit_at(s);
        let mut wanted = EGO_MAX_ACCEL_MPS2 * (1.0 - (v / v0.max(0.1)).powi(4));
        // A lower limit ahead (a turn): the constant deceleration that meets it, aimed half a
        // second of travel early since the jerk limit makes the braking build up gradually.
        let mut ahead_m = 2.0;
        while ahead_m <= 60.0 {
            let limit = path.speed_limit_at(s + ahead_m);
            if limit < v {
                let distance_m = (ahead_m - 0.5 * v).max(0.5);
                wanted = wanted.min((limit * limit - v * v) / (2.0 * distance_m));
            }
            ahead_m += 2.0;
        }
        if let Some(target) = stop_at_m {
            wanted = wanted.min(idm(v, v0, target - s + 0.3, v, 0.3));
        }
        if let Some((gap0, leader_speed)) = leader {
            let gap = gap0 + leader_speed * t - (s - s_start);
            wanted = wanted.min(idm(v, v0, gap, v - leader_speed, 2.0));
        }
        let mut wanted = wanted.clamp(-EGO_MAX_DECEL_MPS2, EGO_MAX_ACCEL_MPS2);
        // Braking fades with the speed, so the car comes to rest without a jerk.
        wanted = wanted.max(-v / 0.6);
        let step = EGO_MAX_JERK_MPS3 * TICK_S;
        a += (wanted - a).clamp(-step, step);
        let mut v_next = v + a * TICK_S;
        if v_next < 0.0 {
            v_next = 0.0;
            a = 0.0;
        }
        s += 0.5 * (v + v_next) * TICK_S;
        v = v_next;
    }
    profile
}

/// The planner stage: decides go or yield with [`decide`] (until committed), then plans the
/// jerk-limited speed profile along the route (to a stop 1 m before the stop line when yielding).
pub struct IntersectionPlanner {
    geometry: Arc<JunctionGeometry>,
    ego_length_m: f64,
    ego_width_m: f64,
    yield_probability: f64,
    margin_s: f64,
    crossing: usize,
    committed: bool,
    last_go: bool,
    swept: BTreeMap<usize, Vec<(f64, OrientedBox)>>,
}

impl IntersectionPlanner {
    /// The planner for a junction and an ego.
    #[must_use]
    pub fn new(geometry: Arc<JunctionGeometry>, spec: &IntersectionSpec, ego_length_m: f64, ego_width_m: f64) -> Self {
        Self {
            geometry,
            ego_length_m,
            ego_width_m,
            yield_probability: spec.yield_probability.get(),
            margin_s: spec.margin_s.get(),
            crossing: usize::MAX,
            committed: false,
            last_go: false,
            swept: BTreeMap::new(),
        }
    }

    /// The predictions without the objects on the ego's own approach lane moving along it (the
    /// leader, which the profile follows, and the vehicles queued behind the ego, which wait for
    /// it): they do not cross its path.
    fn without_own_lane(path: &LanePath, predictions: &Predictions) -> Predictions {
        let objects = predictions
            .objects
            .iter()
            .filter(|prediction| {
                let object = &prediction.object;
                let position = Vec2::new(object.x_m, object.y_m);
                let (along_m, distance_m) = path.project(position, 0.0, path.stop_line_s_m);
                let velocity = Vec2::new(object.vx_mps, object.vy_mps);
                let aligned = velocity.length() < 1.0
                    || velocity.dot(path.pose_at(along_m).direction()) >= 0.7 * velocity.length();
                let on_lane = distance_m <= 1.5 && along_m < path.stop_line_s_m - 0.5 && aligned;
                !on_lane
            })
            .cloned()
            .collect();
        Predictions { stamp: predictions.stamp, objects, health: predictions.health.clone() }
    }

    /// The nearest predicted object ahead on the route (within 1.5 m of it, moving along it or
    /// nearly standing): gap and speed.
    fn leader(&self, path: &LanePath, s_m: f64, predictions: &Predictions, age_s: f64) -> Option<(f64, f64)> {
        let mut best: Option<(f64, f64)> = None;
        for prediction in &predictions.objects {
            let object = &prediction.object;
            let velocity = Vec2::new(object.vx_mps, object.vy_mps);
            let position = Vec2::new(object.x_m, object.y_m) + velocity * age_s;
            let (along_m, distance_m) = path.project(position, s_m, s_m + 60.0);
            if distance_m > 1.5 || along_m <= s_m {
                continue;
            }
            let tangent = path.pose_at(along_m).direction();
            let speed = velocity.length();
            if speed >= 1.0 && velocity.dot(tangent) < 0.7 * speed {
                continue;
            }
            let gap = along_m - s_m - 0.5 * (self.ego_length_m + object.length_m);
            if best.is_none_or(|(g, _)| gap < g) {
                best = Some((gap, speed));
            }
        }
        best
    }
}

impl Stage for IntersectionPlanner {
    type Input = IntersectionPlanInput;
    type Output = Arc<IntersectionPlan>;
    fn step(&mut self, input: IntersectionPlanInput) -> Arc<IntersectionPlan> {
        if input.crossing != self.crossing {
            self.crossing = input.crossing;
            self.committed = false;
            self.last_go = false;
        }
        let geometry = Arc::clone(&self.geometry);
        let path = geometry.path(input.route);
        let (s, v, a) = (input.s_m, input.speed_mps.max(0.0), input.accel_mps2);
        let age_s = input.stamp.since(input.predictions.stamp).as_secs_f64().max(0.0);
        let leader = self.leader(path, s, &input.predictions, age_s);
        let half = 0.5 * self.ego_length_m;
        let stop_target_m = path.stop_line_s_m - STOP_MARGIN_M - half;
        let horizon_s = 10.0;
        let decision = if self.committed || s + half >= path.stop_line_s_m {
            self.committed = true;
            CrossingDecision::Go
        } else {
            let go = simulate_profile(path, (s, v, a), None, leader, horizon_s);
            let now_s = input.stamp.as_secs_f64();
            let time_of = |target: f64| go.s_m.iter().position(|x| *x >= target).map(|k| now_s + k as f64 * TICK_S);
            let (length_m, width_m) = (self.ego_length_m, self.ego_width_m);
            let footprints = self.swept.entry(input.route.index()).or_insert_with(|| {
                let mut boxes = Vec::new();
                let mut at = path.stop_line_s_m - half;
                while at <= path.box_exit_s_m + ZONE_AFTER_M + half {
                    let pose = path.pose_at(at);
                    boxes.push((at, OrientedBox::new(pose.position(), pose.heading_rad, length_m, width_m)));
                    at += 1.0;
                }
                boxes
            });
            // Each footprint is occupied while the ego's centre is within a length of it; one the
            // ego does not reach within the horizon is not part of this crossing window.
            let swept: Vec<SweptBox> = footprints
                .iter()
                .filter_map(|(at, footprint)| {
                    let enter_s = time_of(at - length_m)?;
                    let exit_s = time_of(at + length_m).unwrap_or(now_s + horizon_s);
                    Some(SweptBox { footprint: *footprint, enter_s, exit_s })
                })
                .collect();
            let others = Self::without_own_lane(path, &input.predictions);
            let query = CrossingQuery {
                swept: &swept,
                margin_s: self.margin_s,
                yield_probability: self.yield_probability,
                inflate_m: 0.3,
            };
            let decision = decide(&query, &others);
            let can_stop = can_stop_before(path, s, v, self.ego_length_m);
            let decision = if !can_stop && self.last_go { CrossingDecision::Go } else { decision };
            if decision == CrossingDecision::Go && (!can_stop || s >= stop_target_m - 0.5) {
                self.committed = true;
            }
            decision
        };
        self.last_go = decision == CrossingDecision::Go;
        let stop_at = (decision != CrossingDecision::Go).then_some(stop_target_m);
        let profile = simulate_profile(path, (s, v, a), stop_at, leader, 8.0);
        Arc::new(IntersectionPlan {
            crossing: input.crossing,
            stamp: input.stamp,
            s_m: profile.s_m,
            speed_mps: profile.speed_mps,
            accel_mps2: profile.accel_mps2,
            decision,
            committed: self.committed,
        })
    }
}

/// Scores the prediction against the world's truth: the manoeuvre accuracy at the stop line and
/// the displacement errors of the most probable hypothesis at 1 s and 3 s.
#[derive(Debug, Default)]
pub struct PredictionScorer {
    labels: Vec<PathKind>,
    latest_top: BTreeMap<u32, usize>,
    pending: Vec<Pending>,
    /// Vehicles scored.
    pub scored: u64,
    /// Of which the top cluster had the true path.
    pub correct: u64,
    sums: [f64; 4],
    counts: [u64; 2],
}

#[derive(Debug)]
struct Pending {
    id: u32,
    start: Stamp,
    predicted: Vec<Vec2>,
    errors: Vec<f64>,
}

/// Displacement samples per scored prediction (3 s at 0.1 s).
const SCORED_STEPS: usize = 30;

impl PredictionScorer {
    /// A scorer with the clusters' labels.
    #[must_use]
    pub fn new(labels: Vec<PathKind>) -> Self {
        Self { labels, ..Self::default() }
    }

    /// Takes in a prediction output.
    pub fn on_predictions(&mut self, predictions: &Predictions) {
        for object in &predictions.objects {
            let Some(top) = object.trajectories.iter().max_by(|a, b| a.probability.total_cmp(&b.probability)) else {
                continue;
            };
            if let Maneuver::Prototype(k) = top.maneuver {
                self.latest_top.insert(object.object.id, k as usize);
            }
            let predicted = (1..=SCORED_STEPS)
                .map(|n| {
                    let at = predictions.stamp + Duration::from_secs_f64(n as f64 * PREDICTION_STEP_S);
                    let index = top.points.partition_point(|p| p.stamp < at).min(top.points.len().saturating_sub(1));
                    top.points.get(index).map_or(Vec2::ZERO, |p| Vec2::new(p.x_m, p.y_m))
                })
                .collect();
            self.pending.push(Pending {
                id: object.object.id,
                start: predictions.stamp,
                predicted,
                errors: Vec::new(),
            });
        }
    }

    /// Scores vehicles that entered the junction and due displacement samples after a world step.
    pub fn on_tick(&mut self, world: &IntersectionWorld) {
        for (id, kind) in &world.entered {
            self.scored += 1;
            let top = self.latest_top.get(id).and_then(|k| self.labels.get(*k));
            if top == Some(kind) {
                self.correct += 1;
            }
        }
        let now = world.now;
        let mut finished = Vec::new();
        for (index, pending) in self.pending.iter_mut().enumerate() {
            let next = pending.errors.len() + 1;
            let due = pending.start + Duration::from_secs_f64(next as f64 * PREDICTION_STEP_S);
            if due.nanos > now.nanos + 1_000 {
                continue;
            }
            match world.car_position(pending.id) {
                Some(truth) => pending.errors.push(truth.distance(pending.predicted[next - 1])),
                None => {
                    finished.push(index);
                    continue;
                }
            }
            if pending.errors.len() == SCORED_STEPS {
                finished.push(index);
            }
        }
        for index in finished.into_iter().rev() {
            let pending = self.pending.swap_remove(index);
            self.finish(&pending);
        }
    }

    fn finish(&mut self, pending: &Pending) {
        let one_s = (1.0 / PREDICTION_STEP_S).round() as usize;
        if pending.errors.len() >= one_s {
            self.sums[0] += pending.errors[..one_s].iter().sum::<f64>() / one_s as f64;
            self.sums[1] += pending.errors[one_s - 1];
            self.counts[0] += 1;
        }
        if pending.errors.len() >= SCORED_STEPS {
            self.sums[2] += pending.errors.iter().sum::<f64>() / SCORED_STEPS as f64;
            self.sums[3] += pending.errors[SCORED_STEPS - 1];
            self.counts[1] += 1;
        }
    }

    /// Writes the scores into the report.
    pub fn report_into(&self, report: &mut IntersectionReport) {
        report.vehicles_scored = self.scored;
        report.maneuver_accuracy = if self.scored > 0 { self.correct as f64 / self.scored as f64 } else { 0.0 };
        let mean = |sum: f64, count: u64| if count > 0 { sum / count as f64 } else { 0.0 };
        report.ade_1s_m = mean(self.sums[0], self.counts[0]);
        report.fde_1s_m = mean(self.sums[1], self.counts[0]);
        report.ade_3s_m = mean(self.sums[2], self.counts[1]);
        report.fde_3s_m = mean(self.sums[3], self.counts[1]);
        report.displacement_samples = (self.counts[0], self.counts[1]);
    }
}

/// Trains the model, builds the stages and runs an intersection scenario.
pub fn run_intersection_with_stack(loaded: &LoadedScenario, options: &RunOptions) -> Result<RunOutcome, StackError> {
    let scenario = &loaded.scenario;
    let spec = intersection_spec(loaded)?;
    let world = IntersectionWorld::for_scenario(loaded)?;
    let training_start = crate::runtime::wall_clock_now();
    let model =
        train(loaded, &world.geometry).map_err(|message| StackError::Config { stage: "prediction", message })?;
    let training_wall_s = training_start.elapsed().as_secs_f64();
    let summary = IntersectionReport {
        crossings_required: spec.crossings,
        training_tracks: model.tracks,
        clusters_learned: model.clustering.clusters.len(),
        cluster_purity: model.purity,
        training_wall_s,
        min_gap_m: f64::INFINITY,
        ..IntersectionReport::default()
    };
    let labels = model.labels.clone();
    let model = Arc::new(model);
    let prediction = ClusterPrediction::new(model, spec.matcher_sigma_m.get(), spec.prediction_horizon_s.get());
    let planner = IntersectionPlanner::new(
        Arc::clone(&world.geometry),
        spec,
        scenario.ego.length_m.get(),
        scenario.ego.width_m.get(),
    );
    let intersection = crate::runtime::intersection::Intersection::new(world, summary, labels);
    let stages = crate::runtime::Stages::none().prediction(prediction).trajectory(planner);
    Ok(crate::runtime::run(loaded, intersection, stages, options)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn shipped() -> LoadedScenario {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/intersection.ron");
        crate::scenario::load(&path).unwrap()
    }

    #[test]
    fn traffic_alone_never_collides_and_every_manoeuvre_is_learned() {
        let loaded = shipped();
        let spec = loaded.scenario.intersection.clone().unwrap();
        let geometry = Arc::new(JunctionGeometry::new(&spec));
        let model = train(&loaded, &geometry).unwrap();
        assert_eq!(model.clustering.clusters.len(), 12, "one cluster per approach and manoeuvre");
        assert!(model.purity > 0.99, "purity {}", model.purity);
        let distinct: BTreeSet<PathKind> = model.labels.iter().copied().collect();
        assert_eq!(distinct.len(), 12);
        let mut world =
            IntersectionWorld::new(&spec, geometry, 99, None, loaded.scenario.traffic.idm, loaded.scenario.sensors);
        for _ in 0..(300.0 / TICK_S) as usize {
            world.step(None);
        }
        assert!(world.spawned > 50, "{} vehicles", world.spawned);
        assert_eq!(world.traffic_collisions, 0);
    }

    #[test]
    fn a_recorded_run_writes_every_message_it_counts_and_the_report_streams() {
        let (dir, options) = crate::runtime::recording_options("intersection-record");
        let outcome = run_intersection_with_stack(&shipped(), &options).unwrap();
        assert!(outcome.report.intersection.as_ref().unwrap().completed);
        let (messages, topics) = crate::output::run_log::recorded_topics(&dir.join("run.mcap"));
        assert!(messages > 0);
        assert_eq!(messages, outcome.report.recorded_messages, "the count printed is the count written");
        for topic in ["/map", "/scene", "/ego/pose", "/prediction/status", "/trajectory/status"] {
            assert!(topics.contains(topic), "{topic} in {topics:?}");
        }
        // No localization and no behavior stage at the junction.
        assert!(!topics.contains("/localization/status") && !topics.contains("/behavior/decision"), "{topics:?}");
        // The series: no speed spike where the ego starts its next crossing far from the last.
        let series = std::fs::read_to_string(dir.join("report").join(crate::output::replay::SERIES_FILE)).unwrap();
        for line in series.lines() {
            let value: serde_json::Value = serde_json::from_str(line).unwrap();
            let speed_mps = value["v"].as_f64().unwrap();
            assert!(speed_mps <= 1.05 * outcome.report.max_speed_mps + 0.1, "{line}");
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn the_outline_is_closed_and_its_kerbs_keep_off_the_lanes() {
        let loaded = shipped();
        let spec = loaded.scenario.intersection.clone().unwrap();
        let geometry = JunctionGeometry::new(&spec);
        let lines = geometry.outline(spec.approach_length_m.get());
        // The outline's two halves first and last, four centre lines between them.
        assert_eq!(lines.len(), 6);
        assert!(lines[0].edge && lines[5].edge && lines[1..5].iter().all(|line| !line.edge));
        let (first, last) = (&lines[0].points, &lines[5].points);
        assert!(first.last().unwrap().distance(last[0]) < 3.0 * geometry.lane_width_m, "the halves join");
        assert!(last.last().unwrap().distance(first[0]) < 1e-9, "the outline is closed");
        // Every path's centre stays inside the kerbs (its turns drift 0.15 lanes towards them),
        // apart from the roads' far ends, where the outline closes across the roads.
        let far_m = geometry.half_size_m + spec.approach_length_m.get();
        let kerb_points: Vec<Vec2> = first.iter().chain(last.iter()).copied().collect();
        for path in &geometry.paths {
            for point in path.points.iter().filter(|p| p.x.abs().max(p.y.abs()) < far_m - 1.0) {
                let nearest_m = kerb_points
                    .windows(2)
                    .map(|w| {
                        let (a, b) = (w[0], w[1]);
                        let t = ((*point - a).dot(b - a) / (b - a).dot(b - a).max(1e-12)).clamp(0.0, 1.0);
                        point.distance(a + (b - a) * t)
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!(nearest_m > 0.3 * geometry.lane_width_m, "{:?} at {point:?}: {nearest_m} m", path.kind);
            }
        }
    }

    #[test]
    fn predictions_are_normalised_per_object() {
        let loaded = shipped();
        let spec = loaded.scenario.intersection.clone().unwrap();
        let geometry = Arc::new(JunctionGeometry::new(&spec));
        let model = Arc::new(train(&loaded, &geometry).unwrap());
        let mut stage = ClusterPrediction::new(model, spec.matcher_sigma_m.get(), spec.prediction_horizon_s.get());
        let mut world = IntersectionWorld::for_scenario(&loaded).unwrap();
        let mut checked = 0;
        for tick in 0..(120.0 / TICK_S) as usize {
            world.step(None);
            if tick % 5 == 0 {
                let mut list = world.object_list();
                if tick == 500 {
                    // Bad input is skipped, not propagated.
                    if let Some(first) = list.objects.first_mut() {
                        first.x_m = f64::NAN;
                    }
                }
                let predictions = stage.step(list);
                for object in &predictions.objects {
                    let total: f64 = object.trajectories.iter().map(|t| t.probability).sum();
                    assert!((total - 1.0).abs() < 1e-9, "{total}");
                    assert!(object.trajectories.iter().all(|t| !t.points.is_empty() && t.probability > 0.0));
                    checked += 1;
                }
            }
        }
        assert!(checked > 100, "{checked}");
    }

    // Regression: a vehicle granted while the ego approached, then stuck behind the ego waiting at
    // its stop line, held the junction for ever; the ego waited for the traffic it blocked.
    #[test]
    fn a_grant_is_given_back_behind_the_waiting_ego() {
        let loaded = shipped();
        let mut world = IntersectionWorld::for_scenario(&loaded).unwrap();
        let route = world.ego.unwrap().route;
        let stop_line_s_m = world.geometry.path(route).stop_line_s_m;
        if let Some(ego) = &mut world.ego {
            ego.s_m = stop_line_s_m - STOP_MARGIN_M - 0.5 * ego.length_m;
            ego.speed_mps = 0.0;
            ego.pose = world.geometry.path(route).pose_at(ego.s_m);
        }
        let behind = PathKind { approach: route.approach, turn: Turn::Straight };
        world.cars.push(Car {
            id: 500,
            path: behind.index(),
            s_m: stop_line_s_m - 15.0,
            speed_mps: 0.0,
            accel_mps2: 0.0,
            desired_mps: 10.0,
            granted: true,
            requested_at_s: Some(0.0),
        });
        assert!(!world.ego_holds());
        world.step(None);
        let car = world.cars.iter().find(|c| c.id == 500).unwrap();
        assert!(!car.granted, "the grant is given back while the ego waits ahead");
    }

    #[test]
    fn a_yielding_profile_stops_before_the_line_within_the_comfort_limits() {
        let spec: IntersectionSpec = ron::from_str("IntersectionSpec()").unwrap();
        let geometry = JunctionGeometry::new(&spec);
        let path = geometry.path(PathKind { approach: Approach::South, turn: Turn::Left });
        let target = path.stop_line_s_m - STOP_MARGIN_M - 2.25;
        let profile = simulate_profile(path, (2.25, 11.0, 0.0), Some(target), None, 20.0);
        let last = *profile.s_m.last().unwrap();
        assert!(last <= target + 0.3 && last > target - 3.0, "stopped at {last}, target {target}");
        assert!(*profile.speed_mps.last().unwrap() < 0.05);
        for w in profile.accel_mps2.windows(2) {
            assert!(((w[1] - w[0]) / TICK_S).abs() <= EGO_MAX_JERK_MPS3 + 1e-9);
        }
        assert!(profile.accel_mps2.iter().all(|a| (-EGO_MAX_DECEL_MPS2..=EGO_MAX_ACCEL_MPS2).contains(a)));
        // Going: through the turn below the lateral limit.
        let go = simulate_profile(path, (2.25, 11.0, 0.0), None, None, 20.0);
        assert!(*go.s_m.last().unwrap() > path.box_exit_s_m);
    }
}
