#!/usr/bin/env python3
"""Restart files whose per-rank counts disagree (issue 14) are refused at 2 ranks with one
message, never a hang. A checkpoint of a 2-rank run is edited with h5py (and its CRC and size
in the px-hpc header rewritten, so only the counts are wrong):
  1. dem/type.count moves a particle from one rank's block to the other's (sums still agree): the
     per-rank counts of two particle fields disagree on both ranks;
  2. dem/x.count says one particle more than dem/x holds;
  3. dem/ghost_channel_count of rank 0 claims one more ghost than its send list holds.

usage: check_restart_counts.py MPIEXEC PX_HPC SOURCE_DIR WORK_DIR"""
import os
import shutil
import struct
import subprocess
import sys
import zlib

import h5py
import numpy as np

from checks import check, finish  # tests/io/checks.py

mpiexec, exe, src, work = sys.argv[1:5]
case = os.path.join(src, "cases", "tests", "frames-dem.toml")


def reseal(path):
    """Rewrite size and CRC-32 of the px-hpc header (bytes 16-24 and 24-28; 24-32 summed as 0)."""
    data = bytearray(open(path, "rb").read())
    data[16:24] = struct.pack("<Q", len(data))
    zeroed = bytes(data[:24]) + b"\0" * 8 + bytes(data[32:])
    data[24:28] = struct.pack("<I", zlib.crc32(zeroed) & 0xFFFFFFFF)
    open(path, "wb").write(bytes(data))


def px(out, *extra):
    return [mpiexec, "-n", "2", exe, case, "--output", out, "--set", "parallel.ranks=[0,1,1]",
            *extra]


out = os.path.join(work, "run")
shutil.rmtree(out, ignore_errors=True)
r = subprocess.run(px(out, "--set", "run.steps=10"), capture_output=True, text=True, timeout=120)
check(r.returncode == 0, f"the 2-rank run writes its checkpoint (rc {r.returncode})")
good = os.path.join(out, "checkpoints", "checkpoint_0000000010.h5")


def edit_type_count(f):
    c = f["dem/type.count"][...]
    a, b = (0, 1) if c[1] > 0 else (1, 0)  # one particle from the rank that has some
    c[a] += 1
    c[b] -= 1
    f["dem/type.count"][...] = c


def edit_x_count(f):
    c = f["dem/x.count"][...]
    c[1] += 1
    f["dem/x.count"][...] = c


def edit_ghost_count(f):
    c = f["dem/ghost_channel_count"][...]
    n0 = int(f["dem/ghost_channel_count.count"][0])
    k = int(np.argmax(c[:n0]))  # rank 0's busiest channel
    c[k] += 1
    f["dem/ghost_channel_count"][...] = c


for name, edit, want in (("type counts", edit_type_count, "per-rank counts disagree"),
                         ("x counts", edit_x_count, "per-rank counts"),
                         ("ghost counts", edit_ghost_count, "ghost channel counts of rank 0")):
    bad = os.path.join(work, f"bad-{name.replace(' ', '-')}.h5")
    shutil.copy(good, bad)
    with h5py.File(bad, "r+") as f:
        edit(f)
    reseal(bad)
    try:
        r = subprocess.run(px(out, "--restart", bad, "--set", "run.steps=20"), capture_output=True,
                           text=True, timeout=60)
    except subprocess.TimeoutExpired:
        check(False, f"{name}: the restart hangs")
        continue
    text = r.stdout + r.stderr
    check(r.returncode == 2 and want in text and text.count("input error") == 1,
          f"{name}: refused with exit 2 and one message naming it (rc {r.returncode})\n"
          + (text[-1500:] if r.returncode != 2 or want not in text else ""))
finish()
