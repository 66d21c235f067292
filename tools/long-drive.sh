#!/usr/bin/env bash
# The 24-hour drive (issue 17): scenarios/highway-dense-24h.ron (highway-dense lapped for 24 h of
# simulated time) against its 10-minute twin (the same file stopped at 600 s), release build.
# Prints wall time, peak resident memory, every stage's step-time p99 of the first and the last
# hour, and the collisions; the reports go to DIR (default target/long-drive).
#
#   tools/long-drive.sh [DIR] [HOURS=24]
#
# HOURS shortens the drive (for a quick look); the comparison of first and last hour needs >= 2.
set -euo pipefail
cd "$(dirname "$0")/.."

dir="${1:-target/long-drive}"
hours="${2:-24}"
mkdir -p "$dir"
cargo build --release -q -p pipeline

long=$(python3 -c "print(float($hours) * 3600.0)")
short=600

for run in short long; do
  seconds="${!run}"
  start=$(date +%s.%N)
  target/release/pipeline scenarios/highway-dense-24h.ron --duration-s "$seconds" --report "$dir/$run" >"$dir/$run.log"
  end=$(date +%s.%N)
  python3 - "$dir/$run/report.json" "$run" "$start" "$end" <<'PY'
import json, sys
report, run, start, end = json.load(open(sys.argv[1])), sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
print(f"{run}: {report['sim_time_s']:.0f} s simulated in {end - start:.0f} s wall (realtime factor {report['realtime_factor']:.0f}), "
      f"peak RSS {report.get('peak_rss_mb')} MB, collisions {report.get('collisions')}")
for name, stage in (report.get("stages") or {}).items():
    if not stage:
        continue
    hours = stage.get("step_p99_by_hour_us", [])
    first, last = (hours[0], hours[-1]) if hours else (None, None)
    print(f"  {name:12s} p99 {stage['step_p99_us']:8.0f} us; first hour {first}, last hour {last} "
          f"({len(hours)} hour(s)); skipped ticks {stage['skipped_ticks']}, stalls {stage['stalls']}")
PY
done
