#!/usr/bin/python3
"""Voidage snapshots of a coupled run (issue 19, item 4: "voidage snapshots"): the fluid voidage
of frames, averaged over the depth (y) as a backlit thin column shows it, as x-z maps in a row,
with the bubble threshold drawn as a contour.

  voidage_snapshots.py OUT [--every K] [--count 8] [--from T] [--threshold 0.8] [--dt DT]
                       [--png voidage.png]

OUT/frames/frame_*.h5 hold fluid/voidage as (z, y, x) arrays. The time of a frame is its step
times dt (--dt, or run.dt of --case). Without --from the last --count frames are drawn.
"""
import argparse
import glob
import os
import re
import tomllib

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--case", help="the case file (for run.dt and the domain size)")
    ap.add_argument("--dt", type=float, help="time step [s] (else run.dt of --case)")
    ap.add_argument("--every", type=int, default=1, help="draw every K-th frame")
    ap.add_argument("--count", type=int, default=8)
    ap.add_argument("--from", dest="t0", type=float, help="first time to draw [s]")
    ap.add_argument("--threshold", type=float, default=0.8, help="bubble voidage threshold")
    ap.add_argument("--png", default="voidage.png")
    a = ap.parse_args()
    size = None
    dt = a.dt
    if a.case:
        with open(a.case, "rb") as f:
            c = tomllib.load(f)
        dt = dt or c["run"]["dt"]
        size = c["domain"]["size"]
    if not dt:
        raise SystemExit("give --dt or --case")
    import h5py
    files = sorted(glob.glob(os.path.join(a.out, "frames", "frame_*.h5")))
    frames = []
    for path in files:
        step = int(re.search(r"frame_(\d+)\.h5", path).group(1))
        frames.append((step * dt, path))
    frames = frames[::a.every]
    if a.t0 is not None:
        frames = [f for f in frames if f[0] >= a.t0 - 1e-12][:a.count]
    else:
        frames = frames[-a.count:]
    if not frames:
        raise SystemExit(f"no frames to draw in {a.out}/frames")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(frames), figsize=(1.6 * len(frames) + 1, 4.2), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, (t, path) in zip(axes, frames):
        with h5py.File(path, "r") as h:
            eps = h["fluid/voidage"][()].mean(axis=1)  # (z, x), depth-averaged
        nz, nx = eps.shape
        ext = [0, size[0] * 100, 0, size[2] * 100] if size else [0, nx, 0, nz]
        im = ax.imshow(eps, origin="lower", extent=ext, vmin=0.35, vmax=1.0, cmap="viridis",
                       aspect="auto")
        xs = np.linspace(ext[0], ext[1], nx)
        zs = np.linspace(ext[2], ext[3], nz)
        ax.contour(xs, zs, eps, levels=[a.threshold], colors="w", linewidths=0.6)
        ax.set_title(f"{t:.3f} s", fontsize=8)
        ax.set_xlabel("x [cm]" if size else "x [cells]", fontsize=8)
    axes[0].set_ylabel("z [cm]" if size else "z [cells]")
    fig.colorbar(im, ax=axes.tolist(), label="voidage (depth mean)", shrink=0.8)
    fig.savefig(a.png, dpi=110)
    print(f"wrote {a.png}: {len(frames)} frames from {frames[0][0]:.3f} to {frames[-1][0]:.3f} s")


if __name__ == "__main__":
    main()
