//! The predictor on generated highway traffic ([`prediction::synthetic::highway_traffic`]) on
//! the Udacity highway loop (or a stadium loop when the reference data is absent): noisy
//! observations, one lane change for two objects in three. Prints ADE/FDE at 1, 3 and 5 s of
//! the most probable trajectory and the best of all (minADE/minFDE), the lane-change lead time,
//! precision and recall (confident = probability above 0.8; also the sustained variant, where a
//! confident intent retracted before the crossing is a false alarm), flips of the most probable
//! intent per vehicle, and the mean time of one cycle, for the default predictor and, as an
//! ablation, without the intent fusion (`intent: None`) and also without the lane-change
//! duration estimate (every change a 4 s template, the earlier model).
//!
//! `cargo run --release -p drive-stack-prediction --example highway_prediction [--objects N] [--duration S]
//! [--seed N] [--shortest S] [--map FILE] [--json]`; with `--json` the last line is one JSON
//! object.

use clap::Parser;
use common::frenet::{Closure, FrenetRoad, Lanes};
use common::road_geometry::RoadGeometry;
use prediction::evaluation::{DisplacementErrors, evaluate_run};
use prediction::synthetic::{TrafficConfig, highway_traffic};
use prediction::{Predictor, PredictorConfig};
use std::path::PathBuf;
use std::process::ExitCode;

/// Run the predictor on generated highway traffic and score it.
#[derive(Parser, Debug)]
#[command(about)]
struct Args {
    /// Number of objects.
    #[arg(long, default_value_t = 30)]
    objects: usize,
    /// Length of the run, seconds.
    #[arg(long, default_value_t = 30.0)]
    duration: f64,
    /// Seed of the generated traffic.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// When set, lane changes take between this and 4 s (uniform) instead of 4 s.
    #[arg(long)]
    shortest: Option<f64>,
    /// Waypoint file in the `highway_map.csv` format (default: the reference data's, if present).
    #[arg(long)]
    map: Option<PathBuf>,
    /// Print one JSON object as the last line.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::from(2)
        }
    }
}

fn road(args: &Args) -> Result<(FrenetRoad, String), String> {
    let default_map = common::testdata::data_dir().join("highway/highway_map.csv");
    let path = match &args.map {
        Some(path) => path.clone(),
        None if default_map.exists() => default_map,
        None => {
            let road = RoadGeometry::stadium(2000.0, 300.0).build(Lanes::default()).map_err(|e| e.to_string())?;
            return Ok((road, "stadium loop 2000 m x r 300 m (reference data not found)".into()));
        }
    };
    let road = FrenetRoad::load_waypoints(&path, Closure::Closed { length_m: Some(6945.554) }, Lanes::default())
        .map_err(|e| e.to_string())?;
    Ok((road, path.display().to_string()))
}

fn format(errors: &DisplacementErrors) -> String {
    let f = |v: Option<f64>| v.map_or("-".to_owned(), |v| format!("{v:.2}"));
    format!(
        "ADE/FDE 1 s {}/{} m, 3 s {}/{} m, 5 s {}/{} m",
        f(errors.ade_1s_m),
        f(errors.fde_1s_m),
        f(errors.ade_3s_m),
        f(errors.fde_3s_m),
        f(errors.ade_5s_m),
        f(errors.fde_5s_m)
    )
}

#[expect(clippy::disallowed_methods, reason = "the example times the prediction cycles it runs")]
fn timed_cycles(predictor: &mut Predictor, road: &FrenetRoad, lists: &[common::messages::ObjectList]) -> f64 {
    let start = std::time::Instant::now();
    for list in lists {
        std::hint::black_box(predictor.step(list, road));
    }
    start.elapsed().as_secs_f64() / lists.len().max(1) as f64
}

#[expect(clippy::disallowed_methods, reason = "the example times the construction it runs")]
fn timed_construction(config: &PredictorConfig) -> Result<f64, String> {
    let start = std::time::Instant::now();
    std::hint::black_box(Predictor::new(config.clone()).map_err(|e| e.to_string())?);
    Ok(start.elapsed().as_secs_f64())
}

fn run(args: &Args) -> Result<(), String> {
    let (road, road_name) = road(args)?;
    let config = TrafficConfig {
        objects: args.objects,
        duration_s: args.duration,
        shortest_lane_change_s: args.shortest,
        ..TrafficConfig::default()
    };
    let scenario = highway_traffic(&road, &config, args.seed)?;
    println!("road: {road_name}");
    println!(
        "{} objects, {} cycles of {} s, lane changes {}..{} s, noise d {} m, velocity {} m/s (seed {})",
        args.objects,
        scenario.lists.len(),
        config.step_s,
        args.shortest.unwrap_or(config.lane_change_duration_s),
        config.lane_change_duration_s,
        config.d_noise_m,
        config.velocity_noise_mps,
        args.seed
    );
    let mut json = serde_json::Map::new();
    let fixed_duration = prediction::ModelParameters {
        shortest_lane_change_s: prediction::ModelParameters::default().lane_change_duration_s,
        ..prediction::ModelParameters::default()
    };
    let variants = [
        ("with intent", PredictorConfig::default()),
        ("without intent", PredictorConfig { intent: None, ..PredictorConfig::default() }),
        (
            "without intent, fixed 4 s lane change",
            PredictorConfig { intent: None, parameters: fixed_duration, ..PredictorConfig::default() },
        ),
    ];
    for (name, predictor_config) in variants {
        let mut predictor = Predictor::new(predictor_config.clone()).map_err(|e| e.to_string())?;
        let evaluation = evaluate_run(&mut predictor, &road, &scenario.lists, &scenario.truth, 10);
        let mut timing_predictor = Predictor::new(predictor_config).map_err(|e| e.to_string())?;
        let cycle_s = timed_cycles(&mut timing_predictor, &road, &scenario.lists);
        let construction_s = timed_construction(timing_predictor.config())?;
        let scores = &evaluation.lane_changes;
        let sustained = &evaluation.sustained_lane_changes;
        let lead = |s: &prediction::evaluation::LaneChangeScores| {
            s.mean_lead_time_s().map_or("-".to_owned(), |v| format!("{v:.2}"))
        };
        println!("== {name}");
        println!("most probable trajectory ({} predictions): {}", evaluation.scored, format(&evaluation.most_likely));
        println!("best of all trajectories:                  {}", format(&evaluation.best_of_all));
        println!(
            "lane changes: {} crossings, recall {:.2}, precision {:.2}, mean lead time {} s (p > 0.8)",
            scores.crossings,
            scores.recall(),
            scores.precision(),
            lead(scores)
        );
        println!(
            "sustained:    recall {:.2}, precision {:.2} ({} false alarms), mean lead time {} s; intent flips per vehicle {:.2}",
            sustained.recall(),
            sustained.precision(),
            sustained.false_positives,
            lead(sustained),
            evaluation.intent_flips as f64 / evaluation.objects.max(1) as f64
        );
        println!(
            "mean cycle time: {:.1} us for {} objects; degraded cycles: {}; construction {:.1} ms",
            cycle_s * 1e6,
            args.objects,
            evaluation.degraded_cycles,
            construction_s * 1e3
        );
        json.insert(
            name.replace([' ', ','], "_"),
            serde_json::json!({
                "most_likely": evaluation.most_likely,
                "best_of_all": evaluation.best_of_all,
                "lane_change_crossings": scores.crossings,
                "lane_change_recall": scores.recall(),
                "lane_change_precision": scores.precision(),
                "lane_change_mean_lead_s": scores.mean_lead_time_s(),
                "sustained_recall": sustained.recall(),
                "sustained_precision": sustained.precision(),
                "sustained_mean_lead_s": sustained.mean_lead_time_s(),
                "intent_flips_per_vehicle": evaluation.intent_flips as f64 / evaluation.objects.max(1) as f64,
                "mean_cycle_us": cycle_s * 1e6,
            }),
        );
    }
    if args.json {
        json.insert("objects".into(), args.objects.into());
        json.insert("cycles".into(), scenario.lists.len().into());
        println!("{}", serde_json::Value::Object(json));
    }
    Ok(())
}
