// Magnetic force models (issue 18, physics.md §5) against closed forms: the dipole pair force
// over the angle, two induced dipoles pulled together from rest against their ODE (across
// ranks), a particle's magnetophoresis in a gradient field against its analytic trajectory
// (with a timeline switch-on), and the cost of a case without a field: no model, no field.
#include "../support.hpp"
#include "../test_util.hpp"
#include "px/core/error.hpp"
#include "px/dem/engine.hpp"
#include "px/dem/magnetic.hpp"
#include "px/dem/models.hpp"
#include "px/dem/placement.hpp"

#include <cmath>
#include <fmt/format.h>
#include <fstream>
#include <gtest/gtest.h>
#include <numbers>

using px::Vec3;
using px::dem::DipoleForces;
using px::dem::kMu0;
using pxtest::load;
using pxtest::world_rank;
using pxtest::world_size;

namespace {
constexpr double kPi = std::numbers::pi;
constexpr double kD = 1e-3; // particle diameter [m]

/// Two or one glass spheres in a box without gravity, with a [magnetic] section `mag` and
/// susceptibility `chi`, placed from `dir`/p.csv.
std::string magnetic_case(double dt, const std::string& mag, double chi, const std::string& dir,
                          const std::string& more = "") {
  return fmt::format(R"(
[run]
dt = {:.17g}
steps = 1
gravity = [0.0, 0.0, 0.0]
[domain]
size = [9e-3, 4e-3, 8e-3]
cells = [6, 2, 2]
[parallel]
ranks = [0, 1, 1]
[[particles]]
name = "ferrite"
density = 2500.0
diameter = {}
susceptibility = {}
[contact.particle]
kn = 100.0
restitution = 0.9
friction = 0.3
[[placement]]
method = "file"
format = "csv"
path = "{}/p.csv"
{}
{}
)",
                     dt, kD, chi, dir, mag, more);
}

/// `count` spheres of 1 mm (2500 kg/m^3, susceptibility chi) on a jittered lattice of `spacing`
/// diameters filling a box without gravity (slabs along x at 2 ranks), with the [magnetic] keys
/// `mag` and a uniform source of the keys `source`.
std::string lattice_case(double dt, const Vec3& box, double chi, int count, double spacing,
                         double jitter, const std::string& mag, const std::string& source) {
  return fmt::format(R"(
[run]
dt = {}
steps = 1
gravity = [0.0, 0.0, 0.0]
[domain]
size = [{}, {}, {}]
[parallel]
ranks = [0, 1, 1]
[[particles]]
name = "ferrite"
density = 2500.0
diameter = 1e-3
susceptibility = {}
[contact.particle]
kn = 1000.0
restitution = 0.3
friction = 0.3
[[placement]]
method = "lattice"
count = {}
region_lo = [0.0, 0.0, 0.0]
region_hi = [{}, {}, {}]
spacing = {}
jitter = {}
[magnetic]
{}
[[magnetic.source]]
kind = "uniform"
{}
)",
                     dt, box[0], box[1], box[2], chi, count, box[0], box[1], box[2], spacing,
                     jitter, mag, source);
}

void write_particles(const std::string& dir, const std::vector<Vec3>& x) {
  if (world_rank() == 0) {
    std::ofstream f(dir + "/p.csv");
    for (const auto& p : x) f << fmt::format("{:.17g},{:.17g},{:.17g},{}\n", p[0], p[1], p[2], kD);
  }
  MPI_Barrier(MPI_COMM_WORLD);
}
} // namespace

// The general pair force (physics.md §5.4) for moments along the field against the thesis'
// decomposition into F_r = 3 mu0 m^2 (1 - 3 cos^2 theta) / (4 pi r^4) and F_theta =
// -3 mu0 m^2 sin theta cos theta / (2 pi r^4); zero radial force at the magic angle; and, for
// moments in any directions, F = -grad U of the pair energy (central differences, step 1e-6 r:
// truncation 1e-12, round-off 1e-10 of the force, tolerance 1e-7). Exact formulas: 1e-12.
TEST(MagneticKernel, DipolePairForceOverTheAngle) {
  const double m = 2.3e-5, r = 2.7e-3;
  const double scale = 3 * kMu0 * m * m / (4 * kPi * std::pow(r, 4));
  const Vec3 mz(0, 0, m);
  for (int k = 0; k <= 18; ++k) {
    const double th = k * kPi / 36, ph = 0.7;
    const Vec3 e(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
    const Vec3 eth(std::cos(th) * std::cos(ph), std::cos(th) * std::sin(ph), -std::sin(th));
    const Vec3 eph(-std::sin(ph), std::cos(ph), 0);
    const Vec3 f = DipoleForces::pair_force(mz, mz, r * e);
    EXPECT_NEAR(f.dot(e), scale * (1 - 3 * std::cos(th) * std::cos(th)), 1e-12 * scale) << k;
    EXPECT_NEAR(f.dot(eth), -2 * scale * std::sin(th) * std::cos(th), 1e-12 * scale) << k;
    EXPECT_NEAR(f.dot(eph), 0.0, 1e-12 * scale) << k;
  }
  const double magic = std::acos(1 / std::sqrt(3.0));
  const Vec3 em(std::sin(magic), 0, std::cos(magic));
  EXPECT_NEAR(DipoleForces::pair_force(mz, mz, r * em).dot(em), 0.0, 1e-12 * scale);
  // chain along the field: attraction -6 mu0 m^2 / (4 pi r^4)
  EXPECT_NEAR(DipoleForces::pair_force(mz, mz, Vec3(0, 0, r))[2], -2 * scale, 1e-12 * scale);
  // any moments: F = -grad U, and F_ji = -F_ij
  const Vec3 mi(1.1e-5, -0.4e-5, 2.0e-5), mj(-0.3e-5, 1.7e-5, 0.9e-5), x(1.2e-3, -2.1e-3, 0.8e-3);
  const Vec3 f = DipoleForces::pair_force(mi, mj, x);
  const double h = 1e-6 * x.norm();
  for (int a = 0; a < 3; ++a) {
    Vec3 xp = x, xm = x;
    xp[a] += h, xm[a] -= h;
    const double g =
        (DipoleForces::pair_energy(mi, mj, xp) - DipoleForces::pair_energy(mi, mj, xm)) / (2 * h);
    EXPECT_NEAR(f[a], -g, 1e-7 * f.norm()) << a;
  }
  EXPECT_LT((DipoleForces::pair_force(mj, mi, -x) + f).norm(), 1e-14 * f.norm());
}

// The pair loop's two forms against pair_force() (1e-14 of the force: the same operations up to
// their order): for parallel moments mu_i e, mu_j e the short form over random directions and
// distances, and the factor 1/(|r| c^4) that gives an overlapping pair the force at contact
// distance c along r (the bracket scales as s, the force as 1/s^4). And which fields have one
// direction everywhere, so that the loop may take the short form.
TEST(MagneticKernel, PairLoopFormsAgainstThePairForce) {
  const double C = DipoleForces::kPairConstant;
  std::uint64_t state = 12345;
  auto uni = [&] { // a small LCG: deterministic numbers in [-1, 1)
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return double(state >> 11) / double(1ull << 52) - 1.0;
  };
  for (int k = 0; k < 200; ++k) {
    const Vec3 e = Vec3(uni(), uni(), uni()).normalized();
    const double mui = 1e-5 * uni(), muj = 1e-5 * uni();
    const Vec3 r = 1e-3 * Vec3(uni(), uni(), uni());
    const double inv2 = 1 / r.squaredNorm(), k5 = C * inv2 * inv2 * std::sqrt(inv2);
    const Vec3 f = DipoleForces::pair_force(mui * e, muj * e, r);
    Vec3 g;
    DipoleForces::parallel_pair_terms(mui * muj, e[0], e[1], e[2], r[0], r[1], r[2], inv2, k5, g[0],
                                      g[1], g[2]);
    EXPECT_LT((g - f).norm(), 1e-14 * f.norm()) << k;
    const double c = 1.3 * r.norm(); // overlapping by 30 %: the force at distance c along r
    const Vec3 fc = DipoleForces::pair_force(mui * e, 0.7 * muj * e, r * (c / r.norm()));
    Vec3 h;
    DipoleForces::pair_terms(mui * e[0], mui * e[1], mui * e[2], 0.7 * muj * e[0], 0.7 * muj * e[1],
                             0.7 * muj * e[2], r[0], r[1], r[2], inv2,
                             C / (r.norm() * std::pow(c, 4)), h[0], h[1], h[2]);
    EXPECT_LT((h - fc).norm(), 1e-14 * fc.norm()) << k;
  }
  auto direction = [](std::vector<px::config::FieldSource> src, Vec3& e) {
    px::config::Magnetic m;
    m.sources = std::move(src);
    return px::dem::MagneticField(m).common_direction(e);
  };
  auto source = [](px::config::FieldSourceKind kind, const Vec3& b0, const Vec3& g) {
    px::config::FieldSource s;
    s.kind = kind, s.b0 = b0, s.gradient = g;
    return s;
  };
  using K = px::config::FieldSourceKind;
  Vec3 e;
  EXPECT_TRUE(direction({source(K::Uniform, Vec3(0.03, -0.02, 0.08), Vec3::Zero())}, e));
  EXPECT_LT((e - Vec3(0.03, -0.02, 0.08).normalized()).norm(), 1e-15);
  EXPECT_TRUE(direction({source(K::Gradient, Vec3(0, 0, 0.05), Vec3(0, 0, -2))}, e));
  EXPECT_EQ(e, Vec3(0, 0, 1));
  EXPECT_TRUE(direction({source(K::Gradient, Vec3(0.05, 0, 0), Vec3(1, 0, 0)),
                         source(K::Force, Vec3::Zero(), Vec3::Zero())},
                        e));
  EXPECT_EQ(e, Vec3(1, 0, 0));
  EXPECT_FALSE(direction({source(K::Gradient, Vec3(0, 0, 0.05), Vec3(1, 0, 0))}, e));
  EXPECT_FALSE(direction({source(K::Gradient, Vec3(0, 0, 0.05), Vec3(1, 0, 2))}, e));
  px::config::FieldSource prof;
  prof.kind = K::Profile, prof.z = {0.0, 0.01}, prof.bz = {0.1, 0.05};
  EXPECT_TRUE(direction({prof, source(K::Uniform, Vec3(0, 0, 0.01), Vec3::Zero())}, e));
  EXPECT_EQ(e, Vec3(0, 0, 1));
  EXPECT_FALSE(direction({prof, source(K::Uniform, Vec3(0.01, 0, 0), Vec3::Zero())}, e));
  px::config::FieldSource loop;
  loop.kind = K::Coil, loop.radius = 0.01, loop.turns = 1, loop.current = 1;
  EXPECT_FALSE(direction({loop}, e));
  EXPECT_FALSE(direction({}, e));
}

// A tabulated profile through linear data is the gradient source itself (the Hermite spline
// reproduces a line), and the field factor scales B by f and (B.grad)B by f^2. Exact: 1e-12.
TEST(MagneticKernel, ProfileOfALineIsTheGradientField) {
  px::config::Magnetic lin, prof;
  px::config::FieldSource g;
  g.kind = px::config::FieldSourceKind::Gradient;
  g.b0 = Vec3(0, 0, 0.08), g.gradient = Vec3(0, 0, -2.5);
  lin.sources.push_back(g);
  px::config::FieldSource p;
  p.kind = px::config::FieldSourceKind::Profile;
  for (double z : {0.0, 0.004, 0.01, 0.02}) p.z.push_back(z), p.bz.push_back(0.08 - 2.5 * z);
  prof.sources.push_back(p);
  const px::dem::MagneticField a(lin), b(prof);
  for (double z : {0.001, 0.0045, 0.013, 0.0199}) {
    const Vec3 x(0.002, 0.001, z);
    EXPECT_NEAR(a.field(x, 1)[2], b.field(x, 1)[2], 1e-12);
    EXPECT_NEAR(a.b_grad_b(x, 1)[2], b.b_grad_b(x, 1)[2], 1e-12);
    EXPECT_NEAR(a.b_grad_b(x, 3)[2], 9 * a.b_grad_b(x, 1)[2], 1e-12);
    EXPECT_NEAR(a.b_grad_b(x, 1)[2], (0.08 - 2.5 * z) * -2.5, 1e-12);
  }
  // beyond the table the field is held and the gradient is zero
  EXPECT_EQ(b.b_grad_b(Vec3(0, 0, 0.03), 1)[2], 0.0);
}

// Two induced dipoles in a uniform field along the line of centres, from rest at s0 = 2.5 d,
// one each side of the rank split: the reduced mass m/2 sees -6 mu0 M^2 / (4 pi s^4), so
// s'' = -A / s^4 with A = 12 mu0 M^2 / (4 pi m). The reference integrates that ODE with RK4 at
// 200000 steps (error ~1e-15 of s0). The engine's velocity Verlet at dt = T/2000 (T: time to
// close to 1.1 d) is second order: error ~ (dt/T)^2 ~ 1e-6 of the distance closed; tolerance
// 1e-4 of it. Only the near list and ghosts that reach 3 d carry this force (no contact until
// 1.1 d).
namespace {
struct PairRun {
  double worst;  ///< max |s - ODE| / (s0 - s_end)
  double lag_vs; ///< (K - 1) dt / 2 max|s'| / (s0 - s_end): the held forces' lag bound
  int every;     ///< the resolved update_every
  std::int64_t evaluations;
};
PairRun dipole_pair_against_ode(const std::string& update_every) {
  const std::string dir = pxtest::scratch_dir("magnetic-pair");
  const double B = 0.05, chi = 1.0, chi_eff = chi / (1 + chi / 3);
  const double V = kPi / 6 * kD * kD * kD, mass = 2500.0 * V;
  const double M = V * chi_eff * B / kMu0;
  const double A = 12 * kMu0 * M * M / (4 * kPi * mass);
  const double s0 = 2.5 * kD, s_end = 1.1 * kD;
  // reference: RK4 of (s, v), recording s(t) on a fine grid until s_end
  std::vector<double> ts, ss;
  {
    const double h = 1e-8;
    double s = s0, v = 0, t = 0;
    auto acc = [&](double q) { return -A / std::pow(q, 4); };
    while (s > s_end) {
      ts.push_back(t), ss.push_back(s);
      const double k1s = v, k1v = acc(s);
      const double k2s = v + 0.5 * h * k1v, k2v = acc(s + 0.5 * h * k1s);
      const double k3s = v + 0.5 * h * k2v, k3v = acc(s + 0.5 * h * k2s);
      const double k4s = v + h * k3v, k4v = acc(s + h * k3s);
      s += h / 6 * (k1s + 2 * k2s + 2 * k3s + k4s);
      v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
      t += h;
    }
  }
  const double T = ts.back(), dt = T / 2000;
  EXPECT_GT(ts.size(), 100000u) << "the reference needs a finer step than its duration";
  auto reference = [&](double t) { // linear between the RK4 samples (1e-8 s apart)
    const std::size_t q = std::min(ts.size() - 2, std::size_t(t / 1e-8));
    const double w = (t - ts[q]) / (ts[q + 1] - ts[q]);
    return (1 - w) * ss[q] + w * ss[q + 1];
  };
  const double xc = 4.5e-3;
  write_particles(dir, {Vec3(xc - s0 / 2, 2e-3, 4e-3), Vec3(xc + s0 / 2, 2e-3, 4e-3)});
  const auto c = load(magnetic_case(dt,
                                    fmt::format(R"(
[magnetic]
dipoles = true
update_every = {}
[[magnetic.source]]
kind = "uniform"
B = [{}, 0.0, 0.0]
)",
                                                update_every, B),
                                    chi, dir));
  px::dem::Engine e(MPI_COMM_WORLD, c, true);
  e.setup();
  double worst = 0;
  int n = 0;
  for (; n < 1990; ++n) {
    e.step();
    const double s =
        pxtest::state_of(e, 1, MPI_COMM_WORLD).x[0] - pxtest::state_of(e, 0, MPI_COMM_WORLD).x[0];
    worst = std::max(worst, std::abs(s - reference((n + 1) * dt)) / (s0 - s_end));
  }
  const int K = c.magnetic.update_every;
  // the largest closing speed, at s_end: s'^2 / 2 = A / 3 (1 / s_end^3 - 1 / s0^3)
  const double vmax = std::sqrt(2 * A / 3 * (1 / std::pow(s_end, 3) - 1 / std::pow(s0, 3)));
  PRINT0("two induced dipoles across %d rank(s), update_every = %d: max |s - ODE| / (s0 - s_end) "
         "= %.3g over %d steps\n",
         world_size(), K, worst, n);
  EXPECT_EQ(e.stats().contacts, 0.0);
  if (world_size() == 2) {
    EXPECT_EQ(e.particles().n_owned, 1u) << "rank " << world_rank();
  }
  auto* model = e.models().find<DipoleForces>();
  return {worst, 0.5 * (K - 1) * dt * vmax / (s0 - s_end), K, model ? model->evaluations() : -1};
}
} // namespace

TEST(Magnetic, TwoDipolesPulledTogetherFollowTheirODE) {
  const PairRun r = dipole_pair_against_ode("1");
  EXPECT_LT(r.worst, 1e-4);
  EXPECT_EQ(r.evaluations, 1991); // set-up and every step
}

// The same pair with the forces held over K steps (magnetic.update_every = "auto": here the
// steps within t_c / 5 of kn = 100, K = 5): a zero-order hold delays the force by (K - 1) dt / 2
// on average, so the trajectory trails the ODE's by about that lag times the closing speed,
// which peaks at s_end (the r^-4 force is steepest there). Tolerance: twice that lag bound (the
// hold's error is first order in K dt); the measured error must also exceed the every-step one
// (the hold is really on) and the model must have been evaluated only every K-th step.
TEST(Magnetic, HeldDipoleForcesTrailTheODEByTheirLag) {
  const PairRun r = dipole_pair_against_ode("\"auto\"");
  ASSERT_GT(r.every, 1) << "this dt should let the auto rule hold the forces";
  PRINT0("held over %d steps: error %.3g against the lag bound %.3g\n", r.every, r.worst, r.lag_vs);
  EXPECT_LT(r.worst, 2 * r.lag_vs);
  EXPECT_GT(r.worst, 1e-4);
  EXPECT_EQ(r.evaluations, 1 + 1990 / r.every);
}

// One sphere in B_z = B0 + G z (gradient source), from rest at z0 with no gravity: z'' = k
// (z + B0/G) with k = V chi_eff G^2 / (mu0 m), so z + B0/G = (z0 + B0/G) cosh(sqrt(k) t). The
// field is switched on by the timeline at t_on (a field_factor event of 0 until t_on, then one
// of 1; an event's value holds after its end, so the second one is needed): the sphere
// stays put until then. Velocity Verlet on a linear force: relative error ~ (sqrt(k) dt)^2 / 12
// per unit sqrt(k) t, ~1e-7 at 1500 steps; tolerance 1e-5 of the distance travelled.
TEST(Magnetic, MagnetophoresisInAGradientFollowsTheAnalyticTrajectory) {
  const std::string dir = pxtest::scratch_dir("magnetic-one");
  const double B0 = 0.04, G = 8.0, chi = 0.4, chi_eff = chi / (1 + chi / 3);
  const double V = kPi / 6 * kD * kD * kD, mass = 2500.0 * V;
  const double k = V * chi_eff * G * G / (kMu0 * mass);
  const double z0 = 2e-3, T = std::acosh(1 + 3e-3 / (z0 + B0 / G)) / std::sqrt(k);
  const double dt = 1.2 * T / 1500, t_on = 300 * dt; // on at a step's time, as the engine's
  write_particles(dir, {Vec3(4.5e-3, 2e-3, z0)});
  const auto c = load(magnetic_case(dt,
                                    fmt::format(R"(
[magnetic]
[[magnetic.source]]
kind = "gradient"
B = [0.0, 0.0, {}]
gradient = [0.0, 0.0, {}]
[[timeline]]
parameter = "field_factor"
type = "constant"
start = 0.0
end = {:.17g}
parameters = [0.0]
[[timeline]]
parameter = "field_factor"
type = "constant"
start = {:.17g}
end = 1.0
parameters = [1.0]
)",
                                                B0, G, t_on, t_on),
                                    chi, dir));
  px::dem::Engine e(MPI_COMM_WORLD, c, true);
  e.setup();
  double worst = 0, still = 0;
  for (int n = 1; n <= 1500; ++n) {
    e.step();
    const double t = n * dt, z = pxtest::state_of(e, 0, MPI_COMM_WORLD).x[2];
    // The force at the step's time t_on (factor 1 there: at a tie the later event wins) gives
    // half a kick to each side of it, so velocity Verlet switches on at t_on - dt/2.
    const double t_eff = t_on - dt / 2;
    const double exact =
        t <= t_on ? z0 : (z0 + B0 / G) * std::cosh(std::sqrt(k) * (t - t_eff)) - B0 / G;
    if (t <= t_on) still = std::max(still, std::abs(z - z0));
    worst = std::max(worst, std::abs(z - exact) / 3e-3);
  }
  PRINT0("magnetophoresis in B0 + G z on %d rank(s): max |z - analytic| / travel = %.3g\n",
         world_size(), worst);
  EXPECT_EQ(still, 0.0);
  EXPECT_LT(worst, 1e-5);
}

// A case without [magnetic] builds no magnetic model, has no longer-range list and the same
// bytes per particle; with a uniform field only (no gradient, no dipoles) there is nothing to
// build either, and dipoles add only the pair reach (no per-particle field).
TEST(Magnetic, NoFieldNoModelNoMemory) {
  const std::string dir = pxtest::scratch_dir("magnetic-cost");
  write_particles(dir, {Vec3(3e-3, 2e-3, 4e-3), Vec3(6e-3, 2e-3, 4e-3)});
  const auto plain = load(magnetic_case(1e-6, "", 0.0, dir));
  const auto uniform = load(magnetic_case(1e-6, R"(
[magnetic]
[[magnetic.source]]
kind = "uniform"
B = [0.0, 0.0, 0.1]
)",
                                          0.5, dir));
  auto dipoles = [](int every) {
    return fmt::format(R"(
[magnetic]
dipoles = true
cutoff = 2.5
update_every = {}
[[magnetic.source]]
kind = "uniform"
B = [0.0, 0.0, 0.1]
)",
                       every);
  };
  const auto dip = load(magnetic_case(1e-6, dipoles(1), 0.5, dir));
  const auto held = load(magnetic_case(1e-6, dipoles(4), 0.5, dir));
  EXPECT_EQ(px::dem::build_force_models(plain).names(), "gravity, contacts, walls");
  EXPECT_EQ(px::dem::build_force_models(uniform).names(), "gravity, contacts, walls");
  const auto m = px::dem::build_force_models(dip);
  EXPECT_EQ(m.names(), "gravity, contacts, walls, dipoles");
  EXPECT_DOUBLE_EQ(m.reach(), 1.5 * kD);
  EXPECT_FALSE(px::dem::build_force_models(plain).needs_near());
  px::dem::Engine a(MPI_COMM_WORLD, plain, true), b(MPI_COMM_WORLD, dip, true),
      h(MPI_COMM_WORLD, held, true);
  a.setup(), b.setup(), h.setup();
  EXPECT_EQ(a.particles().bytes_per_particle(), b.particles().bytes_per_particle());
  // held dipole forces: one vector per particle (mag_f), nothing else
  EXPECT_EQ(h.particles().bytes_per_particle(), a.particles().bytes_per_particle() + 24);
}

// Bad [magnetic] input is refused before any step, naming the key.
TEST(Magnetic, BadInputNamesTheKey) {
  const std::string dir = pxtest::scratch_dir("magnetic-bad");
  write_particles(dir, {Vec3(3e-3, 2e-3, 4e-3)});
  auto refused = [&](const std::string& mag, double chi, const std::string& more,
                     const std::string& key) {
    try {
      load(magnetic_case(1e-6, mag, chi, dir, more));
      ADD_FAILURE() << "accepted: " << mag << more;
    } catch (const px::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  };
  const std::string uniform = "[magnetic]\n[[magnetic.source]]\nkind = \"uniform\"\nB = [0.0, 0.0, "
                              "0.1]\n";
  refused(uniform, 0.0, "", "susceptibility");
  // chain drag reduction without a fluid (this case has none)
  refused("[magnetic]\n[magnetic.chain_drag]\n[[magnetic.source]]\nkind = \"uniform\"\nB = [0.0, "
          "0.0, 0.1]\n",
          0.5, "", "chain_drag");
  refused("[magnetic]\ndipoles = true\n[[magnetic.source]]\nkind = \"force\"\nBgradB = [0.0, 0.0, "
          "1.0]\n",
          0.5, "", "dipoles");
  refused("[magnetic]\n", 0.5, "", "source");
  // held dipole forces: without dipoles, out of range, a word other than "auto"
  refused("[magnetic]\nupdate_every = 4\n[[magnetic.source]]\nkind = \"uniform\"\nB = [0.0, 0.0, "
          "0.1]\n",
          0.5, "", "update_every");
  for (const char* bad : {"0", "\"fast\""})
    refused(fmt::format("[magnetic]\ndipoles = true\nupdate_every = {}\n[[magnetic.source]]\nkind "
                        "= \"uniform\"\nB = [0.0, 0.0, 0.1]\n",
                        bad),
            0.5, "", "update_every");
  refused("[magnetic]\n[[magnetic.source]]\nkind = \"profile\"\nz = [0.0, 0.0]\nBz = [0.1, 0.2]\n",
          0.5, "", "increase");
  refused("", 0.5,
          "[[timeline]]\nparameter = \"field_factor\"\ntype = \"constant\"\nstart = 0.0\nend = "
          "1.0\nparameters = [1.0]\n",
          "field_factor");
  refused(uniform, -2.0, "", "susceptibility");
  const std::string coil = "[magnetic]\n{}[[magnetic.source]]\nkind = \"coil\"\ncentre = [0.0045, "
                           "0.002, 0.0]\nradius = 0.01\ncurrent = 5.0\n";
  refused(fmt::format(fmt::runtime(coil), "coil_cache_spacing = 1e-6\n"), 0.5, "",
          "coil_cache_spacing");
  EXPECT_NO_THROW(load(magnetic_case(1e-6, fmt::format(fmt::runtime(coil), ""), 0.5, dir)));
  const std::string rect = "[magnetic]\n[[magnetic.source]]\nkind = \"coil\"\nshape = "
                           "\"rectangle\"\ncentre = [0.0045, 0.002, 0.0]\ncurrent = 5.0\nsides = ";
  refused(rect + "[0.02, 0.01, 0.01]\n", 0.5, "", "sides");
  EXPECT_NO_THROW(load(magnetic_case(1e-6, rect + "[0.02, 0.01]\n", 0.5, dir)));
}

// Chains along a uniform field: 300 susceptible spheres (chi = 1, B = 0.1 T along z) start on a
// loose jittered lattice (2 d spacing) without gravity. With dipoles they pull together into
// contacts whose line of centres lies along the field: the mean |cos theta| of the touching
// pairs' axes against z, 0.5 for an isotropic packing, must pass 0.85 (chains of touching
// spheres sit within a few degrees of the field; the tolerance leaves room for branches and
// chains bent at the walls). The same field without dipoles moves nothing (no contact forms).
TEST(Magnetic, ChainsAlignWithAUniformField) {
  const std::string dir = pxtest::scratch_dir("magnetic-chains");
  auto text = [&](bool dipoles) {
    return lattice_case(4e-6, Vec3(0.014, 0.014, 0.014), 1.0, 300, 2.0, 0.5,
                        fmt::format("dipoles = {}", dipoles), "B = [0.0, 0.0, 0.1]");
  };
  auto alignment = [](const px::dem::Engine& e, double& pairs) {
    const auto& p = e.particles();
    const auto& l = e.lists().contacts;
    double loc[2] = {0, 0}, g[2];
    for (std::size_t k = 0; k < l.size(); ++k) {
      const auto i = l.i[k], j = l.j[k];
      const Vec3 r = p.x[i] - p.x[j];
      const double rs = p.radius[i] + p.radius[j];
      if (r.squaredNorm() >= rs * rs) continue;
      const double share = (i < p.n_owned && j < p.n_owned) ? 1.0 : 0.5;
      loc[0] += share, loc[1] += share * std::abs(r[2]) / r.norm();
    }
    MPI_Allreduce(loc, g, 2, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
    pairs = g[0];
    return g[0] > 0 ? g[1] / g[0] : 0.0;
  };
  const auto with = load(text(true)), without = load(text(false)); // the engines keep a reference
  px::dem::Engine e(MPI_COMM_WORLD, with, true);
  e.setup();
  for (int n = 0; n < 5000; ++n) e.step();
  double pairs = 0;
  const double a = alignment(e, pairs);
  PRINT0("chains in a uniform field on %d rank(s): %.0f touching pairs, mean |cos theta| = %.3f\n",
         world_size(), pairs, a);
  EXPECT_GT(pairs, 100.0);
  EXPECT_GT(a, 0.85);
  px::dem::Engine still(MPI_COMM_WORLD, without, true);
  still.setup();
  for (int n = 0; n < 500; ++n) still.step();
  EXPECT_EQ(still.stats().contacts, 0.0);
}

// The pair loop's parallel-moment form (a uniform field in a direction off the axes) against
// its general form on the same bed: a coil without current adds nothing to the field but makes
// the model take the general form. A dense jittered lattice (about 60 dipole partners each,
// overlapping and separate pairs), one step from rest on 1 or 2 ranks: the dipole part of each
// velocity (the run with dipoles minus the one without) agrees between the two forms to 1e-12
// of the largest (the forms differ in round-off, 1e-16 of a pair force, summed over 60 pairs;
// measured 7e-16).
TEST(Magnetic, ParallelMomentFormAgreesWithTheGeneralForm) {
  auto text = [&](bool dipoles, bool coil) {
    return lattice_case(1e-6, Vec3(0.008, 0.006, 0.006), 0.8, 250, 1.0, 0.3,
                        dipoles ? "dipoles = true\ncutoff = 3.0\nupdate_every = 1" : "",
                        std::string("B = [0.03, -0.02, 0.08]") + (coil ? R"(
[[magnetic.source]]
kind = "coil"
centre = [0.004, 0.003, -0.02]
radius = 0.01
current = 0.0)"
                                                                       : ""));
  };
  auto velocities = [](const px::config::Case& c, bool& parallel) {
    px::dem::Engine e(MPI_COMM_WORLD, c, true);
    e.setup();
    e.step();
    const auto* m = e.models().find<DipoleForces>();
    parallel = m && m->parallel_moments();
    std::vector<Vec3> v(e.particles().v.begin(), e.particles().v.begin() + e.particles().n_owned);
    return v;
  };
  const auto par = load(text(true, false)), gen = load(text(true, true)),
             none = load(text(false, false));
  bool p0 = false, p1 = true, p2 = true;
  const auto vp = velocities(par, p0), vg = velocities(gen, p1), v0 = velocities(none, p2);
  EXPECT_TRUE(p0);
  EXPECT_FALSE(p1);
  ASSERT_EQ(vp.size(), vg.size());
  ASSERT_EQ(vp.size(), v0.size());
  double loc[2] = {0, 0}, g[2];
  for (std::size_t i = 0; i < vp.size(); ++i) {
    loc[0] = std::max(loc[0], (vp[i] - v0[i]).norm());
    loc[1] = std::max(loc[1], (vp[i] - vg[i]).norm());
  }
  MPI_Allreduce(loc, g, 2, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  PRINT0("parallel against general dipole form on %d rank(s): largest dipole velocity %.3g m/s, "
         "largest difference %.3g of it\n",
         world_size(), g[0], g[1] / g[0]);
  EXPECT_GT(g[0], 0.0);
  EXPECT_LT(g[1], 1e-12 * g[0]);
}

namespace {
/// A circular coil source (axis z) for the kernel tests.
px::config::FieldSource coil(const Vec3& c, double a, double turns, double current) {
  px::config::FieldSource s;
  s.kind = px::config::FieldSourceKind::Coil;
  s.centre = c, s.radius = a, s.turns = turns, s.current = current;
  return s;
}
} // namespace

// The loop's closed form (elliptic integrals) against a direct Biot-Savart sum over 40000
// straight pieces of the loop (midpoint rule, error ~ (2 pi / 40000)^2 ~ 3e-8; tolerance 1e-6
// of |B|), off the axis, inside and outside the loop and near the wire; and the on-axis limit.
TEST(MagneticKernel, LoopFieldAgainstBiotSavart) {
  const Vec3 c(0.01, -0.02, 0.05);
  const double a = 0.03, nI = 250.0;
  auto biot_savart = [&](const Vec3& x) {
    const int n = 40000;
    Vec3 b = Vec3::Zero();
    for (int q = 0; q < n; ++q) {
      const double t0 = 2 * kPi * q / n, t1 = 2 * kPi * (q + 1) / n, tm = 0.5 * (t0 + t1);
      const Vec3 p0 = c + a * Vec3(std::cos(t0), std::sin(t0), 0);
      const Vec3 p1 = c + a * Vec3(std::cos(t1), std::sin(t1), 0);
      const Vec3 pm = c + a * Vec3(std::cos(tm), std::sin(tm), 0);
      const Vec3 r = x - pm;
      b += kMu0 * nI / (4 * kPi) * (p1 - p0).cross(r) / std::pow(r.norm(), 3);
    }
    return b;
  };
  for (const Vec3& d : {Vec3(0.012, 0.004, 0.02), Vec3(0.05, -0.01, -0.03), Vec3(0.028, 0, 0.002),
                        Vec3(0.002, 0.001, -0.04)}) {
    const Vec3 b = px::dem::loop_field(c, a, nI, c + d), ref = biot_savart(c + d);
    EXPECT_LT((b - ref).norm(), 1e-6 * ref.norm()) << d.transpose();
  }
  const Vec3 on = px::dem::loop_field(c, a, nI, c + Vec3(0, 0, 0.02));
  EXPECT_NEAR(on[2], kMu0 * nI * a * a / (2 * std::pow(a * a + 0.02 * 0.02, 1.5)), 1e-12);
  EXPECT_EQ(on[0], 0.0);
}

// Coils with their axis along x and y: a circular loop in the y-z plane (counter-clockwise seen
// from +x) against a direct Biot-Savart sum of 40000 straight pieces (tolerance 1e-6 of |B|, as
// the z loop above) and against its on-axis limit along x; a rectangular coil along y has at its
// centre the z coil's field, turned onto +y (the frames are cyclic permutations: exact to 1e-15).
TEST(MagneticKernel, CoilsAlongXAndY) {
  const double a = 0.03, nI = 200.0;
  const Vec3 c(0.05, 0.02, 0.04);
  px::config::Magnetic m;
  m.sources = {coil(c, a, 100, 2.0)};
  m.sources[0].axis = 0;
  m.coil_cache_spacing = 0;
  const px::dem::MagneticField fx(m);
  auto biot_savart_x = [&](const Vec3& x) { // the loop c + a (0, cos t, sin t)
    const int n = 40000;
    Vec3 b = Vec3::Zero();
    for (int k = 0; k < n; ++k) {
      const double t0 = 2 * kPi * k / n, t1 = 2 * kPi * (k + 1) / n, tm = 0.5 * (t0 + t1);
      const Vec3 dl = a * Vec3(0, std::cos(t1) - std::cos(t0), std::sin(t1) - std::sin(t0));
      const Vec3 r = x - (c + a * Vec3(0, std::cos(tm), std::sin(tm)));
      b += kMu0 * nI / (4 * kPi) * dl.cross(r) / std::pow(r.norm(), 3);
    }
    return b;
  };
  for (const Vec3& d :
       {Vec3(0.01, 0.005, -0.012), Vec3(-0.02, 0.025, 0.01), Vec3(0.003, 0, 0.029)}) {
    const Vec3 b = fx.field(c + d, 1), ref = biot_savart_x(c + d);
    EXPECT_LT((b - ref).norm(), 1e-6 * ref.norm()) << d.transpose();
  }
  const Vec3 on = fx.field(c + Vec3(0.02, 0, 0), 1);
  EXPECT_NEAR(on[0], kMu0 * nI * a * a / (2 * std::pow(a * a + 0.02 * 0.02, 1.5)), 1e-12);
  EXPECT_LT(std::abs(on[1]) + std::abs(on[2]), 1e-15);
  px::config::FieldSource r = coil(c, 0, 10, 3.0), rz;
  r.rectangle = true, r.side_x = 0.04, r.side_y = 0.02, r.radius = 0, r.axis = 1;
  rz = r, rz.axis = 2;
  px::config::Magnetic my, mz;
  my.sources = {r}, mz.sources = {rz};
  const Vec3 by = px::dem::MagneticField(my).field(c, 1),
             bz = px::dem::MagneticField(mz).field(c, 1);
  EXPECT_GT(bz[2], 0.0);
  EXPECT_NEAR(by[1], bz[2], 1e-15 * bz[2]);
  EXPECT_LT(std::abs(by[0]) + std::abs(by[2]), 1e-15 * bz[2]);
}

// A Helmholtz pair (two coils R apart) has B = (4/5)^{3/2} mu0 N I / R at its centre and no
// gradient there (tolerance: the central differences, 1e-6 of B / R). Everywhere the coils'
// gradient is divergence- and curl-free (trace and antisymmetric part below 1e-6 of |J|). The
// cache at the default spacing R/32 against the exact field over 2000 random points of the box:
// the field varies over the distance to the wire (down to 0.3 R in this box), and the measured
// largest errors are 7e-4 of the largest |B| and 3.9e-3 of the largest |(B.grad)B| (at R/16:
// 4.2e-3 and 2.4e-2, so they fall as h^2.5); tolerances 1.5e-3 and 6e-3.
TEST(MagneticKernel, CoilsHelmholtzDivergenceAndCache) {
  const double R = 0.04, N = 100, I = 2.0;
  const Vec3 c(0.02, 0.02, 0.05);
  px::config::Magnetic m;
  m.sources = {coil(c - Vec3(0, 0, R / 2), R, N, I), coil(c + Vec3(0, 0, R / 2), R, N, I)};
  m.coil_cache_spacing = 0;
  const px::dem::MagneticField exact(m, Vec3(0.04, 0.04, 0.1));
  Vec3 b;
  px::dem::Mat3 g;
  exact.field_and_gradient(c, b, g);
  const double bh = std::pow(0.8, 1.5) * kMu0 * N * I / R;
  EXPECT_NEAR(b[2], bh, 1e-12 * bh);
  EXPECT_LT(g.norm() * R, 1e-6 * bh);
  for (const Vec3& x :
       {Vec3(0.01, 0.03, 0.02), Vec3(0.035, 0.005, 0.09), Vec3(0.02, 0.021, 0.07)}) {
    exact.field_and_gradient(x, b, g);
    EXPECT_LT(std::abs(g.trace()), 1e-6 * g.norm()) << x.transpose();
    EXPECT_LT((g - g.transpose()).norm(), 1e-6 * g.norm()) << x.transpose();
  }
  m.coil_cache_spacing = R / 32;
  const px::dem::MagneticField cached(m, Vec3(0.04, 0.04, 0.1));
  double bmax = 0, fmax = 0, eb = 0, ef = 0;
  std::uint64_t s = 12345;
  auto uni = [&]() { // xorshift: the same points on every rank
    s ^= s << 13, s ^= s >> 7, s ^= s << 17;
    return double(s >> 11) / double(1ull << 53);
  };
  for (int q = 0; q < 2000; ++q) {
    const Vec3 x(0.04 * uni(), 0.04 * uni(), 0.1 * uni());
    const Vec3 be = exact.field(x, 1), fe = exact.b_grad_b(x, 1);
    bmax = std::max(bmax, be.norm()), fmax = std::max(fmax, fe.norm());
    eb = std::max(eb, (cached.field(x, 1) - be).norm());
    ef = std::max(ef, (cached.b_grad_b(x, 1) - fe).norm());
  }
  PRINT0("coil cache at R/32: max |B error| / max |B| = %.3g, max |(B.grad)B error| / max = %.3g\n",
         eb / bmax, ef / fmax);
  EXPECT_LT(eb, 1.5e-3 * bmax);
  EXPECT_LT(ef, 6e-3 * fmax);
}

// Per-particle density and susceptibility drawn from their type's distributions: every particle
// holds the draw of its id (so any rank count places the same bed), inside the cut-offs, with
// the distribution's mean over 2000 particles (truncated normal of density: mean 1114.2, std
// about 28 kg/m^3 at cut-offs of -2.1 and +2.2 std; tolerance 3 std / sqrt(n) + 0.5 = 2.4 kg/m^3.
// Uniform susceptibility on [0.1, 0.4]: the mean of chi/(1 + chi/3) is (3 chi - 9 ln(1 +
// chi/3)) / 0.3 between the bounds; tolerance 3 std / sqrt(n)). The time-step rule takes the
// smallest density.
TEST(Magnetic, PropertyDistributionsArePerParticle) {
  const std::string text = R"(
[run]
dt = 1e-6
steps = 1
[domain]
size = [0.05, 0.05, 0.05]
[parallel]
ranks = [0, 1, 1]
[[particles]]
name = "bead"
density = 1114.0
density_distribution = "normal"
density_std = 30.0
density_min = 1050.0
density_max = 1180.0
diameter = 2e-3
susceptibility = 0.25
susceptibility_distribution = "uniform"
susceptibility_min = 0.1
susceptibility_max = 0.4
[contact.particle]
kn = 100.0
restitution = 0.5
friction = 0.3
[[placement]]
method = "lattice"
count = 2000
region_lo = [0.0, 0.0, 0.0]
region_hi = [0.05, 0.05, 0.05]
spacing = 1.5
[magnetic]
[[magnetic.source]]
kind = "gradient"
gradient = [0.0, 0.0, 1.0]
)";
  const auto c = load(text);
  px::dem::Engine e(MPI_COMM_WORLD, c, true);
  e.setup();
  const auto& p = e.particles();
  const auto& ty = c.types[0];
  const px::dem::Susceptibilities chi(c);
  double loc[4] = {0, 0, 0, 0}, g[4];
  int bad = 0;
  for (std::size_t i = 0; i < p.n_owned; ++i) {
    const double rho = p.mass[i] / (kPi / 6 * 8e-9);
    const double want = px::dem::sample_property(ty.density, ty.density_distribution, c.run.seed,
                                                 std::uint64_t(p.id[i]), px::dem::kDensityDraw);
    bad += std::abs(rho - want) > 1e-9 * want || rho < 1050 || rho > 1180;
    const double x = chi.of(0, p.id[i]);
    bad += x < 0.1 / (1 + 0.1 / 3) || x > 0.4 / (1 + 0.4 / 3);
    loc[0] += 1, loc[1] += rho, loc[2] += x, loc[3] += x * x;
  }
  MPI_Allreduce(loc, g, 4, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  EXPECT_EQ(bad, 0);
  ASSERT_EQ(g[0], 2000.0);
  const double rho_mean = g[1] / g[0], chi_mean = g[2] / g[0];
  const double chi_std = std::sqrt(g[3] / g[0] - chi_mean * chi_mean);
  auto prim = [](double x) { return 3 * x - 9 * std::log(1 + x / 3); };
  const double chi_ref = (prim(0.4) - prim(0.1)) / 0.3;
  PRINT0("drawn properties: mean density %.2f kg/m^3, mean effective susceptibility %.5f "
         "(expected %.5f)\n",
         rho_mean, chi_mean, chi_ref);
  EXPECT_NEAR(rho_mean, 1114.2, 2.4);
  EXPECT_NEAR(chi_mean, chi_ref, 3 * chi_std / std::sqrt(g[0]));
  // the dt rule's contact time: the lightest particle, at density_min
  std::string light = text;
  const std::string dist = "density = 1114.0\ndensity_distribution = \"normal\"\ndensity_std = "
                           "30.0\ndensity_min = 1050.0\ndensity_max = 1180.0\n";
  ASSERT_NE(light.find(dist), std::string::npos);
  light.replace(light.find(dist), dist.size(), "density = 1050.0\n");
  const auto lightest = load(light);
  EXPECT_DOUBLE_EQ(px::config::derive(c).t_contact, px::config::derive(lightest).t_contact);
}

// Mutual induction (20 iterations) against the closed forms of two and three induced dipoles at
// spacing s = 1.2 d with chi = 3 (chi_eff = 1.5). With c = V chi_eff / mu0 the moment per field
// and a = c mu0 / (4 pi s^3) = 0.036: a pair along the field has m = c B0 / (1 - 2 a), across it
// m = c B0 / (1 + a); three in a line along the field solve m_e = c B0 + 2 a m_c + a m_e / 4 and
// m_c = c B0 + 4 a m_e. The iteration contracts by ~0.07 per step, so 20 iterations leave
// 1e-23: tolerance 1e-12 of the moment. At 2 ranks the particles sit on both sides of the split
// (the moments cross through the ghosts every iteration).
TEST(Magnetic, MutualInductionOfTwoAndThreeDipoles) {
  const std::string dir = pxtest::scratch_dir("magnetic-mutual");
  const double B0 = 0.02, chi = 3.0, chi_eff = chi / (1 + chi / 3), s = 1.2 * kD;
  const double c = kPi / 6 * kD * kD * kD * chi_eff / kMu0;
  const double a = kMu0 * c / (4 * kPi * s * s * s); // the dipole field per moment, times c
  const double xc = 4.5e-3;
  auto moments = [&](const std::vector<Vec3>& x, const Vec3& b) {
    write_particles(dir, x);
    const auto cs = load(magnetic_case(1e-6,
                                       fmt::format(R"(
[magnetic]
dipoles = true
mutual_induction_iterations = 20
[[magnetic.source]]
kind = "uniform"
B = [{}, {}, {}]
)",
                                                   b[0], b[1], b[2]),
                                       chi, dir));
    px::dem::Engine e(MPI_COMM_WORLD, cs, true);
    e.setup();
    const auto& p = e.particles();
    const auto& m = *static_cast<const std::vector<Vec3>*>(p.find("mag_m")->data);
    std::vector<double> loc(3 * x.size(), 0.0), g(3 * x.size());
    for (std::size_t i = 0; i < p.n_owned; ++i)
      for (int k = 0; k < 3; ++k) loc[3 * std::size_t(p.id[i]) + k] = m[i][k];
    MPI_Allreduce(loc.data(), g.data(), int(g.size()), MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
    std::vector<Vec3> out;
    for (std::size_t i = 0; i < x.size(); ++i)
      out.emplace_back(g[3 * i], g[3 * i + 1], g[3 * i + 2]);
    return out;
  };
  const Vec3 l(xc - s / 2, 2e-3, 4e-3), r(xc + s / 2, 2e-3, 4e-3);
  const auto along = moments({l, r}, Vec3(B0, 0, 0));
  const double m_along = c * B0 / (1 - 2 * a);
  for (const auto& m : along) EXPECT_NEAR(m[0], m_along, 1e-12 * m_along);
  const auto across = moments({l, r}, Vec3(0, 0, B0));
  const double m_across = c * B0 / (1 + a);
  for (const auto& m : across) EXPECT_NEAR(m[2], m_across, 1e-12 * m_across);
  // three along the field: [1 - a/4, -2a; -4a, 1] (m_e, m_c) = c B0 (1, 1)
  const double det = (1 - a / 4) - 8 * a * a;
  const double me = c * B0 * (1 + 2 * a) / det, mc = c * B0 * ((1 - a / 4) + 4 * a) / det;
  const auto three = moments(
      {Vec3(xc - s, 2e-3, 4e-3), Vec3(xc, 2e-3, 4e-3), Vec3(xc + s, 2e-3, 4e-3)}, Vec3(B0, 0, 0));
  PRINT0("mutual induction on %d rank(s): pair along x %.6f, across %.6f, three in a line end "
         "%.6f, middle %.6f (of c B0)\n",
         world_size(), along[0][0] / (c * B0), across[0][2] / (c * B0), three[0][0] / (c * B0),
         three[1][0] / (c * B0));
  EXPECT_NEAR(three[0][0], me, 1e-12 * me);
  EXPECT_NEAR(three[2][0], me, 1e-12 * me);
  EXPECT_NEAR(three[1][0], mc, 1e-12 * mc);
  EXPECT_GT(m_along / (c * B0), 1.05); // the induction is not negligible here
}

// A rectangular coil's closed form (four straight sides) against a direct Biot-Savart sum over
// 40000 pieces per side (midpoint rule: error ~ (side / 40000)^2 relative, ~1e-9; tolerance
// 1e-6 of |B|) at points inside, outside, above and near a side; far away it is the dipole of
// moment n I A (at 30 sides the next multipole term is ~(1/30)^2 ~ 1e-3: tolerance 3e-3).
TEST(MagneticKernel, RectangularCoilAgainstBiotSavart) {
  const Vec3 c(0.01, 0.02, 0.03);
  const double sx = 0.04, sy = 0.025, nI = 120.0;
  auto biot_savart = [&](const Vec3& x) {
    const Vec3 k[5] = {c + Vec3(sx / 2, -sy / 2, 0), c + Vec3(sx / 2, sy / 2, 0),
                       c + Vec3(-sx / 2, sy / 2, 0), c + Vec3(-sx / 2, -sy / 2, 0),
                       c + Vec3(sx / 2, -sy / 2, 0)};
    Vec3 b = Vec3::Zero();
    const int n = 40000;
    for (int s = 0; s < 4; ++s)
      for (int q = 0; q < n; ++q) {
        const Vec3 dl = (k[s + 1] - k[s]) / n, pm = k[s] + (q + 0.5) * dl, r = x - pm;
        b += kMu0 * nI / (4 * kPi) * dl.cross(r) / std::pow(r.norm(), 3);
      }
    return b;
  };
  for (const Vec3& d : {Vec3(0.005, -0.003, 0.0), Vec3(0.03, 0.01, 0.02), Vec3(0.0, 0.0, -0.015),
                        Vec3(0.019, 0.002, 0.001)}) {
    const Vec3 b = px::dem::rectangle_field(c, sx, sy, nI, c + d), ref = biot_savart(c + d);
    EXPECT_LT((b - ref).norm(), 1e-6 * ref.norm()) << d.transpose();
  }
  const double z = 30 * sx, m = nI * sx * sy; // on the axis: mu0 m / (2 pi z^3)
  const Vec3 far = px::dem::rectangle_field(c, sx, sy, nI, c + Vec3(0, 0, z));
  EXPECT_NEAR(far[2], kMu0 * m / (2 * kPi * z * z * z), 3e-3 * kMu0 * m / (2 * kPi * z * z * z));
}
