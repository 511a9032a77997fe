#!/usr/bin/env bash
# One-command set-up on Debian 12: install what is missing, build, then
#   jobs/bootstrap.sh run    run the default case (cases/examples/liquid-bed.toml) on 2 ranks
#                            and plot it (output/liquid-bed/bed.png)
#   jobs/bootstrap.sh test   run the whole test suite (CTest; MPI tests at 1, 2 and 3 ranks)
# Works as root (containers, CI) or as a user with sudo.
set -euo pipefail
mode=${1:-run}
case "$mode" in run|test) ;; *) echo "usage: $0 {run|test}" >&2; exit 2 ;; esac
cd "$(dirname "$0")/.."

pkgs=(build-essential cmake pkg-config openmpi-bin libopenmpi-dev openssh-client petsc-dev zlib1g-dev
      libhdf5-openmpi-dev libeigen3-dev libtomlplusplus-dev libgtest-dev libcli11-dev libfmt-dev
      python3 python3-h5py python3-numpy python3-matplotlib)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  sudo=""; [ "$(id -u)" -ne 0 ] && sudo="sudo"
  echo "== installing: ${missing[*]}"
  $sudo apt-get update -q
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

if [ "$(id -u)" -eq 0 ]; then
  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
fi
jobs=$(nproc)
echo "== configure and build (build/)"
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$jobs"

if [ "$mode" = run ]; then
  echo "== default case on 2 ranks: a small liquid-fluidized bed (about a minute)"
  mpirun --oversubscribe -np 2 build/px-hpc cases/examples/liquid-bed.toml --output output/liquid-bed
  echo "== plot of bed height and pressure drop"
  /usr/bin/python3 jobs/plot_bed.py output/liquid-bed cases/examples/liquid-bed.toml
  out=$(pwd)/output/liquid-bed
  echo "== output in $out:"
  echo "   bed.png                      bed height and bed pressure drop against time"
  echo "   diagnostics.csv, fluid_diagnostics.csv, voidage_layers.csv, probes.csv   time series (docs/output.md)"
  echo "   frames/*.h5 + liquid-bed.xdmf   particles and fluid fields, 30 frames (every 0.05 s)"
  echo "   ParaView: File > Open $out/liquid-bed.xdmf (reader 'Xdmf3 Reader S'), Apply;"
  echo "   particles: Glyph filter, Sphere, scale by 'radius' (factor 2); fluid: colour by voidage"
else
  echo "== test suite"
  ctest --test-dir build --output-on-failure -j"$jobs"
fi
