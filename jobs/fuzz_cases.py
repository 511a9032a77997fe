#!/usr/bin/env python3
"""Fuzz harness for the case loader and the set-up (issue 14; results in docs/verification.md).

usage: jobs/fuzz_cases.py [--exe build/px-hpc] [--mpiexec mpirun] [--n 400] [--seed 1]
                          [--run-every 10] [--out build/fuzz]

Each trial takes a shipped case file (cases/**/*.toml, the error-path cases included) and
applies 1-3 random mutations of its TOML text: a number replaced by an extreme or invalid value
(0, -1, 1e300, -1e300, 1e-300, nan, inf, 2^63, a string, an array), a key deleted or misspelt, a
line duplicated or deleted, a table header renamed, the file truncated at a random byte, or a
particle file it names replaced by a mutated copy (nan, duplicate ids, huge or tiny sizes, torn
rows; 30 % of the trials are a small case around the repository's bed file, as LAMMPS data or
CSV, whose file is mutated). It then runs `px-hpc CASE --check` at 1 rank (every --run-every-th trial: at 2 ranks,
and a run of 5 steps when --check accepts the case).

Allowed outcomes: exit 0 (valid), 2 (input error: one message naming a key, file or line),
3 (a watchdog stopped the run), 6 (output could not be written). Anything else is a finding:
exit 4 (internal error), a signal (segfault, abort), MPI_ABORT, a PETSc error trace, or a hang
(over 60 s). Findings are kept in OUT/findings/ with their case text and output. Prints a table
of outcomes; exits 1 if there was any finding.
"""
import argparse
import collections
import glob
import os
import random
import re
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# the case of a particle-file trial (30 % of them): a 4 x 2 x 10 mm box around small-bed.data
FILE_CASE = os.path.join(ROOT, "cases", "tests", "file-bed.toml")
VALUES = ["0", "-1", "1e300", "-1e300", "1e-300", "nan", "inf", "-inf", "9223372036854775807",
          "-9223372036854775808", "\"text\"", "[]", "[1, 2]", "true", "1e12", "0.5", "1e-12"]
NUM = re.compile(r"(?<![\w.\"-])-?\d+(\.\d*)?([eE][-+]?\d+)?(?![\w.\"])")


def mutate_text(rng, text):
    lines = text.split("\n")
    kind = rng.choice(["value", "value", "value", "delete-key", "misspell", "dup-line",
                       "del-line", "table", "truncate"])
    if kind == "truncate":
        return text[:rng.randrange(len(text) + 1)], kind
    idx = [k for k, l in enumerate(lines) if l.strip() and not l.lstrip().startswith("#")]
    if not idx:
        return text, kind
    k = rng.choice(idx)
    line = lines[k]
    if kind == "value":
        nums = list(NUM.finditer(line))
        if nums:
            m = rng.choice(nums)
            line = line[:m.start()] + rng.choice(VALUES) + line[m.end():]
        elif "=" in line:
            key = line.split("=", 1)[0]
            line = key + "= " + rng.choice(VALUES)
    elif kind == "delete-key" and "=" in line:
        line = ""
    elif kind == "misspell" and "=" in line:
        key, rest = line.split("=", 1)
        key = key.strip()
        if len(key) > 2:
            p = rng.randrange(len(key) - 1)
            key = key[:p] + key[p + 1] + key[p] + key[p + 2:]
        line = key + " =" + rest
    elif kind == "dup-line":
        lines.insert(k, line)
    elif kind == "del-line":
        line = ""
    elif kind == "table" and line.strip().startswith("["):
        line = line.replace("]", "x]", 1)
    lines[k] = line
    return "\n".join(lines), kind


def mutate_particle_file(rng, path, fmt):
    text = open(path).read().split("\n")
    rows = [k for k, l in enumerate(text) if l.strip() and l.strip()[0] in "0123456789-"]
    if not rows:
        return "\n".join(text), "none"
    k = rng.choice(rows)
    words = text[k].replace(",", " ").split()
    kind = rng.choice(["nan", "dup", "huge", "tiny", "torn", "neg"])
    if kind == "nan":
        words[rng.randrange(len(words))] = "nan"
    elif kind == "dup" and len(rows) > 1:
        words[0] = text[rows[0]].replace(",", " ").split()[0]
    elif kind == "huge":
        words[rng.randrange(len(words))] = "1e300"
    elif kind == "tiny":
        words[rng.randrange(len(words))] = "1e-300"
    elif kind == "torn":
        words = words[:max(1, len(words) // 2)]
    elif kind == "neg":
        words[rng.randrange(len(words))] = "-1"
    text[k] = (", " if fmt == "csv" else " ").join(words)
    return "\n".join(text), "particle-" + kind


def classify(rc, out):
    if rc == "hang":
        return "hang"
    if re.search(r"Segmentation|MPI_ABORT|PETSC ERROR|internal error|Traceback|terminate called",
                 out):
        return f"crash (exit {rc})"
    return {0: "ok", 2: "input error", 3: "watchdog stop", 5: "stopped", 6: "output error"}.get(
        rc, f"exit {rc}")


def run(cmd, timeout=60):
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        return p.returncode, p.stdout + p.stderr
    except subprocess.TimeoutExpired as e:
        return "hang", str(e.stdout or "") + str(e.stderr or "")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--exe", default=os.path.join(ROOT, "build", "px-hpc"))
    ap.add_argument("--mpiexec", default="mpirun")
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--run-every", type=int, default=5)
    ap.add_argument("--out", default=os.path.join(ROOT, "build", "fuzz"))
    a = ap.parse_args()
    rng = random.Random(a.seed)
    cases = sorted(glob.glob(os.path.join(ROOT, "cases", "**", "*.toml"), recursive=True))
    shutil.rmtree(a.out, ignore_errors=True)
    os.makedirs(os.path.join(a.out, "findings"))
    table = collections.Counter()
    kinds = collections.Counter()
    findings = 0
    bed = os.path.join(os.path.dirname(FILE_CASE), "small-bed.data")
    for trial in range(a.n):
        d = os.path.join(a.out, f"t{trial}")
        os.makedirs(d)
        desc = []
        if rng.random() < 0.3:  # a particle-file case: the repository's small bed, or it as CSV
            src = os.path.join(d, "file-bed.toml")
            fmt = rng.choice(["lammps-data", "csv"])
            pf = os.path.join(d, "bed.data" if fmt == "lammps-data" else "bed.csv")
            rows = [l.split() for l in open(bed).read().split("\n")]
            atoms = [r for r in rows if len(r) == 7 and r[0].isdigit()]
            body = (open(bed).read() if fmt == "lammps-data" else
                    "\n".join(f"{r[4]}, {r[5]}, {r[6]}, {r[2]}, 0.1, 0, 0" for r in atoms) + "\n")
            open(pf, "w").write(body)
            if rng.random() < 0.8:
                body, kd = mutate_particle_file(rng, pf, "csv" if fmt == "csv" else "data")
                desc.append(kd)
                open(pf, "w").write(body)
            text = open(FILE_CASE).read().replace('"lammps-data"', f'"{fmt}"').replace(
                '"small-bed.data"', f'"{os.path.basename(pf)}"')
        else:
            src = rng.choice(cases)
            text = open(src).read()
        # particle files named by a shipped case are copied next to it (and maybe mutated)
        for m in re.finditer(r'path\s*=\s*"([^"]+)"', text if not src.startswith(d) else ""):
            rel = m.group(1)
            pf = os.path.join(os.path.dirname(src), rel)
            if not os.path.exists(pf) or os.path.getsize(pf) > 2_000_000:
                continue
            dst = os.path.join(d, os.path.basename(rel))
            fmt = "csv" if rel.endswith(".csv") else "data"
            if rng.random() < 0.5:
                body, kd = mutate_particle_file(rng, pf, fmt)
                desc.append(kd)
                open(dst, "w").write(body)
            else:
                shutil.copy(pf, dst)
            text = text.replace(f'"{rel}"', f'"{os.path.basename(rel)}"')
        # shipped cases: 1-3 text mutations; particle-file trials: their file is the target,
        # the case text is mutated in 30 % of them
        for _ in range(rng.randint(1, 3) if not src.startswith(d) or rng.random() < 0.3 else 0):
            text, kd = mutate_text(rng, text)
            desc.append(kd)
        for kd in desc:
            kinds[kd] += 1
        case = src if src.startswith(d) else os.path.join(d, os.path.basename(src))
        open(case, "w").write(text)
        np = 2 if trial % a.run_every == 0 else 1
        base = [a.mpiexec, "-np", str(np), "--oversubscribe", a.exe, case, "--output",
                os.path.join(d, "out")]
        rc, out = run(base + ["--check"])
        verdict = classify(rc, out)
        table[("check", np, verdict)] += 1
        if np == 2 and rc == 0:
            rc2, out2 = run(base + ["--set", "run.steps=5"] if "end_time" not in text else
                            base + ["--set", "run.end_time=1e-9"])
            v2 = classify(rc2, out2)
            table[("run 5 steps", 2, v2)] += 1
            if v2 not in ("ok", "input error", "watchdog stop", "output error"):
                verdict, out = v2, out2
        if verdict not in ("ok", "input error", "watchdog stop", "output error"):
            findings += 1
            fd = os.path.join(a.out, "findings", f"t{trial}")
            shutil.copytree(d, fd, dirs_exist_ok=True)
            open(os.path.join(fd, "output.txt"), "w").write(f"{' '.join(desc)}\n{out}")
            print(f"FINDING trial {trial} ({os.path.relpath(src, ROOT)}; {', '.join(desc)}): "
                  f"{verdict}\n{out[-800:]}", flush=True)
        else:
            shutil.rmtree(d)
    print(f"\n{a.n} mutated cases from {len(cases)} case files, seed {a.seed}")
    print("| stage | ranks | outcome | trials |\n|---|---|---|---|")
    for (stage, np, v), n in sorted(table.items()):
        print(f"| {stage} | {np} | {v} | {n} |")
    print("mutations: " + ", ".join(f"{k} {n}" for k, n in sorted(kinds.items())))
    print(f"findings: {findings}")
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
