#include "px/coupling/drag.hpp"

#include "px/config/case.hpp"
#include "px/config/coupling.hpp"

#include <cassert>
#include <cmath>
#include <fmt/format.h>

namespace px::coupling {

void drag_coefficients(const config::Drag& c, const DragInputs& in, std::span<double> beta) {
  const std::size_t n = beta.size();
  assert(in.eps.size() == n && in.u.size() == n && in.v.size() == n && in.d.size() == n);
  const double lo = c.min_voidage;
  with_drag_law(c.law, [&](auto L) {
    using Law = decltype(L);
    for (std::size_t i = 0; i < n; ++i) {
      const DragPoint p{std::clamp(in.eps[i], lo, 1.0), (in.u[i] - in.v[i]).norm(), in.d[i],
                        in.rho_f, in.mu_f};
      beta[i] = Law::beta(p);
    }
  });
}

double terminal_slip(config::DragLaw law, DragPoint p, double w) {
  if (!(w > 0)) return 0.0;
  double lo = 0.0, hi = 1e3;
  p.slip = hi;
  if (beta(law, p) * hi < w) return -1;
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (mid <= lo || mid >= hi) break;
    p.slip = mid;
    (beta(law, p) * mid < w ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

double wall_hindrance_factor(config::DragLaw law, double d, double rho_f, double mu_f, double w,
                             double column) {
  const double k = std::pow(10.0, -d / column); // u_i / u_t
  DragPoint p{1.0, 0.0, d, rho_f, mu_f};
  const double ut = terminal_slip(law, p, w);
  if (!(ut > 0)) return 1.0 / k; // no settling under this weight: the Stokes limit
  p.slip = k * ut;
  return w / (beta(law, p) * k * ut); // F(u_t) = w
}

namespace {
/// The weight under which a sphere of diameter d settles: (rho_p - rho_f) V |g| [N].
double buoyant_weight(const config::Case& c, double rho_p, double d) {
  return (rho_p - c.fluid.density) * std::numbers::pi / 6 * d * d * d * c.run.gravity.norm();
}
} // namespace

WallHindrance::WallHindrance(const config::Case& c)
    : column_(config::hydraulic_diameter(c.domain)) {
  const auto law = c.coupling.drag.law;
  const double rho = c.fluid.density, mu = c.fluid.viscosity;
  for (const auto& t : c.types) {
    const double lo = t.size.smallest(), hi = t.size.largest();
    Table tab;
    const int n = hi > lo ? 65 : 1;
    tab.d0 = lo, tab.step = n > 1 ? (hi - lo) / (n - 1) : 1.0;
    for (int k = 0; k < n; ++k) {
      const double d = lo + k * tab.step;
      tab.f.push_back(
          wall_hindrance_factor(law, d, rho, mu, buoyant_weight(c, t.density, d), column_));
    }
    types_.push_back(std::move(tab));
  }
}

std::string WallHindrance::describe(const config::Case& c) const {
  std::string s;
  for (std::size_t t = 0; t < types_.size(); ++t) {
    const auto& tab = types_[t];
    const double lo = tab.d0, hi = tab.d0 + tab.step * double(tab.f.size() - 1);
    s += fmt::format(
        "[coupling] wall hindrance of type {}: drag x {:.5g}{} (u_i / u_t = "
        "10^(-d/D) = {:.5g}{}, D = {:.4g} m)\n",
        c.types[t].name, tab.f.front(),
        tab.f.size() > 1 ? fmt::format(" to {:.5g}", tab.f.back()) : "",
        std::pow(10.0, -lo / column_),
        tab.f.size() > 1 ? fmt::format(" to {:.5g}", std::pow(10.0, -hi / column_)) : "", column_);
  }
  return s;
}

} // namespace px::coupling
