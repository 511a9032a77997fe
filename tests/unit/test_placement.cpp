// Placement: lattice fills and reading/tiling a LAMMPS data file.
#include "../support.hpp"
#include "px/core/error.hpp"
#include "px/dem/placement.hpp"

#include <cmath>
#include <fstream>
#include <gtest/gtest.h>
#include <map>

namespace {
std::string bed_case(const std::string& extra) {
  return R"(
[run]
dt = 4e-6
steps = 1
[domain]
size = [0.008, 0.004, 0.01]
[[particles]]
name = "glass"
density = 2500.0
diameter = 1.0e-3
[contact.particle]
kn = 1000.0
restitution = 0.9
friction = 0.3
[[placement]]
method = "file"
path = "cases/tests/small-bed.data"
)" + extra;
}
} // namespace

TEST(Placement, ReadsLammpsDataAndTilesByTheFileBox) {
  const auto c = pxtest::load(bed_case("tile = [2, 2]\n"));
  px::grid::Decomposition dec(MPI_COMM_SELF, c.domain, c.ranks, 1.1e-3);
  px::dem::ParticleStore p;
  ASSERT_EQ(px::dem::place_particles(c, dec, p), 16);
  ASSERT_EQ(p.n_owned, 16u);
  // copy (tx, ty) of file particle k has id 4 (2 ty + tx) + k and is shifted by the file box
  // (4 mm, 2 mm); velocities and spins come from the Velocities section.
  std::map<std::int64_t, std::size_t> at;
  for (std::size_t i = 0; i < p.n_owned; ++i) at[p.id[i]] = i;
  const std::size_t a = at.at(3), b = at.at(4 * 3 + 3); // file particle 4, copies (0,0), (1,1)
  EXPECT_DOUBLE_EQ(p.x[a][0], 0.0035);
  EXPECT_DOUBLE_EQ(p.x[b][0], 0.0035 + 0.004);
  EXPECT_DOUBLE_EQ(p.x[b][1], 0.0015 + 0.002);
  EXPECT_DOUBLE_EQ(p.w[b][2], 5.0);
  EXPECT_DOUBLE_EQ(p.v[at.at(1)][1], 0.2);
  EXPECT_DOUBLE_EQ(p.radius[a], 0.0005);
}

TEST(Placement, FileParticleOutsideColumnIsRejected) {
  auto c = pxtest::load(bed_case("tile = [3, 1]\n"));
  px::grid::Decomposition dec(MPI_COMM_SELF, c.domain, c.ranks, 1.1e-3);
  px::dem::ParticleStore p;
  try {
    px::dem::place_particles(c, dec, p);
    ADD_FAILURE() << "no error";
  } catch (const px::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("lies outside the column"), std::string::npos) << e.what();
  }
}

TEST(Placement, LatticeFillsBottomUpInsideItsRegion) {
  const auto c = pxtest::load(pxtest::base_case_text(), {"placement.0.jitter=0.5"});
  px::grid::Decomposition dec(MPI_COMM_SELF, c.domain, c.ranks, 1.1e-3);
  px::dem::ParticleStore p;
  ASSERT_EQ(px::dem::place_particles(c, dec, p), 100);
  const double a = 1.1e-3; // spacing 1.1 d
  for (std::size_t i = 0; i < p.n_owned; ++i) {
    EXPECT_GE(p.x[i][2] - p.radius[i], 0.0);
    EXPECT_LE(p.x[i][0] + p.radius[i], 0.02);
    // jitter moves a centre by at most half the gap (a - d)/2 around its site
    const double site_z = (std::floor(p.x[i][2] / a) + 0.5) * a;
    EXPECT_LE(std::abs(p.x[i][2] - site_z), 0.5 * (a - 1e-3) + 1e-15);
  }
}

namespace {
/// The InputError message of placing the particles of `file_text` (written to a temporary file)
/// in the bed case, with `extra` placement keys.
std::string placement_error(const std::string& name, const std::string& file_text,
                            const std::string& extra, const std::string& density = "2500.0") {
  const std::string path = ::testing::TempDir() + name;
  { std::ofstream(path) << file_text; }
  std::string text = bed_case(extra);
  text.replace(text.find("cases/tests/small-bed.data"), 26, path);
  text.replace(text.find("density = 2500.0"), 16, "density = " + density);
  auto c = pxtest::load(text);
  px::grid::Decomposition dec(MPI_COMM_SELF, c.domain, c.ranks, 1.1e-3);
  px::dem::ParticleStore p;
  try {
    px::dem::place_particles(c, dec, p);
  } catch (const px::InputError& e) {
    return e.what();
  }
  return "(no error)";
}
const char* kLammpsHead = "title\n\n2 atoms\n1 atom types\n\n0 0.008 xlo xhi\n0 0.004 ylo yhi\n"
                          "0 0.01 zlo zhi\n\nAtoms # sphere\n\n";
} // namespace

// Issue 14: a CSV row with `nan` used to be dropped silently; duplicate LAMMPS ids gave the
// velocities to the wrong particle; file particles smaller or lighter than their type got the
// type's time step. Each is refused with the file and the line.
TEST(Placement, BadParticleFilesAreRefusedWithFileAndLine) {
  auto has = [](const std::string& e, const std::string& what) {
    return e.find(what) != std::string::npos;
  };
  std::string e = placement_error("nan.csv", "0.001 0.001 0.001 0.001\nnan 0.002 0.002 0.001\n",
                                  "format = \"csv\"\ntile_period = [0.008, 0.004, 0]\n");
  EXPECT_TRUE(has(e, "nan.csv:2: 'nan' is not a finite number")) << e;
  e = placement_error("inf.csv", "0.001 0.001 0.001 inf\n",
                      "format = \"csv\"\ntile_period = [0.008, 0.004, 0]\n");
  EXPECT_TRUE(has(e, "inf.csv:1: 'inf'")) << e;
  e = placement_error("dup.data",
                      std::string(kLammpsHead) +
                          "1 1 0.001 2500 0.001 0.001 0.001\n1 1 0.001 2500 0.003 0.001 0.001\n",
                      "");
  EXPECT_TRUE(has(e, "dup.data:13: atom id 1 appears twice")) << e;
  e = placement_error("small.data",
                      std::string(kLammpsHead) +
                          "1 1 0.001 2500 0.001 0.001 0.001\n2 1 0.0004 2500 0.003 0.001 0.001\n",
                      "");
  EXPECT_TRUE(has(e, "particle 2 has diameter 0.0004 m, smaller than the smallest diameter")) << e;
  e = placement_error("light.data",
                      std::string(kLammpsHead) +
                          "1 1 0.001 2500 0.001 0.001 0.001\n2 1 0.001 1000 0.003 0.001 0.001\n",
                      "");
  EXPECT_TRUE(has(e, "particle 2 has density 1000 kg/m^3, below the lowest density 2500")) << e;
  // the same file with the type's density at the file's lowest is accepted
  e = placement_error("light2.data",
                      std::string(kLammpsHead) +
                          "1 1 0.001 2500 0.001 0.001 0.001\n2 1 0.001 1000 0.003 0.001 0.001\n",
                      "", "1000.0");
  EXPECT_EQ(e, "(no error)");
}
