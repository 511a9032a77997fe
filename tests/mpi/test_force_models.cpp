// The force-model list (dem/force_model.hpp): a model with a reach beyond contact makes the
// engine build the longer-range pair list, widen the ghost cutoff and the bins, and take the
// contact list as a subset of it. The tests add a test model (a soft central spring between
// surfaces closer than its reach: no physics of px-hpc, only a force whose range is longer than
// contact) and check
// - the lists against brute force over owned + ghost particles, on 1, 2 and 3 ranks;
// - that a zero-strength long-range model leaves every result bit for bit as without it
//   (the contact list, its order and the sums do not change when the lists grow);
// - that the long-range force is rank-count invariant to the last bit, with pairs across ranks;
// - two particles that never touch, pushed apart by the spring across a rank boundary, against
//   the closed form (the ghost cutoff covers the reach);
// - an exact restart with the model, and a refused restart without it.
#include "../support.hpp"
#include "../test_util.hpp"
#include "px/core/error.hpp"
#include "px/io/checkpoint.hpp"
#include "px/io/restart.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <gtest/gtest.h>
#include <map>
#include <numbers>
#include <set>
#include <unistd.h>

namespace fs = std::filesystem;
using px::Vec3;
using px::dem::ForceContext;
using pxtest::load;
using pxtest::world_rank;
using pxtest::world_size;

namespace {

/// f_i = -k (R - gap) n for gap = |x_j - x_i| - r_i - r_j < R (n from i to j): a soft repulsion
/// over a shell of width R around each surface. Added pair by pair in list order, which is
/// the canonical (id, id) order, so each particle receives its terms in the order of its
/// partners' ids on every rank count.
class SoftShell final : public px::dem::ForceModel {
public:
  SoftShell(double k, double reach) : k_(k), reach_(reach) {}
  const char* name() const override { return "test-shell"; }
  px::Phase phase() const override { return px::Phase::Contacts; }
  double reach() const override { return reach_; }
  void compute(ForceContext& ctx) override {
    auto& P = ctx.p;
    const auto& L = ctx.lists.near;
    for (std::size_t q = 0; q < L.size(); ++q) {
      const auto i = L.i[q], j = L.j[q];
      const Vec3 d = P.x[j] - P.x[i];
      const double r = d.norm(), gap = r - P.radius[i] - P.radius[j];
      if (gap >= reach_) continue;
      const Vec3 f = (k_ * (reach_ - gap) / r) * d; // on j, away from i
      P.f[i] -= f, P.f[j] += f;
    }
  }

private:
  double k_, reach_;
};

constexpr double kD = 1e-3;   // particle diameter [m] of the drifting gas
constexpr double kR = 1.5e-3; // the shell's reach [m]: 1.5 d, longer than contact + skin

/// (id_i, id_j) -> count (a pair with a periodic image of one member appears twice on one rank)
using PairSet = std::map<std::pair<std::int64_t, std::int64_t>, int>;

/// Brute force: pairs of owned + ghost slots, at least one owned, closer than r_i + r_j + extra.
PairSet brute(const px::dem::ParticleStore& p, double extra) {
  PairSet s;
  for (std::size_t a = 0; a < p.size(); ++a)
    for (std::size_t b = a + 1; b < p.size(); ++b) {
      if (a >= p.n_owned && b >= p.n_owned) continue;
      const double rc = p.radius[a] + p.radius[b] + extra;
      if ((p.x[a] - p.x[b]).squaredNorm() >= rc * rc) continue;
      ++s[std::minmax(p.id[a], p.id[b])];
    }
  return s;
}
template <class L> PairSet listed(const px::dem::ParticleStore& p, const L& l) {
  PairSet s;
  for (std::size_t k = 0; k < l.size(); ++k) ++s[std::minmax(p.id[l.i[k]], p.id[l.j[k]])];
  return s;
}

/// The ids of the partners of each owned particle in the near list, over all ranks of comm
/// (every rank returns the same map; test helper only).
std::map<std::int64_t, int> partners(const px::dem::Engine& e, MPI_Comm comm) {
  const auto& p = e.particles();
  const auto& l = e.lists().near;
  std::vector<std::int64_t> loc(2 * p.n_owned);
  for (std::size_t a = 0; a < p.n_owned; ++a) loc[2 * a] = p.id[a], loc[2 * a + 1] = 0;
  for (std::size_t k = 0; k < l.size(); ++k) {
    if (l.i[k] < p.n_owned) ++loc[2 * l.i[k] + 1];
    if (l.j[k] < p.n_owned) ++loc[2 * l.j[k] + 1];
  }
  int size = 1;
  MPI_Comm_size(comm, &size);
  int n = int(loc.size());
  std::vector<int> counts(size), displs(size);
  MPI_Allgather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, comm);
  for (int r = 1; r < size; ++r) displs[r] = displs[r - 1] + counts[r - 1];
  std::vector<std::int64_t> all(std::size_t(displs[size - 1] + counts[size - 1]));
  MPI_Allgatherv(loc.data(), n, MPI_INT64_T, all.data(), counts.data(), displs.data(), MPI_INT64_T,
                 comm);
  std::map<std::int64_t, int> m;
  for (std::size_t q = 0; q < all.size(); q += 2) m[all[q]] = int(all[q + 1]);
  return m;
}

/// Largest |x_a - x_b| (component) over the particles that `a` owns on this rank, looked up by
/// id among those `b` owns (b on one rank owns all; collective over WORLD; 0: bit for bit, a
/// particle missing in b counts as 1e300).
double max_difference(const px::dem::Engine& a, const px::dem::Engine& b) {
  const auto xa = pxtest::owned_positions(a), xb = pxtest::owned_positions(b);
  double worst = 0;
  for (const auto& [id, x] : xa) {
    const auto it = xb.find(id);
    worst = std::max(worst, it == xb.end() ? 1e300 : (x - it->second).cwiseAbs().maxCoeff());
  }
  double g = 0;
  MPI_Allreduce(&worst, &g, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  return g;
}

std::string gas(int steps) {
  return pxtest::drifting_gas(steps);
}

std::string scratch(const std::string& what) {
  return pxtest::scratch_dir("models-" + what);
}
} // namespace

TEST(ForceModels, CaseListAndReach) {
  const auto c = load(gas(1));
  const auto m = px::dem::build_force_models(c);
  EXPECT_EQ(m.names(), "gravity, contacts, walls");
  EXPECT_EQ(m.reach(), 0.0);
  EXPECT_FALSE(m.needs_near());
  EXPECT_DOUBLE_EQ(px::dem::ghost_cutoff(c), kD + c.skin);
  px::dem::Engine e(MPI_COMM_WORLD, c, true);
  e.add_model(std::make_unique<SoftShell>(0.0, kR));
  e.setup();
  EXPECT_EQ(e.models().names(), "gravity, contacts, walls, test-shell");
  EXPECT_DOUBLE_EQ(e.ghost_cutoff(), kD + kR + c.skin);
  EXPECT_THROW(e.add_model(std::make_unique<SoftShell>(0.0, kR)), std::logic_error);
}

TEST(ForceModels, ListsMatchBruteForce) {
  // After set-up and after 600 steps of a drifting gas (rebuilds, migrations): the near list is
  // every pair within r_i + r_j + reach + skin, the contact list every pair within
  // r_i + r_j + skin, each once (per periodic image), on every rank; and each owned particle
  // has as many near partners as in the one-rank run (the ghosts cover the reach).
  const auto c = load(gas(1));
  px::dem::Engine par(MPI_COMM_WORLD, c, true), ser(MPI_COMM_SELF, c, true);
  for (auto* e : {&par, &ser}) e->add_model(std::make_unique<SoftShell>(0.0, kR)), e->setup();
  for (int stage = 0; stage < 2; ++stage) {
    if (stage == 1) {
      for (int n = 0; n < 600; ++n) par.step(), ser.step();
      // between rebuilds the lists hold every pair now within the ranges without the skin
      const auto& p = par.particles();
      const auto near = listed(p, par.lists().near), contacts = listed(p, par.lists().contacts);
      for (const auto& [ids, n] : brute(p, kR))
        EXPECT_EQ(near.count(ids), 1u) << ids.first << "-" << ids.second << " within reach";
      for (const auto& [ids, n] : brute(p, 0.0))
        EXPECT_EQ(contacts.count(ids), 1u) << ids.first << "-" << ids.second << " touching";
      par.rebuild(), ser.rebuild(); // lists of the current positions
    }
    const auto& p = par.particles();
    const auto near = listed(p, par.lists().near), contacts = listed(p, par.lists().contacts);
    EXPECT_EQ(near, brute(p, kR + c.skin)) << "stage " << stage << ", rank " << world_rank();
    EXPECT_EQ(contacts, brute(p, c.skin)) << "stage " << stage << ", rank " << world_rank();
    EXPECT_GT(near.size(), 2 * contacts.size()); // the reach adds pairs beyond contact
    // the contact list keeps the near list's order
    const auto& nl = par.lists().near;
    const auto& cl = par.lists().contacts;
    std::size_t q = 0;
    for (std::size_t k = 0; k < nl.size() && q < cl.size(); ++k)
      if (nl.i[k] == cl.i[q] && nl.j[k] == cl.j[q]) ++q;
    EXPECT_EQ(q, cl.size()) << "contact list not an ordered subset of the near list";
    EXPECT_EQ(partners(par, MPI_COMM_WORLD), partners(ser, MPI_COMM_SELF)) << "stage " << stage;
  }
  const auto k = par.counters();
  PRINT0("near-list check on %d ranks: %lld migrations, %lld rebuilds\n", world_size(),
         static_cast<long long>(k.migrations), static_cast<long long>(k.rebuilds));
  if (world_size() > 1) {
    EXPECT_GE(k.migrations, 100);
  }
}

TEST(ForceModels, ZeroLongRangeModelChangesNothing) {
  // The same gas with and without a long-range model of zero strength: the wider ghosts and
  // bins and the contact list taken as a subset must give the same contacts in the same order,
  // so every particle ends bit for bit where it does without the model.
  const auto c = load(gas(1));
  px::dem::Engine with(MPI_COMM_WORLD, c, true), without(MPI_COMM_WORLD, c, true);
  with.add_model(std::make_unique<SoftShell>(0.0, kR));
  with.setup(), without.setup();
  for (int n = 0; n < 800; ++n) with.step(), without.step();
  EXPECT_EQ(max_difference(with, without), 0.0);
  EXPECT_EQ(with.stats().contacts, without.stats().contacts);
  EXPECT_GT(with.counters().rebuilds, 5);
}

TEST(ForceModels, LongRangeForceIsRankInvariant) {
  // A shell spring about as strong as the contacts' weight scale (k R ~ 30 m g) on one rank
  // and on all: bit for bit, with pairs across ranks beyond contact range.
  const auto c = load(gas(1));
  const double m = 2500.0 * std::numbers::pi / 6 * kD * kD * kD;
  const double k = 30 * m * 9.81 / kR;
  px::dem::Engine par(MPI_COMM_WORLD, c, true), ser(MPI_COMM_SELF, c, true);
  for (auto* e : {&par, &ser}) e->add_model(std::make_unique<SoftShell>(k, kR)), e->setup();
  std::int64_t cross = 0; // near pairs with one ghost member, beyond contact, in force range
  for (int n = 0; n < 1000; ++n) {
    par.step(), ser.step();
    if (n % 100 != 0) continue;
    const auto& p = par.particles();
    const auto& l = par.lists().near;
    for (std::size_t q = 0; q < l.size(); ++q) {
      const auto i = l.i[q], j = l.j[q];
      const double gap = (p.x[i] - p.x[j]).norm() - p.radius[i] - p.radius[j];
      cross += (i >= p.n_owned || j >= p.n_owned) && gap > c.skin && gap < kR;
    }
  }
  const double diff = max_difference(par, ser);
  std::int64_t gcross = 0;
  MPI_Allreduce(&cross, &gcross, 1, MPI_INT64_T, MPI_SUM, MPI_COMM_WORLD);
  PRINT0("shell spring, 1 vs %d ranks after 1000 steps: max |difference| %.3g; %lld long-range "
         "pairs with a ghost member (other rank or periodic image; 10 samples)\n",
         world_size(), diff, static_cast<long long>(gcross));
  EXPECT_EQ(diff, 0.0);
  if (world_size() > 1) {
    EXPECT_GT(gcross, 50);
  }
  // the force acted: the run differs from one without it
  px::dem::Engine plain(MPI_COMM_WORLD, c, true);
  plain.setup();
  for (int n = 0; n < 1000; ++n) plain.step();
  EXPECT_GT(max_difference(par, plain), 1e-6);
}

TEST(ForceModels, TwoParticlesAcrossRanksAgainstClosedForm) {
  // Two spheres at rest, no gravity, gap g0 = R/3 < R, one each side of the middle of a column
  // split in x: the spring k (R - gap) pushes them apart while gap < R, so with the reduced
  // mass m/2 the gap is R - (R - g0) cos(w t), w = sqrt(2 k / m), until t* = pi / (2 w); after
  // it they separate at the speed (R - g0) w. They never touch: only the near list and ghosts
  // that cover the reach carry this force. Velocity Verlet's phase error is (w dt)^2 / 24 per
  // unit time; at 400 steps over t* the gap is exact to ~1e-5 of R - g0, tolerance 1e-4.
  const std::string dir = scratch("pair");
  const double L = 9e-3, g0 = kR / 3;
  const double m = 2500.0 * std::numbers::pi / 6 * kD * kD * kD, k = 1.0;
  const double w = std::sqrt(2 * k / m), tstar = std::numbers::pi / (2 * w);
  const double dt = tstar / 400;
  if (world_rank() == 0) {
    const double xa = L / 2 - (kD + g0) / 2, xb = L / 2 + (kD + g0) / 2;
    std::ofstream(dir + "/pair.csv") << fmt::format("{:.17g},{:.17g},{:.17g},{}\n{:.17g},"
                                                    "{:.17g},{:.17g},{}\n",
                                                    xa, 2e-3, 4e-3, kD, xb, 2e-3, 4e-3, kD);
  }
  MPI_Barrier(MPI_COMM_WORLD);
  const auto c = load(fmt::format(R"(
[run]
dt = {:.17g}
steps = 1
gravity = [0.0, 0.0, 0.0]
[domain]
size = [{}, 4e-3, 8e-3]
cells = [6, 2, 2] # blocks of 3 cells (2 ranks) or 2 (3 ranks), wider than the ghost cutoff
[parallel]
ranks = [0, 1, 1]
[[particles]]
name = "glass"
density = 2500.0
diameter = {}
[contact.particle]
kn = 1000.0
restitution = 0.9
friction = 0.3
[[placement]]
method = "file"
format = "csv"
path = "{}/pair.csv"
)",
                                  dt, L, kD, dir));
  px::dem::Engine e(MPI_COMM_WORLD, c, true);
  e.add_model(std::make_unique<SoftShell>(k, kR));
  e.setup();
  double worst = 0;
  for (int n = 1; n <= 600; ++n) {
    e.step();
    const auto a = pxtest::state_of(e, 0, MPI_COMM_WORLD),
               b = pxtest::state_of(e, 1, MPI_COMM_WORLD);
    const double t = n * dt, gap = b.x[0] - a.x[0] - kD;
    const double exact =
        t <= tstar ? kR - (kR - g0) * std::cos(w * t) : kR + (kR - g0) * w * (t - tstar);
    worst = std::max(worst, std::abs(gap - exact) / (kR - g0));
  }
  const auto s = e.stats();
  PRINT0("two particles, shell spring across %d rank(s): max |gap - closed form| / (R - g0) = "
         "%.3g over 1.5 t*\n",
         world_size(), worst);
  EXPECT_LT(worst, 1e-4);
  EXPECT_EQ(s.contacts, 0.0);
  if (world_size() == 2) { // one particle on each side of the split
    const auto& p = e.particles();
    EXPECT_EQ(p.n_owned, 1u) << "rank " << world_rank();
  }
}

TEST(ForceModels, ExactRestartWithModelAndRefusalWithout) {
  const std::string dir = scratch("restart");
  const auto c = load(gas(1));
  const double m = 2500.0 * std::numbers::pi / 6 * kD * kD * kD;
  const double k = 30 * m * 9.81 / kR;
  px::dem::Engine a(MPI_COMM_WORLD, c, true);
  a.add_model(std::make_unique<SoftShell>(k, kR));
  a.setup();
  for (int n = 0; n < 300; ++n) a.step();
  auto co = c;
  co.output.directory = dir;
  const std::string path = px::io::write_checkpoint(MPI_COMM_WORLD, co, a.decomposition(),
                                                    a.step_index(), a.time(), &a, nullptr)
                               .path;
  for (int n = 0; n < 300; ++n) a.step();
  px::io::CheckpointReader r(MPI_COMM_WORLD, path);
  px::dem::Engine b(MPI_COMM_WORLD, c, true);
  b.add_model(std::make_unique<SoftShell>(k, kR));
  EXPECT_TRUE(b.restore(r));
  for (int n = 0; n < 300; ++n) b.step();
  EXPECT_EQ(max_difference(a, b), 0.0);
  px::dem::Engine plain(MPI_COMM_WORLD, c, true);
  try {
    plain.restore(r);
    ADD_FAILURE() << "a restart without the model was accepted";
  } catch (const px::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("test-shell"), std::string::npos) << e.what();
  }
}
