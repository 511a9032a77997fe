#!/usr/bin/env bash
# Validation 6d: steady expansion of the thesis' bed against Richardson-Zaki, at two scaled
# sizes (an eighth and a quarter of the 400 ml bed, cases/thesis/expansion-20050701-*.toml) over
# the thesis' velocity range, with the default drag law (Di Felice) and with Beetstra et al.
# (2007). Writes one record per run into RESULTS/6d/<law>-<size>-<U>/; then
#   jobs/validate.py report RESULTS
# puts the table and the expansion plot into docs/validation.md. Every run starts from a lattice
# of the law's homogeneous bed height at U (--expanded-start), so it only has to relax, not
# expand a packed bed. At 2 ranks on 2 cores: an eighth 2.5 s in about 2 min, a quarter 5 s in
# about 7 min; the full-size case (expansion-20050701.toml, 29300 spheres) 6 s in about 25 min.
# Usage: jobs/expansion_6d.sh [RESULTS] [NP] [EXE] [LAWS] [SIZES]
#   LAWS: drag laws to run, blank-separated (default "di-felice beetstra"); SIZES: of
#   eighth, quarter, full (default "eighth quarter")
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
results="${1:-validation}"
np="${2:-2}"
exe="${3:-$here/../build/px-hpc}"
laws="${4:-di-felice beetstra}"
sizes="${5:-eighth quarter}"
for law in $laws; do
  for size in $sizes; do
    file="expansion-20050701-$size.toml"
    [ "$size" = full ] && file="expansion-20050701.toml"
    for u in 0.024 0.035 0.046; do
      /usr/bin/python3 "$here/validate.py" run 6d --np "$np" --exe "$exe" --expanded-start \
        --case-file "$here/../cases/thesis/$file" \
        --set "fluid.inlet.velocity=$u" --set "coupling.drag=\"$law\"" \
        --out "$results/6d/$law-$size-$u"
    done
  done
done
