#pragma once
/// \file Particle store: structure of arrays, owned particles in [0, n_owned), ghosts in
/// [n_owned, n_owned + n_ghost). Each field's parallel policy:
///   - made with a ghost  : id, type, radius, mass (static), x, v, w
///   - refreshed each step: x, v, w of ghosts (forward communication)
///   - moved on migration : all owned fields, contact history, integrator history
///   - never communicated : f, t (newton off: a rank computes the forces on its own particles)
///   - coupled runs only  : the fluid-drag state (fl_*), moved on migration like the AB2 history
#include "px/core/vec.hpp"

#include <cstdint>
#include <vector>

namespace px::dem {

/// Contact history of migrating particles as compressed rows, only valid during a rebuild
/// (between rebuilds the history lives in the pair and wall lists). Partner < 0 means wall
/// -(partner + 1).
struct HistoryRows {
  std::vector<std::int64_t> offset;  ///< n_owned + 1
  std::vector<std::int64_t> partner; ///< partner global id, or -(wall + 1)
  std::vector<Vec3> shear;           ///< tangential spring displacement [m]
};

class ParticleStore {
public:
  /// `ab2_history`: allocate Adams-Bashforth history arrays (only when that integrator runs);
  /// `fluid_state`: allocate the drag state of a coupled run (only with a fluid).
  explicit ParticleStore(bool ab2_history = false, bool fluid_state = false)
      : ab2_(ab2_history), fluid_(fluid_state) {}

  std::size_t n_owned = 0, n_ghost = 0;
  std::size_t size() const { return n_owned + n_ghost; }

  std::vector<std::int64_t> id;
  std::vector<std::int32_t> type;
  std::vector<double> radius, mass, inv_mass, inv_inertia;
  std::vector<Vec3> x, v, w, f, t;
  std::vector<Vec3> x0; ///< position at the last neighbour rebuild (owned)
  std::vector<Vec3> a_prev, v_prev, alpha_prev, w_prev; ///< Adams-Bashforth 2 history (owned)
  bool ab2() const { return ab2_; }
  /// Drag state of the exponential velocity Verlet of a coupled run (coupling/relaxation.hpp),
  /// owned particles; it lives across a migration, so it moves with the particle:
  std::vector<Vec3> fl_v0;  ///< v^n at the start of the step (pre_force to post_force) [m/s]
  std::vector<Vec3> fl_a0;  ///< non-drag acceleration a^n of the start of the step [m/s^2]
  std::vector<double> fl_k; ///< drag rate k = beta/m of the current time level [1/s]
  std::vector<Vec3> fl_ku;  ///< k u (u: fluid velocity at the particle) [m/s^2]
  std::vector<Vec3> fl_j;   ///< drag impulse received since the last fluid step [kg m/s]
  bool fluid() const { return fluid_; }

  /// Resize every array to hold `n` particles (owned + ghost); keeps existing content.
  void resize(std::size_t n);
  void reserve(std::size_t n);
  /// Grow the capacity to at least n (with 5 % slack) without doubling: keeps the memory per
  /// particle near the payload for large beds.
  void ensure_capacity(std::size_t n);
  /// Release spare capacity beyond 5 % of the current size (after set-up).
  void compact();
  /// Append an owned particle (only between set-up steps; moves ghosts if present).
  std::size_t add(std::int64_t gid, int ty, double r, double density, const Vec3& pos,
                  const Vec3& vel, const Vec3& omega);
  /// Set mass-derived fields for particle i from radius and density.
  void set_mass(std::size_t i, double r, double density);
  /// Copy particle `from` to slot `to` (all owned fields).
  void copy(std::size_t from, std::size_t to);
  /// Reorder owned particles: new slot k holds old particle perm[k].
  void permute_owned(const std::vector<std::uint32_t>& perm);

private:
  bool ab2_, fluid_;
  std::vector<std::int64_t> tmp_i64_;
  std::vector<double> tmp_d_;
  std::vector<Vec3> tmp_v_;
  std::vector<std::int32_t> tmp_i32_;
};

} // namespace px::dem
