//! A histogram with buckets 1% wide on a log scale: percentiles of step times, input ages and
//! tracking errors in constant memory.

/// A histogram with buckets 1% wide on a log scale, for percentiles in constant memory.
#[derive(Debug, Clone, PartialEq)]
pub struct LogHistogram {
    counts: Vec<u64>,
    total: u64,
    max: f64,
}

const BUCKETS_PER_DECADE: f64 = 230.0; // ln(10) / ln(1.01)
const MIN_VALUE: f64 = 1e-3;
const DECADES: f64 = 12.0;

impl Default for LogHistogram {
    fn default() -> Self {
        Self { counts: vec![0; (BUCKETS_PER_DECADE * DECADES) as usize + 2], total: 0, max: 0.0 }
    }
}

impl LogHistogram {
    /// Records one value (non-finite values are ignored, values below 1e-3 share the first bucket).
    pub fn record(&mut self, value: f64) {
        if !value.is_finite() {
            return;
        }
        let index = if value <= MIN_VALUE {
            0
        } else {
            (((value / MIN_VALUE).log10() * BUCKETS_PER_DECADE) as usize + 1).min(self.counts.len() - 1)
        };
        self.counts[index] += 1;
        self.total += 1;
        self.max = self.max.max(value);
    }

    /// The value below which `quantile` of the records fall (bucket upper edge, within 1%).
    #[must_use]
    pub fn quantile(&self, quantile: f64) -> f64 {
        if self.total == 0 {
            return 0.0;
        }
        let rank = (quantile.clamp(0.0, 1.0) * self.total as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (index, count) in self.counts.iter().enumerate() {
            seen += count;
            if seen >= rank {
                let edge = MIN_VALUE * 10f64.powf(index as f64 / BUCKETS_PER_DECADE);
                return edge.min(self.max);
            }
        }
        self.max
    }

    /// The largest value recorded.
    #[must_use]
    pub fn max(&self) -> f64 {
        self.max
    }

    /// Number of values recorded.
    #[must_use]
    pub fn count(&self) -> u64 {
        self.total
    }
}
