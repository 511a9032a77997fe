// The contact laws beyond the linear spring-dashpot (issue 16, item 7): Hertz-Mindlin with
// Tsuji damping and the rolling resistance, against closed forms. Every test drives the real
// time loop (Engine::step) on MPI_COMM_WORLD, so it runs unchanged at 1 and 2 ranks.
#include "../support.hpp"
#include "../test_util.hpp"
#include "px/config/hertz.hpp"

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
constexpr double kD = 1e-3, kRho = 2500.0, kE = 5e6, kNu = 0.25, kKn = 1000.0;
const double kMass = kRho * kPi * kD * kD * kD / 6;
/// like materials: E* = E / (2 (1 - nu^2)); a wall of the same material likewise
const double kEstar = kE / (2 * (1 - kNu * kNu));

int rank() {
  int r = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &r);
  return r;
}

std::string one_sphere(double x, double y, double z, const Vec3& v) {
  return pxtest::one_sphere(Vec3(x, y, z), kD, v);
}

/// A case with one type of 1 mm glass-density spheres; `law` the [contact.particle] keys
/// beyond restitution and friction; hertz: E = 5 MPa, nu = 0.25.
std::string law_case(bool hertz, double dt, double gz, double e, double mu, double mu_r,
                     const std::string& dashpot, bool clip, const std::string& placements) {
  return fmt::format(R"(
[run]
dt = {:.17g}
steps = 1
gravity = [0, 0, {}]
[domain]
size = [0.01, 0.01, 0.01]
[[particles]]
name = "a"
density = {}
diameter = {}
{}
[contact]
model = "{}"
dashpot_velocity = "{}"
clip_attractive_damping = {}
[contact.particle]
{}
restitution = {}
friction = {}
rolling_friction = {}
{})",
                     dt, gz, kRho, kD,
                     hertz ? fmt::format("youngs_modulus = {}\npoisson_ratio = {}", kE, kNu) : "",
                     hertz ? "hertz-mindlin" : "linear", dashpot, clip,
                     hertz ? "" : fmt::format("kn = {}", kKn), e, mu, mu_r, placements);
}

/// The damped Hertz impact at speed v between bodies of m*, R* (config/hertz.hpp): duration [s]
/// and largest overlap [m].
std::pair<double, double> hertz_scales(double ms, double rs, double e, double v, bool clip) {
  const double K = 4.0 / 3.0 * kEstar * std::sqrt(rs);
  const auto h = px::config::hertz_impact(px::config::tsuji_alpha(e, clip), clip);
  const double d0 = px::config::hertz_overlap_scale(ms, K, v);
  return {h.duration * d0 / v, h.max_overlap * d0};
}
} // namespace

// Hertz-Mindlin restitution (issue 16, items 6 and 7): normal impacts from a gap between two
// spheres and against a wall, e = 0.3 ... 0.95, impact speeds 0.02 and 1 m/s (the Tsuji
// dashpot makes e independent of the speed: this is the check), five onset times in a step,
// 50 steps per damped contact at that speed. Asserted: the rebound ratio within 0.3 % of e with
// the predicted dashpot (the issue's target for the linear law, held by Hertz too), and the
// largest overlap within 0.5 % of the scaled solution (sampled once a step: the peak is flat to
// (pi / 50)^2 / 8 = 0.05 %; the rest is the dashpot's first-step error). Also with the force
// clipped at zero (its own alpha, config/hertz.hpp), and the half-step dashpot printed for
// comparison.
TEST(Hertz, RestitutionAndPeakOverlapAt50StepsPerContact) {
  if (rank() == 0)
    std::printf("| body | e | v0 [m/s] | dashpot | worst rebound error | worst peak-overlap error "
                "|\n|---|---|---|---|---|---|\n");
  for (bool pair : {true, false})
    for (double e : {0.3, 0.5, 0.7, 0.9, 0.95})
      for (double v0 : {0.02, 1.0})
        for (const char* dashpot : {"predicted", "half-step", "predicted+clip"}) {
          const bool clip = std::string(dashpot) == "predicted+clip";
          const double ms = pair ? 0.5 * kMass : kMass, rs = pair ? kD / 4 : kD / 2;
          const auto [tc, dmax] = hertz_scales(ms, rs, e, pair ? 2 * v0 : v0, clip);
          const double dt = tc / 50;
          double worst = 0, worst_peak = 0;
          for (double phase : {0.05, 0.25, 0.45, 0.65, 0.85}) {
            const double t_gap = (phase + 2) * dt, c = 5e-3;
            const double g = pair ? 2 * v0 * t_gap : v0 * t_gap;
            const std::string place = pair ? one_sphere(c - (kD + g) / 2, c, c, Vec3(v0, 0, 0)) +
                                                 one_sphere(c + (kD + g) / 2, c, c, Vec3(-v0, 0, 0))
                                           : one_sphere(c, c, kD / 2 + g, Vec3(0, 0, -v0));
            const auto cs =
                load(law_case(true, dt, 0, e, 0, 0, clip ? "predicted" : dashpot, clip, place));
            px::dem::Engine eng(MPI_COMM_WORLD, cs, true);
            eng.setup();
            double peak = 0;
            for (int n = 0; n < 150; ++n) {
              eng.step();
              const auto a = state_of(eng, 0, MPI_COMM_WORLD);
              const double delta =
                  pair ? kD - (state_of(eng, 1, MPI_COMM_WORLD).x - a.x).norm() : kD / 2 - a.x[2];
              peak = std::max(peak, delta);
            }
            const auto a = state_of(eng, 0, MPI_COMM_WORLD);
            const double ratio =
                pair ? (state_of(eng, 1, MPI_COMM_WORLD).v[0] - a.v[0]) / (2 * v0) : a.v[2] / v0;
            worst = std::max(worst, std::abs(ratio - e) / e);
            worst_peak = std::max(worst_peak, std::abs(peak - dmax) / dmax);
          }
          if (rank() == 0)
            std::printf("| %s | %.2f | %.2f | %s | %.3f %% | %.3f %% |\n", pair ? "pair" : "wall",
                        e, v0, dashpot, 100 * worst, 100 * worst_peak);
          if (std::string(dashpot) != "half-step") {
            EXPECT_LT(worst, 3e-3) << (pair ? "pair" : "wall") << " e = " << e << " v0 = " << v0;
            EXPECT_LT(worst_peak, 5e-3) << (pair ? "pair" : "wall") << " e = " << e;
          }
        }
}

namespace {
/// One sphere on the bottom wall at (x, y, z) with velocity v, gravity g.
std::string wall_case(bool hertz, double dt, double e, double mu, double mu_r, const Vec3& x,
                      const Vec3& v, bool clip = false) {
  return law_case(hertz, dt, -9.81, e, mu, mu_r, "predicted", clip,
                  one_sphere(x[0], x[1], x[2], v));
}
double wall_tc(bool hertz, double e, double v) {
  return hertz ? hertz_scales(kMass, kD / 2, e, v, false).first : kPi * std::sqrt(kMass / kKn);
}
} // namespace

// A Hertz sphere at rest on the wall carries its weight: m g = K delta^{3/2}, K = 4/3 E*
// sqrt(r). After 40 contact times at e = 0.5 the rebounds have died out; the predicted dashpot
// keeps a resting contact exact (vn = dvn = 0), so the overlap matches to 1e-6.
TEST(Hertz, RestingSphereCarriesItsWeight) {
  const double K = 4.0 / 3.0 * kEstar * std::sqrt(kD / 2);
  const double expect = std::pow(kMass * 9.81 / K, 2.0 / 3.0);
  const double tc = wall_tc(true, 0.5, 0.01), dt = tc / 40;
  const auto c = load(wall_case(true, dt, 0.5, 0.3, 0, Vec3(0.005, 0.005, kD / 2), Vec3::Zero()));
  px::dem::Engine eng(MPI_COMM_WORLD, c, true);
  eng.setup();
  for (int n = 0; n < 40 * 40 * 4; ++n) eng.step();
  const auto s = eng.stats();
  EXPECT_NEAR(s.max_wall_overlap * kD, expect, 1e-6 * expect);
  if (rank() == 0)
    std::printf("resting Hertz sphere: overlap %.6g m, (m g / K)^(2/3) = %.6g m\n",
                s.max_wall_overlap * kD, expect);
}

// An oblique Hertz impact that slides throughout (clipped, so |F_n| = F_n): the tangential
// impulse is mu times the normal one, dv_x = -mu dv_z and d omega_y = 5/2 mu dv_z / r, whatever
// the normal law (the Coulomb cap acts at every step): tolerance 1e-6 relative, as the linear
// law's test (test_dem_physics.cpp).
TEST(Hertz, SlidingImpactMatchesCoulombImpulse) {
  const double u0 = 1.0, v0 = 0.1, mu = 0.3, r = kD / 2;
  const double dt = wall_tc(true, 0.9, v0) / 50;
  std::string text = wall_case(true, dt, 0.9, mu, 0, Vec3(0.002, 0.005, kD / 2 + 2.3 * v0 * dt),
                               Vec3(u0, 0, -v0), true);
  text.replace(text.find("gravity = [0, 0, -9.81]"), 23, "gravity = [0, 0, 0]");
  const auto c = load(text);
  px::dem::Engine eng(MPI_COMM_WORLD, c, true);
  eng.setup();
  for (int n = 0; n < 200; ++n) eng.step();
  const auto s = state_of(eng, 0, MPI_COMM_WORLD);
  ASSERT_GT(s.x[2], kD / 2);      // left the wall
  const double dvz = s.v[2] + v0; // normal impulse / m
  ASSERT_GT(dvz, 1.5 * v0);       // it bounced (e = 0.9)
  EXPECT_NEAR(s.v[0], u0 - mu * dvz, 1e-6 * u0);
  EXPECT_NEAR(s.w[1], 2.5 * mu * dvz / r, 1e-6 * 2.5 * mu * dvz / r);
  EXPECT_GT(s.v[0] - r * s.w[1], 0.0); // it slid to the end
}

// Rolling resistance (constant directional torque mu_r r |F_n|): a sphere rolling without slip
// on the wall decelerates at a = 5/7 mu_r g (m a = F, I a / r = -r F - mu_r r m g, I = 2/5 m r^2)
// and stops after v0^2 / (2 a); then it stays put (the torque is capped at I |w| / dt, so it
// stops the rotation instead of reversing it). Both laws. Tolerance 0.1 % on the distance: the
// lever arm is r by the model's definition, so what is left are the tangential spring's load-up
// at the start, a few contact times against a roll of 400 (measured: below 0.001 %).
TEST(Rolling, SphereOnWallStopsAfterFiveSeventhsMuRG) {
  const double v0 = 0.05, mu_r = 0.1, r = kD / 2, g = 9.81;
  const double a = 5.0 / 7.0 * mu_r * g, dist = v0 * v0 / (2 * a), t_stop = v0 / a;
  for (bool hertz : {false, true}) {
    const double dt = wall_tc(hertz, 0.5, 0.01) / 50;
    // start at the resting overlap so that the normal load is m g from the start
    const double delta =
        hertz ? std::pow(kMass * g / (4.0 / 3.0 * kEstar * std::sqrt(r)), 2. / 3) : kMass * g / kKn;
    const auto c =
        load(wall_case(hertz, dt, 0.5, 0.5, mu_r, Vec3(0.002, 0.005, r), Vec3(v0, 0, 0)));
    px::dem::Engine eng(MPI_COMM_WORLD, c, true);
    eng.setup();
    auto& p = eng.particles(); // roll without slip from the start: w_y = v0 / r
    for (std::size_t i = 0; i < p.n_owned; ++i) p.w[i] = Vec3(0, v0 / r, 0), p.x[i][2] = r - delta;
    const int steps = int(1.5 * t_stop / dt);
    double x_stop = 0;
    for (int n = 0; n < steps; ++n) {
      eng.step();
      if (n == int(1.2 * t_stop / dt)) x_stop = state_of(eng, 0, MPI_COMM_WORLD).x[0];
    }
    const auto s = state_of(eng, 0, MPI_COMM_WORLD);
    const double travelled = x_stop - 0.002;
    if (rank() == 0)
      std::printf("%s: rolled %.6g m (v0^2 / (2 5/7 mu_r g) = %.6g m, error %.3f %%); after "
                  "stopping |v| = %.3g m/s, |w| = %.3g 1/s, creep %.3g m\n",
                  hertz ? "hertz-mindlin" : "linear", travelled, dist,
                  100 * (travelled - dist) / dist, s.v.norm(), s.w.norm(), s.x[0] - x_stop);
    EXPECT_NEAR(travelled, dist, 1e-3 * dist) << (hertz ? "hertz" : "linear");
    // at rest: no creep over 0.3 t_stop (1e-3 of the distance) and no spin left
    EXPECT_LT(std::abs(s.x[0] - x_stop), 1e-3 * dist);
    EXPECT_LT(s.w.norm() * r, 1e-3 * v0);
  }
}

// Rolling resistance between two particles: a head-on impact (no friction) of spheres spinning
// about y in opposite senses. The torques are equal and opposite, so w_a + w_b is conserved, and
// the relative spin falls by 2 mu_r R* J / I with J = m |dv| the normal impulse (as long as the
// cap does not stop it): both exact to round-off whatever the time step (the torque is
// mu_r R* |F_n| at every step and J sums the same F_n; clipped, so that |F_n| = F_n: an
// unclipped dashpot pulls at the end, which the torque's |F_n| counts and J does not, 6.7 %
// here). Both laws.
TEST(Rolling, PairTorquesAreOppositeAndScaleWithTheImpulse) {
  const double v0 = 0.1, w0 = 200.0, mu_r = 0.05, I = 0.4 * kMass * kD * kD / 4;
  for (bool hertz : {false, true}) {
    const double dt = (hertz ? hertz_scales(0.5 * kMass, kD / 4, 0.5, 2 * v0, false).first
                             : kPi * std::sqrt(0.5 * kMass / kKn)) /
                      50;
    const double c = 5e-3, g = 2 * v0 * 2.3 * dt;
    std::string text = law_case(hertz, dt, 0, 0.5, 0.0, mu_r, "predicted", true,
                                one_sphere(c - (kD + g) / 2, c, c, Vec3(v0, 0, 0)) +
                                    one_sphere(c + (kD + g) / 2, c, c, Vec3(-v0, 0, 0)));
    const auto cs = load(text);
    px::dem::Engine eng(MPI_COMM_WORLD, cs, true);
    eng.setup();
    auto& p = eng.particles();
    for (std::size_t i = 0; i < p.n_owned; ++i) p.w[i] = Vec3(0, p.id[i] == 0 ? w0 : -w0, 0);
    for (int n = 0; n < 150; ++n) eng.step();
    const auto a = state_of(eng, 0, MPI_COMM_WORLD), b = state_of(eng, 1, MPI_COMM_WORLD);
    const double J = kMass * (v0 - a.v[0]); // normal impulse on a
    const double drop = 2 * mu_r * (kD / 4) * J / I;
    if (rank() == 0)
      std::printf("%s pair: w_a + w_b = %.3g 1/s, relative spin fell by %.8g 1/s (2 mu_r R* J / "
                  "I = %.8g)\n",
                  hertz ? "hertz-mindlin" : "linear", a.w[1] + b.w[1], 2 * w0 - (a.w[1] - b.w[1]),
                  drop);
    ASSERT_GT(J, 1.4 * kMass * v0); // it bounced (e = 0.5)
    EXPECT_NEAR(a.w[1] + b.w[1], 0.0, 1e-9 * w0);
    EXPECT_NEAR(2 * w0 - (a.w[1] - b.w[1]), drop, 1e-6 * drop);
    EXPECT_LT(drop, w0); // the cap never acted
  }
}
