#include "px/config/hertz.hpp"

#include <cmath>
#include <numbers>

namespace px::config {

HertzImpact hertz_impact(double alpha, bool clip, double step) {
  // Classical RK4 in scaled time. The step 5e-4 gives the restitution to 4e-6 (measured: 3.2e-6
  // at e = 0.3 against the exact sqrt(5) zeta(e); x^{1/4}, singular at onset and separation,
  // costs the order, not the accuracy) and the undamped duration to 1e-9.
  const double h = step;
  auto acc = [&](double x, double v) {
    const double xp = x > 0 ? x : 0.0, q = std::sqrt(std::sqrt(xp)); // x^{1/4}
    double a = -xp * q * q - alpha * q * v;
    if (clip && a > 0) a = 0; // a pull: clipped
    return a;
  };
  double x = 0, v = 1, t = 0, xm = 0;
  const long max_steps = long(200.0 / h); // 200 t0: far beyond any e >= 0.01 (8.4 t0)
  for (long k = 0; k < max_steps; ++k) {
    const double k1x = v, k1v = acc(x, v);
    const double k2x = v + 0.5 * h * k1v, k2v = acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v);
    const double k3x = v + 0.5 * h * k2v, k3v = acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v);
    const double k4x = v + h * k3v, k4v = acc(x + h * k3x, v + h * k3v);
    const double xn = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
    const double vn = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
    if (xn <= 0 && t > 0) { // separation inside this step: interpolate linearly
      const double s = x / (x - xn);
      return {-(v + s * (vn - v)), t + s * h, xm};
    }
    x = xn, v = vn, t += h;
    xm = x > xm ? x : xm;
  }
  return {0, t, xm}; // never separated within 200 t0: a dead stop
}

double tsuji_alpha(double e, bool clip) {
  if (e >= 1) return 0;
  if (!clip) {
    const double l = std::log(e);
    return std::sqrt(5.0) * -l / std::sqrt(std::numbers::pi * std::numbers::pi + l * l);
  }
  double lo = 0, hi = 64; // clipped: e(16) = 0.0047, e(32) = 0.0012
  while (hi - lo > 1e-10) {
    const double mid = 0.5 * (lo + hi);
    (hertz_impact(mid, clip).restitution > e ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

double hertz_overlap_scale(double m_eff, double K, double v) {
  return std::pow(m_eff * v * v / K, 0.4);
}

} // namespace px::config
