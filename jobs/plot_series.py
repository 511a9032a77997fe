#!/usr/bin/env python3
"""Plot a run's time series and profiles (h5py, numpy, matplotlib; docs/output.md).

usage: jobs/plot_series.py OUTPUT_DIR [--out DIR]
Writes PNGs next to the data (or into --out):
- series.png: every numeric column of diagnostics.csv and/or fluid_diagnostics.csv against time;
- profiles.png (when HDF5 frames exist): per frame, the mean voidage of each cell layer against
  height, and the number fraction of each particle type against height (bins of one fluid
  cell height, or 20 bins over the bed without a fluid).
"""
import argparse
import glob
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def series(d, out):
    files = [f for f in ("diagnostics.csv", "fluid_diagnostics.csv")
             if os.path.exists(os.path.join(d, f))]
    if not files:
        return None
    panels = []
    for f in files:
        a = np.genfromtxt(os.path.join(d, f), delimiter=",", names=True)
        a = np.atleast_1d(a)
        t = a["time_s"] if "time_s" in a.dtype.names else a["time"]
        for n in a.dtype.names:
            if n not in ("step", "time", "time_s"):
                panels.append((f, n, t, a[n]))
    cols = 3
    rows = (len(panels) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 2.6 * rows), squeeze=False)
    for ax, (f, n, t, y) in zip(axes.flat, panels):
        ax.plot(t, y, lw=1)
        ax.set_title(f"{n} ({f})", fontsize=8)
        ax.set_xlabel("time [s]", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    fig.tight_layout()
    path = os.path.join(out, "series.png")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def profiles(d, out):
    import h5py
    frames = sorted(glob.glob(os.path.join(d, "frames", "frame_*.h5")))
    if not frames:
        return None
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 4))
    for fr in frames:
        with h5py.File(fr, "r") as f:
            t = f.attrs["time"]
            if "fluid" in f:
                eps = f["fluid/voidage"][...]
                nz = eps.shape[0]
                z = (np.arange(nz) + 0.5) / nz
                a1.plot(eps.mean(axis=(1, 2)), z, label=f"t = {t:.3g} s")
            if "particles" in f:
                zp = f["particles/position"][:, 2]
                ty = f["particles/type"][...]
                if len(zp) == 0:
                    continue
                edges = np.linspace(0, zp.max() * 1.0001, 21)
                total, _ = np.histogram(zp, edges)
                mid = 0.5 * (edges[1:] + edges[:-1])
                for k in np.unique(ty):
                    nk, _ = np.histogram(zp[ty == k], edges)
                    # empty bins have no fraction: leave gaps rather than zeros
                    frac = np.divide(nk, total, out=np.full_like(mid, np.nan), where=total > 0)
                    a2.plot(frac, mid, label=f"type {k}, t = {t:.3g} s")
    a1.set_xlabel("layer-mean voidage")
    a1.set_ylabel("height / column height")
    a2.set_xlabel("number fraction")
    a2.set_ylabel("height [m]")
    for a, what in ((a1, "no fluid frames"), (a2, "no particle frames")):
        if a.lines:
            a.legend(fontsize=6)
        else:
            a.text(0.5, 0.5, what, ha="center", transform=a.transAxes)
    fig.tight_layout()
    path = os.path.join(out, "profiles.png")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--out")
    a = ap.parse_args()
    out = a.out or a.dir
    os.makedirs(out, exist_ok=True)
    for p in (series(a.dir, out), profiles(a.dir, out)):
        if p:
            print(p)


if __name__ == "__main__":
    main()
