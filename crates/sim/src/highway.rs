//! The highway world: the road, the ego vehicle following the planned trajectory point by point
//! (as the Udacity simulator does; or, with `ego.motion: Bicycle(...)`, a kinematic bicycle
//! driven by a path-tracking controller, see [`crate::bicycle`]), IDM/MOBIL traffic, landmarks,
//! scripted events, and the sensors that produce the stages' inputs.
//!
//! Everything random comes from one seeded ChaCha stream owned by the world, drawn in a fixed
//! order each tick, so a run is reproducible.

use crate::bicycle::BicycleDriver;
use crate::sensors::{LocalizationInput, simulate_localization_input};
use crate::spec::{EgoDriver, EgoSpec, Event, SensorSpec, TrafficSpec};
use crate::traffic::{RoadUser, Traffic, Vehicle};
use crate::{TICK_S, WorldError};
use common::frenet::{FrenetRoad, Lanes};
use common::geometry::{OrientedBox, Pose2, Vec2};
use common::maps::{Landmark, LandmarkMap};
use common::messages::{EgoState, ObjectList, TrackedObject, Trajectory};
use common::time::Stamp;
use common::units::angle_diff;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Where the highway's landmarks come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Landmarks {
    /// This map (none, listed in the scenario, or loaded from a file by the caller).
    Given(LandmarkMap),
    /// Generated beside the road from the world's seed: one per side every `spacing_m` on
    /// average, `offset_m` plus up to 10 m beyond the outer lane edges.
    Generated {
        /// Mean spacing along the road, metres.
        spacing_m: f64,
        /// Distance beyond the outer lane edges, metres.
        offset_m: f64,
    },
}

/// Everything a highway world is built from (the scenario loader reads the files).
#[derive(Debug, Clone)]
pub struct HighwaySetup<'a> {
    /// Seed of the world's random stream.
    pub seed: u64,
    /// The road.
    pub road: FrenetRoad,
    /// The speed limit, m/s.
    pub speed_limit_mps: f64,
    /// The landmarks.
    pub landmarks: Landmarks,
    /// The ego.
    pub ego: EgoSpec,
    /// The traffic.
    pub traffic: &'a TrafficSpec,
    /// The sensors.
    pub sensors: SensorSpec,
}

/// The ego vehicle's true state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ego {
    /// Pose (centre of the vehicle) in the map frame.
    pub pose: Pose2,
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Longitudinal acceleration, m/s^2.
    pub accel_mps2: f64,
    /// Frenet s, metres.
    pub s_m: f64,
    /// Frenet d, metres.
    pub d_m: f64,
    /// Length, metres.
    pub length_m: f64,
    /// Width, metres.
    pub width_m: f64,
}

/// How far ahead a vehicle limits the speed traffic allows, metres (about 2.7 s at 50 mph: the
/// planner's follow gap of 1.5 s plus the time it takes to match a leader's speed).
pub const TRAFFIC_LOOKAHEAD_M: f64 = 60.0;
/// A vehicle behind in a neighbouring lane blocks a merge in front of it closer than this plus
/// [`MERGE_HEADWAY_S`] times its speed (bumper to bumper), metres: behavior's default standstill
/// gap.
pub const MERGE_GAP_M: f64 = 4.0;
/// See [`MERGE_GAP_M`], seconds: behavior's default time headway.
pub const MERGE_HEADWAY_S: f64 = 1.0;

/// The simulated world.
pub struct World {
    /// The road.
    pub road: FrenetRoad,
    /// Speed limit, m/s.
    pub speed_limit_mps: f64,
    /// The ego vehicle.
    pub ego: Ego,
    /// Other vehicles.
    pub traffic: Traffic,
    /// The landmark map (known to localization).
    pub landmarks: LandmarkMap,
    sensors: SensorSpec,
    rng: ChaCha8Rng,
    /// Simulated time.
    pub now: Stamp,
    last_localization: Option<(Stamp, Pose2)>,
    /// Distance the ego has driven, metres.
    pub distance_m: f64,
    /// Ticks on which the ego had no trajectory point for the current time.
    pub starved_ticks: u64,
    /// Timed events not yet fired, in time order.
    pending_events: Vec<Event>,
    /// Who drives the ego.
    driver: EgoDriver,
    /// When the ego was kidnapped, seconds.
    pub kidnap_times_s: Vec<f64>,
    /// The bicycle ego and its controller (`ego.motion: Bicycle`); `None` follows points.
    bicycle: Option<BicycleDriver>,
}

impl World {
    /// Builds the world described by a scenario.
    pub fn new(setup: HighwaySetup<'_>) -> Result<Self, WorldError> {
        let road = setup.road;
        let lanes = road.lanes();
        let mut rng = ChaCha8Rng::seed_from_u64(setup.seed);
        let landmarks = match setup.landmarks {
            Landmarks::Given(map) => map,
            Landmarks::Generated { spacing_m, offset_m } => generate_landmarks(&road, spacing_m, offset_m, &mut rng),
        };
        let ego_spec = setup.ego;
        let s_m = road.wrap_s(ego_spec.start_s_m.get());
        let d_m = lanes.center_d(ego_spec.start_lane);
        let position = road.to_cartesian(s_m, d_m);
        let ego = Ego {
            pose: Pose2::new(position.x, position.y, road.heading_at(s_m)),
            speed_mps: ego_spec.start_speed_mps.get(),
            accel_mps2: 0.0,
            s_m,
            d_m,
            length_m: ego_spec.length_m.get(),
            width_m: ego_spec.width_m.get(),
        };
        let bicycle = match ego_spec.driver {
            EgoDriver::Planner => BicycleDriver::new(&ego_spec.motion, ego.pose, ego.speed_mps),
            EgoDriver::LaneFollow { .. } => None,
        };
        let vehicles = place_traffic(setup.traffic, &road, lanes, s_m, &mut rng);
        let traffic = Traffic::new(vehicles, setup.traffic.idm, setup.traffic.mobil, lanes.count, lanes.width_m);
        Ok(Self {
            road,
            speed_limit_mps: setup.speed_limit_mps,
            ego,
            traffic,
            landmarks,
            sensors: setup.sensors,
            rng,
            now: Stamp::ZERO,
            last_localization: None,
            distance_m: 0.0,
            starved_ticks: 0,
            pending_events: timed_events(&setup.traffic.events),
            driver: ego_spec.driver,
            kidnap_times_s: Vec::new(),
            bicycle,
        })
    }

    /// The ego's true state in the form the planners consume.
    #[must_use]
    pub fn ego_state(&self) -> EgoState {
        self.ego_state_at(self.ego.pose)
            .unwrap_or_else(|| self.frenet_ego_state(self.ego.pose, self.ego.s_m, self.ego.d_m))
    }

    /// The ego's state as the planners consume it, at a given (e.g. estimated) pose, with the
    /// measured speed and acceleration; `None` when the pose is not on the road.
    #[must_use]
    pub fn ego_state_at(&self, pose: Pose2) -> Option<EgoState> {
        let frenet = self.road.to_frenet(pose.position(), Some(self.ego.s_m))?;
        Some(self.frenet_ego_state(pose, frenet.s_m, frenet.d_m))
    }

    fn frenet_ego_state(&self, pose: Pose2, s_m: f64, d_m: f64) -> EgoState {
        let frame = self.road.frame_at(s_m);
        let relative_heading = angle_diff(pose.heading_rad, frame.heading_rad);
        EgoState {
            stamp: self.now,
            pose,
            speed_mps: self.ego.speed_mps,
            accel_mps2: self.ego.accel_mps2,
            s_m,
            s_dot_mps: self.ego.speed_mps * relative_heading.cos(),
            s_ddot_mps2: self.ego.accel_mps2 * relative_heading.cos(),
            d_m,
            // d grows to the right, i.e. against a positive (leftward) relative heading.
            d_dot_mps: -self.ego.speed_mps * relative_heading.sin(),
            d_ddot_mps2: -self.ego.accel_mps2 * relative_heading.sin(),
        }
    }

    /// Advances the world one tick: the ego moves to the trajectory's point for the new time
    /// (or coasts in lane when the plan has run out), traffic moves by its models.
    pub fn step(&mut self, plan: Option<&Trajectory>) {
        let next = self.now + common::Duration::from_secs_f64(TICK_S);
        self.fire_events();
        self.traffic.step(&self.road, TICK_S, self.ego_on_lanes());
        let previous = self.ego;
        if let EgoDriver::LaneFollow { speed_mps } = self.driver {
            self.follow_lane(speed_mps.get());
        } else if let Some(bicycle) = self.bicycle.as_mut() {
            if plan.and_then(|plan| Trajectory::sample_at(plan, next)).is_none() {
                self.starved_ticks += 1;
            }
            bicycle.drive(plan, self.now, TICK_S);
            self.ego.pose = bicycle.centre_pose();
            self.ego.speed_mps = bicycle.centre_speed_mps();
        } else {
            match plan.and_then(|plan| Trajectory::sample_at(plan, next)) {
                Some((pose, speed_mps)) => {
                    self.ego.pose = pose;
                    self.ego.speed_mps = speed_mps;
                }
                None => {
                    self.starved_ticks += 1;
                    let s_m = self.road.wrap_s(self.ego.s_m + self.ego.speed_mps * TICK_S);
                    let position = self.road.to_cartesian(s_m, self.ego.d_m);
                    self.ego.pose = Pose2::new(position.x, position.y, self.road.heading_at(s_m));
                }
            }
        }
        let moved = self.ego.pose.position().distance(previous.pose.position());
        self.distance_m += moved;
        self.ego.accel_mps2 = (self.ego.speed_mps - previous.speed_mps) / TICK_S;
        if let Some(frenet) = self.road.to_frenet(self.ego.pose.position(), Some(previous.s_m)) {
            self.ego.s_m = frenet.s_m;
            self.ego.d_m = frenet.d_m;
        }
        self.now = next;
    }

    /// The bicycle ego's tracking errors so far; `None` when the ego follows points.
    #[must_use]
    pub fn tracking_report(&self) -> Option<crate::bicycle::TrackingReport> {
        self.bicycle.as_ref().map(BicycleDriver::report)
    }

    /// Notes that the trajectory stage is asked for a plan now, with `plan` the latest one (the
    /// bicycle ego counts the requests made off its plan).
    pub fn note_plan_request(&mut self, plan: Option<&Trajectory>) {
        if let Some(bicycle) = self.bicycle.as_mut() {
            bicycle.note_plan_request(plan, self.now);
        }
    }

    /// The `LaneFollow` driver: on the lane centre, towards the cruise speed with bounded
    /// acceleration (1 m/s^2) and jerk (1 m/s^3).
    fn follow_lane(&mut self, cruise_mps: f64) {
        const MAX_ACCEL_MPS2: f64 = 1.0;
        const MAX_JERK_MPS3: f64 = 1.0;
        let wanted = (0.5 * (cruise_mps - self.ego.speed_mps)).clamp(-MAX_ACCEL_MPS2, MAX_ACCEL_MPS2);
        let step = MAX_JERK_MPS3 * TICK_S;
        let accel = self.ego.accel_mps2 + (wanted - self.ego.accel_mps2).clamp(-step, step);
        let speed_mps = (self.ego.speed_mps + accel * TICK_S).max(0.0);
        let lanes = self.road.lanes();
        let d_m = lanes.center_d(lanes.lane_of(self.ego.d_m).unwrap_or(0));
        // Distance along the lane, not along the reference line: s advances by distance over
        // the lane's metres per unit of s.
        let frame = self.road.frame_at(self.ego.s_m);
        let metres_per_s = (frame.point_rate + d_m * frame.normal_rate).length().max(1e-6);
        let ds = 0.5 * (self.ego.speed_mps + speed_mps) * TICK_S / metres_per_s;
        let s_m = self.road.wrap_s(self.ego.s_m + ds);
        let position = self.road.to_cartesian(s_m, d_m);
        self.ego.pose = Pose2::new(position.x, position.y, self.road.heading_at(s_m));
        self.ego.speed_mps = speed_mps;
    }

    /// The ego as the traffic sees it: in every lane it occupies.
    fn ego_on_lanes(&self) -> RoadUser {
        let d_dot_mps = self.frenet_ego_state(self.ego.pose, self.ego.s_m, self.ego.d_m).d_dot_mps;
        RoadUser::on_lanes(
            self.road.lanes(),
            (self.ego.s_m, self.ego.d_m),
            (self.ego.length_m, self.ego.width_m),
            self.ego.speed_mps,
            d_dot_mps,
        )
    }

    /// Fires the timed events whose time has come.
    fn fire_events(&mut self) {
        let now_s = self.now.as_secs_f64();
        while let Some(event) = self.pending_events.first().copied() {
            if event.at_s().is_none_or(|at_s| at_s > now_s) {
                break;
            }
            self.pending_events.remove(0);
            self.fire(event, now_s);
        }
    }

    /// Fires one event.
    fn fire(&mut self, event: Event, now_s: f64) {
        let lanes = self.road.lanes();
        let ego_lane = lanes.lane_of(self.ego.d_m).unwrap_or(0);
        match event {
            Event::CutIn { gap_m, speed_mps, .. } => self.cut_in(gap_m.get(), speed_mps.get()),
            Event::HardBrake { decel_mps2, to_speed_mps, .. } => {
                let leader = self
                    .traffic
                    .vehicles
                    .iter_mut()
                    .filter(|v| v.lane == ego_lane)
                    .map(|v| (self.road.s_delta(self.ego.s_m, v.s_m), v))
                    .filter(|(ahead, _)| *ahead > 0.0)
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                if let Some((_, leader)) = leader {
                    leader.speed_cap_mps = Some(to_speed_mps.get());
                    leader.forced_decel_mps2 = Some(decel_mps2.get());
                } else {
                    tracing::warn!("hard brake skipped: no vehicle ahead of the ego");
                }
            }
            Event::Kidnap { jump_m, .. } => {
                let s_m = self.road.wrap_s(self.ego.s_m + jump_m.get());
                let position = self.road.to_cartesian(s_m, self.ego.d_m);
                self.ego.pose = Pose2::new(position.x, position.y, self.road.heading_at(s_m));
                self.ego.s_m = s_m;
                // The odometry does not see the jump: its next reading starts from here.
                if let Some((_, pose)) = self.last_localization.as_mut() {
                    *pose = self.ego.pose;
                }
                self.kidnap_times_s.push(now_s);
            }
            Event::StoppedVehicle { .. } | Event::SlowTruck { .. } => {}
        }
    }

    /// A vehicle appears `gap_m` ahead of the ego's front bumper, at `speed_mps`, in a lane next
    /// to the lane the ego drives in (or moves into, once it moves sideways faster than
    /// [`RoadUser::SIGNAL_MPS`]), and changes into that lane in 1.5 s. It appears in a lane the
    /// ego does not occupy where there is one (a car appearing out of nowhere in the lane the ego
    /// is entering is no cut-in: a real one was there to be seen); while the ego moves into an
    /// outer lane, whose only neighbour it is leaving, the cutter comes from the lane it leaves,
    /// ahead of it. Skipped on a one-lane road.
    fn cut_in(&mut self, gap_m: f64, speed_mps: f64) {
        let lanes = self.road.lanes();
        let ego = self.ego_on_lanes();
        let d_dot_mps = self.frenet_ego_state(self.ego.pose, self.ego.s_m, self.ego.d_m).d_dot_mps;
        let centre_lane = lanes.lane_of(self.ego.d_m).unwrap_or(0);
        let into_lane = if d_dot_mps > RoadUser::SIGNAL_MPS {
            ego.lanes.1.max(centre_lane)
        } else if d_dot_mps < -RoadUser::SIGNAL_MPS {
            ego.lanes.0.min(centre_lane)
        } else {
            centre_lane
        };
        let mut neighbours = [lanes.left_of(into_lane), lanes.right_of(into_lane)].into_iter().flatten();
        let Some(first) = neighbours.next() else {
            tracing::warn!("cut-in skipped: the road has one lane");
            return;
        };
        let from_lane = std::iter::once(first).chain(neighbours).find(|&lane| !ego.occupies(lane)).unwrap_or(first);
        let s = self.road.wrap_s(self.ego.s_m + 0.5 * self.ego.length_m + gap_m + 2.25);
        let id = 2000 + self.traffic.vehicles.len() as u32;
        let mut cutter = vehicle(id, s, from_lane, lanes, speed_mps);
        cutter.desired_speed_mps = speed_mps;
        self.traffic.add(cutter);
        let index = self.traffic.vehicles.len() - 1;
        self.traffic.force_lane_change(index, into_lane, 1.5);
    }

    /// The speed traffic allows the ego right now, m/s: over the ego's lane and its neighbours,
    /// the fastest of what each lane allows. The ego's lane allows `min(limit, speed of the
    /// nearest vehicle from alongside to [`TRAFFIC_LOOKAHEAD_M`] ahead)`. A neighbouring lane
    /// allows the same, and no more than the speed of a vehicle that blocks a merge into it now:
    /// one alongside or behind closer than the merge gap ([`MERGE_GAP_M`] plus
    /// [`MERGE_HEADWAY_S`] times its speed, bumper to bumper). A vehicle changing lanes counts in
    /// both. Taking the best lane is strict on the ego: a neighbouring lane free of both counts
    /// as allowing the limit even when behavior waits for a better moment.
    #[must_use]
    pub fn traffic_allowed_speed_mps(&self) -> f64 {
        let lanes = self.road.lanes();
        let ego_lane = (self.ego.d_m / lanes.width_m).floor().clamp(0.0, lanes.count.saturating_sub(1) as f64) as usize;
        let first = ego_lane.saturating_sub(1);
        let last = (ego_lane + 1).min(lanes.count.saturating_sub(1));
        let half_ego_m = 0.5 * self.ego.length_m;
        let mut best = 0.0f64;
        for lane in first..=last {
            let in_lane = |v: &&crate::traffic::Vehicle| v.lane == lane || lanes.lane_of(v.d_m) == Some(lane);
            let mut allowed = self
                .traffic
                .vehicles
                .iter()
                .filter(in_lane)
                .map(|v| (self.road.s_delta(self.ego.s_m, v.s_m), v.speed_mps))
                .filter(|(ahead_m, _)| *ahead_m >= -half_ego_m && *ahead_m <= TRAFFIC_LOOKAHEAD_M)
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map_or(self.speed_limit_mps, |(_, speed)| speed.clamp(0.0, self.speed_limit_mps));
            if lane != ego_lane {
                for v in self.traffic.vehicles.iter().filter(in_lane) {
                    let ahead_m = self.road.s_delta(self.ego.s_m, v.s_m);
                    let merge_gap_m = MERGE_GAP_M + MERGE_HEADWAY_S * v.speed_mps.max(0.0);
                    let behind_gap_m = -ahead_m - half_ego_m - 0.5 * v.length_m;
                    if ahead_m < -half_ego_m && behind_gap_m < merge_gap_m {
                        allowed = allowed.min(v.speed_mps.clamp(0.0, self.speed_limit_mps));
                    }
                }
            }
            best = best.max(allowed);
        }
        best
    }

    /// The ego's footprint (about the body heading: a bicycle's pose heading is its centre's
    /// direction of travel, which turns `atan(tan(steer) / 2)` further).
    #[must_use]
    pub fn ego_box(&self) -> OrientedBox {
        let heading_rad = self.bicycle.as_ref().map_or(self.ego.pose.heading_rad, |b| b.state().rear_axle.heading_rad);
        OrientedBox::new(self.ego.pose.position(), heading_rad, self.ego.length_m, self.ego.width_m)
    }

    /// A vehicle's footprint.
    #[must_use]
    pub fn vehicle_box(&self, vehicle: &Vehicle) -> OrientedBox {
        let position = self.road.to_cartesian(vehicle.s_m, vehicle.d_m);
        let heading = self.road.heading_at(vehicle.s_m) - (vehicle.d_dot_mps / vehicle.speed_mps.max(1.0)).atan();
        OrientedBox::new(position, heading, vehicle.length_m, vehicle.width_m)
    }

    /// Ids of the vehicles whose footprint overlaps the ego's.
    #[must_use]
    pub fn collisions(&self) -> Vec<u32> {
        let ego_box = self.ego_box();
        self.traffic
            .vehicles
            .iter()
            .filter(|v| self.road.s_delta(self.ego.s_m, v.s_m).abs() < 20.0)
            .filter(|v| ego_box.overlaps(&self.vehicle_box(v)))
            .map(|v| v.id)
            .collect()
    }

    /// The sensor-fusion object list: vehicles within range, with position noise.
    pub fn object_list(&mut self) -> ObjectList {
        let range = self.sensors.object_range_m.get();
        let sigma = self.sensors.object_sigma_m.get();
        let noise = Normal::new(0.0, sigma).expect("sigma is finite and non-negative");
        let ego_position = self.ego.pose.position();
        let mut objects = Vec::new();
        for vehicle in &self.traffic.vehicles {
            let position = self.road.to_cartesian(vehicle.s_m, vehicle.d_m);
            if position.distance(ego_position) > range {
                continue;
            }
            let measured = position + Vec2::new(noise.sample(&mut self.rng), noise.sample(&mut self.rng));
            let frame = self.road.frame_at(vehicle.s_m);
            let velocity = frame.tangent * vehicle.speed_mps + frame.normal_right * vehicle.d_dot_mps;
            let frenet = self.road.to_frenet(measured, Some(vehicle.s_m)).unwrap_or_default();
            objects.push(TrackedObject {
                id: vehicle.id,
                x_m: measured.x,
                y_m: measured.y,
                vx_mps: velocity.x,
                vy_mps: velocity.y,
                s_m: frenet.s_m,
                d_m: frenet.d_m,
                length_m: vehicle.length_m,
                width_m: vehicle.width_m,
            });
        }
        ObjectList { stamp: self.now, objects }
    }

    /// The localization stage's input: odometry since the previous call, noisy landmark
    /// observations in the vehicle frame, and a GPS fix unless in an outage.
    pub fn localization_input(&mut self) -> LocalizationInput {
        simulate_localization_input(
            &self.sensors,
            &self.landmarks,
            &mut self.rng,
            &mut self.last_localization,
            self.now,
            self.ego.pose,
            self.ego.speed_mps,
        )
    }
}

fn timed_events(events: &[Event]) -> Vec<Event> {
    let mut timed: Vec<Event> = events.iter().copied().filter(|e| e.at_s().is_some()).collect();
    let at = |e: &Event| e.at_s().unwrap_or(f64::INFINITY);
    timed.sort_by(|a, b| at(a).total_cmp(&at(b)));
    timed
}

fn generate_landmarks(road: &FrenetRoad, spacing_m: f64, offset_m: f64, rng: &mut ChaCha8Rng) -> LandmarkMap {
    let count = (road.length_m() / spacing_m).floor().max(1.0) as usize;
    let mut landmarks = Vec::with_capacity(2 * count);
    let edges = [-offset_m, road.lanes().total_width_m() + offset_m];
    for i in 0..count {
        for (side, d_edge) in edges.iter().enumerate() {
            let s = (i as f64 + rng.random_range(0.0..1.0)) * spacing_m;
            let d = d_edge + if side == 0 { -rng.random_range(0.0..10.0) } else { rng.random_range(0.0..10.0) };
            let p = road.to_cartesian(s, d);
            landmarks.push(Landmark { id: landmarks.len() as u32 + 1, x_m: p.x, y_m: p.y });
        }
    }
    LandmarkMap::new(landmarks)
}

fn place_traffic(
    spec: &TrafficSpec,
    road: &FrenetRoad,
    lanes: Lanes,
    ego_s_m: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<Vehicle> {
    let mut vehicles = Vec::new();
    let (low, high) = (spec.speed_min_mps.get(), spec.speed_max_mps.get());
    let usable_m = if road.is_closed() { road.length_m() } else { (road.length_m() - ego_s_m).max(0.0) };
    // Place on a jittered grid of slots so vehicles never start overlapping, and keep 30 m clear
    // around the ego's start.
    let slots_per_lane = ((usable_m / 25.0).floor() as usize).max(1);
    let mut slots: Vec<(usize, usize)> =
        (0..lanes.count).flat_map(|l| (0..slots_per_lane).map(move |k| (l, k))).collect();
    for i in (1..slots.len()).rev() {
        let j = rng.random_range(0..=i);
        slots.swap(i, j);
    }
    for (lane, slot) in slots {
        if vehicles.len() >= spec.vehicles {
            break;
        }
        let s =
            road.wrap_s(ego_s_m + 30.0 + slot as f64 * usable_m / slots_per_lane as f64 + rng.random_range(0.0..5.0));
        if road.s_delta(ego_s_m, s).abs() < 30.0 {
            continue;
        }
        let speed = if high > low { rng.random_range(low..high) } else { low };
        vehicles.push(vehicle(vehicles.len() as u32 + 1, s, lane, lanes, speed));
    }
    for event in &spec.events {
        match *event {
            Event::StoppedVehicle { s_m, lane } => {
                let mut v = vehicle(1000 + vehicles.len() as u32, road.wrap_s(s_m.get()), lane, lanes, 0.0);
                v.speed_cap_mps = Some(0.0);
                vehicles.push(v);
            }
            Event::SlowTruck { s_m, lane, speed_mps } => {
                let mut v = vehicle(1000 + vehicles.len() as u32, road.wrap_s(s_m.get()), lane, lanes, speed_mps.get());
                v.length_m = 12.0;
                v.width_m = 2.5;
                v.speed_cap_mps = Some(speed_mps.get());
                vehicles.push(v);
            }
            Event::CutIn { .. } | Event::HardBrake { .. } | Event::Kidnap { .. } => {}
        }
    }
    vehicles
}

fn vehicle(id: u32, s_m: f64, lane: usize, lanes: Lanes, speed_mps: f64) -> Vehicle {
    Vehicle::in_lane(id, s_m, lane, lanes, speed_mps)
}
