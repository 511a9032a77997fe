"""Checks of jobs/probe_signals.py and jobs/bubble_stats.py on inputs with known answers (run by
CTest as signal_evaluators): a probe pair whose upper signal is the lower one delayed by a known
lag (the rise velocity is dz / lag), a sinusoid's spectral peak, the Gaussian fit of exact
Gaussian bin counts, and the normality test on normal and exponential samples."""
import csv
import math
import os
import sys
import tempfile
import unittest

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "jobs"))
import bubble_stats as bs  # noqa: E402
import probe_signals as ps  # noqa: E402


def write_probes(out, t, cols):
    with open(os.path.join(out, "probes.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "time"] + list(cols))
        for i, tt in enumerate(t):
            w.writerow([i, tt] + [cols[c][i] for c in cols])


class ProbeSignals(unittest.TestCase):
    def test_delayed_signal_gives_the_rise_velocity(self):
        # smooth random signal (a sum of 40 sinusoids of random phase, 1-20 Hz) sampled at
        # 500 Hz; the upper probe sees it 0.0831 s later (not a multiple of the 2 ms sampling).
        # The parabolic refinement of a smooth peak is good to a small fraction of a sample:
        # tolerance 0.1 sample (2.4 % of the lag would be one whole sample).
        rng = np.random.default_rng(3)
        f = rng.uniform(1, 20, 40)
        ph = rng.uniform(0, 2 * math.pi, 40)
        sig = lambda t: np.sum(np.sin(2 * math.pi * f[:, None] * t[None, :] + ph[:, None]), 0)
        dt, lag = 0.002, 0.0831
        t = np.arange(0, 20, dt)
        with tempfile.TemporaryDirectory() as out:
            write_probes(out, t, {"low": 1e4 + sig(t), "high": 9e3 + sig(t - lag)})
            res, _ = ps.analyse(out, ("low", "high"), dz=0.05)
        self.assertAlmostEqual(res["lag_s"], lag, delta=0.1 * dt)
        self.assertAlmostEqual(res["rise_velocity_m_s"], 0.05 / lag, delta=0.05 / lag * 0.1 * dt / lag)

    def test_spectrum_peaks_at_the_sinusoids_frequency(self):
        # 7.5 Hz in noise, 200 Hz sampling, 60 s: Welch segments of 2.7 s resolve 0.37 Hz
        rng = np.random.default_rng(5)
        dt = 0.005
        t = np.arange(0, 60, dt)
        x = np.sin(2 * math.pi * 7.5 * t) + 0.3 * rng.standard_normal(len(t))
        freq, p = ps.spectrum(x, dt)
        fpeak = freq[1 + int(np.argmax(p[1:]))]
        self.assertLess(abs(fpeak - 7.5), freq[1])
        # Parseval: the PSD integrates to the variance (0.5 + 0.09) within 5 %
        self.assertAlmostEqual(np.sum(p) * freq[1], 0.59, delta=0.03)


class BubbleStats(unittest.TestCase):
    def test_gaussian_fit_recovers_exact_counts(self):
        x = np.arange(0.25, 10, 0.5)
        y = 19.79 * np.exp(-0.5 * ((x - 3.73) / 1.01) ** 2)  # thesis Table 5.10, 0.34 m/s
        a, mu, sigma, r2 = bs.gaussian_fit(x, y)
        self.assertAlmostEqual(a, 19.79, places=8)
        self.assertAlmostEqual(mu, 3.73, places=8)
        self.assertAlmostEqual(sigma, 1.01, places=8)
        self.assertAlmostEqual(r2, 1.0, places=12)

    def test_normality_test_tells_normal_from_exponential(self):
        # seeded: normal samples give a P far from 0, exponential ones (skewness 2) P ~ 0. The
        # 0.01 / 1e-6 bounds are loose: K^2 of n = 500 exponential samples is in the hundreds.
        # (normality_p agreed with scipy.stats.normaltest to 1e-14 relative on normal, exponential
        # and uniform samples, checked by hand; scipy is not a dependency.)
        rng = np.random.default_rng(11)
        self.assertGreater(bs.normality_p(rng.normal(3.7, 1.0, 500)), 0.01)
        self.assertLess(bs.normality_p(rng.exponential(1.0, 500)), 1e-6)

    def test_reads_bubbles_csv(self):
        with tempfile.TemporaryDirectory() as out:
            rng = np.random.default_rng(2)
            with open(os.path.join(out, "bubbles.csv"), "w", newline="") as f:
                w = csv.writer(f)
                w.writerow("step,time,view,track,cells,size,d_eq,x,y,z,width,height,"
                           "rise_velocity".split(","))
                for i, d in enumerate(rng.normal(0.03, 0.005, 400)):
                    w.writerow([i, 0.01 * i, "2d", f"{i}-0", 10, 1e-4, d, 0, 0, 0, 0, 0,
                                "nan" if i % 2 else 0.5])
            res, _ = bs.analyse(out, "2d", skip=0.0, bin_cm=0.25)
        self.assertEqual(res["bubbles"], 400)
        self.assertAlmostEqual(res["mean_cm"], 3.0, delta=0.1)  # 400 samples of std 0.5 cm
        self.assertAlmostEqual(res["fit_mu_cm"], 3.0, delta=0.15)
        self.assertAlmostEqual(res["mean_rise_m_s"], 0.5)

    def test_track_rise_and_the_size_cut(self):
        # one track rising at 0.3 m/s over 6 samples 0.01 s apart with +-1 mm of centroid noise:
        # the least-squares slope is 0.3 + sum((t - tm) n) / sum((t - tm)^2) = 0.3 - 2e-5 /
        # 1.75e-3 = 0.2885714 m/s (by hand); a 2-sample track (too short to fit) and a small
        # void that min_d leaves out
        with tempfile.TemporaryDirectory() as out:
            with open(os.path.join(out, "bubbles.csv"), "w", newline="") as f:
                w = csv.writer(f)
                w.writerow("step,time,view,track,cells,size,d_eq,x,y,z,width,height,"
                           "rise_velocity".split(","))
                noise = [0.001, -0.001, 0.0, 0.0, 0.001, -0.001]
                for i in range(6):
                    t = 0.1 + 0.01 * i
                    w.writerow([i, t, "2d", "a", 50, 1e-3, 0.03, 0, 0, 0.02 + 0.3 * (t - 0.1) +
                                noise[i], 0, 0, "nan"])
                w.writerow([0, 0.1, "2d", "b", 50, 1e-3, 0.03, 0, 0, 0.05, 0, 0, "nan"])
                w.writerow([1, 0.11, "2d", "b", 50, 1e-3, 0.03, 0, 0, 0.06, 0, 0, "1.0"])
                for i in range(4):
                    w.writerow([i, 0.1 + 0.01 * i, "2d", "c", 2, 1e-5, 0.004, 0, 0, 0.01, 0, 0,
                                "0"])
            res, _ = bs.analyse(out, "2d", min_d=0.01)
        self.assertEqual(res["bubbles"], 8)  # the 4 small-void samples are left out
        self.assertEqual(res["tracks_fitted"], 1)
        self.assertAlmostEqual(res["track_rise_m_s"], 0.3 - 2e-5 / 1.75e-3, delta=1e-9)


class Correlations(unittest.TestCase):
    def test_hand_values(self):
        # Wen & Yu for 720 um glass in air: Ar = 36599, Re_mf = sqrt(1135.69 + 1493.25) - 33.7
        # = 17.573, U_mf = 17.573 * 1.8e-5 / (1.2 * 7.2e-4) = 0.3661 m/s (by hand)
        self.assertAlmostEqual(bs.wen_yu_umf(7.2e-4, 2700, 1.2, 1.8e-5), 0.3661, delta=2e-4)
        # Darton at U - U_mf = 0.1 m/s, h = 0.1 m, A0 = 1e-4 m^2: 0.54 * 0.1^0.4 * 0.14^0.8 /
        # 9.81^0.2 = 0.54 * 0.39811 * 0.20744 / 1.57882 = 0.028246 m
        self.assertAlmostEqual(bs.darton_diameter(0.5, 0.4, 0.1, 1e-4), 0.028246, delta=2e-6)
        # Davidson-Harrison: 0.1 + 0.711 sqrt(9.81 * 0.03) = 0.1 + 0.711 * 0.54249 = 0.48571 m/s
        self.assertAlmostEqual(bs.davidson_rise(0.5, 0.4, 0.03), 0.48571, delta=1e-5)


if __name__ == "__main__":
    unittest.main()
