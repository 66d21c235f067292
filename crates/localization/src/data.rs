//! Loaders (and a writer, for generated logs) for the Udacity kidnapped-vehicle data set (`map_data.txt`, `control_data.txt`,
//! `gt_data.txt`, `observation/observations_NNNNNN.txt`); see `shared/data/README.md`.
//!
//! Every loader returns a [`DataError`] that names the file and the line. The data is returned as
//! loaded: the artefacts of the log (yaw rates wrapped by 2 pi / dt, steps where the ground truth
//! stands still while the controls say it moves) are handled by the filter, not hidden here.

use crate::particle_filter::Control;
use common::error::{DataError, DataErrorKind, Separator, parse_columns, read_text};
use common::geometry::{Pose2, Vec2};
use common::maps::LandmarkMap;
use std::path::Path;

/// The whole data set: the map, and per step the control, the ground truth and the observations.
#[derive(Debug, Clone)]
pub struct KidnappedVehicleData {
    /// The landmark map.
    pub map: LandmarkMap,
    /// Row i drives the motion from step i to step i + 1.
    pub controls: Vec<Control>,
    /// Ground-truth pose at every step (heading as in the file, in [0, 2 pi)).
    pub ground_truth: Vec<Pose2>,
    /// Noise-free landmark observations at every step, vehicle frame (x forward, y left).
    pub observations: Vec<Vec<Vec2>>,
}

impl KidnappedVehicleData {
    /// Number of steps (rows of the ground truth).
    #[must_use]
    pub fn steps(&self) -> usize {
        self.ground_truth.len()
    }
}

/// Parses `control_data.txt`: `speed yaw_rate` per line.
pub fn parse_controls(text: &str, file: &str) -> Result<Vec<Control>, DataError> {
    let rows = parse_columns(text, file, Separator::Whitespace, ["velocity", "yaw rate"])?;
    Ok(rows.into_iter().map(|(_, [speed_mps, yaw_rate_radps])| Control { speed_mps, yaw_rate_radps }).collect())
}

/// Parses `gt_data.txt`: `x y heading` per line. The heading is kept as written (not wrapped).
pub fn parse_ground_truth(text: &str, file: &str) -> Result<Vec<Pose2>, DataError> {
    let rows = parse_columns(text, file, Separator::Whitespace, ["x", "y", "heading"])?;
    Ok(rows.into_iter().map(|(_, [x_m, y_m, heading_rad])| Pose2 { x_m, y_m, heading_rad }).collect())
}

/// Parses one observation file: `x y` per line in the vehicle frame. An empty file is valid.
pub fn parse_observations(text: &str, file: &str) -> Result<Vec<Vec2>, DataError> {
    let rows = parse_columns(text, file, Separator::Whitespace, ["x", "y"])?;
    Ok(rows.into_iter().map(|(_, [x, y])| Vec2::new(x, y)).collect())
}

/// The path of the observation file of 0-based step `step`.
#[must_use]
pub fn observation_path(dir: &Path, step: usize) -> std::path::PathBuf {
    dir.join("observation").join(format!("observations_{:06}.txt", step + 1))
}

fn load<T>(path: &Path, parse: impl Fn(&str, &str) -> Result<T, DataError>) -> Result<T, DataError> {
    parse(&read_text(path)?, &path.display().to_string())
}

/// Loads the data set from its folder and checks that the files agree on the number of steps.
pub fn load_kidnapped_vehicle(dir: &Path) -> Result<KidnappedVehicleData, DataError> {
    let map = LandmarkMap::load_udacity(&dir.join("map_data.txt"))?;
    let controls_path = dir.join("control_data.txt");
    let controls = load(&controls_path, parse_controls)?;
    let truth_path = dir.join("gt_data.txt");
    let ground_truth = load(&truth_path, parse_ground_truth)?;
    if ground_truth.is_empty() {
        return Err(DataError::in_file(
            truth_path.display().to_string(),
            DataErrorKind::Invalid("no ground-truth rows".into()),
        ));
    }
    if controls.len() + 1 < ground_truth.len() {
        return Err(DataError::in_file(
            controls_path.display().to_string(),
            DataErrorKind::Invalid(format!(
                "{} control rows cannot drive {} ground-truth steps (need at least {})",
                controls.len(),
                ground_truth.len(),
                ground_truth.len() - 1
            )),
        ));
    }
    let observations = (0..ground_truth.len())
        .map(|step| load(&observation_path(dir, step), parse_observations))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(KidnappedVehicleData { map, controls, ground_truth, observations })
}

/// Writes `data` into `dir` in the files [`load_kidnapped_vehicle`] reads (creating `dir` and
/// its `observation/` folder). Numbers are written in Rust's shortest round-trip form, so the
/// data reads back bit for bit (the landmark ids are written as the map holds them).
pub fn write_kidnapped_vehicle(dir: &Path, data: &KidnappedVehicleData) -> Result<(), DataError> {
    use std::fmt::Write as _;
    let write = |path: &Path, text: &str| std::fs::write(path, text).map_err(|e| DataError::io(path, &e));
    std::fs::create_dir_all(dir.join("observation")).map_err(|e| DataError::io(dir, &e))?;
    let mut text = String::new();
    for l in data.map.landmarks() {
        let _ = writeln!(text, "{}\t{}\t{}", l.x_m, l.y_m, l.id);
    }
    write(&dir.join("map_data.txt"), &text)?;
    text.clear();
    for c in &data.controls {
        let _ = writeln!(text, "{} {}", c.speed_mps, c.yaw_rate_radps);
    }
    write(&dir.join("control_data.txt"), &text)?;
    text.clear();
    for p in &data.ground_truth {
        let _ = writeln!(text, "{} {} {}", p.x_m, p.y_m, p.heading_rad);
    }
    write(&dir.join("gt_data.txt"), &text)?;
    for (step, observations) in data.observations.iter().enumerate() {
        text.clear();
        for o in observations {
            let _ = writeln!(text, "{} {}", o.x, o.y);
        }
        write(&observation_path(dir, step), &text)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_errors_name_file_and_line() {
        let error = parse_controls("1 2\n3 x\n", "control_data.txt").unwrap_err();
        assert_eq!(error.to_string(), "control_data.txt:2: column 2 (yaw rate): expected a number, found 'x'");
        let error = parse_observations("1 2 3\n", "observations_000001.txt").unwrap_err();
        assert_eq!(error.to_string(), "observations_000001.txt:1: expected 2 columns, found 3");
        assert!(parse_observations("", "empty").unwrap().is_empty());
        let truth = parse_ground_truth("1 2 6.2\n", "gt").unwrap();
        assert_eq!(truth[0].heading_rad, 6.2);
    }

    #[test]
    fn missing_folder_names_the_file() {
        let error = load_kidnapped_vehicle(Path::new("/nonexistent/kv")).unwrap_err();
        assert!(error.to_string().starts_with("/nonexistent/kv/map_data.txt: cannot read"), "{error}");
    }
}
