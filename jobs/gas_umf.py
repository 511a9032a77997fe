#!/usr/bin/python3
"""Minimum fluidization velocity of a gas bed from an inlet ramp (issue 19, item 4).

A case whose inlet velocity rises slowly through U_mf (a `linear-two-point` inlet_factor event,
cases/gas/umf-ramp-reduced.toml) records the bed pressure drop in fluid_diagnostics.csv and the
bed height in diagnostics.csv. On the packed branch the pressure drop grows with U; it reaches
the bed's weight per area W = N m_p g / A at U_mf (the pressure-drop definition, as the thesis'
and Wen & Yu's), after which the bed expands. This prints, per sample, the superficial velocity
U(t) from the case's timeline, dp / W and the bed height, then

- U_mf: the first U where dp / W reaches 1 (linear interpolation between samples);
- the onset of expansion: the first U where the bed height exceeds its value at the start of
  the ramp by more than --rise (default 1 %).

    jobs/gas_umf.py OUT --case CASE.toml [--from 0.1] [--rise 0.01] [--plot umf.png]

--from: the time the ramp starts (the bed settled before it). Buoyancy is left out of W (air
against glass: 4e-4 of it).
"""
import argparse
import csv
import math
import os
import tomllib


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def inlet_factor(events, t):
    """The timeline's inlet_factor at t (docs/case-reference.md, "Semantics"): of the events
    that have started, the one with the largest min(t, end) wins, ties to the later in the file;
    its value at min(t, end). Types constant, linear and linear-two-point."""
    best, value = None, 1.0
    for k, e in enumerate(events):
        if e["start"] > t:
            continue
        s = min(t, e["end"])
        if best is not None and s < best:
            continue
        tau, p = s - e["start"], e["parameters"]
        if e["type"] == "constant":
            v = p[0]
        elif e["type"] == "linear":
            v = p[0] + p[1] * tau
        elif e["type"] == "linear-two-point":
            v = p[0] + (p[1] - p[0]) * tau / (e["end"] - e["start"])
        else:
            raise SystemExit(f"timeline type {e['type']!r} is not supported by this script")
        best, value = s, v
    return value


def bed_weight(case):
    """N m_p g / A of the case's particles over the column's cross-section [Pa]."""
    d = case["particles"][0]["diameter"]
    rho = case["particles"][0]["density"]
    n = sum(p["count"] for p in case["placement"])
    g = math.sqrt(sum(x * x for x in case["run"]["gravity"]))
    lx, ly = case["domain"]["size"][:2]
    return n * rho * math.pi / 6 * d ** 3 * g / (lx * ly)


def crossing(xs, ys, level):
    """The first x where y reaches `level` (linear between samples), or None."""
    for k in range(1, len(xs)):
        if ys[k - 1] < level <= ys[k]:
            return xs[k - 1] + (level - ys[k - 1]) * (xs[k] - xs[k - 1]) / (ys[k] - ys[k - 1])
    return None


def analyse(fluid, parts, case, t_from, rise):
    events = [e for e in case.get("timeline", []) if e["parameter"] == "inlet_factor"
              and e.get("active", True)]
    u0 = case["fluid"]["inlet"]["velocity"]
    W = bed_weight(case)
    height = {round(float(r["time_s"]), 6): float(r["bed_height_m"]) for r in parts}
    t, u, ratio, h = [], [], [], []
    for r in fluid:
        ti = float(r["time"])
        if ti < t_from:
            continue
        t.append(ti)
        u.append(u0 * inlet_factor(events, ti))
        ratio.append(float(r["pressure_drop"]) / W)
        h.append(height.get(round(ti, 6), float("nan")))
    umf = crossing(u, ratio, 1.0)
    hs = [x for x in h if not math.isnan(x)]
    onset = None
    if hs:
        rel = [(x / hs[0] - 1) if not math.isnan(x) else -1 for x in h]
        onset = crossing(u, rel, rise)
    return {"W": W, "t": t, "u": u, "ratio": ratio, "h": h, "umf": umf, "onset": onset}


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--case", required=True)
    ap.add_argument("--from", dest="t_from", type=float, default=0.0)
    ap.add_argument("--rise", type=float, default=0.01)
    ap.add_argument("--plot")
    a = ap.parse_args()
    with open(a.case, "rb") as f:
        case = tomllib.load(f)
    res = analyse(read_rows(os.path.join(a.out, "fluid_diagnostics.csv")),
                  read_rows(os.path.join(a.out, "diagnostics.csv")), case, a.t_from, a.rise)
    print(f"bed weight per area W = {res['W']:.1f} Pa")
    print(f"{'t [s]':>8} {'U [m/s]':>8} {'dp/W':>7} {'H [cm]':>7}")
    for ti, ui, ri, hi in zip(res["t"], res["u"], res["ratio"], res["h"]):
        print(f"{ti:8.3f} {ui:8.4f} {ri:7.4f} {hi * 100:7.3f}")
    fmt = lambda v: "not reached" if v is None else f"{v:.4f} m/s"
    print(f"U_mf (dp = W): {fmt(res['umf'])}")
    print(f"expansion onset (height +{a.rise * 100:g} %): {fmt(res['onset'])}")
    if a.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(6, 3.6))
        ax.plot(res["u"], res["ratio"], ".-", ms=3, label="pressure drop / bed weight")
        ax.axhline(1.0, color="k", ls="--", lw=1)
        if res["umf"]:
            ax.axvline(res["umf"], color="r", ls=":", label=f"U_mf = {res['umf']:.3f} m/s")
        ax2 = ax.twinx()
        ax2.plot(res["u"], [x * 100 for x in res["h"]], "g.-", ms=3, label="bed height")
        ax2.set_ylabel("bed height [cm]", color="g")
        ax.set_xlabel("superficial velocity U [m/s]"), ax.set_ylabel("dp / W [-]")
        ax.legend(fontsize=8, loc="lower right"), ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(a.plot, dpi=110)


if __name__ == "__main__":
    main()
