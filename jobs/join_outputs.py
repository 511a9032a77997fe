#!/usr/bin/python3
"""Join the output folders of one run continued by restarts into one folder, as if it had run
straight through (for the analysis scripts, which read one OUT).

  join_outputs.py --into DIR OUT1 OUT2 [OUT3 ...]

A restart with another --output writes its CSVs from the restart step on into its own folder.
Each OUTk holds the run from its restart step. A continuation's first row is the restart
state again, written at the restart step, which need not lie on the sampling grid (a run
stopped by a signal restarts from wherever it stopped): so the rows of OUTk up to that step are
kept and OUT(k+1) gives the rows after it. The restart step is the earliest first row of
OUT(k+1)'s CSVs. Every CSV that all folders have is joined (headers
must agree); the frames of all folders are linked into DIR/frames (later folders win a clash).
"""
import argparse
import glob
import os
import sys


def first_step(path):
    with open(path) as f:
        f.readline()
        line = f.readline()
    return int(line.split(",", 1)[0]) if line else None


def restart_step(out):
    """A continuation's restart step: the earliest first row of its CSVs (diagnostics.csv and
    probes.csv write the restart state there)."""
    steps = [first_step(p) for p in glob.glob(os.path.join(out, "*.csv"))]
    steps = [s for s in steps if s is not None]
    if not steps:
        raise SystemExit(f"{out}: no CSV rows")
    return min(steps)


def join_csv(name, outs, restarts, into):
    paths = [os.path.join(o, name) for o in outs]
    heads = []
    for p in paths:
        with open(p) as f:
            heads.append(f.readline())
    if any(h != heads[0] for h in heads):
        raise SystemExit(f"{name}: the folders' headers differ")
    after = [None] + restarts  # a folder's rows after its own restart step
    until = restarts + [None]  # and up to the next folder's
    counts = []
    with open(os.path.join(into, name), "w") as out:
        out.write(heads[0])
        for p, lo, hi in zip(paths, after, until):
            n = 0
            with open(p) as f:
                f.readline()
                for line in f:
                    step = int(line.split(",", 1)[0])
                    if (lo is None or step > lo) and (hi is None or step <= hi):
                        out.write(line)
                        n += 1
            counts.append(n)
    return counts


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--into", required=True)
    ap.add_argument("outs", nargs="+", help="the folders in run order")
    a = ap.parse_args()
    if len(a.outs) < 2:
        raise SystemExit("give at least two folders")
    os.makedirs(os.path.join(a.into, "frames"), exist_ok=True)
    names = set.intersection(*[{os.path.basename(p) for p in glob.glob(os.path.join(o, "*.csv"))}
                               for o in a.outs])
    restarts = [restart_step(o) for o in a.outs[1:]]
    print("restart steps:", restarts)
    for name in sorted(names):
        print(name, "rows per folder:", join_csv(name, a.outs, restarts, a.into))
    n = 0
    for o in a.outs:
        for f in sorted(glob.glob(os.path.join(o, "frames", "frame_*.h5"))):
            dst = os.path.join(a.into, "frames", os.path.basename(f))
            if os.path.lexists(dst):
                os.remove(dst)
            os.symlink(os.path.abspath(f), dst)
            n += 1
    print(n, "frames linked")
    return 0


if __name__ == "__main__":
    sys.exit(main())
