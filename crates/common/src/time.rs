//! Time: an integer nanosecond [`Stamp`], signed [`Duration`]s between stamps, and [`Stamped<T>`].
//!
//! Messages carry integer stamps so that simulated runs are exact and reproducible; floating-point
//! seconds (`dt_s`) appear only inside the math of a step.

use serde::{Deserialize, Serialize};
use std::ops::{Add, AddAssign, Sub};

/// A point in time, in integer nanoseconds since the start of the run (simulated or wall clock).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Stamp {
    /// Nanoseconds since the start of the run.
    pub nanos: i64,
}

/// A signed span of time in integer nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Duration {
    /// Length of the span in nanoseconds (negative when the end precedes the start).
    pub nanos: i64,
}

const NANOS_PER_SECOND: f64 = 1.0e9;

impl Stamp {
    /// The start of the run.
    pub const ZERO: Stamp = Stamp { nanos: 0 };

    /// A stamp from integer nanoseconds.
    #[must_use]
    pub const fn from_nanos(nanos: i64) -> Self {
        Self { nanos }
    }

    /// A stamp from seconds, rounded to the nearest nanosecond (saturating, NaN maps to zero).
    #[must_use]
    pub fn from_secs_f64(seconds: f64) -> Self {
        Self { nanos: secs_to_nanos(seconds) }
    }

    /// Seconds since the start of the run.
    #[must_use]
    pub fn as_secs_f64(self) -> f64 {
        self.nanos as f64 / NANOS_PER_SECOND
    }

    /// The time elapsed from `earlier` to `self` (negative if `earlier` is later).
    #[must_use]
    pub fn since(self, earlier: Stamp) -> Duration {
        Duration { nanos: self.nanos.saturating_sub(earlier.nanos) }
    }
}

impl Duration {
    /// No time at all.
    pub const ZERO: Duration = Duration { nanos: 0 };

    /// A duration from integer nanoseconds.
    #[must_use]
    pub const fn from_nanos(nanos: i64) -> Self {
        Self { nanos }
    }

    /// A duration from integer milliseconds.
    #[must_use]
    pub const fn from_millis(millis: i64) -> Self {
        Self { nanos: millis.saturating_mul(1_000_000) }
    }

    /// A duration from seconds, rounded to the nearest nanosecond (saturating, NaN maps to zero).
    #[must_use]
    pub fn from_secs_f64(seconds: f64) -> Self {
        Self { nanos: secs_to_nanos(seconds) }
    }

    /// A period from a rate; a non-positive or non-finite rate gives `None`.
    #[must_use]
    pub fn from_rate_hz(rate_hz: f64) -> Option<Self> {
        (rate_hz.is_finite() && rate_hz > 0.0).then(|| Self::from_secs_f64(1.0 / rate_hz))
    }

    /// The duration in seconds.
    #[must_use]
    pub fn as_secs_f64(self) -> f64 {
        self.nanos as f64 / NANOS_PER_SECOND
    }
}

fn secs_to_nanos(seconds: f64) -> i64 {
    // `as` saturates at the i64 range and maps NaN to 0, which is the documented behaviour.
    (seconds * NANOS_PER_SECOND).round() as i64
}

impl Add<Duration> for Stamp {
    type Output = Stamp;
    fn add(self, rhs: Duration) -> Stamp {
        Stamp { nanos: self.nanos.saturating_add(rhs.nanos) }
    }
}

impl AddAssign<Duration> for Stamp {
    fn add_assign(&mut self, rhs: Duration) {
        *self = *self + rhs;
    }
}

impl Sub<Stamp> for Stamp {
    type Output = Duration;
    fn sub(self, rhs: Stamp) -> Duration {
        self.since(rhs)
    }
}

impl Add for Duration {
    type Output = Duration;
    fn add(self, rhs: Duration) -> Duration {
        Duration { nanos: self.nanos.saturating_add(rhs.nanos) }
    }
}

/// A value together with the time it refers to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stamped<T> {
    /// When the value was measured or computed (the time it describes).
    pub stamp: Stamp,
    /// The value.
    pub value: T,
}

impl<T> Stamped<T> {
    /// Pairs a value with its stamp.
    pub fn new(stamp: Stamp, value: T) -> Self {
        Self { stamp, value }
    }

    /// The age of the value at `now`.
    pub fn age_at(&self, now: Stamp) -> Duration {
        now.since(self.stamp)
    }

    /// Transforms the value, keeping the stamp.
    pub fn map<U>(self, f: impl FnOnce(T) -> U) -> Stamped<U> {
        Stamped { stamp: self.stamp, value: f(self.value) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_and_durations() {
        let start = Stamp::from_secs_f64(1.5);
        assert_eq!(start.nanos, 1_500_000_000);
        let later = start + Duration::from_millis(20);
        assert_eq!(later.since(start), Duration::from_nanos(20_000_000));
        assert_eq!((start - later).nanos, -20_000_000);
        assert!((later.as_secs_f64() - 1.52).abs() < 1e-12);
        assert_eq!(Duration::from_rate_hz(50.0), Some(Duration::from_millis(20)));
        assert_eq!(Duration::from_rate_hz(0.0), None);
        assert_eq!(Duration::from_rate_hz(f64::NAN), None);
        assert_eq!(Stamp::from_secs_f64(f64::NAN), Stamp::ZERO);
        let stamped = Stamped::new(start, 3_u32).map(|v| v * 2);
        assert_eq!(stamped.value, 6);
        assert_eq!(stamped.age_at(later), Duration::from_millis(20));
    }
}
