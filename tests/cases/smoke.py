#!/usr/bin/env python3
"""Run one shipped case a few steps at 1 and at 2 ranks and compare the two (issue 14).

usage: smoke.py MPIEXEC PX_HPC SOURCE_DIR WORK_DIR CASE     (CASE relative to cases/)
       smoke.py --all-listed SOURCE_DIR                    (every case has an entry)

The overrides and expected outcomes are in tests/cases/smoke.toml. For a case that must run,
both runs exit 0 and write the same CSV files with the same rows; every value of the physics
columns agrees within a relative 1e-6 (the fluid solves converge to tolerances of 1e-6..1e-8 and
their Krylov iterations differ with the rank count; particle-only columns agree to round-off).
Columns that are timings, iteration counts or solver residuals are not compared. final_particles
.csv is compared row by row after sorting by id. A case that must fail ends with its exit code
and message at both rank counts. Prints FAIL lines (CTest's fail pattern) and exits 1 on a
mismatch.
"""
import csv
import math
import os
import re
import shutil
import subprocess
import sys
import time
import tomllib

REL = 1e-6
TIMEOUT = 120  # s per run; the overrides keep every case to a few seconds
SKIP = re.compile(r"seconds|_its$|iterations|residual|continuity|clipped")
FLOORS = [(r"^p_|pressure", 1e-9), (r"momentum|impulse", 1e-15), (r"^[vw][xyz]$", 1e-12)]
CODES = {"ok": 0, "input": 2, "blow-up": 3}


def load_table(src):
    with open(os.path.join(src, "tests", "cases", "smoke.toml"), "rb") as f:
        return tomllib.load(f)["cases"]


def all_cases(src):
    root = os.path.join(src, "cases")
    out = []
    for d, _, files in os.walk(root):
        out += [os.path.relpath(os.path.join(d, f), root) for f in files if f.endswith(".toml")]
    return sorted(out)


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def close(a, b, scale, nan_ok=False):
    try:
        x, y = float(a), float(b)
    except ValueError:
        return a == b
    if math.isnan(x) or math.isnan(y):
        # a NaN is a failure, except in the bubble files, where "nan" means no bubble (or a new
        # track without a rise velocity) and must then be "nan" at both rank counts
        return nan_ok and math.isnan(x) and math.isnan(y)
    return abs(x - y) <= REL * max(abs(x), abs(y), scale)


def compare(d1, d2):
    bad = []
    f1 = sorted(f for f in os.listdir(d1) if f.endswith(".csv"))
    f2 = sorted(f for f in os.listdir(d2) if f.endswith(".csv"))
    if f1 != f2:
        return [f"CSV files differ: 1 rank {f1}, 2 ranks {f2}"]
    for name in f1:
        h1, r1 = read_csv(os.path.join(d1, name))
        h2, r2 = read_csv(os.path.join(d2, name))
        if h1 != h2:
            bad.append(f"{name}: headers differ")
            continue
        if len(r1) != len(r2):
            bad.append(f"{name}: {len(r1)} rows at 1 rank, {len(r2)} at 2 ranks")
            continue
        if name == "final_particles.csv":
            r1, r2 = sorted(r1, key=lambda r: int(r[0])), sorted(r2, key=lambda r: int(r[0]))
        for k, col in enumerate(h1):
            if SKIP.search(col):
                continue
            vals = [abs(float(r[k])) for r in r1 + r2 if re.match(r"^-?[0-9.eE+-]+$", r[k])]
            # absolute floor: a billionth of the column's largest value, or the round-off scale of
            # a quantity that is zero in exact arithmetic (pressures of a gravity-free duct,
            # the momentum of a resting fluid, the velocity of a settled particle)
            floor = next((f for pat, f in FLOORS if re.search(pat, col)), 0.0)
            scale = max(1e-9 * max(vals, default=0.0), floor / REL)
            for q, (a, b) in enumerate(zip(r1, r2)):
                if not close(a[k], b[k], scale, name.startswith("bubble")):
                    bad.append(f"{name}: row {q + 1} ({h1[0]} {a[0]}) column {col}: "
                               f"{a[k]} at 1 rank, {b[k]} at 2 ranks")
                    break
    return bad


def run(mpiexec, exe, case, sets, out, np):
    shutil.rmtree(out, ignore_errors=True)
    cmd = [mpiexec, "-np", str(np), "--oversubscribe", exe, case, "--output", out]
    for s in sets:
        cmd += ["--set", s]
    t0 = time.time()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT)
    except subprocess.TimeoutExpired as e:
        out = (e.stdout or b"").decode(errors="replace") + (e.stderr or b"").decode(errors="replace")
        return "timeout", out + f"\nFAIL killed after {TIMEOUT} s (a hang?)", time.time() - t0
    return p.returncode, p.stdout + p.stderr, time.time() - t0


def main():
    if sys.argv[1] == "--all-listed":
        src = sys.argv[2]
        table = load_table(src)
        missing = [c for c in all_cases(src) if c not in table]
        stale = [c for c in table if not os.path.exists(os.path.join(src, "cases", c))]
        for c in missing:
            print(f"FAIL cases/{c} has no entry in tests/cases/smoke.toml (its 1- and 2-rank run)")
        for c in stale:
            print(f"FAIL tests/cases/smoke.toml lists cases/{c}, which does not exist")
        print(f"{len(all_cases(src))} case files, {len(table)} entries")
        return 1 if missing or stale else 0
    mpiexec, exe, src, work, rel = sys.argv[1:6]
    entry = load_table(src).get(rel)
    if entry is None:
        print(f"FAIL cases/{rel} has no entry in tests/cases/smoke.toml")
        return 1
    expect = entry.get("expect", "ok")
    case = os.path.join(src, "cases", rel)
    tag = re.sub(r"[^A-Za-z0-9]+", "-", rel)
    outs, ok = [], True
    for np in (1, 2):
        out = os.path.join(work, f"{tag}-np{np}")
        rc, text, secs = run(mpiexec, exe, case, entry.get("set", []), out, np)
        print(f"{rel} at {np} rank(s): exit {rc} in {secs:.1f} s")
        if rc != CODES[expect]:
            print(text[-3000:])
            print(f"FAIL {rel} at {np} rank(s): exit {rc}, expected {CODES[expect]} ({expect})")
            ok = False
        if "match" in entry and not re.search(entry["match"], text, re.S):
            print(text[-3000:])
            print(f"FAIL {rel} at {np} rank(s): the output lacks /{entry['match']}/")
            ok = False
        if re.search(r"MPI_ABORT|Segmentation|internal error", text):
            print(f"FAIL {rel} at {np} rank(s): crashed\n{text[-3000:]}")
            ok = False
        outs.append(out)
    for name in entry.get("files", []) if ok else []:
        for o in outs:
            path = os.path.join(o, name)
            rows = len(open(path).read().splitlines()) if os.path.exists(path) else 0
            if rows < (2 if name.endswith(".csv") else 1):
                print(f"FAIL {rel}: {os.path.basename(o)} has no {name} with data ({rows} lines)")
                ok = False
    if ok and expect == "ok":
        for line in compare(*outs):
            print("FAIL " + line)
            ok = False
        if ok:
            n = len([f for f in os.listdir(outs[0]) if f.endswith('.csv')])
            print(f"{rel}: 1 and 2 ranks agree ({n} CSV files)")
    if ok:
        for o in outs:
            shutil.rmtree(o, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
