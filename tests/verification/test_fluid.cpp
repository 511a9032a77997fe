// The fluid solver against analytic and published solutions (issue 3). Every test runs on
// MPI_COMM_WORLD, so it runs unchanged at 1 and 2 ranks; the numbers printed here are the
// ones in docs/verification.md.
#include "../fluid_util.hpp"
#include "../support.hpp"
#include "px/core/error.hpp"
#include "px/core/petsc_handle.hpp"
#include "px/fluid/coo.hpp"
#include "px/fluid/inlet.hpp"

#include <cmath>
#include <cstdio>
#include <fmt/format.h>
#include <fstream>
#include <gtest/gtest.h>
#include <numbers>
#include <sstream>
#include <stdexcept>

using px::Vec3;
using pxtest::FluidRun;
using pxtest::load;

namespace {
constexpr double kPi = std::numbers::pi;

int world_rank() {
  int r;
  MPI_Comm_rank(MPI_COMM_WORLD, &r);
  return r;
}
template <class... A> void say(fmt::format_string<A...> f, A&&... a) {
  if (world_rank() == 0) fmt::print("{}\n", fmt::format(f, std::forward<A>(a)...));
}

// ---- channel and duct flow --------------------------------------------------------------------

constexpr double kMu = 1e-3, kRho = 1000.0, kF = 1.0, kH = 0.01;

/// Flow along y (periodic) driven by a force density kF, walls at x = 0, H (and at z = 0, H for
/// the duct; free-slip z walls for the plane channel): the case files, on n cells across.
px::config::Case channel_case(int n, bool duct, double tol = 1e-10,
                              std::vector<std::string> more = {}) {
  more.push_back(fmt::format("domain.cells=[{}, 2, {}]", n, duct ? n : 1));
  more.push_back(fmt::format("fluid.simple.momentum_tolerance={}", tol));
  more.push_back(fmt::format("fluid.simple.mass_tolerance={}", tol));
  return pxtest::load_file(duct ? "cases/verification/duct-square.toml"
                                : "cases/verification/poiseuille-plane.toml",
                           more);
}

double plane_exact(const Vec3& x) {
  return kF * x[0] * (kH - x[0]) / (2 * kMu);
}

/// Square duct of side H (White, Viscous Fluid Flow, Eq. 3-48, half-widths a = b = H/2).
double duct_exact(const Vec3& x) {
  const double a = 0.5 * kH, y = x[0] - a, z = x[2] - a;
  double s = 0;
  for (int i = 1; i < 200; i += 2) {
    const double q = i * kPi / (2 * a);
    s += ((i / 2) % 2 ? -1.0 : 1.0) * (1 - std::cosh(q * z) / std::cosh(q * a)) * std::cos(q * y) /
         (i * i * i);
  }
  return 16 * a * a * kF / (kMu * kPi * kPi * kPi) * s;
}

struct OrderRow {
  int n;
  double l2, linf, seconds;
};

std::vector<OrderRow> convergence(bool duct) {
  std::vector<OrderRow> rows;
  const double umax =
      duct ? duct_exact(Vec3(0.5 * kH, 0, 0.5 * kH)) : plane_exact(Vec3(0.5 * kH, 0, 0));
  for (int n : {8, 16, 32}) {
    FluidRun r(MPI_COMM_WORLD, channel_case(n, duct));
    r.run();
    const auto e = pxtest::face_error(*r.s, 1, duct ? duct_exact : plane_exact);
    rows.push_back({n, e.l2 / umax, e.linf / umax, r.seconds});
  }
  return rows;
}

void print_order(const char* name, const std::vector<OrderRow>& rows) {
  say("{}: cells | L2 error / u_max | order | Linf / u_max | order | wall s", name);
  for (std::size_t q = 0; q < rows.size(); ++q) {
    const double o2 = q ? std::log2(rows[q - 1].l2 / rows[q].l2) : 0;
    const double oi = q ? std::log2(rows[q - 1].linf / rows[q].linf) : 0;
    say("  {:3d} | {:.3e} | {:.2f} | {:.3e} | {:.2f} | {:.3f}", rows[q].n, rows[q].l2, o2,
        rows[q].linf, oi, rows[q].seconds);
  }
}

TEST(Fluid, PlanePoiseuilleSecondOrder) {
  const auto rows = convergence(false);
  print_order("plane Poiseuille", rows);
  // The MAC scheme with the half-cell wall treatment is second order; allow 1.8 for the
  // pre-asymptotic coarse grid. The fine-grid error bound is 2x the measured 1.0e-3.
  for (std::size_t q = 1; q < rows.size(); ++q)
    EXPECT_GT(std::log2(rows[q - 1].l2 / rows[q].l2), 1.8);
  EXPECT_LT(rows.back().l2, 2e-3);
}

// A fully periodic box along y and z with walls at x = 0, H (issue 16, item 8): the flow along
// z driven by fluid.mean_pressure_gradient = -kF (instead of a force source) is the plane
// Poiseuille profile w(x) = kF x (H - x) / (2 mu); the same field as the force-driven channel
// of PlanePoiseuilleSecondOrder at 16 cells (tolerance: its measured 16-cell error, 4e-3 of
// u_max, times 1.5), and the periodic pressure P' stays uniform (its spread below 1e-9 of
// kF H: the gradient is carried by G alone). Split along z at 2 ranks ([1, 1, 0]).
TEST(Fluid, MeanPressureGradientDrivesPoiseuilleAlongPeriodicZ) {
  std::string text = R"(
[run]
dt = 1000.0
steps = 3
gravity = [0.0, 0.0, -9.81]
[domain]
size = [0.01, 0.001, 0.004]
periodic = [false, true, true]
cells = [16, 2, 4]
[parallel]
ranks = [1, 1, 0]
[fluid]
density = 1000.0
viscosity = 1.0e-3
mean_pressure_gradient = "weight"
[fluid.boundary]
x = "no-slip"
[fluid.simple]
momentum_tolerance = 1e-10
mass_tolerance = 1e-10
max_iterations = 500
algorithm = "simplec"
relax_velocity = 1.0
[fluid.momentum_solver]
rtol = 1e-8
)";
  // "weight" carries the fluid's own weight: at rest whatever g (no flow, P' uniform)
  {
    FluidRun r(MPI_COMM_WORLD, load(text));
    r.run();
    const auto e = pxtest::face_error(*r.s, 2, [](const Vec3&) { return 0.0; });
    EXPECT_LT(e.linf, 1e-12) << "the weight gradient holds the fluid at rest";
    EXPECT_NEAR(r.s->mean_pressure_gradient()[2], -1000.0 * 9.81, 1e-9);
  }
  // a gradient beyond the weight drives the flow: G = rho g - kF
  text.replace(text.find("mean_pressure_gradient = \"weight\""), 33,
               fmt::format("mean_pressure_gradient = [0, 0, {:.17g}]", -1000.0 * 9.81 - kF));
  FluidRun r(MPI_COMM_WORLD, load(text));
  r.run();
  const auto e = pxtest::face_error(*r.s, 2, plane_exact);
  const double umax = plane_exact(Vec3(0.5 * kH, 0, 0));
  say("mean pressure gradient, periodic z: L2 error / u_max {:.3e}", e.l2 / umax);
  EXPECT_LT(e.l2 / umax, 6e-3);
  EXPECT_GT(e.n, 0);
  PetscReal pmax, pmin;
  VecMax(r.s->pressure(), nullptr, &pmax);
  VecMin(r.s->pressure(), nullptr, &pmin);
  EXPECT_LT(pmax - pmin, 1e-9 * kF * kH) << "P' carries no mean gradient";
}

TEST(Fluid, RectangularDuctSecondOrder) {
  const auto rows = convergence(true);
  print_order("square duct", rows);
  for (std::size_t q = 1; q < rows.size(); ++q)
    EXPECT_GT(std::log2(rows[q - 1].l2 / rows[q].l2), 1.8);
  EXPECT_LT(rows.back().l2, 4e-3);
}

TEST(Fluid, WorkPrecisionTable) {
  // Square duct, SIMPLEC with relax_velocity 0.9, SIMPLE and momentum-KSP tolerances
  // varied together: error against the analytic solution and wall time per grid and tolerance.
  const double umax = duct_exact(Vec3(0.5 * kH, 0, 0.5 * kH));
  say("work-precision (square duct): cells | tolerance | L2 error / u_max | SIMPLE its | wall s");
  std::vector<std::vector<double>> err;
  for (int n : {8, 16, 32}) {
    err.emplace_back();
    for (double tol : {1e-3, 1e-5, 1e-7}) {
      auto c = channel_case(
          n, true, tol,
          {"fluid.simple.relax_velocity=0.9", "fluid.simple.algorithm=\"simplec\"",
           fmt::format("fluid.momentum_solver.rtol={}", tol), "run.dt=20.0", "run.steps=10"});
      FluidRun r(MPI_COMM_WORLD, c);
      r.run();
      long its = 0;
      for (const auto& rep : r.reports) its += rep.iterations;
      const double e = pxtest::face_error(*r.s, 1, duct_exact).l2 / umax;
      err.back().push_back(e);
      say("  {:3d} | {:.0e} | {:.3e} | {} | {:.3f}", n, tol, e, its, r.seconds);
    }
  }
  // At the tightest tolerance the error is the discretisation error: second order between the
  // grids (as in RectangularDuctSecondOrder), so the iteration error is no longer visible.
  EXPECT_GT(std::log2(err[1][2] / err[2][2]), 1.8);
}

// ---- fixed bed with Ergun drag ----------------------------------------------------------------

constexpr double kDp = 1e-3, kU = 2e-3, kEpsBed = 0.4;
constexpr double kBedLo = 0.02, kBedHi = 0.06; // as in ergun-fixed-bed.toml

px::config::Case ergun_case(double p_out, std::vector<std::string> more = {}) {
  more.push_back(fmt::format("fluid.boundary.outlet_pressure={:.1f}", p_out));
  more.push_back("fluid.simple.mass_tolerance=3e-8");
  return pxtest::load_file("cases/verification/ergun-fixed-bed.toml", more);
}

// The mass tolerance 3e-8: at 1e5 Pa the pressure carries 15 significant digits of which the
// bed's correction needs the last ones; the attainable normalised mass residual there is 8e-9
// (measured), at 0 Pa 2e-11.
TEST(Fluid, ErgunFixedBedPressureDropAndDatum) {
  FluidRun a(MPI_COMM_WORLD, ergun_case(0.0));
  FluidRun b(MPI_COMM_WORLD, ergun_case(1e5));
  a.run(), b.run();
  const auto& g = a.s->grid();
  // pressure difference between the cells just below and just above the bed, minus the
  // hydrostatic part over the same distance
  const int kb = int(kBedLo / g.h(2)) - 1, kt = int(kBedHi / g.h(2));
  const double dz = (kt - kb) * g.h(2);
  const double dp = a.s->layer_mean_pressure(kb) - a.s->layer_mean_pressure(kt) - kRho * 9.81 * dz;
  const double e = kEpsBed, L = kBedHi - kBedLo;
  const double ergun = L * (150 * kMu * (1 - e) * (1 - e) / (e * e * e * kDp * kDp) * kU +
                            1.75 * kRho * (1 - e) / (e * e * e * kDp) * kU * kU);
  say("Ergun bed: dp {:.6f} Pa, Ergun {:.6f} Pa, error {:.3e}; {} steps in {:.2f} s", dp, ergun,
      dp / ergun - 1, a.reports.size(), a.seconds);
  // 1 %: the issue's bound. The discrete bed is exactly 40 cells (faces on the bed ends) and the
  // face forces are cell-balance consistent, so the scheme itself adds only round-off.
  EXPECT_NEAR(dp / ergun, 1.0, 0.01);
  // datum: velocities of the two runs agree to 1e-8 of the superficial velocity
  double worst = 0;
  for (int c = 0; c < 3; ++c) {
    const auto& fb = g.faces(c);
    px::fluid::FaceView ua(g.face_dm(c), a.s->velocity(c), true),
        ub(g.face_dm(c), b.s->velocity(c), true);
    for (int k = fb.lo[2]; k < fb.hi[2]; ++k)
      for (int j = fb.lo[1]; j < fb.hi[1]; ++j)
        for (int i = fb.lo[0]; i < fb.hi[0]; ++i)
          worst = std::max(worst, std::abs(ua(i, j, k) - ub(i, j, k)));
  }
  double gw;
  MPI_Allreduce(&worst, &gw, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  say("Ergun bed: outlet pressure 0 vs 1e5 Pa: largest velocity difference {:.3e} U", gw / kU);
  EXPECT_LT(gw / kU, 1e-8);
  // steady 1-D continuity: the face velocity is U / eps_f (eps_f = 0.7 on the two bed ends)
  const double h = g.h(2);
  const auto w = pxtest::face_error(*a.s, 2, [&](const Vec3& x) {
    const double z = x[2];
    const double ef = std::abs(z - kBedLo) < 0.5 * h || std::abs(z - kBedHi) < 0.5 * h
                          ? 0.5 * (1 + kEpsBed)
                          : (z > kBedLo && z < kBedHi ? kEpsBed : 1.0);
    return kU / ef;
  });
  EXPECT_LT(w.linf / kU, 1e-9);
}

// ---- moving voidage ---------------------------------------------------------------------------

TEST(Fluid, MassConservedWithMovingVoidage) {
  // eps = 0.7 + 0.2 sin(2 pi (z - c t) / lambda) travels up through a column with an inlet:
  // d eps/dt != 0 everywhere. Continuity of the corrected field, sum over cells of
  // |rho (eps - eps0) dV/dt + net mass outflow| (L1 norm), must stay below 1e-6 of the inflow.
  FluidRun r(MPI_COMM_WORLD, pxtest::load_file("cases/verification/moving-voidage.toml"));
  r.run();
  double worst = 0;
  for (const auto& rep : r.reports) worst = std::max(worst, rep.continuity);
  say("moving voidage: worst continuity residual {:.3e} of the inflow over {} steps "
      "(SIMPLE {} its in the last step)",
      worst, r.reports.size(), r.reports.back().iterations);
  EXPECT_LT(worst, 1e-6);
}

// fluid.pressure_solver.preconditioner_steps (issue 17): the pressure preconditioner kept over
// 5 fluid steps of the moving-voidage column (the matrix changes every step) must give the same
// flow as one rebuilt every step, to what the solves' tolerances leave: continuity as above, and
// the velocity within 1e-6 of its scale, where the two runs' SIMPLE loops stop at their own
// residual tolerances. It must also have kept it: the pressure KSP needs more iterations.
TEST(Fluid, PressurePreconditionerKeptOverStepsGivesTheSameFlow) {
  const char* file = "cases/verification/moving-voidage.toml";
  FluidRun a(MPI_COMM_WORLD, pxtest::load_file(file));
  FluidRun b(MPI_COMM_WORLD,
             pxtest::load_file(file, {"fluid.pressure_solver.preconditioner_steps=5"}));
  a.run(), b.run();
  double worst = 0;
  long its_a = 0, its_b = 0;
  for (const auto& rep : b.reports) worst = std::max(worst, rep.continuity);
  for (const auto& rep : a.reports) its_a += rep.pressure_ksp_its;
  for (const auto& rep : b.reports) its_b += rep.pressure_ksp_its;
  double du = 0, scale = 0;
  for (int c = 0; c < 3; ++c) {
    PetscReal m = 0, s = 0;
    px::OwnedVec d;
    PX_CHECK_PETSC(VecDuplicate(a.s->velocity(c), d.out()));
    PX_CHECK_PETSC(VecWAXPY(d, -1.0, a.s->velocity(c), b.s->velocity(c)));
    PX_CHECK_PETSC(VecNorm(d, NORM_INFINITY, &m));
    PX_CHECK_PETSC(VecNorm(a.s->velocity(c), NORM_INFINITY, &s));
    du = std::max(du, double(m)), scale = std::max(scale, double(s));
  }
  say("pressure preconditioner over 5 steps: max |du| {:.3e} of {:.3e} m/s, continuity {:.3e}; "
      "pressure KSP its {} (every step) vs {}; {:.3f} s vs {:.3f} s",
      du, scale, worst, its_a, its_b, a.seconds, b.seconds);
  EXPECT_LT(worst, 1e-6);
  EXPECT_LT(du, 1e-6 * scale);
  EXPECT_GT(its_b, its_a) << "the preconditioner was not kept";
  try {
    pxtest::load_file(file, {"fluid.pressure_solver.preconditioner_steps=5",
                             "fluid.pressure_solver.reuse_preconditioner=false"});
    ADD_FAILURE() << "preconditioner_steps without reuse_preconditioner was accepted";
  } catch (const px::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("reuse_preconditioner"), std::string::npos) << e.what();
  }
}

// ---- lid-driven cavity at Re = 100 -----------------------------------------------------------

// Ghia, Ghia & Shin (1982), Tables I and II, Re = 100: u on the vertical centreline, v on the
// horizontal one (their y is our z).
const double kGhiaZ[] = {0.9766, 0.9688, 0.9609, 0.9531, 0.8516, 0.7344, 0.6172, 0.5000,
                         0.4531, 0.2813, 0.1719, 0.1016, 0.0703, 0.0625, 0.0547};
const double kGhiaU[] = {0.84123,  0.78871,  0.73722,  0.68717,  0.23151,
                         0.00332,  -0.13641, -0.20581, -0.21090, -0.15662,
                         -0.10150, -0.06434, -0.04775, -0.04192, -0.03717};
const double kGhiaX[] = {0.9688, 0.9609, 0.9531, 0.9453, 0.9063, 0.8594, 0.8047, 0.5000,
                         0.2344, 0.2266, 0.1563, 0.0938, 0.0781, 0.0703, 0.0625};
const double kGhiaV[] = {-0.05906, -0.07391, -0.08864, -0.10313, -0.16914,
                         -0.22445, -0.24533, 0.05454,  0.17527,  0.17507,
                         0.16077,  0.12317,  0.10890,  0.10091,  0.09233};

struct CavityResult {
  double u_err, v_err, seconds;
  long simple_its;
};

/// Largest deviation from Ghia's values on both centrelines (velocities in lid units).
CavityResult cavity(int n, const std::string& convection) {
  auto c = pxtest::load_file("cases/verification/cavity-re100.toml",
                             {fmt::format("domain.cells=[{}, 1, {}]", n, n),
                              fmt::format("fluid.convection=\"{}\"", convection)});
  FluidRun r(MPI_COMM_WORLD, c);
  r.run();
  const auto& g = r.s->grid();
  // centreline profiles: u on faces i = n/2 at the cell-centre heights, w on faces k = n/2
  std::vector<double> uz(n, 0.0), wx(n, 0.0);
  {
    px::fluid::FaceView u(g.face_dm(0), r.s->velocity(0), true);
    const auto& b = g.faces(0);
    if (n / 2 >= b.lo[0] && n / 2 < b.hi[0])
      for (int k = b.lo[2]; k < b.hi[2]; ++k) uz[k] = u(n / 2, 0, k);
  }
  {
    px::fluid::FaceView w(g.face_dm(2), r.s->velocity(2), true);
    px::fluid::CellView eps(g.cell_dm(), r.s->voidage(), true);
    const auto& b = g.faces(2);
    if (n / 2 >= b.lo[2] && n / 2 < b.hi[2])
      for (int i = b.lo[0]; i < b.hi[0]; ++i) wx[i] = w(i, 0, n / 2);
  }
  MPI_Allreduce(MPI_IN_PLACE, uz.data(), n, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  MPI_Allreduce(MPI_IN_PLACE, wx.data(), n, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  // linear interpolation between cell-centre samples; walls: 0, lid: 1
  auto interp = [&](const std::vector<double>& f, double x, double lo, double hi) {
    const double s = x * n - 0.5;
    if (s < 0) return lo + (f[0] - lo) * (x * n / 0.5);
    if (s > n - 1) return f[n - 1] + (hi - f[n - 1]) * ((s - (n - 1)) / 0.5);
    const int a = int(std::floor(s));
    const double t = s - a;
    return a + 1 < n ? f[a] * (1 - t) + f[a + 1] * t : f[a];
  };
  CavityResult res{0, 0, r.seconds, 0};
  for (std::size_t q = 0; q < std::size(kGhiaZ); ++q) {
    res.u_err = std::max(res.u_err, std::abs(interp(uz, kGhiaZ[q], 0.0, 1.0) - kGhiaU[q]));
    res.v_err = std::max(res.v_err, std::abs(interp(wx, kGhiaX[q], 0.0, 0.0) - kGhiaV[q]));
  }
  for (const auto& rep : r.reports) res.simple_its += rep.iterations;
  return res;
}

TEST(Fluid, LidDrivenCavityMatchesGhia) {
  const auto a = cavity(32, "van-leer");
  say("cavity Re 100, 32 x 32, van Leer: max |u - Ghia| {:.4f}, max |w - Ghia| {:.4f} "
      "(lid velocity 1); {} SIMPLE iterations, {:.2f} s",
      a.u_err, a.v_err, a.simple_its, a.seconds);
  // Tolerance 0.01 lid velocities, 2x the measured 0.0038 / 0.0055 (Ghia's values come from a
  // 129 x 129 grid; docs/verification.md has 64 x 64 and upwind for comparison).
  EXPECT_LT(a.u_err, 0.01);
  EXPECT_LT(a.v_err, 0.01);
}

// Longer runs for docs/verification.md (not in CI): run with
//   build/tests/px_fluid_tests --gtest_also_run_disabled_tests --gtest_filter='*CavityGrids*'
TEST(Fluid, DISABLED_LidDrivenCavityGrids) {
  for (const auto& [n, conv] :
       std::vector<std::pair<int, std::string>>{{32, "upwind"}, {64, "upwind"}, {64, "van-leer"}}) {
    const auto a = cavity(n, conv);
    say("cavity Re 100, {} x {}, {}: max |u - Ghia| {:.4f}, max |w - Ghia| {:.4f}; {} SIMPLE "
        "iterations, {:.1f} s",
        n, n, conv, a.u_err, a.v_err, a.simple_its, a.seconds);
  }
}

// ---- 1 vs N ranks ----------------------------------------------------------------------------

/// cases/verification/distributor-column.toml: walls, distributor, Ergun bed, moving voidage,
/// gravity, van Leer, tight tolerances; on the given rank grid.
px::config::Case rank_case(const std::string& ranks, std::vector<std::string> more = {}) {
  more.push_back("parallel.ranks=" + ranks);
  return pxtest::load_file("cases/verification/distributor-column.toml", more);
}

TEST(Fluid, OneVersusManyRanks) {
  int size;
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  for (const std::string& ranks :
       std::vector<std::string>{"[0, 0, 1]", fmt::format("[1, 1, {}]", size)}) {
    FluidRun par(MPI_COMM_WORLD, rank_case(ranks));
    par.run();
    std::vector<std::vector<double>> pf;
    pf.push_back(pxtest::gather_natural(par.s->grid().cell_dm(), par.s->pressure()));
    for (int c = 0; c < 3; ++c)
      pf.push_back(pxtest::gather_natural(par.s->grid().face_dm(c), par.s->velocity(c)));
    double du = 0, dp = 0;
    if (world_rank() == 0) {
      FluidRun ser(PETSC_COMM_SELF, rank_case("[1, 1, 1]"));
      ser.run();
      std::vector<std::vector<double>> sf;
      sf.push_back(pxtest::gather_natural(ser.s->grid().cell_dm(), ser.s->pressure()));
      for (int c = 0; c < 3; ++c)
        sf.push_back(pxtest::gather_natural(ser.s->grid().face_dm(c), ser.s->velocity(c)));
      for (std::size_t f = 0; f < 4; ++f) {
        ASSERT_EQ(sf[f].size(), pf[f].size());
        for (std::size_t q = 0; q < sf[f].size(); ++q)
          (f == 0 ? dp : du) = std::max(f == 0 ? dp : du, std::abs(sf[f][q] - pf[f][q]));
      }
    }
    MPI_Bcast(&du, 1, MPI_DOUBLE, 0, MPI_COMM_WORLD);
    MPI_Bcast(&dp, 1, MPI_DOUBLE, 0, MPI_COMM_WORLD);
    // velocities relative to the inlet velocity, pressure relative to rho g H (392 Pa)
    say("1 vs {} ranks, parallel.ranks = {}: largest velocity difference {:.2e} U, pressure "
        "{:.2e} rho g H",
        size, ranks, du / 0.01, dp / (1000 * 9.81 * 0.04));
    EXPECT_LT(du / 0.01, 1e-8);
    EXPECT_LT(dp / (1000 * 9.81 * 0.04), 1e-8);
  }
}

// ---- inlet ------------------------------------------------------------------------------------

TEST(Fluid, DistributorJetsAndInletFactor) {
  // 1 mm cells so that some bottom faces lie wholly inside a 3 mm hole
  FluidRun r(MPI_COMM_WORLD, rank_case("[0, 0, 1]", {"domain.cells=[20, 12, 8]"}));
  const double A = 0.02 * 0.012, U = 0.01;
  // the hole-resolved inlet carries exactly the mean superficial velocity
  EXPECT_NEAR(r.s->inflow() / (1000 * U * A), 1.0, 1e-12);
  const auto& g = r.s->grid();
  const auto holes = px::fluid::distributor_holes(r.c.fluid.inlet, 0.02, 0.012);
  ASSERT_EQ(holes.size(), 6u);
  // faces far from every hole carry nothing; faces inside a hole carry U / phi_mean
  const double phi_mean = 6 * kPi * 0.0015 * 0.0015 / A; // 0.2356; sampling error < 1 %
  double worst_out = 0, worst_in = 0, inside = 0;
  {
    px::fluid::FaceView w(g.face_dm(2), r.s->velocity(2), true);
    px::fluid::CellView eps(g.cell_dm(), r.s->voidage(), true);
    const auto& b = g.faces(2);
    if (b.lo[2] == 0)
      for (int j = b.lo[1]; j < b.hi[1]; ++j)
        for (int i = b.lo[0]; i < b.hi[0]; ++i) {
          const Vec3 x = g.centre(i, j, 0);
          double dmin = 1e9;
          for (const auto& h : holes) dmin = std::min(dmin, std::hypot(x[0] - h[0], x[1] - h[1]));
          const double half_diag = 0.5 * std::hypot(g.h(0), g.h(1));
          const double superficial = w(i, j, 0) * eps(i, j, 0); // face eps: zero gradient
          if (dmin > 0.0015 + half_diag) worst_out = std::max(worst_out, std::abs(w(i, j, 0)));
          if (dmin + half_diag < 0.0015) inside += 1;
          if (dmin + half_diag < 0.0015)
            worst_in = std::max(worst_in, std::abs(superficial / (U / phi_mean) - 1));
        }
  }
  MPI_Allreduce(MPI_IN_PLACE, &worst_out, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  MPI_Allreduce(MPI_IN_PLACE, &worst_in, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  MPI_Allreduce(MPI_IN_PLACE, &inside, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  EXPECT_GT(inside, 0);
  EXPECT_EQ(worst_out, 0.0);
  // 1 %: phi_mean is sampled on 64 x 64 points per face, the exact value is the circle area
  EXPECT_LT(worst_in, 0.01);
  say("distributor: {} faces inside holes carry U / phi_mean to {:.2e}", inside, worst_in);
  // an inlet factor (the timeline's handle) scales the inflow, and continuity follows it
  r.s->set_inlet_factor(0.5);
  EXPECT_NEAR(r.s->inflow() / (1000 * U * A), 0.5, 1e-12);
  r.run(2);
  EXPECT_LT(r.reports.back().continuity, 1e-8);
}

// The thesis' gas distributor (thesis-data.md §1.3): 52 holes of 1/64 in on a triangular array
// under the 10.16 x 2.54 cm column, as holes = [13, 4] with pattern = "triangular": 52 holes, open
// area 52 pi/4 (0.397 mm)^2 / A = 0.249 % (the thesis' 0.25 %), rows staggered by half a pitch,
// every hole clear of the walls, the x pattern symmetric about the centre.
TEST(Fluid, TriangularDistributorOfTheThesis) {
  px::config::Inlet in;
  in.kind = px::config::InletKind::Distributor;
  in.hole_diameter = 0.397e-3, in.holes = {13, 4}, in.pattern = "triangular";
  const double lx = 0.1016, ly = 0.0254, px_ = lx / 13;
  const auto h = px::fluid::distributor_holes(in, lx, ly);
  ASSERT_EQ(h.size(), 52u);
  const double open = 52 * kPi / 4 * in.hole_diameter * in.hole_diameter / (lx * ly);
  EXPECT_NEAR(open, 0.00249, 5e-6);
  double xsum = 0;
  for (std::size_t q = 0; q < h.size(); ++q) {
    const int row = int(q / 13), col = int(q % 13);
    EXPECT_NEAR(h[q][0], (col + (row % 2 ? 0.75 : 0.25)) * px_, 1e-15);
    EXPECT_NEAR(h[q][1], (row + 0.5) * ly / 4, 1e-15);
    EXPECT_GT(std::min({h[q][0], lx - h[q][0], h[q][1], ly - h[q][1]}), in.hole_diameter / 2);
    xsum += h[q][0];
  }
  EXPECT_NEAR(xsum / 52, lx / 2, 1e-15); // two row kinds mirror each other
  // refused: a hole wider than half the x pitch (staggered rows leave a quarter pitch at a wall)
  try {
    px::config::load_case_text(
        "[run]\ndt = 0.01\nsteps = 1\n[domain]\nsize = [0.02, 0.01, 0.02]\ncells = [4, 2, 4]\n"
        "[fluid]\ndensity = 1.2\nviscosity = 1.8e-5\n[fluid.boundary]\nbottom = \"inlet\"\n"
        "[fluid.inlet]\nkind = \"distributor\"\nvelocity = 0.3\nhole_diameter = 0.006\n"
        "holes = [2, 1]\npattern = \"triangular\"\n",
        "tri.toml");
    ADD_FAILURE() << "a 6 mm hole in a 10 mm staggered pitch was accepted";
  } catch (const px::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("half the x pitch"), std::string::npos) << e.what();
  }
}

// Timeline events on the Ergun case (dt = 0.05 s): the inlet factor steps to 0.5 and the outlet
// pressure to 1e5 Pa at t = 0.075 s, i.e. from the second step on (applied at the start of each
// step, at the step's new time). The inflow follows the factor exactly (a product: 1e-12), and
// the converged step keeps continuity. The pressure datum does not matter to the flow: a
// reference run without the pressure event has the same top-layer pressure less 1e5 Pa, to
// 1e-9 Pa (measured 9e-12 Pa; one ulp of 1e5 Pa is 1.5e-11 Pa). Without the field shift that
// goes with a new outlet pressure, SIMPLE diverges on this 1e5 Pa step.
TEST(Fluid, TimelineInletFactorAndOutletPressureSteps) {
  std::ifstream in(std::string(PX_SOURCE_DIR) + "/cases/verification/ergun-fixed-bed.toml");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string factor = R"(
[[timeline]]
parameter = "inlet_factor"
type = "constant"
start = 0.075
end = 10.0
parameters = [0.5]
)";
  const std::string pressure = R"(
[[timeline]]
parameter = "outlet_pressure"
type = "constant"
start = 0.075
end = 10.0
parameters = [1e5]
)";
  // the mass tolerance of the Ergun datum test: attainable at 1e5 Pa (see there)
  const std::vector<std::string> tol{"fluid.simple.mass_tolerance=3e-8"};
  FluidRun a(MPI_COMM_WORLD, load(ss.str() + factor + pressure, tol));
  FluidRun b(MPI_COMM_WORLD, load(ss.str() + factor, tol));
  const double base = 1000.0 * 2e-3 * 0.004 * 0.004; // rho U A [kg/s]
  EXPECT_NEAR(a.s->inflow() / base, 1.0, 1e-12);     // t = 0: before the events
  a.run(1), b.run(1);
  EXPECT_NEAR(a.s->inflow() / base, 1.0, 1e-12); // t = 0.05
  EXPECT_EQ(a.s->outlet_pressure(), 0.0);
  a.run(1), b.run(1);
  EXPECT_NEAR(a.s->inflow() / base, 0.5, 1e-12); // t = 0.1
  EXPECT_EQ(a.s->inlet_factor(), 0.5);
  EXPECT_EQ(a.s->outlet_pressure(), 1e5);
  EXPECT_EQ(b.s->outlet_pressure(), 0.0);
  EXPECT_LT(a.reports.back().continuity, 3e-8);
  EXPECT_LT(b.reports.back().continuity, 3e-8);
  const int top = a.s->grid().n(2) - 1;
  const double pa = a.s->layer_mean_pressure(top), pb = b.s->layer_mean_pressure(top);
  say("timeline: top-layer pressure {:.12g} Pa vs {:.12g} Pa + 1e5 Pa: difference {:.3e} Pa", pa,
      pb, pa - 1e5 - pb);
  EXPECT_NEAR(pa - 1e5, pb, 1e-9);
  // set_inlet_factor (tests) is overridden each step when an inlet_factor event exists
  a.s->set_inlet_factor(0.25);
  a.run(1);
  EXPECT_EQ(a.s->inlet_factor(), 0.5);
}

TEST(Fluid, InletProfileFromFile) {
  // cases/tests/inlet-profile.csv: 2 rows of 4 superficial velocities; the inflow is their sum
  // times the face area and each bottom face carries its own value.
  auto c = pxtest::load_file("cases/tests/inlet-profile.toml");
  FluidRun r(MPI_COMM_WORLD, c);
  const double face = 0.02 / 4 * 0.01 / 2;
  EXPECT_NEAR(r.s->inflow() / (1000.0 * 0.12 * face), 1.0, 1e-12);
  const double want[2][4] = {{0.01, 0.02, 0.03, 0.04}, {0.0, 0.01, 0.01, 0.0}};
  const auto& g = r.s->grid();
  double worst = 0;
  {
    px::fluid::FaceView w(g.face_dm(2), r.s->velocity(2), true);
    px::fluid::CellView eps(g.cell_dm(), r.s->voidage(), true);
    const auto& b = g.faces(2);
    if (b.lo[2] == 0)
      for (int j = b.lo[1]; j < b.hi[1]; ++j)
        for (int i = b.lo[0]; i < b.hi[0]; ++i)
          worst = std::max(worst, std::abs(w(i, j, 0) * eps(i, j, 0) - want[j][i]));
  }
  MPI_Allreduce(MPI_IN_PLACE, &worst, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  EXPECT_LT(worst, 1e-15);
  r.run();
  EXPECT_LT(r.reports.back().continuity, 1e-6);
}

// ---- failure behaviour ------------------------------------------------------------------------

TEST(Fluid, SimpleNonConvergenceStopsWithHistory) {
  auto c = channel_case(8, false, 1e-10,
                        {"fluid.simple.max_iterations=3", "fluid.simple.relax_velocity=0.5"});
  FluidRun r(MPI_COMM_WORLD, c);
  try {
    r.run(1);
    ADD_FAILURE() << "no failure";
  } catch (const px::RuntimeFailure& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("SIMPLE did not converge in 3 iterations"), std::string::npos) << m;
    EXPECT_NE(m.find("iteration    3"), std::string::npos) << m;
    EXPECT_NE(m.find("relax_velocity"), std::string::npos) << m;
  }
}

TEST(Fluid, PressureKspFailureIsAnError) {
  auto c = ergun_case(
      0.0, {"fluid.pressure_solver.max_iterations=1", "fluid.pressure_solver.pc_type=\"jacobi\""});
  FluidRun r(MPI_COMM_WORLD, c);
  try {
    r.run(1);
    ADD_FAILURE() << "no failure";
  } catch (const px::RuntimeFailure& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("pressure-correction solve did not converge: KSP DIVERGED_ITS"),
              std::string::npos)
        << m;
  }
}

} // namespace

// ---- matrix assembly --------------------------------------------------------------------------

// The COO assembly (px/fluid/coo.hpp) against PETSc's stencil insertion, on a grid with a
// periodic axis of two points (both neighbours are the same point: their entries must sum) and
// a ghosted one: the two matrices are equal entry for entry (MatEqual, exact), over two
// assemblies with other values. An assembly with another entry count is refused.
TEST(FluidAssembly, CooMatchesStencilInsertion) {
  px::OwnedDM dm;
  PX_CHECK_PETSC(DMDACreate3d(MPI_COMM_WORLD, DM_BOUNDARY_GHOSTED, DM_BOUNDARY_PERIODIC,
                              DM_BOUNDARY_GHOSTED, DMDA_STENCIL_STAR, 5, 2, 6, PETSC_DECIDE, 1,
                              PETSC_DECIDE, 1, 1, nullptr, nullptr, nullptr, dm.out()));
  PX_CHECK_PETSC(DMSetUp(dm));
  PetscInt s[3], m[3];
  PX_CHECK_PETSC(DMDAGetCorners(dm, &s[0], &s[1], &s[2], &m[0], &m[1], &m[2]));
  const int n[3] = {5, 2, 6};
  px::OwnedMat coo, ref;
  PX_CHECK_PETSC(DMCreateMatrix(dm, coo.out()));
  PX_CHECK_PETSC(DMCreateMatrix(dm, ref.out()));
  px::fluid::CooAssembly a(dm, 7 * std::size_t(m[0] * m[1] * m[2]));
  for (int pass = 0; pass < 2; ++pass) {
    a.begin();
    PX_CHECK_PETSC(MatZeroEntries(ref));
    for (int k = int(s[2]); k < s[2] + m[2]; ++k)
      for (int j = int(s[1]); j < s[1] + m[1]; ++j)
        for (int i = int(s[0]); i < s[0] + m[0]; ++i) {
          const int q[3] = {i, j, k};
          MatStencil row{};
          row.i = i, row.j = j, row.k = k;
          double diag = 1.0 + pass + 0.1 * i;
          for (int ax = 0; ax < 3; ++ax)
            for (int sd : {-1, 1}) {
              int nb[3] = {i, j, k};
              nb[ax] += sd;
              if (ax != 1 && (nb[ax] < 0 || nb[ax] >= n[ax])) continue; // ghosted: no neighbour
              const double v = -(0.3 + 0.01 * (ax + 3 * (sd + 1)) + 0.001 * q[2] + pass);
              diag -= v;
              MatStencil col{};
              col.i = nb[0], col.j = nb[1], col.k = nb[2];
              PX_CHECK_PETSC(MatSetValuesStencil(ref, 1, &row, 1, &col, &v, ADD_VALUES));
              a.add(a.local(i, j, k), a.local(nb[0], nb[1], nb[2]), v);
            }
          PX_CHECK_PETSC(MatSetValuesStencil(ref, 1, &row, 1, &row, &diag, ADD_VALUES));
          a.add(a.local(i, j, k), a.local(i, j, k), diag);
        }
    PX_CHECK_PETSC(MatAssemblyBegin(ref, MAT_FINAL_ASSEMBLY));
    PX_CHECK_PETSC(MatAssemblyEnd(ref, MAT_FINAL_ASSEMBLY));
    a.finish(coo);
    PetscBool equal = PETSC_FALSE;
    PX_CHECK_PETSC(MatEqual(coo, ref, &equal));
    EXPECT_TRUE(equal) << "pass " << pass;
  }
  a.begin();
  a.add(a.local(int(s[0]), int(s[1]), int(s[2])), a.local(int(s[0]), int(s[1]), int(s[2])), 1.0);
  EXPECT_THROW(a.finish(coo), std::logic_error);
}
