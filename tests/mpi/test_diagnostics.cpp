// Bed diagnostics and pressure probes (src/io/diagnostics.cpp), for any rank count: the bed
// height against an analytic stack and against a brute-force sorted percentile of the
// gathered particles (test-side only), bit-identical results on MPI_COMM_SELF and
// MPI_COMM_WORLD with particles that drifted across lateral block faces, number fractions of a
// known binary layering (also as written to profiles.csv by the run driver), probes in a linear
// pressure field, and the validation of the probe keys.
#include "../support.hpp"
#include "../test_util.hpp"

#include "px/core/error.hpp"
#include "px/dem/engine.hpp"
#include "px/fluid/solver.hpp"
#include "px/io/diagnostics.hpp"
#include "px/run/driver.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <gtest/gtest.h>
#include <map>
#include <sstream>

using px::Vec3;
using pxtest::load;
using pxtest::world_rank;
using pxtest::world_size;

namespace {

/// A fresh folder shared by all ranks, apart from a concurrent run at another rank count.
std::string shared_dir(const std::string& name) {
  return pxtest::scratch_dir("diag-" + name);
}

struct P {
  double x, y, z, r;
};

/// All particles of a serial (MPI_COMM_SELF) engine: it owns them all.
std::vector<P> all_particles(const px::dem::Engine& e) {
  const auto& p = e.particles();
  std::vector<P> v;
  for (std::size_t i = 0; i < p.n_owned; ++i)
    v.push_back({p.x[i][0], p.x[i][1], p.x[i][2], p.radius[i]});
  return v;
}

/// Brute-force reference, independent of the histograms: per column (cell index of the wrapped
/// centre), sort z + r and take the m-th smallest, m = ceil(0.95 n) (nearest rank); TOPCELL =
/// top face of the cell holding the m-th smallest centre z. Means over non-empty columns.
std::pair<double, double> reference_height(const std::vector<P>& ps, const px::config::Case& c) {
  const auto& L = c.domain.size;
  const auto& n = c.domain.cells;
  const double hx = L[0] / n[0], hy = L[1] / n[1], hz = L[2] / n[2];
  std::map<long, std::vector<double>> tops, centres;
  for (const P& q : ps) {
    double x = q.x, y = q.y;
    if (c.domain.periodic[0]) x -= L[0] * std::floor(x / L[0]);
    if (c.domain.periodic[1]) y -= L[1] * std::floor(y / L[1]);
    const long ix = std::clamp(long(std::floor(x / hx)), 0L, long(n[0] - 1));
    const long iy = std::clamp(long(std::floor(y / hy)), 0L, long(n[1] - 1));
    tops[ix + n[0] * iy].push_back(q.z + q.r);
    centres[ix + n[0] * iy].push_back(q.z);
  }
  double hs = 0, ts = 0;
  for (auto& [col, t] : tops) {
    auto& z = centres[col];
    std::sort(t.begin(), t.end());
    std::sort(z.begin(), z.end());
    const std::size_t m = (95 * t.size() + 99) / 100; // 1-based rank
    hs += t[m - 1];
    ts += (std::clamp(std::floor(z[m - 1] / hz), 0.0, double(n[2] - 1)) + 1) * hz;
  }
  return {hs / double(tops.size()), ts / double(tops.size())};
}

// A jittered lattice bed, periodic in y, split by PETSc over x and y.
std::string bed_case() {
  return R"(
[run]
dt = 4e-6
steps = 1
[domain]
size = [0.012, 0.006, 0.03]
periodic = [false, true]
cells = [6, 3, 10]
[parallel]
ranks = [0, 0, 1]
[neighbor]
skin = 1e-3 # large, so that a drift below half a skin reaches across block faces
[[particles]]
name = "glass"
density = 2500.0
diameter = 1.0e-3
[contact.particle]
kn = 1000.0
restitution = 0.9
friction = 0.3
[[placement]]
method = "lattice"
count = 700
spacing = 1.15
jitter = 0.9
region_hi = [0.012, 0.006, 0.02]
)";
}
} // namespace

// Stacks of touching spheres, one per column, of different heights: the 95th percentile of
// z + r of a stack of n spheres of diameter d on the floor is m d exactly (m = ceil(0.95 n)),
// and its TOPCELL is the cell of the m-th centre (m - 1/2) d.
TEST(BedHeight, AnalyticStacks) {
  const std::string dir = shared_dir("stacks");
  const double d = 1e-3;
  const int nx = 6, ny = 2, nz = 10;
  const double hx = 2e-3, hz = 3e-3, Lz = nz * hz;
  double exact = 0, exact_top = 0;
  std::int64_t total = 0;
  std::ostringstream csv;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int n = 7 + 2 * i + 3 * j; // 7 .. 20 spheres
      for (int k = 0; k < n; ++k)
        csv << fmt::format("{:.17g},{:.17g},{:.17g},{}\n", (i + 0.5) * hx, (j + 0.5) * hx,
                           (k + 0.5) * d, d);
      const int m = (95 * n + 99) / 100;
      exact += m * d;
      exact_top += (std::floor((m - 0.5) * d / hz) + 1) * hz;
      total += n;
    }
  exact /= nx * ny, exact_top /= nx * ny;
  if (world_rank() == 0) std::ofstream(dir + "/stacks.csv") << csv.str();
  MPI_Barrier(MPI_COMM_WORLD);
  const auto c = load(fmt::format(R"(
[run]
dt = 4e-6
steps = 1
[domain]
size = [{}, {}, {}]
cells = [{}, {}, {}]
[parallel]
ranks = [0, 0, 1]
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
path = "{}/stacks.csv"
)",
                                  nx * hx, ny * hx, Lz, nx, ny, nz, d, dir));
  for (MPI_Comm comm : {MPI_COMM_SELF, MPI_COMM_WORLD}) {
    px::dem::Engine e(comm, c, true);
    e.setup();
    px::io::BedDiagnostics bed(e.decomposition(), c);
    const auto b = bed.evaluate(e.particles());
    PRINT0("stacks (%s): L_B = %.9g m (exact %.9g), TOPCELL %.9g m (exact %.9g), bin %.3g m\n",
           comm == MPI_COMM_SELF ? "1 rank" : "all ranks", b.height, exact, b.height_topcell,
           exact_top, bed.bin_width());
    EXPECT_LE(bed.bin_width(), d / 20 * (1 + 1e-12));
    EXPECT_EQ(b.particles, total);
    EXPECT_EQ(b.columns, nx * ny);
    // Each column's estimate lies in the bin that holds its m-th value, so it is within one
    // bin width w of it; so is the mean over columns.
    EXPECT_NEAR(b.height, exact, bed.bin_width());
    // TOPCELL is a count of whole cells: exact up to the rounding of the mean (1e-12 Lz).
    EXPECT_NEAR(b.height_topcell, exact_top, 1e-12 * Lz);
    // The solid volume is a fixed-point sum (units V_max / 2^32 per particle): 1e-9 relative.
    const double V = total * std::numbers::pi * d * d * d / 6;
    EXPECT_NEAR(b.solid_volume, V, 1e-9 * V);
    EXPECT_NEAR(b.mean_voidage, 1 - b.solid_volume / (nx * hx * ny * hx * b.height), 1e-14);
  }
}

// A jittered bed with particles moved across lateral block faces (and the periodic y
// boundary) without a rebuild: the diagnostics must count them in the column of their centre.
class BedHeightGrid : public ::testing::TestWithParam<const char*> {};

TEST_P(BedHeightGrid, SortedReferenceAndIdenticalOnAnyRankCount) {
  // Rank grid: lateral blocks (strays across faces), or blocks stacked in z (the ranks of a
  // column reduce its histograms together).
  const auto c = load(bed_case(), {std::string("parallel.ranks=") + GetParam()});
  px::dem::Engine ser(MPI_COMM_SELF, c, true), par(MPI_COMM_WORLD, c, true);
  ser.setup(), par.setup();
  // Particles within 1.5 mm of an interior block face of the parallel run (x or y) are moved
  // 0.4 skin across it, as if they had drifted out of their owner's block since the last
  // rebuild (allowed: up to half a skin); some near y = 0 go 0.4 skin below it (periodic
  // image in the last column). The same moves on both engines, so the particle sets agree.
  const auto& D = par.decomposition();
  std::array<std::vector<double>, 2> faces;
  for (int a = 0; a < 2; ++a) {
    double f = 0;
    for (std::size_t q = 0; q + 1 < D.ranges()[a].size(); ++q)
      faces[a].push_back(f += double(D.ranges()[a][q]) * D.cell_size()[a]);
  }
  const double delta = 0.4 * c.skin;
  for (px::dem::Engine* e : {&ser, &par}) {
    auto& p = e->particles();
    for (std::size_t i = 0; i < p.n_owned; ++i) {
      const std::int64_t id = p.id[i];
      for (int a = 0; a < 2; ++a)
        for (double f : faces[a])
          if (std::abs(p.x[i][a] - f) < 1.5e-3 && id % 3 != 0)
            p.x[i][a] = p.x[i][a] < f ? f + delta : f - delta;
      if (p.x[i][1] < 1.5e-3 && id % 3 == 0) p.x[i][1] = -delta;
    }
  }
  px::io::BedDiagnostics bs(ser.decomposition(), c), bp(par.decomposition(), c);
  const auto s = bs.evaluate(ser.particles()), q = bp.evaluate(par.particles());
  const auto [ref, ref_top] = reference_height(all_particles(ser), c);
  PRINT0("bed on %d ranks, grid %s: L_B = %.12g m (1 rank %.12g, sorted reference %.12g), TOPCELL "
         "%.9g "
         "(ref %.9g), voidage %.9g, %lld strays, %lld columns\n",
         world_size(), GetParam(), q.height, s.height, ref, q.height_topcell, ref_top,
         q.mean_voidage, static_cast<long long>(q.strays), static_cast<long long>(q.columns));
  // Integer histograms and fixed-point sums: identical to the last bit for any rank count.
  EXPECT_EQ(q.height, s.height);
  EXPECT_EQ(q.height_topcell, s.height_topcell);
  EXPECT_EQ(q.mean_voidage, s.mean_voidage);
  EXPECT_EQ(q.solid_volume, s.solid_volume);
  EXPECT_EQ(q.columns, s.columns);
  EXPECT_EQ(q.particles, 700);
  EXPECT_EQ(s.strays, 0);
  if (std::string(GetParam()) == "[1, 1, 0]") {
    EXPECT_EQ(par.decomposition().procs()[2], world_size()); // z blocks share every column
  }
  if (par.decomposition().procs()[0] * par.decomposition().procs()[1] > 1) {
    EXPECT_GT(q.strays, 0) << "no particle crossed a block face";
  }
  // Within one bin width of the sorted percentile (see AnalyticStacks); TOPCELL is exact.
  EXPECT_NEAR(s.height, ref, bs.bin_width());
  EXPECT_NEAR(s.height_topcell, ref_top, 1e-12 * c.domain.size[2]);
  EXPECT_GT(s.height, 0.01); // a 700-particle bed: not a degenerate answer
}
INSTANTIATE_TEST_SUITE_P(RankGrids, BedHeightGrid, ::testing::Values("[0, 0, 1]", "[1, 1, 0]"));

// Binary layering with known counts per cell layer (lattice centres lie inside their region):
// layers 0-1 type a only, layer 2 a and b side by side, layer 3 b only; also via the run driver.
TEST(Profiles, KnownBinaryLayering) {
  const std::string dir = shared_dir("profiles");
  const auto c = load(fmt::format(R"(
[run]
dt = 4e-6
steps = 1
gravity = [0, 0, 0]
[domain]
size = [0.012, 0.006, 0.04]
cells = [6, 3, 8]
[parallel]
ranks = [0, 0, 1]
[[particles]]
name = "a"
density = 2500.0
diameter = 1.0e-3
[[particles]]
name = "b"
density = 2500.0
diameter = 0.8e-3
[contact.particle]
kn = 1000.0
restitution = 0.9
friction = 0.3
[[placement]]
method = "lattice"
type = "a"
count = 150
region_lo = [0, 0, 0.0002]
region_hi = [0.012, 0.006, 0.0098]
[[placement]]
method = "lattice"
type = "a"
count = 20
region_lo = [0.006, 0, 0.0102]
region_hi = [0.012, 0.006, 0.0148]
[[placement]]
method = "lattice"
type = "b"
count = 30
region_lo = [0, 0, 0.0102]
region_hi = [0.006, 0.006, 0.0148]
[[placement]]
method = "lattice"
type = "b"
count = 60
region_lo = [0, 0, 0.0152]
region_hi = [0.012, 0.006, 0.0198]
[output]
directory = "{}"
diagnostics_every = 1
)",
                                  dir));
  const std::int64_t expect[8][2] = {{-1, 0}, {-1, 0}, {20, 30}, {0, 60},
                                     {0, 0},  {0, 0},  {0, 0},   {0, 0}};
  px::run::Driver drv(MPI_COMM_WORLD, c, true);
  drv.start();
  px::dem::Engine& e = *drv.engine();
  px::io::BedDiagnostics bed(e.decomposition(), c);
  const auto lp = bed.profile(e.particles());
  ASSERT_EQ(lp.layers, 8);
  ASSERT_EQ(lp.ntypes, 2);
  EXPECT_EQ(lp.count[0] + lp.count[2], 150); // layers 0 and 1 share the 150 of type a
  for (int k = 0; k < 8; ++k) {
    if (expect[k][0] >= 0) {
      EXPECT_EQ(lp.count[2 * k], expect[k][0]) << "layer " << k;
    }
    EXPECT_EQ(lp.count[2 * k + 1], expect[k][1]) << "layer " << k;
    if (lp.total(k) > 0) // counts are integers: the fractions sum to 1 up to one rounding
      EXPECT_NEAR(lp.fraction(k, 0) + lp.fraction(k, 1), 1.0, 1e-15);
    else
      EXPECT_EQ(lp.fraction(k, 0), 0.0);
  }
  EXPECT_DOUBLE_EQ(lp.fraction(2, 0), 0.4);
  EXPECT_DOUBLE_EQ(lp.fraction(3, 1), 1.0);

  // The run driver writes the same numbers to profiles.csv (%.9g) and bed columns to
  // diagnostics.csv (one step without gravity or contact: the particles do not move).
  const auto b = bed.evaluate(e.particles());
  drv.run({}, 1);
  if (world_rank() == 0) {
    std::ifstream f(dir + "/profiles.csv");
    std::string line;
    std::getline(f, line);
    EXPECT_EQ(line, "step,time,layer,z_centre,count_total,fraction_type0,fraction_type1");
    int rows = 0;
    while (std::getline(f, line)) {
      ++rows;
      long long step, layer, n;
      double t, zc, f0, f1;
      ASSERT_EQ(std::sscanf(line.c_str(), "%lld,%lf,%lld,%lf,%lld,%lf,%lf", &step, &t, &layer, &zc,
                            &n, &f0, &f1),
                7);
      EXPECT_EQ(n, lp.total(int(layer)));
      EXPECT_NEAR(f0, lp.fraction(int(layer), 0), 1e-8); // 9 significant digits
      EXPECT_NEAR(zc, (layer + 0.5) * 0.005, 1e-12);
    }
    EXPECT_EQ(rows, 2 * 8); // steps 0 and 1
    std::ifstream g(dir + "/diagnostics.csv");
    std::getline(g, line);
    EXPECT_NE(line.find(",top_m,bed_height_m,bed_height_topcell_m,mean_voidage"),
              std::string::npos);
    std::getline(g, line);
    std::vector<double> v;
    std::stringstream ss(line);
    for (std::string cell; std::getline(ss, cell, ',');) v.push_back(std::stod(cell));
    ASSERT_EQ(v.size(), 14u);
    EXPECT_NEAR(v[10], b.height, 1e-8 * b.height);
    EXPECT_NEAR(v[11], b.height_topcell, 1e-8 * b.height_topcell);
    EXPECT_NEAR(v[12], b.mean_voidage, 1e-8);
    EXPECT_EQ(v[13], 0.0); // max_wall_overlap_ratio: nobody touches a wall here
  }
}

namespace {
// cases/tests/frames-fluid.toml: closed column at rest, P = (x - 0.02) + 10 (y - 0.01) +
// 100 (z - 0.03) at t = 0 (linear, so trilinear interpolation reproduces it exactly).
double p_exact(const Vec3& x) {
  return (x[0] - 0.02) + 10 * (x[1] - 0.01) + 100 * (x[2] - 0.03);
}
std::string frames_fluid_text() {
  std::ifstream f(std::string(PX_SOURCE_DIR) + "/cases/tests/frames-fluid.toml");
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}
} // namespace

TEST(Probes, LinearPressureFieldAndPressureDrop) {
  // Cell centres span x in [0.0025, 0.0375], y in [0.0025, 0.0175], z in [0.005, 0.055]
  // (cells 5 x 5 x 10 mm): the first four points lie inside that box, the last beyond it in x
  // (near x = 0) and y (near y = Ly).
  const std::vector<Vec3> pts = {{0.0131, 0.0077, 0.0411},
                                 {0.02, 0.01, 0.03},
                                 {0.0374, 0.0174, 0.0051},
                                 {0.0026, 0.0026, 0.0549},
                                 {0.001, 0.019, 0.0302}};
  std::string text = frames_fluid_text();
  for (std::size_t q = 0; q < pts.size(); ++q)
    text += fmt::format("\n[[output.probe]]\nname = \"p{}\"\nposition = [{}, {}, {}]\n", q,
                        pts[q][0], pts[q][1], pts[q][2]);
  const auto c = load(text);
  ASSERT_EQ(c.output.probes.size(), pts.size());
  for (MPI_Comm comm : {MPI_COMM_SELF, MPI_COMM_WORLD}) {
    px::grid::Decomposition dec(comm, c.domain, c.ranks, px::dem::ghost_cutoff(c));
    px::fluid::Solver s(comm, c, dec);
    s.initialize();
    const auto v = px::io::Probes(c).sample(s);
    ASSERT_EQ(v.size(), pts.size());
    const double scale = 3.0; // |P| <= 3.3 Pa in the column: relative 1e-10 of the range
    for (std::size_t q = 0; q + 1 < pts.size(); ++q)
      EXPECT_NEAR(v[q], p_exact(pts[q]), 1e-10 * scale) << "probe " << q;
    // Clamped near the walls: the value on the outermost cell-centre planes x = hx / 2 and
    // y = Ly - hy / 2.
    const Vec3 xc(0.0025, 0.0175, pts.back()[2]);
    EXPECT_NEAR(v.back(), p_exact(xc), 1e-10 * scale);
    // Bottom minus top layer: 100 (z_0 - z_5) = 100 (0.005 - 0.055) = -5 Pa; minus the layer
    // holding z = 0.032 (centre 0.035): -3 Pa.
    const double drop = px::io::pressure_drop(s, 0.0), drop_bed = px::io::pressure_drop(s, 0.032);
    EXPECT_NEAR(drop, -5.0, 1e-10 * scale);
    EXPECT_NEAR(drop_bed, -3.0, 1e-10 * scale);
    PRINT0("probes (%s): p0 = %.15g (exact %.15g), clamped %.15g, drop %.15g Pa\n",
           comm == MPI_COMM_SELF ? "1 rank" : "all ranks", v[0], p_exact(pts[0]), v.back(), drop);
  }
}

// The fluid run writes probes.csv: a header with the probe names, step 0 and every
// probe_every steps; at step 0 (hydrostatic start) the analytic values.
TEST(Probes, FluidRunWritesProbesCsv) {
  const std::string dir = shared_dir("probes");
  const std::string text = frames_fluid_text() +
                           "probe_every = 2\n[[output.probe]]\nname = \"low\"\nposition = [0.0131, "
                           "0.0077, 0.0111]\n[[output.probe]]\nname = \"high.1\"\nposition = "
                           "[0.0131, 0.0077, 0.0411]\n";
  const auto c = load(
      text, {"run.steps=4", "output.frames_every=0", fmt::format("output.directory=\"{}\"", dir)});
  px::run::Driver drv(MPI_COMM_WORLD, c, true);
  drv.start();
  drv.run();
  if (world_rank() != 0) return;
  std::ifstream f(dir + "/probes.csv");
  std::string line;
  std::getline(f, line);
  EXPECT_EQ(line, "step,time,low,high.1");
  std::vector<long> steps;
  while (std::getline(f, line)) {
    long st;
    double t, a, b;
    ASSERT_EQ(std::sscanf(line.c_str(), "%ld,%lf,%lf,%lf", &st, &t, &a, &b), 4);
    if (st == 0) { // 12 significant digits in the file
      EXPECT_NEAR(a, p_exact({0.0131, 0.0077, 0.0111}), 1e-11);
      EXPECT_NEAR(b, p_exact({0.0131, 0.0077, 0.0411}), 1e-11);
    }
    steps.push_back(st);
  }
  EXPECT_EQ(steps, (std::vector<long>{0, 2, 4}));
}

TEST(Probes, Validation) {
  const std::string base = frames_fluid_text();
  auto message = [](const std::string& text) -> std::string {
    try {
      load(text);
    } catch (const px::InputError& e) {
      return e.what();
    }
    return "(accepted)";
  };
  const std::string ok = base + "\n[[output.probe]]\nname = \"a\"\nposition = [0.01, 0.01, "
                                "0.01]\n";
  EXPECT_EQ(message(ok), "(accepted)");
  EXPECT_EQ(load(ok).output.probes.size(), 1u);
  EXPECT_EQ(load(ok).output.probe_every, 1);
  EXPECT_NE(message(base + "\n[[output.probe]]\nname = \"a\"\nposition = [0.01, 0.03, 0.01]\n")
                .find("outside the domain"),
            std::string::npos);
  EXPECT_NE(message(ok + "\n[[output.probe]]\nname = \"a\"\nposition = [0.02, 0.01, 0.01]\n")
                .find("unique"),
            std::string::npos);
  EXPECT_NE(message(base + "\n[[output.probe]]\nname = \"a,b\"\nposition = [0.01, 0.01, "
                           "0.01]\n")
                .find("letters, digits"),
            std::string::npos);
  EXPECT_NE(message(pxtest::base_case_text() +
                    "\n[[output.probe]]\nname = \"a\"\nposition = [0.01, 0.005, 0.01]\n")
                .find("no [fluid] section"),
            std::string::npos);
  // base ends inside [output]: the key lands there
  EXPECT_EQ(load(base + "probe_every = 5\n").output.probe_every, 5);
  EXPECT_NE(message(base + "probe_every = 0\n").find("out of range"), std::string::npos);
}
