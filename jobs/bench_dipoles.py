#!/usr/bin/python3
"""Cost of the induced-dipole force (issue 18) against the contacts, on dem-bed 100k
(cases/bench/dem-bed-100k.toml, 1 mm glass spheres given a susceptibility) in a uniform
vertical field: the "magnetic forces" phase against the "contacts" phase of the same run, at
each cutoff and hold (magnetic.update_every: 1 evaluates the dipoles every step, "auto" holds
them within a fifth of the contact time, here 3 steps), and the run without [magnetic] (no
model, no field) for the loop time. The phase time is per run, so the ratio is per step.

  bench_dipoles.py [--exe build/px-hpc] [--out bench-dipoles] [--steps 300] [--ranks 1]
                   [--cutoffs 2 2.5 3] [--update-every 1 auto] [--fraction 1.0] [--repeats 3]
                   [--general]

The uniform field has one direction, so the pair loop takes its parallel-moment form;
--general adds a coil without current (no field) so that it takes the general form, as with
coils or mutual induction; a coil also brings the magnetophoresis model (field and gradient at
every particle and step), whose time a "field only" run measures and the dipoles' time omits.

--fraction f makes a fraction f of the bed susceptible (a second, non-magnetic type takes the
rest, by id parity for f = 0.5; 1.0 and 0.5 only). The bed file is unpacked by
jobs/bench_dem_bed.py (cases/bench/beds/n100k.data). Medians over the repeats; the variants
of one repeat run back to back.
"""
import argparse
import os
import re
import statistics
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASE = os.path.join(ROOT, "cases", "bench", "dem-bed-100k.toml")
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_rmaps_base_oversubscribe="1")
FIELD = """
[magnetic]
dipoles = true
cutoff = {cutoff}
update_every = {every}
[[magnetic.source]]
kind = "uniform"
B = [0.0, 0.0, 0.05]
"""
# the same field without dipoles: with --general its "magnetic forces" phase is the coil's
# magnetophoresis (the field and its gradient at every particle and step), which the dipoles'
# time then leaves out
FIELD_ONLY = """
[magnetic]
[[magnetic.source]]
kind = "uniform"
B = [0.0, 0.0, 0.05]
"""
# --general: a coil without current adds nothing to the field, but the pair loop then takes its
# general form (any moments) instead of the parallel-moment one of a field with one direction
GENERAL = """
[[magnetic.source]]
kind = "coil"
centre = [0.02, 0.02, -0.2]
radius = 0.1 # its field cache at the default spacing (radius / 32) has a few thousand nodes
current = 0.0
"""


def variant_case(out, variant, fraction, general):
    cutoff, every = variant if variant else (None, None)
    text = open(CASE).read()
    text = text.replace('path = "beds/', 'path = "' + os.path.join(ROOT, "cases", "bench", "beds") + "/")
    if cutoff is not None:
        if fraction == 1.0:
            text = text.replace('diameter = 1.0e-3\n', 'diameter = 1.0e-3\nsusceptibility = 0.264\n', 1)
        else:
            raise SystemExit("--fraction other than 1.0 is not implemented in this driver")
        if cutoff == "field":
            text += FIELD_ONLY
        else:
            text += FIELD.format(cutoff=cutoff, every=every if every != "auto" else '"auto"')
        if general:
            text += GENERAL
    path = os.path.join(out, f"case-{cutoff}-{every}.toml")
    with open(path, "w") as f:
        f.write(text)
    return path


def variant_name(v):
    if v is None:
        return "none"
    return "field only" if v[0] == "field" else f"{v[0]:g}/{v[1]}"


def phase(log, name):
    m = re.search(r"^\s*" + re.escape(name) + r"\s+([\d.]+)\s+([\d.]+)", log, re.M)
    return float(m.group(2)) if m else 0.0


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--exe", default=os.path.join(ROOT, "build", "px-hpc"))
    ap.add_argument("--out", default="bench-dipoles")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--ranks", type=int, default=1)
    ap.add_argument("--cutoffs", type=float, nargs="+", default=[2.0, 2.5, 3.0])
    ap.add_argument("--update-every", nargs="+", default=["1", "auto"])
    ap.add_argument("--fraction", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--general", action="store_true",
                    help="the general pair form (a coil without current in the field)")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    variants = [None] + ([("field", None)] if a.general else []) + [
        (c, k) for c in a.cutoffs for k in a.update_every]
    cases = {v: variant_case(a.out, v, a.fraction, a.general) for v in variants}
    rows = {v: [] for v in variants}
    for rep in range(a.repeats):
        for v in variants:
            cmd = ([] if a.ranks == 1 else ["mpiexec", "-n", str(a.ranks)]) + [
                a.exe, cases[v], "--output",
                os.path.join(a.out, "run-" + variant_name(v).replace(" ", "-")),
                "--set", f"run.steps={a.steps}", "--set", "output.checkpoint_at_end=false"]
            p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               env=ENV)
            if p.returncode != 0:
                raise SystemExit(p.stdout[-3000:])
            loop = float(re.search(r"in ([\d.]+) s", p.stdout.split("done:")[-1]).group(1))
            rows[v].append((loop, phase(p.stdout, "contacts"), phase(p.stdout, "magnetic forces"),
                            phase(p.stdout, "neighbour search")))
    print(f"dem-bed 100k, {a.steps} steps, {a.ranks} rank(s), median of {a.repeats} "
          f"(max over ranks of each phase), {'general' if a.general else 'parallel-moment'} form")
    print(f"{'cutoff/hold':>12} {'loop s':>8} {'contacts s':>11} {'dipoles s':>10} {'ratio':>7} "
          f"{'neighbour s':>12}")
    field = ("field", None)
    coil = statistics.median(r[2] for r in rows[field]) if field in rows else 0.0
    if coil:
        print(f"(dipoles = the magnetic phase less the {coil:.2f} s of the coil's magnetophoresis "
              f"in the field-only run)")
    for v in variants:
        med = [statistics.median(r[k] for r in rows[v]) for k in range(4)]
        if v is not None and v != field:
            med[2] -= coil
        ratio = med[2] / med[1] if med[1] > 0 else 0.0
        print(f"{variant_name(v):>12} {med[0]:>8.2f} {med[1]:>11.2f} {med[2]:>10.2f} "
              f"{ratio:>7.2f} {med[3]:>12.2f}")


if __name__ == "__main__":
    main()
