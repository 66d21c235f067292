//! Traffic: vehicles driven by the Intelligent Driver Model along their lane and MOBIL lane
//! changes, on the Frenet road. Neighbour queries use a per-lane order by `s`, rebuilt each step
//! (vehicles on a lane are a 1-D problem; a sorted order is the index that fits it).

use crate::spec::{IdmSpec, MobilSpec};
use common::frenet::FrenetRoad;

/// One simulated vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vehicle {
    /// Identifier reported in the object list.
    pub id: u32,
    /// Position along the road, metres.
    pub s_m: f64,
    /// Lateral position, metres.
    pub d_m: f64,
    /// Current lane (the target lane during a lane change).
    pub lane: usize,
    /// Speed along the road, m/s.
    pub speed_mps: f64,
    /// Desired speed, m/s.
    pub desired_speed_mps: f64,
    /// Current acceleration, m/s^2.
    pub accel_mps2: f64,
    /// Length, metres.
    pub length_m: f64,
    /// Width, metres.
    pub width_m: f64,
    /// Lateral speed during a lane change, m/s.
    pub d_dot_mps: f64,
    /// Seconds left in a lane change (0 when in lane).
    pub lane_change_left_s: f64,
    /// Where the lane change started (d, metres) and how long it lasts in all (seconds): d
    /// follows the minimum-jerk quintic between the lane centres.
    pub lane_change_from: (f64, f64),
    /// A forced maximum speed (scripted events), m/s.
    pub speed_cap_mps: Option<f64>,
    /// A scripted hard brake: deceleration (m/s^2) applied until the speed cap is reached.
    pub forced_decel_mps2: Option<f64>,
}

impl Vehicle {
    /// A 4.5 m x 2 m car at the centre of `lane`, driving at its desired speed.
    #[must_use]
    pub fn in_lane(id: u32, s_m: f64, lane: usize, lanes: common::frenet::Lanes, speed_mps: f64) -> Self {
        Self {
            id,
            s_m,
            d_m: lanes.center_d(lane),
            lane,
            speed_mps,
            desired_speed_mps: speed_mps,
            accel_mps2: 0.0,
            length_m: 4.5,
            width_m: 2.0,
            d_dot_mps: 0.0,
            lane_change_left_s: 0.0,
            lane_change_from: (0.0, 0.0),
            speed_cap_mps: None,
            forced_decel_mps2: None,
        }
    }
}

/// Another road user as seen by a vehicle choosing its acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbour {
    /// Bumper-to-bumper gap, metres (positive).
    pub gap_m: f64,
    /// Its speed, m/s.
    pub speed_mps: f64,
}

/// A road user that is not part of the traffic (the ego): traffic follows it and yields to it
/// in every lane it occupies, not only in the lane of its centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadUser {
    /// Arc length of its centre, metres.
    pub s_m: f64,
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Length, metres.
    pub length_m: f64,
    /// The lanes it occupies, `first..=last` (none when `first > last`).
    pub lanes: (usize, usize),
}

impl RoadUser {
    /// Lateral speed above which a road user is seen to move into the next lane (what a turn
    /// signal and a drift towards the line tell the drivers around it), m/s.
    pub const SIGNAL_MPS: f64 = 0.3;

    /// A road user far from every lane (for worlds without an ego).
    pub const AWAY: Self = Self { s_m: 0.0, speed_mps: 0.0, length_m: 0.0, lanes: (1, 0) };

    /// The ego with its centre at (`s_m`, `d_m`), `width_m` wide, moving sideways at `d_dot_mps`
    /// (positive to higher `d`): it occupies every lane its body overlaps, and the lane it moves
    /// into once its lateral speed exceeds [`Self::SIGNAL_MPS`].
    #[must_use]
    pub fn on_lanes(
        lanes: common::frenet::Lanes,
        (s_m, d_m): (f64, f64),
        (length_m, width_m): (f64, f64),
        speed_mps: f64,
        d_dot_mps: f64,
    ) -> Self {
        let signal_m = if d_dot_mps.abs() > Self::SIGNAL_MPS { 0.5 * lanes.width_m * d_dot_mps.signum() } else { 0.0 };
        let occupied = [d_m - 0.5 * width_m, d_m + 0.5 * width_m, d_m + signal_m]
            .into_iter()
            .filter_map(|d| lanes.lane_of(d))
            .fold(None, |span: Option<(usize, usize)>, lane| {
                Some(span.map_or((lane, lane), |(first, last)| (first.min(lane), last.max(lane))))
            });
        Self { s_m, speed_mps, length_m, lanes: occupied.unwrap_or(Self::AWAY.lanes) }
    }

    /// Whether it occupies `lane`.
    #[must_use]
    pub fn occupies(&self, lane: usize) -> bool {
        (self.lanes.0..=self.lanes.1).contains(&lane)
    }
}

/// IDM acceleration ([`common::idm::Idm`]) for a vehicle at `speed` wanting `desired`, behind
/// `leader` (if any), within [-9, a_max] m/s^2.
#[must_use]
pub fn idm_accel(idm: &IdmSpec, speed_mps: f64, desired_speed_mps: f64, leader: Option<Neighbour>) -> f64 {
    let leader =
        leader.map(|leader| common::idm::IdmLeader { gap_m: leader.gap_m, closing_mps: speed_mps - leader.speed_mps });
    idm.model().accel(speed_mps, desired_speed_mps, leader).clamp(-9.0, idm.max_accel_mps2.get())
}

/// The traffic simulation.
#[derive(Debug, Clone)]
pub struct Traffic {
    /// The vehicles.
    pub vehicles: Vec<Vehicle>,
    idm: IdmSpec,
    mobil: MobilSpec,
    lane_count: usize,
    lane_width_m: f64,
    /// Per-lane vehicle indices sorted by s (rebuilt every step).
    order: Vec<Vec<usize>>,
}

impl Traffic {
    /// Traffic with the given vehicles and driver models.
    #[must_use]
    pub fn new(vehicles: Vec<Vehicle>, idm: IdmSpec, mobil: MobilSpec, lane_count: usize, lane_width_m: f64) -> Self {
        let mut traffic = Self { vehicles, idm, mobil, lane_count, lane_width_m, order: vec![Vec::new(); lane_count] };
        traffic.rebuild_order();
        traffic
    }

    fn rebuild_order(&mut self) {
        for lane in &mut self.order {
            lane.clear();
        }
        for (index, vehicle) in self.vehicles.iter().enumerate() {
            if let Some(lane) = self.order.get_mut(vehicle.lane) {
                lane.push(index);
            }
        }
        let vehicles = &self.vehicles;
        for lane in &mut self.order {
            lane.sort_by(|a, b| vehicles[*a].s_m.total_cmp(&vehicles[*b].s_m).then(a.cmp(b)));
        }
    }

    /// The nearest vehicle ahead of `s` in `lane` (other than `exclude`), with the gap to it,
    /// and the nearest behind. `extra` is another road user (the ego) to consider in the lanes
    /// it occupies.
    fn neighbours(
        &self,
        road: &FrenetRoad,
        lane: usize,
        s_m: f64,
        length_m: f64,
        exclude: Option<usize>,
        extra: Option<RoadUser>,
    ) -> (Option<Neighbour>, Option<Neighbour>) {
        let mut ahead: Option<Neighbour> = None;
        let mut behind: Option<Neighbour> = None;
        let mut consider = |other_s: f64, other_speed: f64, other_length: f64| {
            let delta = road.s_delta(s_m, other_s);
            let gap = delta.abs() - 0.5 * (length_m + other_length);
            let neighbour = Neighbour { gap_m: gap, speed_mps: other_speed };
            if delta >= 0.0 {
                if ahead.is_none_or(|a| gap < a.gap_m) {
                    ahead = Some(neighbour);
                }
            } else if behind.is_none_or(|b| gap < b.gap_m) {
                behind = Some(neighbour);
            }
        };
        if let Some(indices) = self.order.get(lane).filter(|indices| !indices.is_empty()) {
            // The nearest ahead and behind sit around the insertion point in the sorted order
            // (wrapping on loops); two on each side cover a vehicle excluded at the same s.
            let count = indices.len();
            let position = indices.partition_point(|&i| self.vehicles[i].s_m < s_m);
            for offset in [0, 1, count - 1, count.saturating_sub(2)].into_iter().take(count.min(4)) {
                let index = indices[(position + offset) % count];
                if Some(index) == exclude {
                    continue;
                }
                let v = &self.vehicles[index];
                consider(v.s_m, v.speed_mps, v.length_m);
            }
        }
        if let Some(user) = extra
            && user.occupies(lane)
        {
            consider(user.s_m, user.speed_mps, user.length_m);
        }
        (ahead, behind)
    }

    /// Starts a lane change of vehicle `index` into `lane` lasting `duration_s`.
    pub fn force_lane_change(&mut self, index: usize, lane: usize, duration_s: f64) {
        if let Some(vehicle) = self.vehicles.get_mut(index) {
            vehicle.lane = lane;
            vehicle.lane_change_left_s = duration_s;
            vehicle.lane_change_from = (vehicle.d_m, duration_s);
        }
        self.rebuild_order();
    }

    /// Adds a vehicle.
    pub fn add(&mut self, vehicle: Vehicle) {
        self.vehicles.push(vehicle);
        self.rebuild_order();
    }

    /// Advances every vehicle by `dt_s`; traffic follows and yields to `ego` in every lane it
    /// occupies.
    pub fn step(&mut self, road: &FrenetRoad, dt_s: f64, ego: RoadUser) {
        let count = self.vehicles.len();
        let mut accels = vec![0.0; count];
        let mut changes: Vec<Option<usize>> = vec![None; count];
        for index in 0..count {
            let v = self.vehicles[index];
            let (leader, _) = self.neighbours(road, v.lane, v.s_m, v.length_m, Some(index), Some(ego));
            let desired = v.speed_cap_mps.map_or(v.desired_speed_mps, |cap| cap.min(v.desired_speed_mps));
            let own = idm_accel(&self.idm, v.speed_mps, desired, leader);
            accels[index] = match v.forced_decel_mps2 {
                Some(decel) if v.speed_mps > desired => own.min(-decel),
                _ => own,
            };
            if v.lane_change_left_s > 0.0 || v.speed_cap_mps.is_some() {
                continue;
            }
            // MOBIL: incentive = own gain - politeness * new follower's loss > threshold, safe.
            let mut best: Option<(f64, usize)> = None;
            for target in
                [v.lane.checked_sub(1), Some(v.lane + 1).filter(|l| *l < self.lane_count)].into_iter().flatten()
            {
                let (new_leader, new_follower) =
                    self.neighbours(road, target, v.s_m, v.length_m, Some(index), Some(ego));
                if new_leader.is_some_and(|n| n.gap_m < 2.0) || new_follower.is_some_and(|n| n.gap_m < 2.0) {
                    continue;
                }
                let own_new = idm_accel(&self.idm, v.speed_mps, desired, new_leader);
                let follower_loss = new_follower.map_or(0.0, |f| {
                    let before = idm_accel(&self.idm, f.speed_mps, f.speed_mps.max(1.0), None);
                    let after = idm_accel(
                        &self.idm,
                        f.speed_mps,
                        f.speed_mps.max(1.0),
                        Some(Neighbour { gap_m: f.gap_m, speed_mps: v.speed_mps }),
                    );
                    if after < -self.mobil.safe_decel_mps2.get() { f64::INFINITY } else { before - after }
                });
                let incentive = own_new - own - self.mobil.politeness.get() * follower_loss;
                if incentive > self.mobil.threshold_mps2.get() && best.is_none_or(|(b, _)| incentive > b) {
                    best = Some((incentive, target));
                }
            }
            changes[index] = best.map(|(_, lane)| lane);
        }
        let lane_change_s = self.mobil.lane_change_s.get();
        for (index, vehicle) in self.vehicles.iter_mut().enumerate() {
            if let Some(target) = changes[index] {
                vehicle.lane = target;
                vehicle.lane_change_left_s = lane_change_s;
                vehicle.lane_change_from = (vehicle.d_m, lane_change_s);
            }
            let accel = accels[index];
            let new_speed = (vehicle.speed_mps + accel * dt_s).max(0.0);
            vehicle.accel_mps2 = (new_speed - vehicle.speed_mps) / dt_s;
            vehicle.s_m = road.wrap_s(vehicle.s_m + 0.5 * (vehicle.speed_mps + new_speed) * dt_s);
            vehicle.speed_mps = new_speed;
            let target_d = self.lane_width_m * (vehicle.lane as f64 + 0.5);
            if vehicle.lane_change_left_s > 0.0 {
                // Minimum jerk from the start d to the lane centre: 10u^3 - 15u^4 + 6u^5.
                let (from_d, total_s) = vehicle.lane_change_from;
                vehicle.lane_change_left_s = (vehicle.lane_change_left_s - dt_s).max(0.0);
                let u = if total_s > 0.0 { (1.0 - vehicle.lane_change_left_s / total_s).clamp(0.0, 1.0) } else { 1.0 };
                let shape = u * u * u * (10.0 + u * (-15.0 + 6.0 * u));
                let rate = if total_s > 0.0 { 30.0 * u * u * (1.0 - u) * (1.0 - u) / total_s } else { 0.0 };
                vehicle.d_m = from_d + (target_d - from_d) * shape;
                vehicle.d_dot_mps = (target_d - from_d) * rate;
            } else {
                vehicle.d_dot_mps = 0.0;
                vehicle.d_m = target_d;
            }
        }
        self.rebuild_order();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::frenet::Lanes;
    use common::road_geometry::RoadGeometry;

    fn vehicle(id: u32, s_m: f64, lane: usize, speed_mps: f64) -> Vehicle {
        Vehicle::in_lane(id, s_m, lane, Lanes::default(), speed_mps)
    }

    #[test]
    fn idm_free_road_and_following() {
        let idm = IdmSpec::default();
        assert!((idm_accel(&idm, 0.0, 20.0, None) - idm.max_accel_mps2.get()).abs() < 1e-12);
        assert!(idm_accel(&idm, 20.0, 20.0, None).abs() < 1e-12);
        let close = idm_accel(&idm, 20.0, 20.0, Some(Neighbour { gap_m: 5.0, speed_mps: 10.0 }));
        assert!(close < -5.0, "{close}");
    }

    #[test]
    fn a_platoon_never_collides_and_fast_cars_overtake() {
        let road = RoadGeometry::stadium(1000.0, 200.0).build(Lanes::default()).unwrap();
        let mut vehicles: Vec<Vehicle> =
            (0..30).map(|i| vehicle(i, 60.0 * f64::from(i), (i % 3) as usize, 20.0)).collect();
        vehicles[3].desired_speed_mps = 8.0;
        let mut traffic = Traffic::new(vehicles, IdmSpec::default(), MobilSpec::default(), 3, 4.0);
        let far_ego = RoadUser::AWAY;
        let mut changes = 0;
        for _ in 0..(120.0 / 0.02) as usize {
            let lanes_before: Vec<usize> = traffic.vehicles.iter().map(|v| v.lane).collect();
            traffic.step(&road, 0.02, far_ego);
            changes += traffic.vehicles.iter().zip(&lanes_before).filter(|(v, l)| v.lane != **l).count();
            for lane in 0..3 {
                let in_lane: Vec<&Vehicle> =
                    traffic.vehicles.iter().filter(|v| v.lane == lane && v.lane_change_left_s == 0.0).collect();
                for a in &in_lane {
                    for b in &in_lane {
                        if a.id != b.id {
                            let gap = road.s_delta(a.s_m, b.s_m).abs() - 4.5;
                            assert!(gap > -0.01, "vehicles {} and {} overlap", a.id, b.id);
                        }
                    }
                }
            }
        }
        assert!(changes > 0, "MOBIL never changed lanes");
    }

    #[test]
    fn the_ego_occupies_the_lanes_its_body_overlaps_and_the_one_it_moves_into() {
        let lanes = Lanes { count: 3, width_m: 4.0 };
        let at = |d_m: f64, d_dot_mps: f64| RoadUser::on_lanes(lanes, (0.0, d_m), (4.5, 2.0), 10.0, d_dot_mps).lanes;
        assert_eq!(at(2.0, 0.0), (0, 0), "centred in lane 0");
        assert_eq!(at(3.5, 0.0), (0, 1), "its side is over the line");
        assert_eq!(at(2.5, 0.5), (0, 1), "moving towards lane 1");
        assert_eq!(at(2.5, -0.5), (0, 0), "moving towards the edge: no lane there");
        assert_eq!(at(6.0, 0.2), (1, 1), "drift below the signal speed");
        assert_eq!(at(-9.0, 0.0), RoadUser::AWAY.lanes, "off the road");
        assert!(!RoadUser::AWAY.occupies(0));
    }

    /// Highway-dense seed 35: a car two lanes away merged into the lane the ego was entering,
    /// beside it, because traffic saw the ego only in the lane of its centre.
    #[test]
    fn traffic_does_not_merge_into_a_lane_the_ego_is_entering() {
        let road = RoadGeometry::stadium(1000.0, 200.0).build(Lanes::default()).unwrap();
        let lanes = Lanes { count: 3, width_m: 4.0 };
        // A fast car in lane 2 behind a slow one: MOBIL wants lane 1.
        let vehicles = vec![vehicle(1, 100.0, 2, 20.0), vehicle(2, 115.0, 2, 8.0)];
        let mobil_wants = |ego: RoadUser| {
            let mut traffic = Traffic::new(vehicles.clone(), IdmSpec::default(), MobilSpec::default(), 3, 4.0);
            traffic.vehicles[1].desired_speed_mps = 8.0;
            traffic.step(&road, 0.02, ego);
            traffic.vehicles[0].lane
        };
        assert_eq!(mobil_wants(RoadUser::AWAY), 1, "the change is worth it with no ego");
        // The ego beside it (2 m behind), still centred in lane 0 but moving into lane 1.
        let entering = RoadUser::on_lanes(lanes, (98.0, 3.0), (4.5, 2.0), 11.0, 1.0);
        assert_eq!(mobil_wants(entering), 2, "it waits while the ego enters lane 1");
        let keeping = RoadUser::on_lanes(lanes, (98.0, 2.0), (4.5, 2.0), 11.0, 0.0);
        assert_eq!(mobil_wants(keeping), 1, "an ego keeping lane 0 does not hold it back");
    }

    #[test]
    fn a_lane_change_follows_the_minimum_jerk_profile() {
        let road = RoadGeometry::stadium(1000.0, 200.0).build(Lanes::default()).unwrap();
        let mut traffic =
            Traffic::new(vec![vehicle(1, 100.0, 0, 15.0)], IdmSpec::default(), MobilSpec::default(), 3, 4.0);
        traffic.force_lane_change(0, 1, 1.5);
        let far_ego = RoadUser::AWAY;
        let mut d = vec![traffic.vehicles[0].d_m];
        let mut d_dot = vec![traffic.vehicles[0].d_dot_mps];
        for _ in 0..100 {
            traffic.step(&road, 0.02, far_ego);
            d.push(traffic.vehicles[0].d_m);
            d_dot.push(traffic.vehicles[0].d_dot_mps);
        }
        // From the centre of lane 0 (d = 2) to lane 1's (d = 6) in 1.5 s (75 ticks), smoothly.
        assert!((d[75] - 6.0).abs() < 1e-9 && (d[100] - 6.0).abs() < 1e-9, "{} {}", d[75], d[100]);
        assert!(d_dot[1] < 0.05, "starts gently: {}", d_dot[1]);
        let peak = d_dot.iter().copied().fold(0.0_f64, f64::max);
        assert!((peak - 1.875 * 4.0 / 1.5).abs() < 0.01, "peak lateral speed {peak}");
        assert!(d.windows(2).all(|w| w[1] >= w[0] - 1e-12), "monotonic");
        // Half way in time it is half way across.
        assert!((d[38] - 4.0).abs() < 0.15, "{}", d[38]);
    }
}
