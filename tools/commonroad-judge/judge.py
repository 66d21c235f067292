"""Judge a CommonRoad solution with the official checker.

Usage: judge.py SCENARIO.xml SOLUTION.xml

Reads the scenario with commonroad-io's CommonRoadFileReader and the solution with its
CommonRoadSolutionReader, then runs commonroad_dc.feasibility.solution_checker.valid_solution.
Prints what each step said. Exit status: 0 valid, 1 invalid (the checker said no, or raised its
SolutionCheckerException), 2 error (bad arguments, a file that does not parse, a broken install).
Run it through judge.sh, which builds the Python environment it needs.
"""

import sys
import traceback


def report_feasibility(solution, dt, planning_problem_set):
    """After a failed check, whether the trajectory alone is dynamically feasible (information)."""
    from commonroad_dc.feasibility.solution_checker import solution_feasible

    try:
        for pp_id, result in solution_feasible(solution, dt, planning_problem_set).items():
            print(f"planning problem {pp_id}: dynamically feasible on its own: {result[0]}")
    except Exception as error:  # noqa: BLE001 - information only
        print(f"feasibility alone: not feasible ({type(error).__name__}: {error})")


def main(argv):
    if len(argv) != 3:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    scenario_path, solution_path = argv[1], argv[2]
    try:
        from commonroad.common.file_reader import CommonRoadFileReader
        from commonroad.common.solution import CommonRoadSolutionReader
        from commonroad_dc.feasibility.solution_checker import SolutionCheckerException, valid_solution
    except Exception:  # noqa: BLE001 - any import failure is an installation problem
        traceback.print_exc()
        print("error: the checker could not be imported (rebuild the venv: judge.sh --rebuild)")
        return 2
    try:
        scenario, planning_problem_set = CommonRoadFileReader(scenario_path).open()
        print(f"scenario: {scenario.scenario_id} ({len(scenario.lanelet_network.lanelets)} lanelets, "
              f"{len(scenario.obstacles)} obstacles)")
    except Exception as error:  # noqa: BLE001
        print(f"error: commonroad-io cannot read the scenario: {type(error).__name__}: {error}")
        return 2
    try:
        solution = CommonRoadSolutionReader.open(solution_path)
    except Exception as error:  # noqa: BLE001
        print(f"error: commonroad-io cannot read the solution: {type(error).__name__}: {error}")
        return 2
    for pp_solution in solution.planning_problem_solutions:
        states = pp_solution.trajectory.state_list
        print(f"solution parsed: {solution.benchmark_id}, planning problem {pp_solution.planning_problem_id}, "
              f"{pp_solution.trajectory_type.name} trajectory of {len(states)} states, "
              f"time steps {states[0].time_step}..{states[-1].time_step}")
    try:
        valid, results = valid_solution(scenario, planning_problem_set, solution)
    except SolutionCheckerException as error:
        print(f"verdict: INVALID ({type(error).__name__}: {error})")
        report_feasibility(solution, scenario.dt, planning_problem_set)
        return 1
    except Exception as error:  # noqa: BLE001
        traceback.print_exc()
        print(f"error: the checker failed: {type(error).__name__}: {error}")
        return 2
    for pp_id, result in results.items():
        print(f"planning problem {pp_id}: feasible={result[0]}")
    print(f"verdict: {'VALID' if valid else 'INVALID'}")
    return 0 if valid else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
