//! Markov (histogram) localization: the Bayes filter on a discretised state space.
//!
//! - [`MarkovLocalizer1d`]: a general 1-D histogram filter (configurable extent and resolution)
//!   with prediction by convolution with N(x_t - x_{t-1}; u_t, sigma_u) and the lesson's
//!   observation model ([`lesson_log_likelihood`]: ranges to the landmarks strictly ahead, the
//!   k-th observation paired with the k-th pseudo-range, a missing one counting as the sensor's
//!   maximum distance).
//! - [`MarkovGrid2d`]: the same filter on an (x, y) grid with known heading; prediction is a
//!   separable 2-D Gaussian convolution, the update associates each observation with its nearest
//!   landmark through [`NearestLandmarkLookup`].
//!
//! Both work in the log domain for the update, so a belief never underflows to all zeros; the
//! belief always sums to 1. Bad input (non-finite moves or observations) is skipped and reported
//! through [`Health`].

use crate::association::NearestLandmarkLookup;
use common::error::{DataError, DataErrorKind, read_text};
use common::gaussian::{Normalization, normal_log_pdf, normal_pdf, normalize_log_weights, normalize_weights};
use common::geometry::Vec2;
use common::maps::LandmarkMap;
use common::messages::Health;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The 1-D filter's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Markov1dConfig {
    /// Number of cells.
    pub cells: usize,
    /// Cell size, metres.
    pub cell_m: f64,
    /// Position of the centre of cell 0, metres.
    pub origin_m: f64,
    /// Standard deviation of a move, metres.
    pub sigma_motion_m: f64,
    /// Standard deviation of a range observation, metres.
    pub sigma_observation_m: f64,
    /// Range reported for a landmark that is not there, metres.
    pub max_distance_m: f64,
}

impl Markov1dConfig {
    /// The lesson's setting: cells 0..99 of 1 m, sigma_u = sigma_z = 1 m, maximum distance 100 m.
    #[must_use]
    pub fn lesson() -> Self {
        Self {
            cells: 100,
            cell_m: 1.0,
            origin_m: 0.0,
            sigma_motion_m: 1.0,
            sigma_observation_m: 1.0,
            max_distance_m: 100.0,
        }
    }
}

/// The lesson's landmark positions, metres.
pub const LESSON_MAP_M: [f64; 6] = [9.0, 15.0, 25.0, 31.0, 59.0, 77.0];

/// Why a Markov filter could not be built: the offending field and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid Markov localization configuration: `{field}` {problem}")]
pub struct MarkovConfigError {
    /// The offending field (`map` for the landmark map).
    pub field: &'static str,
    /// What is wrong with it.
    pub problem: String,
}

impl MarkovConfigError {
    /// An error for `field`.
    pub fn new(field: &'static str, problem: impl Into<String>) -> Self {
        Self { field, problem: problem.into() }
    }
}

fn check_positive(value: f64, name: &'static str) -> Result<(), MarkovConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(MarkovConfigError::new(name, format!("must be positive and finite, got {value}")))
    }
}

/// The lesson's observation model at `position_m`: the log of the product over observations of
/// N(z_k; z*_k, sigma), where z* are the sorted ranges to the landmarks strictly ahead and a
/// missing z*_k is `max_distance_m`. `landmarks_m` must be sorted ascending.
#[must_use]
pub fn lesson_log_likelihood(
    position_m: f64,
    observations_m: &[f64],
    landmarks_m: &[f64],
    sigma_m: f64,
    max_distance_m: f64,
) -> f64 {
    let ahead = landmarks_m.partition_point(|l| *l <= position_m);
    observations_m
        .iter()
        .enumerate()
        .map(|(k, z)| {
            let expected = landmarks_m.get(ahead + k).map_or(max_distance_m, |l| l - position_m);
            normal_log_pdf(*z, expected, sigma_m)
        })
        .sum()
}

/// The 1-D histogram filter (see the module docs).
#[derive(Debug, Clone)]
pub struct MarkovLocalizer1d {
    config: Markov1dConfig,
    landmarks_m: Vec<f64>,
    belief: Vec<f64>,
    scratch: Vec<f64>,
}

impl MarkovLocalizer1d {
    /// A filter over `landmarks_m` (any order; non-finite entries are dropped) with a uniform belief.
    pub fn new(config: Markov1dConfig, landmarks_m: &[f64]) -> Result<Self, MarkovConfigError> {
        if config.cells == 0 {
            return Err(MarkovConfigError::new("cells", "must be at least 1"));
        }
        check_positive(config.cell_m, "cell_m")?;
        check_positive(config.sigma_motion_m, "sigma_motion_m")?;
        check_positive(config.sigma_observation_m, "sigma_observation_m")?;
        check_positive(config.max_distance_m, "max_distance_m")?;
        if !config.origin_m.is_finite() {
            return Err(MarkovConfigError::new("origin_m", "must be finite"));
        }
        let mut landmarks_m: Vec<f64> = landmarks_m.iter().copied().filter(|l| l.is_finite()).collect();
        landmarks_m.sort_by(f64::total_cmp);
        let belief = vec![1.0 / config.cells as f64; config.cells];
        Ok(Self { config, landmarks_m, belief, scratch: Vec::new() })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &Markov1dConfig {
        &self.config
    }

    /// The centre of cell `index`, metres.
    #[must_use]
    pub fn position_m(&self, index: usize) -> f64 {
        self.config.origin_m + index as f64 * self.config.cell_m
    }

    /// The belief, one probability per cell; sums to 1.
    #[must_use]
    pub fn belief(&self) -> &[f64] {
        &self.belief
    }

    /// The most likely cell (the first on ties).
    #[must_use]
    pub fn argmax(&self) -> usize {
        self.belief
            .iter()
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |best, (i, p)| if *p > best.1 { (i, *p) } else { best })
            .0
    }

    /// The lesson's initial belief: the car is parked at a landmark, within +-`tolerance_m`
    /// (uniform over those cells). Falls back to uniform when no cell qualifies.
    pub fn init_at_landmarks(&mut self, tolerance_m: f64) {
        for (i, p) in self.belief.iter_mut().enumerate() {
            let x = self.config.origin_m + i as f64 * self.config.cell_m;
            let near = self.landmarks_m.iter().any(|l| (x - l).abs() <= tolerance_m + 1e-9);
            *p = if near { 1.0 } else { 0.0 };
        }
        normalize_weights(&mut self.belief);
    }

    /// Prediction: convolution with N(x_t - x_{t-1}; move, sigma_u) (times the cell size, so the
    /// kernel integrates to about 1), then normalisation (mass leaving the extent is dropped).
    /// A non-finite move is ignored and reported.
    pub fn predict(&mut self, move_m: f64) -> Health {
        if !move_m.is_finite() {
            return Health::degraded(format!("non-finite move {move_m} ignored"));
        }
        let n = self.belief.len();
        let cell = self.config.cell_m;
        let sigma = self.config.sigma_motion_m;
        // Support of the kernel: |x_t - x_{t-1} - move| <= 8 sigma.
        let reach = ((8.0 * sigma) / cell).ceil() as i64;
        let shift = move_m / cell;
        self.scratch.clear();
        self.scratch.resize(n, 0.0);
        for (j, prior) in self.belief.iter().enumerate() {
            if *prior == 0.0 {
                continue;
            }
            let center = j as f64 + shift;
            let lo = ((center - reach as f64).floor() as i64).max(0);
            let hi = ((center + reach as f64).ceil() as i64).min(n as i64 - 1);
            if lo > hi {
                continue;
            }
            for i in lo as usize..=hi as usize {
                let distance = (i as f64 - j as f64) * cell;
                self.scratch[i] += normal_pdf(distance, move_m, sigma) * cell * prior;
            }
        }
        std::mem::swap(&mut self.belief, &mut self.scratch);
        match normalize_weights(&mut self.belief) {
            Normalization::Normal => Health::Nominal,
            Normalization::Degenerate => Health::degraded("the move left the map; belief reset to uniform"),
        }
    }

    /// Update with the lesson's observation model, in the log domain. Non-finite observations
    /// are dropped and reported.
    pub fn update(&mut self, observations_m: &[f64]) -> Health {
        let finite: Vec<f64> = observations_m.iter().copied().filter(|z| z.is_finite()).collect();
        let mut reasons = Vec::new();
        if finite.len() < observations_m.len() {
            reasons.push(format!("{} non-finite observation(s) ignored", observations_m.len() - finite.len()));
        }
        if finite.is_empty() {
            return if reasons.is_empty() { Health::Nominal } else { Health::degraded(reasons.join("; ")) };
        }
        self.scratch.clear();
        for (i, prior) in self.belief.iter().enumerate() {
            let x = self.config.origin_m + i as f64 * self.config.cell_m;
            let log_likelihood = lesson_log_likelihood(
                x,
                &finite,
                &self.landmarks_m,
                self.config.sigma_observation_m,
                self.config.max_distance_m,
            );
            self.scratch.push(if *prior > 0.0 { prior.ln() + log_likelihood } else { f64::NEG_INFINITY });
        }
        if normalize_log_weights(&mut self.scratch) == Normalization::Degenerate {
            reasons.push("degenerate posterior; belief reset to uniform".into());
        }
        std::mem::swap(&mut self.belief, &mut self.scratch);
        if reasons.is_empty() { Health::Nominal } else { Health::degraded(reasons.join("; ")) }
    }

    /// One filter cycle: predict with `move_m`, update with `observations_m`.
    pub fn step(&mut self, move_m: f64, observations_m: &[f64]) -> Health {
        let predicted = self.predict(move_m);
        let updated = self.update(observations_m);
        match (predicted, updated) {
            (Health::Nominal, Health::Nominal) => Health::Nominal,
            (Health::Degraded { reason }, Health::Nominal) | (Health::Nominal, Health::Degraded { reason }) => {
                Health::Degraded { reason }
            }
            (Health::Degraded { reason: a }, Health::Degraded { reason: b }) => Health::degraded(format!("{a}; {b}")),
        }
    }
}

/// Parses a 1-D map file: one landmark per line, `id<TAB>x` (any whitespace).
pub fn parse_map_1d(text: &str, file: &str) -> Result<Vec<f64>, DataError> {
    let rows = common::error::parse_columns(text, file, common::error::Separator::Whitespace, ["id", "x"])?;
    if rows.is_empty() {
        return Err(DataError::in_file(file, DataErrorKind::Invalid("the map has no landmarks".into())));
    }
    Ok(rows.into_iter().map(|(_, [_, x])| x).collect())
}

/// Parses a controls file: one move (metres) per line.
pub fn parse_moves(text: &str, file: &str) -> Result<Vec<f64>, DataError> {
    let rows = common::error::parse_columns(text, file, common::error::Separator::Whitespace, ["move"])?;
    Ok(rows.into_iter().map(|(_, [m])| m).collect())
}

/// Parses an observation file: whitespace-separated ranges on any number of lines; may be empty.
pub fn parse_ranges(text: &str, file: &str) -> Result<Vec<f64>, DataError> {
    let mut ranges = Vec::new();
    for (index, line) in text.lines().enumerate() {
        for (column, field) in line.split_whitespace().enumerate() {
            let value: f64 = field.parse().map_err(|_| {
                DataError::at_line(
                    file,
                    index + 1,
                    DataErrorKind::NotANumber { column: column + 1, name: "range", found: field.to_owned() },
                )
            })?;
            if !value.is_finite() {
                return Err(DataError::at_line(
                    file,
                    index + 1,
                    DataErrorKind::NotFinite { column: column + 1, name: "range" },
                ));
            }
            ranges.push(value);
        }
    }
    Ok(ranges)
}

/// The 1-D data: landmark positions, moves, and the ranges observed after each move.
#[derive(Debug, Clone, PartialEq)]
pub struct Markov1dData {
    /// Landmark positions, metres.
    pub landmarks_m: Vec<f64>,
    /// One move per step, metres.
    pub moves_m: Vec<f64>,
    /// The ranges observed at each step, metres.
    pub observations_m: Vec<Vec<f64>>,
}

/// Loads the 1-D data: map, moves, and one observation file per move
/// (`observations_000001.txt`, ... in `observation_dir`).
pub fn load_1d(map_path: &Path, controls_path: &Path, observation_dir: &Path) -> Result<Markov1dData, DataError> {
    let map = parse_map_1d(&read_text(map_path)?, &map_path.display().to_string())?;
    let moves = parse_moves(&read_text(controls_path)?, &controls_path.display().to_string())?;
    let observations = (0..moves.len())
        .map(|step| {
            let path = observation_dir.join(format!("observations_{:06}.txt", step + 1));
            parse_ranges(&read_text(&path)?, &path.display().to_string())
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Markov1dData { landmarks_m: map, moves_m: moves, observations_m: observations })
}

/// The 2-D grid filter's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Grid2dConfig {
    /// Cells along x.
    pub columns: usize,
    /// Cells along y.
    pub rows: usize,
    /// Cell size, metres.
    pub cell_m: f64,
    /// Map position of the centre of cell (0, 0).
    pub origin: Vec2,
    /// Standard deviation of a move along each axis, metres.
    pub sigma_motion_m: f64,
    /// Standard deviation of an observation along each axis, metres.
    pub sigma_observation_m: f64,
    /// Residuals beyond this many sigmas count as this many.
    pub gate_sigmas: f64,
}

impl Default for Grid2dConfig {
    fn default() -> Self {
        Self {
            columns: 60,
            rows: 60,
            cell_m: 0.5,
            origin: Vec2::ZERO,
            sigma_motion_m: 0.5,
            sigma_observation_m: 0.5,
            gate_sigmas: 4.0,
        }
    }
}

/// The histogram filter on an (x, y) grid with known heading (see the module docs).
#[derive(Debug, Clone)]
pub struct MarkovGrid2d {
    config: Grid2dConfig,
    lookup: NearestLandmarkLookup,
    belief: Vec<f64>,
    scratch: Vec<f64>,
    kernel: Vec<f64>,
}

impl MarkovGrid2d {
    /// A filter over `map` with a uniform belief.
    pub fn new(config: Grid2dConfig, map: LandmarkMap) -> Result<Self, MarkovConfigError> {
        if config.columns == 0 || config.rows == 0 {
            return Err(MarkovConfigError::new("columns", "and rows must be at least 1"));
        }
        check_positive(config.cell_m, "cell_m")?;
        check_positive(config.sigma_motion_m, "sigma_motion_m")?;
        check_positive(config.sigma_observation_m, "sigma_observation_m")?;
        check_positive(config.gate_sigmas, "gate_sigmas")?;
        if !config.origin.is_finite() {
            return Err(MarkovConfigError::new("origin", "must be finite"));
        }
        if map.is_empty() {
            return Err(MarkovConfigError::new("map", "is empty: no landmarks"));
        }
        // The margin covers the gate, so points outside the lookup grid are gated anyway.
        let gate_m = config.gate_sigmas * config.sigma_observation_m;
        let lookup = NearestLandmarkLookup::new(map, config.cell_m.max(0.5), gate_m * (1.0 + 1e-9) + 1e-9);
        let n = config.columns * config.rows;
        Ok(Self { config, lookup, belief: vec![1.0 / n as f64; n], scratch: Vec::new(), kernel: Vec::new() })
    }

    /// The belief, row-major from row 0 (lowest y); sums to 1.
    #[must_use]
    pub fn belief(&self) -> &[f64] {
        &self.belief
    }

    /// The centre of cell (column, row).
    #[must_use]
    pub fn cell_center(&self, column: usize, row: usize) -> Vec2 {
        self.config.origin + Vec2::new(column as f64, row as f64) * self.config.cell_m
    }

    /// The most likely cell as (column, row).
    #[must_use]
    pub fn argmax(&self) -> (usize, usize) {
        let index = self
            .belief
            .iter()
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |best, (i, p)| if *p > best.1 { (i, *p) } else { best })
            .0;
        (index % self.config.columns, index / self.config.columns)
    }

    /// Prediction by a move in the map frame: separable convolution with the Gaussian motion
    /// kernel along x, then along y (the fractional part of the move is in the kernel).
    pub fn predict(&mut self, displacement: Vec2) -> Health {
        if !displacement.is_finite() {
            return Health::degraded("non-finite move ignored");
        }
        let (columns, rows) = (self.config.columns, self.config.rows);
        let shift = displacement / self.config.cell_m;
        // Along x: scratch[r][i] = sum_j k(i - j) belief[r][j].
        self.scratch.clear();
        self.scratch.resize(self.belief.len(), 0.0);
        let offset_x = self.build_kernel(shift.x);
        for row in 0..rows {
            let source = &self.belief[row * columns..(row + 1) * columns];
            let target = &mut self.scratch[row * columns..(row + 1) * columns];
            convolve(source, target, &self.kernel, offset_x);
        }
        // Along y, column by column through a strided view.
        let offset_y = self.build_kernel(shift.y);
        self.belief.iter_mut().for_each(|p| *p = 0.0);
        let kernel = &self.kernel;
        for (j_row, source_row) in self.scratch.chunks_exact(columns).enumerate() {
            for (k, weight) in kernel.iter().enumerate() {
                let i_row = j_row as i64 + offset_y + k as i64;
                if i_row < 0 || i_row >= rows as i64 {
                    continue;
                }
                let target_row = &mut self.belief[i_row as usize * columns..(i_row as usize + 1) * columns];
                for (t, s) in target_row.iter_mut().zip(source_row) {
                    *t += weight * s;
                }
            }
        }
        match normalize_weights(&mut self.belief) {
            Normalization::Normal => Health::Nominal,
            Normalization::Degenerate => Health::degraded("the move left the grid; belief reset to uniform"),
        }
    }

    /// Fills `kernel` with the discretised N(shift, sigma) over integer offsets and returns the
    /// offset of its first tap.
    fn build_kernel(&mut self, shift_cells: f64) -> i64 {
        let sigma_cells = self.config.sigma_motion_m / self.config.cell_m;
        let reach = (4.0 * sigma_cells).ceil() as i64;
        let first = (shift_cells.floor() as i64) - reach;
        let last = (shift_cells.ceil() as i64) + reach;
        self.kernel.clear();
        for d in first..=last {
            self.kernel.push(normal_pdf(d as f64, shift_cells, sigma_cells));
        }
        let sum: f64 = self.kernel.iter().sum();
        if sum > 0.0 {
            self.kernel.iter_mut().for_each(|k| *k /= sum);
        }
        first
    }

    /// Update with landmark observations in the vehicle frame at the known `heading_rad`: each
    /// observation is associated with the landmark nearest to where it lands from the cell
    /// centre; residuals are gated.
    pub fn update(&mut self, heading_rad: f64, observations: &[Vec2]) -> Health {
        if !heading_rad.is_finite() {
            return Health::degraded("non-finite heading; update skipped");
        }
        let (sin, cos) = heading_rad.sin_cos();
        let offsets: Vec<Vec2> = observations
            .iter()
            .filter(|o| o.is_finite())
            .map(|o| Vec2::new(cos * o.x - sin * o.y, sin * o.x + cos * o.y))
            .collect();
        let dropped = observations.len() - offsets.len();
        let mut reasons = Vec::new();
        if dropped > 0 {
            reasons.push(format!("{dropped} non-finite observation(s) ignored"));
        }
        if !offsets.is_empty() {
            let inv_sigma2 = 1.0 / (self.config.sigma_observation_m * self.config.sigma_observation_m);
            let gate2 = self.config.gate_sigmas * self.config.gate_sigmas;
            let positions = self.lookup.positions();
            // Log-likelihood per cell (no ln of the prior: the posterior is prior * exp(ll - max)).
            self.scratch.clear();
            let mut max = f64::NEG_INFINITY;
            for row in 0..self.config.rows {
                let y = self.config.origin.y + row as f64 * self.config.cell_m;
                let priors = &self.belief[row * self.config.columns..(row + 1) * self.config.columns];
                for (column, prior) in priors.iter().enumerate() {
                    if *prior <= 0.0 {
                        self.scratch.push(f64::NEG_INFINITY);
                        continue;
                    }
                    let x = self.config.origin.x + column as f64 * self.config.cell_m;
                    let mut sum = 0.0;
                    for offset in &offsets {
                        let (px, py) = (x + offset.x, y + offset.y);
                        sum += match positions.get(self.lookup.nearest_index_within_margin(px, py) as usize) {
                            Some(l) => {
                                let d2 = ((px - l.x) * (px - l.x) + (py - l.y) * (py - l.y)) * inv_sigma2;
                                if d2 < gate2 { d2 } else { gate2 }
                            }
                            None => gate2,
                        };
                    }
                    let log_likelihood = -0.5 * sum;
                    max = max.max(log_likelihood);
                    self.scratch.push(log_likelihood);
                }
            }
            let mut total = 0.0;
            for (p, ll) in self.belief.iter_mut().zip(&self.scratch) {
                *p *= (ll - max).exp();
                total += *p;
            }
            if !(total > 0.0 && total.is_finite()) {
                reasons.push("degenerate posterior; belief reset to uniform".into());
            }
            normalize_weights(&mut self.belief);
        }
        if reasons.is_empty() { Health::Nominal } else { Health::degraded(reasons.join("; ")) }
    }

    /// One cycle: predict by `displacement`, update with the observations at `heading_rad`.
    pub fn step(&mut self, displacement: Vec2, heading_rad: f64, observations: &[Vec2]) -> Health {
        let predicted = self.predict(displacement);
        let updated = self.update(heading_rad, observations);
        if predicted.is_nominal() { updated } else { predicted }
    }
}

/// `target[i] = sum_k kernel[k] * source[i - offset - k]`, i.e. a tap at offset `offset + k`.
fn convolve(source: &[f64], target: &mut [f64], kernel: &[f64], offset: i64) {
    let n = source.len() as i64;
    for (j, s) in source.iter().enumerate() {
        if *s == 0.0 {
            continue;
        }
        for (k, weight) in kernel.iter().enumerate() {
            let i = j as i64 + offset + k as i64;
            if i >= 0 && i < n {
                target[i as usize] += weight * s;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::maps::Landmark;

    #[test]
    fn lesson_observation_model_hand_checked() {
        // At x = 10 the landmarks ahead are 15, 25, ... -> pseudo-ranges 5, 15, 21, 49, 67.
        // N(5.5; 5, 1) * N(14; 15, 1) = 0.352065 * 0.241971 = 0.0851895.
        let likelihood = lesson_log_likelihood(10.0, &[5.5, 14.0], &LESSON_MAP_M, 1.0, 100.0).exp();
        assert!((likelihood - 0.085_189_5).abs() < 1e-6, "{likelihood}");
        // Beyond the last landmark every observation is compared with the maximum distance.
        let beyond = lesson_log_likelihood(80.0, &[99.0], &LESSON_MAP_M, 1.0, 100.0).exp();
        assert!((beyond - normal_pdf(99.0, 100.0, 1.0)).abs() < 1e-12);
        // A landmark exactly at the position is not ahead.
        let at = lesson_log_likelihood(15.0, &[10.0], &LESSON_MAP_M, 1.0, 100.0).exp();
        assert!((at - normal_pdf(10.0, 10.0, 1.0)).abs() < 1e-12);
    }

    #[test]
    fn lesson_prediction_step_hand_checked() {
        let mut filter = MarkovLocalizer1d::new(Markov1dConfig::lesson(), &LESSON_MAP_M).unwrap();
        filter.init_at_landmarks(1.0);
        // 6 landmarks x 3 cells: 1/18 each.
        assert!((filter.belief()[8] - 1.0 / 18.0).abs() < 1e-15);
        assert_eq!(filter.belief()[11], 0.0);
        assert!(filter.predict(1.0).is_nominal());
        // Cell 10 after a 1 m move: (N(2;1,1) + N(1;1,1) + N(0;1,1)) / 18 from cells 8, 9, 10
        // = (0.241971 + 0.398942 + 0.241971) / 18 = 0.0490491 (other landmarks are >= 4 sigma away).
        assert!((filter.belief()[10] - 0.049_049_1).abs() < 1e-5, "{}", filter.belief()[10]);
        let sum: f64 = filter.belief().iter().sum();
        assert!((sum - 1.0).abs() < 1e-12);
    }

    #[test]
    fn lesson_run_peaks_where_the_observations_say() {
        // Parked at landmark 15, drives 1 m per step; observations are the exact ranges ahead.
        let mut filter = MarkovLocalizer1d::new(Markov1dConfig::lesson(), &LESSON_MAP_M).unwrap();
        filter.init_at_landmarks(1.0);
        let mut truth = 15.0;
        for _ in 0..8 {
            truth += 1.0;
            let ranges: Vec<f64> = LESSON_MAP_M.iter().filter(|l| **l > truth).map(|l| l - truth).collect();
            assert!(filter.step(1.0, &ranges).is_nominal());
        }
        assert_eq!(filter.argmax(), 23);
        let sum: f64 = filter.belief().iter().sum();
        assert!((sum - 1.0).abs() < 1e-12);
        assert!(!filter.step(f64::NAN, &[f64::NAN]).is_nominal());
        assert!(filter.belief().iter().all(|p| p.is_finite()));
    }

    #[test]
    fn grid_finds_the_vehicle() {
        let landmarks = [(3.0, 4.0), (20.0, 6.0), (12.0, 25.0), (28.0, 27.0), (5.0, 18.0)];
        let map = LandmarkMap::new(
            landmarks.iter().enumerate().map(|(i, &(x_m, y_m))| Landmark { id: i as u32, x_m, y_m }).collect(),
        );
        let mut grid = MarkovGrid2d::new(Grid2dConfig::default(), map.clone()).unwrap();
        let heading: f64 = 0.3;
        let mut truth = Vec2::new(10.0, 10.0);
        for _ in 0..5 {
            let step = Vec2::new(1.0, 0.5);
            truth += step;
            let (sin, cos) = heading.sin_cos();
            let observations: Vec<Vec2> = map
                .landmarks()
                .iter()
                .map(|l| {
                    let d = l.position() - truth;
                    Vec2::new(cos * d.x + sin * d.y, -sin * d.x + cos * d.y)
                })
                .collect();
            assert!(grid.step(step, heading, &observations).is_nominal());
        }
        let (column, row) = grid.argmax();
        assert!(grid.cell_center(column, row).distance(truth) < 0.5, "{column} {row}");
        let sum: f64 = grid.belief().iter().sum();
        assert!((sum - 1.0).abs() < 1e-9);
    }
}
