//! Hybrid intent filter: a Gaussian Naive Bayes classifier's per-observation likelihoods
//! combined over time with a discrete Bayes filter over the intents.
//!
//! Predict: `b'(j) = sum_i T(i, j) b(i)` with a transition matrix `T` that mostly keeps the
//! current intent; update: `b(j) ∝ p(x | j) b'(j)` with the classifier's class-conditional
//! likelihood, in the log domain, each observation's log-likelihood ratio capped. A single noisy
//! snapshot then moves the belief only part of the way, while a consistent sequence accumulates
//! evidence. A floor keeps every intent reachable.
//!
//! [`IntentFilter`] runs over the three classes of a [`GaussianNaiveBayes`].
//! [`PhasedIntentModel`] resolves each lane change into phases (its own Gaussian per phase, a
//! left-to-right chain through them), with the transition matrix estimated from labelled
//! sequences ([`IntentFilterConfig::from_label_sequences`] for the three-class filter): the
//! first phase's Gaussian matches the first moderate lateral speeds of a change, so those
//! become evidence for it. On generated traffic (`tests/intent.rs`: 258 lane changes of 3 to
//! 6 s, noise 0.1 m and 0.1 m/s) the phased filter is confident as early as the snapshot
//! classifier (lead 1.51 s at p > 0.8) with 4 false alarms instead of 18 and 0.95 instead of
//! 1.30 intent flips per vehicle, and at equal false alarms it is earlier than any snapshot
//! operating point (0 false alarms: 1.42 s against 1.38 s for a 2-sample debounce). The
//! predictor fuses it ([`crate::predictor::IntentFusion`]).

use crate::gnb::{Feature, GaussianNaiveBayes, GnbOptions, Intent, LaneSample, TrainError};
use crate::synthetic::IntentTrainingSet;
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
    pub fn new(classifier: &GaussianNaiveBayes, config: IntentFilterConfig) -> Self {
        let config = Self::new_config(config);
        let prior = classifier.log_priors().map(f64::exp);
        Self { config, belief: prior, prior }
    }

    /// The configuration with its rows normalised and bad values replaced by the defaults.
    fn new_config(mut config: IntentFilterConfig) -> IntentFilterConfig {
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
        config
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

/// The filter with the lane changes resolved into phases: a Gaussian Naive Bayes over the states
/// keep, left phase 1..K and right phase 1..K (phase k covers the k-th K-th of a change's
/// duration), and a Markov chain over those states estimated from labelled sequences, so that a
/// change runs through its phases in the data's durations (a left-to-right chain inside each
/// change). The intent is the belief summed over a change's phases.
///
/// Why phases: one Gaussian per intent must cover a whole change, from its slow start to its
/// peak lateral speed, so the first moderate lateral speeds are still better explained by keep
/// and only a large one moves the belief. The first phase's Gaussian is centred on those first
/// moderate speeds, so each early observation is evidence for the change and a sequence of them
/// accumulates: the filter becomes confident earlier, at the same false-alarm rate.
///
/// With K = 1 it is [`IntentFilter`] over the classifier's classes
/// ([`PhasedIntentModel::from_classifier`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PhasedIntentModel {
    phases: usize,
    features: Vec<Feature>,
    lane_width_m: f64,
    lane_center_offset_m: f64,
    /// Per state and feature (row-major, `state * features + feature`): mean, 1 / sigma and
    /// `-ln(sigma) - ln(2 pi) / 2`.
    gaussians: Vec<[f64; 3]>,
    log_priors: Vec<f64>,
    /// Row-major `states x states`: `transition[i * states + j]` = P(j next | i now).
    transition: Vec<f64>,
    config: IntentFilterConfig,
}

impl PhasedIntentModel {
    /// Number of states, `1 + 2 K`.
    #[must_use]
    pub fn states(&self) -> usize {
        1 + 2 * self.phases
    }

    /// Phases per lane change.
    #[must_use]
    pub fn phases(&self) -> usize {
        self.phases
    }

    /// The lane geometry of the engineered features: (lane width, lane-centre offset), metres.
    #[must_use]
    pub fn lane_geometry(&self) -> (f64, f64) {
        (self.lane_width_m, self.lane_center_offset_m)
    }

    /// The state of an intent and phase (0 for keep).
    fn state(&self, intent: Intent, phase: usize) -> usize {
        match intent {
            Intent::Keep => 0,
            Intent::Left => 1 + phase.min(self.phases - 1),
            Intent::Right => 1 + self.phases + phase.min(self.phases - 1),
        }
    }

    /// The intent of a state.
    fn intent_of(&self, state: usize) -> Intent {
        if state == 0 {
            Intent::Keep
        } else if state <= self.phases {
            Intent::Left
        } else {
            Intent::Right
        }
    }

    /// Trains on a labelled training set with `phases` phases per change (at least 1): per state
    /// and feature the mean and the variance (floored as in [`GaussianNaiveBayes::train`]), the
    /// state priors, and the transition matrix from consecutive states of each sequence with one
    /// pseudo-count per entry. `filter` supplies the floor, the cap and the step (its transition
    /// is replaced).
    pub fn train(
        set: &IntentTrainingSet,
        options: &GnbOptions,
        phases: usize,
        filter: IntentFilterConfig,
    ) -> Result<Self, TrainError> {
        if phases == 0 || phases > 16 {
            return Err(TrainError::BadOptions(format!("{phases} phases (1..=16)")));
        }
        if set.samples.is_empty() {
            return Err(TrainError::Empty);
        }
        if set.labels.len() != set.samples.len() || set.progress.len() != set.samples.len() {
            return Err(TrainError::LengthMismatch { samples: set.samples.len(), labels: set.labels.len() });
        }
        if options.features.is_empty() || !(options.lane_width_m.is_finite() && options.lane_width_m > 0.0) {
            return Err(TrainError::BadOptions("no features or a bad lane width".into()));
        }
        let mut model = Self {
            phases,
            features: options.features.clone(),
            lane_width_m: options.lane_width_m,
            lane_center_offset_m: options.lane_center_offset_m,
            gaussians: Vec::new(),
            log_priors: Vec::new(),
            transition: Vec::new(),
            config: IntentFilter::new_config(filter),
        };
        let states = model.states();
        let labels: Vec<usize> = set
            .labels
            .iter()
            .zip(&set.progress)
            .map(|(label, progress)| {
                let phase = progress.map_or(0, |p| (p * phases as f64).floor() as usize);
                model.state(*label, phase)
            })
            .collect();
        let mut counts = vec![0usize; states];
        labels.iter().for_each(|s| counts[*s] += 1);
        if let Some(empty) = counts.iter().position(|c| *c == 0) {
            return Err(TrainError::MissingClass(model.intent_of(empty)));
        }
        let total = set.samples.len() as f64;
        model.log_priors = counts.iter().map(|c| (*c as f64 / total).ln()).collect();
        let (width, center) = (options.lane_width_m, options.lane_center_offset_m);
        let feature_count = options.features.len();
        model.gaussians = vec![[0.0; 3]; states * feature_count];
        for (f, feature) in options.features.iter().enumerate() {
            let mut sum = vec![0.0; states];
            let mut overall = 0.0;
            for (index, (sample, state)) in set.samples.iter().zip(&labels).enumerate() {
                let value = feature.value(sample, width, center);
                if !value.is_finite() {
                    return Err(TrainError::NotFinite { index });
                }
                sum[*state] += value;
                overall += value;
            }
            let mean: Vec<f64> = (0..states).map(|s| sum[s] / counts[s] as f64).collect();
            let overall_mean = overall / total;
            let mut squares = vec![0.0; states];
            let mut overall_squares = 0.0;
            for (sample, state) in set.samples.iter().zip(&labels) {
                let value = feature.value(sample, width, center);
                squares[*state] += (value - mean[*state]).powi(2);
                overall_squares += (value - overall_mean).powi(2);
            }
            let floor = options.variance_floor.max(0.0) + 1e-9 * overall_squares / total;
            for state in 0..states {
                let variance = (squares[state] / counts[state] as f64).max(floor).max(1e-12);
                let sigma = variance.sqrt();
                model.gaussians[state * feature_count + f] =
                    [mean[state], 1.0 / sigma, -sigma.ln() - 0.5 * std::f64::consts::TAU.ln()];
            }
        }
        let mut transition = vec![1.0; states * states];
        for range in &set.sequences {
            for pair in labels[range.clone()].windows(2) {
                transition[pair[0] * states + pair[1]] += 1.0;
            }
        }
        for row in transition.chunks_mut(states) {
            let sum: f64 = row.iter().sum();
            row.iter_mut().for_each(|v| *v /= sum);
        }
        model.transition = transition;
        if !model.gaussians.iter().flatten().all(|v| v.is_finite()) {
            return Err(TrainError::BadOptions("a feature overflows".into()));
        }
        Ok(model)
    }

    /// The three-class classifier as a one-phase model with `filter`'s transition matrix (what
    /// [`IntentFilter`] computes).
    #[must_use]
    pub fn from_classifier(classifier: &GaussianNaiveBayes, filter: IntentFilterConfig) -> Self {
        let config = IntentFilter::new_config(filter);
        let (lane_width_m, lane_center_offset_m) = classifier.lane_geometry();
        let features = classifier.features().to_vec();
        let (means, variances) = classifier.moments();
        // States in this model's order: keep, left, right.
        let order = [Intent::Keep, Intent::Left, Intent::Right];
        let mut gaussians = Vec::with_capacity(3 * features.len());
        for intent in order {
            for (mean, variance) in means.iter().zip(variances) {
                let sigma = variance[intent.index()].sqrt();
                gaussians.push([mean[intent.index()], 1.0 / sigma, -sigma.ln() - 0.5 * std::f64::consts::TAU.ln()]);
            }
        }
        let priors = classifier.log_priors();
        let transition =
            order.iter().flat_map(|from| order.iter().map(|to| config.transition[from.index()][to.index()])).collect();
        Self {
            phases: 1,
            features,
            lane_width_m,
            lane_center_offset_m,
            gaussians,
            log_priors: order.iter().map(|i| priors[i.index()]).collect(),
            transition,
            config,
        }
    }

    /// `ln p(x | state)` for every state, into `out` (length [`PhasedIntentModel::states`]).
    pub fn log_likelihoods_into(&self, sample: &LaneSample, out: &mut [f64]) {
        let feature_count = self.features.len();
        out.iter_mut().for_each(|v| *v = 0.0);
        for (f, feature) in self.features.iter().enumerate() {
            let value = feature.value(sample, self.lane_width_m, self.lane_center_offset_m);
            for (state, total) in out.iter_mut().enumerate() {
                let [mean, inverse_sigma, log_norm] = self.gaussians[state * feature_count + f];
                let z = ((value - mean) * inverse_sigma).clamp(-1e100, 1e100);
                let z = if z.is_nan() { 1e100 } else { z };
                *total += log_norm - 0.5 * z * z;
            }
        }
    }

    /// The intent prior (left, keep, right): the state priors summed over phases.
    #[must_use]
    pub fn intent_prior(&self) -> [f64; 3] {
        let mut prior = [0.0; 3];
        for (state, log_prior) in self.log_priors.iter().enumerate() {
            prior[self.intent_of(state).index()] += log_prior.exp();
        }
        prior
    }

    /// The single-snapshot posterior over intents (state priors times the likelihood, summed over
    /// phases), for comparison with the filter.
    #[must_use]
    pub fn snapshot(&self, sample: &LaneSample) -> [f64; 3] {
        let mut joint = vec![0.0; self.states()];
        self.log_likelihoods_into(sample, &mut joint);
        joint.iter_mut().zip(&self.log_priors).for_each(|(j, p)| *j += p);
        if common::gaussian::normalize_log_weights(&mut joint) == common::gaussian::Normalization::Degenerate {
            return self.intent_prior();
        }
        let mut intent = [0.0; 3];
        for (state, p) in joint.iter().enumerate() {
            intent[self.intent_of(state).index()] += p;
        }
        intent
    }

    /// A filter at the state priors.
    #[must_use]
    pub fn filter(&self) -> PhasedIntentFilter {
        let belief: Vec<f64> = self.log_priors.iter().map(|p| p.exp()).collect();
        PhasedIntentFilter { belief, scratch: vec![0.0; self.states()], likelihoods: vec![0.0; self.states()] }
    }
}

/// The belief of one object under a [`PhasedIntentModel`]; [`PhasedIntentFilter::update_after`]
/// once per observation.
#[derive(Debug, Clone, PartialEq)]
pub struct PhasedIntentFilter {
    belief: Vec<f64>,
    scratch: Vec<f64>,
    likelihoods: Vec<f64>,
}

impl PhasedIntentFilter {
    /// Back to the state priors.
    pub fn reset(&mut self, model: &PhasedIntentModel) {
        for (b, p) in self.belief.iter_mut().zip(&model.log_priors) {
            *b = p.exp();
        }
    }

    /// The belief over intents (left, keep, right): the states summed over phases.
    #[must_use]
    pub fn intent_belief(&self, model: &PhasedIntentModel) -> [f64; 3] {
        let mut intent = [0.0; 3];
        for (state, p) in self.belief.iter().enumerate() {
            intent[model.intent_of(state).index()] += p;
        }
        intent
    }

    /// One predict + update step with an observation `dt_s` after the previous one (the
    /// transition's off-diagonal probabilities scaled by `dt_s / step_s` as in
    /// [`IntentFilter::update_after`]); returns the belief over intents.
    pub fn update_after(&mut self, model: &PhasedIntentModel, sample: &LaneSample, dt_s: f64) -> [f64; 3] {
        let states = model.states();
        let ratio = (dt_s / model.config.step_s).clamp(0.0, 10.0);
        let ratio = if ratio.is_finite() { ratio } else { 1.0 };
        // Predict: scratch(j) = sum_i T'(i, j) b(i), T' = I + ratio (T - I), rows kept valid.
        self.scratch.iter_mut().for_each(|v| *v = 0.0);
        for (i, b) in self.belief.iter().enumerate() {
            let row = &model.transition[i * states..(i + 1) * states];
            let leaving = 1.0 - row[i];
            let scale = if leaving * ratio > 1.0 { 1.0 / leaving } else { ratio };
            for (j, t) in row.iter().enumerate() {
                if j != i {
                    self.scratch[j] += scale * t * b;
                }
            }
            self.scratch[i] += (1.0 - scale * leaving).max(0.0) * b;
        }
        model.log_likelihoods_into(sample, &mut self.likelihoods);
        let best = self.likelihoods.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let cap = model.config.max_log_likelihood_ratio;
        for (predicted, likelihood) in self.scratch.iter_mut().zip(&self.likelihoods) {
            *predicted = predicted.ln() + (likelihood - best).max(-cap);
        }
        if common::gaussian::normalize_log_weights(&mut self.scratch) == common::gaussian::Normalization::Degenerate {
            self.reset(model);
            return self.intent_belief(model);
        }
        let floor = model.config.floor / states as f64;
        let mut sum = 0.0;
        for (b, w) in self.belief.iter_mut().zip(&self.scratch) {
            *b = w.max(floor);
            sum += *b;
        }
        self.belief.iter_mut().for_each(|b| *b /= sum);
        self.intent_belief(model)
    }
}
