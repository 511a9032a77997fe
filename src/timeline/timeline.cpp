#include "px/timeline/timeline.hpp"

#include "px/core/error.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <limits>
#include <numbers>

namespace px::timeline {

using config::Event;
using config::TimelineType;

double event_value(const Event& e, double t) {
  const double* p = e.parameters.data();
  const double tau = std::min(t, e.end) - e.start;
  // physics.md §10, table of formulas
  switch (e.type) {
  case TimelineType::Constant:
    return p[0];
  case TimelineType::Linear:
    return p[0] + p[1] * tau;
  case TimelineType::LinearTwoPoint: {
    // (1 - s) p1 + s p2 rather than p1 + s (p2 - p1): exactly p1 at start and p2 at end
    const double s = tau / (e.end - e.start);
    return (1.0 - s) * p[0] + s * p[1];
  }
  case TimelineType::Quadratic:
    return p[0] + tau * (p[1] + tau * p[2]);
  case TimelineType::Cubic:
    return p[0] + tau * (p[1] + tau * (p[2] + tau * p[3]));
  case TimelineType::Exponential:
    return p[0] + p[1] * std::exp(p[2] * tau);
  case TimelineType::Power:
    return p[0] + p[1] * std::pow(tau, p[2]);
  case TimelineType::Sine:
    return p[0] + p[1] * std::sin(p[3] * tau + p[2]);
  }
  return p[0];
}

Timeline::Timeline() {
  base_[std::size_t(Param::InletFactor)] = 1.0;
  base_[std::size_t(Param::FieldFactor)] = 1.0;
}

Timeline::Timeline(const config::Case& c) : Timeline() {
  for (int k = 0; k < 3; ++k) base_[std::size_t(Param::GravityX) + k] = c.run.gravity[k];
  base_[std::size_t(Param::OutletPressure)] = c.fluid.outlet_pressure;
  for (const Event& e : c.timeline)
    if (e.active) events_[std::size_t(e.param)].push_back(e);
}

double Timeline::value(Param p, double t) const {
  // The started event that wrote last: largest min(t, end), ties to the later in file order.
  double v = base_[std::size_t(p)];
  double last = -std::numeric_limits<double>::infinity();
  for (const Event& e : events_[std::size_t(p)]) {
    if (t < e.start) continue;
    const double wrote = std::min(t, e.end);
    if (wrote >= last) last = wrote, v = event_value(e, t);
  }
  return v;
}

Vec3 Timeline::gravity(double t) const {
  return {value(Param::GravityX, t), value(Param::GravityY, t), value(Param::GravityZ, t)};
}

Extremes extremes(const Event& e) {
  Extremes x;
  x.lo = std::numeric_limits<double>::infinity(), x.hi = -x.lo;
  const double span = e.end - e.start;
  bool bad = false;
  auto at = [&](double tau) {
    if (bad || !(tau >= 0 && tau <= span)) return; // also drops NaN candidates
    const double t = e.start + tau, v = event_value(e, t);
    if (!std::isfinite(v)) { // a non-finite value must surface: it is both extremes
      bad = true, x.lo = x.hi = v, x.t_lo = x.t_hi = t;
      return;
    }
    if (v < x.lo) x.lo = v, x.t_lo = t;
    if (v > x.hi) x.hi = v, x.t_hi = t;
  };
  constexpr int kSamples = 1000;
  for (int i = 0; i <= kSamples; ++i) at(span * i / kSamples);
  at(span); // exactly the end, whatever the rounding of span * 1000 / 1000
  const double* p = e.parameters.data();
  switch (e.type) {
  case TimelineType::Quadratic: // d/dtau = p2 + 2 p3 tau
    if (p[2] != 0) at(-p[1] / (2 * p[2]));
    break;
  case TimelineType::Cubic: { // d/dtau = p2 + 2 p3 tau + 3 p4 tau^2
    const double a = 3 * p[3], b = 2 * p[2], c = p[1];
    if (a == 0) {
      if (b != 0) at(-c / b);
    } else if (const double d = b * b - 4 * a * c; d >= 0) {
      at((-b + std::sqrt(d)) / (2 * a));
      at((-b - std::sqrt(d)) / (2 * a));
    }
    break;
  }
  case TimelineType::Sine: { // crests and troughs where p4 tau + p3 = pi/2 + k pi
    if (p[3] == 0) break;
    const double th0 = std::min(p[2], p[3] * span + p[2]);
    const double th1 = std::max(p[2], p[3] * span + p[2]);
    constexpr double kPi = std::numbers::pi;
    for (double base : {0.5 * kPi, 1.5 * kPi}) { // one crest and one trough inside, if any
      const double k = std::ceil((th0 - base) / (2 * kPi));
      const double th = base + 2 * kPi * k;
      if (th <= th1) at((th - p[2]) / p[3]);
    }
    break;
  }
  default: // constant, linear, linear-two-point, exponential, power: monotone in tau
    break;
  }
  return x;
}

namespace {

/// Largest superficial velocity an inlet face can carry at factor 1 [m/s]: |U| for a uniform
/// inlet, the hole velocity |U| / phi for a distributor (phi its open-area fraction; a face
/// carries U phi_face / phi_mean <= U / phi_mean), the largest |value| of a profile.
double inlet_peak(const config::Case& c) {
  const auto& in = c.fluid.inlet;
  switch (in.kind) {
  case config::InletKind::Uniform:
    return std::abs(in.velocity);
  case config::InletKind::Distributor: {
    double phi = in.open_area;
    if (in.holes[0] > 0)
      phi = in.holes[0] * in.holes[1] * std::numbers::pi * in.hole_diameter * in.hole_diameter /
            (4 * c.domain.size[0] * c.domain.size[1]);
    return std::abs(in.velocity) / std::min(1.0, phi);
  }
  case config::InletKind::Profile: {
    double m = 0;
    for (double v : in.profile) m = std::max(m, std::abs(v));
    return m;
  }
  }
  return 0;
}

/// Smallest voidage the prescribed field can take (values, regions or random, minus the wave).
double voidage_min(const config::Case& c) {
  const auto& v = c.fluid.voidage;
  double lo = v.random ? v.random_min : v.value;
  if (!v.random)
    for (const auto& [g, x] : v.regions) lo = std::min(lo, x);
  return lo - v.wave_amplitude;
}

} // namespace

std::string check(const config::Case& c, std::vector<std::string>& warnings) {
  std::string o;
  const Timeline tl(c);
  const double t_end = c.run.dt * double(c.run.steps);
  for (std::size_t i = 0; i < c.timeline.size(); ++i) {
    const Event& e = c.timeline[i];
    if (!e.active) continue;
    const std::string who =
        fmt::format("{}: timeline[{}] ({} {} on [{}, {}] s)", c.file, i, config::name(e.param),
                    config::name(e.type), e.start, e.end);
    const Extremes x = extremes(e);
    if (!std::isfinite(x.lo) || !std::isfinite(x.hi))
      throw InputError(fmt::format("{} takes the non-finite value {} at t = {} s: change its "
                                   "parameters",
                                   who, std::isfinite(x.lo) ? x.hi : x.lo, x.t_lo));
    o += fmt::format("timeline   [{}] {}: from {:.6g} (t = {:.6g} s) to {:.6g} (t = {:.6g} s)", i,
                     config::name(e.param), x.lo, x.t_lo, x.hi, x.t_hi);
    if (e.start >= t_end)
      warnings.push_back(fmt::format("{} starts at or after the end of the run (t = {} s): it "
                                     "has no effect",
                                     who, t_end));
    switch (e.param) {
    case Param::GravityX:
    case Param::GravityY:
    case Param::GravityZ: {
      // |g| of the whole vector (the other components from the timeline at the same times)
      double gmin = std::numeric_limits<double>::infinity(), gmax = 0;
      auto probe = [&](double t) {
        const double g = tl.gravity(t).norm();
        gmin = std::min(gmin, g), gmax = std::max(gmax, g);
      };
      for (int k = 0; k <= 1000; ++k) probe(e.start + (e.end - e.start) * k / 1000);
      probe(x.t_lo), probe(x.t_hi);
      o += fmt::format("; |g| {:.6g} .. {:.6g} m/s^2 over the event\n", gmin, gmax);
      break;
    }
    case Param::InletFactor: {
      if (x.lo < 0)
        throw InputError(fmt::format(
            "{} reaches the inlet factor {} at t = {} s: the bottom inlet prescribes an inflow "
            "and cannot take an outflow; keep the factor >= 0",
            who, x.lo, x.t_lo));
      // CFL = max|factor U_in| / eps_min * dt / dz (physics.md §10; the implicit step stays
      // stable above 1, but a change of the inflow then crosses more than a cell per step)
      const double dz = c.domain.size[2] / c.domain.cells[2];
      const double u = std::max(std::abs(x.lo), std::abs(x.hi)) * inlet_peak(c);
      const double eps = voidage_min(c);
      const double cfl = u / eps * c.run.dt / dz;
      o += fmt::format("; inlet CFL max|factor U_in| / eps_min dt / dz = {:.6g} x {:.6g} m/s / "
                       "{:.6g} x {} s / {:.6g} m = {:.4g}\n",
                       std::max(std::abs(x.lo), std::abs(x.hi)), inlet_peak(c), eps, c.run.dt, dz,
                       cfl);
      if (cfl > 1)
        warnings.push_back(fmt::format("{}: the inlet CFL number reaches {:.4g} > 1 (at factor "
                                       "{:.6g}); run.dt <= {:.4g} s keeps it <= 1",
                                       who, cfl, std::max(std::abs(x.lo), std::abs(x.hi)),
                                       c.run.dt / cfl));
      break;
    }
    case Param::OutletPressure:
      if (x.lo < 0)
        throw InputError(fmt::format("{} reaches the outlet pressure {} Pa at t = {} s: an "
                                     "absolute pressure cannot be negative",
                                     who, x.lo, x.t_lo));
      o += "\n";
      break;
    case Param::FieldFactor:
      // the force goes with the factor squared; a negative factor reverses the field (same
      // magnetophoretic force, same dipole forces)
      o += fmt::format("; force x {:.6g} .. {:.6g} of the sources' own\n",
                       std::min(x.lo * x.lo, x.hi * x.hi) * (x.lo * x.hi < 0 ? 0.0 : 1.0),
                       std::max(x.lo * x.lo, x.hi * x.hi));
      break;
    }
  }
  return o;
}

} // namespace px::timeline
