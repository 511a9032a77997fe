#pragma once
/// \file Load balance of a run (issue 19, item 5; docs/case-reference.md, "[parallel]"): the
/// modelled cost of a rank is  sum over its particles of (1 + pair_cost x pairs_i / 2)
/// + cell_cost x cells,  in units of the cost of a particle step without its contacts
/// (pairs_i: the particle's contact-list pairs; pair_cost: the cost of a pair over that of a
/// particle, cell_cost: of a fluid cell, both measured from the run's timers, or cell_cost = 1 /
/// the case's balance_weight). A bubbling bed fills the lower column, so even slabs along z idle
/// the upper ranks; the balancer moves the ownership ranges of every split axis so that each slab
/// holds an equal share of that axis' marginal cost, and the run continues on them from a
/// checkpoint (run_case in driver.hpp). The split is of whole cell layers, so fluid and particles
/// keep one partition.
#include "px/grid/decomposition.hpp"

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace px::run {

/// A contiguous split of the layer weights w into `parts` parts of at least `min_layers` layers:
/// part j ends after the layer whose prefix sum is nearest to (j + 1)/parts of the total (ties to
/// the lower layer). Returns the layers of each part (sums to w.size()). Throws
/// std::invalid_argument when parts * min_layers > w.size().
std::vector<std::int64_t> split_layers(std::span<const double> w, int parts, int min_layers);

/// The load of a run now and after a rebalance (collective to compute, the same on every rank).
struct Load {
  std::int64_t particles_min = 0, particles_max = 0;
  double particles_mean = 0;
  std::int64_t cells_min = 0, cells_max = 0;
  double cells_mean = 0;
  double cell_cost = 0;                            ///< cost of a cell per particle [-]
  double pair_cost = 0;                            ///< cost of a contact-list pair per particle
  double imbalance = 1;                            ///< max / mean of the modelled cost per rank now
  double predicted = 1;                            ///< the same on `ranges`
  std::array<std::vector<std::int64_t>, 3> ranges; ///< the balanced ranges (cells per rank)
  std::string describe() const;                    ///< one line for the run log
};

/// The load of the particle positions `x` (this rank's owned ones) on `dec`, each particle
/// weighing `weight[i]` (empty: 1 each; with contacts 1 + pair_cost pairs_i / 2, which
/// pair_weights() gives), with cell_cost, and the balanced ranges: split axes only, each block
/// at least `min_width` [m] and `min_cells` cells thick. Collective.
Load assess_load(const grid::Decomposition& dec, std::span<const Vec3> x,
                 std::span<const double> weight, double cell_cost, double pair_cost,
                 double min_width, int min_cells);

/// The weights 1 + pair_cost x (pairs of particle i) / 2 of the owned particles [0, n_owned)
/// from a pair list over owned and ghost slots (i, j): a pair counts half to each owned member.
void pair_weights(std::span<const std::uint32_t> i, std::span<const std::uint32_t> j,
                  std::size_t n_owned, double pair_cost, std::vector<double>& w);

} // namespace px::run
