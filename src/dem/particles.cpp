#include "px/dem/particles.hpp"
#include "px/core/memory.hpp"

#include <algorithm>
#include <cstring>
#include <fmt/format.h>
#include <numbers>
#include <stdexcept>

namespace px::dem {

std::size_t Field::bytes() const {
  switch (type) {
  case FieldType::Int64:
    return sizeof(std::int64_t);
  case FieldType::Int32:
    return sizeof(std::int32_t);
  case FieldType::Real:
    return sizeof(double);
  case FieldType::Vec3:
    return sizeof(Vec3);
  }
  return 0;
}

char* field_bytes(const Field& f, std::size_t i) {
  char* base = nullptr;
  with_array(f, [&](auto& a) { base = reinterpret_cast<char*>(a.data()); });
  return base + i * f.bytes();
}

ParticleStore::ParticleStore() {
  static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 must be three packed doubles");
  const std::string m = "particles";
  using G = GhostPolicy;
  // Table order is the column order of final_particles.csv and of the frames' fixed fields.
  declare(id, {.name = "id",
               .unit = "-",
               .doc = "global particle id",
               .model = m,
               .ghost = G::AtSetup,
               .output = "id",
               .output_always = true,
               .state_csv = true});
  declare(type, {.name = "type",
                 .unit = "-",
                 .doc = "particle type (0-based, [[particles]] order)",
                 .model = m,
                 .ghost = G::AtSetup,
                 .output = "type",
                 .output_always = true,
                 .state_csv = true});
  declare(x, {.name = "x",
              .unit = "m",
              .doc = "centre position",
              .model = m,
              .ghost = G::EveryStep,
              .position = true,
              .output = "position",
              .output_always = true,
              .state_csv = true});
  declare(v, {.name = "v",
              .unit = "m/s",
              .doc = "velocity",
              .model = m,
              .ghost = G::EveryStep,
              .output = "velocity",
              .output_always = true,
              .state_csv = true});
  declare(w, {.name = "w",
              .unit = "1/s",
              .doc = "angular velocity",
              .model = m,
              .ghost = G::EveryStep,
              .output = "omega",
              .output_always = true,
              .state_csv = true});
  declare(radius, {.name = "radius",
                   .unit = "m",
                   .doc = "radius",
                   .model = m,
                   .ghost = G::AtSetup,
                   .output = "radius",
                   .output_always = true,
                   .state_csv = true});
  declare(mass, {.name = "mass",
                 .unit = "kg",
                 .doc = "mass",
                 .model = m,
                 .ghost = G::AtSetup,
                 .output = "mass",
                 .state_csv = true});
  declare(inv_mass,
          {.name = "inv_mass", .unit = "1/kg", .doc = "1 / mass", .model = m, .ghost = G::AtSetup});
  declare(inv_inertia, {.name = "inv_inertia",
                        .unit = "1/(kg m^2)",
                        .doc = "1 / moment of inertia (solid sphere)",
                        .model = m,
                        .ghost = G::AtSetup});
  declare(f, {.name = "f",
              .unit = "N",
              .doc = "total force of the last force evaluation",
              .model = m,
              .output = "force"});
  declare(t, {.name = "t",
              .unit = "N m",
              .doc = "total torque of the last force evaluation",
              .model = m,
              .output = "torque"});
  // x0 is reset for every particle at each rebuild, after the migration: not migrated
  declare(x0, {.name = "x0",
               .unit = "m",
               .doc = "position at the last neighbour-list rebuild",
               .model = m,
               .migrate = false,
               .init_from = "x"});
}

void declare_ab2_history(ParticleStore& p) {
  const std::string m = "Adams-Bashforth 2 integrator";
  p.declare(
      p.a_prev,
      {.name = "a_prev", .unit = "m/s^2", .doc = "acceleration of the previous step", .model = m});
  p.declare(p.v_prev, {.name = "v_prev",
                       .unit = "m/s",
                       .doc = "velocity of the previous step",
                       .model = m,
                       .init_from = "v"});
  p.declare(p.alpha_prev, {.name = "alpha_prev",
                           .unit = "1/s^2",
                           .doc = "angular acceleration of the previous step",
                           .model = m});
  p.declare(p.w_prev, {.name = "w_prev",
                       .unit = "1/s",
                       .doc = "angular velocity of the previous step",
                       .model = m,
                       .init_from = "w"});
}

void declare_dashpot_predictor(ParticleStore& p) {
  // set by every step's first kick before any use, so not checkpointed; it migrates because the
  // rebuild comes between that kick and the forces
  p.declare(p.dv_pred, {.name = "dv_pred",
                        .unit = "m/s",
                        .doc = "half kick h a^n of the step (dashpot velocity predictor)",
                        .model = "velocity-Verlet dashpot predictor",
                        .ghost = GhostPolicy::EveryStep,
                        .checkpoint = false});
}

void declare_sort_key(ParticleStore& p) {
  p.declare(p.sort_key, {.name = "sort_key",
                         .unit = "-",
                         .doc = "Morton key of the search bin at the last rebuild (memory order)",
                         .model = "spatial sort",
                         .ghost = GhostPolicy::AtSetup,
                         .migrate = false,
                         .checkpoint = false});
}

void declare_drag_state(ParticleStore& p) {
  const std::string m = "fluid coupling";
  p.declare(p.fl_v0, {.name = "fl_v0",
                      .unit = "m/s",
                      .doc = "velocity at the start of the step",
                      .model = m,
                      .init_from = "v"});
  p.declare(p.fl_a0, {.name = "fl_a0",
                      .unit = "m/s^2",
                      .doc = "non-drag acceleration at the start of the step",
                      .model = m});
  p.declare(p.fl_ku, {.name = "fl_ku",
                      .unit = "m/s^2",
                      .doc = "drag rate times the fluid velocity at the particle",
                      .model = m});
  p.declare(p.fl_j, {.name = "fl_j",
                     .unit = "kg m/s",
                     .doc = "drag impulse received since the last fluid step",
                     .model = m});
  p.declare(p.fl_k, {.name = "fl_k",
                     .unit = "1/s",
                     .doc = "drag rate beta/m of the current step",
                     .model = m,
                     .output = "drag_rate"});
}

void declare_kept_fluid_force(ParticleStore& p) {
  // migrated and checkpointed: the particle steps up to the next fluid step use it; a restart
  // from a run that sampled at every step samples it once (FluidForces::resample_kept_force)
  p.declare(p.fl_fp, {.name = "fl_fp",
                      .unit = "N",
                      .doc = "non-drag fluid force sampled after the last fluid step",
                      .model = "fluid forces once per fluid step",
                      .resample = true});
}

void ParticleStore::add_to_table(FieldSpec spec, FieldType ftype, void* data) {
  if (spec.name.empty() || has(spec.name))
    throw std::logic_error(fmt::format("particle field '{}' declared twice", spec.name));
  for (const Field& g : fields_)
    if (!spec.output.empty() && g.spec.output == spec.output)
      throw std::logic_error(fmt::format("particle output name '{}' declared twice", spec.output));
  const bool real = ftype == FieldType::Real || ftype == FieldType::Vec3;
  if ((spec.ghost == GhostPolicy::EveryStep || spec.ghost == GhostPolicy::SumBack) && !real)
    throw std::logic_error(fmt::format("particle field '{}': only real fields can be refreshed "
                                       "on or summed back from ghosts",
                                       spec.name));
  if (spec.position && ftype != FieldType::Vec3)
    throw std::logic_error(fmt::format("particle field '{}': a position is a Vec3", spec.name));
  int from = -1;
  if (!spec.init_from.empty()) {
    for (std::size_t k = 0; k < fields_.size(); ++k)
      if (fields_[k].spec.name == spec.init_from) from = int(k);
    if (from < 0 || fields_[std::size_t(from)].type != ftype)
      throw std::logic_error(fmt::format("particle field '{}': init_from '{}' is not a declared "
                                         "field of the same type",
                                         spec.name, spec.init_from));
  }
  fields_.push_back({std::move(spec), ftype, data});
  init_from_.push_back(from);
}

const Field* ParticleStore::find(std::string_view name) const {
  for (const Field& fd : fields_)
    if (fd.spec.name == name) return &fd;
  return nullptr;
}

std::size_t ParticleStore::migrate_bytes() const {
  std::size_t b = 0;
  for (const Field& fd : fields_)
    if (fd.spec.migrate) b += fd.bytes();
  return b;
}

std::size_t ParticleStore::bytes_per_particle() const {
  std::size_t b = 0;
  for (const Field& fd : fields_) b += fd.bytes();
  return b;
}

void ParticleStore::resize(std::size_t n) {
  for (const Field& fd : fields_) with_array(fd, [&](auto& a) { a.resize(n); });
}

void ParticleStore::reserve(std::size_t n) {
  for (const Field& fd : fields_) with_array(fd, [&](auto& a) { a.reserve(n); });
}

void ParticleStore::ensure_capacity(std::size_t n) {
  if (n <= x.capacity()) return;
  const std::size_t cap = n + n / 20 + 16;
  reserve(cap);
}

void ParticleStore::compact() {
  const std::size_t n = size(), cap = n + n / 20 + 16;
  for (const Field& fd : fields_)
    with_array(fd, [&](auto& arr) {
      if (arr.capacity() > cap) {
        std::remove_reference_t<decltype(arr)> fresh;
        fresh.reserve(cap);
        fresh.assign(arr.begin(), arr.end());
        arr.swap(fresh);
      }
    });
}

void ParticleStore::set_mass(std::size_t i, double r, double density) {
  radius[i] = r;
  mass[i] = density * 4.0 / 3.0 * std::numbers::pi * r * r * r;
  inv_mass[i] = 1.0 / mass[i];
  inv_inertia[i] = 1.0 / (0.4 * mass[i] * r * r); // solid sphere I = 2/5 m r^2
}

std::size_t ParticleStore::add(std::int64_t gid, int ty, double r, double density, const Vec3& pos,
                               const Vec3& vel, const Vec3& omega) {
  const std::size_t i = n_owned;
  resize(n_owned + n_ghost + 1);
  if (n_ghost) copy(i, n_owned + n_ghost); // keep ghost block contiguous (set-up only)
  for (const Field& fl : fields_) std::memset(field_bytes(fl, i), 0, fl.bytes());
  id[i] = gid, type[i] = ty;
  set_mass(i, r, density);
  x[i] = pos, v[i] = vel, w[i] = omega;
  for (std::size_t k = 0; k < fields_.size(); ++k)
    if (init_from_[k] >= 0)
      std::memcpy(field_bytes(fields_[k], i), field_bytes(fields_[std::size_t(init_from_[k])], i),
                  fields_[k].bytes());
  ++n_owned;
  return i;
}

void ParticleStore::copy(std::size_t from, std::size_t to) {
  for (const Field& fd : fields_) with_array(fd, [&](auto& a) { a[to] = a[from]; });
}

void ParticleStore::permute_owned(const std::vector<std::uint32_t>& perm) {
  const std::size_t n = perm.size();
  for (const Field& fd : fields_)
    with_array(fd, [&](auto& a) {
      using T = typename std::remove_reference_t<decltype(a)>::value_type;
      auto& tmp = scratch<T>();
      tmp.resize(n);
      for (std::size_t k = 0; k < n; ++k) tmp[k] = a[perm[k]];
      std::copy(tmp.begin(), tmp.end(), a.begin());
    });
  // the scratch of each type (up to 24 B per particle) is needed only here, at a rebuild
  release(scratch<std::int64_t>()), release(scratch<std::int32_t>());
  release(scratch<double>()), release(scratch<Vec3>());
}

} // namespace px::dem
