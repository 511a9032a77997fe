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
import copy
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


def beta_gidaspow(eps, slip, d, rho, mu):
    """Ergun and Wen-Yu blended by Huilin-Gidaspow's arctan weight around eps = 0.8."""
    re = rho * eps * slip * d / mu
    w = 0.5 + math.atan(262.5 * (eps - 0.8)) / math.pi
    ergun = math.pi * mu * d / eps * (25 * (1 - eps) + 1.75 / 6 * re)
    cdre = 24 * (1 + 0.15 * re ** 0.687) if re < 1000 else 0.44 * re
    return (1 - w) * ergun + w * math.pi / 8 * mu * d * eps ** -2.65 * cdre


def beta_beetstra(eps, slip, d, rho, mu):
    """Beetstra, van der Hoef & Kuipers (2007): beta = 3 pi mu d eps F(phi, Re)."""
    phi = max(1 - eps, 0.0)
    re = max(rho * eps * slip * d / mu, 1e-30)
    f = (10 * phi / eps ** 2 + eps ** 2 * (1 + 1.5 * math.sqrt(phi))
         + 0.413 * re / (24 * eps ** 2) * (1 / eps + 3 * phi * eps + 8.4 * re ** -0.343)
         / (1 + 10 ** (3 * phi) * re ** (-(1 + 4 * phi) / 2)))
    return 3 * math.pi * mu * d * eps * f


LAWS = {"di-felice": beta_di_felice, "ergun-wen-yu": beta_ergun_wen_yu,
        "gidaspow": beta_gidaspow, "beetstra": beta_beetstra}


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


def homogeneous_voidage(law, U, d, rho_p, rho, mu, factor=1.0):
    """eps of a homogeneous bed at superficial velocity U: factor beta(eps, U/eps) U/eps = eps
    (rho_p - rho) V g (model A), for eps in (0.3, 1); factor multiplies the law (a wall
    hindrance, jobs/expanding_beds.py)."""
    V = math.pi / 6 * d ** 3
    # the drag at fixed U falls as eps rises: f(eps) = weight - drag is increasing
    return bisect(lambda e: e * (rho_p - rho) * V * G
                  - factor * LAWS[law](e, U / e, d, rho, mu) * U / e, 0.3, 1.0)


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


def pct(e):
    """An error in percent for the tables: two decimals, or two digits below 0.01 %."""
    return f"{e:+.2f}" if e == 0 or abs(e) >= 0.01 else f"{e:+.1e}"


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


def standard_terminal_velocity(d, rho_p, rho, mu):
    """Terminal velocity of a sphere on the standard drag curve, in Turton & Levenspiel's (1986)
    fit: C_D = 24/Re (1 + 0.173 Re^0.657) + 0.413 / (1 + 16300 Re^-1.09), within a few % of the
    measured curve up to Re = 2e5. Independent of the drag law a case uses."""
    w = (rho_p - rho) * math.pi / 6 * d ** 3 * G

    def drag(u):
        re = max(rho * u * d / mu, 1e-30)
        cd = 24 / re * (1 + 0.173 * re ** 0.657) + 0.413 / (1 + 16300 * re ** -1.09)
        return 0.5 * cd * rho * u * u * math.pi * d * d / 4 - w
    return bisect(drag, 0.0, 10.0)


def hydraulic_diameter(Lx, Ly):
    """4 A / P of a column walled on all four sides [m]."""
    return 4 * Lx * Ly / (2 * (Lx + Ly))


def richardson_zaki(U, ut, d, rho, mu, Lx, Ly):
    """eps from U = u_i eps^n, n of Garside & Al-Dibouni at Re_t = rho u_t d / mu, and the wall
    effect log10 u_i = log10 u_t - d/D (Richardson & Zaki 1954), D the column's hydraulic
    diameter: (eps, n, u_i, D)."""
    n = garside_al_dibouni_n(rho * ut * d / mu)
    D = hydraulic_diameter(Lx, Ly)
    ui = ut * 10 ** (-d / D)
    return (U / ui) ** (1 / n), n, ui, D


STEADY_DRIFT_PCT = 2.0  # 6d: the largest L_B change over the measured window, % (eval_expansion)
WINDOW_FRACTION = 0.4  # 6d: the measured window, the last 40 % of the run


def is_steady(series):
    """6d: whether L_B changed by at most STEADY_DRIFT_PCT over the measured window."""
    return abs(series.get("drift_pct", 0.0)) <= STEADY_DRIFT_PCT


def eval_expansion(c, out):
    """6d: steady bed voidage at the inlet velocity against Richardson-Zaki, U = u_i eps^n, with
    Garside & Al-Dibouni's n and the wall effect log10(u_i) = log10(u_t) - d/D (Richardson &
    Zaki 1954; D the hydraulic diameter of the column). u_t is the sphere's terminal velocity on
    the standard drag curve (Richardson-Zaki correlates experiments, where u_t is the measured
    one), not that of the case's drag law: Di Felice's Dallavalle C_D is 25 % above the
    standard curve at Re_t = 300 and its u_t 11 % low. The law's own-u_t variant and the law's
    homogeneous voidage (no walls) are kept for context."""
    d, rho_p, rho, mu, law = material(c)
    U = c["fluid"]["inlet"]["velocity"]
    Lx, Ly, _ = c["domain"]["size"]
    ut = standard_terminal_velocity(d, rho_p, rho, mu)
    eps_rz, n, ui, D = richardson_zaki(U, ut, d, rho, mu, Lx, Ly)
    ut_law = terminal_velocity(law, d, rho_p, rho, mu)
    eps_rz_law = richardson_zaki(U, ut_law, d, rho, mu, Lx, Ly)[0]
    dg = read_csv(os.path.join(out, "diagnostics.csv"))
    vl = read_csv(os.path.join(out, "voidage_layers.csv"))
    t_end = vl[-1]["time"]
    t0 = (1 - WINDOW_FRACTION) * t_end
    dtail = [r for r in dg if r["time_s"] >= t0]
    height = sum(r["bed_height_m"] for r in dtail) / len(dtail)
    eps, _ = core_voidage(vl, height, t0, t_end)
    eps_law = homogeneous_voidage(law, U, d, rho_p, rho, mu)  # context: the law, no walls
    # steadiness, added after a full-size run was seen still expanding at its end: the change of
    # L_B over the measured window (linear fit), in % of L_B
    drift = 100 * linear_fit([r["time_s"] for r in dtail],
                             [r["bed_height_m"] for r in dtail])[0] * (t_end - t0) / height
    series = {"U": U, "eps": eps, "eps_rz": eps_rz, "eps_law": eps_law, "n": n, "ut": ut,
              "ui": ui, "law": law, "ut_law": ut_law, "eps_rz_law_ut": eps_rz_law,
              "particles": int(dg[-1]["particles"]), "height": height, "drift_pct": drift,
              "t_end": t_end, "start_spacing": c["placement"][0].get("spacing")}
    # 5 %: Richardson-Zaki with a correlated exponent is an empirical fit (Garside & Al-Dibouni
    # report their n within a few % of the data); nothing is fitted here
    m = metric(f"bed voidage at U = {U} m/s ({law})", eps, eps_rz, 5.0, "-",
               f"Richardson-Zaki, n = {n:.3f} (Garside & Al-Dibouni at Re_t = "
               f"{rho * ut * d / mu:.0f}), u_t = {ut:.4f} m/s (standard drag curve, Turton & "
               f"Levenspiel), u_i = {ui:.4f} m/s (wall effect d/D, D = {D * 100:.2f} cm "
               f"hydraulic); middle half of the bed, last {100 * WINDOW_FRACTION:g} % of the run; "
               f"L_B drift over it {drift:+.1f} %")
    # steady means: L_B changes by less than 2 % over the window, so the voidage (d eps / eps =
    # (1 - eps) / eps dL / L, about 0.5 dL / L here) by less than 1 %, a fifth of the tolerance
    if abs(drift) > STEADY_DRIFT_PCT:
        m["pass"] = False
        m["note"] += f": **not steady** (over {STEADY_DRIFT_PCT} %), run longer"
    return [m], series


# Thesis Tables 5.1/6.1 and 5.2/6.2: the simulated step changes, (U1, U2) in m/s
THESIS_STEPS = {"C2": (0.046, 0.029), "C3": (0.045, 0.024), "C5": (0.043, 0.026),
                "E1": (0.026, 0.045), "E2": (0.028, 0.042), "E3": (0.024, 0.045),
                "E4": (0.031, 0.045)}
# Thesis §6.2 (thesis-data.md §5.3): normalized surface velocity in dynamic compression
THESIS_VSTAR = {"simulation": (0.872, 0.157), "experiment": (0.988, 0.137)}


def lattice_spacing(c, eps):
    """The lattice spacing (in d, 1.0 .. 2.0) of placement 0 whose filled height is nearest that
    of a homogeneous bed of voidage `eps` over the whole cross-section."""
    d = c["particles"][0]["diameter"]
    lx, ly, _ = c["domain"]["size"]
    n = c["placement"][0]["count"]
    target = n * math.pi / 6 * d ** 3 / ((1 - eps) * lx * ly)
    best = None
    for i in range(1001):
        s = 1.0 + i * 0.001
        a = s * d
        per_layer = math.floor(lx / a + 1e-9) * math.floor(ly / a + 1e-9)
        h = math.ceil(n / per_layer) * a
        if best is None or abs(h - target) < abs(best[1] - target):
            best = (s, h)
    return best[0]


def step_sets(c, name):
    """--set overrides of a 6e case for the thesis step `name`: U1, the event's factor U2/U1 and a
    lattice spacing whose filled height is that of a homogeneous bed at U1 (the drag law's
    voidage), so that the settling time before the step only has to relax the lattice."""
    u1, u2 = THESIS_STEPS[name]
    d, rho_p, rho, mu, law = material(c)
    eps = homogeneous_voidage(law, u1, d, rho_p, rho, mu)
    lx, ly, _ = c["domain"]["size"]
    n = c["placement"][0]["count"]
    # after the step: 4 s for compression, 6 s for expansion (slower in the thesis, Fig. 6.8),
    # for a bed whose packed height (solid fraction 0.6) is 7.75 cm; in proportion (to a quarter)
    # for others
    packed = n * math.pi / 6 * d ** 3 / (0.6 * lx * ly)
    end = c["timeline"][0]["start"] + (4.0 if u2 < u1 else 6.0) * round(4 * packed / 0.0775) / 4
    return [f"run.end_time={end}", f"fluid.inlet.velocity={u1}",
            f"timeline.0.parameters=[{u2 / u1:.12g}]",
            f"placement.0.spacing={lattice_spacing(c, eps):.3f}"]


def apply_sets(c, sets):
    """Apply --set KEY=VALUE overrides (VALUE in JSON) to the case dict `c`."""
    for kv in sets:
        key, val = kv.split("=", 1)
        parts = key.split(".")
        node = c
        for part in parts[:-1]:  # a list index (placement.0, timeline.0) or a table
            node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
        node[parts[-1]] = json.loads(val)


def linear_fit(ts, ys):
    n = len(ts)
    mt, my = sum(ts) / n, sum(ys) / n
    stt = sum((t - mt) ** 2 for t in ts)
    slope = sum((t - mt) * (y - my) for t, y in zip(ts, ys)) / stt
    return slope, my - slope * mt


def eval_dynamic(c, out):
    """6e: bed height L_B(t) after the step U1 -> U2 at t_s (the case's event). L0: mean over the
    0.5 s before the step; L_end: mean over the last 1 s. Fit window, fixed before any result
    was seen: from the first time L_B has covered 20 % of L_end - L0 to the first time it has
    covered 80 %; V* = slope of a least-squares line over the window / (U2 - U1)."""
    ev = c["timeline"][0]
    ts = ev["start"]
    u1 = c["fluid"]["inlet"]["velocity"]
    u2 = u1 * ev["parameters"][0]
    dg = read_csv(os.path.join(out, "diagnostics.csv"))
    t = [r["time_s"] for r in dg]
    L = [r["bed_height_m"] for r in dg]
    t_end = t[-1]
    before = [l for tt, l in zip(t, L) if ts - 0.5 <= tt <= ts]
    tail = [(tt, l) for tt, l in zip(t, L) if tt >= t_end - 1.0]
    L0 = sum(before) / len(before)
    L1 = sum(l for _, l in tail) / len(tail)
    dL = L1 - L0
    frac = [(tt, l, (l - L0) / dL) for tt, l in zip(t, L) if tt > ts]
    t20 = next(tt for tt, _, f in frac if f >= 0.2)
    t80 = next(tt for tt, _, f in frac if f >= 0.8)
    win = [(tt, l) for tt, l, _ in frac if t20 <= tt <= t80]
    if len(win) < 3:
        raise SystemExit(f"FAIL 6e: only {len(win)} diagnostics rows in the fit window "
                         f"[{t20}, {t80}] s: lower output.diagnostics_every")
    slope, icpt = linear_fit([w[0] for w in win], [w[1] for w in win])
    vstar = slope / (u2 - u1)
    # context, defined after the first runs were seen: the mean surface velocity from the step
    # to the 80 % point (includes a delayed start, which the 20-80 % fit leaves out)
    vstar_0_80 = 0.8 * dL / (t80 - ts) / (u2 - u1)
    drift_end = linear_fit([x[0] for x in tail], [x[1] for x in tail])[0] * 1.0 / dL
    pre = [(tt, l) for tt, l in zip(t, L) if ts - 0.5 <= tt <= ts]
    drift_pre = linear_fit([x[0] for x in pre], [x[1] for x in pre])[0] * 0.5 / dL
    kind = "compression" if u2 < u1 else "expansion"
    series = {"t": t, "L": L, "ts": ts, "U1": u1, "U2": u2, "L0": L0, "L1": L1, "t20": t20,
              "t80": t80, "slope": slope, "icpt": icpt, "vstar": vstar, "kind": kind,
              "vstar_0_80": vstar_0_80,
              "max_overlap": max(r.get("max_overlap_ratio", 0.0) for r in dg),
              "drift_end": drift_end, "drift_pre": drift_pre,
              "particles": int(dg[-1]["particles"])}
    tol = 100 * THESIS_VSTAR["experiment"][1] / THESIS_VSTAR["experiment"][0]
    # tolerance: the scatter (one standard deviation, 13.9 %) of the thesis' measured V* about
    # its mean; the kinematic-wave theory (physics.md §11.8) gives V* = 1 exactly
    return [metric(f"normalized surface velocity V*, {kind} {u1} -> {u2:.3g} m/s", vstar, 1.0,
                   round(tol, 1), "-",
                   f"slope of L_B over {t20 - ts:.2f}..{t80 - ts:.2f} s after the step (20-80 % "
                   f"of L_end - L0 = {dL * 100:+.2f} cm) / (U2 - U1); L_B drift over the last "
                   f"1 s: {100 * drift_end:+.1f} % of the change")], series


MU0 = 4e-7 * math.pi  # the code's mu0 (px::config::kMu0) [T m / A]


def effective_susceptibility(chi):
    """chi_eff = chi / (1 + chi/3) of a sphere (physics.md §5.2)."""
    return chi / (1 + chi / 3)


def magnetic_material(c):
    """Diameter, density and effective susceptibility of a case's one type."""
    t = c["particles"][0]
    return t["diameter"], t["density"], effective_susceptibility(t["susceptibility"])


def placement_rows(c):
    """The x, y, z rows of the case's CSV placement file (cases/verification/...)."""
    path = os.path.join(ROOT, "cases", "verification", c["placement"][0]["path"])
    with open(path) as f:
        return [[float(v) for v in line.split(",")[:3]] for line in f if line.strip()]


def eval_magnetophoresis(c, out):
    """7a: one sphere from rest in B_z = B0 + G z against z + B0/G = (z0 + B0/G) cosh(sqrt(k) t),
    k = chi_eff G^2 / (mu0 rho): its travel (top_m - r) and speed (from the kinetic energy)."""
    d, rho_p, chi = magnetic_material(c)
    src = c["magnetic"]["source"][0]
    B0, G = src["B"][2], src["gradient"][2]
    k = chi * G * G / (MU0 * rho_p)
    m = rho_p * math.pi / 6 * d ** 3
    z0 = placement_rows(c)[0][2]
    rows = read_csv(os.path.join(out, "diagnostics.csv"))
    a = z0 + B0 / G
    t = [r["time_s"] for r in rows]
    z = [r["top_m"] - d / 2 for r in rows]
    v = [math.sqrt(2 * r["ke_trans_J"] / m) for r in rows]
    z_ref = [a * math.cosh(math.sqrt(k) * ti) - B0 / G for ti in t]
    v_ref = [a * math.sqrt(k) * math.sinh(math.sqrt(k) * ti) for ti in t]
    worst = max(abs(zi - zr) for zi, zr in zip(z, z_ref)) / (z_ref[-1] - z0)
    # 1e-3 %: velocity Verlet on a linear force errs by about (sqrt(k) dt)^2 / 12 = 4e-8 per unit
    # sqrt(k) t; top_m has 10 significant digits (2.5e-10 of the travel)
    return [metric("travel at the end", z[-1] - z0, z_ref[-1] - z0, 1e-3, "m",
                   f"largest deviation over the run {worst:.2g} of the travel; "
                   f"sqrt(k) = {math.sqrt(k):.4g} 1/s"),
            metric("speed at the end", v[-1], v_ref[-1], 1e-3, "m/s",
                   "from the kinetic energy of diagnostics.csv")], \
        {"t": t, "z": z, "z_ref": z_ref}


def dipole_pair_ode(A, s0, t_end, h):
    """s'' = -A / s^4 from rest at s0, RK4 at step h to t_end: [(t, s, s')]."""
    f = lambda s: -A / s ** 4
    s, v, t, out = s0, 0.0, 0.0, [(0.0, s0, 0.0)]
    while t < t_end - 1e-15:
        hh = min(h, t_end - t)
        k1s, k1v = v, f(s)
        k2s, k2v = v + hh / 2 * k1v, f(s + hh / 2 * k1s)
        k3s, k3v = v + hh / 2 * k2v, f(s + hh / 2 * k2s)
        k4s, k4v = v + hh * k3v, f(s + hh * k3s)
        s += hh / 6 * (k1s + 2 * k2s + 2 * k3s + k4s)
        v += hh / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        t += hh
        out.append((t, s, v))
    return out


def eval_two_dipoles(c, out):
    """7b: two induced dipoles pulled together along the field against their ODE s'' = -A/s^4,
    A = 12 mu0 M^2 / (4 pi m), M = V chi_eff B / mu0: the closing speed (kinetic energy) and the
    final separation (final_particles.csv)."""
    d, rho_p, chi = magnetic_material(c)
    B = math.sqrt(sum(b * b for b in c["magnetic"]["source"][0]["B"]))
    V = math.pi / 6 * d ** 3
    m, M = rho_p * V, V * chi * B / MU0
    A = 12 * MU0 * M * M / (4 * math.pi * m)
    p = placement_rows(c)
    s0 = math.dist(p[0], p[1])
    rows = read_csv(os.path.join(out, "diagnostics.csv"))
    dt = c["run"]["dt"]
    ref = dipole_pair_ode(A, s0, rows[-1]["time_s"], dt / 50)

    def at(t):  # the ODE's state at a sample time: a multiple of dt, every 50th RK4 point
        return ref[min(len(ref) - 1, round(t / (dt / 50)))]
    t = [r["time_s"] for r in rows]
    v = [2 * math.sqrt(r["ke_trans_J"] / m) for r in rows]  # KE = m s'^2 / 4
    v_ref = [-at(ti)[2] for ti in t]
    with open(os.path.join(out, "final_particles.csv")) as f:
        fin = [[float(x) for x in line.split(",")[2:5]] for line in list(f)[1:]]
    s_end = math.dist(fin[0], fin[1])
    # 1e-2 %: velocity Verlet's error is (omega dt)^2 / 12 = 3e-6 at the end, where the pull is
    # steepest (omega^2 = 4 A / s^5 at 1.1 d); the RK4 reference at dt/50 is exact to 1e-12
    return [metric("closing speed at the end", v[-1], v_ref[-1], 1e-2, "m/s",
                   f"from {s0 / d:.2f} d to {s_end / d:.3f} d in {t[-1] * 1e3:.2f} ms, "
                   "update_every = 1"),
            metric("separation at the end", s_end, at(t[-1])[1], 1e-2, "m",
                   "final_particles.csv")], \
        {"t": t, "v": v, "v_ref": v_ref}


CASES = {
    "6a": ("cases/verification/settling-sphere.toml", eval_settling),
    "6b": ("cases/verification/homogeneous-bed.toml", eval_bed),
    "6c": ("cases/verification/minimum-fluidization.toml", eval_umf),
    "6d": ("cases/thesis/expansion-20050701-quarter.toml", eval_expansion),
    "6e": ("cases/thesis/dynamic-20050701-quarter.toml", eval_dynamic),
    "7a": ("cases/verification/magnetophoresis.toml", eval_magnetophoresis),
    "7b": ("cases/verification/two-dipoles.toml", eval_two_dipoles),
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
    c = case_params(case)
    sets = (step_sets(c, a.step) if a.step else []) + a.set
    if a.expanded_start:  # a lattice of the law's homogeneous bed height at the inlet velocity
        cs = copy.deepcopy(c)
        apply_sets(cs, sets)
        d, rho_p, rho, mu, law = material(cs)
        eps = homogeneous_voidage(law, cs["fluid"]["inlet"]["velocity"], d, rho_p, rho, mu)
        sets.append(f"placement.0.spacing={lattice_spacing(cs, eps):.3f}")
        sets.append(f"placement.0.region_hi={json.dumps(cs['domain']['size'])}")  # room to fill
    if not a.evaluate_only:
        info = run_case(a.exe, case, a.np, out, sets, a.mpiexec)
    apply_sets(c, sets)  # the overrides the evaluation must see (e.g. fluid.inlet.velocity)
    metrics, series = evaluate(c, out)
    rec = {"case": a.case, "file": path, "step": a.step, **info, "metrics": metrics, "series": series}
    with open(os.path.join(out, "result.json"), "w") as f:
        json.dump(rec, f, indent=1)
    ok = True
    for m in metrics:
        ok &= m["pass"]
        print(f"{'PASS' if m['pass'] else 'FAIL'} {a.case} {m['name']}: ours {m['ours']:.6g}, "
              f"reference {m['reference']:.6g} {m['unit']}, error {pct(m['error_pct'])} % "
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
    "6e": "6e. Dynamic bed compression and expansion: the bed surface velocity",
    "7a": "7a. Magnetophoresis of one sphere in a constant gradient",
    "7b": "7b. Two induced dipoles pulled together along the field",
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
    elif rec["case"] == "7a":
        ax.plot([x * 1e3 for x in s["t"]], [x * 1e3 for x in s["z"]], "o", ms=3, label="px-hpc")
        ax.plot([x * 1e3 for x in s["t"]], [x * 1e3 for x in s["z_ref"]], "k-", lw=1,
                label="(z0 + B0/G) cosh(sqrt(k) t) - B0/G")
        ax.set_xlabel("t [ms]"), ax.set_ylabel("height z [mm]")
    elif rec["case"] == "7b":
        ax.plot([x * 1e3 for x in s["t"]], s["v"], "o", ms=3, label="px-hpc")
        ax.plot([x * 1e3 for x in s["t"]], s["v_ref"], "k-", lw=1, label="ODE s'' = -A / s^4 (RK4)")
        ax.set_xlabel("t [ms]"), ax.set_ylabel("closing speed [m/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def load_records(results, case):
    """The records of all runs of `case` under RESULTS/<case>/*/result.json, in name order."""
    import glob
    recs = []
    for f in sorted(glob.glob(os.path.join(results, case, "*", "result.json"))):
        with open(f) as fh:
            recs.append(json.load(fh))
    return recs


def expansion_section(results, imgdir):
    """6d: all records under RESULTS/6d/*/ (laws x sizes x velocities): one table, one plot."""
    recs = load_records(results, "6d")
    if not recs:
        return []
    law_of = lambda r: r["series"].get("law", "di-felice")
    out = [f"## {CASE_TITLES['6d']}", "",
           "The thesis' 400 ml bed (29300 spheres) in its 10.16 x 2.54 cm column",
           "(`cases/thesis/expansion-20050701.toml`) and two scaled beds in the same column, an",
           "eighth and a quarter of the spheres (lower beds, `expansion-20050701-*.toml`;",
           "`jobs/expansion_6d.sh`), with the default drag law and",
           "with Beetstra et al.'s. Reference: " +
           recs[0]["metrics"][0]["note"].split("; middle")[0].split(" (Garside")[0] +
           " (Garside & Al-Dibouni), u_t on the standard drag curve, wall effect d/D.", "",
           "For context: Richardson-Zaki with the drag law's own terminal velocity (the law's",
           "isolated sphere), and the law's homogeneous voidage (6b's reference, no walls).", "",
           f"Steady: L_B changes by at most {STEADY_DRIFT_PCT:g} % over the measured window (the "
           f"last {100 * WINDOW_FRACTION:g} % of the",
           "run; about 1 % in voidage); a run that is not steady fails whatever its error.",
           "Start lattice: the spacing of the starting lattice (1.02 d: packed; larger: the",
           "law's homogeneous bed height at U, `--expanded-start`).", "",
           "| law | particles | U [m/s] | RZ voidage | RZ, law's u_t | law, no walls | ours | "
           "error vs RZ | tolerance | L_B drift | start lattice | simulated | wall time | |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(recs, key=lambda r: (law_of(r), r["series"]["particles"], r["series"]["U"])):
        m, sr = r["metrics"][0], r["series"]
        out.append(f"| {law_of(r)} | {sr['particles']} | {sr['U']} | "
                   f"{m['reference']:.4f} | {sr.get('eps_rz_law_ut', float('nan')):.4f} | "
                   f"{sr.get('eps_law', float('nan')):.4f} | "
                   f"{m['ours']:.4f} | {m['error_pct']:+.2f} % | "
                   f"{m['tolerance_pct']} % | {sr.get('drift_pct', float('nan')):+.1f} % | "
                   f"{sr.get('start_spacing') or float('nan'):.3f} d | "
                   f"{sr.get('t_end', float('nan')):.1f} s | "
                   f"{r['wall_s']:.0f} s on {r['ranks']} rank(s) | "
                   f"{'pass' if m['pass'] else '**fail**' if is_steady(sr) else '**not steady**'} |")
    by_u = {}  # the size effect, from the steady runs only
    for r in recs:
        if not is_steady(r["series"]):
            continue
        by_u.setdefault((law_of(r), r["series"]["U"]), {})[r["series"]["particles"]] = \
            r["series"]["eps"]
    sizes = sorted({r["series"]["particles"] for r in recs})
    for a, b in zip(sizes, sizes[1:]):  # the size effect between neighbouring sizes
        d = {k: 100 * abs(v[b] - v[a]) / v[a] for k, v in by_u.items() if a in v and b in v}
        if d:
            worst = max(d, key=d.get)
            out += ["", f"Size effect, {a} -> {b} particles: the voidage differs by at most "
                    f"{d[worst]:.2f} % ({worst[0]}, U = {worst[1]} m/s) over {len(d)} steady run "
                    "pair(s) at the same law and velocity (the tolerance is 5 %)."]
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    s0 = recs[0]["series"]
    us = [0.015 + i * 0.0004 for i in range(100)]
    ax.plot(us, [(u / s0["ui"]) ** (1 / s0["n"]) for u in us], "k-",
            label="Richardson-Zaki (Garside & Al-Dibouni, wall effect)")
    c0 = case_params(os.path.join(ROOT, recs[0]["file"]))
    p0, f0 = c0["particles"][0], c0["fluid"]
    for law, ls in zip(sorted({law_of(r) for r in recs}), ("--", ":", "-.")):
        ax.plot(us, [homogeneous_voidage(law, u, p0["diameter"], p0["density"], f0["density"],
                                         f0["viscosity"]) for u in us], "k" + ls, lw=1,
                label=f"{law} law, homogeneous, no walls")
    groups = sorted({(law_of(r), r["series"]["particles"]) for r in recs})
    for gi, ((law, n), mk) in enumerate(zip(groups, "os^vDx")):
        rr = [r for r in recs if (law_of(r), r["series"]["particles"]) == (law, n)]
        for steady in (True, False):  # open markers: runs that were not steady
            rs = [r for r in rr if is_steady(r["series"]) == steady]
            if rs:
                ax.plot([r["series"]["U"] for r in rs], [r["series"]["eps"] for r in rs], mk,
                        color=f"C{gi}", mfc=None if steady else "none",
                        label=f"px-hpc, {law}, {n} particles" + ("" if steady else ", not steady"))
    ax.set_xlabel("superficial velocity U [m/s]"), ax.set_ylabel("bed voidage [-]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(imgdir, "6d.png"), dpi=110)
    plt.close(fig)
    return out + ["", "![6d](validation/6d.png)", ""]


def dynamic_section(results, imgdir):
    """6e: all records under RESULTS/6e/*/ (sizes x thesis cases): a table, the mean and scatter of
    V* per size and kind against the thesis, the size effect, and two plots."""
    import statistics
    recs = load_records(results, "6e")
    if not recs:
        return []
    size = {r["file"]: r["series"]["particles"] for r in recs}
    order = sorted(set(size), key=lambda f: size[f])
    out = [f"## {CASE_TITLES['6e']}", "",
           "The thesis' simulated step changes (Tables 6.1/6.2: compression C2, C3, C5; expansion",
           "E1-E4) in its 10.16 x 5.08 cm virtual column with the 400 ml bed (29300 spheres,",
           "`cases/thesis/dynamic-20050701.toml`), and on two scaled beds of the same height: a",
           "quarter and an eighth of the bed in columns of a quarter and an eighth of the",
           "cross-section (`dynamic-20050701-quarter.toml`, `-eighth.toml`; `jobs/dynamic_6e.sh`).",
           "The bed settles 4 s at U1 from a lattice of its expected height, then the inlet steps",
           "to U2.",
           "V* = (dL_B/dt) / (U2 - U1) from a line fitted over the window in which L_B covers",
           "20 % to 80 % of its change (fixed before any run); kinematic-wave theory (physics.md",
           "§11.8): V* = 1. Tolerance: one standard deviation of the thesis' measured V*",
           f"({THESIS_VSTAR['experiment'][1]} about {THESIS_VSTAR['experiment'][0]}, 13.9 %).", "",
           "Columns: L0 = mean L_B over the 0.5 s before the step, L_end = over the last 1 s;",
           "drifts = the L_B change over those 0.5 s and that 1 s (linear fit), in % of",
           "L_end - L0 (how steady the bed was at the step and at the end); V* 0-80 % = the mean",
           "surface velocity from the step to the 80 % point / (U2 - U1), context added after the",
           "first runs (a delayed start counts there, not in the fit).", "",
           "| case | particles | U1 -> U2 [m/s] | L0 [cm] | L_end [cm] | drift before / end | "
           "window [s after step] | V* | error vs 1 | V* 0-80 % | largest overlap | wall time | "
           "particle-steps/s | |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    key = lambda r: (size[r["file"]], r["series"]["kind"], r["step"])
    for r in sorted(recs, key=key):
        m, sr = r["metrics"][0], r["series"]
        out.append(f"| {r['step']} | {sr['particles']} | {sr['U1']} -> {sr['U2']:.3g} | "
                   f"{100 * sr['L0']:.2f} | {100 * sr['L1']:.2f} | "
                   f"{100 * sr['drift_pre']:+.1f} % / {100 * sr['drift_end']:+.1f} % | "
                   f"{sr['t20'] - sr['ts']:.2f} - {sr['t80'] - sr['ts']:.2f} | "
                   f"{sr['vstar']:.3f} | {m['error_pct']:+.1f} % | "
                   f"{sr.get('vstar_0_80', float('nan')):.3f} | "
                   f"{100 * sr.get('max_overlap', float('nan')):.2f} % d | "
                   f"{r['wall_s']:.0f} s on {r['ranks']} rank(s) "
                   f"| {r.get('particle_steps', 0) / r['wall_s']:.3g} | "
                   f"{'pass' if m['pass'] else '**fail**'} |")
    out += ["", "| size | kind | cases | mean V* | std V* | thesis simulation | thesis experiment |",
            "|---|---|---|---|---|---|---|"]
    ts_, te_ = THESIS_VSTAR["simulation"], THESIS_VSTAR["experiment"]
    for f in order:
        for kind in ("compression", "expansion"):
            v = [r["series"]["vstar"] for r in recs if r["file"] == f and r["series"]["kind"] == kind]
            if not v:
                continue
            sd = statistics.stdev(v) if len(v) > 1 else float("nan")
            ref = (f"{ts_[0]} +- {ts_[1]}", f"{te_[0]} +- {te_[1]}") if kind == "compression" \
                else ("lower than experiment, scattered (Fig. 6.9)", "a trend (Fig. 6.9)")
            out.append(f"| {size[f]} particles | {kind} | {len(v)} | {statistics.mean(v):.3f} | "
                       f"{sd:.3f} | {ref[0]} | {ref[1]} |")
    pairs = {}
    for r in recs:
        pairs.setdefault(r["step"], {})[r["file"]] = r["series"]["vstar"]
    # the size effect, for each pair of neighbouring sizes: |V*(larger) - V*(smaller)| per case
    for a, b in zip(order, order[1:]):
        d = {k: abs(v[b] - v[a]) for k, v in pairs.items() if a in v and b in v}
        if not d:
            continue
        worst = max(d, key=d.get)
        over = sorted(k for k in d if d[k] > te_[1])
        out += ["", f"Size effect, {size[a]} -> {size[b]} particles: V* differs by at most "
                f"{d[worst]:.3f} ({worst}), on average {statistics.mean(d.values()):.3f}, over "
                f"{len(d)} case(s) ({', '.join(sorted(d))}); tolerance {te_[1]}, the thesis' "
                "experimental scatter: " +
                (f"**exceeded** in {', '.join(over)}." if over else "within it in every case.")]
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    # the bed-height plot: the size with the most cases (ties: the larger)
    main = max(order, key=lambda f: (sum(r["file"] == f for r in recs), size[f]))
    big = [r for r in recs if r["file"] == main]
    fig, axs = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, kind in zip(axs, ("compression", "expansion")):
        for r in sorted((r for r in big if r["series"]["kind"] == kind), key=lambda r: r["step"]):
            sr = r["series"]
            ln, = ax.plot([t - sr["ts"] for t in sr["t"]], [100 * x for x in sr["L"]], lw=1,
                          label=f"{r['step']}: {sr['U1']} -> {sr['U2']:.3g} m/s, V* = "
                          f"{sr['vstar']:.2f}")
            tw = [sr["t20"], sr["t80"]]
            ax.plot([t - sr["ts"] for t in tw], [100 * (sr["icpt"] + sr["slope"] * t) for t in tw],
                    "k--", lw=1.5)
            tt = [sr["t20"] - sr["ts"] - 0.5, sr["t80"] - sr["ts"] + 0.5]
            ax.plot(tt, [100 * (sr["L0"] + (sr["U2"] - sr["U1"]) * max(0.0, t)) for t in tt],
                    ":", color=ln.get_color(), lw=1)
        ax.set_title(f"{kind}, {big[0]['series']['particles']} particles "
                     "(dashed: fit, dotted: theory)", fontsize=9)
        ax.set_xlabel("time after the step [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axs[0].set_ylabel("bed height L_B [cm]")
    fig.tight_layout()
    fig.savefig(os.path.join(imgdir, "6e-height.png"), dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 3.6))
    steps = sorted(pairs, key=lambda k: (k[0] != "C", k))
    for j, f in enumerate(order):
        xs = [i + 0.2 * (j - (len(order) - 1) / 2) for i, k in enumerate(steps) if f in pairs[k]]
        ax.plot(xs, [pairs[k][f] for k in steps if f in pairs[k]], "o",
                label=f"px-hpc, {size[f]} particles ({os.path.basename(f)[17:-5]})")
    for (name, (mu, sd)), col in zip(THESIS_VSTAR.items(), ("tab:gray", "tab:green")):
        ax.axhspan(mu - sd, mu + sd, xmin=0, xmax=3 / len(steps), color=col, alpha=0.2,
                   label=f"thesis {name}, compression: {mu} +- {sd}")
    ax.axhline(1.0, color="k", lw=1, ls="--", label="kinematic-wave theory")
    ax.set_xticks(range(len(steps)), steps)
    ax.set_ylabel("V* = (dL_B/dt) / (U2 - U1)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(imgdir, "6e-vstar.png"), dpi=110)
    plt.close(fig)
    return out + ["", "![6e bed height](validation/6e-height.png)", "",
                  "![6e V*](validation/6e-vstar.png)", ""]


def cmd_report(a):
    recs = []
    for case in sorted(c for c in CASES if c not in ("6d", "6e")):
        f = os.path.join(a.results, case, "result.json")
        if os.path.exists(f):
            with open(f) as fh:
                recs.append(json.load(fh))
    docdir = os.path.dirname(os.path.abspath(a.doc))
    imgdir = os.path.join(docdir, "validation")
    os.makedirs(imgdir, exist_ok=True)
    out = ["# Validation", "",
           "Generated by `jobs/validate.py report RESULTS` from the records",
           "that `jobs/validate.py run CASE` writes (CTest runs 6a-6c, 7a and 7b at 2 ranks as",
           "`validation_6a` .. `validation_7b`; the records are then in `build/validation/`;",
           "`report --update` replaces only the sections it has records for).",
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
                       f"{m['unit']} | {pct(m['error_pct'])} % | {m['tolerance_pct']} % | "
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
    out += dynamic_section(a.results, imgdir)
    if a.update and os.path.exists(a.doc):
        out = merged(open(a.doc).read().split("\n"), out)
    with open(a.doc, "w") as f:
        f.write("\n".join(out))
    print(f"wrote {a.doc} and {len(recs)} plot(s) in {imgdir}")


def sections(lines):
    """The preamble (up to the first "## " heading) and the [heading, lines] of each section."""
    pre, secs = [], []
    for line in lines:
        if line.startswith("## "):
            secs.append([line, [line]])
        elif secs:
            secs[-1][1].append(line)
        else:
            pre.append(line)
    return pre, secs


def merged(old, new):
    """report --update: the old document with each section of `new` in place of the old section
    of the same heading (or appended), so cases without records here keep their last report."""
    _, old_secs = sections(old)
    pre, new_secs = sections(new)
    fresh = dict((h, body) for h, body in new_secs)
    out = list(pre)
    for h, body in old_secs:
        out += fresh.pop(h, body)
    for h, body in new_secs:
        if h in fresh:
            out += body
    return out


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
    r.add_argument("--step", choices=sorted(THESIS_STEPS),
                   help="6e: the thesis' step change (sets U1, the event and the spacing)")
    r.add_argument("--expanded-start", action="store_true",
                   help="6d: start from a lattice of the drag law's homogeneous bed height at the "
                   "inlet velocity (placement.0.spacing), not the case file's packed lattice")
    r.add_argument("--check", action="store_true")
    rp = sub.add_parser("report")
    rp.add_argument("results", help="folder with one subfolder per case (CASE/result.json)")
    rp.add_argument("--doc", default=os.path.join(ROOT, "docs", "validation.md"))
    rp.add_argument("--update", action="store_true",
                    help="replace only the sections that RESULTS has records for (and add new "
                    "ones) in the existing --doc; the others keep their last report")
    a = ap.parse_args()
    if a.cmd == "run":
        cmd_run(a)
    else:
        cmd_report(a)


if __name__ == "__main__":
    main()
