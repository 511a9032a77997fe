// Parallel correctness: the same scene on one rank (MPI_COMM_SELF, every rank runs its own
// reference copy) and on all ranks of MPI_COMM_WORLD must agree particle by particle. The
// design makes them agree to the last bit (canonical pair order, ghost copies are exact), so
// the tolerance of the issue, 1e-10 d, is met with room; the tests also prove that the
// parallel paths ran (migrations, contacts across ranks, sliding across ranks, empty ranks).
#include "../support.hpp"
#include "../test_util.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fmt/format.h>
#include <gtest/gtest.h>

using px::Vec3;
using pxtest::load;
using pxtest::world_rank;
using pxtest::world_size;

namespace {

/// Largest |x_parallel - x_serial| / d over all particles (collective over WORLD).
double max_deviation(const px::dem::Engine& par, const px::dem::Engine& ser, double d,
                     const Vec3& period) {
  const auto mine = pxtest::owned_positions(par), ref = pxtest::owned_positions(ser);
  double worst = 0;
  long missing = 0;
  for (const auto& [id, x] : mine) {
    auto it = ref.find(id);
    if (it == ref.end()) {
      ++missing;
      continue;
    }
    Vec3 dx = x - it->second;
    for (int k = 0; k < 3; ++k) // a wrap on one side only is a shift by the period, not an error
      if (period[k] > 0) dx[k] -= period[k] * std::round(dx[k] / period[k]);
    worst = std::max(worst, dx.norm() / d);
  }
  double g = 0;
  long gm = 0;
  MPI_Allreduce(&worst, &g, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  MPI_Allreduce(&missing, &gm, 1, MPI_LONG, MPI_SUM, MPI_COMM_WORLD);
  EXPECT_EQ(gm, 0) << "particles of the parallel run missing in the serial run";
  return g;
}

std::string gas_case(int steps, double vx = 1.0, const char* region_hi = "[0.02, 0.01, 0.02]") {
  return pxtest::drifting_gas(steps, vx, region_hi);
}
} // namespace

TEST(Parallel, MatchesSerialOver200StepsAndLongRun) {
  const auto c = load(gas_case(1));
  px::dem::Engine ser(MPI_COMM_SELF, c, true), par(MPI_COMM_WORLD, c, true);
  ser.setup(), par.setup();
  for (int n = 0; n < 200; ++n) ser.step(), par.step();
  const double dev200 = max_deviation(par, ser, 1e-3, Vec3(0.02, 0, 0));
  PRINT0("max |dx| / d after 200 steps, 1 vs %d ranks: %.3e\n", world_size(), dev200);
  EXPECT_LE(dev200, 1e-10);
  for (int n = 0; n < 3800; ++n) ser.step(), par.step();
  const double dev = max_deviation(par, ser, 1e-3, Vec3(0.02, 0, 0));
  const auto k = par.counters();
  const auto sp = par.stats(), ss = ser.stats();
  PRINT0("after 4000 steps: max |dx| / d = %.3e; migrations %lld, contact-steps across ranks "
         "%lld (sliding %lld), rebuilds %lld; contacts %g vs %g, KE %.6e vs %.6e J\n",
         dev, static_cast<long long>(k.migrations), static_cast<long long>(k.cross_contacts),
         static_cast<long long>(k.cross_sliding), static_cast<long long>(k.rebuilds), sp.contacts,
         ss.contacts, sp.ke_trans, ss.ke_trans);
  EXPECT_LE(dev, 1e-10);
  EXPECT_EQ(sp.contacts, ss.contacts);
  EXPECT_NEAR(sp.ke_trans, ss.ke_trans, 1e-12 * ss.ke_trans);
  if (world_size() > 1) {
    EXPECT_GE(k.migrations, 1000);
    EXPECT_GE(k.cross_contacts, 100);
    EXPECT_GT(k.cross_sliding, 0);
  }
  // Between rebuilds nothing of a rebuild's scratch stays allocated (issue 17's memory per
  // particle): the carried springs, the migrants' rows, the bins, keys and sort scratch were
  // used over these rebuilds (springs carried, particles migrated) and are freed again.
  EXPECT_GE(k.rebuilds, 10);
  EXPECT_EQ(par.rebuild_scratch_bytes(), 0u);
  EXPECT_EQ(ser.rebuild_scratch_bytes(), 0u);
}

TEST(Parallel, RerunIsBitwiseIdentical) {
  const auto c = load(gas_case(1));
  px::dem::Engine a(MPI_COMM_WORLD, c, true), b(MPI_COMM_WORLD, c, true);
  a.setup(), b.setup();
  for (int n = 0; n < 500; ++n) a.step(), b.step();
  const auto pa = pxtest::owned_positions(a), pb = pxtest::owned_positions(b);
  long diff = pa.size() != pb.size();
  for (const auto& [id, x] : pa) {
    auto it = pb.find(id);
    diff += it == pb.end() || it->second != x; // exact comparison: bitwise identical
  }
  long g = 0;
  MPI_Allreduce(&diff, &g, 1, MPI_LONG, MPI_SUM, MPI_COMM_WORLD);
  EXPECT_EQ(g, 0);
}

// Thousands of steps with the whole cloud drifting through all blocks (it starts in the left
// 30 %, so some ranks own nothing at first): nothing lost or duplicated, id -> position equal
// to the one-rank run.
TEST(Parallel, MigrationStress) {
  const auto c = load(gas_case(1, 1.0, "[0.006, 0.01, 0.02]"), {"placement.0.count=500"});
  px::dem::Engine ser(MPI_COMM_SELF, c, true), par(MPI_COMM_WORLD, c, true);
  ser.setup(), par.setup();
  for (int n = 0; n < 20000; ++n) ser.step(), par.step();
  // every id exactly once over all ranks
  const auto mine = pxtest::owned_positions(par);
  std::vector<long long> ids;
  for (const auto& kv : mine) ids.push_back(kv.first);
  int n = int(ids.size()), size = world_size();
  std::vector<int> counts(size), displs(size);
  MPI_Allgather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD);
  int total = 0;
  for (int r = 0; r < size; ++r) displs[r] = total, total += counts[r];
  std::vector<long long> all(total);
  MPI_Allgatherv(ids.data(), n, MPI_LONG_LONG, all.data(), counts.data(), displs.data(),
                 MPI_LONG_LONG, MPI_COMM_WORLD);
  std::sort(all.begin(), all.end());
  EXPECT_EQ(total, 500);
  EXPECT_TRUE(std::adjacent_find(all.begin(), all.end()) == all.end()) << "duplicated id";
  EXPECT_EQ(all.front(), 0);
  EXPECT_EQ(all.back(), 499);
  const double dev = max_deviation(par, ser, 1e-3, Vec3(0.02, 0, 0));
  const auto k = par.counters();
  PRINT0("migration stress: %lld migrations, %lld rank-steps with no particle, max |dx|/d "
         "%.3e\n",
         static_cast<long long>(k.migrations), static_cast<long long>(k.empty_rank_steps), dev);
  EXPECT_LE(dev, 1e-10);
  if (size > 1) {
    EXPECT_GE(k.migrations, 1000);
    EXPECT_GT(k.empty_rank_steps, 0);
  }
}

// Two spheres stacked on the floor (B on top of A) sliding along x: the floor's friction spins A
// and the A-B tangential spring drags B. The same motion once across the periodic x boundary
// (and, on 2 ranks, across a rank boundary) and once in the middle of the box must agree to
// round-off: the wall and pair springs survive the wrap.
TEST(Periodic, ParticleReentersWithItsContacts) {
  auto make = [](double x0) {
    return fmt::format(R"(
[run]
dt = 2e-6
steps = 1
[domain]
size = [0.02, 0.01, 0.01]
periodic = [true, false]
[parallel]
ranks = [0, 1, 1]
[[particles]]
name = "a"
density = 2500.0
diameter = 1.0e-3
[contact.particle]
kn = 1000.0
restitution = 0.5
friction = 0.4
[[placement]]
method = "lattice"
count = 1
spacing = 1.0
region_lo = [{}, 0.0045, 0.0]
region_hi = [{}, 0.0055, 0.001]
velocity = [0.3, 0, 0]
[[placement]]
method = "lattice"
count = 1
spacing = 1.0
region_lo = [{}, 0.0045, 0.00099]
region_hi = [{}, 0.0055, 0.00199]
velocity = [0.3, 0, 0]
)",
                       x0 - 5e-4, x0 + 5e-4, x0 - 5e-4, x0 + 5e-4);
  };
  const auto ca = load(make(0.0185)), cb = load(make(0.0085));
  px::dem::Engine a(MPI_COMM_WORLD, ca, true), b(MPI_COMM_WORLD, cb, true);
  a.setup(), b.setup();
  for (int n = 0; n < 8000; ++n) a.step(), b.step(); // 16 ms at ~0.2 m/s: 3 mm, crosses x = L
  for (std::int64_t id : {0, 1}) {
    const auto sa = pxtest::state_of(a, id, MPI_COMM_WORLD),
               sb = pxtest::state_of(b, id, MPI_COMM_WORLD);
    Vec3 dx = sa.x - sb.x;
    dx[0] -= 0.01; // the two runs start 10 mm apart
    dx[0] -= 0.02 * std::round(dx[0] / 0.02);
    EXPECT_LT(dx.norm(), 1e-12) << "id " << id;
    EXPECT_LT((sa.v - sb.v).norm(), 1e-9 * sb.v.norm()) << "id " << id;
    EXPECT_LT((sa.w - sb.w).norm(), 1e-9 * sb.w.norm() + 1e-12) << "id " << id;
    EXPECT_GT(sb.w.norm(), 1.0) << "the contacts really spun the spheres";
  }
  const auto sa = pxtest::state_of(a, 0, MPI_COMM_WORLD);
  EXPECT_LT(sa.x[0], 0.01) << "the pair crossed the periodic boundary";
}

// neighbor.sort = "spatial" lists a pair by its members' search-bin keys, "id" by their ids;
// two spheres that touch side by side along x while both drift at 1 m/s (a rebuild every step)
// are listed in one order while they share a bin and in the other when the bin edge lies
// between them. Each particle then has one pair force, which is exactly the negative one when
// listed the other way round, so the two sorts must agree bit for bit, and they do only if the
// tangential spring is carried with its sign over every change of order (a wrong sign or a
// lost spring changes the sliding contact's force at once).
TEST(Neighbor, SpatialOrderKeepsTheSpringOfAPairThatChangesOrder) {
  auto make = [](const char* sort) {
    return fmt::format(R"(
[run]
dt = 1e-4
steps = 1
gravity = [0.0, 0.0, 0.0]
[domain]
size = [0.04, 0.01, 0.01]
periodic = [true, true, true]
[parallel]
ranks = [0, 1, 1]
[neighbor]
sort = "{}"
[[particles]]
name = "a"
density = 2500.0
diameter = 1.0e-3
[contact.particle]
kn = 0.1        # t_c = 8 ms: the contact lasts about 80 steps and 8 mm of drift
restitution = 0.7
friction = 0.4
[[placement]]   # id 0, the right one
method = "lattice"
count = 1
spacing = 1.0
region_lo = [0.0100, 0.0045, 0.0045]
region_hi = [0.0110, 0.0055, 0.0055]
velocity = [1.0, 0.0, 0.0]
[[placement]]   # id 1, touching it from the left, closing at 1 cm/s and sliding along y
method = "lattice"
count = 1
spacing = 1.0
region_lo = [0.0090, 0.0045, 0.0045]
region_hi = [0.0100, 0.0055, 0.0055]
velocity = [1.01, 0.02, 0.0]
)",
                       sort);
  };
  const auto cs = load(make("spatial")), ci = load(make("id"));
  px::dem::Engine s(MPI_COMM_WORLD, cs, true), r(MPI_COMM_WORLD, ci, true);
  s.setup(), r.setup();
  long flips = 0, sprung = 0;
  int first = -1;
  for (int n = 0; n < 120; ++n) {
    s.step(), r.step();
    // the first member of the listed pair while its spring is on (on any rank that lists it)
    int now = -1;
    const auto& pl = s.lists().contacts;
    for (std::size_t k = 0; k < pl.size(); ++k)
      if (pl.shear[k].squaredNorm() > 0) now = int(s.particles().id[pl.i[k]]);
    int g = -1;
    MPI_Allreduce(&now, &g, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
    if (g >= 0) ++sprung, flips += first >= 0 && g != first, first = g;
  }
  PRINT0("spatial sort: the sprung pair changed its order %ld times over %ld steps\n", flips,
         sprung);
  EXPECT_GE(flips, 4) << "the test must see the pair listed both ways while sprung";
  EXPECT_GE(sprung, 40);
  for (std::int64_t id : {0, 1}) {
    const auto a = pxtest::state_of(s, id, MPI_COMM_WORLD),
               b = pxtest::state_of(r, id, MPI_COMM_WORLD);
    EXPECT_EQ(a.x, b.x) << "id " << id;
    EXPECT_EQ(a.v, b.v) << "id " << id;
    EXPECT_EQ(a.w, b.w) << "id " << id;
    EXPECT_GT(b.w.norm(), 1.0) << "the tangential force spun the spheres";
  }
}
