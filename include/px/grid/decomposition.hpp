#pragma once
/// \file The one decomposition of the column: a PETSc DMDA over the fluid cells. Its ownership
/// ranges define which rank owns which block of cells, and a rank owns the particles whose
/// centres lie in its cells (owner from the integer cell index, never from comparing positions
/// with block bounds). Every later DM (fluid, voidage) is built from ranges() so fluid and
/// particles share one partition; weighted ranges (load balance) enter through the constructor.
#include "px/config/case.hpp"
#include "px/core/petsc_handle.hpp"
#include "px/core/vec.hpp"

#include <array>
#include <mpi.h>
#include <petscdm.h>
#include <vector>

namespace px::grid {

class Decomposition {
public:
  /// Build the DMDA for `domain.cells` on `comm`, with the rank grid `ranks` (0 = PETSc decides
  /// that direction). `ranges`, if given, are the cells per rank in x, y and z (weighted
  /// ownership). Refuses blocks thinner than `ghost_cutoff` in split or periodic directions.
  Decomposition(MPI_Comm comm, const config::Domain& domain, std::array<int, 3> ranks,
                double ghost_cutoff, const std::array<std::vector<PetscInt>, 3>* ranges = nullptr);
  ~Decomposition();
  Decomposition(const Decomposition&) = delete;
  Decomposition& operator=(const Decomposition&) = delete;

  DM dm() const { return dm_; }
  MPI_Comm comm() const { return comm_; }
  int rank() const { return rank_; }
  int size() const { return size_; }
  const std::array<int, 3>& procs() const { return procs_; }
  const std::array<int, 3>& coord() const { return coord_; }
  /// Cells per rank along each axis (the DMDA ownership ranges).
  const std::array<std::vector<PetscInt>, 3>& ranges() const { return ranges_; }
  const Vec3& block_lo() const { return lo_; }
  const Vec3& block_hi() const { return hi_; }
  const Vec3& length() const { return len_; }
  const Vec3& cell_size() const { return h_; }
  bool periodic(int axis) const { return periodic_[axis]; }

  /// Rank at rank-grid coordinates (no wrapping).
  int rank_at(int cx, int cy, int cz) const { return cx + procs_[0] * (cy + procs_[1] * cz); }
  /// Rank-grid coordinate along `axis` of the block holding cell index `cell` (clamped).
  int coord_of_cell(int axis, long cell) const;
  /// Owner rank of a (wrapped) position, from its integer cell index.
  int owner(const Vec3& pos) const;

private:
  MPI_Comm comm_;
  int rank_ = 0, size_ = 1;
  OwnedDM dm_;
  std::array<int, 3> procs_{1, 1, 1}, coord_{0, 0, 0}, cells_{1, 1, 1};
  std::array<bool, 3> periodic_{false, false, false};
  std::array<std::vector<PetscInt>, 3> ranges_;
  std::array<std::vector<int>, 3> cell_to_coord_;
  Vec3 lo_, hi_, len_, h_;
};

} // namespace px::grid
