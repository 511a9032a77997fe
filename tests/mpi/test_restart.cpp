// Checkpoint/restart: a run of 2T steps and a run of T steps + checkpoint + restart + T steps
// must hold identical bits at 2T (same binary, rank count, layout and options), on a scene with
// sliding contacts across T, neighbour rebuilds and migrations after T and a gravity event
// active across T, for velocity Verlet and Adams-Bashforth 2; a checkpoint of one
// layout must read back exactly on another and continue within the 1-vs-N-rank tolerance; and
// damaged files must be refused with their message before any stepping.
#include "../fluid_util.hpp"
#include "../support.hpp"
#include "../test_util.hpp"
#include "px/core/error.hpp"
#include "px/coupling/coupled.hpp"
#include "px/dem/engine.hpp"
#include "px/fluid/solver.hpp"
#include "px/io/checkpoint.hpp"
#include "px/io/restart.hpp"
#include "px/run/driver.hpp"
#include "px/timeline/timeline.hpp"

#include <cstring>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <gtest/gtest.h>
#include <unistd.h>

namespace fs = std::filesystem;
using px::Vec3;
using pxtest::load;
using pxtest::world_rank;
using pxtest::world_size;

namespace {

std::string scratch(const std::string& what) {
  return pxtest::scratch_dir("restart-" + what);
}

// The drifting gas of the parallel tests (tests/test_util.hpp) with a gravity event active
// across every T of these tests and an output folder.
std::string gas_case(const std::string& integrator, const std::string& dir,
                     const std::string& extra = "") {
  return pxtest::drifting_gas(100000, 1.0, "[0.02, 0.01, 0.02]", integrator,
                              fmt::format(R"([[timeline]]
parameter = "gravity_z"
type = "sine"
start = 0.0
end = 1.0
parameters = [-9.81, 3.0, 0.0, 4000.0]
[output]
directory = "{}"
{})",
                                          dir, extra));
}

template <class T>
bool same_block(const px::io::CheckpointReader& a, const px::io::CheckpointReader& b,
                const std::string& name, int comp, int rank) {
  std::vector<T> x, y;
  a.read_block(name, rank, comp, x);
  b.read_block(name, rank, comp, y);
  return x.size() == y.size() &&
         (x.empty() || std::memcmp(x.data(), y.data(), x.size() * sizeof(T)) == 0);
}

/// Every particle dataset of two checkpoints of the same layout, compared bit for bit (this
/// rank's blocks; the verdict is reduced). Returns the names that differ.
std::vector<std::string> dem_differences(const std::string& fa, const std::string& fb, bool ab2) {
  px::io::CheckpointReader a(MPI_COMM_WORLD, fa), b(MPI_COMM_WORLD, fb);
  const int me = world_rank();
  std::vector<std::pair<std::string, int>> d3 = {{"x", 3},
                                                 {"v", 3},
                                                 {"w", 3},
                                                 {"f", 3},
                                                 {"t", 3},
                                                 {"x0", 3},
                                                 {"radius", 1},
                                                 {"mass", 1},
                                                 {"inv_mass", 1},
                                                 {"inv_inertia", 1},
                                                 {"pair_shear", 3},
                                                 {"wall_shear", 3},
                                                 {"wall_sqrt_m", 1},
                                                 {"contact_shear", 3},
                                                 {"wall_contact_shear", 3},
                                                 {"max_overlap", 1}};
  if (ab2)
    for (const char* n : {"a_prev", "v_prev", "alpha_prev", "w_prev"}) d3.push_back({n, 3});
  if (a.has("dem/fl_k")) { // coupled run: the drag state
    for (const char* n : {"fl_v0", "fl_a0", "fl_ku", "fl_j"}) d3.push_back({n, 3});
    d3.push_back({"fl_k", 1});
  }
  if (a.has("dem/fl_fp")) d3.push_back({"fl_fp", 3}); // force_update = "fluid-step"
  std::vector<std::string> diff;
  auto check = [&](const std::string& name, bool ok) {
    int l = ok, g = 0;
    MPI_Allreduce(&l, &g, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
    if (!g) diff.push_back(name);
  };
  for (const auto& [n, c] : d3) check(n, same_block<double>(a, b, "dem/" + n, c, me));
  for (const char* n : {"id", "contact_a", "contact_b", "ghost_channel_count", "ghost_id",
                        "wall_contact_id", "counters"})
    check(n, same_block<std::int64_t>(a, b, std::string("dem/") + n,
                                      n == std::string("counters") ? 8 : 1, me));
  for (const char* n : {"pair_i", "pair_j", "wall_i", "ghost_send"})
    check(n, same_block<std::uint32_t>(a, b, std::string("dem/") + n, 1, me));
  check("type", same_block<std::int32_t>(a, b, "dem/type", 1, me));
  check("wall_w", same_block<std::uint8_t>(a, b, "dem/wall_w", 1, me));
  return diff;
}

std::string checkpoint(MPI_Comm comm, const px::config::Case& c, const px::dem::Engine& e) {
  return px::io::write_checkpoint(comm, c, e.decomposition(), e.step_index(), e.time(), &e, nullptr)
      .path;
}

void bitwise_restart(const std::string& integrator) {
  const int T = 300;
  const std::string d = scratch("dem-" + integrator);
  const auto ca = load(gas_case(integrator, d + "/straight"));
  const auto cb = load(gas_case(integrator, d + "/restarted"));
  // the timeline event is active across T: gravity changes from step to step there
  const px::timeline::Timeline tl(ca);
  const double dt = ca.run.dt;
  EXPECT_NE(tl.gravity(T * dt)[2], tl.gravity((T + 1) * dt)[2]);
  EXPECT_NE(tl.gravity(T * dt)[2], ca.run.gravity[2]);
  px::dem::Engine a(MPI_COMM_WORLD, ca, true);
  a.setup();
  for (int n = 0; n < 2 * T; ++n) a.step();
  std::string file_t;
  px::dem::Counters before, at_t;
  {
    px::dem::Engine b(MPI_COMM_WORLD, cb, true);
    b.setup();
    for (int n = 0; n < T - 1; ++n) b.step();
    before = b.counters();
    b.step();
    at_t = b.counters();
    file_t = checkpoint(MPI_COMM_WORLD, cb, b);
    // writing has no side effect: b goes on and must also match
    for (int n = 0; n < T; ++n) b.step();
    const auto fa = checkpoint(MPI_COMM_WORLD, ca, a), fb = checkpoint(MPI_COMM_WORLD, cb, b);
    EXPECT_TRUE(dem_differences(fa, fb, integrator == "adams-bashforth-2").empty())
        << "writing a checkpoint changed the run";
  }
  px::dem::Engine r(MPI_COMM_WORLD, cb, true);
  const auto reader = px::io::open_restart(MPI_COMM_WORLD, cb, file_t);
  // the checkpoint of step 2T from the continuation above is set aside, not deleted
  MPI_Barrier(MPI_COMM_WORLD);
  EXPECT_TRUE(fs::exists(d + "/restarted/checkpoints/abandoned/checkpoint_0000000600.h5"));
  EXPECT_EQ(px::io::latest_checkpoint(d + "/restarted/checkpoints"), file_t);
  EXPECT_TRUE(r.restore(*reader));
  EXPECT_EQ(r.step_index(), T);
  const auto k0 = r.counters();
  r.step();
  const auto k1 = r.counters();
  for (int n = 1; n < T; ++n) r.step();
  const auto k2 = r.counters();
  // the scene exercises what the issue asks: sliding in the steps before and after T,
  // rebuilds and migrations after T
  EXPECT_GT(at_t.sliding - before.sliding, 0) << "no sliding contact in step T";
  EXPECT_GT(k1.sliding - k0.sliding, 0) << "no sliding contact in step T + 1";
  EXPECT_GT(k2.rebuilds - k0.rebuilds, 0);
  if (world_size() > 1) {
    EXPECT_GT(k2.migrations - k0.migrations, 0);
  }
  PRINT0("%s: sliding contact-steps in step T %lld, in step T+1 %lld; after T: %lld rebuilds, "
         "%lld migrations\n",
         integrator.c_str(), static_cast<long long>(at_t.sliding - before.sliding),
         static_cast<long long>(k1.sliding - k0.sliding),
         static_cast<long long>(k2.rebuilds - k0.rebuilds),
         static_cast<long long>(k2.migrations - k0.migrations));
  const auto fa = px::io::checkpoint_path(d + "/straight/checkpoints", 2 * T);
  const auto fr = checkpoint(MPI_COMM_WORLD, cb, r);
  const auto diff = dem_differences(fa, fr, integrator == "adams-bashforth-2");
  EXPECT_TRUE(diff.empty()) << "differ at 2T: " << fmt::format("{}", fmt::join(diff, ", "));
}
} // namespace

TEST(Restart, VelocityVerletContinuesBitForBit) {
  bitwise_restart("velocity-verlet");
}

TEST(Restart, AdamsBashforthContinuesBitForBit) {
  bitwise_restart("adams-bashforth-2");
}

// A checkpoint written by one rank (MPI_COMM_SELF on rank 0) is read on all ranks, and one
// written by all ranks is read by every rank alone: the state read back equals the writer's
// state exactly, and the continuation meets the 1-vs-N tolerance of the parallel tests
// (1e-10 d after 300 steps; the canonical pair order makes it exact in practice).
TEST(Restart, OtherRankCountReadsTheSameStateAndContinues) {
  const int T = 300;
  const std::string d = scratch("layout");
  const auto c = load(gas_case("velocity-verlet", d));
  px::dem::Engine ser(MPI_COMM_SELF, c, true), par(MPI_COMM_WORLD, c, true);
  ser.setup(), par.setup();
  for (int n = 0; n < T; ++n) ser.step(), par.step();
  const std::string one = d + "/one", all = d + "/all";
  auto c1 = c, cn = c;
  c1.output.directory = one, cn.output.directory = all;
  std::string f1;
  if (world_rank() == 0) f1 = checkpoint(MPI_COMM_SELF, c1, ser);
  const std::string fn = checkpoint(MPI_COMM_WORLD, cn, par);
  MPI_Barrier(MPI_COMM_WORLD);
  f1 = px::io::checkpoint_path(one + "/checkpoints", T);

  // 1 -> N
  px::dem::Engine up(MPI_COMM_WORLD, c, true);
  const bool exact_up = up.restore(*px::io::open_restart(MPI_COMM_WORLD, c, f1));
  if (world_size() > 1) {
    EXPECT_FALSE(exact_up);
  }
  // N -> 1 (every rank reads the file alone)
  px::dem::Engine down(MPI_COMM_SELF, c, true);
  down.restore(*px::io::open_restart(MPI_COMM_SELF, c, fn));
  // read back equals the writer's state, every field of every particle
  auto same_state = [](const px::dem::Engine& e, const px::dem::Engine& ref) {
    std::map<std::int64_t, std::size_t> slot;
    const auto& q = ref.particles();
    for (std::size_t i = 0; i < q.n_owned; ++i) slot[q.id[i]] = i;
    const auto& p = e.particles();
    long bad = 0;
    for (std::size_t i = 0; i < p.n_owned; ++i) {
      const auto it = slot.find(p.id[i]);
      if (it == slot.end()) {
        ++bad;
        continue;
      }
      const std::size_t j = it->second;
      bad += p.x[i] != q.x[j] || p.v[i] != q.v[j] || p.w[i] != q.w[j] || p.f[i] != q.f[j] ||
             p.t[i] != q.t[j] || p.radius[i] != q.radius[j] || p.mass[i] != q.mass[j] ||
             p.type[i] != q.type[j];
    }
    return bad;
  };
  long bad = same_state(up, ser), gbad = 0;
  MPI_Allreduce(&bad, &gbad, 1, MPI_LONG, MPI_SUM, MPI_COMM_WORLD);
  EXPECT_EQ(gbad, 0) << "particles read on N ranks differ from the 1-rank writer";
  EXPECT_EQ(same_state(down, ser), 0) << "particles read on 1 rank differ from the N-rank writer";
  for (int n = 0; n < T; ++n) ser.step(), up.step(), down.step();
  double worst = 0;
  {
    const auto mine = pxtest::owned_positions(up), ref = pxtest::owned_positions(ser),
               alone = pxtest::owned_positions(down);
    for (const auto& [id, x] : mine) {
      Vec3 dx = x - ref.at(id);
      dx[0] -= 0.02 * std::round(dx[0] / 0.02);
      worst = std::max(worst, dx.norm() / 1e-3);
    }
    for (const auto& [id, x] : alone) {
      Vec3 dx = x - ref.at(id);
      dx[0] -= 0.02 * std::round(dx[0] / 0.02);
      worst = std::max(worst, dx.norm() / 1e-3);
    }
  }
  double g = 0;
  MPI_Allreduce(&worst, &g, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  PRINT0("restart on another rank count: max |dx| / d after %d more steps = %.3e\n", T, g);
  EXPECT_LE(g, 1e-10);
}

// Fluid: 2T straight vs T + restart + T on the moving-voidage case (prescribed eps(x, t), so
// old-time voidage and face velocities matter), T a multiple of the interpolation refresh.
TEST(Restart, FluidContinuesBitForBit) {
  const std::string d = scratch("fluid");
  const auto c = pxtest::load_file("cases/verification/moving-voidage.toml",
                                   {"output.directory=\"" + d + "\"", "run.steps=40"});
  const int T = 2 * c.fluid.pressure.interpolation_refresh;
  const auto dec_cut = px::dem::ghost_cutoff(c);
  px::grid::Decomposition da(MPI_COMM_WORLD, c.domain, c.ranks, dec_cut);
  px::fluid::Solver a(MPI_COMM_WORLD, c, da);
  a.initialize();
  std::string ft;
  for (int n = 0; n < 2 * T; ++n) {
    a.step(c.run.dt);
    if (n + 1 == T)
      ft = px::io::write_checkpoint(MPI_COMM_WORLD, c, da, T, a.time(), nullptr, &a).path;
  }
  px::grid::Decomposition db(MPI_COMM_WORLD, c.domain, c.ranks, dec_cut);
  px::fluid::Solver b(MPI_COMM_WORLD, c, db);
  b.restore(*px::io::open_restart(MPI_COMM_WORLD, c, ft));
  EXPECT_EQ(b.step_count(), T);
  for (int n = 0; n < T; ++n) b.step(c.run.dt);
  EXPECT_EQ(a.time(), b.time());
  long bad = 0;
  for (int comp = 0; comp < 3; ++comp) {
    const auto ua = pxtest::gather_natural(a.grid().face_dm(comp), a.velocity(comp));
    const auto ub = pxtest::gather_natural(b.grid().face_dm(comp), b.velocity(comp));
    bad += ua.size() != ub.size() || std::memcmp(ua.data(), ub.data(), ua.size() * sizeof(double));
  }
  const auto pa = pxtest::gather_natural(a.grid().cell_dm(), a.pressure());
  const auto pb = pxtest::gather_natural(b.grid().cell_dm(), b.pressure());
  bad += std::memcmp(pa.data(), pb.data(), pa.size() * sizeof(double)) != 0;
  EXPECT_EQ(bad, 0) << "fluid fields at 2T differ after a restart at T = " << T;
}

// A coupled run (fluid + particles, dtratio 5) stopped at T, a fluid-step boundary and a
// multiple of the pressure preconditioner refresh, continues bit for bit: every particle array
// (drag state included) and every fluid field of the straight run at 2T.
// Both coupling.force_update modes. "fluid-step" keeps the fluid force of the last fluid step
// over its particle steps (fl_fp), so its restart is tested in the middle of a fluid step.
class CoupledRestart : public ::testing::TestWithParam<const char*> {};

TEST_P(CoupledRestart, ContinuesBitForBit) {
  const std::string mode = GetParam();
  const std::string d = scratch("coupled-" + mode);
  auto make_mode = [&](const std::string& dir, const std::string& m) {
    return load(fmt::format(R"(
[run]
dt = 5.0e-5
steps = 800
[domain]
size = [0.02, 0.01, 0.04]
cells = [4, 2, 8]
periodic = [true, true]
[parallel]
ranks = [0, 1, 1]
[[particles]]
name = "p"
density = 1300.0
diameter = 2.5e-3
[contact.particle]
kn = 100.0
restitution = 0.5
friction = 0.3
[[placement]]
method = "lattice"
count = 100
spacing = 1.1
jitter = 0.3
region_hi = [0.02, 0.01, 0.02]
[fluid]
density = 1000.0
viscosity = 1.0e-3
[fluid.inlet]
velocity = 0.02
[coupling]
dtratio = 5
force_update = "{}"
[output]
directory = "{}"
)",
                            m, dir));
  };
  auto make = [&](const std::string& dir) { return make_mode(dir, mode); };
  const auto ca = make(d + "/straight"), cb = make(d + "/restarted");
  // 80 fluid steps: a multiple of interpolation_refresh = 10; "fluid-step": 2 steps into one
  const int T = 400, Tc = mode == "fluid-step" ? 402 : T;
  auto save = [](const px::config::Case& c, px::coupling::CoupledSolver& s) {
    return px::io::write_checkpoint(MPI_COMM_WORLD, c, s.engine().decomposition(),
                                    s.engine().step_index(), s.engine().time(), &s.engine(),
                                    &s.fluid())
        .path;
  };
  // the production loop (run::Driver) on all three runs
  px::run::Driver da(MPI_COMM_WORLD, ca, true);
  da.start();
  da.run({}, 2 * T);
  px::coupling::CoupledSolver& a = *da.coupled();
  const std::string fa = save(ca, a);
  std::string ft;
  {
    px::run::Driver db(MPI_COMM_WORLD, cb, true);
    db.start();
    db.run({}, Tc);
    ft = save(cb, *db.coupled());
  }
  px::run::Driver dr(MPI_COMM_WORLD, cb, true);
  dr.start(ft);
  EXPECT_TRUE(dr.restored_exactly());
  EXPECT_EQ(dr.engine()->step_index(), Tc);
  dr.run({}, 2 * T);
  px::coupling::CoupledSolver& r = *dr.coupled();
  const std::string fr = save(cb, r);
  const auto diff = dem_differences(fa, fr, false);
  EXPECT_TRUE(diff.empty()) << "differ at 2T: " << fmt::format("{}", fmt::join(diff, ", "));
  long bad = 0;
  for (int comp = 0; comp < 3; ++comp) {
    const auto ua =
        pxtest::gather_natural(a.fluid().grid().face_dm(comp), a.fluid().velocity(comp));
    const auto ub =
        pxtest::gather_natural(r.fluid().grid().face_dm(comp), r.fluid().velocity(comp));
    bad += ua.size() != ub.size() || std::memcmp(ua.data(), ub.data(), ua.size() * sizeof(double));
  }
  const auto pa = pxtest::gather_natural(a.fluid().grid().cell_dm(), a.fluid().pressure());
  const auto pr = pxtest::gather_natural(r.fluid().grid().cell_dm(), r.fluid().pressure());
  bad += std::memcmp(pa.data(), pr.data(), pa.size() * sizeof(double)) != 0;
  EXPECT_EQ(bad, 0) << "fluid fields at 2T differ after a restart at T = " << T;
  const auto s = r.engine().stats();
  const auto k = r.engine().counters();
  PRINT0("coupled: %lld particles, KE %.4e J at 2T; %lld rebuilds, %lld migrations\n",
         static_cast<long long>(s.n), s.ke_trans, static_cast<long long>(k.rebuilds),
         static_cast<long long>(k.migrations));
  EXPECT_GT(k.rebuilds, 0); // the lists were rebuilt between T and 2T

  // The other mode continues the same file: "fluid-step" samples the kept force once at the
  // restart (a file of "substep" has none), "substep" ignores it. Not bit for bit (the sampling
  // differs), but a continuation, as close as one mode is to the other.
  const std::string other = mode == "substep" ? "fluid-step" : "substep";
  const auto co = make_mode(d + "/other", other);
  px::run::Driver dx(MPI_COMM_WORLD, co, true);
  dx.start(ft);
  EXPECT_EQ(dx.engine()->step_index(), Tc);
  if (other == "fluid-step") { // the kept force was sampled: the buoyancy-like -V grad P > 0
    const auto& P = dx.engine()->particles();
    double fz = 0;
    for (std::size_t i = 0; i < P.n_owned; ++i) fz += P.fl_fp[i][2];
    double g = 0;
    MPI_Allreduce(&fz, &g, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
    EXPECT_GT(g, 0.0) << "fl_fp was not sampled at the restart";
  }
  dx.run({}, 2 * T);
  const auto ks = dx.engine()->stats(), ka = a.engine().stats();
  PRINT0("%s checkpoint continued with force_update = %s: KE %.4e J at 2T (straight run %.4e)\n",
         mode.c_str(), other.c_str(), ks.ke_trans, ka.ke_trans);
  // reference: the straight run of the checkpoint's mode. The two modes' straight runs differ
  // by 0.13 % in KE at 2T (2.4051e-7 and 2.4082e-7 J); a continuation that switched modes at
  // T came within 0.11 % of either: 1 % is 8 times the modes' own difference
  EXPECT_NEAR(ks.ke_trans, ka.ke_trans, 0.01 * ka.ke_trans);
}
INSTANTIATE_TEST_SUITE_P(Restart, CoupledRestart, ::testing::Values("substep", "fluid-step"));

// Damaged, foreign and mismatched restart files: one clear message each, before any stepping.
TEST(Restart, BadRestartFilesAreRefusedWithTheirMessage) {
  const std::string d = scratch("bad");
  const auto c = load(gas_case("velocity-verlet", d));
  std::string good;
  {
    px::dem::Engine e(MPI_COMM_WORLD, c, true);
    e.setup();
    for (int n = 0; n < 5; ++n) e.step();
    good = checkpoint(MPI_COMM_WORLD, c, e);
  }
  const auto size = fs::file_size(good);
  auto expect_refused = [&](const std::string& file, const std::string& fragment,
                            const px::config::Case& k) {
    std::string msg;
    try {
      px::dem::Engine e(MPI_COMM_WORLD, k, true);
      e.restore(*px::io::open_restart(MPI_COMM_WORLD, k, file));
    } catch (const px::InputError& err) {
      msg = err.what();
    }
    EXPECT_NE(msg.find(fragment), std::string::npos)
        << file << ": expected '" << fragment << "', got '" << msg << "'";
    EXPECT_NE(msg.find(file), std::string::npos) << "the message names the file: " << msg;
  };
  auto damaged = [&](const std::string& name, auto&& edit) {
    const std::string f = d + "/" + name;
    if (world_rank() == 0) {
      fs::copy_file(good, f, fs::copy_options::overwrite_existing);
      edit(f);
    }
    MPI_Barrier(MPI_COMM_WORLD);
    return f;
  };
  expect_refused(d + "/none.h5", "file not found", c);
  // truncated at several lengths: inside the header, just after it, in the middle, one short
  for (std::uintmax_t len : {std::uintmax_t(0), std::uintmax_t(20), std::uintmax_t(512),
                             std::uintmax_t(4096), size / 2, size - 1}) {
    const auto f = damaged(fmt::format("cut-{}.h5", len),
                           [&](const std::string& p) { fs::resize_file(p, len); });
    expect_refused(f, len < 32 ? "not a px-hpc checkpoint" : "truncated", c);
  }
  // one flipped byte: magic, format, size field, crc, complete word, note, HDF5 superblock,
  // middle, last byte
  const std::pair<std::uintmax_t, const char*> flips[] = {{2, "not a px-hpc checkpoint"},
                                                          {8, "format version"},
                                                          {17, "truncated or damaged"},
                                                          {25, "damaged: its CRC-32"},
                                                          {29, "incomplete"},
                                                          {100, "damaged: its CRC-32"},
                                                          {520, "damaged: its CRC-32"},
                                                          {size / 2, "damaged: its CRC-32"},
                                                          {size - 1, "damaged: its CRC-32"}};
  for (const auto& [at, fragment] : flips) {
    const auto f = damaged(fmt::format("flip-{}.h5", at), [&](const std::string& p) {
      std::fstream io(p, std::ios::in | std::ios::out | std::ios::binary);
      io.seekg(std::streamoff(at));
      char ch = 0;
      io.read(&ch, 1);
      ch = char(ch ^ 0x10);
      io.seekp(std::streamoff(at));
      io.write(&ch, 1);
    });
    expect_refused(f, fragment, c);
  }
  // the right file for another case: a changed stiffness is named
  expect_refused(good, "kn 6000",
                 load(gas_case("velocity-verlet", d), {"contact.particle.kn=6000.0"}));
  // another integrator changes the case identity as well
  expect_refused(good, "other settings", load(gas_case("adams-bashforth-2", d)));
  // a checkpoint at or beyond the end of the run
  expect_refused(good, "nothing left to run",
                 load(gas_case("velocity-verlet", d), {"run.steps=5"}));
}

// output.checkpoint_keep = 2: after five checkpoints the newest two remain, no temporary file
// is left behind, and `latest` is the newest.
TEST(Restart, KeepsTheNewestCheckpoints) {
  const std::string d = scratch("keep");
  const auto c = load(gas_case("velocity-verlet", d), {"output.checkpoint_keep=2"});
  px::dem::Engine e(MPI_COMM_WORLD, c, true);
  e.setup();
  for (int k = 1; k <= 5; ++k) {
    for (int n = 0; n < 3; ++n) e.step();
    checkpoint(MPI_COMM_WORLD, c, e);
  }
  std::vector<std::string> names;
  for (const auto& f : fs::directory_iterator(d + "/checkpoints"))
    names.push_back(f.path().filename().string());
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names,
            (std::vector<std::string>{"checkpoint_0000000012.h5", "checkpoint_0000000015.h5"}));
  EXPECT_EQ(px::io::latest_checkpoint(d + "/checkpoints"),
            px::io::checkpoint_path(d + "/checkpoints", 15));
}

// A fluid checkpoint written on one rank restarts on all ranks (split vertically): the fields
// read back equal the writer's exactly (natural ordering), and three more steps agree with the
// 1-rank continuation to the 1-vs-N-rank tolerance of the fluid tests (1e-8 U and 1e-8 rho g H;
// measured there 1.7e-15 U).
TEST(Restart, FluidCheckpointOfOneRankContinuesOnAll) {
  const std::string d = scratch("fluid-layout");
  auto fcase = [&](const std::string& ranks) {
    return pxtest::load_file(
        "cases/verification/distributor-column.toml",
        {"parallel.ranks=" + ranks, "run.steps=6", "output.directory=\"" + d + "\""});
  };
  const auto c1 = fcase("[1, 1, 1]"), cn = fcase(fmt::format("[1, 1, {}]", world_size()));
  const double cut = px::dem::ghost_cutoff(c1);
  std::unique_ptr<px::grid::Decomposition> dser;
  std::unique_ptr<px::fluid::Solver> ser;
  if (world_rank() == 0) {
    dser = std::make_unique<px::grid::Decomposition>(PETSC_COMM_SELF, c1.domain, c1.ranks, cut);
    ser = std::make_unique<px::fluid::Solver>(PETSC_COMM_SELF, c1, *dser);
    ser->initialize();
    for (int n = 0; n < 3; ++n) ser->step(c1.run.dt);
    px::io::write_checkpoint(PETSC_COMM_SELF, c1, *dser, 3, ser->time(), nullptr, ser.get());
  }
  MPI_Barrier(MPI_COMM_WORLD);
  px::grid::Decomposition dpar(MPI_COMM_WORLD, cn.domain, cn.ranks, cut);
  px::fluid::Solver par(MPI_COMM_WORLD, cn, dpar);
  par.restore(
      *px::io::open_restart(MPI_COMM_WORLD, cn, px::io::checkpoint_path(d + "/checkpoints", 3)));
  auto fields = [](px::fluid::Solver& s) {
    std::vector<std::vector<double>> f{pxtest::gather_natural(s.grid().cell_dm(), s.pressure())};
    for (int c = 0; c < 3; ++c)
      f.push_back(pxtest::gather_natural(s.grid().face_dm(c), s.velocity(c)));
    f.push_back(pxtest::gather_natural(s.grid().cell_dm(), s.voidage()));
    return f;
  };
  // gather_natural is collective on the solver's communicator: WORLD first, then rank 0 alone
  const auto read_back = fields(par);
  double exact_mismatch = 0;
  if (world_rank() == 0) {
    const auto ref = fields(*ser);
    for (std::size_t f = 0; f < ref.size(); ++f) exact_mismatch += ref[f] != read_back[f];
  }
  for (int n = 0; n < 3; ++n) par.step(cn.run.dt);
  const auto after = fields(par);
  double du = 0, dp = 0;
  if (world_rank() == 0) {
    for (int n = 0; n < 3; ++n) ser->step(c1.run.dt);
    const auto ref = fields(*ser);
    for (std::size_t f = 0; f < 4; ++f)
      for (std::size_t q = 0; q < ref[f].size(); ++q)
        (f == 0 ? dp : du) = std::max(f == 0 ? dp : du, std::abs(ref[f][q] - after[f][q]));
  }
  MPI_Bcast(&exact_mismatch, 1, MPI_DOUBLE, 0, MPI_COMM_WORLD);
  MPI_Bcast(&du, 1, MPI_DOUBLE, 0, MPI_COMM_WORLD);
  MPI_Bcast(&dp, 1, MPI_DOUBLE, 0, MPI_COMM_WORLD);
  EXPECT_EQ(exact_mismatch, 0) << "fields read on N ranks differ from the 1-rank writer's";
  PRINT0("fluid restart 1 -> %d ranks: after 3 more steps |du| = %.2e U, |dp| = %.2e rho g H\n",
         world_size(), du / 0.01, dp / (1000 * 9.81 * 0.04));
  EXPECT_LT(du / 0.01, 1e-8);
  EXPECT_LT(dp / (1000 * 9.81 * 0.04), 1e-8);
}

// The run driver continues its files after a restart: a binary bed run 2T steps straight, and T
// steps + checkpoint + restart + T steps into the same folder, write byte-identical
// diagnostics.csv and profiles.csv (rows at the same absolute steps, none doubled or lost).
TEST(Restart, DiagnosticsAndProfilesContinueAcrossARestart) {
  const int T = 300;
  const std::string d = scratch("files");
  auto binary = [&](const std::string& out) {
    std::string text = gas_case("velocity-verlet", out, "diagnostics_every = 50");
    // a second, smaller type placed in the upper half: profiles.csv is written for >= 2 types
    const auto at = text.find("[contact.particle]");
    text.insert(at, "[[particles]]\nname = \"b\"\ndensity = 2500.0\ndiameter = 0.8e-3\n");
    text += "[[placement]]\nmethod = \"lattice\"\ntype = \"b\"\ncount = 400\nspacing = 1.2\n"
            "region_lo = [0.0, 0.0, 0.012]\nregion_hi = [0.02, 0.01, 0.02]\n";
    text.replace(text.find("count = 1900"), 12, "type = \"a\"\ncount = 900");
    return load(text, {"placement.0.region_hi=[0.02, 0.01, 0.012]"});
  };
  const auto ca = binary(d + "/straight"), cb = binary(d + "/restarted");
  for (const auto& dir : {d + "/straight", d + "/restarted"})
    if (world_rank() == 0) fs::create_directories(dir);
  MPI_Barrier(MPI_COMM_WORLD);
  { // the production loop (run::Driver): straight to 2T; to T, a checkpoint, on to 2T
    px::run::Driver a(MPI_COMM_WORLD, ca, true);
    a.start();
    a.run({}, 2 * T);
  }
  std::string file_t;
  {
    px::run::Driver b(MPI_COMM_WORLD, cb, true);
    b.start();
    b.run({}, T);
    file_t = checkpoint(MPI_COMM_WORLD, cb, *b.engine());
  }
  {
    px::run::Driver r(MPI_COMM_WORLD, cb, true);
    r.start(file_t);
    r.run({}, 2 * T);
  }
  if (world_rank() == 0) {
    auto slurp = [](const std::string& f) {
      std::ifstream in(f);
      return std::string(std::istreambuf_iterator<char>(in), {});
    };
    for (const char* f : {"diagnostics.csv", "profiles.csv"}) {
      const std::string a = slurp(d + "/straight/" + f), b = slurp(d + "/restarted/" + f);
      EXPECT_FALSE(a.empty()) << f;
      EXPECT_EQ(a, b) << f << " differs after the restart";
    }
  }
}

namespace {
/// Particles on a lattice in the lower half of a 2 cm column with an open top, all rising at
/// 0.93 m/s without gravity (no contacts: each moves dt v per step); `policy` is the
/// [domain] line for top_exit ("" for the default).
std::string rising_case(int count, const std::string& policy, const std::string& dir) {
  return fmt::format(R"(
[run]
dt = 1e-5
steps = 3000
gravity = [0.0, 0.0, 0.0]
[domain]
size = [0.01, 0.01, 0.02]
top_wall = false
{}
[parallel]
ranks = [1, 1, 0]
[[particles]]
name = "a"
density = 2500.0
diameter = 1.0e-3
[contact.particle]
kn = 100.0
restitution = 0.9
friction = 0.3
[[placement]]
method = "lattice"
count = {}
spacing = 1.2
region_hi = [0.01, 0.01, 0.01]
velocity = [0.0, 0.0, 0.93]
[output]
directory = "{}"
)",
                     policy, count, dir);
}
} // namespace

// Outlet policy domain.top_exit = "remove" (issue 4, item 4): particles rising rigidly through
// an open top are removed on the step their centre passes z = Lz, counted, and the particle
// mass balance closes exactly; the counters survive a checkpoint. The column is cut in z on 2
// and 3 ranks, so the particles migrate up to the top rank before they leave.
TEST(OpenTop, RemovedParticlesAreCountedAndTheMassBalanceCloses) {
  const std::string d = scratch("open-top");
  // rising_case()'s speed, step and height; (Lz - z0) / (v dt) is never within 0.01 of an
  // integer for the lattice's z0 (round-off safe)
  const double v = 0.93, dt = 1e-5, Lz = 0.02;
  const auto c = load(rising_case(200, "top_exit = \"remove\"", d));
  px::dem::Engine e(MPI_COMM_WORLD, c, true);
  e.setup();
  std::vector<double> z0; // every rank's initial heights, for the expected counts
  for (std::size_t i = 0; i < e.particles().n_owned; ++i) z0.push_back(e.particles().x[i][2]);
  auto expected_exits = [&](int n) {
    long mine = 0, all = 0;
    for (double z : z0) mine += z + n * v * dt > Lz;
    MPI_Allreduce(&mine, &all, 1, MPI_LONG, MPI_SUM, MPI_COMM_WORLD);
    return all;
  };
  auto mass_in_column = [](const px::dem::Engine& x) {
    double m = 0, g = 0;
    for (std::size_t i = 0; i < x.particles().n_owned; ++i) m += x.particles().mass[i];
    MPI_Allreduce(&m, &g, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
    return g;
  };
  const double m0 = mass_in_column(e);
  ASSERT_EQ(e.global_count(), 200);
  std::string file;
  for (int n = 1; n <= 2200; ++n) {
    e.step();
    if (n % 100 == 0 || n == 1699 || n == 1700) {
      EXPECT_EQ(e.exited_count(), expected_exits(n)) << "step " << n;
      EXPECT_EQ(e.global_count() + e.exited_count(), 200) << "step " << n;
      // exact in exact arithmetic; the sums of 200 equal masses differ by round-off only
      EXPECT_NEAR(mass_in_column(e) + e.exited_mass(), m0, 1e-12 * m0) << "step " << n;
    }
    if (n == 1800) file = checkpoint(MPI_COMM_WORLD, c, e);
  }
  EXPECT_GT(expected_exits(1800), 0);
  EXPECT_LT(expected_exits(1800), 200); // the checkpoint has particles on both sides of it
  EXPECT_EQ(e.global_count(), 0);       // everyone has left by step 2200
  // the counters come back with the checkpoint, and the continuation removes the rest
  px::dem::Engine r(MPI_COMM_WORLD, c, true);
  r.restore(*px::io::open_restart(MPI_COMM_WORLD, c, file));
  EXPECT_EQ(r.exited_count(), expected_exits(1800));
  EXPECT_NEAR(mass_in_column(r) + r.exited_mass(), m0, 1e-12 * m0);
  for (int n = 1801; n <= 2200; ++n) r.step();
  EXPECT_EQ(r.exited_count(), 200);
  EXPECT_NEAR(r.exited_mass(), m0, 1e-12 * m0);
  const long by1700 = expected_exits(1700), by1800 = expected_exits(1800); // collective
  PRINT0("open top: %ld of 200 removed by step 1700, %ld by 1800 (checkpoint), 200 by 2200\n",
         by1700, by1800);
}

// The open top without removal stops the run and names the remedy.
TEST(OpenTop, StopPolicyNamesTheParticleAndTheRemedy) {
  const auto c = load(rising_case(10, "", scratch("open-top-stop")));
  px::dem::Engine e(MPI_COMM_WORLD, c, true);
  e.setup();
  try {
    for (int n = 0; n < 3000; ++n) e.step();
    ADD_FAILURE() << "no particle left the column";
  } catch (const px::RuntimeFailure& f) {
    const std::string m = f.what();
    EXPECT_NE(m.find("left the column"), std::string::npos) << m;
    EXPECT_NE(m.find("top_exit = \"remove\""), std::string::npos) << m;
  }
}
