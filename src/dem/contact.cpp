#include "px/dem/contact.hpp"

namespace px::dem {

LawCoeffs coeffs(const config::ContactLaw& l) {
  LawCoeffs c;
  c.kn = l.kn, c.kt = l.kt, c.mu = l.friction, c.mu_r = l.rolling_friction;
  c.cn = 2.0 * l.zeta_n * std::sqrt(l.kn);
  c.ct = 2.0 * l.zeta_t * std::sqrt(l.kt);
  c.inv_kt = l.kt > 0 ? 1.0 / l.kt : 0.0;
  c.e43 = 4.0 / 3.0 * l.e_star, c.g8 = 8.0 * l.g_star, c.alpha = l.alpha;
  return c;
}

LawTable::LawTable(const config::ContactSection& c, int nt) : ntypes(nt) {
  for (const auto& l : c.pair) pair.push_back(coeffs(l));
  for (const auto& l : c.wall) wall.push_back(coeffs(l));
}

} // namespace px::dem
