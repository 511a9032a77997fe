#!/usr/bin/python3
"""Work-precision of the fluid-force update (docs/performance.md, "Fluid forces once per fluid
step"): a validation case of jobs/validate.py run at several coupling.dtratio values with
coupling.force_update = "substep" and "fluid-step". For each run: the case's metrics (error
against its reference, as validate.py computes it), the change of each metric against the
reference run (the first mode at the first dtratio), the loop time and the particle-steps/s.

  work_precision.py CASE [--case-file FILE] [--dtratios 1 5 10 25 50]
                    [--modes substep fluid-step] [--np 1] [--jobs 2] [--exe build/px-hpc]
                    [--out DIR] [--set key=value ...]

Runs go --jobs at a time (each on --np ranks); the table goes to stdout and DIR/table.md.
"""
import argparse
import concurrent.futures
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_rmaps_base_oversubscribe="1")


def run_one(a, mode, ratio):
    out = os.path.join(a.out, f"{mode}-r{ratio}")
    cmd = [sys.executable, os.path.join(ROOT, "jobs", "validate.py"), "run", a.case,
           "--np", str(a.np), "--exe", a.exe, "--out", out,
           "--set", f"coupling.dtratio={ratio}", "--set", f'coupling.force_update="{mode}"']
    if a.case_file:
        cmd += ["--case-file", a.case_file]
    for kv in a.set:
        cmd += ["--set", kv]
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=ENV)
    path = os.path.join(out, "result.json")
    if not os.path.exists(path):
        raise SystemExit(f"{' '.join(cmd)} failed:\n{p.stdout[-3000:]}")
    with open(path) as f:
        return json.load(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case")
    ap.add_argument("--case-file")
    ap.add_argument("--dtratios", type=int, nargs="+", default=[1, 5, 10, 25, 50])
    ap.add_argument("--modes", nargs="+", default=["substep", "fluid-step"])
    ap.add_argument("--np", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--exe", default=os.path.join(ROOT, "build", "px-hpc"))
    ap.add_argument("--out", default=os.path.join(ROOT, "build", "work-precision"))
    ap.add_argument("--set", action="append", default=[])
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    configs = [(m, r) for r in a.dtratios for m in a.modes]
    with concurrent.futures.ThreadPoolExecutor(a.jobs) as ex:
        recs = dict(zip(configs, ex.map(lambda mr: run_one(a, *mr), configs)))
    ref = recs[configs[0]]
    names = [m["name"] for m in ref["metrics"]]
    head = ("| dtratio | force_update | " + " | ".join(f"{n} (error)" for n in names) + " | " +
            " | ".join(f"{n} - ref" for n in names) + " | loop [s] | particle-steps/s |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for (mode, ratio), rec in recs.items():
        cells = []
        for m in rec["metrics"]:
            cells.append(f"{m['ours']:.5g} ({m['error_pct']:+.2f} %)")
        for m, r in zip(rec["metrics"], ref["metrics"]):
            rel = (m["ours"] - r["ours"]) / abs(r["ours"]) * 100 if r["ours"] else 0.0
            cells.append(f"{rel:+.2f} %")
        loop = rec.get("loop_s", rec["wall_s"])
        rate = rec.get("particle_steps", 0) / loop if loop else 0
        lines.append(f"| {ratio} | {mode} | " + " | ".join(cells) + f" | {loop:.1f} | {rate:.3g} |")
    text = "\n".join(lines)
    print(f"{a.case} ({a.case_file or 'its case file'}), {a.np} rank(s), {a.jobs} runs at a time; "
          f"ref = {configs[0][0]} at dtratio {configs[0][1]}")
    print(text)
    with open(os.path.join(a.out, "table.md"), "w") as f:
        f.write(text + "\n")


if __name__ == "__main__":
    main()
