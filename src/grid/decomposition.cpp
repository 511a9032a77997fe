#include "px/grid/decomposition.hpp"

#include "px/core/error.hpp"

#include <cmath>
#include <fmt/format.h>
#include <petscdmda.h>

namespace px::grid {

Decomposition::Decomposition(MPI_Comm comm, const config::Domain& domain, std::array<int, 3> ranks,
                             double ghost_cutoff,
                             const std::array<std::vector<PetscInt>, 3>* ranges)
    : comm_(comm), periodic_(domain.periodic) {
  MPI_Comm_rank(comm, &rank_);
  MPI_Comm_size(comm, &size_);
  cells_ = domain.cells;
  len_ = domain.size;
  for (int k = 0; k < 3; ++k) h_[k] = len_[k] / cells_[k];

  const int prod =
      (ranks[0] ? ranks[0] : 1) * (ranks[1] ? ranks[1] : 1) * (ranks[2] ? ranks[2] : 1);
  const bool all_fixed = ranks[0] && ranks[1] && ranks[2];
  if ((all_fixed && prod != size_) || size_ % prod != 0)
    throw InputError(fmt::format("parallel.ranks = [{}, {}, {}] does not fit a run on {} ranks: "
                                 "the product of the fixed entries must divide the rank count "
                                 "(0 lets PETSc choose a direction)",
                                 ranks[0], ranks[1], ranks[2], size_));
  for (int k = 0; k < 3; ++k)
    if (ranks[k] > cells_[k])
      throw InputError(fmt::format("parallel.ranks[{}] = {} exceeds domain.cells[{}] = {}", k,
                                   ranks[k], k, cells_[k]));

  // The DMDA is the decomposition only: no vectors are created here (a DEM scene pays nothing
  // for the fluid). Stencil BOX, width 1, as the fluid will need (pitfalls.md).
  const DMBoundaryType bx = periodic_[0] ? DM_BOUNDARY_PERIODIC : DM_BOUNDARY_NONE;
  const DMBoundaryType by = periodic_[1] ? DM_BOUNDARY_PERIODIC : DM_BOUNDARY_NONE;
  const DMBoundaryType bz = periodic_[2] ? DM_BOUNDARY_PERIODIC : DM_BOUNDARY_NONE;
  const PetscInt* l[3] = {nullptr, nullptr, nullptr};
  if (ranges)
    for (int k = 0; k < 3; ++k) l[k] = (*ranges)[k].empty() ? nullptr : (*ranges)[k].data();
  auto decide = [](int r) { return r > 0 ? PetscInt(r) : PetscInt(PETSC_DECIDE); };
  PX_CHECK_PETSC(DMDACreate3d(comm, bx, by, bz, DMDA_STENCIL_BOX, cells_[0], cells_[1], cells_[2],
                              decide(ranks[0]), decide(ranks[1]), decide(ranks[2]), 1, 1, l[0],
                              l[1], l[2], dm_.out()));
  PetscErrorCode ierr = DMSetUp(dm_);
  if (ierr) {
    dm_.reset();
    throw InputError(fmt::format("domain.cells = [{}, {}, {}] cannot be split into blocks for "
                                 "{} ranks with parallel.ranks = [{}, {}, {}] (each block needs "
                                 "at least one cell per direction)",
                                 cells_[0], cells_[1], cells_[2], size_, ranks[0], ranks[1],
                                 ranks[2]));
  }
  PetscInt m, n, p;
  PX_CHECK_PETSC(DMDAGetInfo(dm_, nullptr, nullptr, nullptr, nullptr, &m, &n, &p, nullptr, nullptr,
                             nullptr, nullptr, nullptr, nullptr));
  procs_ = {int(m), int(n), int(p)};
  const PetscInt *lx, *ly, *lz;
  PX_CHECK_PETSC(DMDAGetOwnershipRanges(dm_, &lx, &ly, &lz));
  ranges_[0].assign(lx, lx + m), ranges_[1].assign(ly, ly + n), ranges_[2].assign(lz, lz + p);
  coord_ = {rank_ % procs_[0], (rank_ / procs_[0]) % procs_[1], rank_ / (procs_[0] * procs_[1])};

  const char* axis = "xyz";
  for (int k = 0; k < 3; ++k) {
    cell_to_coord_[k].resize(cells_[k]);
    long start = 0;
    for (int c = 0; c < procs_[k]; ++c) {
      const double width = ranges_[k][c] * h_[k];
      const bool matters = procs_[k] > 1 || periodic(k);
      if (matters && width < ghost_cutoff)
        throw InputError(fmt::format(
            "a block is {} m wide along {} ({} cells of {} m) but the ghost cutoff (d_max + "
            "skin + the longest force-model reach) is {} m: use fewer ranks along {} "
            "(parallel.ranks) or a larger column",
            width, axis[k], ranges_[k][c], h_[k], ghost_cutoff, axis[k]));
      for (long i = start; i < start + ranges_[k][c]; ++i) cell_to_coord_[k][i] = c;
      if (c == coord_[k]) lo_[k] = start * h_[k], hi_[k] = (start + ranges_[k][c]) * h_[k];
      start += ranges_[k][c];
    }
    if (coord_[k] == procs_[k] - 1) hi_[k] = len_[k]; // exact outer face
  }
}

Decomposition::~Decomposition() = default;

int Decomposition::coord_of_cell(int axis, long cell) const {
  if (cell < 0) cell = 0;
  if (cell >= cells_[axis]) cell = cells_[axis] - 1;
  return cell_to_coord_[axis][cell];
}

int Decomposition::owner(const Vec3& pos) const {
  int c[3];
  for (int k = 0; k < 3; ++k) c[k] = coord_of_cell(k, long(std::floor(pos[k] / h_[k])));
  return rank_at(c[0], c[1], c[2]);
}

} // namespace px::grid
