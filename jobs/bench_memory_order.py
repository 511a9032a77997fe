#!/usr/bin/python3
"""Memory order benchmark (docs/performance.md, "Memory order: the spatial sort"): dem-bed 100k
as filled (ids in lattice order) and with the rows of its bed file shuffled (a well-mixed bed:
px-hpc numbers particles in file order, so the ids lose all spatial order), each run with
neighbor.sort = "id" and "spatial", alternating, pinned to one core.

  bench_memory_order.py [--exe build/px-hpc] [--out DIR] [--reps 3] [--seed 1]

Prints the contacts phase and the loop time of every run and the medians per configuration.
The bed file must exist (jobs/bench_dem_bed.py unpacks it into cases/bench/beds/).
"""
import argparse
import os
import re
import statistics
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASE = os.path.join(ROOT, "cases", "bench", "dem-bed-100k.toml")
BED = os.path.join(ROOT, "cases", "bench", "beds", "n100k.data")


def shuffled_bed(out_dir, seed):
    """The bed file with the rows of its Atoms section in a random order (numpy, `seed`)."""
    import numpy as np
    lines = open(BED).readlines()
    start = next(k for k, l in enumerate(lines) if l.startswith("Atoms")) + 2
    end = start
    while end < len(lines) and len(lines[end].split()) >= 7:
        end += 1
    body = lines[start:end]
    perm = np.random.default_rng(seed).permutation(len(body))
    path = os.path.join(out_dir, "n100k-shuffled.data")
    with open(path, "w") as f:
        f.writelines(lines[:start] + [body[k] for k in perm] + lines[end:])
    case = os.path.join(out_dir, "dem-bed-100k-shuffled.toml")
    with open(CASE) as f:
        text = f.read()
    assert 'path = "beds/n100k.data"' in text
    with open(case, "w") as f:
        f.write(text.replace('path = "beds/n100k.data"', f'path = "{path}"'))
    return case


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--exe", default=os.path.join(ROOT, "build", "px-hpc"))
    ap.add_argument("--out", default=os.path.join(ROOT, "build", "bench-memory-order"))
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    beds = {"lattice": CASE, "shuffled": shuffled_bed(a.out, a.seed)}
    rows = {}
    for rep in range(a.reps):
        for bed, case in beds.items():
            for sort in ("id", "spatial"):
                out = os.path.join(a.out, f"{bed}-{sort}")
                log = subprocess.run(
                    ["taskset", "-c", "1", a.exe, case, "--output", out,
                     "--set", f'neighbor.sort="{sort}"'],
                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, check=True).stdout
                contacts = float(re.search(r"^\s*contacts\s+([\d.]+)", log, re.M).group(1))
                neighbour = float(re.search(r"^\s*neighbour search\s+([\d.]+)", log, re.M).group(1))
                loop = float(re.search(r"in ([\d.]+) s loop time", log).group(1))
                rows.setdefault((bed, sort), []).append((contacts, neighbour, loop))
                print(f"{rep} {bed:>8} {sort:>7}: contacts {contacts:.3f} s, neighbour "
                      f"{neighbour:.3f} s, loop {loop:.3f} s", flush=True)
    print("median: bed, sort, contacts [s], neighbour [s], loop [s]")
    for (bed, sort), r in rows.items():
        med = [statistics.median(x[k] for x in r) for k in range(3)]
        print(f"{bed:>8} {sort:>7} {med[0]:.2f} {med[1]:.3f} {med[2]:.2f}")


if __name__ == "__main__":
    main()
