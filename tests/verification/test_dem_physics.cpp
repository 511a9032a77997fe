// DEM physics against analytic solutions. Every test drives the real time loop (Engine::step)
// on MPI_COMM_WORLD, so it runs unchanged at 1 and 2 ranks.
#include "../support.hpp"
#include "../test_util.hpp"
#include "px/core/error.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <numbers>

using px::Vec3;
using pxtest::load;
using pxtest::state_of;

namespace {
constexpr double kPi = std::numbers::pi;
constexpr double kD = 1e-3, kRho = 2500.0, kKn = 1000.0;
const double kMass = kRho * kPi * kD * kD * kD / 6;

/// Two spheres touching at t = 0 (centres 0.004 and 0.005 m) and approaching at +-v0 along x.
std::string two_sphere_case(double dt, const std::string& integrator, double e, bool clip,
                            double v0) {
  return fmt::format(R"(
[run]
dt = {}
steps = 1
integrator = "{}"
gravity = [0, 0, 0]
allow_unsafe_dt = true # the convergence study runs forward Euler below its safe limit
[domain]
size = [0.01, 0.01, 0.01]
[[particles]]
name = "a"
density = {}
diameter = {}
[contact]
clip_attractive_damping = {}
[contact.particle]
kn = {}
restitution = {}
friction = 0.0
[[placement]]
method = "lattice"
count = 1
spacing = 1.0
region_lo = [0.0035, 0.0045, 0.0045]
region_hi = [0.0045, 0.0055, 0.0055]
velocity = [{}, 0, 0]
[[placement]]
method = "lattice"
count = 1
spacing = 1.0
region_lo = [0.0045, 0.0045, 0.0045]
region_hi = [0.0055, 0.0055, 0.0055]
velocity = [{}, 0, 0]
)",
                     dt, integrator, kRho, kD, clip, kKn, e, v0, -v0);
}

struct CollisionResult {
  double duration = 0, restitution = 0, seconds = 0, final_delta = 0;
  int steps_in_contact = 0;
};

CollisionResult collide(const std::string& integrator, double e, bool clip, int steps_per_contact,
                        double t_ref, double v0 = 0.1) {
  const double dt = t_ref / steps_per_contact;
  const auto c = load(two_sphere_case(dt, integrator, e, clip, v0));
  px::dem::Engine eng(MPI_COMM_WORLD, c, true);
  eng.setup();
  CollisionResult r;
  const double t0 = MPI_Wtime();
  double prev_delta = 0;
  for (int n = 0; n < 100 * steps_per_contact; ++n) {
    eng.step();
    const auto a = state_of(eng, 0, MPI_COMM_WORLD), b = state_of(eng, 1, MPI_COMM_WORLD);
    const double delta = kD - (b.x - a.x).norm();
    if (delta > 0) ++r.steps_in_contact;
    if (delta <= 0 && n > 0) {
      // zero crossing of the overlap, linear interpolation between the two steps: O(dt^2)
      r.duration = (n + prev_delta / (prev_delta - delta)) * dt;
      r.final_delta = delta;
      // velocity Verlet's predicted dashpot corrects the separation at this step, and the
      // correction's second half kick comes with the next one: one more step (no gravity, so
      // no force acts after it)
      eng.step();
      const auto a2 = state_of(eng, 0, MPI_COMM_WORLD), b2 = state_of(eng, 1, MPI_COMM_WORLD);
      r.restitution = (b2.v[0] - a2.v[0]) / (2 * v0);
      break;
    }
    prev_delta = delta;
  }
  r.seconds = MPI_Wtime() - t0;
  return r;
}

double omega0() {
  return std::sqrt(kKn / (0.5 * kMass));
}
double zeta(double e) {
  return -std::log(e) / std::sqrt(kPi * kPi + std::log(e) * std::log(e));
}

/// Clipped damping (force >= 0): the spheres separate when kn delta + eta delta' = 0, at
/// omega_d t* = pi - atan(2 zeta sqrt(1 - zeta^2) / (1 - 2 zeta^2)); rebound speed delta'(t*).
double clipped_restitution(double e) {
  const double z = zeta(e), w = omega0(), wd = w * std::sqrt(1 - z * z);
  const double ts = (kPi - std::atan2(2 * z * std::sqrt(1 - z * z), 1 - 2 * z * z)) / wd;
  // delta(t) = (v/wd) exp(-z w t) sin(wd t); velocity ratio = -delta'(t*)/v
  return -std::exp(-z * w * ts) * (std::cos(wd * ts) - z * w / wd * std::sin(wd * ts));
}
} // namespace

// Error of contact duration and restitution against the linear spring-dashpot solution at 20,
// 40 and 80 steps per contact, for every integrator; the table goes to docs/verification.md.
// What theory predicts, and what is asserted (observed order within 0.3 of it on both
// refinements; 0.3 allows the pre-asymptotic term at 20 steps per contact):
//  - e = 1 (no dashpot, force continuous at delta = 0): duration order 2 for all four; velocity
//    Verlet and symplectic Euler (the same positions: leapfrog) restitution order >= 2, AB2 2,
//    thesis-literal forward Euler 1 (it gains energy, see the next test).
//  - e = 0.9: the dashpot force jumps from -eta v to 0 at separation. With the half-step
//    velocity (the other integrators; velocity Verlet with contact.dashpot_velocity =
//    "half-step", as LAMMPS/LIGGGHTS) that makes them first order in e: asserted >= 0.7.
//    Velocity Verlet's predicted dashpot (default; dem/contact.hpp) is second order: >= 1.7.
//  - e = 0.9 with clipped damping: no jump, but the kink where kn delta + eta delta' = 0 falls
//    anywhere in a step, so the error is not monotone; asserted only below 2e-3 at 80 steps
//    per contact for the second-order schemes (checks the closed-form clipped solution).
TEST(Collision, ConvergenceOrders) {
  struct Spec {
    const char* integrator;
    double order_e1;   // restitution order at e = 1
    bool monotone_e09; // e = 0.9 errors fall monotonically (symplectic Euler's two first-order
                       // terms cancel near 20 steps per contact, thesis Euler's duration too)
  };
  const Spec specs[] = {{"velocity-verlet", 2, true},
                        {"adams-bashforth-2", 2, true},
                        {"symplectic-euler", 2, false},
                        {"euler", 1, false}};
  int rank = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  if (rank == 0)
    std::printf("| integrator | case | steps/contact | duration error | restitution error | "
                "wall time [ms] |\n|---|---|---|---|---|---|\n");
  for (const auto& s : specs) {
    for (int variant = 0; variant < 3; ++variant) {
      const double e = variant == 0 ? 1.0 : 0.9;
      const bool clip = variant == 1;
      const double z = zeta(e);
      const double tc = kPi / (omega0() * std::sqrt(1 - z * z)); // damped half period
      const double e_exact = clip ? clipped_restitution(e) : e;
      double err_e[3], err_t[3];
      for (int k = 0; k < 3; ++k) {
        const int n = 20 << k;
        const auto r = collide(s.integrator, e, clip, n, tc);
        err_e[k] = std::abs(r.restitution - e_exact) / e_exact;
        err_t[k] = std::abs(r.duration - tc) / tc;
        if (rank == 0)
          std::printf("| %s | %s | %d | %.3e | %.3e | %.3f |\n", s.integrator,
                      variant == 0 ? "e=1"
                      : clip       ? "e=0.9 clipped"
                                   : "e=0.9",
                      n, err_t[k], err_e[k], 1e3 * r.seconds);
      }
      auto order = [](const double* err) {
        return std::min(std::log2(err[0] / err[1]), std::log2(err[1] / err[2]));
      };
      const std::string tag = std::string(s.integrator) + (variant == 0 ? " e=1" : " e=0.9");
      if (variant == 0) {
        EXPECT_GT(order(err_t), 2 - 0.3) << tag << " duration";
        EXPECT_GT(order(err_e), s.order_e1 - 0.3) << tag << " restitution";
      } else if (variant == 2) {
        const double want = std::string(s.integrator) == "velocity-verlet" ? 2 : 1;
        if (s.monotone_e09 || s.order_e1 == 1)
          EXPECT_GT(order(err_e), want - 0.3) << tag << " restitution";
        else
          EXPECT_LT(*std::max_element(err_e, err_e + 3), 5e-4) << tag << " restitution";
        if (s.monotone_e09)
          EXPECT_GT(order(err_t), 1 - 0.3) << tag << " duration";
        else
          EXPECT_LT(err_t[2], 1e-3) << tag << " duration at 80 steps per contact";
      } else if (s.order_e1 > 1) {
        EXPECT_LT(err_e[2], 2e-3) << tag << " clipped restitution at 80 steps per contact";
      }
    }
  }
}

// Forward Euler (thesis-literal) multiplies the oscillator energy E = m* v^2/2 + kn delta^2/2
// by exactly (1 + w^2 dt^2) per step (physics.md §9.3). With e = 1 the force acts in the
// steps that start at delta >= 0 (S + 1 of them, S = steps ending in contact), so the rebound
// speed ratio is sqrt((1 + w^2 dt^2)^(S+1) - (w delta_f / v_rel)^2), delta_f < 0 the overshoot
// of the last step. This is an identity of the scheme: tolerance 1e-9 (round-off). It also
// shows the gain ~ exp(pi w dt / 2) per contact: 30 % at 20 steps per contact.
TEST(Collision, ThesisEulerGainsEnergyAsPredicted) {
  const double tc = kPi / omega0();
  for (int n : {12, 20, 40}) {
    const auto r = collide("euler", 1.0, false, n, tc);
    const double wdt = omega0() * tc / n;
    const double wd = omega0() * r.final_delta / 0.2;
    const double predicted = std::sqrt(std::pow(1 + wdt * wdt, r.steps_in_contact + 1) - wd * wd);
    EXPECT_GT(r.restitution, 1.0);
    EXPECT_NEAR(r.restitution, predicted, 1e-9 * predicted) << n << " steps per contact";
    EXPECT_NEAR(r.restitution, std::exp(kPi * wdt / 2), 0.05 * r.restitution);
  }
}

// The dt rule of every integrator (config::derive: t_c/10; Adams-Bashforth 2 t_c/40; forward
// Euler t_c/300): a collision run at the largest dt the rule accepts rebounds within 2 % of the
// law's restitution, for e = 1 and e = 0.9. 2 %: forward Euler's gain exp(pi^2 / (2 N)) is
// 1.7 % at N = 300; a restitution error of 2 % is 4 % of the rebound energy, the size of the
// scatter of measured restitution coefficients.
// Without the rule forward Euler at t_c/20 turns e = 0.9 into 1.15 (issue 14).
TEST(Collision, EveryIntegratorIsFaithfulAtItsLargestSafeDt) {
  for (const char* integ : {"velocity-verlet", "adams-bashforth-2", "symplectic-euler", "euler"})
    for (double e : {1.0, 0.9}) {
      auto c = load(two_sphere_case(1e-6, integ, e, false, 0.1));
      const auto d = px::config::derive(c);
      const double z = zeta(e);
      const double tc = kPi / (omega0() * std::sqrt(1 - z * z)); // damped half period
      // derive() uses the undamped pi sqrt(m*/kn): the rule's steps per contact, in tc
      const int n = int(std::floor(tc / d.dt_max));
      const auto r = collide(integ, e, false, n, tc);
      int rank = 0;
      MPI_Comm_rank(MPI_COMM_WORLD, &rank);
      if (rank == 0)
        std::printf("| %s | %.1f | t_c/%d | %d | %.5f | %+.2f %% |\n", integ, e,
                    d.min_steps_per_contact, n, r.restitution, 100 * (r.restitution / e - 1));
      EXPECT_NEAR(r.restitution, e, 0.02 * e) << integ << " e = " << e << ", " << n << " steps";
      if (std::string(integ) == "euler") {
        EXPECT_GE(d.min_steps_per_contact, 300);
        const auto fast = collide(integ, e, false, 20, tc); // what the old t_c/10 rule let by
        EXPECT_GT(fast.restitution, 1.1 * e) << "forward Euler at 20 steps per contact";
      }
    }
}

namespace {
/// Head-on impact from a gap, no gravity, no friction: two spheres approaching at +-v0 along x
/// (`pair`), or one sphere falling at v0 onto the bottom wall. The gap closes after `t_gap`.
std::string impact_case(double dt, bool pair, double t_gap, double e, const std::string& dashpot,
                        double v0) {
  const double c = 5e-3, g = pair ? 2 * v0 * t_gap : v0 * t_gap;
  const std::string place =
      pair ? pxtest::one_sphere(Vec3(c - (kD + g) / 2, c, c), kD, Vec3(v0, 0, 0)) +
                 pxtest::one_sphere(Vec3(c + (kD + g) / 2, c, c), kD, Vec3(-v0, 0, 0))
           : pxtest::one_sphere(Vec3(c, c, kD / 2 + g), kD, Vec3(0, 0, -v0));
  return fmt::format(R"(
[run]
dt = {:.17g}
steps = 1
gravity = [0, 0, 0]
[domain]
size = [0.01, 0.01, 0.01]
[[particles]]
name = "a"
density = {}
diameter = {}
[contact]
dashpot_velocity = "{}"
[contact.particle]
kn = {}
restitution = {}
friction = 0.0
{})",
                     dt, kRho, kD, dashpot, kKn, e, place);
}
} // namespace

// Restitution at 50 steps per contact (issue 16): normal impacts between two spheres and
// against a wall, starting from a gap, for e = 0.3 ... 0.95, five onset times within a step and
// two step sizes (50 and 50.37 steps per damped half period, so that the separation falls at
// other points of a step than the onset). With the predicted dashpot (default) the rebound speed
// ratio is within 0.3 % of e (the issue's target; the scheme is second order, and the error
// found is at most 0.23 % at e = 0.3 in a 1-D model of the same update); with the half-step
// dashpot of LAMMPS/LIGGGHTS it is first order, asserted worse than 1 % at e = 0.3 (the issue's
// finding) so that the comparison stays honest.
TEST(Collision, RestitutionAt50StepsPerContactFromAGap) {
  int rank = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  const double v0 = 0.1;
  if (rank == 0)
    std::printf("| body | e | dashpot | worst error over 10 impacts | mean error "
                "|\n|---|---|---|---|---|\n");
  for (bool pair : {true, false})
    for (double e : {0.3, 0.5, 0.7, 0.9, 0.95})
      for (const char* dashpot : {"predicted", "half-step"}) {
        const double z = zeta(e);
        const double ms = pair ? 0.5 * kMass : kMass; // m*: the wall has infinite mass
        const double tc = kPi / (std::sqrt(kKn / ms) * std::sqrt(1 - z * z));
        double worst = 0, sum = 0;
        int runs = 0;
        for (double per : {50.0, 50.37})
          for (double phase : {0.05, 0.25, 0.45, 0.65, 0.85}) {
            const double dt = tc / per;
            const auto c = load(impact_case(dt, pair, (phase + 2) * dt, e, dashpot, v0));
            px::dem::Engine eng(MPI_COMM_WORLD, c, true);
            eng.setup();
            // gap closes after 2 + phase steps; contact tc; then free flight: 3 tc is ample
            for (int n = 0; n < int(3 * per) + 3; ++n) eng.step();
            const auto a = state_of(eng, 0, MPI_COMM_WORLD);
            const double ratio =
                pair ? (state_of(eng, 1, MPI_COMM_WORLD).v[0] - a.v[0]) / (2 * v0) : a.v[2] / v0;
            const double err = std::abs(ratio - e) / e;
            worst = std::max(worst, err), sum += err, ++runs;
          }
        if (rank == 0)
          std::printf("| %s | %.2f | %s | %.3f %% | %.3f %% |\n", pair ? "pair" : "wall", e,
                      dashpot, 100 * worst, 100 * sum / runs);
        if (std::string(dashpot) == "predicted") {
          EXPECT_LT(worst, 3e-3) << (pair ? "pair" : "wall") << " e = " << e;
        } else if (e == 0.3) {
          EXPECT_GT(worst, 1e-2) << "half-step dashpot, " << (pair ? "pair" : "wall");
        }
      }
}

namespace {
std::string wall_case(double dt, const Vec3& pos, const Vec3& vel, double e, double mu, bool clip,
                      double gz, double zeta_t, int steps) {
  return fmt::format(R"(
[run]
dt = {}
steps = {}
gravity = [0, 0, {}]
[domain]
size = [0.01, 0.01, 0.05]
[[particles]]
name = "a"
density = {}
diameter = {}
[contact]
clip_attractive_damping = {}
[contact.particle]
kn = {}
restitution = {}
friction = {}
tangential_damping_ratio = {}
[[placement]]
method = "lattice"
count = 1
spacing = 1.0
region_lo = [{}, {}, {}]
region_hi = [{}, {}, {}]
velocity = [{}, {}, {}]
)",
                     dt, steps, gz, kRho, kD, clip, kKn, e, mu, zeta_t, pos[0] - kD / 2,
                     pos[1] - kD / 2, pos[2] - kD / 2, pos[0] + kD / 2, pos[1] + kD / 2,
                     pos[2] + kD / 2, vel[0], vel[1], vel[2]);
}
} // namespace

// The wall overlap of diagnostics.csv (Stats::max_wall_overlap, issue 16 item 9): a sphere at
// rest on the bottom wall sinks to delta = m g / kn; after 40 contact times with e = 0.5 the
// oscillation has decayed by exp(-zeta w t) ~ 1e-11, so the ratio delta / d is exact to 1e-6.
TEST(WallOverlap, RestingSphereSinksByItsWeightOverKn) {
  const double tc = kPi * std::sqrt(kMass / kKn), dt = tc / 40;
  const auto c =
      load(wall_case(dt, Vec3(0.005, 0.005, kD / 2), Vec3::Zero(), 0.5, 0.3, false, -9.81, 0.0, 1));
  px::dem::Engine eng(MPI_COMM_WORLD, c, true);
  eng.setup();
  for (int n = 0; n < 40 * 40; ++n) eng.step();
  const auto s = eng.stats();
  const double expect = kMass * 9.81 / kKn / kD;
  EXPECT_NEAR(s.max_wall_overlap, expect, 1e-6 * expect);
  EXPECT_EQ(s.wall_contacts, 1.0);
  EXPECT_EQ(s.max_overlap, 0.0); // no pair
}

// A sphere dropped on the bottom wall rebounds to e^2 of its previous height. Tolerance 1 %
// on each of three rebounds: the contact takes 1/800 of a flight, gravity during contact
// changes the rebound speed by ~ g/(omega v) = 1e-3, and velocity Verlet with the dashpot's
// force jump at separation errs by ~ zeta omega dt = 1e-3 at 100 steps per contact.
TEST(Bounce, ReboundHeightSeries) {
  const double e = 0.9, h0 = 0.01;
  const double tc = kPi * std::sqrt(kMass / kKn);
  const double dt = tc / 100;
  const auto c = load(
      wall_case(dt, Vec3(0.005, 0.005, kD / 2 + h0), Vec3::Zero(), e, 0.0, false, -9.81, 0.0, 1));
  px::dem::Engine eng(MPI_COMM_WORLD, c, true);
  eng.setup();
  double last_vz = 0, h = h0;
  int bounces = 0;
  for (long n = 0; n < 2000000 && bounces < 3; ++n) {
    eng.step();
    const auto s = state_of(eng, 0, MPI_COMM_WORLD);
    if (last_vz > 0 && s.v[2] <= 0) { // apex
      ++bounces;
      const double apex = s.x[2] - kD / 2;
      EXPECT_NEAR(apex / h, e * e, 0.01 * e * e) << "bounce " << bounces;
      int rank = 0;
      MPI_Comm_rank(MPI_COMM_WORLD, &rank);
      if (rank == 0)
        std::printf("bounce %d: h/h_prev = %.6f (e^2 = %.6f, error %.2e)\n", bounces, apex / h,
                    e * e, std::abs(apex / h - e * e) / (e * e));
      h = apex;
    }
    last_vz = s.v[2];
  }
  EXPECT_EQ(bounces, 3);
}

// Oblique impact that slides throughout the contact: the tangential impulse is mu times the
// normal impulse (clipped damping, so |F_n| = F_n and the normal impulse is m dv_z):
// dv_x = -mu dv_z, d omega_y = 5/2 mu dv_z / r. The Coulomb cap is applied at every step, so
// the only error is round-off and the first step's spring build-up: tolerance 1e-6 relative.
TEST(ObliqueImpact, SlidingRegimeMatchesCoulombImpulse) {
  const double tc = kPi * std::sqrt(kMass / kKn), dt = tc / 50;
  const double u0 = 1.0, v0 = 0.1, mu = 0.3;
  const auto c =
      load(wall_case(dt, Vec3(0.002, 0.005, kD / 2), Vec3(u0, 0, -v0), 0.9, mu, true, 0.0, 0.0, 1));
  px::dem::Engine eng(MPI_COMM_WORLD, c, true);
  eng.setup();
  for (int n = 0; n < 200; ++n) eng.step();
  const auto s = state_of(eng, 0, MPI_COMM_WORLD);
  ASSERT_GT(s.x[2], kD / 2); // left the wall
  const double dvz = s.v[2] + v0;
  const double r = kD / 2;
  EXPECT_NEAR(s.v[0], u0 - mu * dvz, 1e-6 * u0);
  int rank = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  if (rank == 0)
    std::printf("sliding impact: v_x error %.2e, omega_y error %.2e (relative)\n",
                std::abs(s.v[0] - (u0 - mu * dvz)) / u0,
                std::abs(s.w[1] - 2.5 * mu * dvz / r) / (2.5 * mu * dvz / r));
  EXPECT_NEAR(s.w[1], 2.5 * mu * dvz / r, 1e-6 * 2.5 * mu * dvz / r);
  // and it really slid: the contact point still moves forward at separation
  EXPECT_GT(s.v[0] - r * s.w[1], 0.0);
}

// Sticking regime, e = 1, no tangential damping, kt = 2/7 kn: the tangential contact-point
// oscillator (mass 2m/7) has the normal period, so the contact-point velocity reverses exactly
// (v_tc' = -v_tc) while |F_t|/|F_n| = (kt/kn) v_tc/v_n = 1/7 < mu stays below the slip limit.
// Velocity Verlet, 50 steps per contact: O(dt^2) error ~ (pi/50)^2 = 0.4 %, tolerance 1 %.
TEST(ObliqueImpact, StickingRegimeMatchesTangentialSpring) {
  const double tc = kPi * std::sqrt(kMass / kKn), dt = tc / 50;
  const double u0 = 0.05, v0 = 0.1, r = kD / 2;
  const auto c = load(
      wall_case(dt, Vec3(0.002, 0.005, kD / 2), Vec3(u0, 0, -v0), 1.0, 0.3, false, 0.0, 0.0, 1));
  px::dem::Engine eng(MPI_COMM_WORLD, c, true);
  eng.setup();
  for (int n = 0; n < 200; ++n) eng.step();
  const auto s = state_of(eng, 0, MPI_COMM_WORLD);
  const double jt = (2.0 / 7.0) * kMass * (-2 * u0); // tangential impulse
  EXPECT_NEAR(s.v[0], u0 + jt / kMass, 0.01 * u0);
  EXPECT_NEAR(s.w[1], -r * jt / (0.4 * kMass * r * r),
              0.01 * std::abs(r * jt / (0.4 * kMass * r * r)));
  EXPECT_NEAR(s.v[0] - r * s.w[1], -u0, 0.01 * u0);
  int rank = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  if (rank == 0)
    std::printf("sticking impact: v_x error %.2e, contact-point velocity error %.2e (relative to "
                "u0)\n",
                std::abs(s.v[0] - (u0 + jt / kMass)) / u0, std::abs(s.v[0] - r * s.w[1] + u0) / u0);
  EXPECT_NEAR(s.v[2], v0, 0.01 * v0); // e = 1
}

// e = 1 and no friction: total energy (kinetic + spring) is conserved by velocity Verlet up to
// a bounded oscillation of relative size ~ (omega dt)^2 / 8 inside contacts plus a small error
// per contact onset/end. Over 20000 steps (~ 3000 collisions) at 50 steps per contact the drift
// stays below 1e-3 of the total (bound from the 20/40/80 convergence: per-collision error
// < 1e-6 for this integrator).
namespace {
/// An elastic frictionless gas of 500 spheres in a 12 mm box at 50 steps per contact; `domain`
/// adds keys to [domain] (and may open [parallel]), `velocity` the lattice's drift.
std::string elastic_gas(const std::string& domain, const std::string& velocity) {
  const double tc = kPi * std::sqrt(0.5 * kMass / kKn), dt = tc / 50;
  return fmt::format(R"(
[run]
dt = {}
steps = 1
gravity = [0, 0, 0]
[domain]
size = [0.012, 0.012, 0.012]
{}
[[particles]]
name = "a"
density = {}
diameter = {}
[contact.particle]
kn = {}
restitution = 1.0
friction = 0.0
[[placement]]
method = "lattice"
count = 500
spacing = 1.3
velocity = {}
velocity_jitter = 0.2
)",
                     dt, domain, kRho, kD, kKn, velocity);
}
} // namespace

TEST(EnergyConservation, ElasticFrictionlessGas) {
  const std::string text = elastic_gas("", "[0, 0, 0]");
  const auto c = load(text);
  px::dem::Engine eng(MPI_COMM_WORLD, c, true);
  eng.setup();
  const auto s0 = eng.stats();
  const double e0 = s0.ke_trans + s0.ke_rot + s0.potential;
  double worst = 0;
  for (int n = 1; n <= 20000; ++n) {
    eng.step();
    if (n % 1000 == 0) {
      const auto s = eng.stats();
      worst = std::max(worst, std::abs(s.ke_trans + s.ke_rot + s.potential - e0) / e0);
    }
  }
  RecordProperty("max_relative_energy_error", fmt::format("{:.3e}", worst));
  std::printf("elastic gas: max |E - E0| / E0 over 20000 steps = %.3e\n", worst);
  EXPECT_LT(worst, 1e-3);
}

// A fully periodic box (issue 16, item 8): the same elastic gas with every axis periodic, split
// along z at 2 ranks, so particles and their contacts cross the periodic z boundary and the rank
// boundary. No walls: the momentum is conserved to round-off (pair forces are equal and
// opposite; tolerance 1e-12 of sum m |v|) and the energy as in the walled box (1e-3); no
// particle is lost.
TEST(EnergyConservation, FullyPeriodicGasConservesMomentum) {
  const std::string text =
      elastic_gas("periodic = [true, true, true]\n[parallel]\nranks = [1, 1, 0]", "[0.05, 0, 0.3]");
  const auto c = load(text);
  px::dem::Engine eng(MPI_COMM_WORLD, c, true);
  eng.setup();
  const auto s0 = eng.stats();
  const double e0 = s0.ke_trans + s0.ke_rot + s0.potential;
  const double p_scale = 500 * kMass * 0.5; // sum m |v|, |v| ~ 0.3-0.5 m/s
  double worst_e = 0, worst_p = 0;
  for (int n = 1; n <= 10000; ++n) {
    eng.step();
    if (n % 1000 == 0) {
      const auto s = eng.stats();
      worst_e = std::max(worst_e, std::abs(s.ke_trans + s.ke_rot + s.potential - e0) / e0);
      for (int k = 0; k < 3; ++k)
        worst_p = std::max(worst_p, std::abs(s.momentum[k] - s0.momentum[k]) / p_scale);
      ASSERT_EQ(s.n, 500);
      EXPECT_EQ(s.wall_contacts, 0.0);
    }
  }
  std::printf("fully periodic gas: max |E - E0| / E0 = %.3e, max |P - P0| / sum m|v| = %.3e\n",
              worst_e, worst_p);
  EXPECT_LT(worst_e, 1e-3);
  EXPECT_LT(worst_p, 1e-12);
}

// A polydisperse bed with size ratio 5 (0.4-2 mm, uniform in d) settles under gravity without
// a watchdog firing, conserves the particle count and ends with small overlaps.
TEST(Polydisperse, SizeRatioFiveBedRuns) {
  const std::string text = R"(
[run]
dt = 1.5e-6
steps = 1
[domain]
size = [0.02, 0.02, 0.04]
[[particles]]
name = "mix"
density = 2500.0
size_distribution = "uniform"
d_min = 0.4e-3
d_max = 2.0e-3
[contact.particle]
kn = 1000.0
restitution = 0.8
friction = 0.3
[[placement]]
method = "lattice"
count = 700
spacing = 1.05
jitter = 0.5
velocity = [0, 0, -0.5]
)";
  const auto c = load(text);
  px::dem::Engine eng(MPI_COMM_WORLD, c, true);
  eng.setup();
  for (int n = 0; n < 40000; ++n) eng.step();
  const auto s = eng.stats();
  std::printf("polydisperse bed: %g contacts, largest overlap %.3g d, KE %.3g J\n", s.contacts,
              s.max_overlap, s.ke_trans);
  EXPECT_EQ(s.n, 700);
  EXPECT_GT(s.contacts, 100); // the bed has formed contacts
  EXPECT_LT(s.max_overlap, 0.05);
}

// ---- watchdogs: each fires with its message on a crafted state ------------------------------
namespace {
std::string failure_of(const std::string& text, void (*craft)(px::dem::Engine&), int steps) {
  const auto c = load(text);
  px::dem::Engine eng(MPI_COMM_WORLD, c, true);
  try {
    eng.setup();
    if (craft) craft(eng);
    for (int n = 0; n < steps; ++n) eng.step();
  } catch (const px::RuntimeFailure& e) {
    return e.what();
  }
  return "(no failure)";
}
} // namespace

TEST(Watchdog, NonFiniteState) {
  const std::string m = failure_of(
      two_sphere_case(2e-6, "velocity-verlet", 0.9, false, 0.1),
      [](px::dem::Engine& e) {
        auto& p = e.particles();
        for (std::size_t i = 0; i < p.n_owned; ++i)
          if (p.id[i] == 1) p.v[i][1] = std::nan("");
      },
      5);
  EXPECT_NE(m.find("particle 1 has a non-finite position or velocity"), std::string::npos) << m;
  EXPECT_NE(m.find("contact time t_c"), std::string::npos) << m;
}

TEST(Watchdog, OverlapTooLarge) {
  // kn = 1000 N/m and 10 m/s impacts: the expected overlap v sqrt(m*/kn) is 0.8 d.
  const std::string m =
      failure_of(two_sphere_case(2e-6, "velocity-verlet", 0.9, false, 5.0), nullptr, 100);
  EXPECT_NE(m.find("exceeds watchdog.max_overlap"), std::string::npos) << m;
  EXPECT_NE(m.find("between particle 0 and 1"), std::string::npos) << m;
  EXPECT_NE(m.find("safe dt"), std::string::npos) << m;
  // dt = 2e-6 s is t_c/40: the rule holds, so the message names the spring (issue 16, item 9):
  // 10 % of 1 mm needs >= 1e-4 m sqrt(kn/m*) = 3.9 m/s; the impact is 10 m/s, so the speed
  // named lies between the two
  EXPECT_NE(m.find("the spring is too soft for the impact, not dt"), std::string::npos) << m;
  const auto at = m.find("needs an impact at >= ");
  ASSERT_NE(at, std::string::npos) << m;
  const double v = std::stod(m.substr(at + 22));
  EXPECT_GE(v, 3.9) << m;
  EXPECT_LE(v, 10.0) << m;
  // the same impact at t_c/8 (below the rule's 10 steps) names dt first
  const std::string m2 =
      failure_of(two_sphere_case(1e-5, "velocity-verlet", 0.9, false, 5.0), nullptr, 100);
  EXPECT_NE(m2.find("Likely cause: dt too large for the stiffness"), std::string::npos) << m2;
}

TEST(Watchdog, ParticleLeavesColumn) {
  std::string text =
      wall_case(2e-6, Vec3(0.005, 0.005, 0.048), Vec3(0, 0, 3.0), 0.9, 0.3, false, -9.81, 0.0, 1);
  text.replace(text.find("[domain]"), 8, "[domain]\ntop_wall = false");
  const std::string m = failure_of(text, nullptr, 2000);
  EXPECT_NE(m.find("particle 0 left the column"), std::string::npos) << m;
  EXPECT_NE(m.find("top is open"), std::string::npos) << m;
}

// ---- timeline: gravity events --------------------------------------------------------------

// One free sphere (no contact, far from the walls) under g_k(t) = -1 m/s^2, then a linear event
// -1 + 50 tau on [0.01, 0.03] s (up to 0), then held at 0; velocity Verlet, dt = 1e-5 s, along
// each axis k. Velocity Verlet gives v_{n+1} = v_n + dt/2 (g(t_n) + g(t_{n+1})), the trapezoidal
// rule, which is exact for a g(t) that is linear between steps (the kinks fall on step times):
// the final velocity is the analytic integral of g, to round-off (~1e-16 per step of 5000 on
// 0.02 m/s: asserted to 1e-12 m/s). Positions: x_{n+1} = x_n + dt v_n + dt^2/2 g(t_n) misses
// dt^3/6 g' per step of the ramp, so x_N = X(T) - (end - start) dt^2 p2 / 6 exactly (1.7e-11 m
// here, asserted to 1e-12 m, so the test also tells a wrong evaluation time of g apart).
TEST(Timeline, FreeParticleFollowsGravityEvent) {
  const double dt = 1e-5, t0 = 0.01, t1 = 0.03, T = 0.05, p2 = 50.0, g0 = -1.0;
  for (int k = 0; k < 3; ++k) {
    SCOPED_TRACE(fmt::format("axis {}", "xyz"[k]));
    Vec3 g(0, 0, 0);
    g[k] = g0;
    const auto c = load(fmt::format(R"(
[run]
dt = {}
end_time = {}
gravity = [{}, {}, {}]
[domain]
size = [0.1, 0.1, 0.1]
[[particles]]
name = "a"
density = {}
diameter = {}
[contact.particle]
kn = 100.0
restitution = 0.9
friction = 0.3
[[placement]]
method = "lattice"
count = 1
spacing = 1.0
region_lo = [0.0495, 0.0495, 0.0495]
region_hi = [0.0505, 0.0505, 0.0505]
[[timeline]]
parameter = "gravity_{}"
type = "linear"
start = {}
end = {}
parameters = [{}, {}]
)",
                                    dt, T, g[0], g[1], g[2], kRho, kD, "xyz"[k], t0, t1, g0, p2));
    px::dem::Engine eng(MPI_COMM_WORLD, c, true);
    eng.setup();
    for (std::int64_t n = 0; n < c.run.steps; ++n) eng.step();
    const auto s = state_of(eng, 0, MPI_COMM_WORLD);
    ASSERT_TRUE(s.found);
    // analytic: V(t0) = g0 t0, V(t1) = V(t0) + g0 L + p2 L^2 / 2 (L = t1 - t0), held after
    const double L = t1 - t0;
    const double v0 = g0 * t0, v1 = v0 + g0 * L + 0.5 * p2 * L * L;
    const double x0 = 0.5 * g0 * t0 * t0;
    const double x1 = x0 + v0 * L + 0.5 * g0 * L * L + p2 * L * L * L / 6;
    const double X = x1 + v1 * (T - t1);
    EXPECT_NEAR(s.v[k], v1, 1e-12);
    EXPECT_NEAR(s.x[k] - 0.05, X - L * dt * dt * p2 / 6, 1e-12);
    for (int j = 0; j < 3; ++j) {
      if (j != k) {
        EXPECT_EQ(s.v[j], 0.0);
      }
    }
  }
}
