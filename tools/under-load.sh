#!/usr/bin/env bash
# Real time under load (issue 17): runs scenarios on the wall clock (`clock: Wall`), once on a quiet
# machine and once with a CPU hog on one core (stress-ng --cpu 1, installed with apt-get when
# missing and possible; a shell busy loop otherwise), and prints per stage the ticks it skipped
# (deadline misses), its stalls, the oldest input it ran on, and the collisions.
#
#   tools/under-load.sh [SECONDS=60] [SCENARIO ...]     (default: highway, highway-dense, cut-in)
#
# Each run lasts SECONDS of real time (it replaces the scenario's stop); the reports and the run
# summaries (with their "missed deadlines" line) go to target/under-load/.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds="${1:-60}"
shift || true
scenarios=("$@")
[ ${#scenarios[@]} -eq 0 ] && scenarios=(scenarios/highway.ron scenarios/highway-dense.ron scenarios/cut-in.ron)
out=target/under-load
mkdir -p "$out"
cargo build --release -q -p pipeline

if ! command -v stress-ng >/dev/null && [ "$(id -u)" = 0 ]; then
  env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq stress-ng >/dev/null 2>&1 || true
fi

start_hog() {
  if command -v stress-ng >/dev/null; then
    stress-ng --cpu 1 --timeout 0 --quiet &
  else
    (while :; do :; done) &
  fi
  hog=$!
}

summarise() {
  python3 - "$1" "$2" <<'PY'
import json, sys
report, label = json.load(open(sys.argv[1])), sys.argv[2]
print(f"  {label:6s} {report['sim_time_s']:.0f} s, realtime factor {report['realtime_factor']:.2f}, "
      f"collisions {report['collisions']}")
for name, stage in (report.get("stages") or {}).items():
    if stage:
        print(f"    {name:12s} {stage['rate_hz']:4.0f} Hz: {stage['steps']:6d} steps, skipped {stage['skipped_ticks']:4d} ticks, "
              f"stalls {stage['stalls']}, step p99 {stage['step_p99_us'] / 1000:.2f} ms, input age p50 "
              f"{stage['input_age_p50_ms']:.0f} / max {stage['input_age_max_ms']:.0f} ms")
PY
}

for scenario in "${scenarios[@]}"; do
  name=$(basename "$scenario" .ron)
  run=(target/release/pipeline "$scenario" --clock wall --duration-s "$seconds")
  echo "$name (clock: Wall, $seconds s)"
  "${run[@]}" --report "$out/$name-quiet" >"$out/$name-quiet.log"
  summarise "$out/$name-quiet/report.json" quiet
  grep "missed deadlines" "$out/$name-quiet.log" | sed 's/^ */    /' || true
  start_hog
  "${run[@]}" --report "$out/$name-loaded" >"$out/$name-loaded.log" || true
  kill "$hog" 2>/dev/null || true
  wait "$hog" 2>/dev/null || true
  summarise "$out/$name-loaded/report.json" loaded
  grep "missed deadlines" "$out/$name-loaded.log" | sed 's/^ */    /' || true
done
