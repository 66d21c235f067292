//! Property tests of the pipeline's own logic: a scenario written back as RON and read again is
//! the same scenario. (The metrics' properties are the output crate's: `crates/output/tests`.)

use pipeline::scenario::{self, LoadedScenario};
use proptest::prelude::*;
use std::path::{Path, PathBuf};

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

fn shipped() -> Vec<LoadedScenario> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(scenarios_dir())
        .expect("scenarios/")
        .flatten()
        .map(|entry| entry.path())
        .filter(|path| path.extension().is_some_and(|e| e == "ron"))
        .collect();
    files.sort();
    files.iter().map(|path| scenario::load(path).expect("every shipped scenario loads")).collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Any shipped scenario, with its seed, duration, traffic and sensor noise changed, survives
    /// being written as RON and parsed (and checked) again unchanged.
    #[test]
    fn a_scenario_written_back_and_read_again_is_the_same(
        pick in 0usize..64,
        seed in any::<u64>(),
        duration_s in 1.0f64..10_000.0,
        vehicles in 0usize..200,
        gps_sigma_m in 0.0f64..5.0,
        politeness in 0.0f64..1.0,
    ) {
        let all = shipped();
        let mut loaded = all[pick % all.len()].clone();
        let s = &mut loaded.scenario;
        s.seed = seed;
        s.stop.max_duration_s = common::checked::Positive::new(duration_s).expect("positive");
        // Traffic only where the scenario drives among it (the checks reject it elsewhere).
        if s.parking.is_none() && s.explore.is_none() && s.intersection.is_none() && s.ego.driver == scenario::EgoDriver::Planner {
            s.traffic.vehicles = vehicles;
        }
        s.sensors.gps_sigma_m = common::checked::NonNegative::new(gps_sigma_m).expect("non-negative");
        s.traffic.mobil.politeness = common::checked::Probability::new(politeness).expect("a probability");
        let text = ron::ser::to_string_pretty(&loaded.scenario, ron::ser::PrettyConfig::default()).expect("serialises");
        let again = scenario::parse(&text, "written.ron", &loaded.base_dir);
        prop_assert!(again.is_ok(), "{:?}\n{text}", again.err());
        prop_assert_eq!(again.expect("checked above").scenario, loaded.scenario);
    }
}
