"""Shared by the tests/io scripts: one `ok`/`FAIL` line per check (CTest's fail pattern is
"FAIL "), and the exit code from them."""
import sys

failures = []


def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what, flush=True)
    if not ok:
        failures.append(what)


def finish():
    sys.exit(1 if failures else 0)
