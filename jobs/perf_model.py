#!/usr/bin/python3
"""A performance model of a coupled px-hpc run, calibrated on measured per-rank costs, that
predicts the wall time of a large run on many ranks (issue 19, item 6).

    jobs/perf_model.py --calibrate LOG1 LOG2 [--json calib.json]    # 1- and 2-rank run logs
    jobs/perf_model.py --model calib.json --case cases/gas/bubbling-thesis.toml \\
                       --simulated 60 --ranks 64 128 256 512 1024

Per particle step on P ranks (N particles, C cells, r = dtratio, the block of a rank
Lx/px x Ly/py x Lz/pz from the most cubic rank grid the cell counts allow):
    T(P) = c_p (N/P) b + c_c (C/P) / r + c_g G(P) + m(P) alpha + log2(P) alpha_r
  c_p    particle cost per owned particle-step [s] (DEM + fluid forces; 1-rank log)
  c_c    fluid cost per cell per fluid step [s] (voidage, exchange, SIMPLE; 1-rank log)
  c_g    cost per ghost particle-step [s]: the 2-rank log's communication phase per step over its
         ghost count (one layer of d_max + skin on each inner face, at the bed's solid fraction)
  G(P)   ghosts per rank: the inner faces of a block times that layer, at the bed's density
         (with --bed-height the blocks tile the bed, as balanced ranges do)
  m(P)   messages per step: 2 per split axis (ghosts) + 2 (migration), each alpha [s]
  alpha  point-to-point latency, alpha_r per Allreduce stage (assumed, --alpha; 2 us default,
         an InfiniBand figure; the 2-core VM's shared-memory latency is lower)
  b      load imbalance factor (max/mean; 1 with [parallel] balance, default 1.1)
The fluid term assumes the pressure solve keeps its iteration count (GAMG on 200 cells a rank
does not: its coarse levels go serial; this is the model's weakest term, printed separately).
"""
import argparse
import json
import math
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_coupled import parse_run_log  # noqa: E402  (the coupled summary of a run log)


def parse_log(path):
    """Steps, particles, particle/voidage/fluid seconds, communication phase and ranks."""
    txt = open(path).read()
    out = parse_run_log(txt)
    m = re.search(r"communication\s+([\d.]+)\s+([\d.]+)", txt)
    out["comm_mean_s"] = float(m[1]) if m else 0.0
    m = re.search(r"on (\d+) ranks \(rank grid (\d+) x (\d+) x (\d+)\)", txt)
    out["ranks"] = int(m[1]) if m else None  # a restart's log does not print the rank grid
    out["grid"] = [int(m[2]), int(m[3]), int(m[4])] if m else None
    m = re.search(r"fluid (\d+) x (\d+) x (\d+) cells", txt)
    out["cells"] = int(m[1]) * int(m[2]) * int(m[3])
    m = re.search(r"fluid dt [\d.e+-]+ s \(dtratio (\d+)\)", txt)
    out["dtratio"] = int(m[1])
    return out


def calibrate(log1, log2, d, skin, solid, box, split, bed):
    a, b = parse_log(log1), parse_log(log2)
    if a["ranks"] not in (None, 1) or b["ranks"] not in (None, 2):
        raise SystemExit("perf_model: --calibrate takes a 1-rank log, then a 2-rank log")
    c_p = a["particle_s"] / (a["steps"] * a["n"])
    c_c = (a["voidage_s"] + a["fluid_s"]) / (a["fluid_steps"] * a["cells"])
    # 2 ranks, slabs along the split axis: one inner face per rank
    ax = b["grid"].index(2) if b["grid"] else "xyz".index(split)
    box = [box[0], box[1], min(box[2], bed) if bed else box[2]]  # ghosts only where the bed is
    face = box[0] * box[1] * box[2] / box[ax]
    vp = math.pi / 6 * d ** 3
    ghosts = face * (d + skin) * solid / vp
    c_g = b["comm_mean_s"] / (b["steps"] * ghosts)
    return {"c_p": c_p, "c_c": c_c, "c_g": c_g, "ghosts_2rank": ghosts,
            "source": [log1, log2], "d": d, "skin": skin, "solid_fraction": solid}


def rank_grid(p, cells):
    """The most cubic rank grid (px, py, pz) with px py pz = p and at least 2 cells a block."""
    best, score = None, math.inf
    for px in range(1, p + 1):
        if p % px:
            continue
        for py in range(1, p // px + 1):
            if (p // px) % py:
                continue
            pz = p // (px * py)
            g = (px, py, pz)
            if any(cells[k] < 2 * g[k] for k in range(3)):
                continue
            s = -min(cells[k] / g[k] for k in range(3))   # prefer the thickest thinnest block
            if s < score:
                best, score = g, s
    return best


def predict(cal, case, ranks, simulated, alpha, imbalance, bed):
    import tomllib
    with open(case, "rb") as f:
        c = tomllib.load(f)
    n = c["placement"][0]["count"]
    cells = list(c["domain"]["cells"])
    box = list(c["domain"]["size"])
    if bed:  # balanced ranges: every block within the bed (the freeboard's cells go to the top
        # blocks and cost little), so the blocks tile the bed region
        cells[2] = max(2, round(cells[2] * bed / box[2]))
        box[2] = bed
    r = c["coupling"].get("dtratio", 1)
    dt = c["run"]["dt"]
    steps = simulated / dt
    d = c["particles"][0]["diameter"]
    vp = math.pi / 6 * d ** 3
    solid = cal["solid_fraction"]
    rows = []
    for p in ranks:
        g = rank_grid(p, cells)
        if g is None:
            rows.append((p, None))
            continue
        blk = [box[k] / g[k] for k in range(3)]
        # bed region: the particles' volume at the solid fraction; ghosts on the inner faces
        faces = sum(2 * blk[(k + 1) % 3] * blk[(k + 2) % 3] for k in range(3) if g[k] > 1)
        ghosts = faces * (d + cal["skin"]) * solid / vp
        t_p = cal["c_p"] * n / p * imbalance
        t_c = cal["c_c"] * (cells[0] * cells[1] * cells[2]) / p / r
        t_g = cal["c_g"] * ghosts
        msgs = 2 * sum(1 for k in range(3) if g[k] > 1) + 2
        t_l = msgs * alpha + math.log2(p) * alpha * 2  # two reductions a step
        t = t_p + t_c + t_g + t_l
        rows.append((p, {"grid": g, "per_step_s": t, "particles_s": t_p, "fluid_s": t_c,
                         "ghosts_s": t_g, "latency_s": t_l, "hours": t * steps / 3600,
                         "particles_per_rank": n / p}))
    return rows, steps


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--calibrate", nargs=2, metavar=("LOG1", "LOG2"))
    ap.add_argument("--box", type=float, nargs=3, help="the calibration case's domain size [m]")
    ap.add_argument("--diameter", type=float, default=7.2e-4)
    ap.add_argument("--skin", type=float, default=7.2e-5)
    ap.add_argument("--solid", type=float, default=0.55, help="bed solid fraction [-]")
    ap.add_argument("--bed-height", type=float, default=0.0,
                    help="height the particles fill [m]: with --calibrate the calibration bed's, "
                    "else the predicted bed's (balanced ranges tile it); 0: the whole column")
    ap.add_argument("--split", choices=["x", "y", "z"], default="x",
                    help="the 2-rank run's split axis, when its log does not print it (a restart)")
    ap.add_argument("--json", help="write the calibration here")
    ap.add_argument("--model", help="a calibration JSON")
    ap.add_argument("--case")
    ap.add_argument("--ranks", type=int, nargs="+", default=[64, 128, 256, 512, 1024])
    ap.add_argument("--simulated", type=float, default=60.0, help="simulated seconds")
    ap.add_argument("--alpha", type=float, default=2e-6, help="message latency [s]")
    ap.add_argument("--imbalance", type=float, default=1.1)
    a = ap.parse_args()
    if a.calibrate:
        if not a.box:
            raise SystemExit("perf_model: --calibrate needs --box (the calibration case's size)")
        cal = calibrate(*a.calibrate, a.diameter, a.skin, a.solid, a.box, a.split, a.bed_height)
        print(json.dumps(cal, indent=1))
        if a.json:
            json.dump(cal, open(a.json, "w"), indent=1)
        return
    if not (a.model and a.case):
        raise SystemExit("perf_model: give --calibrate, or --model and --case")
    cal = json.load(open(a.model))
    rows, steps = predict(cal, a.case, a.ranks, a.simulated, a.alpha, a.imbalance, a.bed_height)
    print(f"{a.case}: {steps:.3g} particle steps for {a.simulated} s simulated")
    print("ranks  grid          particles/rank  per step [ms] (particles, fluid, ghosts, "
          "latency)   wall [h]")
    for p, r in rows:
        if r is None:
            print(f"{p:5d}  no rank grid with 2 cells per block")
            continue
        print(f"{p:5d}  {str(r['grid']):12s}  {r['particles_per_rank']:14.0f}  "
              f"{1e3 * r['per_step_s']:.3f} ({1e3 * r['particles_s']:.3f}, {1e3 * r['fluid_s']:.3f}, "
              f"{1e3 * r['ghosts_s']:.3f}, {1e3 * r['latency_s']:.3f})   {r['hours']:.1f}")


if __name__ == "__main__":
    main()
