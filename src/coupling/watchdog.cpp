#include "px/coupling/watchdog.hpp"

#include "px/core/error.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <limits>

namespace px::coupling {

Watchdog::Watchdog(const config::Case& c, double particle_mass, double solid_volume,
                   double initial_ke)
    : mass_(particle_mass), solid_volume_(solid_volume) {
  v0_ = mass_ > 0 ? std::sqrt(2 * std::max(0.0, initial_ke) / mass_) : 0.0;
  const double g = c.run.gravity.norm(), H = c.domain.size[2];
  fall_ = std::sqrt(2 * g * H), eps_min_ = std::max(0.26, c.coupling.voidage_floor);
  area_ = c.domain.size[0] * c.domain.size[1], rho_ = c.fluid.density;
  dp_ref_ = rho_ * g * H + mass_ * g / area_;
  height_ = H;
  mu_ = c.fluid.viscosity, d_ = c.smallest_diameter();
  tau_p_ = std::numeric_limits<double>::infinity();
  for (const auto& t : c.types) // Stokes relaxation time of the smallest particle
    tau_p_ = std::min(tau_p_,
                      t.density * t.size.smallest() * t.size.smallest() / (18 * c.fluid.viscosity));
  dt_ = c.run.dt, dt_fluid_ = c.coupling.dtratio * c.run.dt;
}

void Watchdog::check(std::int64_t step, double t, double ke, double dp, double inflow) {
  u_in_ = std::max(u_in_, std::abs(inflow) / (rho_ * area_));
  u_ref_ = fall_ + u_in_ / eps_min_ + v0_;
  e_ref_ = 0.5 * mass_ * u_ref_ * u_ref_;
  // the packed bed's Ergun pressure drop at a superficial slip u (densest packing, smallest
  // particle): at U_in the most a bed that is not yet fluidized can take; particles that started
  // moving (v_0) add their initial speed to the slip
  const double e = eps_min_, bed = solid_volume_ / (area_ * (1 - e));
  auto ergun_at = [&](double u) {
    return (150 * mu_ * u * (1 - e) * (1 - e) / (e * e * e * d_ * d_) +
            1.75 * rho_ * u * u * (1 - e) / (e * e * e * d_)) *
           bed;
  };
  const double ergun = ergun_at(u_in_ + v0_);
  // the pressure that accelerates the column's fluid from the last fluid step's inflow to this
  // one's within the step, rho H dU / (eps_min dt_f): an impulsive start from rest (or an inlet
  // step) at a short fluid step is a real, one-step pressure of ~ rho H U / dt_f, not a blow-up
  const double u_now = std::abs(inflow) / (rho_ * area_);
  const double accel = rho_ * height_ * std::abs(u_now - u_last_) / (eps_min_ * dt_fluid_);
  u_last_ = u_now;
  const double dp_limit = 20 * (dp_ref_ + ergun + accel);
  std::string what;
  growing_ = (ke > 1.5 * ke_last_ && ke > 0.01 * e_ref_) ? growing_ + 1 : 0;
  ke_last_ = ke;
  // odd-even oscillation: the change of dp from one fluid step to the next flips its sign and
  // grows, above the fluid column plus the bed weight plus the drop the initial motion can drive
  // (zero for a bed starting at rest; the only scale of a zero-gravity box)
  const double change = dp - dp_last_;
  swinging_ =
      (fluid_steps_ >= 2 && change * change_last_ < 0 &&
       std::abs(change) > std::abs(change_last_) && std::abs(change) > dp_ref_ + ergun_at(v0_))
          ? swinging_ + 1
          : 0;
  dp_last_ = dp, change_last_ = change, ++fluid_steps_;
  if (!std::isfinite(ke) || !std::isfinite(dp))
    what = fmt::format("the particle kinetic energy ({:.4g} J) or the inlet pressure ({:.4g} Pa) "
                       "is not finite",
                       ke, dp);
  else if (ke > e_ref_)
    what = fmt::format("the particle kinetic energy {:.4g} J exceeds {:.4g} J, the energy of "
                       "all particles moving at {:.3g} m/s (free fall over the column plus the "
                       "interstitial inlet speed plus the initial rms speed)",
                       ke, e_ref_, u_ref_);
  else if (growing_ >= 8)
    what = fmt::format("the particle kinetic energy grew by more than x1.5 per fluid step for "
                       "{} fluid steps in a row, to {:.4g} J",
                       growing_, ke);
  else if (swinging_ >= 6)
    what = fmt::format("the inlet pressure swings from one fluid step to the next with a "
                       "growing amplitude ({} fluid steps in a row; now {:.4g} Pa from the "
                       "outlet's, a change of {:.4g} Pa in one fluid step)",
                       swinging_, dp, change);
  else if (std::abs(dp) > dp_limit)
    what = fmt::format("the inlet pressure is {:.4g} Pa from the outlet's, more than 20 x the "
                       "{:.4g} Pa of the fluid column, the bed weight, the packed bed's "
                       "Ergun pressure drop and the fluid's acceleration to the inflow",
                       dp, dp_limit / 20);
  if (what.empty()) return;
  throw RuntimeFailure(fmt::format(
      "coupling watchdog at step {} (t = {:.6g} s): {}. Likely cause: the fluid step dt x "
      "dtratio = {:.3g} s is too long against the particle relaxation time (Stokes, smallest "
      "particle) tau_p = {:.3g} s: in a dense suspension the exchange of drag and pressure "
      "then overshoots and amplifies from one fluid step to the next. {}",
      step, t, what, dt_fluid_, tau_p_, safe_setting()));
}

std::string Watchdog::safe_setting() const {
  const double want = tau_p_ / 4;
  if (dt_fluid_ <= want)
    return "The fluid step is within tau_p / 4 already: look at the "
           "voidage floor and the drag law of the dense regions";
  const double r = std::floor(want / dt_);
  if (r >= 1)
    return fmt::format("Use a fluid step <= tau_p / 4 = {:.3g} s: coupling.dtratio <= {:.0f}", want,
                       r);
  return fmt::format("Use a fluid step <= tau_p / 4 = {:.3g} s: coupling.dtratio = 1 and "
                     "run.dt <= {:.3g} s",
                     want, want);
}

double kinetic_energy(MPI_Comm comm, const dem::ParticleStore& p) {
  double loc = 0, glob = 0;
  for (std::size_t i = 0; i < p.n_owned; ++i)
    loc += 0.5 * p.mass[i] * p.v[i].squaredNorm() + 0.5 / p.inv_inertia[i] * p.w[i].squaredNorm();
  MPI_Allreduce(&loc, &glob, 1, MPI_DOUBLE, MPI_SUM, comm);
  return glob;
}

} // namespace px::coupling
