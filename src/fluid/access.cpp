#include "px/fluid/access.hpp"

#include "px/core/error.hpp"

#include <stdexcept>

namespace px::fluid {

GridView::GridView(DM dm, Vec v, bool read_only) : dm_(dm), v_(v), ro_(read_only) {
  if (ro_)
    PX_CHECK_PETSC(DMDAVecGetArrayRead(dm_, v_, &a_));
  else
    PX_CHECK_PETSC(DMDAVecGetArray(dm_, v_, &a_));
  // The array spans the ghost corners on a local (ghosted) vector, the owned ones on a global
  // one: DMDAVecGetArray tells them apart by the vector's local size, and so does this.
  PetscInt s[3], m[3], gs[3], gm[3], nloc;
  PX_CHECK_PETSC(DMDAGetCorners(dm_, &s[0], &s[1], &s[2], &m[0], &m[1], &m[2]));
  PX_CHECK_PETSC(DMDAGetGhostCorners(dm_, &gs[0], &gs[1], &gs[2], &gm[0], &gm[1], &gm[2]));
  PX_CHECK_PETSC(VecGetLocalSize(v_, &nloc));
  PetscInt dof;
  PX_CHECK_PETSC(DMDAGetInfo(dm_, nullptr, nullptr, nullptr, nullptr, nullptr, nullptr, nullptr,
                             &dof, nullptr, nullptr, nullptr, nullptr, nullptr));
  if (dof != 1) throw std::logic_error("GridView: a DMDA with more than one dof per point");
  const bool ghosted = nloc == gm[0] * gm[1] * gm[2];
  const PetscInt* c = ghosted ? gs : s;
  const PetscInt* w = ghosted ? gm : m;
  lay_ = Layout{int(c[0]), int(c[1]), int(c[2]), std::ptrdiff_t(w[0]),
                std::ptrdiff_t(w[0]) * std::ptrdiff_t(w[1])};
  if (w[0] > 0 && w[1] > 0 && w[2] > 0) flat_ = &a_[c[2]][c[1]][c[0]];
}

GridView::~GridView() {
  if (ro_)
    DMDAVecRestoreArrayRead(dm_, v_, &a_);
  else
    DMDAVecRestoreArray(dm_, v_, &a_);
}

void fill_zero_gradient_ghosts(const grid::StaggeredGrid& g, Vec local) {
  PetscInt gs[3], gm[3];
  PX_CHECK_PETSC(DMDAGetGhostCorners(g.cell_dm(), &gs[0], &gs[1], &gs[2], &gm[0], &gm[1], &gm[2]));
  GridView v(g.cell_dm(), local);
  for (int a = 0; a < 3; ++a) {
    if (g.periodic(a)) continue;
    const int n = g.n(a);
    for (int k = int(gs[2]); k < gs[2] + gm[2]; ++k)
      for (int j = int(gs[1]); j < gs[1] + gm[1]; ++j)
        for (int i = int(gs[0]); i < gs[0] + gm[0]; ++i) {
          Idx q{i, j, k};
          if (q[a] >= 0 && q[a] < n) continue;
          Idx src = q;
          src[a] = q[a] < 0 ? 0 : n - 1;
          v(q) = v(src);
        }
  }
}

void to_local(DM dm, Vec g, Vec l) {
  PX_CHECK_PETSC(DMGlobalToLocalBegin(dm, g, INSERT_VALUES, l));
  PX_CHECK_PETSC(DMGlobalToLocalEnd(dm, g, INSERT_VALUES, l));
}

} // namespace px::fluid
