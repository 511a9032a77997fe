#pragma once
/// \file Chain drag reduction in a magnetic field (Cruz-Fierro; physics.md §3.3.3,
/// [magnetic.chain_drag]): susceptible particles that form chains along the field have less
/// drag than a random arrangement, and the drag of each is multiplied by
///   psi = clamp(1 - a S^b, psi_min, 1),  S = chi_eff^2 |B|^2 / (mu0 (rho_p - rho_f) |g| d),
/// S the chain strength (mu0 M^2 over the buoyant weight per area, M = chi_eff |B| / mu0), B the
/// external field at the particle (timeline field factor included). A particle of zero
/// susceptibility keeps its drag (psi = 1); a susceptible one that does not sink (rho_p <= rho_f
/// or g = 0: S = inf) gets psi_min. Built only when the case asks for it.
#include "px/config/case.hpp"
#include "px/dem/magnetic.hpp"
#include "px/dem/particles.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>
#include <string>

namespace px::coupling {

/// The chain strength S [-] of a particle of effective susceptibility chi_eff in a field of
/// squared magnitude b2 [T^2], buoyant density difference drho [kg/m^3] under gravity g [m/s^2],
/// diameter d [m]: chi_eff^2 b2 / (mu0 drho g d); +inf when drho g <= 0.
inline double chain_strength(double chi_eff, double b2, double drho, double g, double d) {
  const double w = config::kMu0 * drho * g * d;
  return w > 0 ? chi_eff * chi_eff * b2 / w : HUGE_VAL;
}

/// psi(S) = clamp(1 - a S^b, psi_min, 1) [-].
inline double chain_drag_factor(const config::Magnetic::ChainDrag& c, double s) {
  return std::clamp(1.0 - c.coefficient * std::pow(s, c.exponent), c.min_factor, 1.0);
}

class ChainDrag {
public:
  explicit ChainDrag(const config::Case& c);
  /// psi of owned particle i of p, with the field scaled by f and gravity of magnitude g.
  double factor(const dem::ParticleStore& p, std::size_t i, double f, double g) const {
    const double chi = chi_.of(p.type[i], p.id[i]);
    if (chi == 0) return 1.0;
    const double r = p.radius[i];
    const double rho_p = p.mass[i] / (4.0 / 3.0 * std::numbers::pi * r * r * r);
    const double b2 = field_->field(p.x[i], f).squaredNorm();
    return chain_drag_factor(par_, chain_strength(chi, b2, rho_p - rho_f_, g, 2 * r));
  }
  /// One line per susceptible type: S and psi at the domain centre and the initial field, for
  /// the set-up log and --check.
  std::string describe(const config::Case& c) const;

private:
  std::shared_ptr<const dem::MagneticField> field_;
  dem::Susceptibilities chi_;
  config::Magnetic::ChainDrag par_;
  double rho_f_;
};

} // namespace px::coupling
