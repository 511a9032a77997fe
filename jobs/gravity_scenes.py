#!/usr/bin/python3
"""The gravity scenes of the thesis' last chapter (§7.1, Figs. 7.1 and 7.2; issue 18, item 6),
measured per frame: cases/thesis/zero-g-magnetic.toml and cases/thesis/multi-g-magnetic.toml.

  gravity_scenes.py OUT --case CASE [--magnetic black] [--plot scenes.png]
                    [--snapshots frames.png --at 1.45 2.45 ...]

--snapshots draws the frames nearest the --at times as the thesis' figures do: the beads
projected on the x-z plane, coloured by type (the same frames open in ParaView through
OUT/<case>.xdmf, colour by "type").

For every frame (OUT/frames/frame_*.h5, the time from the step and the case's dt) and particle
type: the count, the mean height and the 90th percentile of the height (the bed top), the
fraction within one diameter of a side wall (x or y), and for the susceptible type the contacts
among its own beads (centres closer than 1.05 (r_i + r_j)) with the mean |cos| of their lines of
centres against z (0.5 for an isotropic packing, 1 for chains along the field). The
non-magnetic beads above the 90th percentile of the susceptible ones have left their bed.

Then the phases of the case's timeline (the times where gravity or the field factor change)
are summarized with the last frame of each, and the thesis' observations are checked:
  zero-g (gravity to 0 with the field on): the susceptible beads end lower than before the
    switch (packed at the bottom), and most non-magnetic beads have left the bed;
  multi-g (Earth, Mars, field on, Moon): the bed top rises at each drop of gravity, the
    susceptible beads' contacts align with the field once it is on, and the non-magnetic beads
    end higher than the susceptible ones or at the walls.
It prints each check with its numbers and exits 1 if one fails.
"""
import argparse
import glob
import os
import re
import sys
import tomllib

import numpy as np


def frames(out):
    files = sorted(glob.glob(os.path.join(out, "frames", "frame_*.h5")))
    if not files:
        raise SystemExit(f"no frames in {out}/frames")
    return files


def read_frame(path):
    import h5py
    with h5py.File(path, "r") as h:
        p = h["particles"]
        return {k: p[k][()] for k in ("id", "type", "position", "radius")}


def aligned_contacts(x, r):
    """Contacts among x (centres closer than 1.05 (r_i + r_j)): their count and mean |cos| of
    the line of centres against z."""
    n = len(x)
    if n < 2:
        return 0, float("nan")
    d = x[:, None, :] - x[None, :, :]
    dist = np.sqrt((d ** 2).sum(axis=2))
    rc = r[:, None] + r[None, :]
    iu = np.triu_indices(n, 1)
    touch = dist[iu] < 1.05 * rc[iu]
    if not touch.any():
        return 0, float("nan")
    cz = np.abs(d[..., 2][iu][touch]) / dist[iu][touch]
    return int(touch.sum()), float(cz.mean())


def timeline_switches(case):
    """The times where gravity_z or field_factor change, with the value after."""
    ev = []
    for e in case.get("timeline", []):
        if e.get("active", True) and e["parameter"] in ("gravity_z", "field_factor"):
            ev.append((e["start"], e["parameter"], e["parameters"][-1]))
    return sorted(ev)


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--case", required=True)
    ap.add_argument("--magnetic", default="black", help="name of the susceptible type")
    ap.add_argument("--plot", help="write the bed tops and the alignment over time to this PNG")
    ap.add_argument("--snapshots", help="write the frames nearest --at, coloured by type, here")
    ap.add_argument("--at", type=float, nargs="+", default=[], help="snapshot times [s]")
    a = ap.parse_args()
    with open(a.case, "rb") as f:
        case = tomllib.load(f)
    dt = case["run"]["dt"]
    names = [t["name"] for t in case["particles"]]
    mag = names.index(a.magnetic)
    other = [k for k in range(len(names)) if k != mag]
    Lx, Ly = case["domain"]["size"][0], case["domain"]["size"][1]
    rows = []
    for path in frames(a.out):
        step = int(re.search(r"frame_(\d+)\.h5", path).group(1))
        f = read_frame(path)
        z = f["position"][:, 2]
        row = {"t": step * dt}
        for k, name in enumerate(names):
            sel = f["type"] == k
            xs, rs = f["position"][sel], f["radius"][sel]
            wall = ((xs[:, 0] < 2 * rs) | (xs[:, 0] > Lx - 2 * rs) | (xs[:, 1] < 2 * rs) |
                    (xs[:, 1] > Ly - 2 * rs))
            row[name] = {"n": int(sel.sum()), "mean_z": float(z[sel].mean()),
                         "z90": float(np.percentile(z[sel], 90)), "wall": float(wall.mean())}
        sm = f["type"] == mag
        row["contacts"], row["cos"] = aligned_contacts(f["position"][sm], f["radius"][sm])
        top = row[names[mag]]["z90"]
        row["left"] = float(np.mean(z[np.isin(f["type"], other)] > top))
        rows.append(row)
    print(f"{a.out}: {len(rows)} frames")
    print(f"{'t [s]':>7} " + " ".join(f"{n + ' z [mm] mean/90%':>22}" for n in names) +
          f" {'left bed':>8} {'mag contacts':>12} {'|cos|':>6}")
    for r in rows:
        print(f"{r['t']:7.3f} " + " ".join(
            f"{1e3 * r[n]['mean_z']:>11.1f}/{1e3 * r[n]['z90']:<10.1f}" for n in names) +
              f" {r['left']:8.3f} {r['contacts']:12d} {r['cos']:6.3f}")

    sw = timeline_switches(case)
    edges = sorted({t for t, _, _ in sw if t > 0}) + [rows[-1]["t"] + 1]
    print("\nphases (the last frame before each switch, and the last frame):")
    phase_rows = []
    for e in edges:
        before = [r for r in rows if r["t"] < e - 1e-9]
        if before:
            phase_rows.append(before[-1])
    for r in phase_rows:
        print(f"  t = {r['t']:.3f} s: bed top (all 90%) "
              f"{1e3 * max(r[n]['z90'] for n in names):.1f} mm, {names[mag]} mean z "
              f"{1e3 * r[names[mag]]['mean_z']:.1f} mm, non-magnetic left the bed {r['left']:.3f}, "
              f"{names[mag]} contacts {r['contacts']} with |cos| {r['cos']:.3f}")

    checks = []
    gz = [(t, v) for t, p, v in sw if p == "gravity_z"]
    zero_g = any(v == 0.0 for _, v in gz)
    nm = names[other[0]]
    last = rows[-1]
    if zero_g:
        t0 = min(t for t, v in gz if v == 0.0)
        pre = [r for r in rows if r["t"] < t0 - 1e-9][-1]
        checks.append(("the susceptible beads end lower than before the switch (packed at the "
                       "bottom)", last[names[mag]]["mean_z"] < pre[names[mag]]["mean_z"],
                       f"mean z {1e3 * pre[names[mag]]['mean_z']:.1f} -> "
                       f"{1e3 * last[names[mag]]['mean_z']:.1f} mm"))
        checks.append(("most non-magnetic beads left the bed (some stay trapped)",
                       last["left"] > 0.5, f"{last['left']:.3f} above the bed top"))
    else:
        tops = [max(r[n]["z90"] for n in names) for r in phase_rows]
        for k in range(1, len(phase_rows)):
            t = phase_rows[k - 1]["t"]
            g_after = [v for tt, v in gz if tt > t - 1e-9 and tt <= phase_rows[k]["t"]]
            if g_after:
                checks.append((f"the bed top rises when gravity drops to {g_after[-1]} m/s^2",
                               tops[k] > tops[k - 1],
                               f"{1e3 * tops[k - 1]:.1f} -> {1e3 * tops[k]:.1f} mm"))
        ff = [t for t, p, v in sw if p == "field_factor" and v > 0]
        if ff:
            on = [r for r in rows if r["t"] >= ff[0]]
            checks.append(("the susceptible beads' contacts align with the field once it is on",
                           on and np.nanmean([r["cos"] for r in on[len(on) // 2:]]) > 0.6,
                           f"mean |cos| {np.nanmean([r['cos'] for r in on[len(on) // 2:]]):.3f} "
                           f"over the second half with the field (0.5 isotropic)"))
        checks.append(("the non-magnetic beads end higher than the susceptible ones, or at the "
                       "walls", last[nm]["mean_z"] > last[names[mag]]["mean_z"] or
                       last[nm]["wall"] > last[names[mag]]["wall"],
                       f"mean z {1e3 * last[nm]['mean_z']:.1f} against "
                       f"{1e3 * last[names[mag]]['mean_z']:.1f} mm; at the walls "
                       f"{last[nm]['wall']:.3f} against {last[names[mag]]['wall']:.3f}"))
    print("\nthe thesis' observations:")
    ok = True
    for what, passed, numbers in checks:
        print(f"  {'yes' if passed else 'NO '}  {what}: {numbers}")
        ok = ok and bool(passed)
    if a.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        t = [r["t"] for r in rows]
        fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
        for n in names:
            ax[0].plot(t, [1e3 * r[n]["z90"] for r in rows], label=f"{n} 90 %")
            ax[0].plot(t, [1e3 * r[n]["mean_z"] for r in rows], "--", label=f"{n} mean")
        ax[0].set_ylabel("height [mm]")
        ax[0].legend(fontsize=8)
        ax[1].plot(t, [r["cos"] for r in rows], label=f"{names[mag]} contacts |cos| to z")
        ax[1].plot(t, [r["left"] for r in rows], label="non-magnetic above the bed top")
        ax[1].set_xlabel("t [s]")
        ax[1].legend(fontsize=8)
        for tt, p, v in sw:
            for x in ax:
                x.axvline(tt, color="grey", lw=0.5)
        fig.tight_layout()
        fig.savefig(a.plot, dpi=120)
        print(f"wrote {a.plot}")
    if a.snapshots:
        draw_snapshots(a, case, names, dt)
    sys.exit(0 if ok else 1)


def draw_snapshots(a, case, names, dt):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    files = frames(a.out)
    steps = np.array([int(re.search(r"frame_(\d+)\.h5", p).group(1)) for p in files])
    times = a.at or [steps[-1] * dt]
    Lx, _, Lz = case["domain"]["size"]
    fig, axes = plt.subplots(1, len(times), figsize=(1.9 * len(times) + 0.5, 4.2), sharey=True)
    axes = np.atleast_1d(axes)
    colours = ["#e0b000", "#303030", "tab:blue", "tab:red"]
    for ax, t in zip(axes, times):
        k = int(np.argmin(np.abs(steps * dt - t)))
        f = read_frame(files[k])
        for ty, name in enumerate(names):
            sel = f["type"] == ty
            ax.scatter(100 * f["position"][sel, 0], 100 * f["position"][sel, 2], s=1.5,
                       c=colours[ty % len(colours)], label=name, linewidths=0)
        ax.set_xlim(0, 100 * Lx), ax.set_ylim(0, 100 * Lz)
        ax.set_aspect("equal")
        ax.set_title(f"{steps[k] * dt:.2f} s", fontsize=8)
        ax.set_xlabel("x [cm]", fontsize=8)
    axes[0].set_ylabel("z [cm]")
    axes[-1].legend(fontsize=7, markerscale=4, loc="upper right")
    fig.tight_layout()
    fig.savefig(a.snapshots, dpi=120)
    print(f"wrote {a.snapshots}")


if __name__ == "__main__":
    main()
