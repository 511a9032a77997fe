#!/usr/bin/env python3
"""Bed height and bed pressure drop of a coupled run against time (the default case's plot).

usage: jobs/plot_bed.py OUTPUT_DIR CASE.toml [--out PNG]
Reads diagnostics.csv (bed_height_m) and fluid_diagnostics.csv (pressure_drop, less the fluid
column rho_f g H) of OUTPUT_DIR and draws them against time into OUTPUT_DIR/bed.png (or --out),
with the buoyant bed weight per area, sum of (rho_p - rho_f) g V_p over the particles / (Lx Ly), as the reference the pressure
drop of a fluidized bed settles at (physics.md §11.2). The particle volume and density come from
final_particles.csv (mass and radius of each particle), the fluid density and the cross-section
from the case file. Prints the last values and where the PNG went.
"""
import argparse
import math
import os
import tomllib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("output")
    ap.add_argument("case")
    ap.add_argument("--out")
    a = ap.parse_args()
    with open(a.case, "rb") as f:
        case = tomllib.load(f)
    lx, ly, lz = case["domain"]["size"]
    rho_f = case["fluid"]["density"]
    g = abs(case.get("run", {}).get("gravity", [0, 0, -9.81])[2])
    d = np.atleast_1d(np.genfromtxt(os.path.join(a.output, "diagnostics.csv"), delimiter=",",
                                    names=True))
    f = np.atleast_1d(np.genfromtxt(os.path.join(a.output, "fluid_diagnostics.csv"), delimiter=",",
                                    names=True))
    ref = None
    fp = os.path.join(a.output, "final_particles.csv")
    if os.path.exists(fp):
        p = np.atleast_1d(np.genfromtxt(fp, delimiter=",", names=True))
        vol = 4.0 / 3.0 * math.pi * p["radius"] ** 3
        ref = float(np.sum((p["mass"] - rho_f * vol) * g)) / (lx * ly)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax1.plot(d["time_s"], 100 * d["bed_height_m"], lw=1.5)
    ax1.set_ylabel("bed height L_B [cm]")
    ax1.grid(alpha=0.3)
    # pressure_drop runs from the inlet face to the outlet and includes the fluid column's
    # hydrostatic rho_f g H (docs/output.md): the bed's share is the rest
    bed = f["pressure_drop"] - rho_f * g * lz
    ax2.plot(f["time"], bed, lw=1.5, label="inlet to outlet, less the fluid column rho_f g H")
    if ref is not None:
        ax2.axhline(ref, color="k", ls="--", lw=1, label=f"buoyant bed weight / area = {ref:.1f} Pa")
    ax2.set_ylabel("bed pressure drop [Pa]")
    ax2.set_xlabel("time [s]")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    fig.suptitle(os.path.basename(os.path.normpath(a.output)))
    fig.tight_layout()
    out = a.out or os.path.join(a.output, "bed.png")
    fig.savefig(out, dpi=120)
    last = bed[-1]
    print(f"bed height {100 * d['bed_height_m'][-1]:.2f} cm, pressure drop {last:.2f} Pa"
          + (f" ({100 * (last / ref - 1):+.1f} % of the buoyant bed weight)" if ref else "")
          + f" at t = {f['time'][-1]:.3g} s")
    print(f"plot: {os.path.abspath(out)}")


if __name__ == "__main__":
    main()
