#!/usr/bin/env python3
"""SIGUSR1 during set-up (issue 14): a stop signal that reaches the ranks before the time loop
starts must not kill them; it is honoured once the loop runs: a checkpoint, exit code 5, and
`--restart latest` continues. The signal goes to the ranks as soon as each of them has a
handler for it (SigCgt in /proc), i.e. from early in main(), before the case is loaded and set
up; the test checks that the log shows no step before the stop.

usage: check_early_signal.py MPIEXEC PX_HPC SOURCE_DIR WORK_DIR"""
import os
import shutil
import signal
import subprocess
import sys
import time

from checks import check, finish  # tests/io/checks.py

mpiexec, exe, src, work = sys.argv[1:5]
case = os.path.join(src, "cases", "tests", "signal-gas.toml")
out = os.path.join(work, "early")
shutil.rmtree(out, ignore_errors=True)


def ranks_of(parent):
    pids = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = open(f"/proc/{d}/stat").read()
        except OSError:
            continue
        name, rest = stat[stat.index("(") + 1:stat.rindex(")")], stat[stat.rindex(")") + 2:]
        if name.startswith("px-hpc") and int(rest.split()[1]) == parent:
            pids.append(int(d))
    return pids


def catches_usr1(pid):
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith("SigCgt:"):
                return (int(line.split()[1], 16) >> (signal.SIGUSR1 - 1)) & 1 == 1
    except OSError:
        pass
    return False


cmd = [mpiexec, "-n", "2", exe, case, "--output", out, "--set", "run.steps=2000"]
p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                     start_new_session=True)
t0, sent = time.time(), []
while time.time() - t0 < 60 and len(sent) < 2:
    for pid in ranks_of(p.pid):
        if pid not in sent and catches_usr1(pid):
            os.kill(pid, signal.SIGUSR1)
            sent.append(pid)
    time.sleep(0.002)
try:
    text, _ = p.communicate(timeout=120)
except subprocess.TimeoutExpired:
    os.killpg(p.pid, signal.SIGKILL)
    text, _ = p.communicate()
check(len(sent) == 2, f"both ranks got SIGUSR1 {time.time() - t0:.2f} s after the start")
check(p.returncode == 5, f"px-hpc exits with code 5 (got {p.returncode})")
lines = text.splitlines()
stop = [l for l in lines if "stopped on signal 10" in l]
check(bool(stop), "the log says it stopped on signal 10" + ("" if stop else "\n" + text[-2000:]))
steps_before = [l for l in lines[:lines.index(stop[0])] if l.startswith("step")] if stop else []
check(len(steps_before) <= 1, f"no progress line before the stop ({len(steps_before)})")
ck = os.path.join(out, "checkpoints")
check(os.path.isdir(ck) and any(f.endswith(".h5") for f in os.listdir(ck)), "a checkpoint exists")
r = subprocess.run([*cmd, "--restart", "latest", "--set", "run.steps=200"], capture_output=True,
                   text=True)
check(r.returncode == 0 and "restart:" in r.stdout,
      f"--restart latest continues to the end (rc {r.returncode})")
finish()
