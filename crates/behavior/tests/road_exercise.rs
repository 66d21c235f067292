//! The lesson's road exercise over seeds 1..=100: every run reaches the goal lane at s = 300 m
//! with no collision; the median time is printed (run with `--nocapture` to see it).

use behavior::road_exercise::{ExerciseConfig, exercise_planner_config, run};

#[test]
fn reaches_the_goal_without_collision_on_every_seed() {
    let exercise = ExerciseConfig::default();
    let config = exercise_planner_config(&exercise);
    let mut times = Vec::new();
    for seed in 1..=100 {
        let outcome = run(seed, &exercise, config.clone()).expect("the exercise configuration is valid");
        assert!(outcome.reached_goal, "seed {seed}: {outcome:?}");
        assert_eq!(outcome.collisions, 0, "seed {seed}: {outcome:?}");
        times.push(outcome.time_s);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "road exercise, seeds 1..=100: median {} s, min {} s, max {} s (the lesson's reference: about 34 s)",
        times[times.len() / 2],
        times[0],
        times[times.len() - 1]
    );
}

#[test]
fn the_same_seed_gives_the_same_run() {
    let exercise = ExerciseConfig::default();
    let config = exercise_planner_config(&exercise);
    let first = run(7, &exercise, config.clone()).unwrap();
    let second = run(7, &exercise, config).unwrap();
    assert_eq!(first, second);
}
