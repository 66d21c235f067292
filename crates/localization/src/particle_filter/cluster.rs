//! The clusters of the particle set, for the estimate (as AMCL reports the pose of its heaviest
//! cluster): particles fall into square cells of `cluster_cell_m`; occupied cells that touch
//! (the 8-neighbourhood) form one cluster; the cluster with the largest total weight is the
//! dominant one. Only used when the set is not compact (see `estimate`), so tracking pays nothing.

use super::particles::Particles;
use std::collections::HashMap;

/// Reused buffers of the clustering.
#[derive(Debug, Clone, Default)]
pub(super) struct ClusterScratch {
    cells: HashMap<(i64, i64), usize>,
    cell_of_particle: Vec<usize>,
    parent: Vec<usize>,
    cell_weight: Vec<f64>,
    /// Per particle: it belongs to the dominant cluster.
    pub(super) member: Vec<bool>,
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

impl ClusterScratch {
    /// Clusters `particles` (with normalised `weights`) and marks the dominant cluster in
    /// `member`. Returns the number of clusters and the dominant one's weight. Non-finite
    /// positions fall into no cell and belong to no cluster.
    pub(super) fn dominant_cluster(&mut self, particles: &Particles, weights: &[f64], cell_m: f64) -> (usize, f64) {
        let n = particles.len();
        self.cells.clear();
        self.cell_of_particle.clear();
        self.parent.clear();
        self.cell_weight.clear();
        for (i, &weight) in weights.iter().enumerate().take(n) {
            let (x, y) = (particles.x[i], particles.y[i]);
            if !(x.is_finite() && y.is_finite()) {
                self.cell_of_particle.push(usize::MAX);
                continue;
            }
            let key = ((x / cell_m).floor() as i64, (y / cell_m).floor() as i64);
            let next = self.cells.len();
            let cell = *self.cells.entry(key).or_insert(next);
            if cell == next {
                self.parent.push(cell);
                self.cell_weight.push(0.0);
            }
            self.cell_weight[cell] += weight;
            self.cell_of_particle.push(cell);
        }
        for (&(cx, cy), &cell) in &self.cells {
            for (dx, dy) in [(1, -1), (1, 0), (1, 1), (0, 1)] {
                if let Some(&other) = self.cells.get(&(cx + dx, cy + dy)) {
                    let (a, b) = (find(&mut self.parent, cell), find(&mut self.parent, other));
                    if a != b {
                        self.parent[a.max(b)] = a.min(b);
                    }
                }
            }
        }
        let mut cluster_weight = vec![0.0; self.parent.len()];
        for cell in 0..self.parent.len() {
            let root = find(&mut self.parent, cell);
            cluster_weight[root] += self.cell_weight[cell];
        }
        let clusters = (0..self.parent.len()).filter(|&c| self.parent[c] == c).count();
        let dominant = (0..cluster_weight.len())
            .filter(|&c| self.parent[c] == c)
            .max_by(|&a, &b| cluster_weight[a].total_cmp(&cluster_weight[b]).then(b.cmp(&a)));
        self.member.clear();
        self.member.resize(n, false);
        let Some(dominant) = dominant else { return (0, 0.0) };
        for i in 0..n {
            let cell = self.cell_of_particle[i];
            if cell != usize::MAX {
                self.member[i] = find(&mut self.parent, cell) == dominant;
            }
        }
        (clusters, cluster_weight[dominant])
    }
}
