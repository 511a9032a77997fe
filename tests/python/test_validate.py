"""Checks of the evaluators in jobs/validate.py on inputs with known answers (run by CTest as
validate_evaluators): the 6e fit of the bed surface velocity on synthetic bed-height series, the
6e lattice spacing, the standard drag curve behind the 6d reference, and 6d's steadiness check."""
import csv
import math
import os
import random
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "jobs"))
import validate as v  # noqa: E402


def dynamic_case(u1, u2, ts=2.0):
    return {"particles": [{"diameter": 2.5e-3, "density": 1300.0}],
            "fluid": {"density": 1000.0, "viscosity": 1e-3, "inlet": {"velocity": u1}},
            "coupling": {"drag": "di-felice"},
            "domain": {"size": [0.0508, 0.0254, 0.24]},
            "placement": [{"count": 7325}],
            "timeline": [{"start": ts, "parameters": [u2 / u1]}]}


def write_series(out, t, L):
    with open(os.path.join(out, "diagnostics.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "time_s", "particles", "bed_height_m"])
        for i, (tt, ll) in enumerate(zip(t, L)):
            w.writerow([i, tt, 7325, ll])


class DynamicFit(unittest.TestCase):
    def synthetic(self, u1, u2, vstar, noise, seed=1):
        """L_B steady at L0 until the step, then moving at vstar (U2 - U1) until it reaches L1,
        then steady, plus uniform noise of +-noise; returns the evaluation's series."""
        ts, L0 = 2.0, 0.10
        L1 = L0 + 0.05 * math.copysign(1.0, u2 - u1)
        rate = vstar * (u2 - u1)
        rnd = random.Random(seed)
        t = [0.01 * i for i in range(801)]
        L = []
        for tt in t:
            ideal = L0 if tt <= ts else L0 + rate * (tt - ts)
            ideal = min(ideal, L1) if L1 > L0 else max(ideal, L1)
            L.append(ideal + noise * (2 * rnd.random() - 1))
        with tempfile.TemporaryDirectory() as out:
            write_series(out, t, L)
            metrics, series = v.eval_dynamic(dynamic_case(u1, u2, ts), out)
        return metrics[0], series

    def test_exact_series_gives_the_slope(self):
        # no noise: the window lies inside the linear part, so the fit is exact to round-off
        for u1, u2, vs in ((0.026, 0.045, 0.9), (0.046, 0.029, 0.8)):
            m, s = self.synthetic(u1, u2, vs, 0.0)
            self.assertAlmostEqual(s["vstar"], vs, places=9)
            self.assertEqual(s["kind"], "expansion" if u2 > u1 else "compression")
            self.assertAlmostEqual(m["error_pct"], 100 * (vs - 1.0), places=6)
            # the window covers 20-80 % of the 5 cm change: 60 % of the transit time
            transit = 0.05 / (vs * abs(u2 - u1))
            self.assertAlmostEqual(s["t80"] - s["t20"], 0.6 * transit, delta=0.02)

    def test_noise_of_a_particle_diameter_tenth(self):
        # +-0.25 mm (d/10) of noise on a 5 cm change: the 0.6 x 2.9 s window holds ~170 rows, so
        # the fitted slope is within 1 % (its standard error is about 0.1 %)
        m, s = self.synthetic(0.026, 0.045, 1.0, 2.5e-4)
        self.assertLess(abs(s["vstar"] - 1.0), 0.01)
        self.assertTrue(m["pass"])


class Spacing(unittest.TestCase):
    def test_lattice_height_matches_the_law(self):
        # the spacing's filled lattice is within one layer of the homogeneous bed height at U1
        c = dynamic_case(0.046, 0.029)
        sets = dict(s.split("=", 1) for s in v.step_sets(c, "C2"))
        self.assertEqual(float(sets["fluid.inlet.velocity"]), 0.046)
        self.assertAlmostEqual(float(sets["timeline.0.parameters"].strip("[]")), 0.029 / 0.046)
        a = float(sets["placement.0.spacing"]) * 2.5e-3
        per_layer = math.floor(0.0508 / a) * math.floor(0.0254 / a)
        height = math.ceil(7325 / per_layer) * a
        eps = v.homogeneous_voidage("di-felice", 0.046, 2.5e-3, 1300.0, 1000.0, 1e-3)
        target = 7325 * math.pi / 6 * 2.5e-3 ** 3 / ((1 - eps) * 0.0508 * 0.0254)
        self.assertLess(abs(height - target), a)


class StandardDragCurve(unittest.TestCase):
    def test_terminal_velocity_against_the_drag_curve(self):
        # Clift, Grace & Weber (1978), Table 5.2 (standard drag curve): C_D = 1.09 at Re = 100
        # and 0.471 at Re = 1000; Turton & Levenspiel's fit is within 3 % of it over that range
        for re, cd in ((100.0, 1.09), (1000.0, 0.471)):
            # a sphere whose terminal Reynolds number is re: pick d = 1 mm in water and the
            # density that balances C_D(re) at that speed, then solve back for u_t
            d, rho, mu = 1e-3, 1000.0, 1e-3
            u = re * mu / (rho * d)
            drag = 0.5 * cd * rho * u * u * math.pi * d * d / 4
            rho_p = rho + drag / (math.pi / 6 * d ** 3 * v.G)
            ut = v.standard_terminal_velocity(d, rho_p, rho, mu)
            # C_D ~ Re^-0.5..-0.2 here, so a 3 % error in C_D is under 3 % in u_t
            self.assertAlmostEqual(ut / u, 1.0, delta=0.03)


class ExpansionSteadiness(unittest.TestCase):
    """6d: a bed whose height still grows over the measured window fails, whatever its voidage."""

    def run_eval(self, growth):
        # the quarter bed at U = 0.035 m/s with the voidage of Richardson-Zaki in every layer of
        # its middle half; L_B grows by `growth` (a fraction) over the last 40 % of a 5 s run
        case = {"particles": [{"diameter": 2.5e-3, "density": 1300.0}],
                "fluid": {"density": 1000.0, "viscosity": 1e-3, "inlet": {"velocity": 0.035}},
                "coupling": {"drag": "beetstra"},
                "domain": {"size": [0.1016, 0.0254, 0.16]},
                "placement": [{"count": 7325, "spacing": 1.13}]}
        ut = v.standard_terminal_velocity(2.5e-3, 1300.0, 1000.0, 1e-3)
        eps = v.richardson_zaki(0.035, ut, 2.5e-3, 1000.0, 1e-3, 0.1016, 0.0254)[0]
        t = [0.01 * i for i in range(501)]
        L = [0.07 * (1 + growth * max(0.0, tt - 3.0) / 2.0) for tt in t]
        zs = [0.002 + 0.004 * k for k in range(40)]
        with tempfile.TemporaryDirectory() as out:
            write_series(out, t, L)
            with open(os.path.join(out, "voidage_layers.csv"), "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(["step", "time"] + [f"z{z:g}" for z in zs])
                for i, tt in enumerate(t):
                    w.writerow([i, tt] + [eps if z < 0.07 else 1.0 for z in zs])
            metrics, series = v.eval_expansion(case, out)
        return metrics[0], series

    def test_steady_bed_passes(self):
        m, s = self.run_eval(0.0)
        self.assertAlmostEqual(m["error_pct"], 0.0, places=9)
        self.assertAlmostEqual(s["drift_pct"], 0.0, places=9)
        self.assertTrue(m["pass"])

    def test_growing_bed_fails(self):
        # 4 % over the 2 s window: the voidage is still exact, but the run is not steady
        m, s = self.run_eval(0.04)
        self.assertAlmostEqual(s["drift_pct"], 4.0 * 0.07 / s["height"], delta=0.05)
        self.assertGreater(s["drift_pct"], v.STEADY_DRIFT_PCT)
        self.assertFalse(m["pass"])
        self.assertIn("not steady", m["note"])

    def test_expanded_start_spacing(self):
        # the spacing of a lattice as high as the law's homogeneous bed (the --expanded-start of
        # 6d) gives a lattice within 8 % of that height: the column is only 8-10 spacings deep,
        # so one spacing fewer across the depth changes a layer's count by 10-12 %, and the
        # nearest lattice can miss by about half of that (measured: at most 6.7 % for the three
        # bed sizes over eps = 0.55 .. 0.76)
        c = {"particles": [{"diameter": 2.5e-3}], "domain": {"size": [0.1016, 0.0254, 0.16]},
             "placement": [{"count": 7325}]}
        for eps in (0.55, 0.59, 0.64, 0.68, 0.72, 0.76):
            a = v.lattice_spacing(c, eps) * 2.5e-3
            per_layer = math.floor(0.1016 / a + 1e-9) * math.floor(0.0254 / a + 1e-9)
            target = 7325 * math.pi / 6 * 2.5e-3 ** 3 / ((1 - eps) * 0.1016 * 0.0254)
            self.assertLess(abs(math.ceil(7325 / per_layer) * a / target - 1), 0.08)


if __name__ == "__main__":
    unittest.main()
