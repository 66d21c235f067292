//! Gaussian Naive Bayes lane-change intent classifier (the Udacity prediction lesson's exercise):
//! per-class feature means, variances and priors; prediction in the log domain; a configurable
//! feature set with engineered features; loaders for the lesson's `train_states.txt` /
//! `train_labels.txt` formats; k-fold cross-validation with a seeded shuffle.
//!
//! Zero variance: a class whose feature is constant in the training data (or has a single
//! sample) would give an infinitely peaked density. Every variance is therefore raised to at
//! least [`GnbOptions::variance_floor`] (default 1e-4, in the feature's squared unit, i.e. 1 cm
//! or 1 cm/s), plus `1e-9` times the feature's variance over the whole training set (as
//! scikit-learn's `var_smoothing`). Log-densities are computed with the standardised residual
//! clamped to +-1e100, so the log-probabilities are finite for any finite feature values.

use common::error::{DataError, DataErrorKind, Separator, parse_columns, read_text};
use rand::RngExt;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A lane-change intent: the lesson's three classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Intent {
    /// Changing to the lane on the left.
    Left,
    /// Keeping the lane.
    Keep,
    /// Changing to the lane on the right.
    Right,
}

impl Intent {
    /// Every intent, in index order.
    pub const ALL: [Intent; 3] = [Intent::Left, Intent::Keep, Intent::Right];

    /// The label used in the data files (`left`, `keep`, `right`).
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Intent::Left => "left",
            Intent::Keep => "keep",
            Intent::Right => "right",
        }
    }

    /// The intent for a data-file label, if it is one.
    #[must_use]
    pub fn from_label(label: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|i| i.label() == label)
    }

    /// Index 0, 1, 2 for left, keep, right.
    #[must_use]
    pub fn index(self) -> usize {
        self as usize
    }
}

/// One observation in the lesson's format: Frenet position and velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LaneSample {
    /// Along the road, metres.
    pub s_m: f64,
    /// Across the road (right of the reference line), metres.
    pub d_m: f64,
    /// ds/dt, m/s.
    pub s_dot_mps: f64,
    /// dd/dt, m/s (negative moves left).
    pub d_dot_mps: f64,
}

/// A feature the classifier can use: raw coordinates or engineered ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Feature {
    /// Raw `s`, metres.
    S,
    /// Raw `d`, metres.
    D,
    /// Raw `s_dot`, m/s.
    SDot,
    /// Raw `d_dot`, m/s.
    DDot,
    /// Position within the lane, `d mod lane_width`, metres (0 at the left line).
    LanePosition,
    /// Signed offset from the nearest lane centre, metres (negative left of it); lane centres are
    /// at `lane_center_offset_m + k * w`.
    LaneOffset,
    /// Distance from the nearest lane centre, `|LaneOffset|`, metres.
    AbsLaneOffset,
    /// Index of the nearest lane centre, as a number.
    LaneIndex,
    /// Compressed lateral velocity, `sign(d_dot) sqrt(|d_dot| / 1 m/s)`: closer to Gaussian per
    /// class than the raw `d_dot`, whose lane-change classes have long tails towards zero.
    DDotRoot,
    /// Lateral velocity direction: `tanh(d_dot / 0.2 m/s)`, -1 left, 0 none, +1 right.
    LateralDirection,
    /// Heading relative to the lane, `atan2(d_dot, s_dot)`, radians.
    RelativeHeading,
    /// Signed offset from the nearest lane centre one second ahead at constant `d_dot`, metres.
    LaneOffsetIn1s,
}

impl Feature {
    /// Every feature, for listing in help texts.
    pub const ALL: [Feature; 12] = [
        Feature::S,
        Feature::D,
        Feature::SDot,
        Feature::DDot,
        Feature::LanePosition,
        Feature::LaneOffset,
        Feature::AbsLaneOffset,
        Feature::LaneIndex,
        Feature::DDotRoot,
        Feature::LateralDirection,
        Feature::RelativeHeading,
        Feature::LaneOffsetIn1s,
    ];

    /// The feature's name on command lines.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Feature::S => "s",
            Feature::D => "d",
            Feature::SDot => "s_dot",
            Feature::DDot => "d_dot",
            Feature::LanePosition => "lane_position",
            Feature::LaneOffset => "lane_offset",
            Feature::AbsLaneOffset => "abs_lane_offset",
            Feature::LaneIndex => "lane_index",
            Feature::DDotRoot => "d_dot_root",
            Feature::LateralDirection => "lateral_direction",
            Feature::RelativeHeading => "relative_heading",
            Feature::LaneOffsetIn1s => "lane_offset_1s",
        }
    }

    /// Parses a comma-separated list of feature names.
    pub fn parse_list(text: &str) -> Result<Vec<Feature>, String> {
        let features: Result<Vec<Feature>, String> = text
            .split(',')
            .map(str::trim)
            .filter(|name| !name.is_empty())
            .map(|name| {
                Feature::ALL.into_iter().find(|f| f.name() == name).ok_or_else(|| {
                    let known: Vec<&str> = Feature::ALL.iter().map(|f| f.name()).collect();
                    format!("unknown feature '{name}' (known: {})", known.join(", "))
                })
            })
            .collect();
        let features = features?;
        if features.is_empty() {
            return Err("the feature list is empty".into());
        }
        Ok(features)
    }

    /// The feature's value for a sample on lanes of `lane_width_m` whose centres are at
    /// `lane_center_offset_m + k * lane_width_m`.
    #[must_use]
    pub fn value(self, sample: &LaneSample, lane_width_m: f64, lane_center_offset_m: f64) -> f64 {
        let w = lane_width_m;
        let offset = |d_m: f64| (d_m - lane_center_offset_m + 0.5 * w).rem_euclid(w) - 0.5 * w;
        match self {
            Feature::S => sample.s_m,
            Feature::D => sample.d_m,
            Feature::SDot => sample.s_dot_mps,
            Feature::DDot => sample.d_dot_mps,
            Feature::LanePosition => sample.d_m.rem_euclid(lane_width_m),
            Feature::LaneOffset => offset(sample.d_m),
            Feature::AbsLaneOffset => offset(sample.d_m).abs(),
            Feature::LaneIndex => ((sample.d_m - lane_center_offset_m) / w).round(),
            Feature::DDotRoot => sample.d_dot_mps.signum() * sample.d_dot_mps.abs().sqrt(),
            Feature::LateralDirection => (sample.d_dot_mps / 0.2).tanh(),
            Feature::RelativeHeading => sample.d_dot_mps.atan2(sample.s_dot_mps),
            Feature::LaneOffsetIn1s => offset(sample.d_m + sample.d_dot_mps),
        }
    }
}

/// The default feature set: raw `d` and `d_dot`, the distance from the nearest lane centre and
/// the compressed lateral velocity. On the lesson's training data it cross-validates at
/// (10 folds, seed 1: 84.5%; seeds 1-3 averaged: 84.7%) against 83.3% for the lesson's own
/// [`LESSON_FEATURES`]; it was chosen by
/// a search over feature subsets scored by cross-validation (so the figure is slightly optimistic).
pub const DEFAULT_FEATURES: [Feature; 4] = [Feature::D, Feature::DDot, Feature::AbsLaneOffset, Feature::DDotRoot];

/// The lesson's reference feature set: `s`, `d mod 4`, `s_dot`, `d_dot`.
pub const LESSON_FEATURES: [Feature; 4] = [Feature::S, Feature::LanePosition, Feature::SDot, Feature::DDot];

/// Training options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GnbOptions {
    /// The features, in order.
    pub features: Vec<Feature>,
    /// Lane width for the engineered features, metres (the lesson's data: 4).
    pub lane_width_m: f64,
    /// Where lane centres are, modulo the lane width, metres. The lesson's data has its
    /// keep-lane samples around d = 0, 4, 8, so 0 there; the Udacity highway map would use 2.
    pub lane_center_offset_m: f64,
    /// Lowest variance of any class and feature, in the feature's squared unit (see the module docs).
    pub variance_floor: f64,
}

impl Default for GnbOptions {
    fn default() -> Self {
        Self { features: DEFAULT_FEATURES.to_vec(), lane_width_m: 4.0, lane_center_offset_m: 0.0, variance_floor: 1e-4 }
    }
}

/// Why a classifier could not be trained.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainError {
    /// No samples at all.
    #[error("no training samples")]
    Empty,
    /// Different numbers of samples and labels.
    #[error("{samples} samples but {labels} labels")]
    LengthMismatch {
        /// Number of samples.
        samples: usize,
        /// Number of labels.
        labels: usize,
    },
    /// A class has no sample, so it has no mean.
    #[error("class '{}' has no training sample", .0.label())]
    MissingClass(Intent),
    /// A sample or an option is not finite or out of range.
    #[error("sample {index}: a value is not finite")]
    NotFinite {
        /// 0-based sample index.
        index: usize,
    },
    /// The options are unusable.
    #[error("bad options: {0}")]
    BadOptions(String),
}

/// A trained Gaussian Naive Bayes classifier.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaussianNaiveBayes {
    features: Vec<Feature>,
    lane_width_m: f64,
    lane_center_offset_m: f64,
    log_priors: [f64; 3],
    /// Per feature, per class.
    means: Vec<[f64; 3]>,
    /// Per feature, per class (floored).
    variances: Vec<[f64; 3]>,
}

impl GaussianNaiveBayes {
    /// Trains on samples and their labels.
    pub fn train(samples: &[LaneSample], labels: &[Intent], options: &GnbOptions) -> Result<Self, TrainError> {
        if samples.len() != labels.len() {
            return Err(TrainError::LengthMismatch { samples: samples.len(), labels: labels.len() });
        }
        if samples.is_empty() {
            return Err(TrainError::Empty);
        }
        if options.features.is_empty() {
            return Err(TrainError::BadOptions("no features".into()));
        }
        if !(options.lane_width_m.is_finite() && options.lane_width_m > 0.0) {
            return Err(TrainError::BadOptions(format!("lane width {} m", options.lane_width_m)));
        }
        if !(options.variance_floor.is_finite() && options.variance_floor > 0.0) {
            return Err(TrainError::BadOptions(format!("variance floor {}", options.variance_floor)));
        }
        if let Some(index) =
            samples.iter().position(|s| ![s.s_m, s.d_m, s.s_dot_mps, s.d_dot_mps].iter().all(|v| v.is_finite()))
        {
            return Err(TrainError::NotFinite { index });
        }
        let mut counts = [0usize; 3];
        for label in labels {
            counts[label.index()] += 1;
        }
        if let Some(missing) = Intent::ALL.into_iter().find(|i| counts[i.index()] == 0) {
            return Err(TrainError::MissingClass(missing));
        }
        let total = samples.len() as f64;
        let log_priors = counts.map(|c| (c as f64 / total).ln());
        let width = options.lane_width_m;
        let center = options.lane_center_offset_m;
        if !center.is_finite() {
            return Err(TrainError::BadOptions(format!("lane centre offset {center} m")));
        }
        let mut means = Vec::with_capacity(options.features.len());
        let mut variances = Vec::with_capacity(options.features.len());
        for feature in &options.features {
            // Two passes per class (mean, then squared deviations) for accuracy.
            let mut sum = [0.0; 3];
            let mut overall_sum = 0.0;
            for (sample, label) in samples.iter().zip(labels) {
                let value = feature.value(sample, width, center);
                sum[label.index()] += value;
                overall_sum += value;
            }
            let mean = [0, 1, 2].map(|c| sum[c] / counts[c] as f64);
            let overall_mean = overall_sum / total;
            let mut squares = [0.0; 3];
            let mut overall_squares = 0.0;
            for (sample, label) in samples.iter().zip(labels) {
                let value = feature.value(sample, width, center);
                squares[label.index()] += (value - mean[label.index()]).powi(2);
                overall_squares += (value - overall_mean).powi(2);
            }
            let floor = options.variance_floor + 1e-9 * overall_squares / total;
            let variance = [0, 1, 2].map(|c| (squares[c] / counts[c] as f64).max(floor));
            if !mean.iter().chain(&variance).all(|v| v.is_finite()) {
                return Err(TrainError::BadOptions(format!("feature {} overflows", feature.name())));
            }
            means.push(mean);
            variances.push(variance);
        }
        Ok(Self {
            features: options.features.clone(),
            lane_width_m: width,
            lane_center_offset_m: center,
            log_priors,
            means,
            variances,
        })
    }

    /// The features in use.
    #[must_use]
    pub fn features(&self) -> &[Feature] {
        &self.features
    }

    /// The lane geometry of the engineered features: (lane width, lane-centre offset), metres.
    #[must_use]
    pub fn lane_geometry(&self) -> (f64, f64) {
        (self.lane_width_m, self.lane_center_offset_m)
    }

    /// Per feature, the per-class means and (floored) variances (left, keep, right).
    #[must_use]
    pub fn moments(&self) -> (&[[f64; 3]], &[[f64; 3]]) {
        (&self.means, &self.variances)
    }

    /// Log prior of each class (left, keep, right).
    #[must_use]
    pub fn log_priors(&self) -> [f64; 3] {
        self.log_priors
    }

    /// `ln p(x | class)` for each class (left, keep, right), without the prior. Finite for any
    /// finite sample.
    #[must_use]
    pub fn log_likelihoods(&self, sample: &LaneSample) -> [f64; 3] {
        let mut result = [0.0; 3];
        for ((feature, mean), variance) in self.features.iter().zip(&self.means).zip(&self.variances) {
            let value = feature.value(sample, self.lane_width_m, self.lane_center_offset_m);
            for c in 0..3 {
                let sigma = variance[c].sqrt();
                let z = ((value - mean[c]) / sigma).clamp(-1e100, 1e100);
                let z = if z.is_nan() { 1e100 } else { z };
                result[c] += -0.5 * z * z - sigma.ln() - 0.5 * (std::f64::consts::TAU).ln();
            }
        }
        result
    }

    /// Normalised log posterior `ln p(class | x)` for each class (left, keep, right).
    #[must_use]
    pub fn log_posterior(&self, sample: &LaneSample) -> [f64; 3] {
        let likelihoods = self.log_likelihoods(sample);
        let joint = [0, 1, 2].map(|c| likelihoods[c] + self.log_priors[c]);
        // Subtract the maximum first: with huge magnitudes `max + ln(sum)` would round to `max`.
        let max = joint.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let shifted = joint.map(|j| j - max);
        let normaliser = common::gaussian::log_sum_exp(&shifted);
        shifted.map(|j| j - normaliser)
    }

    /// The most probable intent.
    #[must_use]
    pub fn predict(&self, sample: &LaneSample) -> Intent {
        let posterior = self.log_posterior(sample);
        let mut best = 0;
        for c in 1..3 {
            if posterior[c] > posterior[best] {
                best = c;
            }
        }
        Intent::ALL[best]
    }

    /// The confusion matrix on labelled samples.
    #[must_use]
    pub fn evaluate(&self, samples: &[LaneSample], labels: &[Intent]) -> ConfusionMatrix {
        let mut confusion = ConfusionMatrix::default();
        for (sample, label) in samples.iter().zip(labels) {
            confusion.add(*label, self.predict(sample));
        }
        confusion
    }
}

/// Counts of (true intent, predicted intent).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ConfusionMatrix {
    /// `counts[true][predicted]`, indexed by [`Intent::index`].
    pub counts: [[usize; 3]; 3],
}

impl ConfusionMatrix {
    /// Records one prediction.
    pub fn add(&mut self, truth: Intent, predicted: Intent) {
        self.counts[truth.index()][predicted.index()] += 1;
    }

    /// Adds another matrix's counts.
    pub fn merge(&mut self, other: &ConfusionMatrix) {
        for (row, other_row) in self.counts.iter_mut().zip(&other.counts) {
            for (count, other_count) in row.iter_mut().zip(other_row) {
                *count += other_count;
            }
        }
    }

    /// Number of predictions recorded.
    #[must_use]
    pub fn total(&self) -> usize {
        self.counts.iter().flatten().sum()
    }

    /// Fraction of correct predictions (0 when empty).
    #[must_use]
    pub fn accuracy(&self) -> f64 {
        let correct: usize = (0..3).map(|c| self.counts[c][c]).sum();
        if self.total() == 0 { 0.0 } else { correct as f64 / self.total() as f64 }
    }
}

/// The result of k-fold cross-validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrossValidation {
    /// Number of folds.
    pub folds: usize,
    /// Pooled confusion matrix over every held-out fold.
    pub confusion: ConfusionMatrix,
    /// Accuracy of each fold.
    pub fold_accuracies: Vec<f64>,
}

impl CrossValidation {
    /// Pooled accuracy.
    #[must_use]
    pub fn accuracy(&self) -> f64 {
        self.confusion.accuracy()
    }
}

/// k-fold cross-validation: the samples are shuffled with a ChaCha8 generator seeded by `seed`,
/// split into `folds` nearly equal folds, and each fold is predicted by a classifier trained on
/// the others.
pub fn cross_validate(
    samples: &[LaneSample],
    labels: &[Intent],
    options: &GnbOptions,
    folds: usize,
    seed: u64,
) -> Result<CrossValidation, TrainError> {
    if samples.len() != labels.len() {
        return Err(TrainError::LengthMismatch { samples: samples.len(), labels: labels.len() });
    }
    if !(2..=samples.len()).contains(&folds) {
        return Err(TrainError::BadOptions(format!("{folds} folds for {} samples", samples.len())));
    }
    let mut order: Vec<usize> = (0..samples.len()).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for i in (1..order.len()).rev() {
        let j = rng.random_range(0..=i);
        order.swap(i, j);
    }
    let mut confusion = ConfusionMatrix::default();
    let mut fold_accuracies = Vec::with_capacity(folds);
    let n = samples.len();
    let mut train_samples = Vec::with_capacity(n);
    let mut train_labels = Vec::with_capacity(n);
    for fold in 0..folds {
        let (start, end) = (fold * n / folds, (fold + 1) * n / folds);
        train_samples.clear();
        train_labels.clear();
        for (position, index) in order.iter().enumerate() {
            if !(start..end).contains(&position) {
                train_samples.push(samples[*index]);
                train_labels.push(labels[*index]);
            }
        }
        let model = GaussianNaiveBayes::train(&train_samples, &train_labels, options)?;
        let mut fold_confusion = ConfusionMatrix::default();
        for index in &order[start..end] {
            fold_confusion.add(labels[*index], model.predict(&samples[*index]));
        }
        fold_accuracies.push(fold_confusion.accuracy());
        confusion.merge(&fold_confusion);
    }
    Ok(CrossValidation { folds, confusion, fold_accuracies })
}

/// Samples with their labels, as loaded from a states file and a labels file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LabelledSamples {
    /// The observations.
    pub samples: Vec<LaneSample>,
    /// One label per observation.
    pub labels: Vec<Intent>,
}

impl LabelledSamples {
    /// Loads a states file (`s, d, s_dot, d_dot` per line, comma separated) and a labels file
    /// (`left`, `keep` or `right` per line). Errors name the file and the line.
    pub fn load(states_path: &Path, labels_path: &Path) -> Result<Self, DataError> {
        let states_text = read_text(states_path)?;
        let labels_text = read_text(labels_path)?;
        Self::parse(&states_text, &states_path.display().to_string(), &labels_text, &labels_path.display().to_string())
    }

    /// Parses the two formats from text; the file names are used in errors.
    pub fn parse(
        states_text: &str,
        states_file: &str,
        labels_text: &str,
        labels_file: &str,
    ) -> Result<Self, DataError> {
        let states = parse_states(states_text, states_file)?;
        let labels = parse_labels(labels_text, labels_file)?;
        if states.len() != labels.len() {
            let common = states.len().min(labels.len());
            return Err(if states.len() > labels.len() {
                DataError::at_line(
                    states_file,
                    states[common].0,
                    DataErrorKind::Invalid(format!(
                        "row {} has no label: {labels_file} has only {} labels",
                        common + 1,
                        labels.len()
                    )),
                )
            } else {
                DataError::at_line(
                    labels_file,
                    labels[common].0,
                    DataErrorKind::Invalid(format!(
                        "label {} has no state row: {states_file} has only {} rows",
                        common + 1,
                        states.len()
                    )),
                )
            });
        }
        Ok(Self {
            samples: states.into_iter().map(|(_, s)| s).collect(),
            labels: labels.into_iter().map(|(_, l)| l).collect(),
        })
    }
}

/// Parses a states file: `s, d, s_dot, d_dot` per non-blank line. Returns the rows with their
/// 1-based line numbers; an empty file, a bad number or a NaN is an error naming file and line.
pub fn parse_states(text: &str, file: &str) -> Result<Vec<(usize, LaneSample)>, DataError> {
    let rows = parse_columns(text, file, Separator::Comma, ["s", "d", "s_dot", "d_dot"])?;
    if rows.is_empty() {
        return Err(DataError::in_file(file, DataErrorKind::Invalid("no state rows (empty file)".into())));
    }
    Ok(rows
        .into_iter()
        .map(|(line, [s_m, d_m, s_dot_mps, d_dot_mps])| (line, LaneSample { s_m, d_m, s_dot_mps, d_dot_mps }))
        .collect())
}

/// Parses a labels file: one of `left`, `keep`, `right` per non-blank line (surrounding spaces
/// ignored). Returns the labels with their 1-based line numbers.
pub fn parse_labels(text: &str, file: &str) -> Result<Vec<(usize, Intent)>, DataError> {
    let mut labels = Vec::new();
    for (index, raw) in text.lines().enumerate() {
        let label = raw.trim();
        if label.is_empty() {
            continue;
        }
        let intent = Intent::from_label(label).ok_or_else(|| {
            DataError::at_line(
                file,
                index + 1,
                DataErrorKind::Invalid(format!("unknown label '{label}' (expected left, keep or right)")),
            )
        })?;
        labels.push((index + 1, intent));
    }
    if labels.is_empty() {
        return Err(DataError::in_file(file, DataErrorKind::Invalid("no labels (empty file)".into())));
    }
    Ok(labels)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(d_m: f64, d_dot_mps: f64) -> LaneSample {
        LaneSample { s_m: 10.0, d_m, s_dot_mps: 10.0, d_dot_mps }
    }

    fn check_error(states: &str, labels: &str, expected: &str) {
        let error = LabelledSamples::parse(states, "states.txt", labels, "labels.txt").unwrap_err();
        assert_eq!(error.to_string(), expected);
    }

    #[test]
    fn bad_files_are_errors_naming_file_and_line() {
        check_error("", "left\n", "states.txt: no state rows (empty file)");
        check_error("1,2,3,4\n", "\n", "labels.txt: no labels (empty file)");
        check_error("1,2,3,4\n1,2,3,4\n", "left\n", "states.txt:2: row 2 has no label: labels.txt has only 1 labels");
        check_error("1,2,3,4\n", "left\nkeep\n", "labels.txt:2: label 2 has no state row: states.txt has only 1 rows");
        check_error("1,2,3,4\n", "up\n", "labels.txt:1: unknown label 'up' (expected left, keep or right)");
        check_error("1,2,3,4\n1,nan,3,4\n", "left\nkeep\n", "states.txt:2: column 2 (d): value is not finite");
        check_error("1,2,3\n", "left\n", "states.txt:1: missing column 4 (d_dot)");
        let ok = LabelledSamples::parse("1,2,3,4\n\n5, 6, 7, 8\n", "s", " left \n\nright\n", "l").unwrap();
        assert_eq!(ok.labels, vec![Intent::Left, Intent::Right]);
        assert_eq!(ok.samples[1].d_dot_mps, 8.0);
    }

    #[test]
    fn zero_variance_class_is_floored_and_stays_finite() {
        // The "right" class has a single sample: zero variance in every feature.
        let samples = [sample(2.0, -1.0), sample(2.5, -0.8), sample(6.0, 0.0), sample(6.2, 0.1), sample(9.0, 1.0)];
        let labels = [Intent::Left, Intent::Left, Intent::Keep, Intent::Keep, Intent::Right];
        let model = GaussianNaiveBayes::train(&samples, &labels, &GnbOptions::default()).unwrap();
        assert_eq!(model.predict(&sample(9.0, 1.0)), Intent::Right);
        assert_eq!(model.predict(&sample(2.2, -0.9)), Intent::Left);
        for c in model.log_posterior(&sample(1e300, -1e300)) {
            assert!(c.is_finite());
        }
    }

    #[test]
    fn training_errors() {
        let options = GnbOptions::default();
        assert_eq!(GaussianNaiveBayes::train(&[], &[], &options), Err(TrainError::Empty));
        let samples = [sample(2.0, -1.0), sample(6.0, 0.0)];
        assert_eq!(
            GaussianNaiveBayes::train(&samples, &[Intent::Left], &options),
            Err(TrainError::LengthMismatch { samples: 2, labels: 1 })
        );
        assert_eq!(
            GaussianNaiveBayes::train(&samples, &[Intent::Left, Intent::Keep], &options),
            Err(TrainError::MissingClass(Intent::Right))
        );
        assert_eq!(
            GaussianNaiveBayes::train(&[sample(f64::NAN, 0.0)], &[Intent::Left], &options),
            Err(TrainError::NotFinite { index: 0 })
        );
        assert_eq!(Feature::parse_list("d, d_dot").unwrap(), vec![Feature::D, Feature::DDot]);
        assert!(Feature::parse_list("d,speed").unwrap_err().starts_with("unknown feature 'speed'"));
    }
}
