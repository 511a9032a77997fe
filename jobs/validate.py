#!/usr/bin/python3
"""Validation cases of issue 4 (docs/validation.md): run px-hpc on a case, compare its result
with the reference, and write one JSON record per case.

  validate.py run CASE [--np N] [--out DIR] [--exe PATH] [--set key=value ...] [--check]
  validate.py report RESULTS_DIR [--doc docs/validation.md]

CASE is one of the ids below. `run` prints the record and, with --check, exits 1 when an error
exceeds its tolerance (the CI tests call it that way). `report` turns the records of a results
folder into docs/validation.md with PNG plots next to it (matplotlib).

References are computed here from the published formulas (the drag law of the case, Wen & Yu
1966, Richardson & Zaki with Garside & Al-Dibouni's exponent), never taken from px-hpc.
"""
import argparse
import csv
import json
import math
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
G = 9.81


# ---- drag laws (physics.md §3.3; the same published formulas as src, written out again) -----
def beta_di_felice(eps, slip, d, rho, mu):
    """Di Felice (1994) with the Dallavalle C_D: F = beta (u - v) per particle [kg/s]."""
    re = rho * eps * slip * d / mu
    t = 1.5 - math.log10(max(re, 1e-30))
    chi = 3.7 - 0.65 * math.exp(-0.5 * t * t)
    s = 0.63 * math.sqrt(re) + 4.8
    return math.pi / 8 * mu * d * eps ** (1 - chi) * s * s


def beta_ergun_wen_yu(eps, slip, d, rho, mu):
    re = rho * eps * slip * d / mu
    if eps <= 0.8:
        return math.pi * mu * d / eps * (25 * (1 - eps) + 1.75 / 6 * re)
    cdre = 24 * (1 + 0.15 * re ** 0.687) if re < 1000 else 0.44 * re
    return math.pi / 8 * mu * d * eps ** -2.65 * cdre


LAWS = {"di-felice": beta_di_felice, "ergun-wen-yu": beta_ergun_wen_yu}


def bisect(f, lo, hi, n=200):
    """Root of an increasing f on [lo, hi]."""
    for _ in range(n):
        m = 0.5 * (lo + hi)
        if f(m) > 0:
            hi = m
        else:
            lo = m
    return 0.5 * (lo + hi)


def terminal_velocity(law, d, rho_p, rho, mu, eps=1.0):
    """Slip at which the drag balances the buoyant weight, eps (rho_p - rho) V g (model A)."""
    V = math.pi / 6 * d ** 3
    w = eps * (rho_p - rho) * V * G
    return bisect(lambda v: LAWS[law](eps, v, d, rho, mu) * v - w, 0.0, 10.0)


def homogeneous_voidage(law, U, d, rho_p, rho, mu):
    """eps of a homogeneous bed at superficial velocity U: beta(eps, U/eps) U/eps = eps (rho_p -
    rho) V g (model A), for eps in (0.3, 1)."""
    V = math.pi / 6 * d ** 3
    # the drag at fixed U falls as eps rises: f(eps) = weight - drag is increasing
    return bisect(lambda e: e * (rho_p - rho) * V * G - LAWS[law](e, U / e, d, rho, mu) * U / e,
                  0.3, 1.0)


def minimum_fluidization(law, eps0, d, rho_p, rho, mu):
    """U_mf of the law at the packed voidage eps0."""
    V = math.pi / 6 * d ** 3
    w = eps0 * (rho_p - rho) * V * G
    return bisect(lambda U: LAWS[law](eps0, U / eps0, d, rho, mu) * U / eps0 - w, 0.0, 1.0)


def wen_yu_umf(d, rho_p, rho, mu):
    """Wen & Yu (1966): Re_mf = sqrt(33.7^2 + 0.0408 Ar) - 33.7."""
    ar = rho * (rho_p - rho) * G * d ** 3 / mu ** 2
    return (math.sqrt(33.7 ** 2 + 0.0408 * ar) - 33.7) * mu / (rho * d)


# ---- running ----------------------------------------------------------------------------------
def read_csv(path):
    with open(path) as f:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]


def run_case(exe, case, np_, out, sets, mpiexec="mpiexec"):
    os.makedirs(out, exist_ok=True)
    cmd = ([] if np_ == 1 else [mpiexec, "-n", str(np_)]) + [exe, case, "--output", out]
    for s in sets:
        cmd += ["--set", s]
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_rmaps_base_oversubscribe="1")
    t0 = time.time()
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    wall = time.time() - t0
    with open(os.path.join(out, "run.log"), "w") as f:
        f.write(p.stdout)
    if p.returncode != 0:
        sys.stdout.write(p.stdout[-4000:])
        raise SystemExit(f"FAIL px-hpc exited with {p.returncode}: {' '.join(cmd)}")
    info = {"wall_s": wall, "ranks": np_}
    for line in p.stdout.splitlines():
        if line.startswith("done:"):
            # "done: N particle steps and M fluid steps of P particles in T s: R particle-steps/s"
            w = line.split()
            info["steps"] = int(w[1])
            info["particles"] = int(w[w.index("of") + 1])
            info["loop_s"] = float(w[w.index("in") + 1])
            info["particle_steps"] = info["steps"] * info["particles"]
        if line.startswith("cost split"):
            info["cost_split"] = line
    return info


def case_params(path):
    import tomllib  # Python 3.11 (Debian 12)
    with open(path, "rb") as f:
        return tomllib.load(f)


def metric(name, ours, ref, tol, unit="", note=""):
    err = 100.0 * (ours - ref) / ref
    return {"name": name, "ours": ours, "reference": ref, "error_pct": err, "tolerance_pct": tol,
            "unit": unit, "note": note, "pass": abs(err) <= tol}


def material(c):
    """Particle diameter and density, fluid density and viscosity, and drag law of a case."""
    p = c["particles"][0]
    return (p["diameter"], p["density"], c["fluid"]["density"], c["fluid"]["viscosity"],
            c.get("coupling", {}).get("drag", "di-felice"))


def core_voidage(vl, height, t1, t2):
    """Time mean over [t1, t2] of the fluid voidage of the layers in the middle half of a bed of
    the given height (away from the bottom wall and the diffuse surface): (eps, layers)."""
    zs = [k for k in vl[0] if k.startswith("z")]
    core = [k for k in zs if 0.25 * height <= float(k[1:]) <= 0.75 * height]
    rows = [r for r in vl if t1 <= r["time"] <= t2]
    return sum(r[k] for r in rows for k in core) / (len(rows) * len(core)), len(core)


def eval_settling(c, out):
    """6a: mean speed over the last 30 % of the run against the law's terminal velocity."""
    d, rho_p, rho, mu, law = material(c)
    m = rho_p * math.pi / 6 * d ** 3
    rows = read_csv(os.path.join(out, "diagnostics.csv"))
    t_end = rows[-1]["time_s"]
    tail = [r for r in rows if r["time_s"] >= 0.7 * t_end]
    v = sum(math.sqrt(2 * r["ke_trans_J"] / m) for r in tail) / len(tail)
    vt = terminal_velocity(law, d, rho_p, rho, mu)
    series = {"t": [r["time_s"] for r in rows],
              "v": [math.sqrt(2 * r["ke_trans_J"] / m) for r in rows], "v_ref": vt}
    # 2 %: the self-induced slip of two-way coupling on cells of 5 d (the sphere's wake moves
    # the fluid of its cell with it; the cube method's voidage step as it crosses a cell face).
    return [metric("terminal velocity", v, vt, 2.0, "m/s",
                   f"{law}; mean of the last 30 % of the run")], series


def eval_bed(c, out):
    """6b: steady pressure drop against the buoyant weight per area; mean bed voidage against
    the law's homogeneous-bed voidage at the inlet velocity."""
    d, rho_p, rho, mu, law = material(c)
    U = c["fluid"]["inlet"]["velocity"]
    Lx, Ly, H = c["domain"]["size"]
    fl = read_csv(os.path.join(out, "fluid_diagnostics.csv"))
    dg = read_csv(os.path.join(out, "diagnostics.csv"))
    n = int(dg[-1]["particles"])
    V = math.pi / 6 * d ** 3
    w = n * (rho_p - rho) * V * G / (Lx * Ly)
    t_end = fl[-1]["time"]
    # steady state: the second half of the run
    tail = [r for r in fl if r["time"] >= 0.5 * t_end]
    dp = sum(r["pressure_drop"] - rho * G * H for r in tail) / len(tail)
    dtail = [r for r in dg if r["time_s"] >= 0.5 * t_end]
    height = sum(r["bed_height_m"] for r in dtail) / len(dtail)
    # the bed's voidage from the fluid cells of its middle half, second half of the run
    vl = read_csv(os.path.join(out, "voidage_layers.csv"))
    eps, ncore = core_voidage(vl, height, 0.5 * t_end, t_end)
    eps_ref = homogeneous_voidage(law, U, d, rho_p, rho, mu)
    series = {"t": [r["time"] for r in fl], "dp": [r["pressure_drop"] - rho * G * H for r in fl],
              "w": w, "td": [r["time_s"] for r in dg], "eps": [r["mean_voidage"] for r in dg],
              "eps_ref": eps_ref}
    return [
        # 2 %: the bound; the time mean over the second half removes the bed's
        # fluctuations (their standard deviation is reported in the log).
        metric("pressure drop / buoyant weight", dp, w, 2.0, "Pa",
               "inlet pressure (the bottom layer's own balance over its lower half) minus "
               "outlet, hydrostatic part removed; time mean over the second half"),
        metric("mean bed voidage", eps, eps_ref, 2.0, "-",
               f"{law} homogeneous expansion at U = {U} m/s; fluid cells of the middle half "
               f"of the bed ({ncore} layers)"),
    ], series


def eval_umf(c, out):
    """6c: U_mf where a fit of the packed branch of the pressure-drop sweep reaches the buoyant
    weight, against the law's U_mf at the simulated packed voidage; Wen & Yu for context."""
    d, rho_p, rho, mu, law = material(c)
    Lx, Ly, H = c["domain"]["size"]
    ramp = [e for e in c["timeline"] if e["type"] == "linear-two-point"][0]
    fl = read_csv(os.path.join(out, "fluid_diagnostics.csv"))
    dg = read_csv(os.path.join(out, "diagnostics.csv"))
    vl = read_csv(os.path.join(out, "voidage_layers.csv"))
    n = int(dg[-1]["particles"])
    w = n * (rho_p - rho) * math.pi / 6 * d ** 3 * G / (Lx * Ly)
    A = Lx * Ly
    # the sweep: superficial velocity from the inflow, excess pressure drop
    t0 = ramp["start"]
    pts = [(r["inflow"] / (rho * A), r["pressure_drop"] - rho * G * H) for r in fl
           if r["time"] > t0]
    # packed branch: 0.2 w < dp < 0.8 w (above the start-up transient, below the bend), fitted
    # with dp = a U + b U^2 (Ergun form; least squares)
    br = [(u, x) for u, x in pts if 0.2 * w < x < 0.8 * w]
    s11 = sum(u ** 2 for u, _ in br)
    s12 = sum(u ** 3 for u, _ in br)
    s22 = sum(u ** 4 for u, _ in br)
    r1 = sum(u * x for u, x in br)
    r2 = sum(u * u * x for u, x in br)
    det = s11 * s22 - s12 * s12
    a = (r1 * s22 - r2 * s12) / det
    b = (s11 * r2 - s12 * r1) / det
    umf = (-a + math.sqrt(a * a + 4 * b * w)) / (2 * b) if b != 0 else w / a
    # packed voidage: the fluid cells of the middle half of the bed over the fitted branch's
    # time window (the bed is static there: it settles until the ramp has barely begun)
    tb = [r["time"] for r in fl if r["time"] > t0 and 0.2 * w < r["pressure_drop"] - rho * G * H < 0.8 * w]
    t1, t2 = min(tb), max(tb)
    win = [r for r in dg if t1 <= r["time_s"] <= t2]
    height = sum(r["bed_height_m"] for r in win) / len(win)
    eps0, _ = core_voidage(vl, height, t1, t2)
    zs = [k for k in vl[0] if k.startswith("z")]
    vs = [r for r in vl if t1 <= r["time"] <= t2]
    # The law's U_mf for the simulated packed bed: its time-mean layer voidage profile eps_k
    # (bottom-wall layer and diffuse surface included) gives the packed bed's pressure drop
    # dp(U) = sum_k h (1 - eps_k) / V_p beta(eps_k, U/eps_k) (U/eps_k) / eps_k (model A: the
    # fluid balance dP/dz = rho g + f/eps), and U_mf is where dp reaches the buoyant weight.
    hz = H / len(zs)
    prof = [sum(r[k] for r in vs) / len(vs) for k in zs]
    Vp = math.pi / 6 * d ** 3
    def dp_law(U):
        return sum(hz * (1 - e) / Vp * LAWS[law](e, U / e, d, rho, mu) * (U / e) / e
                   for e in prof if e < 1)
    ref = bisect(lambda U: dp_law(U) - w, 0.0, 1.0)
    solid = sum(hz * (1 - e) for e in prof) * (rho_p - rho) * G  # = w if volume is conserved
    core_ref = minimum_fluidization(law, eps0, d, rho_p, rho, mu)
    plateau = [x for u, x in pts if u > 1.2 * umf]
    series = {"u": [u for u, _ in pts], "dp": [x for _, x in pts], "w": w, "a": a, "b": b,
              "umf": umf, "umf_ref": ref, "umf_core": core_ref, "eps0": eps0, "umf_wen_yu": wen_yu_umf(d, rho_p, rho, mu)}
    ms = [metric("minimum fluidization velocity", umf, ref, 5.0, "m/s",
                 f"{law} over the simulated packed bed's voidage profile (core {eps0:.4f}, "
                 f"where the law alone gives {core_ref:.5f} m/s; solid in the profile "
                 f"{solid / w:.4f} of the particles); Wen & Yu (1966): "
                 f"{wen_yu_umf(d, rho_p, rho, mu):.5f} m/s")]
    if plateau:
        ms.append(metric("pressure drop above U_mf / buoyant weight",
                         sum(plateau) / len(plateau), w, 5.0, "Pa", "mean above 1.2 U_mf"))
    return ms, series


def garside_al_dibouni_n(re_t):
    """Richardson-Zaki exponent, Garside & Al-Dibouni (1977): (5.1 - n)/(n - 2.7) = 0.1 Re_t^0.9."""
    x = 0.1 * re_t ** 0.9
    return (5.1 + 2.7 * x) / (1 + x)


def eval_expansion(c, out):
    """6d: steady bed voidage at the inlet velocity against Richardson-Zaki, U = u_i eps^n, with
    Garside & Al-Dibouni's n and the wall effect log10(u_i) = log10(u_t) - d/D (Richardson &
    Zaki 1954; D the hydraulic diameter of the column), u_t the law's terminal velocity."""
    d, rho_p, rho, mu, law = material(c)
    U = c["fluid"]["inlet"]["velocity"]
    Lx, Ly, H = c["domain"]["size"]
    ut = terminal_velocity(law, d, rho_p, rho, mu)
    n = garside_al_dibouni_n(rho * ut * d / mu)
    D = 4 * Lx * Ly / (2 * (Lx + Ly))
    ui = ut * 10 ** (-d / D)
    eps_rz = (U / ui) ** (1 / n)
    dg = read_csv(os.path.join(out, "diagnostics.csv"))
    vl = read_csv(os.path.join(out, "voidage_layers.csv"))
    t_end = vl[-1]["time"]
    dtail = [r for r in dg if r["time_s"] >= 0.6 * t_end]
    height = sum(r["bed_height_m"] for r in dtail) / len(dtail)
    eps, _ = core_voidage(vl, height, 0.6 * t_end, t_end)
    eps_law = homogeneous_voidage(law, U, d, rho_p, rho, mu)  # context: the law, no walls
    series = {"U": U, "eps": eps, "eps_rz": eps_rz, "eps_law": eps_law, "n": n, "ut": ut,
              "ui": ui,
              "particles": int(dg[-1]["particles"]), "height": height}
    # 5 %: Richardson-Zaki with a correlated exponent is an empirical fit (Garside & Al-Dibouni
    # report their n within a few % of the data); nothing is fitted here
    return [metric(f"bed voidage at U = {U} m/s", eps, eps_rz, 5.0, "-",
                   f"Richardson-Zaki, n = {n:.3f} (Garside & Al-Dibouni, Re_t from the {law} "
                   f"terminal velocity {ut:.4f} m/s), u_i = {ui:.4f} m/s (wall effect d/D, "
                   f"D = {D * 100:.2f} cm hydraulic); middle half of the bed, last 40 % of the "
                   f"run")], series


CASES = {
    "6a": ("cases/verification/settling-sphere.toml", eval_settling),
    "6b": ("cases/verification/homogeneous-bed.toml", eval_bed),
    "6c": ("cases/verification/minimum-fluidization.toml", eval_umf),
    "6d": ("cases/thesis/expansion-20050701-quarter.toml", eval_expansion),
}


def cmd_run(a):
    path, evaluate = CASES[a.case]
    if a.case_file:
        path = os.path.relpath(os.path.abspath(a.case_file), ROOT)
    case = os.path.join(ROOT, path)
    out = a.out or os.path.join("validation", a.case)
    if a.evaluate_only:  # re-evaluate the outputs of an earlier run (its timing is kept)
        with open(os.path.join(out, "result.json")) as f:
            old = json.load(f)
        info = {k: old[k] for k in ("wall_s", "ranks", "steps", "particles", "loop_s",
                                    "particle_steps", "cost_split") if k in old}
    else:
        info = run_case(a.exe, case, a.np, out, a.set, a.mpiexec)
    c = case_params(case)
    for kv in a.set:  # --set overrides the evaluation must see (e.g. fluid.inlet.velocity)
        key, val = kv.split("=", 1)
        node = c
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = json.loads(val)
    metrics, series = evaluate(c, out)
    rec = {"case": a.case, "file": path, **info, "metrics": metrics, "series": series}
    with open(os.path.join(out, "result.json"), "w") as f:
        json.dump(rec, f, indent=1)
    ok = True
    for m in metrics:
        ok &= m["pass"]
        print(f"{'PASS' if m['pass'] else 'FAIL'} {a.case} {m['name']}: ours {m['ours']:.6g}, "
              f"reference {m['reference']:.6g} {m['unit']}, error {m['error_pct']:+.2f} % "
              f"(tolerance {m['tolerance_pct']} %)")
    print(f"{a.case}: {info.get('particle_steps', 0)} particle-steps, wall {info['wall_s']:.1f} s "
          f"on {a.np} rank(s)")
    if a.check and not ok:
        raise SystemExit(1)


CASE_TITLES = {
    "6a": "6a. A single sphere settling in water (two-way coupled)",
    "6b": "6b. Homogeneous liquid-fluidized bed: pressure drop and voidage",
    "6c": "6c. Minimum fluidization velocity from a pressure-drop sweep",
    "6d": "6d. Steady expansion of the thesis' bed against Richardson-Zaki",
}


def plot(rec, png):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    s = rec["series"]
    fig, ax = plt.subplots(figsize=(6, 3.6))
    if rec["case"] == "6a":
        ax.plot(s["t"], s["v"], label="px-hpc")
        ax.axhline(s["v_ref"], color="k", ls="--", label="terminal velocity of the law")
        ax.set_xlabel("t [s]"), ax.set_ylabel("settling speed [m/s]")
    elif rec["case"] == "6b":
        ax.plot(s["t"], [x / s["w"] for x in s["dp"]], label="pressure drop / buoyant weight")
        ax.axhline(1.0, color="k", ls="--")
        ax.set_xlabel("t [s]"), ax.set_ylabel("excess pressure drop / weight [-]")
    elif rec["case"] == "6c":
        ax.plot(s["u"], [x / s["w"] for x in s["dp"]], ".", ms=2, label="px-hpc sweep")
        us = [i * s["umf"] / 50 for i in range(51)]
        ax.plot(us, [(s["a"] * u + s["b"] * u * u) / s["w"] for u in us], "-",
                label="fit of the packed branch")
        ax.axhline(1.0, color="k", ls="--", label="buoyant weight")
        ax.axvline(s["umf_ref"], color="r", ls=":", label="U_mf of the law (profile)")
        ax.axvline(s["umf_wen_yu"], color="g", ls=":", label="Wen & Yu (1966)")
        ax.set_xlabel("superficial velocity U [m/s]"), ax.set_ylabel("pressure drop / weight [-]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def expansion_section(results, imgdir):
    """6d: all records under RESULTS/6d/*/ (sizes x velocities) as one table and one plot."""
    import glob
    recs = []
    for f in sorted(glob.glob(os.path.join(results, "6d", "*", "result.json"))):
        with open(f) as fh:
            recs.append(json.load(fh))
    if not recs:
        return []
    out = [f"## {CASE_TITLES['6d']}", "",
           "Scaled cases (`jobs/expansion_6d.sh`): an eighth and a quarter of the thesis' 400 ml",
           "bed in its 10.16 x 2.54 cm column (`cases/thesis/expansion-20050701-*.toml`; the",
           "full-size case is `expansion-20050701.toml`). Reference: " +
           recs[0]["metrics"][0]["note"].split("; middle")[0] + ".", "",
           "The drag law's own homogeneous voidage (6b's reference, no walls) is given for",
           "context.", "",
           "| case | particles | U [m/s] | RZ voidage | law, no walls | ours | error vs RZ | "
           "tolerance | wall time | |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(recs, key=lambda r: (r["series"]["particles"], r["series"]["U"])):
        m, sr = r["metrics"][0], r["series"]
        out.append(f"| `{os.path.basename(r['file'])}` | {sr['particles']} | {sr['U']} | "
                   f"{m['reference']:.4f} | {sr.get('eps_law', float('nan')):.4f} | "
                   f"{m['ours']:.4f} | {m['error_pct']:+.2f} % | "
                   f"{m['tolerance_pct']} % | {r['wall_s']:.0f} s on {r['ranks']} ranks | "
                   f"{'pass' if m['pass'] else '**fail**'} |")
    by_u = {}
    for r in recs:
        by_u.setdefault(r["series"]["U"], []).append(r["series"]["eps"])
    spread = [100 * (max(v) - min(v)) / min(v) for v in by_u.values() if len(v) > 1]
    if spread:
        out += ["", f"Between the two sizes the voidage differs by at most {max(spread):.2f} % "
                "at the same velocity (the tolerance is 5 %)."]
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 3.6))
    s0 = recs[0]["series"]
    us = [0.015 + i * 0.0004 for i in range(100)]
    ax.plot(us, [(u / s0["ui"]) ** (1 / s0["n"]) for u in us], "k-",
            label="Richardson-Zaki (Garside & Al-Dibouni, wall effect)")
    c0 = case_params(os.path.join(ROOT, recs[0]["file"]))
    p0, f0 = c0["particles"][0], c0["fluid"]
    law = c0.get("coupling", {}).get("drag", "di-felice")
    ax.plot(us, [homogeneous_voidage(law, u, p0["diameter"], p0["density"], f0["density"],
                                     f0["viscosity"]) for u in us], "k--",
            label=f"{law} law, homogeneous, no walls")
    for name in sorted({os.path.basename(r["file"]) for r in recs}):
        rr = [r for r in recs if os.path.basename(r["file"]) == name]
        ax.plot([r["series"]["U"] for r in rr], [r["series"]["eps"] for r in rr], "o",
                label=f"px-hpc, {rr[0]['series']['particles']} particles")
    ax.set_xlabel("superficial velocity U [m/s]"), ax.set_ylabel("bed voidage [-]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(imgdir, "6d.png"), dpi=110)
    plt.close(fig)
    return out + ["", "![6d](validation/6d.png)", ""]


def cmd_report(a):
    recs = []
    for case in sorted(c for c in CASES if c != "6d"):
        f = os.path.join(a.results, case, "result.json")
        if os.path.exists(f):
            with open(f) as fh:
                recs.append(json.load(fh))
    docdir = os.path.dirname(os.path.abspath(a.doc))
    imgdir = os.path.join(docdir, "validation")
    os.makedirs(imgdir, exist_ok=True)
    out = ["# Validation", "",
           "Generated by `jobs/validate.py report RESULTS` from the records",
           "that `jobs/validate.py run CASE` writes (CTest runs 6a-6c at 2 ranks as",
           "`validation_6a` .. `validation_6c`; the records are then in `build/validation/`).",
           "References are computed in `jobs/validate.py` from the published formulas; the",
           "tolerances are justified there and in the case files. Do not edit by hand: the",
           "discussion of each case is in docs/validation-notes.md.", ""]
    for r in recs:
        out += [f"## {CASE_TITLES.get(r['case'], r['case'])}", "",
                f"Case `{r['file']}`: {r.get('particles', 0)} particle(s), {r['ranks']} rank(s), "
                f"{r.get('steps', 0)} particle steps ({r.get('particle_steps', 0):.3g} "
                f"particle-steps), wall time {r['wall_s']:.1f} s (loop {r.get('loop_s', 0):.1f} s).",
                "", "| quantity | reference | ours | error | tolerance | |",
                "|---|---|---|---|---|---|"]
        for m in r["metrics"]:
            out.append(f"| {m['name']} | {m['reference']:.5g} {m['unit']} | {m['ours']:.5g} "
                       f"{m['unit']} | {m['error_pct']:+.2f} % | {m['tolerance_pct']} % | "
                       f"{'pass' if m['pass'] else '**fail**'} |")
        out.append("")
        for m in r["metrics"]:
            if m["note"]:
                out.append(f"- {m['name']}: {m['note']}.")
        if "cost_split" in r:
            out.append(f"- {r['cost_split']}.")
        png = os.path.join(imgdir, f"{r['case']}.png")
        plot(r, png)
        out += ["", f"![{r['case']}](validation/{r['case']}.png)", ""]
    out += expansion_section(a.results, imgdir)
    with open(a.doc, "w") as f:
        f.write("\n".join(out))
    print(f"wrote {a.doc} and {len(recs)} plot(s) in {imgdir}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("case", choices=sorted(CASES))
    r.add_argument("--np", type=int, default=2)
    r.add_argument("--out")
    r.add_argument("--exe", default=os.path.join(ROOT, "build", "px-hpc"))
    r.add_argument("--set", action="append", default=[])
    r.add_argument("--mpiexec", default="mpiexec")
    r.add_argument("--case-file", help="another case file for the same evaluation (6d sizes)")
    r.add_argument("--evaluate-only", action="store_true",
                   help="do not run: evaluate the outputs in --out again")
    r.add_argument("--check", action="store_true")
    rp = sub.add_parser("report")
    rp.add_argument("results", help="folder with one subfolder per case (CASE/result.json)")
    rp.add_argument("--doc", default=os.path.join(ROOT, "docs", "validation.md"))
    a = ap.parse_args()
    if a.cmd == "run":
        cmd_run(a)
    else:
        cmd_report(a)


if __name__ == "__main__":
    main()
