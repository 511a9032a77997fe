// Placement: lattice fills and reading/tiling a LAMMPS data file.
#include "../support.hpp"
#include "px/core/error.hpp"
#include "px/dem/placement.hpp"

#include <cmath>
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
