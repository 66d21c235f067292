#!/usr/bin/env bash
# Sweeps N seeds (default 1000) of every shipped highway scenario with the release build and
# prints one summary line per scenario: collisions, runs over any limit, deadlocks (task
# failures), worst jerk and acceleration, longest lane change, lowest mean speed against what
# traffic allows. The worst seeds are in OUT/<scenario>/index.html; make them named regression
# tests in tests/integration/seed_sweeps.rs.
#
#   tools/seed-sweep.sh [N] [FIRST] [OUT]   # seeds FIRST..=FIRST+N-1, default 1 and target/seed-sweep
#   JOBS=2 tools/seed-sweep.sh 100 21       # the issue's 21..=120
set -euo pipefail
cd "$(dirname "$0")/.."
count="${1:-1000}"
first="${2:-1}"
out="${3:-target/seed-sweep}"
jobs="${JOBS:-2}"
last=$((first + count - 1))
export STACK_DATA_DIR="${STACK_DATA_DIR:-$(pwd)/../shared/data}"
cargo build --release -q -p pipeline
bin="${CARGO_TARGET_DIR:-target}/release/pipeline"
scenarios=(cut-in stopped-vehicle highway-dense slow-truck stale-prediction highway-bicycle highway udacity-highway)
status=0
for scenario in "${scenarios[@]}"; do
  "$bin" sweep "scenarios/$scenario.ron" --seeds "$first..=$last" --jobs "$jobs" --report "$out/$scenario" \
    > "$out-$scenario.log" 2>&1 || status=1
done
python3 - "$out" "${scenarios[@]}" <<'PY'
import json, sys
out, scenarios = sys.argv[1], sys.argv[2:]
print(f"{'scenario':18} {'runs':>5} {'coll':>5} {'over':>5} {'dead':>5} {'jerk':>8} {'accel':>6} {'lc_s':>5} {'speed':>6}  worst seeds")
for name in scenarios:
    rows = [json.loads(line) for line in open(f"{out}/{name}/runs.jsonl")]
    reports = [r for r in rows if "scenario" in r]
    over = [r["seed"] for r in reports if r["max_accel_mps2"] > 10 or r["max_jerk_mps3"] > 10
            or r["speed_limit_exceeded_s"] > 0 or r["longest_lane_change_s"] > 3 or r["outside_lane_s"] > 0]
    dead = [r["seed"] for r in reports if r.get("deadlock")]
    ratio = lambda r: r["mean_speed_mps"] / r["traffic_allowed_speed_mps"] if r["traffic_allowed_speed_mps"] > 0 else 1
    worst = lambda key: max(reports, key=lambda r: r[key])
    print(f"{name:18} {len(rows):5} {sum(r['collisions'] for r in reports):5} {len(over):5} {len(dead):5} "
          f"{worst('max_jerk_mps3')['max_jerk_mps3']:8.2f} {worst('max_accel_mps2')['max_accel_mps2']:6.2f} "
          f"{worst('longest_lane_change_s')['longest_lane_change_s']:5.2f} {min(map(ratio, reports)):6.3f}  "
          f"over {over[:8]} dead {dead[:8]} errors {[r['seed'] for r in rows if 'scenario' not in r][:8]}")
PY
exit $status
