#pragma once
/// \file Bubbles in the fluid voidage (physics.md §11.5; docs/output.md, "Bubbles"), found during
/// the run: the cells with eps > threshold, as connected components in 3-D (face neighbours,
/// periodic axes wrapped) and in a 2-D x-z view as a camera at the wall y = 0 sees it (one cell
/// layer, or the depth mean over y). A component that touches the top cell layer is the
/// freeboard (or a bubble bursting into it) and is not a bubble. Each bubble is tracked from the
/// previous sample by its largest cell overlap, which gives its rise velocity.
///
/// BubbleSeries gathers the voidage to rank 0 (one PETSc scatter to a sequential vector of the
/// natural cell order, set up once), where the components are found, tracked and written:
/// bubbles.csv (one row per bubble and sample) and bubble_stats.csv (one row per sample). The
/// rows do not depend on the rank count.
#include "px/config/case.hpp"
#include "px/core/petsc_handle.hpp"
#include "px/core/vec.hpp"
#include "px/io/series.hpp"

#include <array>
#include <cstdint>
#include <memory>
#include <petscdm.h>
#include <petscvec.h>
#include <string>
#include <vector>

namespace px::io {

struct Bubble {
  std::int64_t cells = 0; ///< cells of the component
  double size = 0;        ///< volume [m^3] (3-D) or area in the x-z plane [m^2] (2-D)
  double d_eq = 0;        ///< (6 V / pi)^(1/3) (3-D) or sqrt(4 A / pi) (2-D) [m]
  Vec3 centre{0, 0, 0};   ///< centroid of the cell centres [m] (wrapped into the box)
  double width = 0;       ///< extent along x, cell faces to faces [m]
  double height = 0;      ///< extent along z [m]
  std::string track;      ///< "<step first seen>-<index there>"
  double rise = 0;        ///< dz/dt of the centroid since the last sample [m/s]
  bool tracked = false;   ///< rise is valid (the bubble was seen in the last sample)
};

/// Components of one sample: a label per cell (-1: not in a kept bubble) and the bubbles.
struct Components {
  std::vector<int> label;
  std::vector<Bubble> bubbles;
};

/// The components of `mask` (n[0] n[1] n[2] cells in natural order i + n0 (j + n1 k), nonzero:
/// bubble) on cells of size h, face-connected, wrapping along the periodic axes. Components of
/// fewer than min_cells cells, and those touching the top layer k = n[2] - 1, are dropped.
/// `planar`: a 2-D x-z map (n[1] = 1), whose size is the area and d_eq the area-equivalent one.
Components find_bubbles(const std::vector<char>& mask, std::array<int, 3> n, Vec3 h,
                        std::array<bool, 3> periodic, int min_cells, bool planar);

/// Links each sample's bubbles to the previous sample's: a bubble takes the track of the earlier
/// bubble it overlaps most (by cells), unless another bubble overlaps that one more (a split:
/// the larger part continues the track, the rest start new ones). Rise velocity: the change of
/// the centroid's z over the time between the samples.
class BubbleTracker {
public:
  void track(Components& now, std::int64_t step, double t);

private:
  Components prev_;
  double t_prev_ = 0;
  bool have_prev_ = false;
};

class BubbleSeries {
public:
  /// `cell_dm`: the fluid's cell DMDA; `first`: the run's first step (a restart's). Collective.
  BubbleSeries(MPI_Comm comm, const config::Case& c, DM cell_dm, std::int64_t first);
  ~BubbleSeries();
  /// Sample the voidage `eps` (a global vector of cell_dm) at step q, time t. Collective.
  void sample(std::int64_t q, double t, Vec eps);
  void flush(); ///< collective
  /// The last sample's 3-D and 2-D components (rank 0; empty elsewhere).
  const Components& last_3d() const { return last3_; }
  const Components& last_2d() const { return last2_; }

private:
  MPI_Comm comm_;
  config::Bubbles b_;
  DM dm_;
  std::array<int, 3> n_;
  Vec3 h_;
  std::array<bool, 3> periodic_;
  OwnedVec natural_, seq_;
  PetscHandle<VecScatter, VecScatterDestroy> scatter_;
  std::vector<char> mask3_, mask2_;
  std::vector<double> column_;
  BubbleTracker track3_, track2_;
  Components last3_, last2_;
  std::unique_ptr<Series> rows_, stats_;
};

} // namespace px::io
