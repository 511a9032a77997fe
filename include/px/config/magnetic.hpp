#pragma once
/// \file The `[magnetic]` section (physics.md §5): external field sources, the magnetophoretic
/// force on susceptible particles and the force between their induced point dipoles. A case
/// without the section (or whose particles all have zero susceptibility) builds no magnetic
/// model, declares no field and pays nothing.
#include "px/core/vec.hpp"

#include <string>
#include <vector>

namespace px::config {

/// One external field source. Sources add: B = sum of their fields, (B.grad)B from the sum.
enum class FieldSourceKind {
  Uniform,  ///< B = B0 everywhere: magnetizes, no force of its own
  Gradient, ///< B_a = B0_a + G_a x_a, each component linear along its own axis
  Force,    ///< (B.grad)B = K given directly [T^2/m]; no field (moments need another source)
  Profile   ///< tabulated axial field B_z(z) with its gradient, linear between the points
};
const char* name(FieldSourceKind k);

struct FieldSource {
  FieldSourceKind kind = FieldSourceKind::Uniform;
  Vec3 b0{0, 0, 0};       ///< uniform, gradient: B0 [T]
  Vec3 gradient{0, 0, 0}; ///< gradient: G [T/m]
  Vec3 force{0, 0, 0};    ///< force: K = (B.grad)B [T^2/m]
  /// profile: heights [m] (strictly increasing) and the axial field there [T]
  std::vector<double> z, bz;
  std::string path; ///< profile: the CSV it came from ("" when given inline)
};

struct Magnetic {
  bool enabled = false;             ///< the case has a [magnetic] section
  std::vector<FieldSource> sources; ///< [[magnetic.source]]
  /// The force between induced point dipoles (physics.md §5.4) between particles closer than
  /// cutoff (r_i + r_j) centre to centre.
  bool dipoles = false;
  double cutoff = 3.0; ///< in contact distances r_i + r_j [-]
  /// Whether some source has a field (uniform, gradient, profile): moments need one.
  bool has_field() const;
  /// Whether some source exerts a force on a single particle (gradient, force, profile).
  bool has_force() const;
};

} // namespace px::config
