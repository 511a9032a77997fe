// Two-way coupled CFD-DEM (issue 4, deliverables 3 and 4), at any rank count: a neutrally
// buoyant sphere at 1e5 Pa stays put; the total momentum of fluid plus particles in a closed
// laterally periodic box changes only by gravity; stiff drag (particle relaxation time dt/100)
// relaxes exactly, without overshoot, to the terminal velocity a small dt gives; a gas-solid
// suspension with dt_f beta / (eps rho_f) >> 1 stays stable and conserves momentum; a packed bed
// clips cells at the voidage floor and a stricter abort threshold stops the run with a message;
// an inlet step to zero lets a fluidized bed settle.
#include "../support.hpp"
#include "../test_util.hpp"

#include "px/config/case.hpp"
#include "px/core/error.hpp"
#include "px/coupling/coupled.hpp"
#include "px/coupling/drag.hpp"
#include "px/fluid/access.hpp"
#include "px/run/driver.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <numbers>
#include <tuple>

// The solver object writes no files; the cases name a folder anyway (output.directory).
#define PX_TEST_OUTPUT "/tmp/px-coupled-tests"

namespace {
/// A coupled case run by the production loop (run::Driver), its files in a folder of its own
/// per rank count and test (the 1- and 2-rank runs of a test may run at the same time), without
/// a final checkpoint.
struct Loop {
  px::config::Case c;
  px::run::Driver drv;
  static px::config::Case own_folder(px::config::Case c) {
    static int runs = 0;
    c.output.directory =
        fmt::format("{}/coupled-tests/np{}/{}-{}", PX_BINARY_DIR, pxtest::world_size(),
                    ::testing::UnitTest::GetInstance()->current_test_info()->name(), runs++);
    c.output.checkpoint_at_end = false;
    return c;
  }
  explicit Loop(const px::config::Case& text_case)
      : c(own_folder(text_case)), drv(MPI_COMM_WORLD, c, true) {
    drv.start();
  }
  px::coupling::CoupledSolver& cs() { return *drv.coupled(); }
  /// Steps to `last`; body(step) after every fluid step (or every step with every_step).
  template <class F> void run(std::int64_t last, F&& body, bool every_step = false) {
    drv.run(
        [&](const px::run::StepEvent& e) {
          if (every_step || e.fluid_step) body(e.step);
          return true;
        },
        last);
  }
  void run(std::int64_t last) { drv.run({}, last); }
};
} // namespace

using px::Vec3;
using px::coupling::CoupledSolver;
using pxtest::state_of;

namespace {
constexpr double kPi = std::numbers::pi;
/// Terminal velocity of the law at voidage eps: beta(v) v = eps (rho_p - rho_f) V g is the
/// model-A balance in a bed; for one sphere in fluid at rest it is (rho_p - rho_f) V g with the
/// slip v (bisection).
double terminal(px::config::DragLaw law, double d, double rho_p, double rho_f, double mu,
                double eps, double g) {
  const double V = kPi / 6 * d * d * d, w = (rho_p - rho_f) * V * g;
  double lo = 0, hi = 10;
  for (int it = 0; it < 200; ++it) {
    const double v = 0.5 * (lo + hi);
    (px::coupling::beta(law, {eps, v, d, rho_f, mu}) * v > w ? hi : lo) = v;
  }
  return 0.5 * (lo + hi);
}

/// Total particle momentum and mass (collective).
struct Totals {
  Vec3 momentum{0, 0, 0};
  double mass = 0, volume = 0;
};
Totals particle_totals(const px::dem::Engine& e) {
  const auto& p = e.particles();
  double loc[5] = {0, 0, 0, 0, 0}, g[5];
  for (std::size_t i = 0; i < p.n_owned; ++i) {
    for (int k = 0; k < 3; ++k) loc[k] += p.mass[i] * p.v[i][k];
    loc[3] += p.mass[i];
    loc[4] += 4.0 / 3.0 * kPi * std::pow(p.radius[i], 3);
  }
  MPI_Allreduce(loc, g, 5, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  return {Vec3(g[0], g[1], g[2]), g[3], g[4]};
}

std::string single_sphere(double rho_p, double x, double y, double z, const std::string& fluid,
                          const std::string& extra) {
  return fmt::format(R"(
[run]
dt = 1.0e-4
steps = 1000
allow_unsafe_dt = true
[domain]
size = [0.05, 0.05, 0.1]
cells = [4, 4, 8]
[parallel]
ranks = [0, 1, 1]
[[particles]]
name = "s"
density = {}
diameter = 2.5e-3
[contact.particle]
kn = 100.0
restitution = 0.9
friction = 0.3
[[placement]]
method = "lattice"
count = 1
region_lo = [{}, {}, {}]
region_hi = [{}, {}, {}]
spacing = 1.0
{}
[output]
directory = "{}"
{}
)",
                     rho_p, x - 1.25e-3, y - 1.25e-3, z - 1.25e-3, x + 1.25e-3, y + 1.25e-3,
                     z + 1.25e-3, fluid, PX_TEST_OUTPUT "/coupled", extra);
}

const char* kWater = R"(
[fluid]
density = 1000.0
viscosity = 1.0e-3
[fluid.boundary]
bottom = "no-slip"
outlet_pressure = 1.0e5
)";
} // namespace

// Model A with the full pressure (hydrostatic part included): -V grad P must cancel m g to
// round-off of the 1e5 Pa datum. The sphere sits on the x = L/2 face, where the rank boundary
// (2 ranks) and a fluid/voidage cell face lie, and between cell centres along y and z.
TEST(Coupled, NeutrallyBuoyantSphereStaysPut) {
  for (const char* method : {"cube", "centre"}) {
    const auto c = px::config::load_case_text(
        single_sphere(1000.0, 0.025, 0.0137, 0.0561, kWater,
                      fmt::format("[coupling]\nvoidage_method = \"{}\"\n", method)),
        "neutral.toml");
    Loop loop(c);
    CoupledSolver& cs = loop.cs();
    const auto s0 = state_of(cs.engine(), 0, MPI_COMM_WORLD);
    ASSERT_TRUE(s0.found);
    loop.run(1000);
    const auto s1 = state_of(cs.engine(), 0, MPI_COMM_WORLD);
    const double d = 2.5e-3, dx = (s1.x - s0.x).norm();
    PRINT0("  %s: |dx| after 1000 steps = %.3e d, |v| = %.3e m/s\n", method, dx / d, s1.v.norm());
    // Round-off: grad P ~ rho g = 9810 Pa/m from differences of ~1e5 Pa values (1e-16 relative
    // each) gives |a| ~ 1e-11 m/s^2 and |dx| ~ a t^2 / 2 ~ 1e-13 m over 0.1 s: 1e-9 d is the
    // issue's bound, four orders above.
    EXPECT_LT(dx, 1e-9 * d) << method;
  }
}

// coupling.mode = "one-way" (issue 16, item 4): the fluid does not see the particle, so the
// water stays at rest (to round-off) and a settling sphere reaches the terminal speed of its
// law at eps = 1, beta(v) v = (rho_p - rho_f) V g, wherever it sits in the cells (no
// self-induced slip). Schiller-Naumann, 2.5 mm, 1300 kg/m^3 in water (Re ~ 300), 0.5 s of
// settling, many relaxation times. Measured 3.9e-7 at 1 and 2 ranks; tolerance 1e-4, far below
// the two-way self-induced slip this mode is free of (percents on such grids, issue 16 item 1).
TEST(Coupled, OneWaySettlingReachesTheLawsTerminalSpeed) {
  const double d = 2.5e-3, rho_p = 1300.0, rho_f = 1000.0, mu = 1e-3, g = 9.81;
  const double vt = terminal(px::config::DragLaw::SchillerNaumann, d, rho_p, rho_f, mu, 1.0, g);
  // both force_update modes: "fluid-step" keeps k and k u of the last fluid step over its 10
  // particle steps, and at the terminal state they are the terminal ones, so it must reach the
  // same speed
  for (const char* update : {"substep", "fluid-step"})
    for (double x : {0.025, 0.0311}) { // on a cell face (and the rank boundary), and inside a cell
      std::string text = single_sphere(rho_p, x, 0.0137, 0.09, kWater,
                                       fmt::format("[coupling]\nmode = \"one-way\"\ndrag = "
                                                   "\"schiller-naumann\"\ndtratio = 10\n"
                                                   "force_update = \"{}\"\n",
                                                   update));
      text.replace(text.find("steps = 1000"), 12, "steps = 5000");
      const auto c = px::config::load_case_text(text, "oneway.toml");
      Loop loop(c);
      CoupledSolver& cs = loop.cs();
      loop.run(5000);
      const auto s1 = state_of(cs.engine(), 0, MPI_COMM_WORLD);
      double umax = 0;
      for (int k = 0; k < 3; ++k) {
        PetscReal m = 0;
        VecNorm(cs.fluid().velocity(k), NORM_INFINITY, &m);
        umax = std::max(umax, double(m));
      }
      PRINT0("  one-way, %s, at x = %.4f: v_z = %.6f m/s, law's terminal %.6f m/s (error %.2e), "
             "fluid |u|max %.2e m/s\n",
             update, x, s1.v[2], -vt, std::abs(-s1.v[2] - vt) / vt, umax);
      EXPECT_NEAR(-s1.v[2], vt, 1e-4 * vt) << x << " " << update;
      EXPECT_LT(umax, 1e-8);
    }
}

// coupling.wall_hindrance = "richardson-zaki" (issue 16, item 3): in a walled column of
// hydraulic diameter D a single sphere must settle at Richardson & Zaki's (1954)
// u_i = u_t 10^(-d/D), u_t the law's terminal speed (this file's own bisection). One-way, so the
// fluid stays at rest and the speed is the law's exactly (3.9e-7 above): tolerance 1e-4 as
// there. The same sphere as above (Re_t ~ 300, Schiller-Naumann, between the Stokes and Newton
// limits of the factor, 10^(d/D) and 10^(2d/D)), and Di Felice at Re_t ~ 1 in a 50x more viscous
// fluid; d/D = 0.05 in the 0.05 m square column.
TEST(Coupled, WallHindranceGivesRichardsonZakisWallTerm) {
  const double d = 2.5e-3, rho_p = 1300.0, rho_f = 1000.0, g = 9.81, D = 0.05;
  const double ui_over_ut = std::pow(10.0, -d / D);
  for (const auto& [law, name, mu] :
       {std::tuple{px::config::DragLaw::SchillerNaumann, "schiller-naumann", 1e-3},
        std::tuple{px::config::DragLaw::DiFelice, "di-felice", 5e-2}}) {
    const double ui = ui_over_ut * terminal(law, d, rho_p, rho_f, mu, 1.0, g);
    const std::string fluid =
        fmt::format("[fluid]\ndensity = 1000.0\nviscosity = {}\n[fluid.boundary]\nbottom = "
                    "\"no-slip\"\noutlet_pressure = 1.0e5\n",
                    mu);
    std::string text =
        single_sphere(rho_p, 0.0311, 0.0137, 0.09, fluid,
                      fmt::format("[coupling]\nmode = \"one-way\"\ndrag = \"{}\"\n"
                                  "dtratio = 10\nwall_hindrance = \"richardson-zaki\"\n",
                                  name));
    text.replace(text.find("steps = 1000"), 12, "steps = 5000");
    const auto c = px::config::load_case_text(text, "wall-hindrance.toml");
    Loop loop(c);
    loop.run(5000);
    const auto s1 = state_of(loop.cs().engine(), 0, MPI_COMM_WORLD);
    PRINT0("  wall hindrance, %s: v_z = %.6f m/s, RZ u_i = %.6f m/s (error %.2e)\n", name, s1.v[2],
           -ui, std::abs(-s1.v[2] - ui) / ui);
    EXPECT_NEAR(-s1.v[2], ui, 1e-4 * ui) << name;
  }
}

// [magnetic.chain_drag] (issue 18, item 5): a susceptible sphere in a uniform field has its drag
// times psi = clamp(1 - a S^b, psi_min, 1), S = chi_eff^2 B^2 / (mu0 (rho_p - rho_f) g d), so it
// settles at the law's terminal speed under the weight / psi (beta(v) v psi = w), written out
// here from physics.md §3.3.3, not from the code's kernel. One-way, so the speed is the law's
// exactly (3.9e-7 above): tolerance 1e-4. Three fields: S = 0.5 (psi = 0.636); the same S
// reached with twice the field and a timeline field_factor of 0.5 (the factor must reach the
// drag); and S = 20, where 1 - a S^b < 0 and the clamp holds (min_factor = 0.4 given). Uniform
// fields exert no force, so only the drag changes. The column is 0.4 m tall: the clamped sphere
// falls 0.2 m in 1 s (measured error 1e-5 after 0.5 s at psi = 0.636, 2.4e-4 at 0.4).
TEST(Coupled, ChainDragReductionScalesTheDragOfSusceptibleSpheres) {
  const double d = 2.5e-3, rho_p = 1300.0, rho_f = 1000.0, mu = 1e-3, g = 9.81, chi = 0.3;
  const double chi_eff = chi / (1 + chi / 3), mu0 = 1.25663706212e-6;
  const double b_half = std::sqrt(0.5 * mu0 * (rho_p - rho_f) * g * d) / chi_eff; // S = 0.5
  const double b_clamp = std::sqrt(20.0 * mu0 * (rho_p - rho_f) * g * d) / chi_eff;
  const std::string ramp = "[[timeline]]\nparameter = \"field_factor\"\ntype = \"constant\"\n"
                           "start = 0.0\nend = 1.0\nparameters = [0.5]\n";
  for (const auto& [B, timeline, S, lo] :
       {std::tuple{b_half, std::string(), 0.5, 0.2}, std::tuple{2 * b_half, ramp, 0.5, 0.2},
        std::tuple{b_clamp, std::string(), 20.0, 0.4}}) {
    const double psi = std::clamp(1.0 - 0.56 * std::pow(S, 0.62), lo, 1.0);
    const double vt = terminal(px::config::DragLaw::SchillerNaumann, d, rho_p, rho_f, mu, 1.0,
                               g / psi); // beta(v) v = w / psi
    std::string text = single_sphere(
        rho_p, 0.0311, 0.0137, 0.39, kWater,
        fmt::format("[coupling]\nmode = \"one-way\"\ndrag = \"schiller-naumann\"\ndtratio = "
                    "10\n[magnetic]\n[magnetic.chain_drag]\nmin_factor = {}\n"
                    "[[magnetic.source]]\nkind = \"uniform\"\nB = [0.0, 0.0, {:.17g}]\n{}",
                    lo, B, timeline));
    text.replace(text.find("steps = 1000"), 12, "steps = 10000");
    text.replace(text.find("diameter = 2.5e-3"), 17, "diameter = 2.5e-3\nsusceptibility = 0.3");
    text.replace(text.find("size = [0.05, 0.05, 0.1]"), 24, "size = [0.05, 0.05, 0.4]");
    text.replace(text.find("cells = [4, 4, 8]"), 17, "cells = [4, 4, 32]");
    const auto c = px::config::load_case_text(text, "chain-drag.toml");
    Loop loop(c);
    loop.run(10000);
    const auto s1 = state_of(loop.cs().engine(), 0, MPI_COMM_WORLD);
    PRINT0("  chain drag, B = %.4g T%s: S = %.3g, psi = %.4f: v_z = %.6f m/s, expected %.6f m/s "
           "(error %.2e)\n",
           B, timeline.empty() ? "" : " x 0.5", S, psi, s1.v[2], -vt, std::abs(-s1.v[2] - vt) / vt);
    EXPECT_NEAR(-s1.v[2], vt, 1e-4 * vt) << B;
  }
}

// A still column with the usual 1e5 Pa outlet datum and one filtered sphere (the case that
// stopped at its first fluid step: the flow is so weak that the pressure correction that would
// remove SIMPLE's last mass residual is below one ulp of the 1e5 Pa pressure, and the residual
// stalled at 5.7e-6 against the 1e-6 tolerance). SIMPLE now also accepts a mass residual below
// the pressure's round-off floor (fluid::Solver::mass_round_off), and the datum must not change
// the physics: the sphere's velocity after 60 steps (6 fluid steps) with a datum of 1e5 Pa
// and of 0 agree to 1e-6 relative (the two runs differ by the round-off of p only).
TEST(Coupled, StillColumnConvergesAtThePressuresRoundOff) {
  const char* sphere = "cases/verification/settling-sphere.toml";
  std::array<double, 2> vz{};
  for (int k = 0; k < 2; ++k) {
    const auto c = pxtest::load_file(sphere, {"coupling.filter_width=0.015", "run.steps=60",
                                              k == 0 ? "fluid.boundary.outlet_pressure=1e5"
                                                     : "fluid.boundary.outlet_pressure=0"});
    Loop loop(c);
    loop.run(60); // threw "SIMPLE did not converge" at step 1 with the 1e5 Pa datum
    vz[std::size_t(k)] = state_of(loop.cs().engine(), 0, MPI_COMM_WORLD).v[2];
  }
  PRINT0("  still column, 60 steps: v_z %.9e m/s (1e5 Pa datum), %.9e m/s (0), relative %.1e\n",
         vz[0], vz[1], std::abs(vz[0] - vz[1]) / std::abs(vz[1]));
  EXPECT_LT(vz[1], 0.0); // settling
  EXPECT_NEAR(vz[0], vz[1], 1e-6 * std::abs(vz[1]));
}

namespace {
/// One 0.5 mm sphere of 1300 kg/m^3 settling in water (Di Felice, Re_t = 10.5) from rest in a
/// 24 d wide column, periodic in x and y, 40 d tall (no-slip floor, outlet on top), cells of
/// h_over_d diameters; it starts at the centre of a cell plus `offset` cell edges along x and
/// y. jobs/self_slip.py writes the same column (--height 40 --end-time 0.2).
std::string settling_column(double h_over_d, double offset, const std::string& coupling) {
  const double d = 0.5e-3, h = h_over_d * d;
  const int n = int(std::lround(24 * d / h)), nz = std::max(8, int(std::lround(20 * d / h)) * 2);
  const double x = (n / 2 + 0.5 + offset) * h, z = 0.8 * nz * h;
  return fmt::format(R"(
[run]
dt = 2e-5
steps = 10008
allow_unsafe_dt = true
gravity = [0.0, 0.0, -9.81]
[domain]
size = [{0}, {0}, {1}]
cells = [{2}, {2}, {3}]
periodic = [true, true]
top_wall = true
[[particles]]
name = "sphere"
density = 1300.0
diameter = {4}
[contact.particle]
kn = 20.0
restitution = 0.9
friction = 0.3
[[placement]]
method = "lattice"
count = 1
region_lo = [{5}, {5}, {6}]
region_hi = [{7}, {7}, {8}]
spacing = 1.0
[fluid]
density = 1000.0
viscosity = 1e-3
[fluid.boundary]
bottom = "no-slip"
top = "outlet"
outlet_pressure = 0.0
[fluid.simple]
algorithm = "simplec"
mass_tolerance = 1e-5
[coupling]
drag = "di-felice"
dtratio = 24
{9}
)",
                     n * h, nz * h, n, nz, d, x - d / 2, z - d / 2, x + d / 2, z + d / 2, coupling);
}
} // namespace

// Self-induced slip (issue 16, item 1): with the exchange fields filtered over sigma = 6 d and
// the drag on the undisturbed slip, the sphere's terminal speed is its law's (eps = 1) within
// the issue's 0.5 % on cells of 2 and 6 d, at a cell centre and on a cell edge (x and y both on
// faces). The speed is the mean over the last quarter of 0.2 s (20 particle relaxation times;
// the wake is steady after ~sigma / u_t = 0.14 s). Measured -0.23 % (2 d) and -0.17/-0.21 %
// (6 d, centre/edge; -0.23 % on the edge with sampling = "cell"); most of it is the 24 d
// periodic box's blockage: at 48 d the 6 d errors
// are -0.07/-0.14 % (docs/verification.md). Without the filter the same sphere falls 1.3 %
// too fast on 6 d cells at a centre (16 % on 1.5 d cells): the check below that the
// unfiltered run misses the target keeps this test able to fail.
TEST(Coupled, FilteredSettlingSphereIsIndependentOfTheCells) {
  const double vt =
      terminal(px::config::DragLaw::DiFelice, 0.5e-3, 1300.0, 1000.0, 1e-3, 1.0, 9.81);
  struct Run {
    double h_over_d, offset;
    const char* coupling;
    bool within;
  };
  for (const Run& r :
       {Run{6, 0.0, "filter_width = 3e-3", true}, Run{6, 0.5, "filter_width = 3e-3", true},
        Run{2, 0.0, "filter_width = 3e-3", true},
        Run{6, 0.5, "filter_width = 3e-3\nsampling = \"cell\"", true}, Run{6, 0.0, "", false}}) {
    const auto c =
        px::config::load_case_text(settling_column(r.h_over_d, r.offset, r.coupling), "s.toml");
    Loop loop(c);
    double sum = 0;
    long n = 0;
    loop.run(c.run.steps, [&](std::int64_t k) {
      const auto s = state_of(loop.cs().engine(), 0, MPI_COMM_WORLD);
      if (k * c.run.dt >= 0.75 * 0.2) sum += -s.v[2], ++n;
    });
    const double err = sum / n / vt - 1;
    std::string label = *r.coupling ? r.coupling : "no filter";
    std::replace(label.begin(), label.end(), '\n', ',');
    PRINT0("  h = %g d, offset %g, %s: v = %.6f m/s, law %.6f m/s, error %+.3f %%\n", r.h_over_d,
           r.offset, label.c_str(), sum / n, vt, 100 * err);
    if (r.within)
      EXPECT_LT(std::abs(err), 5e-3) << r.h_over_d << " " << r.offset;
    else
      EXPECT_GT(std::abs(err), 5e-3) << "the unfiltered run should miss the target";
  }
}

namespace {
/// A fixed bed (issue 16, item 2; jobs/packed_bed.py): 1024 touching spheres of 2.5 mm on a
/// simple cubic lattice (eps = 1 - pi/6) on the floor of a 4 x 4 x 16 column of 2 d cells, the
/// bed the lowest 8 layers (8 spheres per cell), water at U from the inlet, Ergun's law.
std::string packed_bed(double U, bool walled, const std::string& sampling) {
  return fmt::format(R"(
[run]
dt = 3.6e-5
end_time = 0.2
gravity = [0.0, 0.0, -9.81]
[domain]
size = [0.02, 0.02, 0.08]
cells = [4, 4, 16]
periodic = [{0}, {0}]
top_wall = true
[[particles]]
name = "p"
density = 1300.0
diameter = 2.5e-3
[contact.particle]
kn = 100.0
restitution = 0.5
friction = 0.3
[contact.wall]
kn = 100.0
restitution = 0.5
friction = 0.3
[[placement]]
method = "lattice"
count = 1024
region_lo = [0.0, 0.0, 0.0]
region_hi = [0.02, 0.02, 0.04]
spacing = 1.0
[fluid]
density = 1000.0
viscosity = 1e-3
[fluid.inlet]
velocity = {1}
[fluid.boundary]
outlet_pressure = 0.0
[fluid.simple]
algorithm = "simplec"
[coupling]
drag = "ergun-wen-yu"
dtratio = 10
sampling = "{2}"
)",
                     walled ? "false" : "true", U, sampling);
}
} // namespace

// Ergun's fixed-bed pressure drop over the simulated voidage (issue 16, item 2), laterally
// periodic and walled, at 0.3 U_mf (Re_p = 10.6, a third of the drop inertial). With the
// default trilinear sampling the bed's top particles see the clear fluid's voidage and velocity
// mixed into theirs (a particle 1/4 cell above its cell's centre reads eps = 0.61 where its
// cell has 0.48, so Ergun's (1 - eps)^2 / eps^3 is 3.7 x smaller) and the bed carries 4.6 %
// (periodic) and 4.3 % (walled) too little (this run: -4.69 %). coupling.sampling = "cell" gives
// each particle the voidage of its deposit cells and the superficial velocity (continuous at the
// bed's edge) over it: measured -1.09 % and -0.78 % here (-0.99 % and -0.69 % over 0.3 s in
// jobs/packed_bed.py; -0.80 % in creeping flow, -1.23 % at 0.9 U_mf: all of it at the bed's top
// cell, the same Pa for a bed twice as deep, docs/verification.md), against the issue's 3 %. The
// pressure drop is the inlet pressure less the outlet's and the water's weight, mean over the last
// half of the 0.2 s run (steady after 0.05 s).
TEST(Coupled, PackedBedMatchesErgunOverTheSimulatedVoidage) {
  const double d = 2.5e-3, mu = 1e-3, rho = 1000, eps0 = 1 - kPi / 6;
  const auto ergun = [&](double e, double U) {
    return 150 * mu * (1 - e) * (1 - e) * U / (e * e * e * d * d) +
           1.75 * rho * (1 - e) * U * U / (e * e * e * d);
  };
  // Ergun's U_mf at the lattice voidage: the gradient carries the buoyant weight
  double lo = 0, hi = 1;
  for (int it = 0; it < 100; ++it) {
    const double m = 0.5 * (lo + hi);
    (ergun(eps0, m) > (1 - eps0) * 300.0 * 9.81 ? hi : lo) = m;
  }
  const double U = 0.3 * 0.5 * (lo + hi);
  struct Run {
    bool walled;
    const char* sampling;
    bool within;
  };
  for (const Run& r :
       {Run{false, "cell", true}, Run{true, "cell", true}, Run{false, "trilinear", false}}) {
    const auto c = px::config::load_case_text(packed_bed(U, r.walled, r.sampling), "bed.toml");
    Loop loop(c);
    CoupledSolver& cs = loop.cs();
    double sum = 0;
    long n = 0;
    const std::int64_t steps = c.run.steps;
    loop.run(steps, [&](std::int64_t k) {
      const double dp = cs.inlet_pressure() - 0.0 - rho * 9.81 * 0.08;
      if (2 * k >= steps) sum += dp, ++n;
    });
    double ref = 0;
    for (double e : cs.layer_voidage())
      if (e < 0.8) ref += 0.005 * ergun(e, U);
    const double err = sum / n / ref - 1;
    PRINT0("  %s, sampling %s: dp = %.4f Pa, Ergun over the profile %.4f Pa, error %+.2f %%\n",
           r.walled ? "walled" : "periodic", r.sampling, sum / n, ref, 100 * err);
    if (r.within)
      EXPECT_LT(std::abs(err), 0.03);
    else
      EXPECT_GT(std::abs(err), 0.03) << "the trilinear shortfall should show";
  }
}

// Closed box, periodic in x and y, free-slip bottom and top, gravity with an x component, a
// cloud of particles moving through still fluid. Along x the only external force is gravity on
// fluid and particles (free-slip walls carry no shear, wall contacts are frictionless, the
// periodic pressure has no mean gradient), so P_x(t) = P_x(0) + g_x (M_f + M_p) t, with
// M_f = rho_f (V_box - V_solid) and P_x read from the fields (face velocities, particle
// velocities). Along y the momentum is conserved.
TEST(Coupled, ClosedPeriodicBoxMomentumChangesOnlyByGravity) {
  const std::string text = fmt::format(R"(
[run]
dt = 5.0e-6
steps = 400
gravity = [2.0, 0.0, -9.81]
[domain]
size = [0.012, 0.008, 0.012]
cells = [6, 4, 6]
periodic = [true, true]
[parallel]
ranks = [0, 1, 1]
[[particles]]
name = "a"
density = 2500.0
diameter = 1.0e-3
[contact.particle]
kn = 2000.0
restitution = 0.8
friction = 0.3
[contact.wall]
friction = 0.0
[[placement]]
method = "lattice"
count = 300
region_lo = [0.0, 0.0, 0.002]
region_hi = [0.012, 0.008, 0.011]
spacing = 1.3
jitter = 0.5
velocity_jitter = 0.02
[fluid]
density = 1000.0
viscosity = 1.0e-3
[fluid.boundary]
bottom = "free-slip"
top = "free-slip"
[coupling]
dtratio = 5
[output]
directory = "{}"
)",
                                       PX_TEST_OUTPUT "/coupled-box");
  // and with the exchange fields filtered (issue 16, item 1): the filter conserves and is its
  // own transpose, so the same bound holds (measured 1.5e-5 and 1.7e-5: the smoother voidage
  // shrinks the momentum-form residual)
  for (const std::vector<std::string>& filter :
       {std::vector<std::string>{}, std::vector<std::string>{"coupling.filter_width=2.5e-3"}}) {
    SCOPED_TRACE(filter.empty() ? "no filter" : filter[0]);
    const auto c = px::config::load_case_text(text, "box.toml", filter);
    Loop loop(c);
    CoupledSolver& cs = loop.cs();
    const Totals t0 = particle_totals(cs.engine());
    const double Mf = 1000.0 * (0.012 * 0.008 * 0.012 - t0.volume);
    const Vec3 P0 = t0.momentum + cs.fluid_momentum();
    double worst[2] = {0, 0}, scale = 0;
    loop.run(400, [&](std::int64_t k) {
      const Totals t = particle_totals(cs.engine());
      const Vec3 P = t.momentum + cs.fluid_momentum();
      const double time = k * c.run.dt;
      const double expect_x = P0[0] + 2.0 * (Mf + t.mass) * time;
      worst[0] = std::max(worst[0], std::abs(P[0] - expect_x));
      worst[1] = std::max(worst[1], std::abs(P[1] - P0[1]));
      scale = std::max(scale, std::abs(t.momentum[0]) + std::abs(t.momentum[1]));
    });
    const Totals t = particle_totals(cs.engine());
    PRINT0("  particle momentum %.4e %.4e kg m/s; largest |P - expected|: x %.3e, y %.3e "
           "kg m/s (%.2e, %.2e of the particle momentum)\n",
           t.momentum[0], t.momentum[1], worst[0], worst[1], worst[0] / scale, worst[1] / scale);
    // The exchange is action = reaction by construction: the fluid gets -J, the implicit part
    // -B (u^{n+1} - u^n) goes back to the particles with the deposit's weights, and the pressure
    // force -V grad P is gathered with the voidage weights, the transpose of the solid fraction
    // the fluid's eps grad P leaves out. What remains (measured 2.8e-4 and 6.9e-4 of the
    // particle momentum, the same with SIMPLE and KSP tolerances of 1e-12) is the fluid's own
    // momentum form, rho eps^n (u^{n+1} - u^n) / dt with the voidage changing between steps.
    // 2e-3 bounds it; without the pressure-force transpose the error was 4e-3 (x), with a
    // one-sided exchange it is O(1).
    EXPECT_LT(worst[0], 2e-3 * scale);
    EXPECT_LT(worst[1], 2e-3 * scale);
  }
}

// A fully periodic suspension (issue 16, item 8; cases/verification/periodic-suspension.toml):
// with the mean pressure gradient carrying the mixture's weight, no external force acts on the
// mixture, so its momentum stays 0 up to the fluid's momentum form rho eps^n (u^{n+1} - u^n)
// with the voidage changing between steps (ClosedPeriodicBoxMomentumChangesOnlyByGravity: 7e-4
// of the particle momentum over 400 steps); over these 2.8e4 steps it wanders between 2e-4 and
// 8e-3 (measured at eight times; no drift), tolerance 1.5e-2. The particles settle
// through the fluid at the slip where the law balances eps (rho_p - rho_f) V g (model A). The
// slip <v_p> - <u_f> (mass-weighted particle velocity; fluid momentum over fluid mass) over the
// last 40 % of 1 s (tau_p = 0.45 s in Stokes flow; the slip is steady after 0.3 s) is asserted
// within 3.5 % of the law's: the issue's 0.01 in voidage at the Di Felice exponent n = 2.5-3.7
// and eps = 0.70 is 3.5-5 % in slip. The self-induced slip of item 1 (the particles see their
// own wake in 2 d cells) is part of what is measured.
TEST(Coupled, PeriodicSuspensionSlipMatchesTheLawsEquilibrium) {
  auto c = px::config::load_case(std::string(PX_SOURCE_DIR) +
                                 "/cases/verification/periodic-suspension.toml");
  Loop loop(c);
  CoupledSolver& cs = loop.cs();
  const Totals t0 = particle_totals(cs.engine());
  const Vec3& L = c.domain.size;
  const double V = L[0] * L[1] * L[2], eps = 1 - t0.volume / V;
  const double Mf = c.fluid.density * (V - t0.volume);
  const std::int64_t steps = c.run.steps;
  double slip = 0, worst = 0, scale = 0;
  long n = 0;
  loop.run(steps, [&](std::int64_t k) {
    const Totals t = particle_totals(cs.engine());
    const Vec3 Pf = cs.fluid_momentum();
    worst = std::max(worst, (t.momentum + Pf).norm());
    scale = std::max(scale, t.momentum.norm());

    if (k > 0.6 * steps) slip += t.momentum[2] / t.mass - Pf[2] / Mf, ++n;
  });
  slip /= double(n);
  const double d = 2.5e-3;
  const double law = terminal(c.coupling.drag.law, d, 1300.0, 1000.0, 1e-3, eps, eps * 9.81);
  PRINT0("  periodic suspension eps %.4f: slip %.5f m/s, the law's %.5f m/s (error %+.2f %%); "
         "largest |P_mixture| %.2e of the particle momentum\n",
         eps, -slip, law, 100 * (-slip - law) / law, worst / scale);
  EXPECT_NEAR(-slip, law, 0.035 * law);
  EXPECT_LT(worst, 1.5e-2 * scale);
}

// Stiff drag: a 1 mm glass sphere in a viscous liquid (mu = 1 Pa s) has the relaxation time
// tau = rho_p d^2 / (18 mu) = 1.39e-4 s; dt = 100 tau. Exact relaxation reaches the terminal
// velocity in one step and never overshoots; the result matches a run at dt = tau/2.
TEST(Coupled, StiffDragRelaxesWithoutOvershootAtDtHundredTau) {
  const double d = 1e-3, rho_p = 2500, mu = 1.0;
  const double tau = rho_p * d * d / (18 * mu);
  struct Run {
    std::vector<double> vz;
    double slip = 0, eps = 1;
  };
  auto run = [&](double dt, int steps) {
    const std::string fluid = R"(
[fluid]
density = 1000.0
viscosity = 1.0
[fluid.boundary]
bottom = "no-slip"
outlet_pressure = 1.0e5
)";
    std::string text = fmt::format(R"(
[run]
dt = {}
steps = {}
allow_unsafe_dt = true
[domain]
size = [0.02, 0.02, 0.04]
cells = [4, 4, 8]
[parallel]
ranks = [0, 1, 1]
[[particles]]
name = "s"
density = {}
diameter = {}
[contact.particle]
kn = 1.0e-6
restitution = 0.9
friction = 0.3
[[placement]]
method = "lattice"
count = 1
region_lo = [0.0095, 0.0095, 0.0295]
region_hi = [0.0105, 0.0105, 0.0305]
spacing = 1.0
{}
[output]
directory = "{}"
)",
                                   dt, steps, rho_p, d, fluid, PX_TEST_OUTPUT "/coupled-stiff");
    const auto c = px::config::load_case_text(text, "stiff.toml");
    Loop loop(c);
    CoupledSolver& cs = loop.cs();
    Run r;
    loop.run(
        steps, [&](std::int64_t) { r.vz.push_back(state_of(cs.engine(), 0, MPI_COMM_WORLD).v[2]); },
        true);
    // slip against the fluid the sphere sees, and the voidage there (owner rank, then a sum)
    const auto& p = cs.engine().particles();
    double loc[2] = {0, 0}, g[2];
    for (std::size_t i = 0; i < p.n_owned; ++i)
      loc[0] = (p.v[i] - cs.sampler().velocity(p.x[i])).norm(),
      loc[1] = cs.sampler().voidage(p.x[i]);
    MPI_Allreduce(loc, g, 2, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
    r.slip = g[0], r.eps = g[1];
    return r;
  };
  const double t_end = 0.2; // s: 1440 tau, the sphere falls about 0.16 mm = 0.16 d
  const Run stiff = run(100 * tau, int(std::lround(t_end / (100 * tau))));
  const Run fine = run(0.5 * tau, int(std::lround(t_end / (0.5 * tau))));
  auto peak = [](const Run& r) {
    double m = 0;
    for (double v : r.vz) m = std::max(m, -v);
    return m;
  };
  const double vt = terminal(px::config::DragLaw::DiFelice, d, rho_p, 1000, mu, stiff.eps, 9.81);
  PRINT0("  dt = 100 tau: after 1 step %.6e m/s, end %.6e, peak %.6e, slip %.6e at eps %.6f; "
         "dt = tau/2: end %.6e, peak %.6e; law's terminal slip at that eps %.6e\n",
         -stiff.vz.front(), -stiff.vz.back(), peak(stiff), stiff.slip, stiff.eps, -fine.vz.back(),
         peak(fine), vt);
  // One step of 100 tau relaxes to within e^-100 of the step's fixed point: the first step
  // already has 99 % of the final speed (the rest is the fluid the sphere entrains, which
  // builds up over the run).
  EXPECT_GT(-stiff.vz.front(), 0.99 * -stiff.vz.back());
  // No overshoot: the largest speed is no larger than the resolved run's (1e-4: the two
  // runs' fluid steps differ 200-fold, so their entrained fluid differs at that level).
  EXPECT_LT(peak(stiff), peak(fine) * (1 + 1e-4));
  // Same end state as the resolved run: 0.1 % (measured 2e-5).
  EXPECT_NEAR(stiff.vz.back(), fine.vz.back(), 1e-3 * std::abs(fine.vz.back()));
  // The slip against the fluid at the sphere is the law's terminal slip at the voidage there:
  // beta slip = (rho_p - rho_f) V g + V dP'/dz, where the dynamic pressure gradient P' in the
  // sphere's cell carries the (1 - eps) = 5.4e-4 share of its own drag: 1e-3 (measured 1.8e-4).
  // The speed itself exceeds the law's by the entrained fluid (the self-induced slip error of
  // cells of 5 d in Stokes flow, 3 %).
  EXPECT_NEAR(stiff.slip, vt, 1e-3 * vt);
}

namespace {
/// Mean particle and fluid x velocity, and the total x momentum (collective).
struct Mix {
  double vp = 0, uf = 0, momentum = 0;
};
Mix mix_x(CoupledSolver& cs, double fluid_mass) {
  const Totals t = particle_totals(cs.engine());
  const double pf = cs.fluid_momentum()[0];
  return {t.momentum[0] / t.mass, pf / fluid_mass, t.momentum[0] + pf};
}
} // namespace

// Gas-solid: 100 um glass in air at solid fraction 0.3, a fluid step of 1 ms, particles moving
// through still air. The drag per fluid volume makes dt_f B / (eps rho_f) ~ 40: an explicit
// exchange multiplies the slip by about -M_p/M_f ~ -600 per step. The scheme's 0-D factor is
// (1 - q) M_f / (M_f + q M_p) in [0, 1): the air is carried along within the first step and
// stays with the particles; momentum is conserved.
TEST(Coupled, GasSolidStiffExchangeIsStableAndConservative) {
  const std::string text = R"(
[run]
dt = 5.0e-6
steps = 4000
gravity = [0.0, 0.0, 0.0]
[domain]
size = [0.0012, 0.0012, 0.0012]
cells = [4, 4, 4]
periodic = [true, true]
[parallel]
ranks = [0, 1, 1]
[[particles]]
name = "g"
density = 2500.0
diameter = 1.0e-4
[contact.particle]
kn = 1.0
restitution = 0.8
friction = 0.3
[contact.wall]
friction = 0.0
[[placement]]
method = "lattice"
count = 1000
spacing = 1.1
jitter = 0.2
velocity = [0.05, 0.0, 0.0]
[fluid]
density = 1.2
viscosity = 1.8e-5
[fluid.boundary]
bottom = "free-slip"
top = "free-slip"
[coupling]
dtratio = 200
)";
  const auto c = px::config::load_case_text(text, "gas.toml");
  Loop loop(c);
  CoupledSolver& cs = loop.cs();
  const Totals t0 = particle_totals(cs.engine());
  const double V = std::pow(0.0012, 3), phi = t0.volume / V, eps = 1 - phi;
  const double Mf = 1.2 * (V - t0.volume);
  // stiffness of the fluid side: dt_f B / (eps rho_f) with B = phi / V_p * beta (Di Felice)
  const double d = 1e-4, vp = kPi / 6 * d * d * d;
  const double beta = px::coupling::beta(px::config::DragLaw::DiFelice, {eps, 0.5, d, 1.2, 1.8e-5});
  const double stiff = 200 * 5e-6 * (phi / vp * beta) / (eps * 1.2);
  const Mix m0 = mix_x(cs, Mf);
  double worst_slip = 0, worst = 0;
  loop.run(4000, [&](std::int64_t) {
    const Mix m = mix_x(cs, Mf);
    worst_slip = std::max(worst_slip, std::abs(m.vp - m.uf)); // mean slip after each step
    worst = std::max(worst, std::abs(m.momentum - m0.momentum));
  });
  const Mix m = mix_x(cs, Mf);
  PRINT0("  %d particles, solid fraction %.3f: dt_f B/(eps rho_f) = %.1f; mean slip %.3e at "
         "the start, at most %.3e after a fluid step; particles %.6f, air %.6f m/s; largest "
         "change of the total momentum %.3e of %.3e\n",
         int(cs.engine().global_count()), phi, stiff, std::abs(m0.vp - m0.uf), worst_slip, m.vp,
         m.uf, worst, std::abs(m0.momentum));
  EXPECT_GT(stiff, 20.0); // the case is stiff
  // Stable: after every fluid step the air's mean velocity is within 5 % of the particles'
  // (it follows the local particle velocities, which contacts spread, so the means differ;
  // measured 3.7 % at most). An explicit exchange diverges in two steps.
  EXPECT_LT(worst_slip, 0.05 * std::abs(m0.vp));
  // Conservative: the total changes by less than 2e-3 of itself. The implicit part returned
  // to the particles is 4 % of the total in the first step, so a scheme that drops it fails;
  // the residue is the fluid's momentum form (closed-box test), here 1.2e-3.
  EXPECT_LT(worst, 2e-3 * std::abs(m0.momentum));
}

// A packed lattice (solid fraction up to 0.52) against a voidage floor of 0.6: cells are
// clipped and counted and the run goes on; an abort threshold above the packed voidage stops it
// with a message that names the cell.
TEST(Coupled, VoidageFloorClipsAndAbortStops) {
  auto text = [](double floor, double abort) {
    return fmt::format(R"(
[run]
dt = 5.0e-6
steps = 20
[domain]
size = [0.006, 0.006, 0.012]
cells = [2, 2, 4]
[parallel]
ranks = [1, 1, 0]
[[particles]]
name = "p"
density = 2500.0
diameter = 1.0e-3
[contact.particle]
kn = 1000.0
restitution = 0.5
friction = 0.3
[[placement]]
method = "lattice"
count = 200
spacing = 1.0
region_hi = [0.006, 0.006, 0.006]
[fluid]
density = 1000.0
viscosity = 1.0e-3
[fluid.boundary]
bottom = "no-slip"
[coupling]
voidage_floor = {}
voidage_abort = {}
)",
                       floor, abort);
  };
  {
    const auto c = px::config::load_case_text(text(0.6, 0.05), "floor.toml");
    Loop loop(c);
    CoupledSolver& cs = loop.cs();
    loop.run(20);
    const auto& r = cs.last_exchange().voidage;
    PRINT0("  floor 0.6: %ld cells clipped, smallest voidage %.4f\n", r.clipped, r.min_eps);
    EXPECT_GT(r.clipped, 0);
    EXPECT_LT(r.min_eps, 0.6);
  }
  const auto c = px::config::load_case_text(text(0.7, 0.6), "abort.toml");
  CoupledSolver cs(MPI_COMM_WORLD, c, true);
  try {
    cs.setup();
    ADD_FAILURE() << "no abort below voidage_abort = 0.6";
  } catch (const px::RuntimeFailure& e) {
    PRINT0("  message: %s\n", e.what());
    EXPECT_NE(std::string(e.what()).find("voidage"), std::string::npos);
  }
}

// A liquid-fluidized bed whose inlet steps to zero (timeline) at t = 0.2 s: the inflow stops at
// once (the column's water decelerates in one fluid step, a pressure impulse of about
// rho L U / dt_f), the bed settles onto the bottom and nothing blows up. Expanded while
// fluidized, it ends packed and at rest with its weight on the wall: the pressure drop over
// the column returns to the hydrostatic one.
namespace {
/// 120 spheres (2.5 mm, 1300 kg/m^3) in water at 0.02 m/s, laterally periodic, 4 x 2 x 12
/// cells, dtratio 10: the fluidized bed of the inlet tests.
std::string small_bed(int steps) {
  return fmt::format(R"(
[run]
dt = 5.0e-5
steps = {}
[domain]
size = [0.02, 0.01, 0.06]
cells = [4, 2, 12]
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
count = 120
spacing = 1.1
region_hi = [0.02, 0.01, 0.03]
[fluid]
density = 1000.0
viscosity = 1.0e-3
[fluid.inlet]
velocity = 0.02
[coupling]
dtratio = 10
)",
                     steps);
}
} // namespace

// The inlet faces carry the interstitial velocity U / eps of the first cell layer from t = 0,
// not U (issue 16, item 5): checked right after set-up on every owned bottom face of a bed that
// fills the bottom cells (eps < 0.9 there, so U and U / eps differ by more than 10 %).
// Tolerance: round-off of one division.
TEST(Coupled, InletFacesCarryUOverEpsFromTheStart) {
  Loop loop(px::config::load_case_text(small_bed(10), "inlet.toml"));
  const auto& s = loop.cs().fluid();
  const auto& g = s.grid();
  px::fluid::CellView eps(g.cell_dm(), s.voidage(), true);
  px::fluid::FaceView w(g.face_dm(2), s.velocity(2), true);
  const auto& fb = g.faces(2);
  double worst = 0, eps_max = 0;
  int faces = 0;
  if (fb.lo[2] == 0)
    for (int j = fb.lo[1]; j < fb.hi[1]; ++j)
      for (int i = fb.lo[0]; i < fb.hi[0]; ++i) {
        worst = std::max(worst, std::abs(w(i, j, 0) * eps(i, j, 0) - 0.02) / 0.02);
        eps_max = std::max(eps_max, eps(i, j, 0));
        ++faces;
      }
  int all = 0;
  MPI_Allreduce(&faces, &all, 1, MPI_INT, MPI_SUM, MPI_COMM_WORLD);
  EXPECT_EQ(all, 4 * 2);
  EXPECT_LT(eps_max, 0.9);
  EXPECT_LT(worst, 1e-12);
}

TEST(Coupled, InletStepToZeroLetsTheBedSettle) {
  const std::string text = small_bed(14000) + R"(
[[timeline]]
parameter = "inlet_factor"
type = "constant"
start = 0.2
end = 1.0
parameters = [0.0]
)";
  const auto c = px::config::load_case_text(text, "step.toml");
  Loop loop(c);
  CoupledSolver& cs = loop.cs();
  const Totals t0 = particle_totals(cs.engine());
  const double A = 0.02 * 0.01;
  const double w = (1300.0 - 1000.0) * t0.volume * 9.81 / A; // buoyant weight per area [Pa]
  auto excess = [&] {
    const auto& s = cs.fluid();
    const double pb = s.layer_mean_pressure(0), p1 = s.layer_mean_pressure(1);
    return pb + 0.5 * (pb - p1) - s.outlet_pressure() - 1000.0 * 9.81 * 0.06;
  };
  double fluidized = 0, min_impulse = 0;
  loop.run(14000, [&](std::int64_t k) {
    if (k == 3800) fluidized = cs.engine().stats().top;
    if (k > 3900 && k < 4200) min_impulse = std::min(min_impulse, excess());
  });
  const auto s = cs.engine().stats();
  const double after = excess();
  PRINT0("  buoyant weight %.2f Pa; bed top %.4f m fluidized, %.4f m settled; pressure impulse "
         "at the step %.1f Pa (rho L U / dt_f = %.1f Pa); excess pressure drop at the end %.2e "
         "Pa; KE %.3e J\n",
         w, fluidized, s.top, min_impulse, 1000.0 * 0.06 * 0.02 / 5e-4, after, s.ke_trans);
  EXPECT_EQ(cs.fluid().inflow(), 0.0);
  EXPECT_GT(fluidized, 1.1 * s.top);                        // it was expanded, it is packed now
  EXPECT_LT(min_impulse, -0.5 * 1000 * 0.06 * 0.02 / 5e-4); // the water column stopped at once
  // Settled: the fluid carries no weight (5 %; measured 1e-5) and the bed is at rest.
  EXPECT_LT(std::abs(after), 0.05 * w);
  EXPECT_LT(s.ke_trans, 1e-9);
}

// A bed starting from rest at dtratio 1: the first fluid step accelerates the column's water to
// the inflow within dt_f, a real one-step pressure of about rho H U / (eps dt_f) (here 2.4e4 Pa /
// eps against 20 x the ~700 Pa of the column and the bed weight), which the coupling watchdog
// stopped as a blow-up until its limit took the fluid's acceleration into account (validation 6b
// at dtratio 1 stopped at step 1). The run must go on, and the transient must be gone within a
// few fluid steps (the drop then below 3 x the column plus the bed's buoyant weight).
TEST(Coupled, ImpulsiveStartAtAShortFluidStepIsNotABlowUp) {
  std::string text = small_bed(200);
  text.replace(text.find("dtratio = 10"), 12, "dtratio = 1");
  Loop loop(px::config::load_case_text(text, "impulsive.toml"));
  CoupledSolver& cs = loop.cs();
  const double rho = 1000.0, g = 9.81, H = 0.06, A = 0.02 * 0.01;
  const Totals t0 = particle_totals(cs.engine());
  const double column = rho * g * H + 1300.0 * t0.volume * g / A; // fluid column + bed weight
  double first = 0, last = 0;
  loop.run(200, [&](std::int64_t step) {
    const double dp = cs.inlet_pressure() - cs.fluid().layer_mean_pressure(11); // 12 layers
    if (step == 1) first = dp;
    last = dp;
  });
  PRINT0("impulsive start at dt_f = 5e-5 s: inlet - outlet %.4g Pa at the first fluid step, %.4g "
         "Pa at step 200; 20 x (column + bed weight) = %.4g Pa\n",
         first, last, 20 * column);
  EXPECT_GT(first, 20 * column) << "the case must exercise the acceleration term";
  EXPECT_LT(std::abs(last), 3 * column);
  EXPECT_EQ(cs.engine().step_index(), 200);
}
