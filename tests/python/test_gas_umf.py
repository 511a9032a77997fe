"""Checks of jobs/gas_umf.py on inputs with known answers (run by CTest as umf_evaluator): the
timeline's inlet factor (a constant event, then a ramp whose end value holds), the bed weight
per area of a placement, and U_mf and the expansion onset of a synthetic ramp whose packed
branch dp / W = (U / 0.53)^1.4 reaches the weight at 0.53 m/s and whose bed grows from
0.55 m/s on."""
import math
import os
import sys
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "jobs"))
import gas_umf  # noqa: E402

EVENTS = [
    {"parameter": "inlet_factor", "type": "constant", "start": 0.0, "end": 0.1,
     "parameters": [5 / 6]},
    {"parameter": "inlet_factor", "type": "linear-two-point", "start": 0.1, "end": 0.34,
     "parameters": [5 / 6, 1.0]},
]
CASE = {"particles": [{"diameter": 7.2e-4, "density": 2700.0}],
        "placement": [{"count": 100000}], "run": {"gravity": [0.0, 0.0, -9.81]},
        "domain": {"size": [0.08, 0.0072, 0.2]}, "fluid": {"inlet": {"velocity": 0.6}},
        "timeline": EVENTS}


class GasUmf(unittest.TestCase):
    def test_inlet_factor_follows_the_timeline(self):
        self.assertAlmostEqual(gas_umf.inlet_factor(EVENTS, 0.05), 5 / 6, places=15)
        self.assertAlmostEqual(gas_umf.inlet_factor(EVENTS, 0.22), 5 / 6 + (1 / 6) * 0.5,
                               places=12)
        self.assertAlmostEqual(gas_umf.inlet_factor(EVENTS, 0.9), 1.0, places=15)  # holds
        self.assertEqual(gas_umf.inlet_factor([], 0.3), 1.0)  # the base value

    def test_bed_weight(self):
        # N rho pi/6 d^3 g / A by hand: 0.05277 kg of glass on 5.76 cm^2
        m = 100000 * 2700.0 * math.pi / 6 * 7.2e-4 ** 3
        self.assertAlmostEqual(gas_umf.bed_weight(CASE), m * 9.81 / (0.08 * 0.0072), places=9)
        self.assertAlmostEqual(gas_umf.bed_weight(CASE), 898.8, delta=0.2)

    def test_ramp_gives_umf_and_onset(self):
        W = gas_umf.bed_weight(CASE)
        fluid, parts = [], []
        for k in range(41):  # every 0.01 s from 0 to 0.4 s
            t = 0.01 * k
            u = 0.6 * gas_umf.inlet_factor(EVENTS, t)
            ratio = (u / 0.53) ** 1.4  # the packed branch, held above W until the bed moves
            h = 0.0567 * (1 + max(0.0, u - 0.55) * 2.0)  # +2 % per 0.01 m/s above 0.55
            fluid.append({"time": f"{t:.4f}", "pressure_drop": ratio * W})
            parts.append({"time_s": f"{t:.4f}", "bed_height_m": h})
        r = gas_umf.analyse(fluid, parts, CASE, 0.1, 0.01)
        # the chord between samples h = 0.00417 m/s apart misses the convex branch by at most
        # h^2 / 8 max f'' = 4e-6 in dp / W, 2e-6 in U (f' = 2.6 per m/s); tolerance 1e-5
        self.assertAlmostEqual(r["umf"], 0.53, delta=1e-5)
        # the height is linear above 0.55: +1 % at 0.555
        self.assertAlmostEqual(r["onset"], 0.555, delta=1e-6)
        self.assertIsNone(gas_umf.analyse(fluid[:15], parts[:15], CASE, 0.1, 0.01)["umf"])


if __name__ == "__main__":
    unittest.main()
