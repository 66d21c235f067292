//! The checks of a scenario's `intersection` section (the section is
//! [`sim::intersection::IntersectionSpec`]; the world, its geometry and its traffic are in
//! `sim::intersection`, the stages in `runtime::stages::intersection`, the kind of run
//! `runtime::intersection`).

use crate::scenario::{LoadedScenario, ScenarioError};
use sim::WorldError;
use sim::intersection::{Approach, IntersectionSpec, IntersectionWorld, JunctionGeometry};
use std::sync::Arc;

/// The scenario's intersection section (an error for a scenario without one).
pub fn spec_of(loaded: &LoadedScenario) -> Result<&IntersectionSpec, WorldError> {
    loaded
        .scenario
        .intersection
        .as_ref()
        .ok_or_else(|| WorldError::Road("the scenario has no intersection section".into()))
}

/// The intersection world of a scenario, with the ego, on the run's seed.
pub fn world_of(loaded: &LoadedScenario) -> Result<IntersectionWorld, WorldError> {
    let scenario = &loaded.scenario;
    let spec = spec_of(loaded)?;
    let geometry = Arc::new(JunctionGeometry::new(spec));
    let ego = Some((scenario.ego.length_m.get(), scenario.ego.width_m.get()));
    Ok(IntersectionWorld::new(spec, geometry, scenario.seed, ego, scenario.traffic.idm, scenario.sensors))
}

/// The checks of an `intersection` section, each located at its field.
pub fn check(loaded: &LoadedScenario, text: &str, file: &str) -> Vec<ScenarioError> {
    let Some(spec) = &loaded.scenario.intersection else { return Vec::new() };
    let section = text.find("IntersectionSpec").or_else(|| text.find("intersection:")).unwrap_or(0);
    let mut errors = Vec::new();
    let mut error_at = |needle: &str, message: String| {
        let offset = text[section..].find(needle).map_or(section, |at| section + at);
        let before = &text[..offset];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        errors.push(ScenarioError { file: file.to_owned(), line, column, message });
    };
    if loaded.scenario.parking.is_some() {
        error_at("intersection", "a scenario is either a parking run or an intersection run, not both".into());
    }
    let mix = spec.mix.left.get() + spec.mix.straight.get() + spec.mix.right.get();
    if (mix - 1.0).abs() > 1e-6 {
        error_at("mix", format!("the manoeuvre probabilities left + straight + right sum to {mix}, not 1"));
    }
    let rates = spec.arrivals_per_min;
    if Approach::ALL.iter().all(|a| rates.of(*a) == 0.0) {
        error_at(
            "arrivals_per_min",
            "every approach has zero arrivals: there is no traffic to learn the clusters from".into(),
        );
    }
    for approach in Approach::ALL {
        let per_s = rates.of(approach) / 60.0;
        if per_s * spec.min_headway_s.get() >= 1.0 {
            error_at(
                "arrivals_per_min",
                format!(
                    "{approach:?}: {} vehicles per minute cannot arrive at least min_headway_s {} s apart",
                    rates.of(approach),
                    spec.min_headway_s.get()
                ),
            );
        }
    }
    if spec.crossings == 0 {
        error_at("crossings", "crossings must be at least 1".into());
    }
    if spec.ego.routes.is_empty() {
        error_at("routes", "the ego needs at least one route".into());
    }
    if spec.approach_length_m.get() < 40.0 {
        error_at("approach_length_m", format!("approach_length_m {} is below 40 m", spec.approach_length_m.get()));
    }
    if spec.traffic_speed_min_mps > spec.traffic_speed_max_mps {
        error_at("traffic_speed_min_mps", "traffic_speed_min_mps exceeds traffic_speed_max_mps".into());
    }
    let ego = loaded.scenario.ego;
    if spec.lane_width_m.get() < ego.width_m.get() + 0.5 {
        error_at(
            "lane_width_m",
            format!("lane_width_m {} leaves less than 0.5 m beside the ego", spec.lane_width_m.get()),
        );
    }
    if spec.training_s.get() > 36_000.0 {
        error_at("training_s", "training_s above 10 hours".into());
    }
    errors
}

#[cfg(test)]
mod tests;
