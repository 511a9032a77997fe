#!/usr/bin/env python3
"""A checkpoint write that fails (full disk) at 1 and 2 ranks (issue 14): every rank stops
together with exit code 6 and one message naming the file and the cause; the previous
checkpoint stays the newest complete one, the incomplete file is removed, and `--restart latest`
continues from it. The full disk is /dev/full (writes fail with ENOSPC) behind the name of the
checkpoint file being written (its .tmp).

usage: check_full_disk.py MPIEXEC PX_HPC SOURCE_DIR WORK_DIR"""
import os
import shutil
import subprocess
import sys

from checks import check, finish  # tests/io/checks.py

mpiexec, exe, src, work = sys.argv[1:5]
case = os.path.join(src, "cases", "tests", "frames-dem.toml")


for np in (1, 2):
    out = os.path.join(work, f"np{np}")
    shutil.rmtree(out, ignore_errors=True)
    ck = os.path.join(out, "checkpoints")
    os.makedirs(ck)
    os.symlink("/dev/full", os.path.join(ck, "checkpoint_0000000020.h5.tmp"))
    base = [mpiexec, "-n", str(np), exe, case, "--output", out, "--set", "parallel.ranks=[0,1,1]",
            "--set", "output.checkpoint_every=10"]
    try:
        r = subprocess.run(base + ["--set", "run.steps=30"], capture_output=True, text=True,
                           timeout=120)
    except subprocess.TimeoutExpired:
        check(False, f"{np} rank(s): the run hangs after the failed write")
        continue
    text = r.stdout + r.stderr
    check(r.returncode == 6, f"{np} rank(s): exit code 6 (got {r.returncode})")
    check("output failed: cannot write checkpoint" in text and "checkpoint_0000000020.h5.tmp" in text
          and "bytes free" in text, f"{np} rank(s): the message names the file and the cause")
    check(text.count("output failed") == 1, f"{np} rank(s): one message, from rank 0")
    check(not any(s in text for s in ("Segmentation", "MPI_ABORT", "internal error")),
          f"{np} rank(s): no crash, no abort")
    left = sorted(os.listdir(ck))
    check(left == ["checkpoint_0000000010.h5"],
          f"{np} rank(s): the step-10 checkpoint is the newest, the incomplete one is gone ({left})")
    rows = open(os.path.join(out, "diagnostics.csv")).read().split()
    r2 = subprocess.run(base + ["--restart", "latest", "--set", "run.steps=30"],
                        capture_output=True, text=True, timeout=120)
    check(r2.returncode == 0 and "at step 10" in r2.stdout,
          f"{np} rank(s): --restart latest continues from step 10 (rc {r2.returncode})")
    steps = [int(l.split(",")[0]) for l in open(os.path.join(out, "diagnostics.csv")).read().split()[1:]]
    check(steps == sorted(set(steps)) and steps[-1] == 30,
          f"{np} rank(s): diagnostics.csv continues without gaps or repeats ({len(rows)} -> "
          f"{len(steps) + 1} lines)")
finish()
