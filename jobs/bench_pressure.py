#!/usr/bin/env python3
"""Pressure-correction benchmark: CG + GAMG (and hypre BoomerAMG) against the thesis' method,
Richardson + SOR (omega 1.8, no iteration cap), on the variable-voidage (0.4-1, cell-wise
random) matrix of cases/bench/pressure-voidage.toml at 32^3, 64^3 and 128^3 cells, 1 and 2
ranks. Every solver runs to the same unpreconditioned relative residual 1e-6 (the true
residual is printed too). The timed system is the first SIMPLE iteration's pressure
correction (build/px-bench-pressure): 'setup+solve' is the first solve, with the
preconditioner set-up; 'solve' the median of --repeats further solves with the same operator.

usage: jobs/bench_pressure.py [--sizes 32,64,128] [--ranks 1,2] [--repeats 3]
                              [--bin build/px-bench-pressure] [--out build/bench-pressure]
Results: <out>/results.md and <out>/results.json.
"""
import argparse
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASE = os.path.join(ROOT, "cases", "bench", "pressure-voidage.toml")
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
SOLVERS = {
    "cg+gamg": ["--set", 'fluid.pressure_solver.ksp_type="cg"',
                "--set", 'fluid.pressure_solver.pc_type="gamg"'],
    "cg+hypre": ["--set", 'fluid.pressure_solver.ksp_type="cg"',
                 "--set", 'fluid.pressure_solver.pc_type="hypre"'],
    "richardson+sor": ["--set", 'fluid.pressure_solver.ksp_type="richardson"',
                       "--set", 'fluid.pressure_solver.pc_type="sor"',
                       "--set", "fluid.pressure_solver.sor_omega=1.8"],
}


def run(binary, n, ranks, solver, repeats):
    cmd = ["mpirun", "-np", str(ranks), "--bind-to", "core", binary, CASE,
           "--set", f"domain.cells=[{n}, {n}, {n}]", "--repeats", str(repeats)] + SOLVERS[solver]
    r = subprocess.run(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{r.stdout[-2000:]}")
    line = [l for l in r.stdout.splitlines() if l.startswith("{")][-1]
    d = json.loads(line)
    d["solver"] = solver
    return d


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="32,64,128")
    ap.add_argument("--ranks", default="1,2")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--solvers", default="cg+gamg,cg+hypre,richardson+sor")
    ap.add_argument("--bin", default=os.path.join(ROOT, "build", "px-bench-pressure"))
    ap.add_argument("--out", default=os.path.join(ROOT, "build", "bench-pressure"))
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    rows = []
    for ranks in [int(x) for x in a.ranks.split(",")]:
        for n in [int(x) for x in a.sizes.split(",")]:
            for s in a.solvers.split(","):
                # SOR is slow: one timed solve after the first at the largest size
                reps = a.repeats if s != "richardson+sor" else (1 if n < 128 else 0)
                d = run(a.bin, n, ranks, s, reps)
                rows.append(d)
                print(json.dumps(d), flush=True)
    with open(os.path.join(a.out, "results.json"), "w") as f:
        json.dump(rows, f, indent=1)
    lines = ["| cells | ranks | solver | iterations | setup+solve [s] | solve [s] | "
             "true rel. residual | SOR / this (solve) |",
             "|---|---|---|---|---|---|---|---|"]
    for d in rows:
        sor = [x for x in rows if x["solver"] == "richardson+sor" and x["cells"] == d["cells"]
               and x["ranks"] == d["ranks"]]
        ratio = f"{sor[0]['solve_s'] / d['solve_s']:.1f}" if sor else "-"
        lines.append(f"| {d['cells'][0]}^3 | {d['ranks']} | {d['solver']} | {d['iterations']} | "
                     f"{d['first_solve_s']:.4f} | {d['solve_s']:.4f} | "
                     f"{d['true_rel_residual']:.2e} | {ratio} |")
    with open(os.path.join(a.out, "results.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
