#pragma once
// Engine helpers for tests: read one particle's state on every rank (its owner contributes,
// then a sum), and gather id -> position maps (tests only: the solver never gathers).
#include "px/dem/engine.hpp"

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <map>
#include <mpi.h>
#include <string>
#include <unistd.h>
#include <vector>

namespace pxtest {

/// A [[placement]] of one sphere of diameter d centred at x with velocity v (a lattice of one
/// site; every number printed to round-trip).
inline std::string one_sphere(const px::Vec3& x, double d, const px::Vec3& v) {
  return fmt::format("[[placement]]\nmethod = \"lattice\"\ncount = 1\nspacing = 1.0\n"
                     "region_lo = [{:.17g}, {:.17g}, {:.17g}]\nregion_hi = [{:.17g}, {:.17g}, "
                     "{:.17g}]\nvelocity = [{:.17g}, {:.17g}, {:.17g}]\n",
                     x[0] - d / 2, x[1] - d / 2, x[2] - d / 2, x[0] + d / 2, x[1] + d / 2,
                     x[2] + d / 2, v[0], v[1], v[2]);
}

inline int world_rank() {
  int r = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &r);
  return r;
}
inline int world_size() {
  int s = 1;
  MPI_Comm_size(MPI_COMM_WORLD, &s);
  return s;
}

struct State {
  px::Vec3 x{0, 0, 0}, v{0, 0, 0}, w{0, 0, 0};
  double r = 0, m = 0;
  bool found = false;
};

inline State state_of(const px::dem::Engine& e, std::int64_t id, MPI_Comm comm) {
  const auto& p = e.particles();
  double loc[12] = {0};
  for (std::size_t i = 0; i < p.n_owned; ++i)
    if (p.id[i] == id) {
      for (int k = 0; k < 3; ++k)
        loc[k] = p.x[i][k], loc[3 + k] = p.v[i][k], loc[6 + k] = p.w[i][k];
      loc[9] = p.radius[i], loc[10] = p.mass[i], loc[11] = 1;
    }
  double g[12];
  MPI_Allreduce(loc, g, 12, MPI_DOUBLE, MPI_SUM, comm);
  State s;
  s.x = px::Vec3(g[0], g[1], g[2]), s.v = px::Vec3(g[3], g[4], g[5]),
  s.w = px::Vec3(g[6], g[7], g[8]);
  s.r = g[9], s.m = g[10], s.found = g[11] == 1;
  return s;
}

/// A dense, fast, frictional gas in a column periodic in x: collisions, sliding contacts and
/// many particles crossing the x-slab boundaries (rank grid [0, 1, 1]); a mean drift `vx` along
/// x keeps particles crossing while the bed forms under gravity. `tail` is TOML appended after
/// the placement (more sections).
inline std::string drifting_gas(std::int64_t steps, double vx = 1.0,
                                const std::string& region_hi = "[0.02, 0.01, 0.02]",
                                const std::string& integrator = "velocity-verlet",
                                const std::string& tail = "") {
  return fmt::format(R"(
[run]
dt = 1.8e-6
steps = {}
integrator = "{}"
allow_unsafe_dt = true # t_c/20: within every rule but Adams-Bashforth 2's t_c/40 (not a physics test)
[domain]
size = [0.02, 0.01, 0.02]
periodic = [true, false]
[parallel]
ranks = [0, 1, 1]
[[particles]]
name = "a"
density = 2500.0
diameter = 1.0e-3
[contact.particle]
kn = 5000.0
restitution = 0.8
friction = 0.5
[contact.wall]
friction = 0.3
[[placement]]
method = "lattice"
count = 1900
spacing = 1.2
jitter = 0.8
region_hi = {}
velocity = [{}, 0, 0]
velocity_jitter = 1.5
{}
)",
                     steps, integrator, region_hi, vx, tail);
}

/// The scratch folders made during the running test; removed when it passes (kept for a look
/// when it fails).
inline std::vector<std::filesystem::path>& scratch_dirs_of_this_test() {
  static std::vector<std::filesystem::path> dirs;
  return dirs;
}

/// Removes a passed test's scratch folders once every rank has finished the test.
class ScratchCleaner : public ::testing::EmptyTestEventListener {
  void OnTestEnd(const ::testing::TestInfo& info) override {
    auto& dirs = scratch_dirs_of_this_test();
    if (dirs.empty()) return; // the same on every rank: each rank makes the same folders
    MPI_Barrier(MPI_COMM_WORLD);
    if (world_rank() == 0 && info.result()->Passed())
      for (const auto& d : dirs) std::filesystem::remove_all(d);
    dirs.clear();
  }
};
inline const bool scratch_cleaner_registered = [] {
  ::testing::UnitTest::GetInstance()->listeners().Append(new ScratchCleaner);
  return true;
}();

/// A fresh folder shared by all ranks of WORLD, named after rank 0's pid, `tag` and the rank
/// count (the 1- and 2-rank runs of a test may run at the same time). Removed when the test
/// passes.
inline std::string scratch_dir(const std::string& tag) {
  long pid = long(::getpid());
  MPI_Bcast(&pid, 1, MPI_LONG, 0, MPI_COMM_WORLD);
  const auto d =
      std::filesystem::temp_directory_path() / fmt::format("px-{}-{}-np{}", tag, pid, world_size());
  if (world_rank() == 0) std::filesystem::remove_all(d), std::filesystem::create_directories(d);
  MPI_Barrier(MPI_COMM_WORLD);
  scratch_dirs_of_this_test().push_back(d);
  return d.string();
}

/// id -> position of the particles this rank owns.

inline std::map<std::int64_t, px::Vec3> owned_positions(const px::dem::Engine& e) {
  std::map<std::int64_t, px::Vec3> m;
  const auto& p = e.particles();
  for (std::size_t i = 0; i < p.n_owned; ++i) m[p.id[i]] = p.x[i];
  return m;
}

} // namespace pxtest

/// printf on rank 0 of MPI_COMM_WORLD only.
#define PRINT0(...) (pxtest::world_rank() == 0 ? std::printf(__VA_ARGS__) : 0)
