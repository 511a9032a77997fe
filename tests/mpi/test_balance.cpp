// Load balance (issue 19, item 5; run/balance.hpp): the layer split against hand-made weights,
// and a run with [parallel] balance = "cost" whose bed fills the lower part of a column split
// along z: at 2 ranks it rebalances once (all particles on the lower rank: max/mean 2.0) and then
// holds about half the particles per rank, and its final state equals that of the same run
// without balancing, to round-off; at 1 rank there is nothing to balance.
#include "../support.hpp"
#include "../test_util.hpp"
#include "px/run/balance.hpp"
#include "px/run/driver.hpp"

#include <cmath>
#include <fmt/format.h>
#include <fstream>
#include <gtest/gtest.h>
#include <map>
#include <sstream>
#include <stdexcept>

using px::run::split_layers;

// Equal weights split into equal parts; a bed in the lower third of 30 layers (weight 10 there, 1
// above) split in 3 puts the cuts where the prefix sums reach 1/3 and 2/3 of 120 (layers 4 and 8:
// prefix 40 and 80 exactly); min_layers holds where the weight would ask for thinner parts.
TEST(Balance, SplitLayers) {
  const std::vector<double> flat(12, 1.0);
  EXPECT_EQ(split_layers(flat, 4, 1), (std::vector<std::int64_t>{3, 3, 3, 3}));
  std::vector<double> bed(30, 1.0);
  for (int k = 0; k < 10; ++k) bed[std::size_t(k)] = 10.0;
  EXPECT_EQ(split_layers(bed, 3, 1), (std::vector<std::int64_t>{4, 4, 22}));
  std::vector<double> spike(10, 0.0);
  spike[0] = 100.0; // all the cost in one layer: every part but the last as thin as allowed
  EXPECT_EQ(split_layers(spike, 3, 2), (std::vector<std::int64_t>{2, 2, 6}));
  EXPECT_THROW(split_layers(flat, 5, 3), std::invalid_argument);
}

namespace {
std::map<std::int64_t, std::vector<double>> final_state(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  std::map<std::int64_t, std::vector<double>> s;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::vector<double> v;
    for (std::string x; std::getline(ss, x, ',');) v.push_back(std::stod(x));
    s[std::int64_t(v[0])] = v;
  }
  return s;
}

/// The largest |x_a - x_b| [m] and |v_a - v_b| [m/s] over the particles of two final states.
std::pair<double, double>
largest_differences(const std::map<std::int64_t, std::vector<double>>& a,
                    const std::map<std::int64_t, std::vector<double>>& b) {
  double dx = 0, dv = 0;
  for (const auto& [id, s] : a) {
    const auto& t = b.at(id);
    for (int k = 2; k < 5; ++k) dx = std::max(dx, std::abs(s[std::size_t(k)] - t[std::size_t(k)]));
    for (int k = 5; k < 8; ++k) dv = std::max(dv, std::abs(s[std::size_t(k)] - t[std::size_t(k)]));
  }
  return {dx, dv};
}

/// A 2 x 1 x 4 cm box of 1 mm glass spheres split along z, `steps` steps; `more` adds to
/// [parallel] (balance keys), `cells` to [domain], `placements` are its [[placement]] tables.
std::string glass_column(const std::string& dir, int steps, const std::string& more,
                         const std::string& cells, const std::string& placements) {
  return fmt::format(R"(
[run]
dt = 4e-6
steps = {}
[domain]
size = [0.02, 0.01, 0.04]
{}
[parallel]
ranks = [1, 1, 0]
{}
[[particles]]
name = "glass"
density = 2500.0
diameter = 1.0e-3
[contact.particle]
kn = 1000.0
restitution = 0.9
friction = 0.3
{}
[output]
directory = "{}"
checkpoint_at_end = false
)",
                     steps, cells, more, placements, dir);
}

std::string settling_bed(const std::string& dir, bool balance) {
  return glass_column(dir, 600, balance ? "balance = \"cost\"\nbalance_every = 200" : "", "",
                      R"([[placement]]
method = "lattice"
count = 1000
region_lo = [0.0, 0.0, 0.0]
region_hi = [0.02, 0.01, 0.012]
jitter = 0.3
velocity_jitter = 0.05)");
}
} // namespace

// The bed (1000 spheres, jittered, moving and colliding) starts in the lowest 30 % of the column.
// Both runs are rank-layout invariant up to the order of floating-point sums, so the states agree
// to round-off: 1e-12 m and 1e-9 m/s (positions ~1e-2 m, speeds ~0.05 m/s, 600 steps).
TEST(Balance, BalancedRunRebalancesOnceAndKeepsTheResult) {
  const std::string dir = pxtest::scratch_dir("balance");
  const auto on = pxtest::load(settling_bed(dir + "/on", true));
  const auto off = pxtest::load(settling_bed(dir + "/off", false));
  const auto r_on = px::run::run_case(MPI_COMM_WORLD, on, "", true);
  const auto r_off = px::run::run_case(MPI_COMM_WORLD, off, "", true);
  EXPECT_EQ(r_on.steps, 600);
  EXPECT_EQ(r_off.rebalances, 0);
  EXPECT_EQ(r_on.rebalances, pxtest::world_size() > 1 ? 1 : 0);
  if (pxtest::world_rank() != 0) return;
  const auto a = final_state(dir + "/on/final_particles.csv");
  const auto b = final_state(dir + "/off/final_particles.csv");
  ASSERT_EQ(a.size(), 1000u);
  ASSERT_EQ(b.size(), 1000u);
  const auto [dx, dv] = largest_differences(a, b);
  std::printf("  balanced against unbalanced after 600 steps: |dx| %.2e m, |dv| %.2e m/s\n", dx,
              dv);
  EXPECT_LT(dx, 1e-12);
  EXPECT_LT(dv, 1e-9);
}

// The balanced ranges hold about half the particles per rank (the split is of whole cell layers:
// within a layer's particles of the mean), and the modelled imbalance falls below the threshold.
TEST(Balance, RangesEqualizeTheParticles) {
  if (pxtest::world_size() < 2) GTEST_SKIP() << "one rank: nothing to balance";
  const std::string dir = pxtest::scratch_dir("balance-ranges");
  auto c = pxtest::load(settling_bed(dir, true));
  px::run::Driver d(MPI_COMM_WORLD, c, true);
  d.start();
  const auto& e = *d.engine();
  const auto L = px::run::assess_load(
      e.decomposition(), std::span<const px::Vec3>(e.particles().x.data(), e.particles().n_owned),
      {}, 0.0, 0.0, e.ghost_cutoff(), 1);
  EXPECT_NEAR(L.imbalance, 2.0, 1e-12); // every particle on the lower rank
  EXPECT_LT(L.predicted, 1.1);
  c.ranges = L.ranges;
  px::run::Driver d2(MPI_COMM_WORLD, c, true);
  d2.start();
  const std::int64_t mine = std::int64_t(d2.engine()->particles().n_owned);
  std::int64_t most = 0;
  MPI_Allreduce(&mine, &most, 1, MPI_INT64_T, MPI_MAX, MPI_COMM_WORLD);
  EXPECT_NEAR(double(most) * pxtest::world_size() / 1000.0, L.predicted, 1e-12);
}

// Each pair of the contact list weighs half to each owned member, whichever of the two is first
// and whether the other is a ghost (slots >= n_owned): 1 + pair_cost pairs_i / 2.
TEST(Balance, PairWeightsCountHalfAPairToEachOwnedMember) {
  const std::vector<std::uint32_t> i{0, 0, 1, 2, 3}, j{1, 3, 3, 4, 4}; // slots 3, 4: ghosts
  std::vector<double> w;
  px::run::pair_weights(i, j, 3, 2.0, w);
  EXPECT_EQ(w, (std::vector<double>{3.0, 3.0, 2.0}));
  px::run::pair_weights({}, {}, 2, 2.0, w);
  EXPECT_EQ(w, (std::vector<double>{1.0, 1.0}));
}

// A packed layer (800 spheres at spacing 1.05 d, 5 mm: every sphere in the contact list of its
// neighbours) under a loose one (300 at 2.5 d from 11 mm up: no pairs) in a column split along z:
// weighted by its pairs, the packed layer counts for more, so the cut moves down against the
// count-only split. A particle's weight does not depend on the layout (a pair counts half to each
// member on whichever rank owns it), so the per-rank weight sums measured on the new ranges, from
// their own lists, equal the prediction to round-off (1e-12), as the particle counts in
// RangesEqualizeTheParticles.
TEST(Balance, ContactWeightedRangesArePredictedExactly) {
  if (pxtest::world_size() < 2) GTEST_SKIP() << "one rank: nothing to balance";
  const std::string dir = pxtest::scratch_dir("balance-pairs");
  auto c = pxtest::load(glass_column(dir, 10, "",
                                     "cells = [5, 2, 40] # layers of 1 mm: the packed layer is 5",
                                     R"([[placement]]
method = "lattice"
count = 800
region_lo = [0.0, 0.0, 0.0]
region_hi = [0.02, 0.01, 0.01]
spacing = 1.05
[[placement]]
method = "lattice"
count = 300
region_lo = [0.0, 0.0, 0.011]
region_hi = [0.02, 0.01, 0.04]
spacing = 2.5)"));
  const double pair_cost = 3.0;
  auto weights = [&](const px::dem::Engine& e) {
    std::vector<double> w;
    px::run::pair_weights(e.lists().contacts.i, e.lists().contacts.j, e.particles().n_owned,
                          pair_cost, w);
    return w;
  };
  px::run::Driver d(MPI_COMM_WORLD, c, true);
  d.start();
  const auto& e = *d.engine();
  const std::span<const px::Vec3> x(e.particles().x.data(), e.particles().n_owned);
  const auto w = weights(e);
  const auto counted =
      px::run::assess_load(e.decomposition(), x, {}, 0.0, 0.0, e.ghost_cutoff(), 1);
  const auto L = px::run::assess_load(e.decomposition(), x, w, 0.0, pair_cost, e.ghost_cutoff(), 1);
  const auto layers = [](const px::run::Load& l) { return l.ranges[2][0]; };
  PRINT0("lower rank's layers: %lld counted, %lld weighted (predicted max/mean %.4f)\n",
         (long long)layers(counted), (long long)layers(L), L.predicted);
  EXPECT_LT(layers(L), layers(counted));
  c.ranges = L.ranges;
  px::run::Driver d2(MPI_COMM_WORLD, c, true);
  d2.start();
  double mine = 0, most = 0, sum = 0;
  for (double v : weights(*d2.engine())) mine += v;
  MPI_Allreduce(&mine, &most, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  MPI_Allreduce(&mine, &sum, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  EXPECT_NEAR(most * pxtest::world_size() / sum, L.predicted, 1e-12);
}

// A coupled run (the liquid example, split along z: its bed fills the lower slab) rebalanced at
// step 100 (and at 200 when the cell cost measured on the busy machine moves the ranges again)
// against the same run on even slabs: the fluid fields are read onto the new blocks and the
// particles sent to their owners, so after 300 steps (30 fluid steps) the states agree to the
// pressure solve's tolerance (rtol 1e-8 of a differently partitioned system; measured 1.2e-15 m and
// 4e-13 m/s): 1e-10 m, 1e-8 m/s.
TEST(Balance, CoupledRunContinuesOnTheNewRanges) {
  const std::string dir = pxtest::scratch_dir("balance-coupled");
  auto make = [&](const std::string& sub, bool on) {
    std::vector<std::string> s = {"run.end_time=0.0108", "parallel.ranks=[1,1,0]",
                                  "output.frames_every=0", "output.checkpoint_at_end=false",
                                  fmt::format("output.directory=\"{}/{}\"", dir, sub)};
    if (on) s.push_back("parallel.balance=\"cost\""), s.push_back("parallel.balance_every=100");
    return pxtest::load_file("cases/examples/liquid-bed.toml", s);
  };
  const auto on = make("on", true), off = make("off", false);
  const auto r_on = px::run::run_case(MPI_COMM_WORLD, on, "", true);
  px::run::run_case(MPI_COMM_WORLD, off, "", true);
  EXPECT_EQ(r_on.steps, 300);
  if (pxtest::world_size() > 1) {
    EXPECT_GE(r_on.rebalances, 1);
  }
  if (pxtest::world_rank() != 0) return;
  const auto a = final_state(dir + "/on/final_particles.csv");
  const auto b = final_state(dir + "/off/final_particles.csv");
  ASSERT_EQ(a.size(), b.size());
  const auto [dx, dv] = largest_differences(a, b);
  std::printf("  coupled, %d rebalance(s): |dx| %.2e m, |dv| %.2e m/s\n", r_on.rebalances, dx, dv);
  EXPECT_LT(dx, 1e-10);
  EXPECT_LT(dv, 1e-8);
}
