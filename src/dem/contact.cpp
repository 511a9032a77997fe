#include "px/dem/contact.hpp"

namespace px::dem {

LawCoeffs coeffs(const config::ContactLaw& l) {
  LawCoeffs c;
  c.kn = l.kn, c.kt = l.kt, c.mu = l.friction;
  c.cn = 2.0 * l.zeta_n * std::sqrt(l.kn);
  c.ct = 2.0 * l.zeta_t * std::sqrt(l.kt);
  c.inv_kt = l.kt > 0 ? 1.0 / l.kt : 0.0;
  return c;
}

LawTable::LawTable(const config::ContactSection& c, int nt) : ntypes(nt) {
  for (const auto& l : c.pair) pair.push_back(coeffs(l));
  for (const auto& l : c.wall) wall.push_back(coeffs(l));
}

} // namespace px::dem
