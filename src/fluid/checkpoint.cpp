/// Solver::save / Solver::restore: the fluid part of a checkpoint. Fields go through PETSc's
/// natural ordering (x fastest over the whole grid), so the file does not depend on the rank
/// layout and a restart on any rank count reads the same values.
#include "px/io/checkpoint.hpp"
#include "px/core/error.hpp"
#include "px/fluid/access.hpp"
#include "px/fluid/solver.hpp"

#include <array>
#include <fmt/format.h>
#include <petscdmda.h>

namespace px::fluid {

namespace {
struct Field {
  std::string name;
  DM dm;
  Vec v;
};

/// The fields a checkpoint holds; source fields only where allocated.
std::vector<Field> fields_of(const grid::StaggeredGrid& g, Vec p, Vec eps, Vec eps_old,
                             const std::array<OwnedVec, 3>& u, const std::array<OwnedVec, 3>& u_old,
                             const std::array<OwnedVec, 3>& force, Vec beta) {
  const DM cdm = g.cell_dm();
  std::vector<Field> f = {
      {"pressure", cdm, p}, {"voidage", cdm, eps}, {"voidage_old", cdm, eps_old}};
  for (int c = 0; c < 3; ++c) {
    f.push_back({fmt::format("u{}", "xyz"[c]), g.face_dm(c), u[c]});
    f.push_back({fmt::format("u{}_old", "xyz"[c]), g.face_dm(c), u_old[c]});
    if (force[c]) f.push_back({fmt::format("force_{}", "xyz"[c]), cdm, force[c]});
  }
  if (beta) f.push_back({"drag_coefficient", cdm, beta});
  return f;
}

void save_field(io::CheckpointWriter& w, const Field& f) {
  OwnedVec nat;
  PX_CHECK_PETSC(DMDACreateNaturalVector(f.dm, nat.out()));
  PX_CHECK_PETSC(DMDAGlobalToNaturalBegin(f.dm, f.v, INSERT_VALUES, nat));
  PX_CHECK_PETSC(DMDAGlobalToNaturalEnd(f.dm, f.v, INSERT_VALUES, nat));
  PetscInt lo, hi, n;
  PX_CHECK_PETSC(VecGetOwnershipRange(nat, &lo, &hi));
  PX_CHECK_PETSC(VecGetSize(nat, &n));
  const PetscScalar* a;
  PX_CHECK_PETSC(VecGetArrayRead(nat, &a));
  w.range("fluid/" + f.name, a, lo, hi - lo, n);
  PX_CHECK_PETSC(VecRestoreArrayRead(nat, &a));
}

void restore_field(const io::CheckpointReader& r, const Field& f) {
  OwnedVec nat;
  PX_CHECK_PETSC(DMDACreateNaturalVector(f.dm, nat.out()));
  PetscInt lo, hi, n;
  PX_CHECK_PETSC(VecGetOwnershipRange(nat, &lo, &hi));
  PX_CHECK_PETSC(VecGetSize(nat, &n));
  // the same verdict on every rank (a short field would fail only on the last ranks' reads)
  if (const std::int64_t have = r.extent("fluid/" + f.name); have != std::int64_t(n)) {
    throw InputError(fmt::format("restart file {}: fluid field '{}' has {} values, this grid {}",
                                 r.path(), f.name, have, std::int64_t(n)));
  }
  std::vector<double> buf;
  r.read("fluid/" + f.name, lo, hi - lo, 1, buf);
  PetscScalar* a;
  PX_CHECK_PETSC(VecGetArray(nat, &a));
  std::copy(buf.begin(), buf.end(), a);
  PX_CHECK_PETSC(VecRestoreArray(nat, &a));
  PX_CHECK_PETSC(DMDANaturalToGlobalBegin(f.dm, nat, INSERT_VALUES, f.v));
  PX_CHECK_PETSC(DMDANaturalToGlobalEnd(f.dm, nat, INSERT_VALUES, f.v));
}
} // namespace

void Solver::save(io::CheckpointWriter& w) const {
  w.attr("fluid.time", time_);
  w.attr("fluid.steps", std::int64_t(nsteps_));
  w.attr("fluid.inlet_factor", inlet_factor_);
  w.attr("fluid.outlet_pressure", outlet_pressure_); // the datum the next step shifts from
  for (const auto& x : fields_of(grid_, p_, eps_, eps_old_, u_, u_old_, force_, beta_))
    save_field(w, x);
}

void Solver::restore(const io::CheckpointReader& r) {
  initialize(); // local vectors, inlet values and prescribed sources; the fields come next
  const DM cdm = grid_.cell_dm();
  const auto f = fields_of(grid_, p_, eps_, eps_old_, u_, u_old_, force_, beta_);
  for (const auto& x : f) {
    if (!r.has("fluid/" + x.name))
      throw InputError(fmt::format("restart file {}: it has no fluid field '{}' (written by a "
                                   "case without it?)",
                                   r.path(), x.name));
    restore_field(r, x);
  }
  time_ = r.attr_real("fluid.time");
  nsteps_ = r.attr_int("fluid.steps");
  inlet_factor_ = r.attr_real("fluid.inlet_factor");
  outlet_pressure_ = r.attr_real("fluid.outlet_pressure");
  gravity_ = timeline_.gravity(time_); // as the last step's begin_step() left it
  for (int c = 0; c < 3; ++c)
    if (force_[c]) to_local(grid_.cell_dm(), force_[c], force_loc_[c]);
  to_local(cdm, eps_, eps_loc_);
  to_local(cdm, eps_old_, eps_old_loc_);
  fill_voidage_ghosts();
}

} // namespace px::fluid
