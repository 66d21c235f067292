//! Run metrics, aggregated as the run goes (constant memory however long the drive): motion
//! limits over 0.02 s windows as upstream measures them, lane keeping, collisions, localization
//! error, and per-stage step times and input ages in log-bucketed histograms.

use common::geometry::Vec2;
pub use common::histogram::LogHistogram;
use serde::{Deserialize, Serialize};

/// Step-time and input-age statistics of one stage.
#[derive(Debug, Clone, Default)]
pub struct StageStats {
    /// Configured rate, Hz.
    pub rate_hz: f64,
    /// Wall-clock step times, microseconds.
    pub step_us: LogHistogram,
    /// Age of the inputs the stage used when it ran, milliseconds of run time.
    pub input_age_ms: LogHistogram,
    /// Ticks skipped because the previous step was still pending.
    pub skipped_ticks: u64,
    /// Times the stage stalled past the timeout.
    pub stalls: u64,
    /// Step times of the current hour of run time (see [`record_step`](Self::record_step)).
    hour_step_us: LogHistogram,
    /// The hour of run time `hour_step_us` is of.
    hour: u64,
    /// 99th-percentile step time of each hour of run time before the current one, microseconds
    /// (0 for an hour without steps).
    step_p99_by_hour_us: Vec<f64>,
}

/// One hour of run time, seconds: the window of [`StageReport::step_p99_by_hour_us`].
pub const HOUR_S: f64 = 3600.0;

/// The per-stage part of the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageReport {
    /// Configured rate, Hz.
    pub rate_hz: f64,
    /// Steps run.
    pub steps: u64,
    /// Median step time, microseconds (wall clock).
    pub step_p50_us: f64,
    /// 99th-percentile step time, microseconds (wall clock).
    pub step_p99_us: f64,
    /// Median age of the inputs used, milliseconds.
    pub input_age_p50_ms: f64,
    /// Largest age of the inputs used, milliseconds.
    pub input_age_max_ms: f64,
    /// Ticks skipped while busy.
    pub skipped_ticks: u64,
    /// Stalls past the timeout.
    pub stalls: u64,
    /// 99th-percentile step time of each hour of run time, the last one partial, microseconds
    /// (0 for an hour without steps): flat step times over a long drive show as a flat list.
    #[serde(default)]
    pub step_p99_by_hour_us: Vec<f64>,
}

impl StageReport {
    /// A copy with the step times (wall clock) set to 0; see `Report::without_wall_clock`.
    #[must_use]
    pub fn without_wall_clock(&self) -> Self {
        Self { step_p50_us: 0.0, step_p99_us: 0.0, step_p99_by_hour_us: Vec::new(), ..self.clone() }
    }
}

impl StageStats {
    /// Statistics for a stage running at `rate_hz`.
    #[must_use]
    pub fn new(rate_hz: f64) -> Self {
        Self { rate_hz, ..Self::default() }
    }

    /// Records a step that took `step_us` and finished at `run_time_s`, in the whole run's
    /// histogram and in its hour's. Memory stays constant: a finished hour keeps only its p99.
    pub fn record_step(&mut self, run_time_s: f64, step_us: f64) {
        self.step_us.record(step_us);
        let hour = if run_time_s.is_finite() && run_time_s > 0.0 { (run_time_s / HOUR_S) as u64 } else { 0 };
        while self.hour < hour {
            let finished = std::mem::take(&mut self.hour_step_us);
            self.step_p99_by_hour_us.push(if finished.count() > 0 { finished.quantile(0.99) } else { 0.0 });
            self.hour += 1;
        }
        self.hour_step_us.record(step_us);
    }

    /// The report form.
    #[must_use]
    pub fn report(&self) -> StageReport {
        StageReport {
            rate_hz: self.rate_hz,
            steps: self.step_us.count(),
            step_p50_us: self.step_us.quantile(0.5),
            step_p99_us: self.step_us.quantile(0.99),
            input_age_p50_ms: self.input_age_ms.quantile(0.5),
            input_age_max_ms: self.input_age_ms.max(),
            skipped_ticks: self.skipped_ticks,
            stalls: self.stalls,
            step_p99_by_hour_us: self
                .step_p99_by_hour_us
                .iter()
                .copied()
                .chain((self.hour_step_us.count() > 0).then(|| self.hour_step_us.quantile(0.99)))
                .collect(),
        }
    }
}

/// Motion metrics from the ego's positions every tick.
#[derive(Debug, Clone, Default)]
pub struct MotionMetrics {
    last_position: Option<Vec2>,
    last_velocity: Option<Vec2>,
    last_accel: Option<Vec2>,
    /// Largest total acceleration over a 0.02 s window, m/s^2.
    pub max_accel_mps2: f64,
    /// Sample index (tick) of the largest acceleration.
    pub max_accel_tick: u64,
    /// Largest jerk over a 0.02 s window, m/s^3.
    pub max_jerk_mps3: f64,
    /// Sample index (tick) of the largest jerk.
    pub max_jerk_tick: u64,
    ticks: u64,
    /// Largest speed, m/s.
    pub max_speed_mps: f64,
    /// Time spent above the speed limit, seconds.
    pub speed_limit_exceeded_s: f64,
    /// Time with the ego not inside the carriageway, seconds.
    pub outside_lane_s: f64,
    /// Longest time spent straddling a lane line, seconds.
    pub longest_lane_change_s: f64,
    /// Tick at which the longest lane change ended (or was still going on).
    pub longest_lane_change_tick: u64,
    straddling_s: f64,
    last_lane: Option<usize>,
    /// Completed lane changes.
    pub lane_changes: u64,
    /// Sum of speeds, for the mean.
    speed_sum: f64,
    samples: u64,
}

impl MotionMetrics {
    /// Forgets the motion so far (after a teleport, e.g. a kidnapping), so the jump does not
    /// count as speed, acceleration or jerk; the totals stay.
    pub fn restart(&mut self) {
        self.last_position = None;
        self.last_velocity = None;
        self.last_accel = None;
    }

    /// Records the ego's state after one tick of `dt_s`.
    pub fn record(&mut self, position: Vec2, dt_s: f64, speed_limit_mps: f64, d_m: f64, lanes: common::frenet::Lanes) {
        self.ticks += 1;
        if let Some(last) = self.last_position {
            let velocity = (position - last) / dt_s;
            let speed = velocity.length();
            self.max_speed_mps = self.max_speed_mps.max(speed);
            self.speed_sum += speed;
            self.samples += 1;
            if speed > speed_limit_mps {
                self.speed_limit_exceeded_s += dt_s;
            }
            if let Some(last_velocity) = self.last_velocity {
                let accel = (velocity - last_velocity) / dt_s;
                if accel.length() > self.max_accel_mps2 {
                    self.max_accel_mps2 = accel.length();
                    self.max_accel_tick = self.ticks;
                }
                if let Some(last_accel) = self.last_accel {
                    let jerk = ((accel - last_accel) / dt_s).length();
                    if jerk > self.max_jerk_mps3 {
                        self.max_jerk_mps3 = jerk;
                        self.max_jerk_tick = self.ticks;
                    }
                }
                self.last_accel = Some(accel);
            }
            self.last_velocity = Some(velocity);
        }
        self.last_position = Some(position);
        match lanes.lane_of(d_m) {
            None => self.outside_lane_s += dt_s,
            Some(lane) => {
                let off_centre = (d_m - lanes.center_d(lane)).abs();
                // Straddling: the 2 m wide car crosses a line when more than half a lane minus a
                // half car width off the centre.
                if off_centre > 0.5 * lanes.width_m - 1.0 {
                    self.straddling_s += dt_s;
                    if self.straddling_s > self.longest_lane_change_s {
                        self.longest_lane_change_s = self.straddling_s;
                        self.longest_lane_change_tick = self.ticks;
                    }
                } else {
                    self.straddling_s = 0.0;
                }
                if self.last_lane.is_some_and(|last| last != lane) {
                    self.lane_changes += 1;
                }
                self.last_lane = Some(lane);
            }
        }
    }

    /// Mean speed, m/s.
    #[must_use]
    pub fn mean_speed_mps(&self) -> f64 {
        if self.samples == 0 { 0.0 } else { self.speed_sum / self.samples as f64 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_times_are_kept_per_hour_of_run_time() {
        let mut stats = StageStats::new(10.0);
        // Hour 0: 100 us steps; hour 1: none; hour 2 (partial): 300 us steps.
        for k in 0..100 {
            stats.record_step(f64::from(k) * 10.0, 100.0);
        }
        for k in 0..50 {
            stats.record_step(2.0 * HOUR_S + f64::from(k), 300.0);
        }
        let report = stats.report();
        assert_eq!(report.steps, 150);
        assert_eq!(report.step_p99_by_hour_us.len(), 3, "{:?}", report.step_p99_by_hour_us);
        let [first, empty, last] = report.step_p99_by_hour_us[..] else { unreachable!() };
        assert!((first - 100.0).abs() <= 1.0 && empty == 0.0 && (last - 300.0).abs() <= 3.0, "{first} {empty} {last}");
        // A run shorter than an hour has one entry, its whole p99.
        let mut short = StageStats::new(10.0);
        short.record_step(1.0, 42.0);
        assert_eq!(short.report().step_p99_by_hour_us, vec![short.report().step_p99_us]);
    }

    #[test]
    fn histogram_quantiles_are_within_a_percent() {
        let mut histogram = LogHistogram::default();
        for i in 1..=1000 {
            histogram.record(f64::from(i));
        }
        let median = histogram.quantile(0.5);
        assert!((median - 500.0).abs() / 500.0 < 0.011, "{median}");
        assert!((histogram.quantile(0.99) - 990.0).abs() / 990.0 < 0.011);
        assert_eq!(histogram.max(), 1000.0);
        assert_eq!(LogHistogram::default().quantile(0.5), 0.0);
    }

    #[test]
    fn constant_acceleration_is_measured() {
        let mut motion = MotionMetrics::default();
        let lanes = common::frenet::Lanes::default();
        for k in 0..100 {
            let t = f64::from(k) * 0.02;
            motion.record(Vec2::new(0.5 * 2.0 * t * t, 0.0), 0.02, 30.0, 6.0, lanes);
        }
        assert!((motion.max_accel_mps2 - 2.0).abs() < 1e-6, "{}", motion.max_accel_mps2);
        assert!(motion.max_jerk_mps3 < 1e-3);
        assert_eq!(motion.outside_lane_s, 0.0);
    }
}
