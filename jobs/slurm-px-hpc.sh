#!/bin/bash
# SLURM job script for a px-hpc run:   sbatch jobs/slurm-px-hpc.sh case.toml [px-hpc options]
# Adjust nodes/tasks/time to the case; px-hpc prints progress (ETA) and per-phase timers with
# their max/mean over ranks, which shows whether more ranks pay off.
#SBATCH --job-name=px-hpc
#SBATCH --nodes=1
#SBATCH --ntasks-per-node=16
#SBATCH --time=02:00:00
#SBATCH --output=px-hpc-%j.out
set -euo pipefail
case_file=${1:?usage: sbatch jobs/slurm-px-hpc.sh case.toml [options]}
shift
here=${SLURM_SUBMIT_DIR:-$(pwd)}
exe=${PX_HPC:-$here/build/px-hpc}
# Check the case once before the allocation is spent on MPI start-up.
"$exe" "$case_file" --check "$@" > /dev/null
srun "$exe" "$case_file" --output "$here/output/${SLURM_JOB_ID:-local}" "$@"
