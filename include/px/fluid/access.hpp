#pragma once
/// \file Scoped access to DMDA vectors by global (i, j, k) index, and the index arithmetic of
/// the staggered grid. A view holds DMDAVecGetArray[Read] for its lifetime; on a local
/// (ghosted) vector the ghost points are addressable too.
#include "px/grid/staggered.hpp"

#include <array>
#include <cstddef>
#include <petscdmda.h>

namespace px::fluid {

using Idx = std::array<int, 3>;

/// q moved by s points along axis a.
inline Idx shift(Idx q, int a, int s) {
  q[a] += s;
  return q;
}

/// Where point (i, j, k) of a DMDA array lies in its flat storage: the array's first point
/// (x0, y0, z0) and its strides along y and z (x is contiguous).
struct Layout {
  int x0 = 0, y0 = 0, z0 = 0;
  std::ptrdiff_t sy = 0, sz = 0;
  std::ptrdiff_t at(int i, int j, int k) const {
    return std::ptrdiff_t(i - x0) + sy * (j - y0) + sz * (k - z0);
  }
  std::ptrdiff_t stride(int a) const { return a == 0 ? 1 : a == 1 ? sy : sz; }
};

class GridView {
public:
  GridView(DM dm, Vec v, bool read_only = false);
  ~GridView();
  GridView(const GridView&) = delete;
  GridView& operator=(const GridView&) = delete;
  double& operator()(int i, int j, int k) const { return a_[k][j][i]; }
  double& operator()(const Idx& q) const { return a_[q[2]][q[1]][q[0]]; }
  /// Flat access for hot loops: flat()[layout().at(i, j, k)] is (*this)(i, j, k).
  const Layout& layout() const { return lay_; }
  double* flat() const { return flat_; }

private:
  DM dm_;
  Vec v_;
  bool ro_;
  PetscScalar*** a_ = nullptr;
  Layout lay_;
  double* flat_ = nullptr;
};
using CellView = GridView;
using FaceView = GridView;

/// Voidage of face q normal to `axis`: the mean of its two cells (q - e_axis and q), read from a
/// ghosted local voidage view.
inline double face_voidage(const GridView& eps, int axis, const Idx& q) {
  return 0.5 * (eps(shift(q, axis, -1)) + eps(q));
}

/// Fill the domain-boundary ghost layers of a local cell vector with the nearest interior
/// value (zero normal gradient), edges and corners included. Periodic ghosts are left alone.
void fill_zero_gradient_ghosts(const grid::StaggeredGrid& g, Vec local);
/// Global -> local (ghosted) copy of a field.
void to_local(DM dm, Vec g, Vec l);

} // namespace px::fluid
