//! A map known before the drive: [`OccupancyMapper::seed_known`] starts the log-odds from a
//! binary grid (a street map without its road works, say), so the scans correct it instead of
//! building it. The prior is deliberately modest (a known-free cell needs a couple of scans'
//! hits to turn occupied), since a map known in advance can be out of date.

use super::{CellChange, OccupancyMapper};
use common::maps::OccupancyGrid;

/// Why a prior map cannot seed the mapper.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PriorError {
    /// The prior's geometry is not the mapper's.
    #[error(
        "the prior map is {0} x {1} cells of {2} m, the mapper's grid {3} x {4} cells of {5} m (same origin needed)"
    )]
    Geometry(usize, usize, f64, usize, usize, f64),
    /// A log-odds value that is not finite or has the wrong sign.
    #[error("prior {0} log-odds must be finite and {1}, got {2}")]
    LogOdds(&'static str, &'static str, f64),
}

impl OccupancyMapper {
    /// Sets every cell's log-odds from `known`: `occupied_log_odds` (> 0) where it is occupied,
    /// `free_log_odds` (< 0) where it is free, both clamped to the model's bounds, and returns
    /// the cells whose state changed (row-major). The grid must have the mapper's geometry.
    pub fn seed_known(
        &mut self,
        known: &OccupancyGrid,
        free_log_odds: f64,
        occupied_log_odds: f64,
    ) -> Result<Vec<CellChange>, PriorError> {
        let g = self.geometry;
        let same = known.columns() == g.columns
            && known.rows() == g.rows
            && known.cell_size_m() == g.cell_size_m
            && known.origin() == g.origin;
        if !same {
            return Err(PriorError::Geometry(
                known.columns(),
                known.rows(),
                known.cell_size_m(),
                g.columns,
                g.rows,
                g.cell_size_m,
            ));
        }
        if !(free_log_odds.is_finite() && free_log_odds < 0.0) {
            return Err(PriorError::LogOdds("free", "negative", free_log_odds));
        }
        if !(occupied_log_odds.is_finite() && occupied_log_odds > 0.0) {
            return Err(PriorError::LogOdds("occupied", "positive", occupied_log_odds));
        }
        let (min, max) = (self.model.min_log_odds, self.model.max_log_odds);
        let mut changes = Vec::new();
        for (index, &occupied) in known.cells().iter().enumerate() {
            let log_odds = if occupied { occupied_log_odds } else { free_log_odds }.clamp(min, max);
            self.log_odds[index] = log_odds;
            let state = self.model.state(log_odds);
            if state != self.states[index] {
                self.states[index] = state;
                changes.push((index % g.columns, index / g.columns, state));
            }
        }
        Ok(changes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mapping::{GridGeometry, InverseSensorModel};
    use common::geometry::{Pose2, Vec2};
    use common::scan::{CellState, RangeScan};
    use common::time::Stamp;

    #[test]
    fn a_known_map_seeds_the_states_and_a_few_scans_correct_it() {
        let mut known = OccupancyGrid::new_free(8, 4, 0.5, Vec2::ZERO).unwrap();
        known.set_occupied(7, 1, true);
        let mut mapper = OccupancyMapper::new(GridGeometry::of(&known), InverseSensorModel::default()).unwrap();
        let changes = mapper.seed_known(&known, -1.0, 2.0).unwrap();
        assert_eq!(changes.len(), 32);
        assert_eq!(mapper.state(7, 1), CellState::Occupied);
        assert_eq!(mapper.state(4, 1), CellState::Free);
        // Something new stands in cell (4, 1): a beam along row 1 hits it, scan after scan.
        let scan = RangeScan {
            stamp: Stamp::ZERO,
            angle_min_rad: 0.0,
            angle_increment_rad: 0.1,
            max_range_m: 3.5,
            ranges_m: vec![Some(1.75)],
        };
        let pose = Pose2::new(0.25, 0.75, 0.0);
        let mut scans = 0;
        while mapper.state(4, 1) != CellState::Occupied {
            mapper.integrate(&scan, pose).unwrap();
            scans += 1;
            assert!(scans <= 5, "the prior gives way within a few scans");
        }
        assert!(scans >= 2, "one stray return does not overturn a known map");
        let wrong = OccupancyGrid::new_free(4, 4, 0.5, Vec2::ZERO).unwrap();
        assert!(matches!(mapper.seed_known(&wrong, -1.0, 2.0), Err(PriorError::Geometry(..))));
        assert!(mapper.seed_known(&known, 1.0, 2.0).is_err() && mapper.seed_known(&known, -1.0, f64::NAN).is_err());
    }
}
