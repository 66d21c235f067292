#!/usr/bin/env bash
# Runs every fuzz target (fuzz/fuzz_targets) for SECONDS each, JOBS at a time, and prints one line
# per target: executions, seconds, and whether it found a crash (its input is then in
# target/fuzz-artifacts/TARGET/). Needs the nightly toolchain and cargo-fuzz; without them it
# says so and exits 0, unless FUZZ_REQUIRE=1. Exit code 1 when a target found a crash.
#
#   tools/fuzz.sh [SECONDS=30] [TARGET ...]      (JOBS=2 by default)
#
# The committed seeds in fuzz/corpus/TARGET (scenarios/ for scenario_ron) are read, never written:
# what a run discovers goes to target/fuzz-corpus/TARGET, which later runs start from.
set -uo pipefail
cd "$(dirname "$0")/.."

seconds="${1:-30}"
shift || true
jobs="${JOBS:-2}"

if ! cargo +nightly --version >/dev/null 2>&1 || ! cargo +nightly fuzz --version >/dev/null 2>&1; then
  echo "fuzz: skipped: needs the nightly toolchain (rustup toolchain install nightly) and cargo-fuzz (cargo install cargo-fuzz)"
  [ "${FUZZ_REQUIRE:-0}" = 1 ] && exit 1
  exit 0
fi

targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  mapfile -t targets < <(cargo +nightly fuzz list --fuzz-dir fuzz)
fi

# Release code with debug assertions (integer overflow is a crash), no sanitizer: the readers are
# safe Rust, so AddressSanitizer would only slow the search.
build_flags=(--fuzz-dir fuzz -O --debug-assertions --sanitizer none)
if ! cargo +nightly fuzz build "${build_flags[@]}" >target/fuzz-build.log 2>&1; then
  tail -30 target/fuzz-build.log
  echo "fuzz: the targets did not build (target/fuzz-build.log)"
  exit 1
fi

# The longest input tried per target: scenarios and XML files are kilobytes long.
max_len() {
  case "$1" in
    scenario_ron | commonroad_scenario | commonroad_solution) echo 16384 ;;
    *) echo 4096 ;;
  esac
}

run_one() {
  local target="$1"
  local work="target/fuzz-corpus/$target" artifacts="target/fuzz-artifacts/$target" log="target/fuzz-logs/$target.log"
  mkdir -p "$work" "$artifacts" "$(dirname "$log")"
  # The scenario target's seeds are the shipped scenarios themselves.
  local seeds="fuzz/corpus/$target"
  [ "$target" = scenario_ron ] && seeds="scenarios"
  cargo +nightly fuzz run "${build_flags[@]}" "$target" "$work" "$seeds" -- \
    -max_total_time="$seconds" -max_len="$(max_len "$target")" -timeout=10 -rss_limit_mb=2048 \
    -artifact_prefix="$artifacts/" -print_final_stats=1 >"$log" 2>&1
  local code=$?
  local runs
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  if [ $code -eq 0 ]; then
    printf '%-24s %10s executions in %ss, no crash\n' "$target" "${runs:-?}" "$seconds"
  else
    printf '%-24s %10s executions, CRASH (exit %s): %s\n' "$target" "${runs:-?}" "$code" \
      "$(ls -t "$artifacts" | head -1 | sed "s|^|$artifacts/|")"
    grep -m1 -A3 "panicked at" "$log" | sed 's/^/    /'
    return 1
  fi
}

status=0
running=0
for target in "${targets[@]}"; do
  run_one "$target" &
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then
    wait -n || status=1
    running=$((running - 1))
  fi
done
while [ "$running" -gt 0 ]; do
  wait -n || status=1
  running=$((running - 1))
done
exit $status
