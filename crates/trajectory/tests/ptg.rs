//! The lesson's PTG: the follow-with-a-buffer scenario ends near its goal, bad input is an error,
//! and every cost stays in [0, 1] for any finite input (proptest).

use proptest::prelude::*;
use trajectory::ptg::{ConstantAccelVehicle, FrenetState, Ptg, PtgConfig, PtgError, PtgProblem, evaluate};

fn lesson_problem(vehicles: &[ConstantAccelVehicle]) -> PtgProblem<'_> {
    PtgProblem {
        // Ego in the left lane at 10 m/s; target 30 m ahead in the middle lane at 10 m/s.
        start: FrenetState::from_array([10.0, 10.0, 0.0, 2.0, 0.0, 0.0]),
        target: 0,
        // Follow 5 m behind it, in its lane.
        delta: FrenetState::from_array([-5.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        duration_s: 5.0,
        vehicles,
    }
}

#[test]
fn follows_the_target_with_a_five_metre_buffer() {
    let vehicles = [
        ConstantAccelVehicle::new([40.0, 10.0, 0.0, 6.0, 0.0, 0.0]),
        ConstantAccelVehicle::new([0.0, 12.0, 0.0, 10.0, 0.0, 0.0]),
    ];
    let problem = lesson_problem(&vehicles);
    let best = Ptg::new(PtgConfig::default(), 1).unwrap().search(&problem).unwrap();
    let t = best.duration_s;
    let target = vehicles[0].state_in(t);
    let end_s = best.s.position(t);
    let end_d = best.d.position(t);
    println!(
        "T = {t} s, end s = {end_s:.2} (goal {:.2}), end d = {end_d:.2}, cost {:.3}",
        target.s.position - 5.0,
        best.total_cost
    );
    for (name, cost) in best.costs.named() {
        println!("  {name:>20}: {cost:.4}");
    }
    assert!((end_s - (target.s.position - 5.0)).abs() < 2.0, "{best:?}");
    assert!((end_d - 6.0).abs() < 0.5, "{best:?}");
    assert!((best.s.velocity(t) - 10.0).abs() < 1.5, "{best:?}");
    assert_eq!(best.costs.collision, 0.0);
    assert_eq!(best.costs.max_jerk, 0.0);
    assert_eq!(best.costs.stays_on_road, 0.0);
    assert!((t - 5.0).abs() <= 2.0);
}

#[test]
fn bad_input_is_an_error() {
    let vehicles = [ConstantAccelVehicle::new([40.0, 10.0, 0.0, 6.0, 0.0, 0.0])];
    let mut ptg = Ptg::new(PtgConfig::default(), 1).unwrap();
    for duration_s in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let problem = PtgProblem { duration_s, ..lesson_problem(&vehicles) };
        assert!(matches!(ptg.search(&problem), Err(PtgError::BadDuration(_))));
    }
    let nan_start =
        PtgProblem { start: FrenetState::from_array([f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]), ..lesson_problem(&vehicles) };
    assert_eq!(ptg.search(&nan_start).unwrap_err().to_string(), "the start state is not finite");
    let no_target = PtgProblem { target: 3, ..lesson_problem(&vehicles) };
    assert_eq!(ptg.search(&no_target).unwrap_err().to_string(), "target vehicle 3 does not exist (1 vehicles)");
    let empty = PtgProblem { vehicles: &[], ..lesson_problem(&vehicles) };
    assert!(matches!(ptg.search(&empty), Err(PtgError::UnknownTarget { .. })));
    let bad_config = PtgConfig { sigma_s: [-1.0, 0.0, 0.0], ..PtgConfig::default() };
    assert!(matches!(Ptg::new(bad_config, 0), Err(PtgError::BadConfig { field: "sigma_s", .. })));
}

fn state(scale: f64) -> impl Strategy<Value = [f64; 6]> {
    proptest::array::uniform6(-scale..scale)
}

proptest! {
    #[test]
    fn every_cost_is_in_the_unit_interval(
        start in state(1e4),
        goal in state(1e4),
        delta in state(1e3),
        others in proptest::collection::vec(state(1e4), 1..5),
        duration in 1e-3f64..100.0,
        requested in 1e-3f64..100.0,
    ) {
        let vehicles: Vec<ConstantAccelVehicle> = others.into_iter().map(ConstantAccelVehicle::new).collect();
        let start = FrenetState::from_array(start);
        let goal = FrenetState::from_array(goal);
        let s = trajectory::jmt::Polynomial::quintic(start.s, goal.s, duration).unwrap();
        let d = trajectory::jmt::Polynomial::quintic(start.d, goal.d, duration).unwrap();
        let problem = PtgProblem { start, target: 0, delta: FrenetState::from_array(delta), duration_s: requested, vehicles: &vehicles };
        let costs = evaluate(&PtgConfig::default(), &s, &d, &problem);
        for (name, cost) in costs.named() {
            prop_assert!((0.0..=1.0).contains(&cost), "{} = {}", name, cost);
        }
    }
}
