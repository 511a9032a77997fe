#!/usr/bin/python3
"""Bubble-size statistics from a run's bubbles.csv (issue 19, item 2; thesis Table 5.10).

The histogram of the bubbles' equivalent diameters (2-D view by default, as the thesis' camera;
--view 3d for the 3-D components) over the samples after --skip, the Gaussian fit
    y = a exp(-((x - mu) / sigma)^2 / 2)          (thesis Eq. 5.3.1, x in cm)
to the bin counts (least squares, Gauss-Newton from the moments) with its R^2, and the
D'Agostino-Pearson K^2 normality test of the diameters (P = exp(-K^2 / 2), K^2 chi-squared
with 2 degrees of freedom; the thesis does not name its test).

    jobs/bubble_stats.py OUT [--view 2d|3d] [--skip 1.0] [--bin 0.5] [--plot hist.png] [--json F]
                         [--min-d 1.0] [--case CASE.toml [--umf U_MF]]

--min-d leaves out bubbles smaller than that d_eq [cm] (voids of a cell or two, which a camera
would not count as bubbles). The rise velocity is given twice: the mean of the sample-to-sample
differences of the centroids (mean_rise), and the mean over tracks of three samples or more of
the least-squares slope of the centroid height over time (track_rise).

With --case, also the correlations at the bubbles' mean height h above the plate:
  Darton, La Nauze, Davidson & Harrison (1977): d_b = 0.54 (U - U_mf)^0.4 (h + 4 sqrt(A0))^0.8
      / g^0.2 (SI; A0 the plate area per hole),
  Davidson & Harrison (1963): u_b = U - U_mf + 0.711 sqrt(g d_b), for the measured mean d_b,
with U_mf from --umf, or that of the case's drag law at the packed voidage --eps-mf (0.42 by
default; jobs/validate.py's minimum_fluidization); Wen & Yu's (1966) is printed for context.
"""
import argparse
import csv
import json
import math
import os

import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from validate import minimum_fluidization, wen_yu_umf  # noqa: E402  (the project's U_mf)


def read_bubbles(out, view, skip, min_d=0.0):
    """The d_eq [m], heights z [m] and valid rise velocities [m/s] of the view's bubbles after
    `skip` [s] with d_eq >= min_d [m], and their tracks {track: [(t, z), ...]}."""
    d, z, rise, tracks = [], [], [], {}
    with open(os.path.join(out, "bubbles.csv"), newline="") as f:
        for row in csv.DictReader(f):
            if row["view"] != view or float(row["time"]) < skip or float(row["d_eq"]) < min_d:
                continue
            d.append(float(row["d_eq"]))
            z.append(float(row["z"]))
            if row["rise_velocity"] != "nan":
                rise.append(float(row["rise_velocity"]))
            tracks.setdefault(row["track"], []).append((float(row["time"]), float(row["z"])))
    return np.array(d), np.array(z), np.array(rise), tracks


def track_rise(tracks, min_samples=3):
    """Per track of at least min_samples samples, the least-squares slope of its centroid height
    over time [m/s] (less noisy than the sample-to-sample differences, which include the stall
    of an erupting bubble's lower part): the slopes."""
    out = []
    for pts in tracks.values():
        if len(pts) >= min_samples:
            t, zz = np.array(pts).T
            out.append(float(np.polyfit(t - t.mean(), zz, 1)[0]))
    return np.array(out)


def gaussian_fit(x, y):
    """a, mu, sigma, R^2 of y = a exp(-((x - mu)/sigma)^2 / 2) by Gauss-Newton on the residuals,
    started from the moments of the histogram."""
    w = np.maximum(y, 0)
    mu = float(np.sum(w * x) / np.sum(w))
    sigma = float(math.sqrt(max(np.sum(w * (x - mu) ** 2) / np.sum(w), 1e-12)))
    p = np.array([float(np.max(y)), mu, sigma])

    def sse(q):
        return float(np.sum((y - q[0] * np.exp(-0.5 * ((x - q[1]) / q[2]) ** 2)) ** 2))

    for _ in range(200):  # Gauss-Newton with step halving: the residual never grows
        a, m, s = p
        z = (x - m) / s
        g = np.exp(-0.5 * z * z)
        r = y - a * g
        J = np.column_stack([g, a * g * z / s, a * g * z * z / s])
        step, *_ = np.linalg.lstsq(J, r, rcond=None)
        lam, old = 1.0, sse(p)
        while lam > 1e-9:
            q = p + lam * step
            q[2] = abs(q[2])
            if q[2] > 0 and sse(q) <= old:
                break
            lam *= 0.5
        if lam <= 1e-9:
            break
        p = q
        if np.max(np.abs(lam * step) / np.maximum(np.abs(p), 1e-30)) < 1e-12:
            break
    a, m, s = p
    span = x.max() - x.min() + (x[1] - x[0] if len(x) > 1 else 1.0)
    if not (x.min() - span <= m <= x.max() + span and 0 < s <= 2 * span):
        return math.nan, math.nan, math.nan, math.nan  # no Gaussian in these counts
    fit = a * np.exp(-0.5 * ((x - m) / s) ** 2)
    ss_res, ss_tot = np.sum((y - fit) ** 2), np.sum((y - np.mean(y)) ** 2)
    return float(a), float(m), float(s), float(1 - ss_res / ss_tot) if ss_tot > 0 else math.nan


def normality_p(x):
    """D'Agostino-Pearson K^2 test (D'Agostino, Belanger & D'Agostino 1990): the skewness and
    kurtosis z-scores (the latter by Anscombe & Glynn 1983), P = exp(-K^2 / 2). Needs n >= 8."""
    x = np.asarray(x, float)
    n = len(x)
    if n < 8:
        return math.nan
    d = x - x.mean()
    m2, m3, m4 = np.mean(d ** 2), np.mean(d ** 3), np.mean(d ** 4)
    b1, b2 = m3 / m2 ** 1.5, m4 / m2 ** 2
    y = b1 * math.sqrt((n + 1) * (n + 3) / (6.0 * (n - 2)))
    beta2 = 3.0 * (n * n + 27 * n - 70) * (n + 1) * (n + 3) / (
        (n - 2.0) * (n + 5) * (n + 7) * (n + 9))
    w2 = -1 + math.sqrt(2 * (beta2 - 1))
    delta = 1 / math.sqrt(0.5 * math.log(w2))
    alpha = math.sqrt(2.0 / (w2 - 1))
    z1 = delta * math.asinh(y / alpha)
    e = 3.0 * (n - 1) / (n + 1)
    var = 24.0 * n * (n - 2) * (n - 3) / ((n + 1) ** 2 * (n + 3) * (n + 5))
    xk = (b2 - e) / math.sqrt(var)
    sb1 = 6.0 * (n * n - 5 * n + 2) / ((n + 7) * (n + 9)) * math.sqrt(
        6.0 * (n + 3) * (n + 5) / (n * (n - 2) * (n - 3)))
    A = 6 + 8 / sb1 * (2 / sb1 + math.sqrt(1 + 4 / sb1 ** 2))
    den = 1 + xk * math.sqrt(2 / (A - 4))
    t2 = math.copysign(abs((1 - 2 / A) / den) ** (1 / 3), den) if den != 0 else math.nan
    z2 = ((1 - 2 / (9 * A)) - t2) / math.sqrt(2 / (9 * A))
    return math.exp(-0.5 * (z1 * z1 + z2 * z2))


def darton_diameter(u, umf, h, a0, g=9.81):
    """Bubble diameter at height h above the plate, Darton et al. (1977) [m]."""
    return 0.54 * max(u - umf, 0.0) ** 0.4 * (h + 4 * math.sqrt(a0)) ** 0.8 / g ** 0.2


def davidson_rise(u, umf, db, g=9.81):
    """Bubble rise velocity in a bed, Davidson & Harrison (1963) [m/s]."""
    return u - umf + 0.711 * math.sqrt(g * db)


def case_inputs(path):
    """U, the plate area per hole, and the particle/fluid data of a case file."""
    import tomllib
    with open(path, "rb") as f:
        c = tomllib.load(f)
    inlet = c["fluid"]["inlet"]
    size = c["domain"]["size"]
    area = size[0] * size[1]
    holes = inlet.get("holes")
    if holes:
        a0 = area / (holes[0] * holes[1])
    elif "open_area" in inlet:
        a0 = math.pi / 4 * inlet["hole_diameter"] ** 2 / inlet["open_area"]
    else:
        a0 = area  # a porous plate: Darton's 4 sqrt(A0) term is then only a length scale
    p = c["particles"][0]
    return {"u": inlet["velocity"], "a0": a0, "d": p["diameter"], "rho_p": p["density"],
            "rho_f": c["fluid"]["density"], "mu": c["fluid"]["viscosity"],
            "law": c.get("coupling", {}).get("drag", "di-felice")}


def analyse(out, view="2d", skip=0.0, bin_cm=0.5, case=None, umf=None, eps_mf=0.42, min_d=0.0):
    d, z, rise, tracks = read_bubbles(out, view, skip, min_d)
    slopes = track_rise(tracks)
    if len(d) < 3:
        raise SystemExit(f"bubble_stats: {len(d)} bubbles in view {view} after {skip} s: too few")
    dcm = 100 * d
    edges = np.arange(0, dcm.max() + bin_cm, bin_cm)
    counts, edges = np.histogram(dcm, bins=edges)
    centres = 0.5 * (edges[1:] + edges[:-1])
    a, mu, sigma, r2 = gaussian_fit(centres, counts.astype(float))
    res = {"view": view, "bubbles": int(len(d)), "mean_cm": float(dcm.mean()),
           "std_cm": float(dcm.std()), "fit_a": a, "fit_mu_cm": mu, "fit_sigma_cm": sigma,
           "fit_r2": r2, "normality_p": normality_p(dcm),
           "mean_rise_m_s": float(rise.mean()) if len(rise) else math.nan,
           "tracks_fitted": int(len(slopes)),
           "track_rise_m_s": float(slopes.mean()) if len(slopes) else math.nan}
    if case:
        ci = case_inputs(case)
        props = (ci["d"], ci["rho_p"], ci["rho_f"], ci["mu"])
        u_mf = umf if umf else minimum_fluidization(ci["law"], eps_mf, *props)
        h = float(z.mean())
        res.update({"u_m_s": ci["u"], "umf_m_s": u_mf, "umf_wen_yu_m_s": wen_yu_umf(*props),
                    "mean_height_m": h,
                    "darton_d_cm": 100 * darton_diameter(ci["u"], u_mf, h, ci["a0"]),
                    "davidson_rise_m_s": davidson_rise(ci["u"], u_mf, float(d.mean()))})
    return res, (centres, counts, edges)



def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", help="the run's output folder (holds bubbles.csv)")
    ap.add_argument("--view", choices=["2d", "3d"], default="2d")
    ap.add_argument("--skip", type=float, default=0.0, help="drop samples before this time [s]")
    ap.add_argument("--bin", type=float, default=0.5, help="histogram bin width [cm]")
    ap.add_argument("--json", help="write the results to this file")
    ap.add_argument("--plot", help="write the histogram and its fit to this PNG")
    ap.add_argument("--case", help="the case file: adds the Darton and Davidson-Harrison values")
    ap.add_argument("--umf", type=float, help="minimum fluidization velocity [m/s] (default: "
                    "the case's drag law at --eps-mf)")
    ap.add_argument("--eps-mf", type=float, default=0.42, help="packed voidage for the law's U_mf")
    ap.add_argument("--min-d", type=float, default=0.0,
                    help="leave out bubbles of d_eq below this [cm] (e.g. voids of a cell or two)")
    a = ap.parse_args()
    res, (centres, counts, edges) = analyse(a.out, a.view, a.skip, a.bin, a.case, a.umf,
                                            a.eps_mf, a.min_d / 100)
    for k, v in res.items():
        print(f"{k} = {v}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)
    if a.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.bar(centres, counts, width=edges[1] - edges[0], alpha=0.6, label="bubbles")
        x = np.linspace(edges[0], edges[-1], 200)
        ax.plot(x, res["fit_a"] * np.exp(-0.5 * ((x - res["fit_mu_cm"]) / res["fit_sigma_cm"]) ** 2),
                "k-", label=f"Gaussian, mu {res['fit_mu_cm']:.2f} cm, sigma "
                f"{res['fit_sigma_cm']:.2f} cm, R2 {res['fit_r2']:.3f}")
        ax.set_xlabel("equivalent diameter [cm]"), ax.set_ylabel("frequency"), ax.legend()
        fig.tight_layout()
        fig.savefig(a.plot, dpi=120)


if __name__ == "__main__":
    main()
