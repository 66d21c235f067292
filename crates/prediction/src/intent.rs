//! Hybrid intent filter: the Gaussian Naive Bayes classifier's per-observation likelihoods
//! combined over time with a discrete Bayes filter over the three intents.
//!
//! Predict: `b'(j) = sum_i T(i, j) b(i)` with a transition matrix `T` that mostly keeps the
//! current intent; update: `b(j) ∝ p(x | j) b'(j)` with the classifier's class-conditional
//! likelihood ([`GaussianNaiveBayes::log_likelihoods`]), in the log domain. A single noisy
//! snapshot then moves the belief only part of the way, while a consistent sequence accumulates
//! evidence, so the intent is steadier and becomes confident earlier than by the snapshot
//! classifier's own flickering posterior. A floor keeps every intent reachable.

use crate::gnb::{GaussianNaiveBayes, Intent, LaneSample};
use serde::{Deserialize, Serialize};

/// Configuration of the filter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IntentFilterConfig {
    /// `transition[i][j]`: probability of intent `j` at the next observation given intent `i`
    /// (rows are normalised on construction; indices as [`Intent::index`]).
    pub transition: [[f64; 3]; 3],
    /// Lowest belief of any intent after an update.
    pub floor: f64,
    /// Upper bound on the magnitude of one observation's log-likelihood ratio, nats: caps the
    /// weight of a single outlier snapshot.
    pub max_log_likelihood_ratio: f64,
    /// The time between observations that `transition` is for, seconds (default 0.1):
    /// [`IntentFilter::update_after`] scales the transition to other gaps.
    #[serde(default = "default_step_s")]
    pub step_s: f64,
}

fn default_step_s() -> f64 {
    0.1
}

impl IntentFilterConfig {
    /// A transition matrix that keeps the intent with probability `stay` per observation and
    /// moves to either other intent with `(1 - stay) / 2`.
    #[must_use]
    pub fn with_stay_probability(stay: f64) -> Self {
        let stay = if stay.is_finite() { stay.clamp(0.0, 1.0) } else { 0.9 };
        let other = 0.5 * (1.0 - stay);
        Self {
            transition: [[stay, other, other], [other, stay, other], [other, other, stay]],
            floor: 1e-4,
            max_log_likelihood_ratio: 2.5,
            step_s: default_step_s(),
        }
    }

    /// The transition matrix estimated from labelled sequences observed every `step_s`: the
    /// maximum-likelihood Markov chain (counts of consecutive label pairs, row-normalised) with
    /// one pseudo-count per entry, so that transitions never seen stay possible. The chain then
    /// reproduces the data's maneuver durations: an intent lasting `n` observations on average
    /// keeps itself with probability about `1 - 1/n`.
    #[must_use]
    pub fn from_label_sequences<'a>(sequences: impl IntoIterator<Item = &'a [Intent]>, step_s: f64) -> Self {
        let mut counts = [[1.0f64; 3]; 3];
        for sequence in sequences {
            for pair in sequence.windows(2) {
                counts[pair[0].index()][pair[1].index()] += 1.0;
            }
        }
        for row in &mut counts {
            let sum: f64 = row.iter().sum();
            row.iter_mut().for_each(|v| *v /= sum);
        }
        let step_s = if step_s.is_finite() && step_s > 0.0 { step_s } else { default_step_s() };
        Self { transition: counts, step_s, ..Self::default() }
    }
}

impl Default for IntentFilterConfig {
    /// At 10 Hz: keep the intent with probability 0.97 per observation.
    fn default() -> Self {
        Self::with_stay_probability(0.97)
    }
}

/// The filter for one object; [`IntentFilter::update`] once per observation.
#[derive(Debug, Clone, PartialEq)]
pub struct IntentFilter {
    config: IntentFilterConfig,
    belief: [f64; 3],
    prior: [f64; 3],
}

impl IntentFilter {
    /// A filter starting from the classifier's class priors. Non-finite or negative transition
    /// entries are treated as 0; a row without mass becomes "stay".
    #[must_use]
    pub fn new(classifier: &GaussianNaiveBayes, mut config: IntentFilterConfig) -> Self {
        for (i, row) in config.transition.iter_mut().enumerate() {
            for value in row.iter_mut() {
                if !(value.is_finite() && *value >= 0.0) {
                    *value = 0.0;
                }
            }
            let sum: f64 = row.iter().sum();
            if sum > 0.0 {
                row.iter_mut().for_each(|v| *v /= sum);
            } else {
                *row = [0.0; 3];
                row[i] = 1.0;
            }
        }
        if !(config.floor.is_finite() && (0.0..0.3).contains(&config.floor)) {
            config.floor = 1e-4;
        }
        if !(config.max_log_likelihood_ratio.is_finite() && config.max_log_likelihood_ratio > 0.0) {
            config.max_log_likelihood_ratio = 2.5;
        }
        if !(config.step_s.is_finite() && config.step_s > 0.0) {
            config.step_s = default_step_s();
        }
        let prior = classifier.log_priors().map(f64::exp);
        Self { config, belief: prior, prior }
    }

    /// The current belief (left, keep, right), summing to 1.
    #[must_use]
    pub fn belief(&self) -> [f64; 3] {
        self.belief
    }

    /// The most probable intent and its probability.
    #[must_use]
    pub fn intent(&self) -> (Intent, f64) {
        let mut best = 0;
        for c in 1..3 {
            if self.belief[c] > self.belief[best] {
                best = c;
            }
        }
        (Intent::ALL[best], self.belief[best])
    }

    /// Back to the class priors (e.g. when the object was lost).
    pub fn reset(&mut self) {
        self.belief = self.prior;
    }

    /// The configuration in use (normalised).
    #[must_use]
    pub fn config(&self) -> &IntentFilterConfig {
        &self.config
    }

    /// The class priors the filter starts from (left, keep, right).
    #[must_use]
    pub fn prior(&self) -> [f64; 3] {
        self.prior
    }

    /// One predict + update step with a new observation taken `step_s` after the previous one;
    /// returns the new belief.
    pub fn update(&mut self, classifier: &GaussianNaiveBayes, sample: &LaneSample) -> [f64; 3] {
        let t = self.config.transition;
        self.update_with(&t, classifier, sample)
    }

    /// [`IntentFilter::update`] for an observation `dt_s` after the previous one: the transition's
    /// off-diagonal probabilities are scaled by `dt_s / step_s` (first order in the rates, the
    /// scale bounded to [0, 10] and every row kept a distribution).
    pub fn update_after(&mut self, classifier: &GaussianNaiveBayes, sample: &LaneSample, dt_s: f64) -> [f64; 3] {
        let ratio = (dt_s / self.config.step_s).clamp(0.0, 10.0);
        let ratio = if ratio.is_finite() { ratio } else { 1.0 };
        if (ratio - 1.0).abs() < 1e-9 {
            return self.update(classifier, sample);
        }
        let mut t = self.config.transition;
        for (i, row) in t.iter_mut().enumerate() {
            let leaving: f64 = (0..3).filter(|j| *j != i).map(|j| row[j]).sum();
            let scale = if leaving * ratio > 1.0 { 1.0 / leaving } else { ratio };
            for (j, value) in row.iter_mut().enumerate() {
                if j != i {
                    *value *= scale;
                }
            }
            row[i] = (1.0 - (0..3).filter(|j| *j != i).map(|j| row[j]).sum::<f64>()).max(0.0);
        }
        self.update_with(&t, classifier, sample)
    }

    fn update_with(&mut self, t: &[[f64; 3]; 3], classifier: &GaussianNaiveBayes, sample: &LaneSample) -> [f64; 3] {
        let predicted = [0, 1, 2].map(|j| (0..3).map(|i| t[i][j] * self.belief[i]).sum::<f64>());
        let likelihoods = classifier.log_likelihoods(sample);
        let best = likelihoods.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let cap = self.config.max_log_likelihood_ratio;
        let mut log_weights = [0, 1, 2].map(|c| predicted[c].ln() + (likelihoods[c] - best).max(-cap));
        if common::gaussian::normalize_log_weights(&mut log_weights) == common::gaussian::Normalization::Degenerate {
            self.belief = self.prior;
            return self.belief;
        }
        let floor = self.config.floor;
        let mut sum = 0.0;
        for w in &mut log_weights {
            *w = w.max(floor);
            sum += *w;
        }
        self.belief = log_weights.map(|w| w / sum);
        self.belief
    }
}
