//! Resampling: systematic resampling of the particle set, to a count chosen by KLD sampling
//! when it is configured.

use super::ParticleFilter;
use crate::resample::{kld_bound, systematic_resample};
use rand::RngExt;

impl ParticleFilter {
    pub(super) fn target_count(&mut self, n: usize) -> usize {
        let Some(kld) = self.config.kld else { return n };
        let offset = self.rng.random::<f64>();
        systematic_resample(&self.weights, n, offset, &mut self.indices);
        self.bin_keys.clear();
        let mut previous = usize::MAX;
        for &index in &self.indices {
            if index == previous {
                continue;
            }
            previous = index;
            let bx = (self.particles.x[index] / kld.bin_xy_m).floor() as i64 & 0x1f_ffff;
            let by = (self.particles.y[index] / kld.bin_xy_m).floor() as i64 & 0x1f_ffff;
            let bh = (self.particles.heading[index] / kld.bin_heading_rad).floor() as i64 & 0x1f_ffff;
            self.bin_keys.push(((bx as u64) << 42) | ((by as u64) << 21) | bh as u64);
        }
        self.bin_keys.sort_unstable();
        self.bin_keys.dedup();
        let bound = kld_bound(self.bin_keys.len(), kld.epsilon, kld.z_quantile).ceil();
        (bound as usize).clamp(kld.min_particles, kld.max_particles)
    }

    pub(super) fn resample(&mut self) {
        let n = self.particles.len();
        let target = self.target_count(n);
        let offset = self.rng.random::<f64>();
        systematic_resample(&self.weights, target, offset, &mut self.indices);
        self.spare.clear();
        let (from, to, indices) = (&self.particles, &mut self.spare, &self.indices);
        to.x.extend(indices.iter().map(|&i| from.x[i]));
        to.y.extend(indices.iter().map(|&i| from.y[i]));
        to.heading.extend(indices.iter().map(|&i| from.heading[i]));
        to.cos.extend(indices.iter().map(|&i| from.cos[i]));
        to.sin.extend(indices.iter().map(|&i| from.sin[i]));
        std::mem::swap(&mut self.particles, &mut self.spare);
        self.reset_weights();
        self.diagnostics.resampled = true;
    }
}
