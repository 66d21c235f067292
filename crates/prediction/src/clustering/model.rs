//! A learned prototype model ([`PrototypeModel`]): labelled training tracks clustered, each
//! cluster labelled with its members' most common label, and each prototype given its members'
//! mean speed along it.

use super::{ClusterError, Clustering, ClusteringConfig, cluster_trajectories};
use common::Vec2;
use std::collections::BTreeMap;

/// One training track: observed positions, the speed at each, and the true label (a manoeuvre,
/// a path: whatever the caller scores the prediction against).
#[derive(Debug, Clone, PartialEq)]
pub struct LabelledTrack<L> {
    /// The track's true label.
    pub label: L,
    /// Observed positions.
    pub points: Vec<Vec2>,
    /// Speed at each point, m/s.
    pub speeds_mps: Vec<f64>,
}

/// The learned model: the clustering of the training tracks, each cluster's label and mean
/// speed along its prototype.
#[derive(Debug, Clone)]
pub struct PrototypeModel<L> {
    /// The clustering.
    pub clustering: Clustering,
    /// Each cluster's label: its members' most common label (ties: the smallest).
    pub labels: Vec<L>,
    /// Each cluster's mean speed at each prototype point, m/s.
    pub speeds_mps: Vec<Vec<f64>>,
    /// Each prototype's arc length at each point, metres.
    pub arcs_m: Vec<Vec<f64>>,
    /// Tracks trained on.
    pub tracks: usize,
    /// Fraction of tracks in a cluster labelled with their own label.
    pub purity: f64,
}

impl<L: Ord + Copy> PrototypeModel<L> {
    /// Clusters `tracks` with `config` ([`cluster_trajectories`]), labels the clusters and
    /// averages the members' speeds along each prototype (each member's speed at the same
    /// fraction of its length).
    pub fn fit(tracks: &[LabelledTrack<L>], config: &ClusteringConfig) -> Result<Self, ClusterError> {
        let trajectories: Vec<Vec<Vec2>> = tracks.iter().map(|t| t.points.clone()).collect();
        let clustering = cluster_trajectories(&trajectories, config)?;
        let mut labels = Vec::with_capacity(clustering.clusters.len());
        let mut speeds_mps = Vec::with_capacity(clustering.clusters.len());
        let mut arcs_m = Vec::with_capacity(clustering.clusters.len());
        let mut pure = 0usize;
        for cluster in &clustering.clusters {
            let mut counts: BTreeMap<L, usize> = BTreeMap::new();
            for member in &cluster.members {
                *counts.entry(tracks[*member].label).or_default() += 1;
            }
            // Clusters are never empty: `cluster_trajectories` puts every trajectory in one.
            let Some((label, count)) =
                counts.iter().max_by_key(|(label, count)| (**count, std::cmp::Reverse(**label))).map(|(l, c)| (*l, *c))
            else {
                continue;
            };
            pure += count;
            labels.push(label);
            let arcs = cumulative(&cluster.prototype);
            let total = arcs.last().copied().unwrap_or(0.0).max(1e-9);
            let mut sums = vec![0.0; arcs.len()];
            for member in &cluster.members {
                let track = &tracks[*member];
                let track_arcs = cumulative(&track.points);
                let track_total = track_arcs.last().copied().unwrap_or(0.0);
                for (sum, arc) in sums.iter_mut().zip(&arcs) {
                    *sum += interpolate(&track_arcs, &track.speeds_mps, arc / total * track_total);
                }
            }
            let scale = 1.0 / cluster.members.len().max(1) as f64;
            speeds_mps.push(sums.iter().map(|s| s * scale).collect());
            arcs_m.push(arcs);
        }
        let count = tracks.len();
        Ok(Self { clustering, labels, speeds_mps, arcs_m, tracks: count, purity: pure as f64 / count.max(1) as f64 })
    }
}

impl<L> PrototypeModel<L> {
    /// Mean speed of cluster `k` at arc length `arc_m` of its prototype, m/s (0 for an unknown
    /// cluster).
    #[must_use]
    pub fn speed_at(&self, k: usize, arc_m: f64) -> f64 {
        let (Some(arcs), Some(speeds)) = (self.arcs_m.get(k), self.speeds_mps.get(k)) else { return 0.0 };
        interpolate(arcs, speeds, arc_m)
    }
}

/// Linear interpolation of `ys` over ascending `xs` at `x`, clamped to the ends.
fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    if xs.is_empty() || ys.len() < xs.len() {
        return 0.0;
    }
    let after = xs.partition_point(|v| *v < x);
    if after == 0 {
        return ys[0];
    }
    if after >= xs.len() {
        return ys[xs.len() - 1];
    }
    let (x0, x1) = (xs[after - 1], xs[after]);
    let f = if x1 > x0 { (x - x0) / (x1 - x0) } else { 0.0 };
    ys[after - 1] + (ys[after] - ys[after - 1]) * f
}

/// The arc length at each point of a polyline (along the chords), metres.
#[must_use]
pub fn cumulative(points: &[Vec2]) -> Vec<f64> {
    let mut arcs = Vec::with_capacity(points.len());
    let mut total = 0.0;
    for (i, p) in points.iter().enumerate() {
        if i > 0 {
            total += points[i - 1].distance(*p);
        }
        arcs.push(total);
    }
    arcs
}
