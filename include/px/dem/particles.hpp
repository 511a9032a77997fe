#pragma once
/// \file Particle store: structure of arrays, owned particles in [0, n_owned), ghosts in
/// [n_owned, n_owned + n_ghost), and the table of its fields.
///
/// Every per-particle array is a field declared once, with its type, unit and policy
/// (FieldSpec): what a ghost gets, whether it moves with a migrating particle, whether it is
/// checkpointed and whether it can be written to frames. Resize, copy, permutation, migration,
/// ghost exchange, checkpoints, frames and the state CSV iterate over the table, so a new field
/// is one declaration and cannot be forgotten in one of those paths. The core fields are
/// declared by the constructor; a model declares its own (declare_ab2_history() and
/// declare_drag_state() below, or add_field()), and a model that is not enabled declares nothing
/// and allocates nothing. Hot loops use the named arrays directly (p.x[i]); the table is walked
/// once per operation and field, never per particle and field in a virtual call.
#include "px/core/memory.hpp"
#include "px/core/vec.hpp"

#include <cstdint>
#include <deque>
#include <string>
#include <string_view>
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

enum class FieldType : std::uint8_t { Int64, Int32, Real, Vec3 };

/// What a ghost copy of a particle holds of a field.
enum class GhostPolicy : std::uint8_t {
  None,      ///< owned only: ghost slots hold no meaningful value
  AtSetup,   ///< copied when the ghost is made (each neighbour-list rebuild)
  EveryStep, ///< copied when the ghost is made and refreshed every step (forward exchange)
  SumBack    ///< ghosts accumulate contributions that are added onto the owner (reverse)
};

/// The declaration of one field.
struct FieldSpec {
  std::string name = {};  ///< unique; the checkpoint dataset is "dem/<name>"
  std::string unit = {};  ///< SI unit ("-" dimensionless)
  std::string doc = {};   ///< one line: what it is
  std::string model = {}; ///< who declared it ("particles", "Adams-Bashforth 2 integrator", ...)
  GhostPolicy ghost = GhostPolicy::None;
  bool migrate = true;    ///< moves with a particle to its new owner
  bool checkpoint = true; ///< written to checkpoints and read back by exact and portable restarts
  /// (checkpointed fields) a restart from a file without it is allowed: the field stays zero
  /// and its model derives it again; a case without it ignores it in a file
  bool resample = false;
  bool position = false; ///< a ghost across a periodic boundary gets the image shift
  /// Frame dataset name ("" = not an output field); with output_always it is in every frame,
  /// otherwise it is written when output.particle_fields names it.
  std::string output = {};
  bool output_always = false;
  bool state_csv = false;     ///< a column group of final_particles.csv (table order)
  std::string init_from = {}; ///< add(): a new particle starts with this field's value ("": zero)
};

struct Field {
  FieldSpec spec;
  FieldType type;
  void* data; ///< the std::vector<T> of `type`
  int components() const { return type == FieldType::Vec3 ? 3 : 1; }
  std::size_t bytes() const; ///< per particle
};

template <class T> constexpr FieldType field_type_of();
template <> constexpr FieldType field_type_of<std::int64_t>() {
  return FieldType::Int64;
}
template <> constexpr FieldType field_type_of<std::int32_t>() {
  return FieldType::Int32;
}
template <> constexpr FieldType field_type_of<double>() {
  return FieldType::Real;
}
template <> constexpr FieldType field_type_of<Vec3>() {
  return FieldType::Vec3;
}

/// Call fn(std::vector<T>&) with the array of field f.
template <class Fn> void with_array(const Field& f, Fn&& fn) {
  switch (f.type) {
  case FieldType::Int64:
    fn(*static_cast<std::vector<std::int64_t>*>(f.data));
    break;
  case FieldType::Int32:
    fn(*static_cast<std::vector<std::int32_t>*>(f.data));
    break;
  case FieldType::Real:
    fn(*static_cast<std::vector<double>*>(f.data));
    break;
  case FieldType::Vec3:
    fn(*static_cast<std::vector<Vec3>*>(f.data));
    break;
  }
}

/// Raw bytes of particle i of field f (element size f.bytes()).
char* field_bytes(const Field& f, std::size_t i);

class ParticleStore {
public:
  /// Declares the core fields (id, type, x, v, w, radius, mass, inverse mass and inertia, forces,
  /// the positions of the last rebuild).
  ParticleStore();
  ParticleStore(const ParticleStore&) = delete; ///< the table points into this object
  ParticleStore& operator=(const ParticleStore&) = delete;

  std::size_t n_owned = 0, n_ghost = 0;
  std::size_t size() const { return n_owned + n_ghost; }

  // core fields
  std::vector<std::int64_t> id;
  std::vector<std::int32_t> type;
  std::vector<double> radius, mass, inv_mass, inv_inertia;
  std::vector<Vec3> x, v, w, f, t;
  std::vector<Vec3> x0; ///< position at the last neighbour rebuild (owned)
  // model fields, empty unless their model declares them (declare_*() below)
  std::vector<Vec3> a_prev, v_prev, alpha_prev, w_prev; ///< Adams-Bashforth 2 history (owned)
  /// Drag state of the exponential velocity Verlet of a coupled run (dem/relaxation.hpp),
  /// owned particles; it lives across a migration, so it moves with the particle:
  std::vector<Vec3> fl_v0;  ///< v^n at the start of the step (pre_force to post_force) [m/s]
  std::vector<Vec3> fl_a0;  ///< non-drag acceleration a^n of the start of the step [m/s^2]
  std::vector<double> fl_k; ///< drag rate k = beta/m of the current time level [1/s]
  std::vector<Vec3> fl_ku;  ///< k u (u: fluid velocity at the particle) [m/s^2]
  std::vector<Vec3> fl_j;   ///< drag impulse received since the last fluid step [kg m/s]
  /// coupling.force_update = "fluid-step": the non-drag fluid force (-V grad P) sampled after
  /// the last fluid step, kept over its particle steps [N]
  std::vector<Vec3> fl_fp;
  /// Velocity Verlet with the predicted dashpot: the last half kick h a^n [m/s], owned and
  /// ghosts (refreshed every step): the contacts take v^{n+1} ~ v + dv_pred and v^n = v - dv_pred.
  std::vector<Vec3> dv_pred;
  /// neighbor.sort = "spatial": the Morton key of the particle's search bin at the last rebuild
  /// (dem/neighbor.hpp spatial_key), owned and ghosts (a periodic image carries its owner's key).
  /// Recomputed by every rebuild before it is read, so neither migrated nor checkpointed.
  std::vector<std::int64_t> sort_key;
  bool ab2() const { return has("a_prev"); }
  bool fluid() const { return has("fl_k"); }

  /// Declare a member array as a field (sized to the current particle count). Throws
  /// std::logic_error for a duplicate name or a ghost policy its type cannot take.
  template <class T> void declare(std::vector<T>& member, FieldSpec spec) {
    add_to_table(std::move(spec), field_type_of<T>(), &member);
    member.resize(size());
  }
  /// Declare a field whose array the store owns (a model's own per-particle state); the
  /// reference stays valid for the store's lifetime.
  template <class T> std::vector<T>& add_field(FieldSpec spec) {
    auto& arr = extra<T>().emplace_back(size()); // after the scratch array at front()
    add_to_table(std::move(spec), field_type_of<T>(), &arr);
    return arr;
  }
  const std::vector<Field>& fields() const { return fields_; }
  const Field* find(std::string_view name) const;
  bool has(std::string_view name) const { return find(name) != nullptr; }
  /// Bytes per particle a migration sends (without the contact history).
  std::size_t migrate_bytes() const;
  /// Bytes per particle of all declared fields.
  std::size_t bytes_per_particle() const;

  /// Resize every array to hold `n` particles (owned + ghost); keeps existing content.
  void resize(std::size_t n);
  void reserve(std::size_t n);
  /// Grow the capacity to at least n (with 5 % slack) without doubling: keeps the memory per
  /// particle near the payload for large beds.
  void ensure_capacity(std::size_t n);
  /// Release spare capacity beyond 5 % of the current size (after set-up).
  void compact();
  /// Append an owned particle (only between set-up steps; moves ghosts if present). Fields other
  /// than the core ones start from their init_from field or zero.
  std::size_t add(std::int64_t gid, int ty, double r, double density, const Vec3& pos,
                  const Vec3& vel, const Vec3& omega);
  /// Set mass-derived fields for particle i from radius and density.
  void set_mass(std::size_t i, double r, double density);
  /// Copy particle `from` to slot `to` (all fields).
  void copy(std::size_t from, std::size_t to);
  /// Reorder owned particles: new slot k holds old particle perm[k].
  void permute_owned(const std::vector<std::uint32_t>& perm);
  /// Bytes held by the permutation scratch (0 between rebuilds: permute_owned frees it).
  std::size_t scratch_bytes() const {
    return capacity_bytes(extra_i64_.front()) + capacity_bytes(extra_i32_.front()) +
           capacity_bytes(extra_d_.front()) + capacity_bytes(extra_v_.front());
  }

private:
  void add_to_table(FieldSpec spec, FieldType type, void* data);
  template <class T> std::deque<std::vector<T>>& extra();
  std::vector<Field> fields_;
  std::vector<int> init_from_; ///< per field: index of its init_from field, or -1
  /// Arrays of add_field(); front() of each is the permutation scratch of its type.
  std::deque<std::vector<std::int64_t>> extra_i64_ = std::deque<std::vector<std::int64_t>>(1);
  std::deque<std::vector<std::int32_t>> extra_i32_ = std::deque<std::vector<std::int32_t>>(1);
  std::deque<std::vector<double>> extra_d_ = std::deque<std::vector<double>>(1);
  std::deque<std::vector<Vec3>> extra_v_ = std::deque<std::vector<Vec3>>(1);
  template <class T> std::vector<T>& scratch() { return extra<T>().front(); }
};

template <> inline std::deque<std::vector<std::int64_t>>& ParticleStore::extra() {
  return extra_i64_;
}
template <> inline std::deque<std::vector<std::int32_t>>& ParticleStore::extra() {
  return extra_i32_;
}
template <> inline std::deque<std::vector<double>>& ParticleStore::extra() {
  return extra_d_;
}
template <> inline std::deque<std::vector<Vec3>>& ParticleStore::extra() {
  return extra_v_;
}

/// The integrators' fields: the Adams-Bashforth 2 history (a_prev, v_prev, alpha_prev, w_prev)
/// and the drag state of a coupled run's exponential velocity Verlet (fl_*).
void declare_ab2_history(ParticleStore& p);
void declare_drag_state(ParticleStore& p);
/// The fluid force kept over a fluid step (fl_fp) of coupling.force_update = "fluid-step".
void declare_kept_fluid_force(ParticleStore& p);
/// The half kick of velocity Verlet for the predicted dashpots (dv_pred).
void declare_dashpot_predictor(ParticleStore& p);
/// The spatial sort key (sort_key) of neighbor.sort = "spatial".
void declare_sort_key(ParticleStore& p);

} // namespace px::dem
