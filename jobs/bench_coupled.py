#!/usr/bin/python3
"""Cost split of the coupled solver (docs/performance.md): by default the bed of validation 6d
(cases/thesis/expansion-20050701.toml, 29300 particles, 13 x 3 x 100 fluid cells).

  bench_coupled.py [--exe build/px-hpc] [--case CASE] [--out DIR] [--prep-time 0.3]
                   [--steps 500] [--ranks 1 2] [--repeats 3]
                   [--variants none KEY=VALUE[,KEY=VALUE] ...]

A preparation run fluidizes the bed for --prep-time seconds (2 ranks) and ends with a
checkpoint; every measurement restarts from it, so all configurations time the same
fluidized state. Each measured run prints the coupled cost split; this script reports the
median over the repeats of: loop time, particle-steps/s, and the seconds per particle step of
the particle part (DEM + fluid forces), the voidage + exchange and the fluid solver.
--variants runs each repeat once per variant, alternating (side by side on a noisy host):
"none" is the case as it is, otherwise comma-separated --set overrides, e.g.
coupling.filter_width=0.0127.
"""
import argparse
import os
import re
import statistics
import subprocess
import tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASE = os.path.join(ROOT, "cases", "thesis", "expansion-20050701.toml")
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_rmaps_base_oversubscribe="1")


def run(cmd):
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=ENV)
    if p.returncode != 0:
        raise SystemExit(p.stdout[-3000:] + f"\nFAIL {' '.join(cmd)}")
    return p.stdout


def parse_run_log(log):
    """The summary of a coupled run's log: steps, fluid steps, particles, loop seconds,
    particle-steps/s, and the cost split (particles, voidage + exchange, fluid, other [s])."""
    done = re.search(r"done: (\d+) particle steps and (\d+) fluid steps of (\d+) particles in "
                     r"([\d.]+) s: ([\d.e+]+) particle-steps/s", log)
    cost = re.search(r"particles \(DEM \+ fluid forces\) ([\d.]+) s, voidage and exchange "
                     r"([\d.]+) s, fluid ([\d.]+) s, other \([^)]*\) (-?[\d.]+) s", log)
    if not done or not cost:
        raise SystemExit("bench_coupled: the log has no coupled summary ('done: ... particle "
                         "steps and ... fluid steps', 'cost split')")
    return {"steps": int(done[1]), "fluid_steps": int(done[2]), "n": int(done[3]),
            "loop": float(done[4]), "rate": float(done[5]), "particle_s": float(cost[1]),
            "voidage_s": float(cost[2]), "fluid_s": float(cost[3]), "other_s": float(cost[4])}


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--exe", default=os.path.join(ROOT, "build", "px-hpc"))
    ap.add_argument("--case", default=CASE)
    ap.add_argument("--out", default="bench-coupled")
    ap.add_argument("--prep-time", type=float, default=0.3)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--variants", nargs="+", default=["none"])
    a = ap.parse_args()
    with open(a.case, "rb") as f:
        dt = tomllib.load(f)["run"]["dt"]
    # one preparation per variant: a restart refuses other physics settings
    ckpts = []
    for vi, variant in enumerate(a.variants):
        sets = [] if variant == "none" else variant.split(",")
        prep = os.path.join(a.out, "prep" if vi == 0 and variant == "none" else f"prep-v{vi}")
        ckpt_dir = os.path.join(prep, "checkpoints")
        if not os.path.isdir(ckpt_dir):
            cmd = ["mpiexec", "-n", "2", a.exe, a.case, "--output", prep,
                   "--set", f"run.end_time={a.prep_time}"]
            for kv in sets:
                cmd += ["--set", kv]
            run(cmd)
        ckpt = sorted(f for f in os.listdir(ckpt_dir) if f.endswith(".h5"))[-1]
        ckpts.append((ckpt_dir, ckpt))
    step0 = int(re.findall(r"\d+", ckpts[0][1])[0])
    print(f"from step {step0}, {a.steps} particle steps per run, median of {a.repeats}")
    print(f"{'variant':>30} {'ranks':>5} {'loop s':>8} {'p-steps/s':>10} {'DEM us/step':>12} "
          f"{'voidage':>9} {'fluid':>9} {'other':>8}")
    for n in a.ranks:
        rows = {v: [] for v in a.variants}
        for rep in range(a.repeats):
            for vi, variant in enumerate(a.variants):
                out = os.path.join(a.out, f"np{n}-v{vi}-{rep}")
                os.makedirs(os.path.join(out, "checkpoints"), exist_ok=True)
                # each run continues the same checkpoint in its own folder
                ckpt_dir, ckpt = ckpts[vi]
                dst = os.path.join(out, "checkpoints", ckpt)
                if not os.path.exists(dst):
                    os.link(os.path.join(ckpt_dir, ckpt), dst)
                sets = [] if variant == "none" else variant.split(",")
                cmd = ([] if n == 1 else ["mpiexec", "-n", str(n)]) + [
                    a.exe, a.case, "--output", out, "--restart", dst,
                    "--set", f"run.end_time={(step0 + a.steps) * dt!r}",
                    "--set", "output.checkpoint_at_end=false",
                    "--set", "output.final_state=false"]
                for kv in sets:
                    cmd += ["--set", kv]
                r = parse_run_log(run(cmd))
                rows[variant].append([r["loop"], r["rate"], r["particle_s"], r["voidage_s"],
                                      r["fluid_s"], r["other_s"]])
        for variant in a.variants:
            med = [statistics.median(r[k] for r in rows[variant]) for k in range(6)]
            per = [1e6 * x / a.steps for x in med[2:]]
            print(f"{variant:>30} {n:>5} {med[0]:>8.2f} {med[1]:>10.4g} {per[0]:>12.0f} "
                  f"{per[1]:>9.0f} {per[2]:>9.0f} {per[3]:>8.0f}")

if __name__ == "__main__":
    main()
