#include "px/coupling/chain_drag.hpp"

#include <fmt/format.h>

namespace px::coupling {

ChainDrag::ChainDrag(const config::Case& c)
    : field_(dem::make_field(c)), chi_(c), par_(c.magnetic.chain_drag), rho_f_(c.fluid.density) {}

std::string ChainDrag::describe(const config::Case& c) const {
  std::string s;
  const Vec3 centre = 0.5 * c.domain.size;
  const double b2 = field_->field(centre, 1.0).squaredNorm(), g = c.run.gravity.norm();
  for (const auto& t : c.types) {
    if (t.effective_susceptibility() == 0 &&
        t.susceptibility_distribution.kind == config::PropertyKind::Constant)
      continue;
    const double d = 0.5 * (t.size.smallest() + t.size.largest());
    const double S = chain_strength(t.effective_susceptibility(), b2, t.density - rho_f_, g, d);
    s += fmt::format("[coupling] chain drag of type {} at the domain centre (|B| = {:.4g} T, d = "
                     "{:.4g} m): S = {:.4g}, drag x {:.4g}\n",
                     t.name, std::sqrt(b2), d, S, chain_drag_factor(par_, S));
  }
  return s;
}

} // namespace px::coupling
