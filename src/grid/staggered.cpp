#include "px/grid/staggered.hpp"

#include "px/core/error.hpp"

#include <fmt/format.h>
#include <petscdmda.h>

namespace px::grid {

namespace {
IndexBox owned(DM dm) {
  PetscInt xs, ys, zs, xm, ym, zm;
  PX_CHECK_PETSC(DMDAGetCorners(dm, &xs, &ys, &zs, &xm, &ym, &zm));
  IndexBox b;
  b.lo = {int(xs), int(ys), int(zs)};
  b.hi = {int(xs + xm), int(ys + ym), int(zs + zm)};
  return b;
}
} // namespace

StaggeredGrid::StaggeredGrid(const Decomposition& dec) : comm_(dec.comm()) {
  PetscInt M, N, P;
  PX_CHECK_PETSC(DMDAGetInfo(dec.dm(), nullptr, &M, &N, &P, nullptr, nullptr, nullptr, nullptr,
                             nullptr, nullptr, nullptr, nullptr, nullptr));
  n_ = {int(M), int(N), int(P)};
  for (int k = 0; k < 3; ++k) {
    h_[k] = dec.cell_size()[k];
    periodic_[k] = dec.periodic(k);
  }
  const auto& r = dec.ranges();
  const auto& procs = dec.procs();
  for (int k = 0; k < 3; ++k)
    for (int c = 0; c < procs[k]; ++c)
      if (r[k][c] < kStencil && (procs[k] > 1 || periodic_[k]))
        throw InputError(fmt::format(
            "a fluid block has {} cell(s) along {}: the fluid needs at least {} cells per block "
            "in a split or periodic direction (use fewer ranks along {} or more cells)",
            r[k][c], "xyz"[k], kStencil, "xyz"[k]));
  auto btype = [&](int k) { return periodic_[k] ? DM_BOUNDARY_PERIODIC : DM_BOUNDARY_GHOSTED; };
  auto make = [&](int extra_axis, OwnedDM& dm, DMDAStencilType st, int width) {
    std::array<std::vector<PetscInt>, 3> l = r;
    std::array<PetscInt, 3> size{M, N, P};
    if (extra_axis >= 0 && !periodic_[extra_axis]) {
      l[extra_axis].back() += 1;
      size[extra_axis] += 1;
    }
    PX_CHECK_PETSC(DMDACreate3d(comm_, btype(0), btype(1), btype(2), st, size[0], size[1], size[2],
                                procs[0], procs[1], procs[2], 1, width, l[0].data(), l[1].data(),
                                l[2].data(), dm.out()));
    PX_CHECK_PETSC(DMSetUp(dm));
  };
  make(-1, cell_, DMDA_STENCIL_BOX, kStencil);
  make(-1, cell_mat_, DMDA_STENCIL_STAR, 1);
  cells_ = owned(cell_);
  for (int c = 0; c < 3; ++c) {
    make(c, face_[c], DMDA_STENCIL_BOX, kStencil);
    make(c, face_mat_[c], DMDA_STENCIL_STAR, 1);
    faces_[c] = owned(face_[c]);
  }
}

StaggeredGrid::~StaggeredGrid() = default;

} // namespace px::grid
