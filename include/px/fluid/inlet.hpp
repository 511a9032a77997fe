#pragma once
/// \file Inlet velocity distribution over the bottom faces: uniform, a distributor plate with
/// resolved holes, or a profile file (physics.md §1.5). A distributor face carries the
/// superficial velocity U phi_face / phi_mean, with phi_face the area fraction of the face
/// covered by holes (sampled on 64 x 64 points per face) and phi_mean its area-weighted mean
/// over the whole plate, so the total inflow is exactly U times the plate area.
#include "px/config/fluid.hpp"
#include "px/grid/staggered.hpp"

#include <vector>

namespace px::fluid {

/// Superficial velocity [m/s] of each owned bottom face (row-major over the owned x-y block,
/// x fastest), at inlet factor 1. Collective.
std::vector<double> inlet_superficial_velocity(MPI_Comm comm, const config::Inlet& in,
                                               const grid::StaggeredGrid& g);

/// Hole centres of a distributor on a plate of size lx x ly (square or triangular pattern).
std::vector<std::array<double, 2>> distributor_holes(const config::Inlet& in, double lx, double ly);

} // namespace px::fluid
