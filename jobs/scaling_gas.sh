#!/bin/bash
# Strong and weak scaling series of the bubbling gas bed on a SLURM cluster (issue 19, item 6).
# Each run steps PX_STEPS steps from the lattice start (a settling bed, not yet bubbling) and
# its log gives the per-phase times with their max/mean over ranks; jobs/perf_model.py is
# calibrated on a 1- and a 2-rank log and predicts the full run, which these series check. For
# the cost of a bubbling bed, add --restart of a bubbling checkpoint to the px-hpc options.
#
#   jobs/scaling_gas.sh strong   # cases/gas/bubbling-thesis.toml (1.4 M) on 16 ... 1024 ranks
#   jobs/scaling_gas.sh weak     # the reduced bed widened with the rank count: 25 000 particles
#                                # a rank on 4 ... 1024 ranks (x tiles of 2 cm; 4 ranks = 8 cm)
#   PX_STEPS=8000 PX_TASKS_PER_NODE=64 jobs/scaling_gas.sh strong
# Each job writes output/scaling-<kind>-<ranks>/ and its log px-hpc-<jobid>.out; the summary:
#   grep -H "particle-steps/s" px-hpc-*.out
set -euo pipefail
kind=${1:?usage: jobs/scaling_gas.sh strong|weak}
steps=${PX_STEPS:-4000}
tpn=${PX_TASKS_PER_NODE:-64}
here=$(cd "$(dirname "$0")/.." && pwd)
submit() { # ranks case [--set ...]
  local p=$1 case=$2
  shift 2
  local nodes=$(((p + tpn - 1) / tpn))
  local per=$((p < tpn ? p : tpn))
  PX_OUTPUT="$here/output/scaling-$kind-$p" sbatch --nodes="$nodes" --ntasks-per-node="$per" \
    --time=01:00:00 --job-name="px-$kind-$p" "$here/jobs/slurm-px-hpc.sh" "$case" \
    --set run.steps="$steps" --set output.frames_every=0 --set output.checkpoint_at_end=false \
    --set output.checkpoint_minutes=0 "$@"
}
case "$kind" in
strong)
  for p in 16 32 64 128 256 512 1024; do
    submit "$p" "$here/cases/gas/bubbling-thesis.toml"
  done
  ;;
weak)
  for p in 4 8 16 32 64 128 256 512 1024; do
    tiles=$((p / 4)) # 4 ranks hold the 8 cm, 100 000-particle reduced bed
    submit "$p" "$here/cases/gas/bubbling-reduced.toml" \
      --set "domain.size=[$(echo "0.08 * $tiles" | bc -l),0.0072,0.20]" \
      --set "domain.cells=[$((28 * tiles)),3,70]" \
      --set "placement.0.count=$((100000 * tiles))" \
      --set "placement.0.region_hi=[$(echo "0.08 * $tiles" | bc -l),0.0072,0.12]" \
      --set "fluid.inlet.holes=[$((10 * tiles)),1]" \
      --set "parallel.ranks=[0,1,1]"
  done
  ;;
*)
  echo "jobs/scaling_gas.sh: 'strong' or 'weak', not '$kind'" >&2
  exit 2
  ;;
esac
