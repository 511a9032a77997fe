#pragma once
/// \file The staggered (MAC) fluid grid as four PETSc DMDAs built from the one decomposition:
/// a scalar cell-centred DM (pressure, voidage, scalars) and one scalar DM per velocity
/// component on the faces normal to it. A face DM has n+1 points along its own axis when that
/// axis is not periodic; the last rank along the axis takes the extra face (pitfalls.md). All
/// DMs use stencil BOX of width 2 (the van Leer correction reads two neighbours; edge voidage
/// and cross-viscous terms read the corner ghosts) and DM_BOUNDARY_GHOSTED where not periodic,
/// so boundary ghost layers exist and are filled by the fluid code itself.
#include "px/core/petsc_handle.hpp"
#include "px/grid/decomposition.hpp"

#include <array>
#include <petscdm.h>

namespace px::grid {

/// Half-open index box [lo, hi) of grid points.
struct IndexBox {
  std::array<int, 3> lo{0, 0, 0}, hi{0, 0, 0};
  long size() const { return long(hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]); }
};

class StaggeredGrid {
public:
  static constexpr int kStencil = 2;
  explicit StaggeredGrid(const Decomposition& dec);
  ~StaggeredGrid();
  StaggeredGrid(const StaggeredGrid&) = delete;
  StaggeredGrid& operator=(const StaggeredGrid&) = delete;

  MPI_Comm comm() const { return comm_; }
  DM cell_dm() const { return cell_; }
  DM face_dm(int c) const { return face_[c]; }
  /// Same layouts with a 7-point STAR stencil of width 1: matrices are created from these, so
  /// a row preallocates 7 entries, not the 125 of the field DMs' BOX width-2 stencil.
  DM cell_matrix_dm() const { return cell_mat_; }
  DM face_matrix_dm(int c) const { return face_mat_[c]; }
  /// Cells along each axis, cell size, periodicity.
  int n(int k) const { return n_[k]; }
  double h(int k) const { return h_[k]; }
  bool periodic(int k) const { return periodic_[k]; }
  /// Number of faces normal to c along axis k.
  int nfaces(int c, int k) const { return n_[k] + (c == k && !periodic_[k] ? 1 : 0); }
  /// Owned points of the cell DM and of face DM c.
  const IndexBox& cells() const { return cells_; }
  const IndexBox& faces(int c) const { return faces_[c]; }
  double cell_volume() const { return h_[0] * h_[1] * h_[2]; }
  /// Area of a face normal to axis c.
  double area(int c) const { return cell_volume() / h_[c]; }
  /// Centre of cell (i, j, k).
  Vec3 centre(int i, int j, int k) const {
    return Vec3((i + 0.5) * h_[0], (j + 0.5) * h_[1], (k + 0.5) * h_[2]);
  }

private:
  MPI_Comm comm_;
  OwnedDM cell_, cell_mat_;
  std::array<OwnedDM, 3> face_, face_mat_;
  std::array<int, 3> n_{0, 0, 0};
  std::array<double, 3> h_{0, 0, 0};
  std::array<bool, 3> periodic_{false, false, false};
  IndexBox cells_;
  std::array<IndexBox, 3> faces_;
};

} // namespace px::grid
