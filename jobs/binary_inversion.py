#!/usr/bin/python3
"""Layer inversion of a binary liquid bed under a magnetophoretic pull (issue 18, item 6):
a scan of the body force on the susceptible species against the bulk-density criterion.

  binary_inversion.py --out DIR [--px build/px-hpc]
                      [--case cases/verification/binary-inversion.toml]
                      [--factors 0 0.5 0.8 1 1.25 1.6 2] [--jobs 2] [--ranks 1]
                      [--end-time 20] [--window 8] [--analyse] [--plot PNG] [--set KEY=VALUE ...]

The case (two particle types, the second susceptible, a `"force"` source) runs once per
factor f with (B.grad)B = -f K* along z (down), K* the criterion's inversion value; --analyse
reads the runs already in DIR instead of running them.

Criterion: the bulk-density explanation of layer inversion (Moritomi, Iwase & Chiba 1982,
Chem. Eng. Sci. 37: 1751): a species sinks below the other when its own homogeneous bed at the
superficial velocity U is the denser one, i.e. supports the larger pressure gradient
(1 - eps_s) (rho_s - rho) g = (rho_bulk,s - rho) g, eps_s the
voidage at which the case's drag law carries the species' weight at U (jobs/validate.py's
homogeneous_voidage, the reference of validation 6b). A body force f_m per particle volume on
the susceptible species, f_m = chi_eff K / mu0, adds to its weight in both places: its bed is
denser (eps_s lower) and weighs more. K* is the K at which the two gradients are equal.

Measured per run, from profiles.csv (number fraction per cell layer, every diagnostics row):
the mean height of each species (count-weighted layer centres) over the last --window seconds,
and the segregation s = (z_susceptible - z_other) / (z_susceptible + z_other) * 2, positive
when the susceptible species is on top. The measured inversion is the K where s crosses zero
(linear interpolation between the neighbouring factors); its error against K* is printed with
each run's loop time. Exit 1 if the runs at f <= 0.5 are not on top with s > 0, the runs at
f >= 2 not below with s < 0, or the zero crossing is not bracketed.
"""
import argparse
import concurrent.futures as cf
import csv
import os
import sys
import tomllib

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from validate import (G, MU0, apply_sets, bisect, effective_susceptibility,  # noqa: E402
                      homogeneous_voidage, run_case)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def species(case):
    """(name, d, rho_p, chi_eff) per type: the diameter, or the mean of a uniform size
    distribution; one density and one susceptibility per type."""
    out = []
    for p in case["particles"]:
        if "diameter" in p:
            d = p["diameter"]
        elif p.get("size_distribution") == "uniform":
            d = 0.5 * (p["d_min"] + p["d_max"])
        else:
            raise SystemExit(f"particles '{p['name']}': the criterion needs a diameter or a "
                             "uniform size distribution")
        out.append((p["name"], d, p["density"],
                    effective_susceptibility(p.get("susceptibility", 0.0))))
    return out


def supported_gradient(law, U, d, rho_p, rho, mu, fm):
    """eps and (1 - eps) ((rho_p - rho) g + fm) of the species' homogeneous bed at U, with the
    body force fm [N/m^3 of solid] added to its weight."""
    e = homogeneous_voidage(law, U, d, rho_p + fm / G, rho, mu)
    return e, (1 - e) * ((rho_p - rho) * G + fm)


def criterion(case):
    """K* [T^2/m] and the numbers behind it."""
    law = case.get("coupling", {}).get("drag", "di-felice")
    rho, mu = case["fluid"]["density"], case["fluid"]["viscosity"]
    U = case["fluid"]["inlet"]["velocity"]
    sp = species(case)
    mag = [s for s in sp if s[3] > 0]
    other = [s for s in sp if s[3] == 0]
    if len(sp) != 2 or len(mag) != 1:
        raise SystemExit("the case needs two particle types, exactly one of them susceptible")
    m, o = mag[0], other[0]
    eo, go = supported_gradient(law, U, o[1], o[2], rho, mu, 0.0)
    em, gm = supported_gradient(law, U, m[1], m[2], rho, mu, 0.0)
    if gm >= go:
        raise SystemExit(f"the {m[0]} bed is the denser one without a pull ({gm:.1f} against "
                         f"{go:.1f} Pa/m): it is below already, and a pull down inverts nothing")
    # the gradient the susceptible bed supports grows with the pull on it
    fm = bisect(lambda f: supported_gradient(law, U, m[1], m[2], rho, mu, f)[1] - go,
                0.0, 100.0 * (o[2] - rho) * G)
    e_at = supported_gradient(law, U, m[1], m[2], rho, mu, fm)[0]
    return {"K": fm * MU0 / m[3], "fm": fm, "U": U, "law": law, "mag": m, "other": o,
            "eps_other": eo, "grad_other": go, "eps_mag": em, "grad_mag": gm, "eps_mag_at_K": e_at,
            "bulk_other": eo * rho + (1 - eo) * o[2], "bulk_mag": em * rho + (1 - em) * m[2]}


def layer_sums(path, ntypes):
    """Per diagnostics time: (sum of count x layer height, count) of each type, from the
    number fractions of profiles.csv."""
    rows = {}
    with open(path) as f:
        for r in csv.DictReader(f):
            acc = rows.setdefault(float(r["time"]), [[0.0] * ntypes, [0.0] * ntypes])
            n, z = float(r["count_total"]), float(r["z_centre"])
            for k in range(ntypes):
                c = n * float(r[f"fraction_type{k}"])
                acc[0][k] += c * z
                acc[1][k] += c
    return rows


def mean_heights(path, t_from, ntypes):
    """Mean height of each type over the rows with time >= t_from, and the rows' count."""
    rows = {t: v for t, v in layer_sums(path, ntypes).items() if t >= t_from}
    sums = [sum(v[0][k] for v in rows.values()) for k in range(ntypes)]
    counts = [sum(v[1][k] for v in rows.values()) for k in range(ntypes)]
    return [s / c if c > 0 else float("nan") for s, c in zip(sums, counts)], len(rows)


def history(path, ntypes, mag):
    """(time, segregation) per diagnostics row."""
    out = []
    for t, (sums, counts) in sorted(layer_sums(path, ntypes).items()):
        zs = [s / c for s, c in zip(sums, counts)]
        zo = zs[1 - mag]
        out.append((t, 2 * (zs[mag] - zo) / (zs[mag] + zo)))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--px", default=os.path.join(ROOT, "build", "px-hpc"))
    ap.add_argument("--case", default=os.path.join(ROOT, "cases", "verification",
                                                   "binary-inversion.toml"))
    ap.add_argument("--factors", type=float, nargs="+", default=[0, 0.5, 0.8, 1, 1.25, 1.6, 2])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--ranks", type=int, default=1)
    ap.add_argument("--end-time", type=float, default=None)
    ap.add_argument("--window", type=float, default=8.0, help="seconds at the end to average")
    ap.add_argument("--analyse", action="store_true", help="read the runs in --out, run nothing")
    ap.add_argument("--plot", default=None)
    ap.add_argument("--set", action="append", default=[],
                    help="extra --set KEY=VALUE (JSON value) for every run and the criterion")
    a = ap.parse_args()

    with open(a.case, "rb") as f:
        case = tomllib.load(f)
    apply_sets(case, a.set)  # the criterion sees the runs' overrides (an inlet velocity, a size)
    cr = criterion(case)
    m, o = cr["mag"], cr["other"]
    names = [p["name"] for p in case["particles"]]
    imag = names.index(m[0])
    print(f"criterion ({cr['law']}, U = {cr['U']} m/s): {o[0]} bed eps {cr['eps_other']:.4f}, "
          f"bulk {cr['bulk_other']:.1f} kg/m^3, supports {cr['grad_other']:.1f} Pa/m; {m[0]} bed "
          f"eps {cr['eps_mag']:.4f}, bulk {cr['bulk_mag']:.1f} kg/m^3, supports "
          f"{cr['grad_mag']:.1f} Pa/m")
    print(f"inversion at f_m = {cr['fm']:.1f} N/m^3 on the {m[0]} beads (chi_eff {m[3]:.4f}): "
          f"K* = {cr['K']:.4e} T^2/m ({m[0]} bed eps {cr['eps_mag_at_K']:.4f} there)")
    end = a.end_time if a.end_time is not None else case["run"]["end_time"]

    def out_of(f):
        return os.path.join(a.out, f"f{f:g}")

    def one(f):
        K = -f * cr["K"]
        sets = [f"magnetic.source.0.BgradB=[0.0,0.0,{K!r}]", f"run.end_time={end!r}"] + a.set
        return f, run_case(a.px, a.case, a.ranks, out_of(f), sets)

    if not a.analyse:
        os.makedirs(a.out, exist_ok=True)
        with cf.ThreadPoolExecutor(max_workers=a.jobs) as ex:
            for f, info in ex.map(one, a.factors):
                print(f"  ran f = {f:g}: {info['wall_s']:.0f} s wall", flush=True)

    rows = []
    for f in a.factors:
        p = os.path.join(out_of(f), "profiles.csv")
        if not os.path.exists(p):
            raise SystemExit(f"no {p}: run without --analyse first")
        zs, nrows = mean_heights(p, end - a.window, len(names))
        zm, zo = zs[imag], zs[1 - imag]
        s = 2 * (zm - zo) / (zm + zo)
        loop = float("nan")  # the loop time of the run's "done:" line
        log = os.path.join(out_of(f), "run.log")
        if os.path.exists(log):
            for line in open(log):
                if line.startswith("done:"):
                    w = line.split()
                    loop = float(w[w.index("in") + 1])
        rows.append((f, zm, zo, s, nrows, loop, history(p, len(names), imag)))

    print(f"\n| K / K* | (B.grad)B [T^2/m] | {m[0]} mean height [mm] | {o[0]} [mm] | "
          f"segregation s | rows averaged | loop [s] |")
    print("|---|---|---|---|---|---|---|")
    for f, zm, zo, s, n, w, _ in rows:
        print(f"| {f:g} | {0.0 - f * cr['K']:.3e} | {1e3 * zm:.2f} | {1e3 * zo:.2f} | {s:+.3f} "
              f"| {n} | {w:.0f} |")

    cross = None
    for (f0, _, _, s0, *_), (f1, _, _, s1, *_) in zip(rows, rows[1:]):
        if s0 > 0 >= s1:
            cross = f0 + (f1 - f0) * s0 / (s0 - s1)
            break
    ok = True
    for f, _, _, s, *_ in rows:
        if f <= 0.5 and not s > 0:
            print(f"FAIL f = {f:g}: the {m[0]} beads should stay on top (s = {s:+.3f})")
            ok = False
        if f >= 2 and not s < 0:
            print(f"FAIL f = {f:g}: the {m[0]} beads should sink below (s = {s:+.3f})")
            ok = False
    if cross is None:
        print("FAIL the sign change of s is not bracketed by the factors")
        ok = False
    else:
        print(f"\nmeasured inversion: K = {cross:.3f} K* = {cross * cr['K']:.3e} T^2/m "
              f"(error against the criterion {100 * (cross - 1):+.1f} %)")

    if a.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
        for f, _, _, s, _, _, h in rows:
            ax[0].plot([t for t, _ in h], [v for _, v in h], label=f"K = {f:g} K*")
        ax[0].axhline(0, color="k", lw=0.5)
        ax[0].axvspan(end - a.window, end, color="0.9")
        ax[0].set_xlabel("t [s]")
        ax[0].set_ylabel(f"segregation s ({m[0]} above {o[0]}: > 0)")
        ax[0].legend(fontsize=8)
        ax[1].plot([r[0] for r in rows], [r[3] for r in rows], "o-")
        ax[1].axhline(0, color="k", lw=0.5)
        ax[1].axvline(1, color="r", ls="--", label="criterion K*")
        if cross is not None:
            ax[1].axvline(cross, color="g", ls=":", label=f"measured {cross:.2f} K*")
        ax[1].set_xlabel("K / K*")
        ax[1].set_ylabel(f"s over the last {a.window:g} s")
        ax[1].legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(a.plot, dpi=110)
        print(f"plot: {a.plot}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
