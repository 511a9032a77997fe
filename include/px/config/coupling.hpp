#pragma once
/// \file The `[coupling]` section of a case (physics.md §1.2, §3, §7): read when a case has
/// both [fluid] and [[particles]]. Keys, defaults and ranges (docs/case-reference.md):
///   voidage_method   = "cube" | "centre"  ("cube")  deposit of particle volume (§7.2 / §7.1)
///   voidage_ratio    = n or [nx, ny, nz]  (1)       voidage cell edge / fluid cell edge (§7.3)
///   voidage_floor    = 0.3                (0, 1)    closures see max(eps, floor) (§7.5)
///   voidage_abort    = 0.05               [0, floor) stop the run below this voidage
///   drag             = "di-felice" | "ergun-wen-yu" | "gidaspow" | "beetstra"
///   drag_min_voidage = 0.25               (0, 1)
///   dtratio          = 1                  [1, 10000] particle steps per fluid step
///   filter_width     = 0 [m]              0 or >= the largest cell edge: Gaussian filter of
///                                         the exchange fields (coupling/filter.hpp)
///   self_slip_correction = true with a filter: drag on the undisturbed slip (self_slip.hpp)
///   sampling         = "trilinear" | "cell" ("trilinear") what the drag law sees (below)
///   wall_hindrance   = "none" | "richardson-zaki" ("none") drag factor of the column's walls
///   force_update     = "substep" | "fluid-step" ("substep") when the particles' fluid forces
///                                         are sampled (below)
#include "px/config/drag.hpp"

#include <array>
#include <string>

namespace px::config {

enum class VoidageMethod { Cube, Centre };

/// The TOML value of a method ("cube", "centre").
inline const char* name(VoidageMethod m) {
  return m == VoidageMethod::Cube ? "cube" : "centre";
}

struct Coupling {
  /// true when the case has [fluid] and [[particles]] (the two-way coupled solver runs)
  bool enabled = false;
  VoidageMethod voidage_method = VoidageMethod::Cube;
  /// Voidage cell edge over fluid cell edge per axis (thesis CELLRATIO, >= 1): a voidage cell
  /// holds ratio[0] x ratio[1] x ratio[2] fluid cells [-].
  std::array<int, 3> voidage_ratio{1, 1, 1};
  double voidage_floor = 0.3;  ///< fluid-cell voidage is clipped up to this for the closures [-]
  double voidage_abort = 0.05; ///< a fluid cell below this stops the run [-]
  Drag drag;                   ///< drag law and its voidage clamp
  /// Particle (DEM) steps per fluid step: the fluid step is dtratio * run.dt and the exchange
  /// is averaged over the sub-steps (thesis DTRATIO) [-].
  int dtratio = 1;
  /// `mode = "two-way"` (default): the fluid sees the particles' voidage and their reaction
  /// force. `"one-way"`: the fluid flows as if there were no particles (voidage 1, no exchange
  /// force); the particles still get its drag (with their local voidage in the law) and -V
  /// grad P. For dilute cases and for checking a drag setup against a known flow.
  bool two_way = true;
  /// Standard deviation sigma of the Gaussian filter of the exchange fields [m]: the drag's
  /// reaction, its implicit coefficient and the voidage the particles see are spread over it
  /// instead of one cell (coupling/filter.hpp). 0: no filter (cloud-in-cell on one cell).
  double filter_width = 0;
  /// With a filter: the drag acts on the undisturbed slip, the sampled slip corrected for the
  /// particle's own filtered disturbance (coupling/self_slip.hpp); the voidage in the law
  /// leaves the particle's own volume out.
  bool self_slip_correction = false;
  /// What the drag law sees at a particle. false ("trilinear", physics.md §7.4): the voidage
  /// and the interstitial velocity interpolated trilinearly to its centre. true ("cell"): the
  /// voidage of the cells its volume was deposited into (the deposit's weights, as for the
  /// pressure-gradient gather) and the superficial velocity eps_f u_f (continuous across a
  /// voidage jump), interpolated trilinearly, divided by that voidage: a particle in a bed
  /// cell sees that cell's eps and U / eps up to the bed's edge.
  bool cell_sampling = false;
  /// `wall_hindrance = "richardson-zaki"`: the drag of each particle type is multiplied by the
  /// factor that slows its single-particle settling from the law's u_t to Richardson & Zaki's
  /// u_i = u_t 10^(-d / D) in a column of hydraulic diameter D (coupling::wall_hindrance_factor;
  /// hydraulic_diameter() below). The unresolved drag laws know no walls; the column's no-slip
  /// walls act only on the fluid cells. Needs walls on x or y.
  bool wall_hindrance = false;
  /// `force_update = "fluid-step"`: the fluid forces on the particles (drag coefficient
  /// k = beta/m, k u and -V grad P) are sampled once per fluid step, after it, and kept over its
  /// dtratio particle steps (the exponential velocity Verlet then relaxes each particle towards
  /// u + a/k with a constant k); `"substep"` samples them at every particle step, at the
  /// step's predicted velocity. docs/performance.md, "Fluid forces once per fluid step", has
  /// the cost and the error against "substep".
  bool forces_per_fluid_step = false;
};

struct Domain;
/// Hydraulic diameter 4 A / P of the column's cross-section [0, Lx] x [0, Ly] over its walled
/// sides [m] (2 Lx Ly / (Lx + Ly) with walls on x and y; 2 Lx with walls on x alone, a slit);
/// 0 when x and y are both periodic.
double hydraulic_diameter(const Domain& d);

/// Throws InputError naming the key, its value and the allowed range (coupling.voidage_*).
void validate(const Coupling& c);

} // namespace px::config
