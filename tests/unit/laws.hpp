#pragma once
// Contact laws for the kernel tests.
#include "px/dem/contact.hpp"

#include <cmath>
#include <numbers>

namespace pxtest {

/// The linear law of stiffness kn with kt = 2/7 kn, restitution e (normal and tangential
/// damping ratios from it) and friction mu, as the kernels use it.
inline px::dem::LawCoeffs linear_law(double kn, double e, double mu) {
  px::config::ContactLaw l;
  l.kn = kn, l.kt = 2.0 / 7.0 * kn, l.restitution = e, l.friction = mu;
  const double ln = std::log(e);
  l.zeta_n = l.zeta_t = -ln / std::sqrt(std::numbers::pi * std::numbers::pi + ln * ln);
  return px::dem::coeffs(l);
}

} // namespace pxtest
