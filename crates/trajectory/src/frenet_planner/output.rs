//! The output: the chosen plan sampled as the [`Trajectory`] message (finite, or holding still
//! instead), and the stationary trajectory for unusable inputs.
//!
//! Read next: `lane_table.rs` (how Frenet points become Cartesian ones).

use super::stitching::Plan;
use super::{FrenetPlanner, PlannerInput};
use common::frenet::FrenetRoad;
use common::geometry::Vec2;
use common::messages::{Health, Trajectory, TrajectoryPoint};
use common::time::{Duration, Stamp};

impl FrenetPlanner {
    pub(super) fn output(&mut self, road: &FrenetRoad, plan: &Plan, now: Stamp, reasons: &[String]) -> Trajectory {
        self.sample_candidate(road, &plan.s, &plan.d);
        let dt = self.config.dt_s;
        let mut points = Vec::with_capacity(self.steps + 1);
        for k in 0..=self.steps {
            let (s_m, d_m) = self.frenet[k + 1];
            let position = self.positions[k + 1];
            let velocity = (self.positions[k + 2] - self.positions[k]) / (2.0 * dt);
            let accel = (self.positions[k + 2] - 2.0 * position + self.positions[k]) / (dt * dt);
            let speed = velocity.length();
            let t = k as f64 * dt;
            let (heading_rad, accel_mps2, curvature_1pm) = if speed > 0.05 {
                let curvature = if speed > 0.5 { velocity.perp_dot(accel) / speed.powi(3) } else { 0.0 };
                (velocity.y.atan2(velocity.x), accel.dot(velocity) / speed, curvature)
            } else {
                let frame = road.frame_at(s_m);
                let lane_curvature = frame.curvature_1pm / (1.0 + frame.curvature_1pm * d_m).max(0.1);
                (frame.heading_rad, plan.s.state(t).acceleration, lane_curvature)
            };
            points.push(TrajectoryPoint {
                stamp: now + Duration::from_nanos(self.dt_nanos * k as i64),
                x_m: position.x,
                y_m: position.y,
                heading_rad,
                speed_mps: speed,
                accel_mps2,
                curvature_1pm,
            });
        }
        let finite = points.iter().all(|p| {
            [p.x_m, p.y_m, p.heading_rad, p.speed_mps, p.accel_mps2, p.curvature_1pm].iter().all(|v| v.is_finite())
        });
        let mut reasons = reasons.to_vec();
        if !finite {
            reasons.push("the chosen candidate was not finite".into());
            self.previous = None;
            // Hold where the plan starts (the ego), not at the map's origin.
            let start = road.to_cartesian(plan.s.position(0.0), plan.d.position(0.0, &plan.s));
            return self.hold_still_at(road, now, start, &reasons);
        }
        Trajectory { stamp: now, points, health: health_of(&reasons) }
    }

    /// A stationary trajectory where the ego is (or at the road's start when nothing is known).
    pub(super) fn hold_still(&mut self, input: &PlannerInput<'_>, reasons: &[String]) -> Trajectory {
        self.previous = None;
        let ego = input.ego;
        let road = input.road;
        let position = if ego.pose.position().is_finite() {
            ego.pose.position()
        } else if ego.s_m.is_finite() && ego.d_m.is_finite() {
            road.to_cartesian(ego.s_m, ego.d_m)
        } else {
            road.to_cartesian(0.0, road.lanes().center_d(0))
        };
        self.hold_still_at(road, input.now, position, reasons)
    }

    fn hold_still_at(&self, road: &FrenetRoad, now: Stamp, position: Vec2, reasons: &[String]) -> Trajectory {
        let position = if position.is_finite() { position } else { road.to_cartesian(0.0, road.lanes().center_d(0)) };
        let s = road.to_frenet(position, None).map_or(0.0, |f| f.s_m);
        let frame = road.frame_at(s);
        let points = (0..=self.steps)
            .map(|k| TrajectoryPoint {
                stamp: now + Duration::from_nanos(self.dt_nanos * k as i64),
                x_m: position.x,
                y_m: position.y,
                heading_rad: frame.heading_rad,
                speed_mps: 0.0,
                accel_mps2: 0.0,
                curvature_1pm: 0.0,
            })
            .collect();
        let mut reasons = reasons.to_vec();
        if reasons.is_empty() {
            reasons.push("holding still".into());
        }
        Trajectory { stamp: now, points, health: health_of(&reasons) }
    }
}

fn health_of(reasons: &[String]) -> Health {
    if reasons.is_empty() { Health::Nominal } else { Health::degraded(reasons.join("; ")) }
}
