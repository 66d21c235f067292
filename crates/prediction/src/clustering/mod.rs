//! Trajectory clustering: offline agglomerative clustering of recorded trajectories into
//! maneuver prototypes, and online matching of a partial trajectory against the prototypes.
//!
//! Distance between two trajectories: both are resampled at `n` points equally spaced in arc
//! length (from the first to the last point), and the distance is the mean Euclidean distance
//! between corresponding points, metres ([`trajectory_distance`]). Clustering is agglomerative
//! with average linkage (UPGMA): start from singletons and merge the closest pair of clusters
//! while their average distance is below [`ClusteringConfig::merge_threshold_m`]. Each cluster's
//! prototype is the pointwise mean of its members' resampled trajectories.
//!
//! Online ([`PrototypeMatcher`]): a partial trajectory is compared with the matching part of each
//! prototype, from the projection of the partial trajectory's first point to that of its last
//! point (the prefix when the partial starts at the prototype's start; a later part when only the
//! recent part of a track is given), both resampled at `m` points by arc length; with residuals `e_km` the belief
//! is `b_k ∝ n_k exp(-sum_m e_km^2 / (2 sigma^2))` (`n_k` the cluster's size as prior). This is
//! the exact posterior under independent Gaussian point errors, recomputed from the whole prefix
//! at each new observation (a recursive product of per-step likelihoods would count the shared
//! prefix several times). Prediction uses the most probable prototypes
//! ([`PrototypeMatcher::predict`]) and their continuation beyond the matched prefix
//! ([`PrototypeMatcher::continuation`]).
//!
//! On top of these: a learned model of labelled tracks ([`PrototypeModel`]: clusters, their
//! labels and speed profiles), the predictor that turns an object list into prototype
//! hypotheses ([`ClusterPredictor`]) and the scoring of its output against the truth
//! ([`PredictionScorer`]: manoeuvre accuracy, ADE/FDE at 1 s and 3 s).

use common::Vec2;
use serde::{Deserialize, Serialize};

mod model;
mod predictor;
mod scoring;

pub use model::{LabelledTrack, PrototypeModel, cumulative};
pub use predictor::{ClusterPredictor, ClusterPredictorConfig};
pub use scoring::{PredictionScorer, PredictionScores};

/// Arc length of a polyline, metres.
#[must_use]
pub fn path_length(points: &[Vec2]) -> f64 {
    points.windows(2).map(|w| w[0].distance(w[1])).sum()
}

/// Resamples the first `length_m` metres of a polyline (all of it when shorter) at `count`
/// points equally spaced in arc length, into `out` (cleared first). An empty input gives no
/// points; a polyline of zero length gives `count` copies of its first point.
pub fn resample_prefix(points: &[Vec2], length_m: f64, count: usize, out: &mut Vec<Vec2>) {
    out.clear();
    let Some(first) = points.first() else { return };
    let total = path_length(points);
    let length = if length_m.is_finite() { length_m.clamp(0.0, total) } else { total };
    if count == 0 {
        return;
    }
    if count == 1 || length <= 0.0 {
        out.extend(std::iter::repeat_n(*first, count));
        return;
    }
    let mut segment = 0;
    let mut segment_start_m = 0.0;
    for k in 0..count {
        let target = length * k as f64 / (count - 1) as f64;
        while segment + 1 < points.len() - 1 && segment_start_m + points[segment].distance(points[segment + 1]) < target
        {
            segment_start_m += points[segment].distance(points[segment + 1]);
            segment += 1;
        }
        let a = points[segment];
        let b = points[(segment + 1).min(points.len() - 1)];
        let span = a.distance(b);
        let fraction = if span > 0.0 { ((target - segment_start_m) / span).clamp(0.0, 1.0) } else { 0.0 };
        out.push(a.lerp(b, fraction));
    }
}

/// Resamples the part of a polyline between arc lengths `from_m` and `to_m` (clamped to it) at
/// `count` points equally spaced in arc length, into `out` (cleared first).
pub fn resample_between(points: &[Vec2], from_m: f64, to_m: f64, count: usize, out: &mut Vec<Vec2>) {
    out.clear();
    let total = path_length(points);
    let from = if from_m.is_finite() { from_m.clamp(0.0, total) } else { 0.0 };
    let to = if to_m.is_finite() { to_m.clamp(from, total) } else { total };
    if points.is_empty() || count == 0 {
        return;
    }
    let mut travelled = 0.0;
    let mut segment = 0;
    for k in 0..count {
        let target = if count == 1 { from } else { from + (to - from) * k as f64 / (count - 1) as f64 };
        while segment + 2 < points.len() && travelled + points[segment].distance(points[segment + 1]) < target {
            travelled += points[segment].distance(points[segment + 1]);
            segment += 1;
        }
        let a = points[segment];
        let b = points[(segment + 1).min(points.len() - 1)];
        let span = a.distance(b);
        let fraction = if span > 0.0 { ((target - travelled) / span).clamp(0.0, 1.0) } else { 0.0 };
        out.push(a.lerp(b, fraction));
    }
}

/// The arc length along `polyline` of the point of it closest to `point`, metres.
#[must_use]
pub fn projected_arc_length(polyline: &[Vec2], point: Vec2) -> f64 {
    let mut best = (f64::INFINITY, 0.0);
    let mut along = 0.0;
    for w in polyline.windows(2) {
        let segment = w[1] - w[0];
        let span2 = segment.length_squared();
        let fraction = if span2 > 0.0 { ((point - w[0]).dot(segment) / span2).clamp(0.0, 1.0) } else { 0.0 };
        let distance2 = (w[0] + segment * fraction).distance_squared(point);
        if distance2 < best.0 {
            best = (distance2, along + fraction * span2.sqrt());
        }
        along += span2.sqrt();
    }
    best.1
}

/// Resamples a whole polyline at `count` points equally spaced in arc length.
#[must_use]
pub fn resample(points: &[Vec2], count: usize) -> Vec<Vec2> {
    let mut out = Vec::with_capacity(count);
    resample_prefix(points, f64::INFINITY, count, &mut out);
    out
}

/// The mean Euclidean distance between corresponding points of two equally long point lists
/// (the trajectory distance once both are resampled), metres. Unequal lengths compare the common
/// part; empty input gives infinity.
#[must_use]
pub fn mean_point_distance(a: &[Vec2], b: &[Vec2]) -> f64 {
    let n = a.len().min(b.len());
    if n == 0 {
        return f64::INFINITY;
    }
    a.iter().zip(b).map(|(p, q)| p.distance(*q)).sum::<f64>() / n as f64
}

/// The trajectory distance: both resampled at `count` points by arc length, then
/// [`mean_point_distance`].
#[must_use]
pub fn trajectory_distance(a: &[Vec2], b: &[Vec2], count: usize) -> f64 {
    mean_point_distance(&resample(a, count), &resample(b, count))
}

/// Offline clustering options.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClusteringConfig {
    /// Points per resampled trajectory (at least 2).
    pub resample_points: usize,
    /// Clusters closer than this (average linkage) are merged, metres.
    pub merge_threshold_m: f64,
}

impl Default for ClusteringConfig {
    fn default() -> Self {
        Self { resample_points: 32, merge_threshold_m: 4.0 }
    }
}

/// One cluster of trajectories.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cluster {
    /// Indices of the member trajectories, ascending.
    pub members: Vec<usize>,
    /// The pointwise mean of the members' resampled trajectories.
    pub prototype: Vec<Vec2>,
}

/// The result of offline clustering.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Clustering {
    /// The clusters, largest first (ties: lowest first member).
    pub clusters: Vec<Cluster>,
    /// The average-linkage distance of every merge done, in merge order, metres.
    pub merge_distances_m: Vec<f64>,
    /// The smallest distance between two clusters that were not merged (infinity with one
    /// cluster), metres: the gap that separates the result from the next merge.
    pub next_merge_distance_m: f64,
}

/// Why trajectories could not be clustered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClusterError {
    /// No trajectories.
    #[error("no trajectories to cluster")]
    Empty,
    /// A trajectory has fewer than two points or a non-finite coordinate.
    #[error("trajectory {index}: needs at least two finite points")]
    BadTrajectory {
        /// 0-based index.
        index: usize,
    },
    /// The options are unusable.
    #[error("bad clustering options: {0}")]
    BadConfig(String),
}

/// Agglomerative (average-linkage) clustering of trajectories; see the module docs.
pub fn cluster_trajectories(trajectories: &[Vec<Vec2>], config: &ClusteringConfig) -> Result<Clustering, ClusterError> {
    if trajectories.is_empty() {
        return Err(ClusterError::Empty);
    }
    if config.resample_points < 2 || !(config.merge_threshold_m.is_finite() && config.merge_threshold_m >= 0.0) {
        return Err(ClusterError::BadConfig(format!("{config:?}")));
    }
    if let Some(index) = trajectories.iter().position(|t| t.len() < 2 || !t.iter().all(|p| p.is_finite())) {
        return Err(ClusterError::BadTrajectory { index });
    }
    let resampled: Vec<Vec<Vec2>> = trajectories.iter().map(|t| resample(t, config.resample_points)).collect();
    let n = resampled.len();
    let mut distance = vec![0.0; n * n];
    for i in 0..n {
        for j in (i + 1)..n {
            let d = mean_point_distance(&resampled[i], &resampled[j]);
            distance[i * n + j] = d;
            distance[j * n + i] = d;
        }
    }
    let mut members: Vec<Vec<usize>> = (0..n).map(|i| vec![i]).collect();
    let mut active = vec![true; n];
    let mut merge_distances_m = Vec::new();
    let mut next_merge_distance_m = f64::INFINITY;
    loop {
        let mut best: Option<(usize, usize, f64)> = None;
        for i in (0..n).filter(|i| active[*i]) {
            for j in ((i + 1)..n).filter(|j| active[*j]) {
                let d = distance[i * n + j];
                if best.is_none_or(|(_, _, b)| d < b) {
                    best = Some((i, j, d));
                }
            }
        }
        let Some((i, j, d)) = best else { break };
        if d > config.merge_threshold_m {
            next_merge_distance_m = d;
            break;
        }
        // Lance-Williams update for average linkage: d(k, i+j) = (n_i d(k,i) + n_j d(k,j)) / (n_i + n_j).
        let (size_i, size_j) = (members[i].len() as f64, members[j].len() as f64);
        for k in (0..n).filter(|k| active[*k] && *k != i && *k != j) {
            let merged = (size_i * distance[k * n + i] + size_j * distance[k * n + j]) / (size_i + size_j);
            distance[k * n + i] = merged;
            distance[i * n + k] = merged;
        }
        let moved = std::mem::take(&mut members[j]);
        members[i].extend(moved);
        active[j] = false;
        merge_distances_m.push(d);
    }
    let mut clusters: Vec<Cluster> = (0..n)
        .filter(|i| active[*i])
        .map(|i| {
            let mut list = members[i].clone();
            list.sort_unstable();
            let mut prototype = vec![Vec2::ZERO; config.resample_points];
            for member in &list {
                for (sum, point) in prototype.iter_mut().zip(&resampled[*member]) {
                    *sum += *point;
                }
            }
            let scale = 1.0 / list.len() as f64;
            prototype.iter_mut().for_each(|p| *p *= scale);
            Cluster { members: list, prototype }
        })
        .collect();
    clusters.sort_by(|a, b| b.members.len().cmp(&a.members.len()).then(a.members[0].cmp(&b.members[0])));
    Ok(Clustering { clusters, merge_distances_m, next_merge_distance_m })
}

/// Online matching options.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MatcherConfig {
    /// Points compared between a partial trajectory and a prototype prefix (at least 2).
    pub compare_points: usize,
    /// One-sigma point error of the matching model, metres.
    pub sigma_m: f64,
}

impl Default for MatcherConfig {
    fn default() -> Self {
        Self { compare_points: 16, sigma_m: 1.5 }
    }
}

/// Matches partial trajectories against cluster prototypes.
#[derive(Debug, Clone, PartialEq)]
pub struct PrototypeMatcher {
    prototypes: Vec<Vec<Vec2>>,
    log_priors: Vec<f64>,
    config: MatcherConfig,
    scratch_partial: Vec<Vec2>,
    scratch_prototype: Vec<Vec2>,
}

impl PrototypeMatcher {
    /// A matcher over the clusters of `clustering`, with cluster sizes as priors.
    #[must_use]
    pub fn new(clustering: &Clustering, config: MatcherConfig) -> Self {
        let total: usize = clustering.clusters.iter().map(|c| c.members.len()).sum();
        let config = MatcherConfig {
            compare_points: config.compare_points.max(2),
            sigma_m: if config.sigma_m.is_finite() && config.sigma_m > 0.0 { config.sigma_m } else { 1.5 },
        };
        Self {
            prototypes: clustering.clusters.iter().map(|c| c.prototype.clone()).collect(),
            log_priors: clustering
                .clusters
                .iter()
                .map(|c| (c.members.len() as f64 / total.max(1) as f64).ln())
                .collect(),
            config,
            scratch_partial: Vec::with_capacity(config.compare_points),
            scratch_prototype: Vec::with_capacity(config.compare_points),
        }
    }

    /// Number of prototypes.
    #[must_use]
    pub fn len(&self) -> usize {
        self.prototypes.len()
    }

    /// True without prototypes.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.prototypes.is_empty()
    }

    /// The belief over clusters given a partial trajectory (which may start anywhere along a
    /// prototype), written to `belief` (one entry per cluster, summing to 1; the priors for fewer
    /// than two points).
    pub fn belief_into(&mut self, partial: &[Vec2], belief: &mut Vec<f64>) {
        belief.clear();
        let usable = partial.len() >= 2 && partial.iter().all(|p| p.is_finite());
        let length = if usable { path_length(partial) } else { 0.0 };
        // Each prototype's matching prefix ends where the partial trajectory's last point projects
        // onto it (robust to the arc length that position noise adds to the partial trajectory).
        let m = self.config.compare_points;
        let inv_two_sigma2 = 0.5 / (self.config.sigma_m * self.config.sigma_m);
        if usable {
            resample_prefix(partial, length, m, &mut self.scratch_partial);
        }
        let last = partial.last().copied().unwrap_or(Vec2::ZERO);
        let first = partial.first().copied().unwrap_or(Vec2::ZERO);
        for (prototype, log_prior) in self.prototypes.iter().zip(&self.log_priors) {
            let mut log_weight = *log_prior;
            if usable {
                let end_m = projected_arc_length(prototype, last);
                let start_m = projected_arc_length(prototype, first).min(end_m);
                resample_between(prototype, start_m, end_m, m, &mut self.scratch_prototype);
                let squared: f64 =
                    self.scratch_partial.iter().zip(&self.scratch_prototype).map(|(a, b)| a.distance_squared(*b)).sum();
                log_weight -= squared * inv_two_sigma2;
            }
            belief.push(log_weight);
        }
        common::gaussian::normalize_log_weights(belief);
    }

    /// The belief over clusters given a partial trajectory.
    #[must_use]
    pub fn belief(&mut self, partial: &[Vec2]) -> Vec<f64> {
        let mut belief = Vec::with_capacity(self.prototypes.len());
        self.belief_into(partial, &mut belief);
        belief
    }

    /// The `top` most probable clusters for a partial trajectory, as (cluster index, probability),
    /// most probable first.
    #[must_use]
    pub fn predict(&mut self, partial: &[Vec2], top: usize) -> Vec<(usize, f64)> {
        let belief = self.belief(partial);
        let mut ranked: Vec<(usize, f64)> = belief.into_iter().enumerate().collect();
        ranked.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        ranked.truncate(top);
        ranked
    }

    /// The predicted continuation of a partial trajectory along a cluster's prototype: the
    /// prototype from the projection of the partial trajectory's last point to its end, shifted
    /// so that it starts at that last point. Empty for an unknown cluster or an empty partial.
    #[must_use]
    pub fn continuation(&self, cluster: usize, partial: &[Vec2]) -> Vec<Vec2> {
        let (Some(prototype), Some(last)) = (self.prototypes.get(cluster), partial.last()) else {
            return Vec::new();
        };
        let along = projected_arc_length(prototype, *last);
        let mut travelled = 0.0;
        let mut result = Vec::new();
        for w in prototype.windows(2) {
            let span = w[0].distance(w[1]);
            if travelled + span > along {
                if result.is_empty() {
                    let fraction = if span > 0.0 { ((along - travelled) / span).clamp(0.0, 1.0) } else { 0.0 };
                    result.push(w[0].lerp(w[1], fraction));
                }
                result.push(w[1]);
            }
            travelled += span;
        }
        if result.is_empty() {
            result.push(prototype.last().copied().unwrap_or(*last));
        }
        let shift = *last - result[0];
        result.iter_mut().for_each(|p| *p += shift);
        result
    }

    /// The prototype of a cluster.
    #[must_use]
    pub fn prototype(&self, cluster: usize) -> Option<&[Vec2]> {
        self.prototypes.get(cluster).map(Vec::as_slice)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(from: Vec2, to: Vec2, count: usize) -> Vec<Vec2> {
        (0..count).map(|i| from.lerp(to, i as f64 / (count - 1) as f64)).collect()
    }

    #[test]
    fn resampling_is_by_arc_length() {
        let path = vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 3.0)];
        let r = resample(&path, 5);
        assert_eq!(r.len(), 5);
        assert!((r[1] - Vec2::new(1.0, 0.0)).length() < 1e-12);
        assert!((r[4] - Vec2::new(1.0, 3.0)).length() < 1e-12);
        let mut prefix = Vec::new();
        resample_prefix(&path, 2.0, 3, &mut prefix);
        assert!((prefix[2] - Vec2::new(1.0, 1.0)).length() < 1e-12);
        assert_eq!(resample(&[Vec2::ONE, Vec2::ONE], 3), vec![Vec2::ONE; 3]);
    }

    #[test]
    fn two_groups_give_two_clusters_and_the_matcher_picks_the_right_one() {
        let mut trajectories = Vec::new();
        for i in 0..5 {
            let offset = 0.1 * i as f64;
            trajectories.push(line(Vec2::new(0.0, offset), Vec2::new(50.0, offset), 20));
            trajectories.push(line(Vec2::new(0.0, offset), Vec2::new(30.0, 40.0 + offset), 20));
        }
        let clustering = cluster_trajectories(&trajectories, &ClusteringConfig::default()).unwrap();
        assert_eq!(clustering.clusters.len(), 2);
        assert!(clustering.next_merge_distance_m > 5.0);
        let mut matcher = PrototypeMatcher::new(&clustering, MatcherConfig::default());
        let partial = line(Vec2::new(0.0, 0.0), Vec2::new(15.0, 20.0), 8);
        let best = matcher.predict(&partial, 1)[0].0;
        assert!(clustering.clusters[best].members.contains(&1), "the diagonal group");
        let continuation = matcher.continuation(best, &partial);
        assert!((continuation[0] - Vec2::new(15.0, 20.0)).length() < 1e-9);
        assert!((*continuation.last().unwrap() - Vec2::new(30.0, 40.2)).length() < 0.5, "{continuation:?}");
        // A partial seen only from half-way along the diagonal still matches it.
        let late = line(Vec2::new(15.0, 20.0), Vec2::new(24.0, 32.0), 6);
        let best = matcher.predict(&late, 1)[0].0;
        assert!(clustering.clusters[best].members.contains(&1), "the diagonal group, seen late");
        let mut between = Vec::new();
        resample_between(&[Vec2::ZERO, Vec2::new(10.0, 0.0)], 2.0, 4.0, 3, &mut between);
        assert!((between[1] - Vec2::new(3.0, 0.0)).length() < 1e-12);
        assert!(cluster_trajectories(&[], &ClusteringConfig::default()).is_err());
        assert!(cluster_trajectories(&[vec![Vec2::ZERO]], &ClusteringConfig::default()).is_err());
    }
}
