//! Learning the junction's traffic before the run: the same traffic simulated without the ego,
//! its finished tracks clustered and labelled ([`train`], [`LearnedModel`]).

use super::*;

/// The learned prediction model: the clustering of the training tracks, each cluster's label and
/// mean speed along its prototype.
#[derive(Debug, Clone)]
pub struct LearnedModel {
    /// The clustering.
    pub clustering: Clustering,
    /// Each cluster's label: its members' most common true path.
    pub labels: Vec<PathKind>,
    /// Each cluster's mean speed at each prototype point, m/s.
    pub speeds_mps: Vec<Vec<f64>>,
    /// Each prototype's arc length at each point, metres.
    pub arcs_m: Vec<Vec<f64>>,
    /// Tracks trained on.
    pub tracks: usize,
    /// Fraction of tracks in a cluster labelled with their own path.
    pub purity: f64,
}

impl LearnedModel {
    /// Mean speed of cluster `k` at arc length `arc_m` of its prototype, m/s.
    #[must_use]
    pub fn speed_at(&self, k: usize, arc_m: f64) -> f64 {
        let (Some(arcs), Some(speeds)) = (self.arcs_m.get(k), self.speeds_mps.get(k)) else { return 0.0 };
        interpolate(arcs, speeds, arc_m)
    }
}

fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    if xs.is_empty() {
        return 0.0;
    }
    let after = xs.partition_point(|v| *v < x);
    if after == 0 {
        return ys[0];
    }
    if after >= xs.len() {
        return ys[ys.len() - 1];
    }
    let (x0, x1) = (xs[after - 1], xs[after]);
    let f = if x1 > x0 { (x - x0) / (x1 - x0) } else { 0.0 };
    ys[after - 1] + (ys[after] - ys[after - 1]) * f
}

pub(super) fn cumulative(points: &[Vec2]) -> Vec<f64> {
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

/// Seed of the training stream: the run's seed mixed so that the two streams never coincide.
fn training_seed(seed: u64) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x7472_6169_6E69_6E67
}

/// Points per resampled training track.
const RESAMPLE_POINTS: usize = 48;

/// Simulates the scenario's traffic without the ego for `training_s` on the training seed
/// stream, records every finished track (observed positions with the sensor noise), clusters the
/// tracks and labels each cluster. Fails when there are too few tracks to learn from.
pub fn train(loaded: &LoadedScenario, geometry: &Arc<JunctionGeometry>) -> Result<LearnedModel, String> {
    let scenario = &loaded.scenario;
    let spec = scenario.intersection.as_ref().ok_or("the scenario has no intersection section")?;
    let mut world = IntersectionWorld::new(
        spec,
        Arc::clone(geometry),
        training_seed(scenario.seed),
        None,
        scenario.traffic.idm,
        scenario.sensors,
    );
    let ticks = (spec.training_s.get() / TICK_S).round() as u64;
    for _ in 0..ticks {
        world.step(None);
    }
    let tracks: Vec<TrainingTrack> = world.tracks.into_iter().filter(|t| t.points.len() >= 2).collect();
    if tracks.len() < 12 {
        return Err(format!(
            "training recorded {} tracks in {} s: too few to learn from (raise training_s or arrivals_per_min)",
            tracks.len(),
            spec.training_s.get()
        ));
    }
    let trajectories: Vec<Vec<Vec2>> = tracks.iter().map(|t| t.points.clone()).collect();
    let config = ClusteringConfig { resample_points: RESAMPLE_POINTS, merge_threshold_m: spec.merge_threshold_m.get() };
    let clustering = cluster_trajectories(&trajectories, &config).map_err(|e| e.to_string())?;
    let mut labels = Vec::with_capacity(clustering.clusters.len());
    let mut speeds_mps = Vec::with_capacity(clustering.clusters.len());
    let mut arcs_m = Vec::with_capacity(clustering.clusters.len());
    let mut pure = 0usize;
    for cluster in &clustering.clusters {
        let mut counts: BTreeMap<PathKind, usize> = BTreeMap::new();
        for member in &cluster.members {
            *counts.entry(tracks[*member].kind).or_default() += 1;
        }
        let (label, count) = counts
            .iter()
            .max_by_key(|(kind, count)| (**count, std::cmp::Reverse(**kind)))
            .map_or((PathKind { approach: Approach::South, turn: Turn::Straight }, 0), |(kind, count)| (*kind, *count));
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
    Ok(LearnedModel { clustering, labels, speeds_mps, arcs_m, tracks: count, purity: pure as f64 / count as f64 })
}
