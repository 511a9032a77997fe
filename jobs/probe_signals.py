#!/usr/bin/python3
"""Bubble rise velocity and pressure spectra from a run's probes.csv (issue 19, item 3).

Rise velocity (thesis Eq. 5.3.2, physics.md §11.7): the lag of the maximum of the
cross-covariance of a lower and an upper probe,
    c12(k) = 1/N sum_t (x1_t - mean x1)(x2_{t+k} - mean x2),  k > 0,
refined by a parabola through the peak and its two neighbours, and U_b = dz / lag. Spectra: the
one-sided power spectral density of each probe (Welch: Hann-windowed segments, half overlap), and
its dominant frequency.

    jobs/probe_signals.py OUT --pair p_8cm p_13cm [--case CASE.toml | --dz 0.05] [--skip 1.0]
                          [--plot probes.png]

The probe heights come from the case's [[output.probe]] (--case) or the spacing from --dz.
Prints one line per result; --json writes them as a JSON object.
"""
import argparse
import csv
import json
import math
import os
import sys

import numpy as np


def read_probes(path):
    with open(path, newline="") as f:
        r = csv.reader(f)
        head = next(r)
        rows = [row for row in r if len(row) == len(head)]
    data = np.array([[float(x) for x in row] for row in rows])
    return head, data


def cross_covariance(x1, x2, max_lag):
    """c12(k) for k = 0 .. max_lag (the thesis' biased estimator, 1/N)."""
    a, b = x1 - x1.mean(), x2 - x2.mean()
    n = len(a)
    return np.array([np.dot(a[: n - k], b[k:]) / n for k in range(max_lag + 1)])


def peak_lag(c, dt):
    """The lag of the largest c(k), k >= 1, refined by a parabola through k-1, k, k+1 [s]."""
    k = 1 + int(np.argmax(c[1:]))
    if k + 1 >= len(c):
        return k * dt, False
    y0, y1, y2 = c[k - 1], c[k], c[k + 1]
    den = y0 - 2 * y1 + y2
    shift = 0.5 * (y0 - y2) / den if den != 0 else 0.0
    return (k + shift) * dt, True


def spectrum(x, dt, segments=8):
    """Welch PSD of x [unit^2/Hz]: Hann windows of len(x) // (segments/2 + 1/2) samples."""
    n = len(x)
    m = max(8, int(2 * n / (segments + 1)))
    step = m // 2
    w = np.hanning(m)
    scale = 1.0 / (np.sum(w ** 2) / dt)
    acc, count = np.zeros(m // 2 + 1), 0
    for s in range(0, n - m + 1, step):
        seg = x[s: s + m] - np.mean(x[s: s + m])
        acc += np.abs(np.fft.rfft(seg * w)) ** 2
        count += 1
    psd = acc / max(count, 1) * scale
    psd[1:-1] *= 2  # one-sided
    return np.fft.rfftfreq(m, dt), psd


def probe_heights(case_path):
    import tomllib
    with open(case_path, "rb") as f:
        case = tomllib.load(f)
    return {p["name"]: float(p["position"][2]) for p in case.get("output", {}).get("probe", [])}


def analyse(out, pair, dz=None, case=None, skip=0.0, max_lag_s=0.5):
    head, data = read_probes(os.path.join(out, "probes.csv"))
    for name in pair:
        if name not in head:
            raise SystemExit(f"probe_signals: no probe '{name}' in probes.csv (has {head[2:]})")
    t = data[:, 1]
    keep = t >= skip
    t = t[keep]
    if len(t) < 16:
        raise SystemExit(f"probe_signals: {len(t)} samples after --skip {skip} s: too few")
    dts = np.diff(t)
    dt = float(np.median(dts))
    if np.max(np.abs(dts - dt)) > 1e-6 * dt:
        raise SystemExit("probe_signals: the samples are not evenly spaced (a restart with another "
                         "probe_every?)")
    x1 = data[keep, head.index(pair[0])]
    x2 = data[keep, head.index(pair[1])]
    if case:
        h = probe_heights(case)
        dz = h[pair[1]] - h[pair[0]]
    if dz is None:
        raise SystemExit("probe_signals: give --case or --dz for the probe spacing")
    if dz <= 0:
        raise SystemExit(f"probe_signals: the second probe must be the upper one (dz = {dz} m)")
    c = cross_covariance(x1, x2, min(len(t) // 2, max(2, int(round(max_lag_s / dt)))))
    lag, interior = peak_lag(c, dt)
    res = {"samples": int(len(t)), "dt_s": dt, "dz_m": dz, "lag_s": lag,
           "lag_resolution": dt / lag if lag > 0 else math.inf, "peak_interior": interior,
           "rise_velocity_m_s": dz / lag if lag > 0 else math.nan}
    for name, x in ((pair[0], x1), (pair[1], x2)):
        f, p = spectrum(x, dt)
        res[f"dominant_frequency_{name}_hz"] = float(f[1 + int(np.argmax(p[1:]))])
        res[f"std_{name}_pa"] = float(np.std(x))
    return res, (t, x1, x2, c, dt)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", help="the run's output folder (holds probes.csv)")
    ap.add_argument("--pair", nargs=2, required=True, metavar=("LOWER", "UPPER"))
    ap.add_argument("--case", help="the case file (probe heights from [[output.probe]])")
    ap.add_argument("--dz", type=float, help="probe spacing [m] (instead of --case)")
    ap.add_argument("--skip", type=float, default=0.0, help="drop samples before this time [s]")
    ap.add_argument("--max-lag", type=float, default=0.5, help="longest lag searched [s]")
    ap.add_argument("--json", help="write the results to this file")
    ap.add_argument("--plot", help="write signals, cross-covariance and spectra to this PNG")
    a = ap.parse_args()
    res, (t, x1, x2, c, dt) = analyse(a.out, a.pair, a.dz, a.case, a.skip, a.max_lag)
    for k, v in res.items():
        print(f"{k} = {v}")
    if not res["peak_interior"]:
        print("warning: the covariance peaks at the longest lag searched: raise --max-lag",
              file=sys.stderr)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)
    if a.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(3, 1, figsize=(7, 9))
        ax[0].plot(t, x1 - x1.mean(), label=a.pair[0])
        ax[0].plot(t, x2 - x2.mean(), label=a.pair[1])
        ax[0].set_xlabel("t [s]"), ax[0].set_ylabel("p - mean [Pa]"), ax[0].legend()
        ax[1].plot(np.arange(len(c)) * dt, c)
        ax[1].axvline(res["lag_s"], ls="--", c="k")
        ax[1].set_xlabel("lag [s]"), ax[1].set_ylabel("c12 [Pa^2]")
        for x, n in ((x1, a.pair[0]), (x2, a.pair[1])):
            f, p = spectrum(x, dt)
            ax[2].semilogy(f[1:], p[1:], label=n)
        ax[2].set_xlabel("f [Hz]"), ax[2].set_ylabel("PSD [Pa^2/Hz]"), ax[2].legend()
        fig.tight_layout()
        fig.savefig(a.plot, dpi=120)


if __name__ == "__main__":
    main()
