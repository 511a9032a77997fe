#pragma once
/// \file The `[fluid]` section of a case: the volume-averaged fluid on the staggered grid
/// (physics.md §1-2), its boundary conditions, the SIMPLE and linear-solver controls, and the
/// fields a fluid-only case prescribes in place of particles (voidage, momentum sources).
/// docs/case-reference.md documents every key.
#include "px/core/vec.hpp"

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace px::config {

/// Boundary type of one face of the column. Periodic comes from domain.periodic only.
enum class FaceBC { NoSlip, FreeSlip, Periodic, Inlet, Outlet };
const char* name(FaceBC b);

enum class InletKind { Uniform, Distributor, Profile };
enum class Convection { Upwind, VanLeer };

/// One KSP: defaults from the case file; PETSc's command-line options override them
/// (pressure: no prefix, so -ksp_type/-pc_type/-ksp_monitor act on it; momentum: -mom_ prefix).
struct SolverOptions {
  std::string ksp_type, pc_type;
  double rtol = 1e-8;
  double atol = 1e-50;
  int max_iterations = 1000;
  double sor_omega = 1.8;            ///< used when pc_type = "sor"
  std::string norm = "default";      ///< "default", "unpreconditioned", "preconditioned"
  bool reuse_preconditioner = false; ///< keep the PC of the first solve of each step
  /// with reuse_preconditioner: keep it over this many fluid steps (built at the first SIMPLE
  /// iteration of steps counted from the start of the run that are multiples of it; pressure only)
  int preconditioner_steps = 1;
  /// GAMG: rebuild the interpolation (prolongators) every this many steps, reuse it between
  /// (pressure only). Steps are counted from the start of the run, so a restart at a multiple
  /// of it continues bit for bit.
  int interpolation_refresh = 10;
};

/// Inlet at z = 0: superficial velocity along +z. The velocity is multiplied by a time factor
/// that the timeline (or a test) sets; 1 by default.
struct Inlet {
  InletKind kind = InletKind::Uniform;
  double velocity = 0;            ///< mean superficial velocity [m/s]
  double hole_diameter = 0;       ///< distributor [m]
  std::array<int, 2> holes{0, 0}; ///< distributor: holes along x and y (square pattern)
  double open_area = 0;           ///< distributor: open area fraction (alternative to holes)
  std::string pattern = "square"; ///< with open_area: "square" or "triangular" pitch
  std::string profile_path;       ///< profile: CSV, one row per y cell, nx velocities [m/s]
  std::vector<double> profile;    ///< profile values, row-major (j * nx + i)
};

/// A box region [lo, hi): a cell belongs to it when its centre lies inside.
struct Region {
  Vec3 lo{0, 0, 0}, hi{0, 0, 0};
  bool contains(const Vec3& x) const {
    return x[0] >= lo[0] && x[0] < hi[0] && x[1] >= lo[1] && x[1] < hi[1] && x[2] >= lo[2] &&
           x[2] < hi[2];
  }
};

/// Prescribed voidage of a fluid-only case: a base value, boxes of other values, and an
/// optional travelling wave eps += amplitude sin(2 pi (z - speed t) / wavelength).
struct VoidageSpec {
  double value = 1.0;
  std::vector<std::pair<Region, double>> regions;
  double wave_amplitude = 0, wave_length = 1, wave_speed = 0;
  /// Optional cell-wise random field uniform in [random_min, random_max] (replaces value and
  /// regions; a stress test for the pressure solver), hashed from (seed, global cell index).
  bool random = false;
  double random_min = 0.4, random_max = 1.0;
  std::uint64_t random_seed = 1;
};

/// Prescribed momentum source per cell: a constant force density, or the Ergun drag of a fixed
/// bed of spheres of the given diameter (beta = 150 mu (1-eps)^2/(eps d^2) + 1.75 rho (1-eps)|u|/d,
/// force on the fluid -beta u, u interstitial; physics.md §3.3.2).
struct Source {
  enum class Kind { Force, Ergun } kind = Kind::Force;
  Region region;
  Vec3 force{0, 0, 0}; ///< [N/m^3]
  double diameter = 0; ///< Ergun particle diameter [m]
};

struct Simple {
  bool simplec = false; ///< SIMPLEC (van Doormaal & Raithby 1984): d = A / (a_P - sum a_nb)
  int max_iterations = 200;
  int min_iterations = 1;
  double momentum_tolerance = 1e-6; ///< normalised momentum residual
  double mass_tolerance = 1e-6;     ///< continuity residual / reference mass flow
  double relax_velocity = 0.7;      ///< implicit (Patankar) under-relaxation of momentum
  double relax_pressure = 0.3;      ///< pressure update P += alpha P'
  bool log_iterations = false;      ///< one log line per outer iteration
};

struct Fluid {
  bool enabled = false;
  double density = 0;   ///< [kg/m^3]
  double viscosity = 0; ///< [Pa s]
  Convection convection = Convection::Upwind;
  Vec3 initial_velocity{0, 0, 0}; ///< interstitial, everywhere but the boundaries [m/s]
  /// Mean pressure gradient along the periodic axes [Pa/m]: P = P' + G.x with P' periodic. It
  /// drives a periodic flow (the fluid gets -eps G per volume, a particle -V G). `weight_gradient`:
  /// G is the weight of the mixture per volume, (rho_f V_fluid + m_particles) g / V along the
  /// periodic axes, renewed with g (a suspension that neither sinks nor rises as a whole).
  Vec3 mean_pressure_gradient{0, 0, 0};
  bool weight_gradient = false;
  /// Faces x-, x+, y-, y+, z- (bottom), z+ (top).
  std::array<FaceBC, 6> bc{FaceBC::NoSlip, FaceBC::NoSlip, FaceBC::NoSlip,
                           FaceBC::NoSlip, FaceBC::Inlet,  FaceBC::Outlet};
  Vec3 top_velocity{0, 0, 0}; ///< tangential velocity of a top wall (lid-driven cavity) [m/s]
  double outlet_pressure = 0; ///< [Pa]
  Inlet inlet;
  Simple simple;
  SolverOptions pressure{"cg", "gamg", 1e-8, 1e-50, 1000, 1.8, "default", true};
  SolverOptions momentum{"bcgs", "bjacobi", 1e-6, 1e-50, 200, 1.0, "default", false};
  VoidageSpec voidage;
  std::vector<Source> sources;
  bool closed() const { return bc[4] != FaceBC::Inlet && bc[5] != FaceBC::Outlet; }
};

} // namespace px::config
