#!/usr/bin/env bash
# Runs the README's test command (scripts/test.sh) again and again and reports every test that
# failed at least once: a test that fails now and then is a defect, and this is how to find it.
#
#   scripts/stress_tests.sh [-n RUNS] [--loaded K] [--out DIR] [-- PYTEST_ARGS...]
#
#   -n RUNS      runs in all (default 10)
#   --loaded K   of those, the last K run with both cores held busy by another process (one
#                busy loop per core, started before the run and killed after it); default 0
#   --out DIR    where each run's log and JUnit reports go (default out/stress)
#
# Prints one line per run and, at the end, a table of the tests that failed (runs failed /
# runs, quiet and loaded apart). Exits 1 if any run failed.
set -uo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
runs=10
loaded=0
out="$repo/out/stress"
while [ $# -gt 0 ]; do
  case "$1" in
    -n) runs=$2; shift 2 ;;
    --loaded) loaded=$2; shift 2 ;;
    --out) out=$(realpath -m "$2"); shift 2 ;;
    --) shift; break ;;
    -h|--help) sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "stress_tests.sh: unknown argument $1 (try --help)" >&2; exit 2 ;;
  esac
done
if ! [ "$runs" -ge 1 ] 2>/dev/null || ! [ "$loaded" -ge 0 ] 2>/dev/null || [ "$loaded" -gt "$runs" ]; then
  echo "stress_tests.sh: need RUNS >= 1 and 0 <= K <= RUNS (got -n $runs --loaded $loaded)" >&2
  exit 2
fi
rm -rf "$out"
mkdir -p "$out"

busy_pids=()
start_load() {
  local cores
  cores=$(nproc)
  for _ in $(seq "$cores"); do
    # A separate process per core, as another user's job would be.
    sh -c 'while :; do :; done' &
    busy_pids+=($!)
  done
}
stop_load() {
  [ ${#busy_pids[@]} -gt 0 ] && kill "${busy_pids[@]}" 2>/dev/null
  wait "${busy_pids[@]}" 2>/dev/null
  busy_pids=()
}
trap 'stop_load; exit 130' INT TERM

failed_runs=0
for run in $(seq "$runs"); do
  mode=quiet
  [ "$run" -gt $((runs - loaded)) ] && mode=loaded
  dir="$out/run$run-$mode"
  mkdir -p "$dir"
  [ "$mode" = loaded ] && start_load
  start=$(date +%s)
  OMNIPOLAR_TEST_REPORTS="$dir" "$repo/scripts/test.sh" "$@" >"$dir/log.txt" 2>&1
  status=$?
  [ "$mode" = loaded ] && stop_load
  seconds=$(($(date +%s) - start))
  verdict=green
  if [ $status -ne 0 ]; then
    verdict="FAILED (exit $status)"
    failed_runs=$((failed_runs + 1))
  fi
  echo "run $run/$runs ($mode): $verdict in ${seconds} s, log $dir/log.txt"
done

"$repo/.venv/bin/python" - "$out" "$runs" <<'EOF'
"""Reads every run's JUnit reports and prints the tests that failed at least once."""
import sys
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

out, runs = Path(sys.argv[1]), int(sys.argv[2])
failures = {"quiet": Counter(), "loaded": Counter()}
counted = {"quiet": 0, "loaded": 0}
missing = []
for run_dir in sorted(out.glob("run*-*")):
    mode = run_dir.name.rsplit("-", 1)[1]
    counted[mode] += 1
    reports = sorted(run_dir.glob("*.xml"))
    if len(reports) < 2:
        missing.append(run_dir.name)  # the run stopped before a suite reported: see its log
    for report in reports:
        for case in ET.parse(report).iter("testcase"):
            if case.find("failure") is not None or case.find("error") is not None:
                name = f"{case.get('classname', '')}::{case.get('name', '')}"
                failures[mode][f"{report.stem}: {name}"] += 1
names = sorted(set(failures["quiet"]) | set(failures["loaded"]))
print(f"\n{runs} runs: {counted['quiet']} quiet, {counted['loaded']} loaded")
if missing:
    print("runs without both reports (set-up or a suite did not finish):", ", ".join(missing))
if not names:
    print("no test failed")
else:
    width = max(len(n) for n in names)
    print(f"{'test'.ljust(width)}  quiet  loaded")
    for name in names:
        q, ld = failures["quiet"][name], failures["loaded"][name]
        print(f"{name.ljust(width)}  {q}/{counted['quiet']:<4} {ld}/{counted['loaded']}")
sys.exit(1 if names or missing else 0)
EOF
report_status=$?
[ $failed_runs -eq 0 ] && [ $report_status -eq 0 ]
