// Bubbles found in the voidage during the run (issue 19, item 2; io/bubbles.hpp): the labelling
// against masks whose components are known by construction (boxes: cell counts, centroids and
// extents exact), face connectivity, periodic wrapping, the freeboard and noise rules, the
// tracker through a rise and a split; and the run's bubbles.csv at 1 and 2 ranks against a
// prescribed voidage of boxes (exact volumes) and a travelling wave (rise velocity = its speed).
#include "../support.hpp"
#include "../test_util.hpp"
#include "px/core/error.hpp"
#include "px/io/bubbles.hpp"
#include "px/run/driver.hpp"

#include <cmath>
#include <fmt/format.h>
#include <fstream>
#include <gtest/gtest.h>
#include <numbers>
#include <sstream>

using px::Vec3;
using px::io::Components;
using px::io::find_bubbles;

namespace {
/// An nx x ny x nz mask with boxes [lo, hi) of cell indices set.
struct Mask {
  std::array<int, 3> n;
  std::vector<char> m;
  explicit Mask(std::array<int, 3> n_) : n(n_), m(std::size_t(n_[0]) * n_[1] * n_[2], 0) {}
  Mask& box(std::array<int, 3> lo, std::array<int, 3> hi) {
    for (int k = lo[2]; k < hi[2]; ++k)
      for (int j = lo[1]; j < hi[1]; ++j)
        for (int i = lo[0]; i < hi[0]; ++i)
          m[std::size_t(i) + std::size_t(n[0]) * (j + std::size_t(n[1]) * k)] = 1;
    return *this;
  }
};
const Vec3 kH(1e-3, 2e-3, 3e-3);
} // namespace

// Boxes of cells: a 3 x 4 x 5 box is one bubble of 60 cells, its centroid the box centre and its
// extents the box's, all exact (sums of a few cell centres); a box touching the top layer is the
// freeboard; a single cell is below min_cells = 2; two boxes meeting only along an edge are two
// bubbles (face connectivity), two sharing a face are one.
TEST(BubbleLabels, BoxesGiveExactCountsCentroidsAndExtents) {
  Mask a({12, 10, 20});
  a.box({1, 2, 3}, {4, 6, 8});   // 60 cells
  a.box({6, 0, 17}, {8, 2, 20}); // touches k = 19: freeboard
  a.box({10, 8, 1}, {11, 9, 2}); // one cell: noise
  a.box({6, 5, 2}, {8, 7, 4});   // 8 cells ...
  a.box({8, 7, 4}, {10, 9, 6});  // ... and 8 more touching it along an edge only
  const Components c = find_bubbles(a.m, a.n, kH, {false, false, false}, 2, false);
  ASSERT_EQ(c.bubbles.size(), 3u);
  // natural order of the first cells found: the 8-cell box (k = 2), the 60-cell one (k = 3),
  // the box along its edge (k = 4)
  const auto& b = c.bubbles[1];
  EXPECT_EQ(b.cells, 60);
  EXPECT_DOUBLE_EQ(b.size, 60 * kH[0] * kH[1] * kH[2]);
  EXPECT_DOUBLE_EQ(b.d_eq, std::cbrt(6 * b.size / std::numbers::pi));
  EXPECT_NEAR(b.centre[0], 2.5 * kH[0], 1e-15);
  EXPECT_NEAR(b.centre[1], 4.0 * kH[1], 1e-15);
  EXPECT_NEAR(b.centre[2], 5.5 * kH[2], 1e-15);
  EXPECT_NEAR(b.width, 3 * kH[0], 1e-15);
  EXPECT_NEAR(b.height, 5 * kH[2], 1e-15);
  EXPECT_EQ(c.bubbles[0].cells, 8);
  EXPECT_EQ(c.bubbles[2].cells, 8);
  // sharing a face: one bubble of 16
  Mask f({12, 10, 20});
  f.box({6, 5, 2}, {8, 7, 4}).box({8, 5, 2}, {10, 7, 4});
  const Components g = find_bubbles(f.m, f.n, kH, {false, false, false}, 2, false);
  ASSERT_EQ(g.bubbles.size(), 1u);
  EXPECT_EQ(g.bubbles[0].cells, 16);
  EXPECT_NEAR(g.bubbles[0].width, 4 * kH[0], 1e-15);
  // labels: the kept cells carry their bubble's index, the dropped ones -1
  EXPECT_EQ(c.label[std::size_t(1 + 12 * (2 + 10 * 3))], 1);
  EXPECT_EQ(c.label[std::size_t(10 + 12 * (8 + 10 * 1))], -1);
}

// Along a periodic x a box over the seam (i = 10, 11 and 0, 1) is one bubble of width 4 h with its
// centroid on the seam (x = 0 = L); without the wrap it is two.
TEST(BubbleLabels, PeriodicAxesWrap) {
  Mask a({12, 4, 10});
  a.box({10, 0, 2}, {12, 2, 4}).box({0, 0, 2}, {2, 2, 4});
  const Components w = find_bubbles(a.m, a.n, kH, {true, false, false}, 2, false);
  ASSERT_EQ(w.bubbles.size(), 1u);
  EXPECT_EQ(w.bubbles[0].cells, 16);
  EXPECT_NEAR(w.bubbles[0].width, 4 * kH[0], 1e-15);
  const double L = 12 * kH[0], x = w.bubbles[0].centre[0];
  EXPECT_LT(std::min(x, L - x), 1e-15) << x;
  EXPECT_EQ(find_bubbles(a.m, a.n, kH, {false, false, false}, 2, false).bubbles.size(), 2u);
}

// The tracker: a box that moves up one cell per sample keeps its track and rises at h / dt; when it
// splits into a larger and a smaller part, the larger keeps the track and the smaller starts one.
TEST(BubbleLabels, TrackerFollowsARiseAndASplit) {
  px::io::BubbleTracker tr;
  const double dt = 0.01;
  std::string id;
  for (int s = 0; s < 4; ++s) {
    Mask a({8, 8, 20});
    a.box({2, 2, 2 + s}, {5, 5, 6 + s});
    Components c = find_bubbles(a.m, a.n, kH, {false, false, false}, 2, false);
    tr.track(c, 10 * s, s * dt);
    ASSERT_EQ(c.bubbles.size(), 1u);
    if (s == 0) {
      id = c.bubbles[0].track;
      EXPECT_EQ(id, "0-0");
      EXPECT_FALSE(c.bubbles[0].tracked);
    } else {
      EXPECT_EQ(c.bubbles[0].track, id);
      EXPECT_NEAR(c.bubbles[0].rise, kH[2] / dt, 1e-12);
    }
  }
  Mask b({8, 8, 20}); // the box at s = 3 (k = 5..8) split: k = 5..6 (18 cells) and 8 (9 cells)
  b.box({2, 2, 5}, {5, 5, 7}).box({2, 2, 8}, {5, 5, 9});
  Components c = find_bubbles(b.m, b.n, kH, {false, false, false}, 2, false);
  tr.track(c, 40, 4 * dt);
  ASSERT_EQ(c.bubbles.size(), 2u);
  EXPECT_EQ(c.bubbles[0].cells, 18);
  EXPECT_EQ(c.bubbles[0].track, id);
  EXPECT_EQ(c.bubbles[1].track, "40-1");
  EXPECT_FALSE(c.bubbles[1].tracked);
}

namespace {
/// The rows of a CSV file (header dropped), as strings.
std::vector<std::vector<std::string>> rows_of(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::vector<std::vector<std::string>> out;
  std::getline(in, line);
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    out.push_back(f);
  }
  return out;
}

std::string fluid_case(const std::string& dir, const std::string& voidage, double dt, int steps,
                       const std::string& cells, const std::string& size, const std::string& ranks,
                       const std::string& bubbles) {
  return fmt::format(R"(
[run]
dt = {}
steps = {}
[domain]
size = {}
cells = {}
[fluid]
density = 1000.0
viscosity = 1.0e-3
[fluid.boundary]
bottom = "no-slip"
outlet_pressure = 0.0
[fluid.voidage]
{}
[parallel]
ranks = {}
[output]
directory = "{}"
checkpoint_at_end = false
[output.bubbles]
every = 1
{}
)",
                     dt, steps, size, cells, voidage, ranks, dir, bubbles);
}
} // namespace

// A fluid run with prescribed voidage (0.5) and boxes of 0.95 on a 10 x 6 x 20 grid of 2 mm cells,
// at 1 and 2 ranks (split along x: box A straddles the rank boundary): box A covers 3 x 3 x 4 cell
// centres, a 3-D bubble of 36 cells (2.88e-7 m^3) away from the walls, unseen in the wall layer;
// box D (3 x 2 x 2 cells against y = 0) is a bubble in 3-D (12 cells) and in the wall layer
// (3 x 2 cells, 2.4e-5 m^2); a box in the top layer is the freeboard and a lone cell is noise.
// The depth mean over y of box D's columns is (2 * 0.95 + 4 * 0.5) / 6 = 0.65 < 0.8: nothing in
// "depth-average". All counts and sizes are exact (cell counts times cell sizes).
TEST(Bubbles, RunFindsThePrescribedBoxes) {
  const std::string dir = pxtest::scratch_dir("bubbles-boxes");
  const std::string voidage = R"(value = 0.5
[[fluid.voidage.regions]]
lo = [0.006, 0.002, 0.01]
hi = [0.012, 0.008, 0.018]
value = 0.95
[[fluid.voidage.regions]]
lo = [0.012, 0.0, 0.004]
hi = [0.018, 0.004, 0.008]
value = 0.95
[[fluid.voidage.regions]]
lo = [0.0, 0.0, 0.036]
hi = [0.02, 0.012, 0.04]
value = 0.95
[[fluid.voidage.regions]]
lo = [0.016, 0.008, 0.03]
hi = [0.018, 0.01, 0.032]
value = 0.95)";
  for (const char* view : {"wall-layer", "depth-average"}) {
    const auto c = pxtest::load(fluid_case(dir + "/" + view, voidage, 0.01, 2, "[10, 6, 20]",
                                           "[0.02, 0.012, 0.04]", "[0, 1, 1]",
                                           fmt::format("view = \"{}\"", view)));
    px::run::Driver drv(MPI_COMM_WORLD, c, true);
    drv.start();
    drv.run();
    if (pxtest::world_rank() != 0) continue;
    const auto rows = rows_of(dir + "/" + view + "/bubbles.csv");
    int n3 = 0, n2 = 0;
    for (const auto& r : rows) {
      ASSERT_EQ(r.size(), 13u);
      if (r[0] != "2") continue; // the last sample
      const double size = std::stod(r[5]);
      if (r[2] == "3d") {
        ++n3;
        const bool a = r[4] == "36";
        EXPECT_TRUE(a || r[4] == "12") << r[4];
        EXPECT_NEAR(size, (a ? 36 : 12) * 8e-9, 1e-6 * size);
        EXPECT_EQ(r[12], "0"); // a still bubble: tracked, rise 0
      } else {
        ++n2;
        EXPECT_EQ(r[4], "6");
        EXPECT_NEAR(size, 2.4e-5, 1e-6 * size);
        EXPECT_NEAR(std::stod(r[6]), std::sqrt(4 * 2.4e-5 / std::numbers::pi), 1e-5);
      }
    }
    EXPECT_EQ(n3, 2) << view;
    EXPECT_EQ(n2, std::string(view) == "wall-layer" ? 1 : 0) << view;
  }
}

// A travelling voidage wave eps = 0.6 + 0.3 sin(2 pi (z - c t) / lambda) (lambda = 0.1 m, c = 4
// mm/s) on 1 mm cells: one band with eps > 0.8, 26.8 mm thick, that rises at c. Over 200 samples
// of 0.05 s it keeps one track, in 3-D and in the wall layer, and its centroid (within half a cell
// of the crest at both ends, the cells being a symmetric band about it) rises at c to within
// h / T = 1e-4 m/s (2.5 %).
TEST(Bubbles, TravellingWaveRisesAtItsSpeed) {
  const std::string dir = pxtest::scratch_dir("bubbles-wave");
  const auto c = pxtest::load(fluid_case(
      dir, "value = 0.6\n[fluid.voidage.wave]\namplitude = 0.3\nwavelength = 0.1\nspeed = 0.004",
      0.05, 200, "[2, 2, 100]", "[0.002, 0.002, 0.1]", "[1, 1, 0]", ""));
  px::run::Driver drv(MPI_COMM_WORLD, c, true);
  drv.start();
  drv.run();
  if (pxtest::world_rank() != 0) return;
  for (const char* view : {"3d", "2d"}) {
    std::string track;
    double z0 = 0, z1 = 0, t1 = 0;
    for (const auto& r : rows_of(dir + "/bubbles.csv")) {
      if (r[2] != view) continue;
      if (track.empty()) track = r[3], z0 = std::stod(r[9]);
      EXPECT_EQ(r[3], track) << "sample " << r[0];
      z1 = std::stod(r[9]), t1 = std::stod(r[1]);
    }
    const double rise = (z1 - z0) / t1;
    std::printf("  wave, %s: centroid %.4f -> %.4f m in %.2f s: %.6f m/s (speed 0.004)\n", view, z0,
                z1, t1, rise);
    EXPECT_NEAR(rise, 0.004, 1e-3 / t1) << view;
  }
}

// Bad [output.bubbles] input is refused before any step, naming the key.
TEST(Bubbles, BadInputNamesTheKey) {
  auto refused = [](const std::string& text, const std::string& key) {
    try {
      pxtest::load(text);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const px::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  };
  refused(pxtest::base_case_text() + "[output.bubbles]\nevery = 1\n", "bubbles"); // no fluid
  const auto fluid = [](const std::string& b) {
    return fluid_case("/tmp/unused", "value = 0.5", 0.01, 1, "[10, 6, 20]", "[0.02, 0.012, 0.04]",
                      "[0, 0, 0]", b);
  };
  refused(fluid("threshold = 1.0"), "threshold");
  refused(fluid("slice_layer = 6"), "slice_layer");
  refused(fluid("view = \"depth-average\"\nslice_layer = 2"), "slice_layer");
  refused(fluid("view = \"front\""), "view");
  std::string no_every = fluid("");
  no_every.replace(no_every.find("every = 1"), 9, "");
  refused(no_every, "every");
}
