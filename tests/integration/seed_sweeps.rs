//! Seed sweeps as tests: every shipped highway scenario on a few seeds that no other test names,
//! chosen per commit (so the range moves from one CI run to the next), each asserting what a
//! car must always do whatever the traffic draws: no collision, every limit (10 m/s^2, 10 m/s^3,
//! the speed limit, lane changes under 3 s, on the carriageway), no deadlock and a full lap.
//! Then the worst seeds found by sweeps (`tools/seed-sweep.sh`) as named regression tests.
//!
//! The seeds: `STACK_SWEEP_SEED` if set (a number: the first seed), else a hash of the commit
//! (`GITHUB_SHA` or `CI_COMMIT_SHA`, else `git rev-parse HEAD`), else a fixed seed when there is no
//! git; always at or above [`FIRST_SWEEP_SEED`], far from the seeds the other tests use. A failure
//! names the scenario and seed: `pipeline scenarios/X.ron --seed N --report DIR` reproduces it.

use pipeline::runtime::{Ending, RunOptions};
use std::path::Path;

/// Seeds per scenario per CI run (a debug-profile run of a lap takes 1 to 4 s).
const SEEDS_PER_SCENARIO: u64 = 2;
/// The swept seeds start at or above this (the other tests and the notes use 1..=120).
const FIRST_SWEEP_SEED: u64 = 1000;
/// Used when neither the variable nor git gives a commit.
const FALLBACK_SEED: u64 = 424_242;

/// The first seed of this run's range (see the module documentation).
fn first_seed() -> u64 {
    if let Some(seed) = std::env::var("STACK_SWEEP_SEED").ok().and_then(|text| text.trim().parse().ok()) {
        return seed;
    }
    let commit = ["GITHUB_SHA", "CI_COMMIT_SHA"]
        .iter()
        .find_map(|name| std::env::var(name).ok().filter(|value| !value.trim().is_empty()))
        .or_else(|| {
            let output = std::process::Command::new("git")
                .args(["rev-parse", "HEAD"])
                .current_dir(env!("CARGO_MANIFEST_DIR"))
                .output()
                .ok()?;
            output.status.success().then(|| String::from_utf8_lossy(&output.stdout).trim().to_owned())
        });
    match commit {
        // FNV-1a: specified, so the same commit gives the same seeds everywhere.
        Some(commit) => {
            let hash = commit.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |hash, byte| {
                (hash ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3)
            });
            FIRST_SWEEP_SEED + hash % 1_000_000
        }
        None => FALLBACK_SEED,
    }
}

fn scenario_path(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios").join(format!("{name}.ron"))
}

/// Runs `name` on `seed` and asserts the always-limits; the lap is `lap_m`.
fn assert_seed_keeps_the_limits(name: &str, seed: u64, lap_m: f64) {
    let mut loaded = pipeline::scenario::load(&scenario_path(name)).expect("the shipped scenario is valid");
    loaded.scenario.seed = seed;
    let outcome = pipeline::runtime::stages::run_with_stack(&loaded, &RunOptions::default()).expect("the stack builds");
    let run = format!("{name} seed {seed} (pipeline scenarios/{name}.ron --seed {seed})");
    assert_eq!(outcome.ending, Ending::Completed, "{run}");
    let r = &outcome.report;
    assert_eq!(r.collisions, 0, "{run}: collisions {:?}", r.collision_events);
    assert!(r.max_accel_mps2 <= 10.0, "{run}: accel {} at {} s", r.max_accel_mps2, r.max_accel_at_s);
    assert!(r.max_jerk_mps3 <= 10.0, "{run}: jerk {} at {} s", r.max_jerk_mps3, r.max_jerk_at_s);
    assert_eq!(r.speed_limit_exceeded_s, 0.0, "{run}: above the limit");
    assert!(r.longest_lane_change_s <= 3.0, "{run}: lane change of {} s", r.longest_lane_change_s);
    assert_eq!(r.outside_lane_s, 0.0, "{run}: off the carriageway");
    assert_eq!(r.deadlock, None, "{run}: deadlock");
    assert!(r.distance_m >= lap_m, "{run}: drove {} of {lap_m} m", r.distance_m);
}

fn sweep(name: &str, lap_m: f64) {
    let first = first_seed();
    for seed in first..first + SEEDS_PER_SCENARIO {
        assert_seed_keeps_the_limits(name, seed, lap_m);
    }
}

#[test]
fn swept_seeds_of_cut_in_keep_the_limits() {
    sweep("cut-in", 4400.0);
}

#[test]
fn swept_seeds_of_stopped_vehicle_keep_the_limits() {
    sweep("stopped-vehicle", 4400.0);
}

#[test]
fn swept_seeds_of_highway_dense_keep_the_limits() {
    sweep("highway-dense", 4400.0);
}

#[test]
fn swept_seeds_of_slow_truck_keep_the_limits() {
    sweep("slow-truck", 4400.0);
}

#[test]
fn swept_seeds_of_stale_prediction_keep_the_limits() {
    sweep("stale-prediction", 4400.0);
}

#[test]
fn swept_seeds_of_highway_bicycle_keep_the_limits() {
    sweep("highway-bicycle", 4400.0);
}

#[test]
fn swept_seeds_of_highway_keep_the_limits() {
    sweep("highway", 4400.0);
}

#[test]
fn swept_seeds_of_udacity_highway_keep_the_limits() {
    if common::testdata::data_path("highway/highway_map.csv").is_none() {
        return;
    }
    sweep("udacity-highway", 6945.0);
}

#[test]
fn the_sweep_seed_moves_with_the_commit_and_is_far_from_the_named_seeds() {
    assert!(first_seed() >= FIRST_SWEEP_SEED || std::env::var("STACK_SWEEP_SEED").is_ok());
}

/// Regression, stopped-vehicle seed 64 (483 m/s^3 at 47.66 s): a lane change slowed below the
/// low speed while moving sideways at 0.2 m/s, and the pull-out that replaced it started at
/// rest sideways (the stitching invariant broken). Then it deadlocked 9 m behind the stopped car:
/// each cycle restarted the pull-out's hold, so the car rolled on without moving sideways.
#[test]
fn regression_stopped_vehicle_seed_64_pull_out_keeps_the_lateral_motion() {
    assert_seed_keeps_the_limits("stopped-vehicle", 64, 4400.0);
}

/// Regression, stopped-vehicle seed 111 (stood 9 m behind the stopped car for 550 s in
/// `LaneChangeRight`): a restarted pull-out hold ate the room, the planner refused the change
/// and behavior kept asking for it. (Pull-outs are moves along the distance now, with no hold.)
#[test]
fn regression_stopped_vehicle_seed_111_pull_out_keeps_its_timing() {
    assert_seed_keeps_the_limits("stopped-vehicle", 111, 4400.0);
}

/// Regression, stopped-vehicle seed 36 (460 m/s^3 at 45.46 s): the same seam at 2 m/s.
#[test]
fn regression_stopped_vehicle_seed_36_pull_out_keeps_the_lateral_motion() {
    assert_seed_keeps_the_limits("stopped-vehicle", 36, 4400.0);
}

/// Regression, stopped-vehicle seed 99 (stood 2.4 m behind the stopped car for 550 s): every
/// candidate failed the stationary gap it had already lost, and the least bad crept on. Seed 58
/// (36 m/s^3 in the list) later stood behind it after the same creep.
#[test]
fn regression_stopped_vehicle_seeds_99_and_58_do_not_creep_into_a_deadlock() {
    assert_seed_keeps_the_limits("stopped-vehicle", 99, 4400.0);
    assert_seed_keeps_the_limits("stopped-vehicle", 58, 4400.0);
}

/// Regression, cut-in seed 30 (339 m/s^3 at 49.66 s): a pull-out after the emergency stop at
/// 0.96 m/s dropped 0.14 m/s of lateral velocity.
#[test]
fn regression_cut_in_seed_30_pull_out_after_the_emergency_stop() {
    assert_seed_keeps_the_limits("cut-in", 30, 4400.0);
}

/// Regression, stopped-vehicle seeds 176, 183 and 411 (stood 11 m behind the stopped car for the
/// rest of the run while behavior asked left and right in turn): a lateral move timed from a
/// standstill cannot clear a standing car that close within the curvature limit, and its fast
/// partners failed first, after which the search skipped it. Pull-outs are quintics along the
/// distance travelled, rolling at 2-5 m/s.
#[test]
fn regression_stopped_vehicle_seed_176_pulls_out_from_eleven_metres() {
    assert_seed_keeps_the_limits("stopped-vehicle", 176, 4400.0);
}

/// Regression, cut-in seeds 22 and 23 (18.4 m/s^3 at 40.28 s): a car cut in while the ego was
/// half-way through its lane change, and braking was only offered in the start lane, whose
/// candidates turn back across the line. Braking is offered in the lane the change is committed
/// to as well.
#[test]
fn regression_cut_in_seeds_22_and_23_brake_in_the_committed_lane() {
    assert_seed_keeps_the_limits("cut-in", 22, 4400.0);
    assert_seed_keeps_the_limits("cut-in", 23, 4400.0);
}

/// Regression, cut-in seed 653 (4.1 s across the line): the estimate's noise flipped the ego's
/// lane at the line, and with it what keep lane and prepare meant, so a finished change was
/// taken back. The ego's lane has a hysteresis, and a change is complete only with the body in
/// the new lane.
#[test]
fn regression_cut_in_seed_653_does_not_straddle_the_line() {
    assert_seed_keeps_the_limits("cut-in", 653, 4400.0);
}

/// Regression, highway-dense seed 106 (3.58 s across the line): past the point of no return a
/// close leader that keep lane followed too turned the change back, and the next decision took it
/// up again. Past that point only a risk that turning back clearly avoids stops a change.
#[test]
fn regression_highway_dense_seed_106_carries_a_change_on_past_the_point_of_no_return() {
    assert_seed_keeps_the_limits("highway-dense", 106, 4400.0);
}

/// Regression, highway-dense seed 626 (3.8 s across the line): the change completed when the
/// centre crossed the line and the next decision prepared the way back; see seed 653.
#[test]
fn regression_highway_dense_seed_626_completes_a_change_inside_the_lane() {
    assert_seed_keeps_the_limits("highway-dense", 626, 4400.0);
}

/// Regression, stopped-vehicle seed 9 (stood 7 m behind the stopped car from 135 s): plans that
/// came to rest while still moving sideways passed the checks (the curvature is not measured at
/// walking speed), and the car crept into a gap no pull-out fits. The heading check refuses them.
#[test]
fn regression_stopped_vehicle_seed_9_does_not_stop_moving_sideways() {
    assert_seed_keeps_the_limits("stopped-vehicle", 9, 4400.0);
}

/// Regression, highway-dense seed 35 (a collision at 236 s): a car two lanes away merged into
/// the lane the ego was entering, beside it; the traffic saw the ego only in the lane of its
/// centre. It now sees it in every lane its body overlaps and in the lane it moves into.
#[test]
fn regression_highway_dense_seed_35_traffic_yields_to_a_changing_ego() {
    assert_seed_keeps_the_limits("highway-dense", 35, 4400.0);
}

/// Regression, cut-in seed 72 (11.1 m/s^3 at the cut-in): traffic merged beside the ego while it
/// changed lanes, as on highway-dense seed 35.
#[test]
fn regression_cut_in_seed_72_traffic_yields_to_a_changing_ego() {
    assert_seed_keeps_the_limits("cut-in", 72, 4400.0);
}

/// Regression, stopped-vehicle seed 961 (stood 6 m behind the stopped car from 38 s to the end):
/// the shortest pull-out clears the stopped car's box with the margins, but its headway (2 m
/// plus the time gap while the ego still overlapped it sideways) refused every pull-out. A
/// standing vehicle that a move along the distance leaves has no headway, only its box.
#[test]
fn regression_stopped_vehicle_seed_961_pulls_out_from_six_metres() {
    assert_seed_keeps_the_limits("stopped-vehicle", 961, 4400.0);
}

/// Regression, stopped-vehicle seed 484 (12.4 m/s^3 at 35.5 s): a swerve into the lane behavior
/// had not asked for slowed below the low speed, where only the start and target lanes were
/// planned, and every candidate turned back at walking speed beyond the curvature limit. A move
/// under way into another lane now carries on. Seed 22 (10.8 m/s^3) was the same.
#[test]
fn regression_stopped_vehicle_seeds_22_and_484_a_low_speed_swerve_carries_on() {
    assert_seed_keeps_the_limits("stopped-vehicle", 484, 4400.0);
    assert_seed_keeps_the_limits("stopped-vehicle", 22, 4400.0);
}

/// Regression, stopped-vehicle seed 487653 (a CI sweep seed: stood 4 m behind the stopped car
/// from 39 s): behavior follows a standing car at 10 m and the planner's hard gap is 15 m, so the
/// cheapest passing plan only just kept the hard gap over its horizon, still rolling at its end;
/// the gap shrank each cycle until no candidate in the lane kept it, the planner swerved towards
/// a lane behavior had not chosen, turned back and came to rest too close to pull out. The follow
/// position behind a standing vehicle keeps the hard gap.
#[test]
fn regression_stopped_vehicle_seed_487653_aims_at_the_standing_gap() {
    assert_seed_keeps_the_limits("stopped-vehicle", 487_653, 4400.0);
}

/// Regression, stopped-vehicle seed 3011 (10.3 m/s^3 at 34.98 s once the follow position kept the
/// standing gap): during the change around the stopped car, behavior still names it as the car
/// to follow, and the target lane's candidates were priced to stop beside it while the target
/// lane's traffic closed in from behind, until nothing kept the limits. A standing vehicle in
/// the lane being left is driven around, not followed.
#[test]
fn regression_stopped_vehicle_seed_3011_drives_around_the_standing_car() {
    assert_seed_keeps_the_limits("stopped-vehicle", 3011, 4400.0);
}

/// Regression, stopped-vehicle seed 5082 (stood 2 m behind the stopped car from 39 s): behavior
/// held a change around the stopped car to that car's time gap for the whole move, so the change
/// slowed down beside it until the target lane's traffic closed in from behind, and turned back.
/// A change aims at the speed from which braking still stops short of the standing car.
#[test]
fn regression_stopped_vehicle_seed_5082_is_not_held_to_the_standing_cars_time_gap() {
    assert_seed_keeps_the_limits("stopped-vehicle", 5082, 4400.0);
}

/// Regression, highway-dense seeds 603 (28.4 m/s^3 at 224.08 s) and 527 (11.9 m/s^3), and cut-in
/// seed 211 (a 3.04 s lane change): the constant-velocity and constant-acceleration hypotheses
/// carried a lane changer's lateral speed on across the next lane line, into the ego's lane, so
/// every plan in it collided and the least bad was a stop far beyond the limits. A drift along
/// the lanes now ends at the centre of the lane it enters.
#[test]
fn regression_highway_dense_seeds_603_and_527_a_lane_changer_stops_at_its_lane() {
    assert_seed_keeps_the_limits("highway-dense", 603, 4400.0);
    assert_seed_keeps_the_limits("highway-dense", 527, 4400.0);
    assert_seed_keeps_the_limits("cut-in", 211, 4400.0);
}

/// Regression, highway-bicycle seed 524 (0.2 mm/s above the speed limit for 0.08 s at the top of
/// a lane change): plans could touch the limit and the bicycle's controller overshoots a little.
/// Plans keep `speed_tracking_margin_mps` below it.
#[test]
fn regression_highway_bicycle_seed_524_keeps_a_tracking_margin_below_the_limit() {
    assert_seed_keeps_the_limits("highway-bicycle", 524, 4400.0);
}

/// Regression, cut-in seed 104 (18.7 m/s^3 at 40.28 s): the cutter appeared 12 m ahead inside the
/// lane the ego was moving into (the world picked the lanes from the ego's centre). It now
/// appears beside the lane the ego drives in or enters, in a lane the ego does not occupy; seed
/// 90 is the case with no such lane (a change into an outer lane: it comes from the lane left).
#[test]
fn regression_cut_in_seeds_104_and_90_the_cutter_appears_outside_the_egos_path() {
    assert_seed_keeps_the_limits("cut-in", 104, 4400.0);
    assert_seed_keeps_the_limits("cut-in", 90, 4400.0);
}

/// Regression, stopped-vehicle seed 750 (11.2 m/s^3 at 35.58 s) and cut-in seed 22 with the
/// cutter from the lane being left (12.8 m/s^3: two lanes across and back when the cutter braked):
/// any passing plan in a lane nobody asked for beat braking in the lane, which only failed the
/// headway. Braking in the start lane is now checked first and kept when it keeps the distance.
#[test]
fn regression_stopped_vehicle_seed_750_brakes_rather_than_swerves() {
    assert_seed_keeps_the_limits("stopped-vehicle", 750, 4400.0);
}

/// Regression, stopped-vehicle seed 132 (stood 3.9 m behind the stopped car from 50 s): it came
/// to rest 7.3 m behind it, and each pull-out it started rolled on without moving sideways. The
/// partners that rolled fastest failed the jerk check where the move along the distance ends
/// (`d'''(s) v^3`: 15 m/s^3 at 4.9 m/s), the pull-out was dropped after three of them, and a stop
/// in the lane was taken; a fresh pull-out from where the car stood also replaced the one under
/// way at each cycle (its start moves sideways too slowly to count as moving). A pull-out now rolls
/// no faster than its move keeps the jerk limit at, and one under way carries on.
#[test]
fn regression_stopped_vehicle_seed_132_pull_outs_keep_the_jerk_limit_and_carry_on() {
    assert_seed_keeps_the_limits("stopped-vehicle", 132, 4400.0);
}

/// Regression, highway-dense seed 787 (3.00 s across a line at 157.6 s: 150 ticks, which the
/// summed float reads as 3.000000000000002 s) and stale-prediction seed 83 (3.78 s at 170.4 s):
/// a change given up near the line (seed 787: for a buffer cost of 0.0025, at 0.8 m/s towards
/// it) overshot over the line while turning back and was prepared and taken up again from
/// there, so the car hovered on the line. A prepared change now starts only with the body back
/// inside its lane (at speed).
#[test]
fn regression_a_change_given_up_near_the_line_is_not_taken_up_while_straddling_it() {
    assert_seed_keeps_the_limits("highway-dense", 787, 4400.0);
    assert_seed_keeps_the_limits("stale-prediction", 83, 4400.0);
}
