"""Checks of jobs/gravity_scenes.py on inputs with known answers (run by CTest as
gravity_scene_evaluator): the contact alignment of a chain along z (|cos| = 1) and of a square
layer (0), and the zero-g verdicts on two made-up frames: the susceptible beads sink and the
others rise past them (the checks pass, exit 0), or the other way round (they fail, exit 1)."""
import os
import subprocess
import sys
import tempfile
import unittest

import h5py
import numpy as np

JOBS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "jobs")
sys.path.insert(0, JOBS)
import gravity_scenes as gs  # noqa: E402

CASE = """
[run]
dt = 1.0e-3
[domain]
size = [0.02, 0.02, 0.1]
[[particles]]
name = "yellow"
[[particles]]
name = "black"
[[timeline]]
parameter = "field_factor"
type = "constant"
start = 0.0
end = 0.5
parameters = [0.0]
[[timeline]]
parameter = "field_factor"
type = "constant"
start = 0.5
end = 1.0
parameters = [1.0]
[[timeline]]
parameter = "gravity_z"
type = "constant"
start = 0.5
end = 1.0
parameters = [0.0]
"""


def write_frame(out, step, z_yellow, z_black):
    n = len(z_yellow) + len(z_black)
    x = np.zeros((n, 3))
    x[:, 0] = np.linspace(0.004, 0.016, n)  # clear of the side walls
    x[:, 1] = 0.01
    x[:, 2] = np.concatenate([z_yellow, z_black])
    with h5py.File(os.path.join(out, "frames", f"frame_{step:09d}.h5"), "w") as h:
        p = h.create_group("particles")
        p["id"] = np.arange(n)
        p["type"] = np.array([0] * len(z_yellow) + [1] * len(z_black))
        p["position"] = x
        p["radius"] = np.full(n, 1e-4)


class GravityScenes(unittest.TestCase):
    def test_alignment_of_a_chain_and_of_a_layer(self):
        r = np.full(5, 1e-3)
        chain = np.array([[0, 0, 2e-3 * k] for k in range(5)], float)
        n, cos = gs.aligned_contacts(chain, r)
        self.assertEqual(n, 4)
        self.assertAlmostEqual(cos, 1.0, places=12)
        layer = np.array([[2e-3 * i, 2e-3 * j, 0] for i in range(3) for j in range(3)], float)
        n, cos = gs.aligned_contacts(layer, np.full(9, 1e-3))
        self.assertEqual(n, 12)  # 6 along x, 6 along y; the diagonals are 1.41 apart
        self.assertAlmostEqual(cos, 0.0, places=12)

    def run_scene(self, sink):
        with tempfile.TemporaryDirectory() as out:
            os.makedirs(os.path.join(out, "frames"))
            case = os.path.join(out, "case.toml")
            with open(case, "w") as f:
                f.write(CASE)
            low, high = np.linspace(0.005, 0.02, 10), np.linspace(0.05, 0.08, 10)
            write_frame(out, 400, low, high)  # t = 0.4 s: before the switch
            if sink:  # the black beads packed low, the yellow ones above them
                write_frame(out, 900, high, low)
            else:
                write_frame(out, 900, low, high + 0.01)
            return subprocess.run([sys.executable, os.path.join(JOBS, "gravity_scenes.py"), out,
                                   "--case", case], capture_output=True, text=True)

    def test_zero_g_verdicts(self):
        ok = self.run_scene(True)
        self.assertEqual(ok.returncode, 0, ok.stdout + ok.stderr)
        self.assertIn("yes  the susceptible beads end lower", ok.stdout)
        bad = self.run_scene(False)
        self.assertEqual(bad.returncode, 1, bad.stdout + bad.stderr)
        self.assertIn("NO   most non-magnetic beads left the bed", bad.stdout)


if __name__ == "__main__":
    unittest.main()
