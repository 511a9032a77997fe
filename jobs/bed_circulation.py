#!/usr/bin/python3
"""Lateral circulation of a fluidized bed from its HDF5 frames (docs/verification.md, "Beds
expanding from the inlet", Ar = 1e2): per frame the time, the bed top (99th percentile of the
particle centres), the mean fluid voidage of the layers in the bed's middle half (as
jobs/validate.py core_voidage) and the rms of u_z across the cells of those layers about each
layer's mean (0 for a homogeneous bed; the column's circulation otherwise).

usage: jobs/bed_circulation.py RUN_DIR [--every N] [--height 0.15]
  RUN_DIR: a run's output folder with frames/ (e.g. jobs/expanding_beds.py --set
  output.frames_every=10000 --out DIR, then DIR/<law>-Ar1e+02-walled)
"""
import argparse
import glob
import os
import sys

import h5py
import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run")
    ap.add_argument("--every", type=int, default=1, help="print every N-th frame")
    ap.add_argument("--height", type=float, default=0.15,
                    help="column height [m] (cases/verification/homogeneous-bed.toml: 0.15)")
    a = ap.parse_args()
    frames = sorted(glob.glob(os.path.join(a.run, "frames", "frame_*.h5")))
    if not frames:
        sys.exit(f"no frames in {a.run}/frames (run with output.frames_every > 0)")
    print("| t [s] | bed top [m] | core voidage | rms u_z across the layer [m/s] |")
    print("|---|---|---|---|")
    for fn in frames[:: a.every]:
        with h5py.File(fn, "r") as f:
            t = float(f.attrs["time"])
            eps = f["fluid/voidage"][:]  # (nz, ny, nx)
            uz = f["fluid/velocity"][:][..., 2]  # cell-centred, (nz, ny, nx)
            top = float(np.percentile(f["particles/position"][:, 2], 99))
        nz = eps.shape[0]
        zc = (np.arange(nz) + 0.5) * a.height / nz  # layer centres of the uniform grid
        core = (zc >= 0.25 * top) & (zc <= 0.75 * top)
        u = uz[core]
        rms = float(np.sqrt(((u - u.mean(axis=(1, 2), keepdims=True)) ** 2).mean()))
        print(f"| {t:.2f} | {top:.4f} | {eps[core].mean():.4f} | {rms:.5f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
