//! Online calibration of the motion model ([`MotionCalibration`]): the odometry scale, the speed
//! lookahead (the timing offset between the control rows and the motion), the heading lead and
//! the yaw-rate bias, fitted to the filter's own estimates.
//!
//! Every `stride_steps` steps, the estimate `window_steps` steps ago is dead-reckoned over the
//! controls since with the current parameters and compared with the current estimate; the
//! residual (x, y, heading) and its finite-difference Jacobian in the four parameters enter a
//! recursive least-squares fit with forgetting, a Gaussian prior around the configured values,
//! Huber weights (a window with a slip episode or a missed wrong control counts little) and the
//! configured bounds. The estimates track the truth whatever the motion model (the observations
//! tie them to the map), so the fit is consistent; while the model is wrong the cloud lags a
//! little and the first windows underestimate the correction, which later windows make up.
//! Windows that contain an initialisation, an injection, a revised motion decision, a `Spread`
//! motion component, a degraded step or a lost filter are skipped; a `Hold` step is
//! dead-reckoned as a hold.

use super::config::CalibrationConfig;
use super::input::Control;
use super::motion::CtrvStep;
use common::geometry::Pose2;
use common::units::angle_diff;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// The motion model's systematic parameters as the filter currently estimates them: the speed
/// over a step is `odometry_scale * (v + speed_lookahead_steps * dt * a)` (`v` the control's
/// speed, `a` the change since the previous control), the yaw rate the control's plus
/// `yaw_rate_bias_radps`, and the direction of motion leads the heading by
/// `yaw_rate * heading_lead_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotionCalibration {
    /// Actual speed over the control's speed.
    pub odometry_scale: f64,
    /// Speed extrapolation, steps (1: the speed row is one step late).
    pub speed_lookahead_steps: f64,
    /// Heading lead of the direction of motion, seconds.
    pub heading_lead_s: f64,
    /// Added to the control's yaw rate, rad/s.
    pub yaw_rate_bias_radps: f64,
    /// Windows fitted so far (0: the configured values).
    pub windows: u32,
}

impl Default for MotionCalibration {
    fn default() -> Self {
        Self {
            odometry_scale: 1.0,
            speed_lookahead_steps: 0.0,
            heading_lead_s: 0.0,
            yaw_rate_bias_radps: 0.0,
            windows: 0,
        }
    }
}

impl MotionCalibration {
    pub(super) fn from_parameters(theta: [f64; 4], windows: u32) -> Self {
        let [odometry_scale, speed_lookahead_steps, heading_lead_s, yaw_rate_bias_radps] = theta;
        Self { odometry_scale, speed_lookahead_steps, heading_lead_s, yaw_rate_bias_radps, windows }
    }

    pub(super) fn parameters(&self) -> [f64; 4] {
        [self.odometry_scale, self.speed_lookahead_steps, self.heading_lead_s, self.yaw_rate_bias_radps]
    }

    /// The control the motion model applies: speed extrapolated and scaled, yaw rate biased.
    /// `previous` is the previous control's speed and step length.
    #[must_use]
    pub(super) fn apply(&self, control: Control, dt_s: f64, previous: Option<(f64, f64)>) -> Control {
        let mut speed_mps = control.speed_mps;
        if let Some((previous_mps, previous_dt_s)) = previous
            && self.speed_lookahead_steps != 0.0
            && previous_dt_s > 0.0
        {
            let accel_mps2 = (speed_mps - previous_mps) / previous_dt_s;
            let extrapolated_mps = speed_mps + accel_mps2 * self.speed_lookahead_steps * dt_s;
            if extrapolated_mps.is_finite() {
                speed_mps = extrapolated_mps;
            }
        }
        Control {
            speed_mps: self.odometry_scale * speed_mps,
            yaw_rate_radps: control.yaw_rate_radps + self.yaw_rate_bias_radps,
        }
    }
}

/// One step as the calibration replays it.
#[derive(Debug, Clone, Copy)]
pub(super) struct MotionRecord {
    /// The step's control as given (sanitised).
    pub(super) control: Control,
    pub(super) dt_s: f64,
    /// The previous control's speed and step length.
    pub(super) previous: Option<(f64, f64)>,
    /// The step was decided a [`super::MotionComponent::Hold`].
    pub(super) hold: bool,
    /// The step may be part of a window (see the module docs).
    pub(super) valid: bool,
    /// The filter's estimate after the step and its variances (x, y, heading).
    pub(super) pose: Pose2,
    pub(super) variance: [f64; 3],
}

/// Floors of the estimate's standard deviation in a window's residual (x, y in metres, heading
/// in radians): a particle cloud's own covariance underestimates its error.
const RESIDUAL_FLOOR: [f64; 3] = [0.02, 0.02, 0.001];
/// Huber threshold of a window's Mahalanobis residual.
const HUBER_SIGMAS: f64 = 3.0;
/// Finite-difference steps of the four parameters.
const DIFFERENCE_STEPS: [f64; 4] = [1e-4, 1e-3, 1e-3, 1e-4];

/// The recursive fit (see the module docs).
#[derive(Debug, Clone)]
pub(super) struct Calibrator {
    config: CalibrationConfig,
    reference_offset_m: f64,
    prior_mean: [f64; 4],
    estimate: MotionCalibration,
    information: [[f64; 4]; 4],
    vector: [f64; 4],
    records: VecDeque<MotionRecord>,
    steps_since_window: u32,
}

impl Calibrator {
    pub(super) fn new(config: CalibrationConfig, start: MotionCalibration, reference_offset_m: f64) -> Self {
        let mut prior_mean = start.parameters();
        for (k, value) in prior_mean.iter_mut().enumerate() {
            *value = value.clamp(config.lower[k], config.upper[k]);
        }
        Self {
            config,
            reference_offset_m,
            prior_mean,
            estimate: MotionCalibration::from_parameters(prior_mean, 0),
            information: [[0.0; 4]; 4],
            vector: [0.0; 4],
            records: VecDeque::with_capacity(config.window_steps as usize + 2),
            steps_since_window: 0,
        }
    }

    pub(super) fn estimate(&self) -> MotionCalibration {
        self.estimate
    }

    /// Forgets the recorded steps (after an initialisation or a revised decision); the fit stays.
    pub(super) fn clear_window(&mut self) {
        self.records.clear();
    }

    /// Records a step and fits a window when one is due.
    pub(super) fn record(&mut self, record: MotionRecord) {
        if !record.valid {
            self.records.clear();
            return;
        }
        self.records.push_back(record);
        let length = self.config.window_steps as usize + 1;
        while self.records.len() > length {
            self.records.pop_front();
        }
        self.steps_since_window = self.steps_since_window.saturating_add(1);
        if self.records.len() == length && self.steps_since_window >= self.config.stride_steps {
            self.steps_since_window = 0;
            self.fit_window();
        }
    }

    /// The window's first estimate dead-reckoned to its last with `parameters`.
    fn dead_reckon(&self, parameters: [f64; 4]) -> Pose2 {
        let calibration = MotionCalibration::from_parameters(parameters, 0);
        let mut records = self.records.iter();
        let mut pose = records.next().map_or_else(Pose2::default, |r| r.pose);
        for r in records {
            let control = calibration.apply(r.control, r.dt_s, r.previous);
            let ctrv = CtrvStep::new(control, r.dt_s, self.reference_offset_m, calibration.heading_lead_s);
            pose = ctrv.apply(pose, r.hold);
        }
        pose
    }

    fn fit_window(&mut self) {
        let (Some(first), Some(last)) = (self.records.front(), self.records.back()) else { return };
        let variance: [f64; 3] =
            std::array::from_fn(|k| first.variance[k].max(0.0) + last.variance[k].max(0.0) + RESIDUAL_FLOOR[k].powi(2));
        let target = last.pose;
        let theta = self.estimate.parameters();
        let residual_of = |pose: Pose2| {
            [target.x_m - pose.x_m, target.y_m - pose.y_m, angle_diff(target.heading_rad, pose.heading_rad)]
        };
        let residual = residual_of(self.dead_reckon(theta));
        let mut jacobian = [[0.0; 4]; 3];
        for (k, step) in DIFFERENCE_STEPS.iter().enumerate() {
            let mut moved = theta;
            moved[k] += step;
            let shifted = residual_of(self.dead_reckon(moved));
            for row in 0..3 {
                // The residual falls as the prediction moves toward the target.
                jacobian[row][k] = (residual[row] - shifted[row]) / step;
            }
        }
        if !(residual.iter().all(|r| r.is_finite()) && jacobian.iter().flatten().all(|j| j.is_finite())) {
            return;
        }
        let mahalanobis2: f64 = (0..3).map(|row| residual[row].powi(2) / variance[row]).sum();
        let huber = if mahalanobis2 > HUBER_SIGMAS * HUBER_SIGMAS { HUBER_SIGMAS / mahalanobis2.sqrt() } else { 1.0 };
        let forget = 1.0 - 1.0 / self.config.memory_windows;
        // Linearised at theta: J theta' = residual + J theta.
        let observed: [f64; 3] =
            std::array::from_fn(|row| residual[row] + (0..4).map(|k| jacobian[row][k] * theta[k]).sum::<f64>());
        for a in 0..4 {
            self.vector[a] = forget * self.vector[a]
                + huber * (0..3).map(|row| jacobian[row][a] * observed[row] / variance[row]).sum::<f64>();
            for b in 0..4 {
                self.information[a][b] = forget * self.information[a][b]
                    + huber * (0..3).map(|row| jacobian[row][a] * jacobian[row][b] / variance[row]).sum::<f64>();
            }
        }
        let mut matrix = self.information;
        let mut rhs = self.vector;
        for k in 0..4 {
            let prior_information = 1.0 / self.config.prior_sigma[k].powi(2);
            matrix[k][k] += prior_information;
            rhs[k] += prior_information * self.prior_mean[k];
        }
        if let Some(solution) = solve4(matrix, rhs) {
            let bounded: [f64; 4] =
                std::array::from_fn(|k| solution[k].clamp(self.config.lower[k], self.config.upper[k]));
            self.estimate = MotionCalibration::from_parameters(bounded, self.estimate.windows.saturating_add(1));
        }
    }
}

/// Solves the symmetric positive definite system `matrix x = rhs` (Gaussian elimination with
/// partial pivoting); `None` when it is singular or not finite.
fn solve4(mut matrix: [[f64; 4]; 4], mut rhs: [f64; 4]) -> Option<[f64; 4]> {
    for col in 0..4 {
        let pivot = (col..4).max_by(|&a, &b| matrix[a][col].abs().total_cmp(&matrix[b][col].abs()))?;
        if !(matrix[pivot][col].abs() > 1e-300) {
            return None;
        }
        matrix.swap(col, pivot);
        rhs.swap(col, pivot);
        for row in col + 1..4 {
            let factor = matrix[row][col] / matrix[col][col];
            let pivot_row = matrix[col];
            for (value, above) in matrix[row].iter_mut().zip(pivot_row).skip(col) {
                *value -= factor * above;
            }
            rhs[row] -= factor * rhs[col];
        }
    }
    let mut x = [0.0; 4];
    for row in (0..4).rev() {
        let sum: f64 = (row + 1..4).map(|k| matrix[row][k] * x[k]).sum();
        x[row] = (rhs[row] - sum) / matrix[row][row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_small_system() {
        let matrix = [[4.0, 1.0, 0.0, 0.0], [1.0, 3.0, 0.5, 0.0], [0.0, 0.5, 2.0, 0.1], [0.0, 0.0, 0.1, 1.0]];
        let x = [1.0, -2.0, 0.5, 3.0];
        let rhs: [f64; 4] = std::array::from_fn(|r| (0..4).map(|k| matrix[r][k] * x[k]).sum());
        let solved = solve4(matrix, rhs).expect("non-singular");
        assert!(solved.iter().zip(x).all(|(a, b)| (a - b).abs() < 1e-12), "{solved:?}");
        assert!(solve4([[0.0; 4]; 4], rhs).is_none());
    }

    /// Dead reckoning of a vehicle whose odometry reads 4% low and whose gyro is biased: the fit
    /// finds both from exact estimates.
    #[test]
    fn finds_scale_and_bias_from_exact_estimates() {
        let truth =
            MotionCalibration { odometry_scale: 1.04, yaw_rate_bias_radps: -0.01, ..MotionCalibration::default() };
        let mut calibrator = Calibrator::new(CalibrationConfig::default(), MotionCalibration::default(), 0.0);
        let mut pose = Pose2::new(0.0, 0.0, 0.3);
        for step in 0..400 {
            let control = Control {
                speed_mps: 8.0 + (step as f64 * 0.05).sin() * 3.0,
                yaw_rate_radps: (step as f64 * 0.02).cos() * 0.2,
            };
            let applied = truth.apply(control, 0.1, None);
            pose = CtrvStep::new(applied, 0.1, 0.0, 0.0).apply(pose, false);
            let record =
                MotionRecord { control, dt_s: 0.1, previous: None, hold: false, valid: true, pose, variance: [0.0; 3] };
            calibrator.record(record);
        }
        let estimate = calibrator.estimate();
        assert!((estimate.odometry_scale - 1.04).abs() < 1e-3, "{estimate:?}");
        assert!((estimate.yaw_rate_bias_radps + 0.01).abs() < 1e-4, "{estimate:?}");
        assert!(estimate.windows > 50, "{estimate:?}");
    }
}
