//! What the filter learns about its motion model after every step: the correction the
//! observations made to the predicted estimate drives the adaptive process noise
//! ([`AdaptiveNoiseConfig`](super::AdaptiveNoiseConfig)), and the step is recorded for the
//! online calibration ([`super::calibration`]).

use super::ParticleFilter;
use super::calibration::MotionRecord;
use super::config::PoseSigma;
use super::input::Control;
use super::motion::{CtrvStep, MotionComponent, StepMotion};
use common::geometry::Pose2;
use common::units::angle_diff;

/// Steps after an initialisation before a step may enter the calibration or the noise average.
const SETTLING_STEPS: u32 = 10;

/// What a predicted step leaves for [`ParticleFilter::learn_motion`].
#[derive(Debug, Clone, Copy)]
pub(super) struct LearningInput {
    /// The estimate before the step.
    pub(super) previous_mean: Pose2,
    /// The step's control as given (sanitised) and its length.
    pub(super) control: Control,
    pub(super) dt_s: f64,
    /// The previous control's speed and step length.
    pub(super) previous_speed: Option<(f64, f64)>,
    /// No degradation reported in the step.
    pub(super) nominal: bool,
}

impl ParticleFilter {
    /// The motion noise the adaptation asks for (see [`AdaptiveNoiseConfig`](super::AdaptiveNoiseConfig));
    /// `motion_noise` without adaptation.
    pub(super) fn adapted_noise(&self) -> PoseSigma {
        let base = self.config.motion_noise;
        let Some(adaptive) = self.config.adaptive_noise else { return base };
        let bounded = |correction: f64, base: f64| {
            (adaptive.gain * correction).clamp(adaptive.min_factor * base, adaptive.max_factor * base)
        };
        let [along_m, lateral_m, heading_rad] = self.mean_correction;
        let xy_m = bounded(along_m.hypot(lateral_m), base.x_m.max(base.y_m));
        PoseSigma::new(xy_m, xy_m, bounded(heading_rad.abs(), base.heading_rad))
    }

    /// Starts the correction average at the value that gives `motion_noise`.
    pub(super) fn reset_noise_adaptation(&mut self) {
        let base = self.config.motion_noise;
        let gain = self.config.adaptive_noise.map_or(1.0, |a| a.gain);
        self.mean_correction = [base.x_m.max(base.y_m) / gain, 0.0, base.heading_rad / gain];
    }

    /// After a step: the correction of the prediction feeds the noise average, and the step
    /// the calibration (both only for steps that are what the motion model describes; see the
    /// calibration's module docs). `None` for a step without a prediction.
    pub(super) fn learn_motion(&mut self, motion: StepMotion, learned: Option<LearningInput>) {
        let Some(learned) = learned else {
            self.diagnostics.calibration = self.calibration;
            return;
        };
        let d = &self.diagnostics;
        let component = d.motion_component;
        let lost_fit = self.config.recovery.map_or(f64::INFINITY, |r| r.lost_fit);
        let valid = learned.nominal
            && component != MotionComponent::Spread
            && d.injected == 0
            && !d.motion_hypothesis_revised
            && d.best_fit <= lost_fit
            && self.steps_since_init >= SETTLING_STEPS;
        let hold = component == MotionComponent::Hold;
        if valid && let Some(adaptive) = self.config.adaptive_noise {
            let ctrv =
                CtrvStep::new(motion.control, motion.dt_s, self.config.reference_offset_m, motion.heading_lead_s);
            let predicted = ctrv.apply(learned.previous_mean, hold);
            // The correction in the predicted pose's frame (along track, lateral) and in heading.
            let (s, c) = predicted.heading_rad.sin_cos();
            let (dx, dy) = (self.mean.x_m - predicted.x_m, self.mean.y_m - predicted.y_m);
            let correction =
                [c * dx + s * dy, -s * dx + c * dy, angle_diff(self.mean.heading_rad, predicted.heading_rad)];
            if correction.iter().all(|v| v.is_finite()) {
                let a = adaptive.smoothing;
                for (average, value) in self.mean_correction.iter_mut().zip(correction) {
                    *average += a * (value - *average);
                }
            }
        }
        if let Some(calibrator) = &mut self.calibrator {
            if self.diagnostics.motion_hypothesis_revised {
                calibrator.clear_window();
            }
            let c = &self.covariance;
            calibrator.record(MotionRecord {
                control: learned.control,
                dt_s: learned.dt_s,
                previous: learned.previous_speed,
                hold,
                valid,
                pose: self.mean,
                variance: [c[0][0], c[1][1], c[2][2]],
            });
            self.calibration = calibrator.estimate();
        }
        self.diagnostics.calibration = self.calibration;
    }
}
