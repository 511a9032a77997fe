#!/usr/bin/env bash
# Bit-for-bit comparison of two px-hpc builds on the runs of docs/verification.md ("The particle
# field table", last paragraph): each case runs with both executables, and the CSV files must be
# identical byte for byte (fluid_diagnostics.csv without its two timing columns). Build both with
# -DCMAKE_CXX_FLAGS=-ffp-contract=off, or GCC's fused multiply-adds can differ in the last bit
# between two versions of the code.
#   jobs/compare_builds.sh BEFORE_EXE AFTER_EXE [OUT_DIR]
# Exit status: the number of files that differ.
set -uo pipefail
cd "$(dirname "$0")/.."
before=$(realpath "$1") after=$(realpath "$2") out=${3:-build/compare}
mkdir -p "$out"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
runs=(
  "1 examples/column.toml --set run.end_time=0.01"
  "2 examples/column.toml --set run.end_time=0.01"
  "2 examples/column.toml --set run.end_time=0.01 --set run.integrator='\"adams-bashforth-2\"' --set run.allow_unsafe_dt=true"
  "2 tests/signal-gas.toml --set run.steps=2000"
  "2 examples/liquid-bed.toml --set run.end_time=0.05 --set output.frames_every=50"
  "2 thesis/expansion-20050701-eighth.toml --set run.end_time=0.02"
  "2 verification/homogeneous-bed.toml --set run.end_time=0.02"
  "2 verification/ergun-fixed-bed.toml --set run.steps=20"
)
bad=0
for k in "${!runs[@]}"; do
  read -r np case rest <<< "${runs[$k]}"
  for side in before after; do
    exe=$before; [ $side = after ] && exe=$after
    rm -rf "$out/$k-$side"
    eval "mpirun -np $np --oversubscribe $exe cases/$case --output $out/$k-$side $rest" \
      > "$out/$k-$side.log" 2>&1 || echo "run $k ($side) exited $?"
  done
  line="[$k] np $np $case $rest:"
  for f in final_particles.csv diagnostics.csv profiles.csv fluid_diagnostics.csv \
           voidage_layers.csv probes.csv; do
    [ -f "$out/$k-before/$f" ] || continue
    if [ $f = fluid_diagnostics.csv ] && head -1 "$out/$k-before/$f" | grep -q pressure_seconds; then
      same=$(cmp -s <(cut -d, -f1-8,11- "$out/$k-before/$f") <(cut -d, -f1-8,11- "$out/$k-after/$f") && echo same || echo DIFF)
    else
      same=$(cmp -s "$out/$k-before/$f" "$out/$k-after/$f" && echo same || echo DIFF)
    fi
    line="$line $f=$same"
    [ "$same" = DIFF ] && bad=$((bad + 1))
  done
  echo "$line"
done
exit $bad
