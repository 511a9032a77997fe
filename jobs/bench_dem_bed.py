#!/usr/bin/env python3
"""dem-bed benchmark driver: px-hpc against LAMMPS (and LIGGGHTS) on the same settled beds.

The scene is ../shared/bench/dem-bed/RESULTS.md ("Scene definition"); both codes read the same
LAMMPS data file and run the same step count (1e8 particle-steps). For each size and rank
count the driver alternates px-hpc and LAMMPS (--reps pairs, mpirun --bind-to core, 2x1x1
slabs) and reports medians, the median paired ratio with min and max, the sanity checks
(contacts per particle within 0.3 %, top centre within 0.1 d, translational KE per particle
within 10 %), the neighbour rebuild counts, peak RSS (sum over ranks, /usr/bin/time -v) and
px-hpc's phase breakdown. Optional: instructions per particle-step from callgrind (difference
of two run lengths, so set-up cancels), and the PETSc object count from -log_view.

usage: jobs/bench_dem_bed.py [--sizes 25k,100k,400k] [--ranks 1,2] [--reps 5]
                             [--px build/px-hpc] [--callgrind-px build-generic/px-hpc]
Results: <out>/results.md and <out>/results.json (default out: build/bench).
"""
import argparse
import gzip
import json
import os
import re
import shutil
import statistics
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = os.path.normpath(os.path.join(ROOT, "..", "shared", "bench", "dem-bed"))
SIZES = {"25k": (20, 4000, 25000), "100k": (40, 1000, 100000), "400k": (80, 250, 400000)}
D = 1e-3
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")


def sh(cmd, cwd=None):
    r = subprocess.run(cmd, cwd=cwd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       text=True)
    if r.returncode != 0:
        sys.exit(f"failed ({r.returncode}): {' '.join(cmd)}\n{r.stdout[-3000:]}")
    return r.stdout


def rss_mib(d):
    total = 0
    for f in os.listdir(d):
        if f.startswith("mem."):
            m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", open(os.path.join(d, f)).read())
            total += int(m.group(1))
    return total / 1024.0


def timed_cmd(d, np, exe_args):
    inner = "exec /usr/bin/time -v -o %s/mem.$OMPI_COMM_WORLD_RANK %s" % (d, " ".join(exe_args))
    return ["mpirun", "--bind-to", "core", "-np", str(np), "sh", "-c", inner]


def run_px(a, size, np, rep, exe=None, code="px-hpc"):
    d = os.path.join(a.out, f"{code}_{size}_np{np}_r{rep}")
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    case = os.path.join(ROOT, "cases", "bench", f"dem-bed-{size}.toml")
    out = sh(timed_cmd(d, np, [exe or a.px, case, "--output", d]))
    open(os.path.join(d, "out.txt"), "w").write(out)
    n, steps = SIZES[size][2], SIZES[size][1]
    loop = float(re.search(r"in ([0-9.]+) s loop time", out).group(1))
    r = dict(code=code, size=size, np=np, rep=rep, loop_s=loop, psps=n * steps / loop,
             Z=float(re.search(r"contacts/particle ([0-9.]+)", out).group(1)),
             ztop=float(re.search(r"top centre ([0-9.e+-]+) m", out).group(1)),
             ekp=float(re.search(r"translational ([0-9.e+-]+) J/particle", out).group(1)),
             rebuilds=int(re.search(r"neighbour rebuilds (\d+)", out).group(1)),
             rss_mib=rss_mib(d))
    phases = {}
    for name in ["neighbour search", "contacts", "walls", "integration", "communication"]:
        m = re.search(r"  %s\s+([0-9.]+)\s+([0-9.]+)\s+([0-9.]+)\s+([0-9.]+)%%" % name, out)
        if m:
            phases[name] = float(m.group(4))
    r["phases_pct"] = phases
    return r


def run_peer(a, code, size, np, rep):
    d = os.path.join(a.out, f"{code}_{size}_np{np}_r{rep}")
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    nx, steps, n = SIZES[size]
    exe, deck = ("lmp", "inputs/timed.lammps") if code == "lammps" else ("liggghts", "inputs/timed.liggghts")
    args = [exe, "-var", "NEWTON", "off", "-var", "NX", str(nx), "-var", "NY", str(nx), "-var", "BED",
            f"beds/n{size}.data", "-var", "NSTEPS", str(steps), "-in", deck, "-log", f"{d}/log.txt"]
    out = sh(timed_cmd(d, np, args), cwd=a.peer_dir)
    open(os.path.join(d, "out.txt"), "w").write(out)
    loop = float(re.search(r"Loop time of ([0-9.e+-]+)", out).group(1))
    diag = re.search(r"DIAG Z_contacts_per_particle ([0-9.e+-]+) ztop ([0-9.e+-]+) ekp ([0-9.e+-]+)", out)
    builds = re.search(r"Neighbor list builds\s*=\s*(\d+)", out)
    return dict(code=code, size=size, np=np, rep=rep, loop_s=loop, psps=n * steps / loop,
                Z=float(diag.group(1)), ztop=float(diag.group(2)), ekp=float(diag.group(3)),
                rebuilds=int(builds.group(1)) if builds else -1, rss_mib=rss_mib(d))


def callgrind_ir(cmd, cwd, outfile):
    sh(["valgrind", "--tool=callgrind", f"--callgrind-out-file={outfile}"] + cmd, cwd=cwd)
    for line in open(outfile):
        if line.startswith("summary:") or line.startswith("totals:"):
            return int(line.split()[1])
    sys.exit("no callgrind summary in " + outfile)


def instructions(a):
    """Instructions per particle-step at 25k, 1 rank: (Ir(S2) - Ir(S1)) / ((S2 - S1) N)."""
    s1, s2, n = 20, 120, 25000
    case = os.path.join(ROOT, "cases", "bench", "dem-bed-25k.toml")
    res = {}
    ir = [callgrind_ir([a.callgrind_px, case, "--set", f"run.steps={s}", "--output",
                        os.path.join(a.out, f"cg_px_{s}")], None, os.path.join(a.out, f"cg_px_{s}.out"))
          for s in (s1, s2)]
    res["px-hpc"] = (ir[1] - ir[0]) / ((s2 - s1) * n)
    ir = [callgrind_ir(["lmp", "-var", "NEWTON", "off", "-var", "NX", "20", "-var", "NY", "20", "-var",
                        "BED", "beds/n25k.data", "-var", "NSTEPS", str(s), "-in", "inputs/timed.lammps",
                        "-log", "none", "-screen", "none"], a.peer_dir,
                       os.path.join(a.out, f"cg_lmp_{s}.out")) for s in (s1, s2)]
    res["lammps"] = (ir[1] - ir[0]) / ((s2 - s1) * n)
    return res


def petsc_objects(a, size):
    case = os.path.join(ROOT, "cases", "bench", f"dem-bed-{size}.toml")  # a size whose bed is unpacked
    out = sh([a.px, case, "--set", "run.steps=10", "--output", os.path.join(a.out, "logview"), "-log_view"])
    m = re.search(r"Object Type\s+Creations\s+Destructions.*?\n(.*?)\n\s*={10,}", out, re.S)
    rows = []
    if m:
        for line in m.group(1).splitlines():
            parts = line.split()
            if len(parts) >= 3 and parts[-2].isdigit():
                rows.append((" ".join(parts[:-3]) if len(parts) > 4 else parts[0], line.strip()))
    return [r[1] for r in rows]


def med(xs):
    return statistics.median(xs)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", default="25k,100k,400k")
    p.add_argument("--ranks", default="1,2")
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--liggghts-reps", type=int, default=1)
    p.add_argument("--px", default=os.path.join(ROOT, "build", "px-hpc"))
    p.add_argument("--px-before", default="", help="a second px-hpc binary (e.g. the previous "
                   "main): every pair becomes before, px, LAMMPS, and a before/after table is added")
    p.add_argument("--callgrind-px", default="", help="px-hpc built with -DPX_NATIVE=OFF (valgrind "
                   "3.19 cannot run AVX-512 code); empty: skip instruction counts")
    p.add_argument("--out", default=os.path.join(ROOT, "build", "bench"))
    a = p.parse_args()
    a.px = os.path.abspath(a.px)
    os.makedirs(a.out, exist_ok=True)
    a.out = os.path.abspath(a.out)
    beds = os.path.join(ROOT, "cases", "bench", "beds")
    os.makedirs(beds, exist_ok=True)
    sizes = a.sizes.split(",")
    for s in sizes:
        dst = os.path.join(beds, f"n{s}.data")
        if not os.path.exists(dst):
            with gzip.open(os.path.join(SHARED, "beds", f"n{s}.data.gz"), "rb") as fi, open(dst, "wb") as fo:
                shutil.copyfileobj(fi, fo)
    a.peer_dir = os.path.join(a.out, "peer")
    os.makedirs(a.peer_dir, exist_ok=True)
    shutil.copytree(os.path.join(SHARED, "inputs"), os.path.join(a.peer_dir, "inputs"), dirs_exist_ok=True)
    if not os.path.exists(os.path.join(a.peer_dir, "beds")):
        os.symlink(beds, os.path.join(a.peer_dir, "beds"))

    runs = []
    for s in sizes:
        for np in [int(x) for x in a.ranks.split(",")]:
            for rep in range(1, a.reps + 1):
                for code in (("px-before",) if a.px_before else ()) + ("px-hpc", "lammps"):
                    if code == "px-before":
                        r = run_px(a, s, np, rep, os.path.abspath(a.px_before), code)
                    elif code == "px-hpc":
                        r = run_px(a, s, np, rep)
                    else:
                        r = run_peer(a, "lammps", s, np, rep)
                    runs.append(r)
                    print(f"[{code} {s} np={np} rep={rep}] {r['psps'] / 1e6:.3f} M particle-steps/s, "
                          f"Z {r['Z']:.4f}, ztop {r['ztop']:.6g}, ekp {r['ekp']:.4g}, rebuilds {r['rebuilds']}",
                          flush=True)
            for rep in range(1, a.liggghts_reps + 1):
                r = run_peer(a, "liggghts", s, np, rep)
                runs.append(r)
                print(f"[liggghts {s} np={np} rep={rep}] {r['psps'] / 1e6:.3f} M particle-steps/s", flush=True)

    rows, lines = [], []
    lines.append("| N | ranks | px-hpc M/s median (min-max) | LAMMPS M/s median (min-max) | LIGGGHTS M/s | "
                 "paired ratio px/LAMMPS median (min-max) | Z px / LAMMPS | ztop px / LAMMPS [m] | "
                 "ekp px / LAMMPS [J] | rebuilds px / LAMMPS | RSS px / LAMMPS [MiB] | valid | "
                 "px breakdown nbr/contact/wall/integr/comm % |")
    lines.append("|" + "---|" * 13)
    for s in sizes:
        for np in [int(x) for x in a.ranks.split(",")]:
            px = [r for r in runs if r["code"] == "px-hpc" and r["size"] == s and r["np"] == np]
            lm = [r for r in runs if r["code"] == "lammps" and r["size"] == s and r["np"] == np]
            lg = [r for r in runs if r["code"] == "liggghts" and r["size"] == s and r["np"] == np]
            ratios = [x["psps"] / y["psps"] for x, y in zip(sorted(px, key=lambda r: r["rep"]),
                                                              sorted(lm, key=lambda r: r["rep"]))]
            zp, zl = med([r["Z"] for r in px]), med([r["Z"] for r in lm])
            tp, tl = med([r["ztop"] for r in px]), med([r["ztop"] for r in lm])
            ep, el = med([r["ekp"] for r in px]), med([r["ekp"] for r in lm])
            valid = abs(zp - zl) <= 0.003 * zl and abs(tp - tl) <= 0.1 * D and abs(ep - el) <= 0.1 * el
            ph = px[[r["psps"] for r in px].index(sorted(r["psps"] for r in px)[len(px) // 2])]["phases_pct"]
            row = dict(size=s, np=np, px_median=med([r["psps"] for r in px]),
                       lammps_median=med([r["psps"] for r in lm]),
                       liggghts_median=med([r["psps"] for r in lg]) if lg else None,
                       ratio_median=med(ratios), ratio_min=min(ratios), ratio_max=max(ratios),
                       Z=(zp, zl), ztop=(tp, tl), ekp=(ep, el),
                       rebuilds=(med([r["rebuilds"] for r in px]), med([r["rebuilds"] for r in lm])),
                       rss=(med([r["rss_mib"] for r in px]), med([r["rss_mib"] for r in lm])), valid=valid,
                       phases=ph)
            rows.append(row)
            lines.append(
                f"| {s} | {np} | {row['px_median'] / 1e6:.2f} ({min(r['psps'] for r in px) / 1e6:.2f}-"
                f"{max(r['psps'] for r in px) / 1e6:.2f}) | {row['lammps_median'] / 1e6:.2f} "
                f"({min(r['psps'] for r in lm) / 1e6:.2f}-{max(r['psps'] for r in lm) / 1e6:.2f}) | "
                f"{(row['liggghts_median'] or 0) / 1e6:.2f} | **{row['ratio_median']:.2f}** ({row['ratio_min']:.2f}-"
                f"{row['ratio_max']:.2f}) | {zp:.4f} / {zl:.4f} | {tp:.6f} / {tl:.6f} | {ep:.4g} / {el:.4g} | "
                f"{row['rebuilds'][0]:.0f} / {row['rebuilds'][1]:.0f} | {row['rss'][0]:.1f} / {row['rss'][1]:.1f} | "
                f"{'yes' if valid else 'NO'} | " + " / ".join(f"{ph.get(k, 0):.1f}" for k in
                ["neighbour search", "contacts", "walls", "integration", "communication"]) + " |")
    extra = {}
    if a.px_before:
        lines.append("\nBefore/after (the same bed, the three codes alternating; paired ratios, median (min-max)):\n")
        lines.append("| N | ranks | before M/s | after M/s | before/LAMMPS | after/LAMMPS | after/before | RSS before / after [MiB] |")
        lines.append("|" + "---|" * 8)
        def paired(x, y):
            x, y = sorted(x, key=lambda r: r["rep"]), sorted(y, key=lambda r: r["rep"])
            q = [u["psps"] / v["psps"] for u, v in zip(x, y)]
            return f"{med(q):.3f} ({min(q):.3f}-{max(q):.3f})"
        for s in sizes:
            for np in [int(x) for x in a.ranks.split(",")]:
                sel = lambda c: [r for r in runs if r["code"] == c and r["size"] == s and r["np"] == np]
                b, px, lm = sel("px-before"), sel("px-hpc"), sel("lammps")
                lines.append(f"| {s} | {np} | {med([r['psps'] for r in b]) / 1e6:.2f} | "
                             f"{med([r['psps'] for r in px]) / 1e6:.2f} | {paired(b, lm)} | {paired(px, lm)} | "
                             f"{paired(px, b)} | {med([r['rss_mib'] for r in b]):.1f} / "
                             f"{med([r['rss_mib'] for r in px]):.1f} |")
    one = {r["size"]: r for r in rows if r["np"] == 1}
    if "25k" in one and "400k" in one:
        for code, idx in (("px-hpc", 0), ("LAMMPS", 1)):
            marg = (one["400k"]["rss"][idx] - one["25k"]["rss"][idx]) * 1024 * 1024 / 375000
            extra[f"marginal_bytes_per_particle_{code}"] = marg
            lines.append(f"\nMarginal memory, 1 rank, {code}: (RSS(400k) - RSS(25k)) / 375k = {marg:.0f} bytes/particle")
    if a.callgrind_px:
        ins = instructions(a)
        extra["instructions_per_particle_step"] = ins
        lines.append(f"\nInstructions per particle-step (callgrind, 25k, 1 rank, generic x86-64 builds, "
                     f"(Ir(120 steps) - Ir(20 steps)) / (100 N)): px-hpc {ins['px-hpc']:.0f}, LAMMPS {ins['lammps']:.0f}")
    objs = petsc_objects(a, sizes[0])
    extra["petsc_objects"] = objs
    lines.append("\nPETSc objects of a dem-bed run (-log_view): " + ("; ".join(objs) if objs else "none listed"))
    text = "\n".join(lines)
    print("\n" + text)
    open(os.path.join(a.out, "results.md"), "w").write(text + "\n")
    json.dump(dict(runs=runs, rows=rows, extra=extra), open(os.path.join(a.out, "results.json"), "w"), indent=1)


if __name__ == "__main__":
    main()
