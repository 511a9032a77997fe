#pragma once
/// \file The `[magnetic]` section (physics.md §5): external field sources, the magnetophoretic
/// force on susceptible particles and the force between their induced point dipoles. A case
/// without the section (or whose particles all have zero susceptibility) builds no magnetic
/// model, declares no field and pays nothing.
#include "px/core/vec.hpp"

#include <algorithm>
#include <string>
#include <vector>

namespace px::config {

inline constexpr double kMu0 = 1.25663706212e-6; ///< vacuum permeability [T m/A] (CODATA 2018)
/// magnetic.update_every = "auto": the dipole forces are held for at most this fraction of the
/// contact time (docs/verification.md, "Held dipole forces", measures the error it brings) ...
inline constexpr double kDipoleHoldFraction = 0.2;
/// ... and at most this many steps
inline constexpr int kMaxAutoDipoleHold = 10;

/// One external field source. Sources add: B = sum of their fields, (B.grad)B from the sum.
enum class FieldSourceKind {
  Uniform,  ///< B = B0 everywhere: magnetizes, no force of its own
  Gradient, ///< B_a = B0_a + G_a x_a, each component linear along its own axis
  Force,    ///< (B.grad)B = K given directly [T^2/m]; no field (moments need another source)
  Profile,  ///< tabulated axial field B_z(z) with its gradient (cubic Hermite between points)
  Coil      ///< a circular or rectangular coil of N turns carrying I, axis along x, y or z
};
const char* name(FieldSourceKind k);

struct FieldSource {
  FieldSourceKind kind = FieldSourceKind::Uniform;
  Vec3 b0{0, 0, 0};       ///< uniform, gradient: B0 [T]
  Vec3 gradient{0, 0, 0}; ///< gradient: G [T/m]
  Vec3 force{0, 0, 0};    ///< force: K = (B.grad)B [T^2/m]
  /// profile: heights [m] (strictly increasing) and the axial field there [T]
  std::vector<double> z, bz;
  std::string path;       ///< profile: the CSV it came from ("" when given inline)
  Vec3 centre{0, 0, 0};   ///< coil: centre of the loop [m]
  bool rectangle = false; ///< coil: rectangular (sides) instead of circular (radius)
  /// coil: its axis (0 x, 1 y, 2 z). The coil's own frame is the cyclic one whose third axis is
  /// this one: (y, z, x) for x, (z, x, y) for y, (x, y, z) for z; `sides` and a positive
  /// current (counter-clockwise seen from the axis' + end) are in that frame.
  int axis = 2;
  double radius = 0;             ///< coil: loop radius [m]
  double side_x = 0, side_y = 0; ///< rectangular coil: sides along the frame's first two axes [m]
  /// coil: its smallest size (radius, or half the shorter side) [m]
  double coil_size() const { return rectangle ? 0.5 * std::min(side_x, side_y) : radius; }
  double turns = 1;   ///< coil: number of turns
  double current = 0; ///< coil: current per turn [A] (positive: counter-clockwise seen from +z)
};

struct Magnetic {
  bool enabled = false;             ///< the case has a [magnetic] section
  std::vector<FieldSource> sources; ///< [[magnetic.source]]
  /// The force between induced point dipoles (physics.md §5.4) between particles closer than
  /// cutoff (r_i + r_j) centre to centre.
  bool dipoles = false;
  double cutoff = 3.0; ///< in contact distances r_i + r_j [-]
  /// Mutual induction: each moment from the external field plus its neighbours' dipole fields
  /// (within the cutoff), this many fixed-point iterations per force evaluation (0: off)
  int mutual_iterations = 0;
  /// The dipole forces are evaluated every this many steps and held in between (a multiple
  /// time step: they vary with the particles' separations, far slower than the contacts that
  /// set dt). `update_every = "auto"` (resolved with the case's dt and contact time t_c): the
  /// steps within kDipoleHoldFraction t_c, at most kMaxAutoDipoleHold; 1: every step.
  int update_every = 1;
  bool update_auto = true; ///< update_every was "auto" (or absent)
  /// Coils: node spacing of the grid their field and its gradient are cached on [m] (0: the
  /// exact loop field at every particle and step; default: the smallest coil radius / 32)
  double coil_cache_spacing = 0;
  /// Chain drag reduction (Cruz-Fierro; physics.md §3.3.3), [magnetic.chain_drag]: the drag of
  /// each susceptible particle times psi = clamp(1 - a S^b, psi_min, 1), S the chain strength
  /// chi_eff^2 |B|^2 / (mu0 (rho_p - rho_f) |g| d) (mu0 M^2 over the effective weight per area,
  /// M = chi_eff |B| / mu0). The thesis' OCR gives a = 0.56, b = 0.62 and only the denominator of
  /// S: both are unconfirmed against Cruz-Fierro (2005), hence keys.
  struct ChainDrag {
    bool enabled = false;
    double coefficient = 0.56; ///< a [-]
    double exponent = 0.62;    ///< b [-]
    double min_factor = 0.2;   ///< psi_min [-], a guard (psi reaches 0 at S = 2.55)
  } chain_drag;
  /// Whether some source has a field (uniform, gradient, profile): moments need one.
  bool has_field() const;
  /// Whether some source exerts a force on a single particle (gradient, force, profile).
  bool has_force() const;
};

} // namespace px::config
