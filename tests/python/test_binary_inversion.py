"""Checks of jobs/binary_inversion.py on inputs with known answers (run by CTest as
binary_inversion_evaluator):
- the criterion for two species of the same diameter: their beds are alike when their effective
  densities are, so the pull that inverts them is f_m = (rho_other - rho_mag) g exactly, and K* =
  f_m mu0 / chi_eff; a susceptible species that is already the denser one is refused;
- the analysis of made-up profiles.csv files: the mean heights per type, the segregation s, its
  zero crossing between the factors (linear), and the verdicts (exit 0 when the susceptible
  species is on top at f <= 0.5 and below at f >= 2, exit 1 when not)."""
import math
import os
import subprocess
import sys
import tempfile
import unittest

JOBS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "jobs")
sys.path.insert(0, JOBS)
import binary_inversion as bi  # noqa: E402

CASE = """
[run]
dt = 1.0e-3
end_time = 10.0
[[particles]]
name = "yellow"
density = 1160.0
diameter = 2.25e-3
[[particles]]
name = "black"
density = 1114.0
diameter = 2.25e-3
susceptibility = 0.264
[fluid]
density = 998.9
viscosity = 1.0e-3
[fluid.inlet]
velocity = 0.0226
[coupling]
drag = "di-felice"
"""


def case_dict(text):
    import tomllib
    return tomllib.loads(text)


def write_profiles(path, z_black, z_yellow, n=100):
    """Two layers per species at the given mean heights (half of each type a layer 1 mm above and
    half 1 mm below), at t = 0 (a different state, outside the window) and t = 9, 10 s."""
    with open(path, "w") as f:
        f.write("step,time,layer,z_centre,count_total,fraction_type0,fraction_type1\n")
        f.write("0,0,0,0.05,200,0.5,0.5\n")
        for step, t in ((9000, 9.0), (10000, 10.0)):
            k = 0
            for z, frac_yellow in ((z_yellow - 1e-3, 1.0), (z_yellow + 1e-3, 1.0),
                                   (z_black - 1e-3, 0.0), (z_black + 1e-3, 0.0)):
                f.write(f"{step},{t},{k},{z!r},{n // 2},{frac_yellow},{1 - frac_yellow}\n")
                k += 1


class Criterion(unittest.TestCase):
    def test_same_diameter_inverts_at_the_density_difference(self):
        c = case_dict(CASE)
        cr = bi.criterion(c)
        chi = 0.264 / (1 + 0.264 / 3)
        fm = (1160.0 - 1114.0) * 9.81
        self.assertAlmostEqual(cr["fm"] / fm, 1.0, delta=1e-9)
        self.assertAlmostEqual(cr["K"] / (fm * 4e-7 * math.pi / chi), 1.0, delta=1e-9)
        # at K* the susceptible bed has the other's voidage (same law, same weight)
        self.assertAlmostEqual(cr["eps_mag_at_K"], cr["eps_other"], delta=1e-9)

    def test_a_denser_susceptible_species_is_refused(self):
        c = case_dict(CASE.replace("density = 1114.0", "density = 1200.0"))
        with self.assertRaises(SystemExit) as e:
            bi.criterion(c)
        self.assertIn("below already", str(e.exception))


class Analysis(unittest.TestCase):
    def run_script(self, heights):
        with tempfile.TemporaryDirectory() as d:
            case = os.path.join(d, "c.toml")
            with open(case, "w") as f:
                f.write(CASE)
            for fac, (zb, zy) in heights.items():
                os.makedirs(os.path.join(d, "out", f"f{fac:g}"))
                write_profiles(os.path.join(d, "out", f"f{fac:g}", "profiles.csv"), zb, zy)
            p = subprocess.run([sys.executable, os.path.join(JOBS, "binary_inversion.py"),
                                "--out", os.path.join(d, "out"), "--case", case, "--analyse",
                                "--window", "2", "--factors"] + [f"{f:g}" for f in heights],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            return p.returncode, p.stdout

    def test_crossing_and_verdicts(self):
        # s = 2 (zb - zy) / (zb + zy): +2/3, +0.2, -0.2, -2/3 at f = 0, 0.5, 1, 2
        rc, out = self.run_script({0: (0.02, 0.01), 0.5: (0.012, 0.0098181818181818),
                                   1: (0.0098181818181818, 0.012), 2: (0.01, 0.02)})
        self.assertEqual(rc, 0, out)
        self.assertIn("| 0 | 0.000e+00 | 20.00 | 10.00 | +0.667 | 2 |", out)
        self.assertIn("measured inversion: K = 0.750 K*", out)

    def test_no_inversion_fails(self):
        rc, out = self.run_script({0: (0.02, 0.01), 2: (0.02, 0.012)})
        self.assertEqual(rc, 1, out)
        self.assertIn("should sink below", out)
        self.assertIn("not bracketed", out)


if __name__ == "__main__":
    unittest.main()
