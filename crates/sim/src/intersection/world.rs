//! The simulated junction ([`IntersectionWorld`]): other vehicles arriving on each approach (a
//! Poisson process with a minimum headway), driving their lane paths with IDM car following and a
//! reservation rule at the stop line so that traffic does not collide with itself; the ego
//! following its planned state along its route; the noisy object list; and the training
//! simulation ([`training_tracks`]: the same traffic without the ego on its own seed stream).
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

use super::{Approach, IntersectionSpec, JunctionGeometry, JunctionTurn, LanePath, PathKind, route_of};
use crate::TICK_S;
use crate::spec::{IdmSpec, SensorSpec};
use common::geometry::{OrientedBox, Pose2, Vec2};
use common::messages::{ObjectList, TrackedObject};
use common::time::{Duration, Stamp};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use trajectory::speed_profile::ProfileLimits;

/// Length of the other vehicles, metres.
const CAR_LENGTH_M: f64 = 4.5;
/// Width of the other vehicles, metres.
const CAR_WIDTH_M: f64 = 1.8;
/// The ego's comfortable deceleration (its commitment point and the traffic's view of it), m/s^2.
pub const EGO_COMFORT_DECEL_MPS2: f64 = 2.5;
/// The ego's limits along its route (`trajectory::speed_profile`'s profile at the world's tick):
/// what the traffic assumes of it, and what the stack's planner plans with.
pub const EGO_LIMITS: ProfileLimits = ProfileLimits {
    max_accel_mps2: 1.5,
    comfort_decel_mps2: EGO_COMFORT_DECEL_MPS2,
    max_decel_mps2: 4.0,
    max_jerk_mps3: 2.0,
    step_s: TICK_S,
};
/// Vehicles stop their front this far before the stop line, metres.
pub const STOP_MARGIN_M: f64 = 1.0;
/// Grants are held until the rear is this far past the junction, metres.
const RELEASE_AFTER_M: f64 = 8.0;
/// Training tracks keep a point only after moving this far from the last one kept, metres.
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

/// IDM acceleration ([`common::idm::Idm`]) towards `v0` with an optional obstacle `gap_m` ahead
/// closing at `closing_mps`.
fn idm_accel(idm: &IdmSpec, speed_mps: f64, v0_mps: f64, obstacle: Option<(f64, f64)>) -> f64 {
    let obstacle = obstacle.map(|(gap_m, closing_mps)| common::idm::IdmLeader { gap_m, closing_mps });
    idm.model().accel(speed_mps, v0_mps, obstacle)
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

    /// The time after the next step.
    #[must_use]
    pub fn next_stamp(&self) -> Stamp {
        self.now + Duration::from_secs_f64(TICK_S)
    }

    /// Advances one tick; the active ego moves to `ego_next` (arc length, speed, acceleration
    /// along its route at [`Self::next_stamp`], from the plan for its current crossing), or keeps
    /// its speed without one.
    pub fn step(&mut self, ego_next: Option<(f64, f64, f64)>) {
        let next = self.now + Duration::from_secs_f64(TICK_S);
        let now_s = self.now.as_secs_f64();
        self.entered.clear();
        self.teleported = false;
        self.arrivals(now_s);
        self.grant(now_s);
        self.move_cars();
        self.move_ego(ego_next, next);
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
                JunctionTurn::Left
            } else if u < mix.left.get() + mix.straight.get() {
                JunctionTurn::Straight
            } else {
                JunctionTurn::Right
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

    fn move_ego(&mut self, ego_next: Option<(f64, f64, f64)>, next: Stamp) {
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
        match ego_next {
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
    let stop = trajectory::speed_profile::StopLine { s_m: path.stop_line_s_m, margin_m: STOP_MARGIN_M };
    trajectory::speed_profile::can_stop_before(&EGO_LIMITS, stop, s_m, speed_mps, length_m)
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

/// Seed of the training stream: the run's seed mixed so that the two streams never coincide.
fn training_seed(seed: u64) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x7472_6169_6E69_6E67
}

/// The training simulation: the scenario's traffic without the ego for `spec.training_s` on the
/// training seed stream of the run's `seed`; every finished track with at least two points
/// (observed positions with the sensor noise, every 0.5 m of travel).
#[must_use]
pub fn training_tracks(
    spec: &IntersectionSpec,
    geometry: &Arc<JunctionGeometry>,
    seed: u64,
    idm: IdmSpec,
    sensors: SensorSpec,
) -> Vec<TrainingTrack> {
    let mut world = IntersectionWorld::new(spec, Arc::clone(geometry), training_seed(seed), None, idm, sensors);
    let ticks = (spec.training_s.get() / TICK_S).round() as u64;
    for _ in 0..ticks {
        world.step(None);
    }
    world.tracks.into_iter().filter(|t| t.points.len() >= 2).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    // Regression: a vehicle granted while the ego approached, then stuck behind the ego waiting at
    // its stop line, held the junction for ever; the ego waited for the traffic it blocked.
    #[test]
    fn a_grant_is_given_back_behind_the_waiting_ego() {
        let spec: IntersectionSpec = ron::from_str("IntersectionSpec()").unwrap();
        let geometry = Arc::new(JunctionGeometry::new(&spec));
        let mut world =
            IntersectionWorld::new(&spec, geometry, 1, Some((4.5, 1.8)), IdmSpec::default(), SensorSpec::default());
        let route = world.ego.unwrap().route;
        let stop_line_s_m = world.geometry.path(route).stop_line_s_m;
        if let Some(ego) = &mut world.ego {
            ego.s_m = stop_line_s_m - STOP_MARGIN_M - 0.5 * ego.length_m;
            ego.speed_mps = 0.0;
            ego.pose = world.geometry.path(route).pose_at(ego.s_m);
        }
        let behind = PathKind { approach: route.approach, turn: JunctionTurn::Straight };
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
}
