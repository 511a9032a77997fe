#pragma once
/// \file The coupling watchdog, evaluated by the run driver (run/driver.hpp) after every fluid
/// step of a coupled run.
#include "px/config/case.hpp"
#include "px/dem/particles.hpp"

#include <cstdint>
#include <mpi.h>
#include <string>

namespace px::coupling {

/// Watchdog of a coupled run, evaluated after every fluid step (docs/design.md, "Coupling
/// watchdog"): the particle-side and the fluid-side symptoms of an unstable exchange, with a
/// reference scale that no fluidized bed reaches.
///  - U_ref = sqrt(2 g H) + U_in / eps_min + v_0: the speed of a particle falling the whole column
///    plus the interstitial inlet speed at the densest packing plus the rms speed of the
///    particles at the start; E_ref = M U_ref^2 / 2 for the particle
///    mass M. The kinetic energy of the particles may not exceed E_ref (rms speed above U_ref),
///    and may not grow by more than x1.5 per fluid step for 8 fluid steps in a row once above
///    E_ref / 100 (a bed starting from rest accelerates at most linearly: x1.5 per step only in
///    its first few steps, from far below E_ref / 100).
///  - the inlet pressure (relative to the outlet) swings: its change from one fluid step to the
///    next flips sign and grows in magnitude, above rho_f g H + W / A, 6 fluid steps in a row
///    (the odd-even instability of a dense suspension whose relaxation time is below the fluid
///    step: measured x1.15 per fluid step, 1e5 -> 5e6 Pa in 36 fluid steps);
///  - dp_ref = rho_f g H + W / A + dp_Ergun (the fluid column, the bed weight per area, and the
///    Ergun pressure drop of the bed packed at eps_min with the smallest particles at U_in): the
///    inlet pressure, relative to the outlet, may not differ by more than 20 dp_ref.
/// A firing watchdog stops the run with the particle relaxation time against the fluid step,
/// the known cause of this instability, and the setting that avoids it (fluid step <= tau_p/4).
class Watchdog {
public:
  /// particle_mass [kg], solid_volume [m^3], initial_ke [J]: of all particles at the start (the
  /// rms speed of the initial kinetic energy adds to U_ref: particles started moving, in zero
  /// gravity, are not a blow-up).
  Watchdog(const config::Case& c, double particle_mass, double solid_volume, double initial_ke = 0);
  /// ke: particle kinetic energy [J]; dp: inlet minus outlet pressure [Pa]; inflow: the inlet's
  /// mass flow now [kg/s] (the largest so far sets U_in). Same values on all ranks. Throws
  /// RuntimeFailure naming the symptom, the likely cause and the safe setting.
  void check(std::int64_t step, double t, double ke, double dp, double inflow);
  /// The fluid step <= tau_p / 4 (measured on a bed at solid fraction 0.45: tau_p / 4.5 stable,
  /// tau_p / 2.25 and longer unstable; cases/tests/stiff-suspension.toml), as a setting.
  std::string safe_setting() const;
  bool fluid_step_long() const { return dt_fluid_ > tau_p_ / 4; }
  double tau_p() const { return tau_p_; }

private:
  double mass_ = 0, solid_volume_ = 0;
  double fall_ = 0, eps_min_ = 1, area_ = 1, rho_ = 1, u_in_ = 0, mu_ = 0, d_ = 1;
  double u_ref_ = 0, e_ref_ = 0, dp_ref_ = 0, tau_p_ = 0, dt_ = 0, dt_fluid_ = 0, ke_last_ = 0;
  double dp_last_ = 0, change_last_ = 0, v0_ = 0;
  double height_ = 0, u_last_ = 0; ///< column height [m]; superficial inflow at the last check
  int growing_ = 0, swinging_ = 0;
  std::int64_t fluid_steps_ = 0;
};

/// Kinetic energy (translational and rotational) of all particles [J] (collective).
double kinetic_energy(MPI_Comm comm, const dem::ParticleStore& p);

} // namespace px::coupling
