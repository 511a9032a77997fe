"""Checks of jobs/join_outputs.py (run by CTest as join_outputs): a run stopped by a signal at
step 25 (off the 10-step sampling grid, its stop row not written) and continued into another
folder. The continuation's restart row (step 25) is dropped, a CSV whose continuation starts
later (a bubble found at step 33) keeps its first row, and the frames of both are linked."""
import os
import subprocess
import sys
import tempfile
import unittest

JOBS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "jobs")


def write(path, header, steps):
    with open(path, "w") as f:
        f.write(header + "\n")
        for s in steps:
            f.write(f"{s},{s * 0.1}\n")


class Join(unittest.TestCase):
    def test_rows_by_restart_step(self):
        with tempfile.TemporaryDirectory() as d:
            a, b, out = (os.path.join(d, n) for n in ("a", "b", "joined"))
            for o in (a, b):
                os.makedirs(os.path.join(o, "frames"))
            write(os.path.join(a, "probes.csv"), "step,time", [0, 10, 20])
            write(os.path.join(b, "probes.csv"), "step,time", [25, 30, 40])
            write(os.path.join(a, "bubbles.csv"), "step,time", [12, 18])
            write(os.path.join(b, "bubbles.csv"), "step,time", [33, 37])
            for o, s in ((a, 20), (b, 40)):
                open(os.path.join(o, "frames", f"frame_{s:09d}.h5"), "w").close()
            p = subprocess.run([sys.executable, os.path.join(JOBS, "join_outputs.py"), "--into",
                                out, a, b], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)
            self.assertEqual(p.returncode, 0, p.stdout)
            self.assertIn("restart steps: [25]", p.stdout)

            def steps(name):
                with open(os.path.join(out, name)) as f:
                    return [int(line.split(",")[0]) for line in f.readlines()[1:]]
            self.assertEqual(steps("probes.csv"), [0, 10, 20, 30, 40])
            self.assertEqual(steps("bubbles.csv"), [12, 18, 33, 37])
            self.assertEqual(sorted(os.listdir(os.path.join(out, "frames"))),
                             ["frame_000000020.h5", "frame_000000040.h5"])

    def test_headers_must_agree(self):
        with tempfile.TemporaryDirectory() as d:
            a, b = os.path.join(d, "a"), os.path.join(d, "b")
            os.makedirs(a), os.makedirs(b)
            write(os.path.join(a, "probes.csv"), "step,time", [0])
            write(os.path.join(b, "probes.csv"), "step,t", [5])
            p = subprocess.run([sys.executable, os.path.join(JOBS, "join_outputs.py"), "--into",
                                os.path.join(d, "j"), a, b], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
            self.assertNotEqual(p.returncode, 0)
            self.assertIn("headers differ", p.stdout)


if __name__ == "__main__":
    unittest.main()
