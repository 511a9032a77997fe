#!/usr/bin/env bash
# Validation 6e: the thesis' dynamic bed compression (C2, C3, C5) and expansion (E1-E4) cases
# (thesis Tables 6.1/6.2) on scaled beds: all seven at two sizes, an eighth and a quarter of
# the 400 ml bed in columns of an eighth and a quarter of the virtual column's cross-section
# (cases/thesis/dynamic-20050701-{eighth,quarter}.toml). Full size: dynamic-20050701.toml,
# 24-28 min per compression run and 31 min per expansion at 2 ranks on 2 cores (measured:
# 1468-1642 s and 1855 s); a quarter run takes 11-17 min on one core, an eighth 4-7 min.
# Each run writes a record into RESULTS/6e/<size>-<case>/ and prints
# its particle-steps and wall time; then
#   jobs/validate.py report RESULTS
# puts the tables and the bed-height plots into docs/validation.md.
# Usage: jobs/dynamic_6e.sh [RESULTS] [NP] [PARALLEL] [EXE] [RUNS]
#   NP ranks per run; PARALLEL runs at a time (on 2 cores: NP=1 PARALLEL=2 uses both cores with
#   no MPI traffic); RUNS: blank-separated size:case pairs (default: the set above; size is
#   quarter, eighth or full, e.g. "full:C2 full:E1" with NP=2 PARALLEL=1).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
results="${1:-validation}"
np="${2:-1}"
par="${3:-2}"
exe="${4:-$here/../build/px-hpc}"
runs="${5:-}"
if [ -z "$runs" ]; then
  # the longest runs first, so the lanes end together
  runs=""
  for size in quarter eighth; do
    for step in E1 E2 E3 E4 C2 C3 C5; do runs="$runs $size:$step"; done
  done
fi
export here results np exe
one() {
  local size="${1%%:*}" step="${1##*:}" file="dynamic-20050701-${1%%:*}.toml"
  [ "$size" = full ] && file="dynamic-20050701.toml"
  /usr/bin/python3 "$here/validate.py" run 6e --np "$np" --exe "$exe" --step "$step" \
    --case-file "$here/../cases/thesis/$file" \
    --out "$results/6e/$size-$step" > "$results/6e/$size-$step.log" 2>&1 || {
    echo "FAILED: $size $step (log: $results/6e/$size-$step.log)"; return 1; }
  tail -2 "$results/6e/$size-$step.log"
}
export -f one
mkdir -p "$results/6e"
printf '%s\n' $runs | xargs -P "$par" -I{} bash -c 'one {}'
