// Contact kernels and size sampling against formulas.
#include "laws.hpp"
#include "px/config/hertz.hpp"
#include "px/dem/contact.hpp"
#include "px/dem/neighbor.hpp"
#include "px/dem/placement.hpp"

#include <cmath>
#include <cstdio>
#include <gtest/gtest.h>
#include <numbers>

using namespace px;

namespace {
dem::LawCoeffs law(double kn, double e, double mu) {
  return pxtest::linear_law(kn, e, mu);
}
} // namespace

TEST(Kernels, NormalForceSpringAndDashpot) {
  const auto L = law(1000.0, 0.9, 0.3);
  Vec3 shear = Vec3::Zero();
  dem::ContactOut out;
  const double r = 5e-4, m = 1e-6, delta = 1e-5;
  // i at origin, j on +x, approaching: v_i = +0.1, v_j = 0
  ASSERT_TRUE(dem::pair_contact<false>(
      L, Vec3(0, 0, 0), Vec3(2 * r - delta, 0, 0), Vec3(0.1, 0, 0), Vec3::Zero(), Vec3::Zero(),
      Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), r, r, std::sqrt(0.5 * m), 1e-6, 0.0, shear, out));
  // F_i = (-kn delta - eta_n vn) n, eta_n = 2 zeta sqrt(m* kn), m* = m/2 (physics.md §4.2, §4.4)
  const double eta = L.cn * std::sqrt(0.5 * m);
  EXPECT_NEAR(out.f[0], -1000.0 * delta - eta * 0.1, 1e-15);
  EXPECT_NEAR(out.overlap, delta, 1e-18);
  EXPECT_EQ(out.f[1], 0.0);
  EXPECT_FALSE(out.sliding);
}

// The predicted dashpot (dem/contact.hpp) must not shift a resting contact: with no approach
// rate and no half kick the force is kn delta (to round-off), at any step size, onset or not.
TEST(Kernels, PredictedDashpotKeepsARestingContact) {
  const auto L = law(1000.0, 0.5, 0.3);
  for (double dt : {1e-7, 1e-6, 1e-5}) {
    const double fn = dem::predicted_normal<false>(L, 1e-5, 0.0, 0.0, std::sqrt(0.5e-6), dt);
    EXPECT_NEAR(fn, 1000.0 * 1e-5, 1e-15) << dt;
  }
  // the half-step dashpot and the predicted one agree as dt -> 0 (the same law)
  const double sm = std::sqrt(0.5e-6), vn = 0.05, delta = 1e-5;
  const double half = L.kn * delta + L.cn * sm * vn;
  EXPECT_NEAR(dem::predicted_normal<false>(L, delta, vn, 0.0, sm, 1e-10), half, 1e-6 * half);
}

// The ongoing contact's closed form kn delta + A vn + B dvn (DashpotMemo) must solve the
// implicit dashpot equation fn = kn delta + cn sm (vn + dvn + h (fn0 - fn) / m*) that defines it,
// with one memo shared by calls that alternate sizes and laws (a polydisperse bed of two types):
// a stale memo would use another pair's A and B. Tolerance 1e-12 relative: the two forms differ
// by a few roundings of terms of the size of fn.
TEST(Kernels, PredictedDashpotClosedFormSolvesItsImplicitEquation) {
  const dem::LawCoeffs La = law(1000.0, 0.5, 0.3), Lb = law(250.0, 0.9, 0.3);
  dem::DashpotMemo memo;
  const double dt = 2e-6, h = 0.5 * dt;
  int n = 0;
  for (int rep = 0; rep < 3; ++rep)
    for (const dem::LawCoeffs* L : {&La, &Lb})
      for (double sm : {std::sqrt(0.5e-6), std::sqrt(2.0e-6), std::sqrt(0.5e-6)})
        for (double vn : {-0.02, 0.0, 0.01, 0.3})
          for (double dvn : {-1e-3, 0.0, 2e-4}) {
            const double delta = 2e-5; // delta - dt vn > 0: ongoing for every vn here
            const double fn = dem::predicted_normal<false>(*L, delta, vn, dvn, sm, dt, memo);
            const double fn0 = L->kn * (delta - dt * vn) + L->cn * sm * (vn - dvn);
            const double rhs = L->kn * delta + L->cn * sm * (vn + dvn + h * (fn0 - fn) / (sm * sm));
            EXPECT_NEAR(fn, rhs, 1e-12 * std::abs(rhs)) << sm << " " << vn << " " << dvn;
            ++n;
          }
  EXPECT_EQ(n, 216);
}

TEST(Kernels, ApartClearsHistory) {
  const auto L = law(1000.0, 0.9, 0.3);
  Vec3 shear(1e-6, 0, 0);
  dem::ContactOut out;
  EXPECT_FALSE(dem::pair_contact<false>(
      L, Vec3::Zero(), Vec3(1.1e-3, 0, 0), Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero(),
      Vec3::Zero(), Vec3::Zero(), 5e-4, 5e-4, std::sqrt(0.5e-6), 1e-6, 0.0, shear, out));
  EXPECT_EQ(shear.norm(), 0.0);
}

TEST(Kernels, TangentialForceCappedAtCoulomb) {
  const auto L = law(1000.0, 0.9, 0.3);
  Vec3 shear = Vec3::Zero();
  dem::ContactOut out;
  // Fast sliding along y: trial spring force exceeds mu |F_n|, so |F_t| = mu |F_n| exactly.
  const double delta = 1e-5;
  dem::wall_contact<false>(L, Vec3(0, 0, -1), 5e-4 - delta, Vec3(0, 1.0, 0), Vec3::Zero(),
                           Vec3::Zero(), 5e-4, 1e-3, 1e-3, shear, out);
  const double fn = std::abs(out.f[2]);
  const double ft = std::hypot(out.f[0], out.f[1]);
  EXPECT_TRUE(out.sliding);
  EXPECT_NEAR(ft, 0.3 * fn, 1e-14);
  EXPECT_LT(out.f[1], 0.0); // opposes the sliding velocity
  // spring reset: kt |s| = |F_t| - (damping part): the stored spring stays at the limit
  EXPECT_NEAR(shear.norm() * L.kt,
              (out.f.head<2>() + L.ct * 1e-3 * Vec3(0, 1.0, 0).head<2>()).norm(), 1e-12);
}

TEST(Kernels, HashUniformIsDeterministicAndUniform) {
  double sum = 0;
  const int n = 100000;
  for (int i = 0; i < n; ++i) {
    const double u = dem::hash_uniform(7, std::uint64_t(i), 0);
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
  }
  // mean of n uniforms: standard error 1/sqrt(12 n) = 9.1e-4; 5 sigma
  EXPECT_NEAR(sum / n, 0.5, 5 * 9.2e-4);
  EXPECT_EQ(dem::hash_uniform(7, 3, 1), dem::hash_uniform(7, 3, 1));
  EXPECT_NE(dem::hash_uniform(7, 3, 1), dem::hash_uniform(8, 3, 1));
}

TEST(Kernels, SizeDistributionsRespectCutoffsAndMoments) {
  config::SizeDistribution s;
  s.kind = config::SizeKind::Normal;
  s.d_min = 0.8e-3, s.d_max = 1.2e-3, s.d_mean = 1.0e-3, s.d_std = 0.1e-3;
  double sum = 0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const double d = dem::sample_diameter(s, 1, std::uint64_t(i));
    ASSERT_GE(d, s.d_min);
    ASSERT_LE(d, s.d_max);
    sum += d;
  }
  // symmetric truncation keeps the mean; standard error 0.1e-3/sqrt(n) = 7e-7 -> 5 sigma
  EXPECT_NEAR(sum / n, 1.0e-3, 3.5e-6);

  s.kind = config::SizeKind::Lognormal;
  s.d_min = 0.2e-3, s.d_max = 5e-3, s.d_mean = 1.0e-3, s.d_std = 0.3e-3;
  sum = 0;
  for (int i = 0; i < n; ++i) sum += dem::sample_diameter(s, 1, std::uint64_t(i));
  // lognormal with mean 1 mm, sd 0.3 mm; the cut-offs remove < 1e-6 of the mass; se 2.1e-6 m
  EXPECT_NEAR(sum / n, 1.0e-3, 1.1e-5);

  s.kind = config::SizeKind::Discrete;
  s.diameters = {1e-3, 2e-3}, s.fractions = {0.25, 0.75};
  int big = 0;
  for (int i = 0; i < n; ++i) big += dem::sample_diameter(s, 1, std::uint64_t(i)) > 1.5e-3;
  // binomial: sd = sqrt(n p q) = 61 -> 5 sigma = 306
  EXPECT_NEAR(big, 0.75 * n, 306);
}

// The scaled Hertz impact (config/hertz.hpp) against its closed forms: undamped, the largest
// overlap is (5/4)^{2/5} and the duration 2 (5/4)^{2/5} (2/5) Gamma(2/5) sqrt(pi) / Gamma(9/10)
// = 3.21807 (energy integral); the RK4 step 5e-4 is good to 1e-6 (tolerance). Damped, the
// rebound of alpha = sqrt(5) zeta(e) is e (tolerance 5e-6: the step's error where x^{1/4} is
// singular, at onset and separation, measured 3.2e-6 at e = 0.3), and the clipped law needs a
// larger alpha for the same e. That sqrt(5) zeta(e) is exact, not a close fit: at a step of
// 2e-6 the rebound is e to 2e-9 (tolerance 1e-8; the step's error falls as h^1.25 from 3.2e-6).
TEST(Kernels, HertzScaledImpactClosedForms) {
  const auto h = px::config::hertz_impact(0, false);
  const double xm = std::pow(1.25, 0.4);
  const double tau =
      2 * xm * 0.4 * std::tgamma(0.4) * std::sqrt(std::numbers::pi) / std::tgamma(0.9);
  EXPECT_NEAR(h.max_overlap, xm, 1e-6);
  EXPECT_NEAR(h.duration, tau, 1e-6);
  EXPECT_NEAR(h.restitution, 1.0, 1e-6);
  for (double e : {0.1, 0.3, 0.5, 0.7, 0.9, 0.99}) {
    EXPECT_NEAR(px::config::hertz_impact(px::config::tsuji_alpha(e, false), false).restitution, e,
                5e-6)
        << "e = " << e;
    const double ac = px::config::tsuji_alpha(e, true);
    EXPECT_NEAR(px::config::hertz_impact(ac, true).restitution, e, 1e-9) << "clipped e = " << e;
    EXPECT_GT(ac, px::config::tsuji_alpha(e, false));
  }
  for (double e : {0.3, 0.9}) {
    const double fine =
        px::config::hertz_impact(px::config::tsuji_alpha(e, false), false, 2e-6).restitution;
    std::printf("Hertz: alpha = sqrt(5) zeta(%.1f) rebounds at %.10f with a step of 2e-6\n", e,
                fine);
    EXPECT_NEAR(fine, e, 1e-8) << "e = " << e;
  }
}

// The spatial sort key (neighbor.sort = "spatial") is the Morton code of the bin: bit b of bin
// coordinate a goes to bit 3 b + a. Checked against that definition bit by bit, with the
// clamping below 0 and at 2^21 - 1, and for the z-curve's monotonicity in each coordinate.
TEST(Kernels, SpatialKeyIsTheMortonCodeOfTheBin) {
  auto naive = [](std::uint64_t i, std::uint64_t j, std::uint64_t k) {
    std::uint64_t m = 0;
    for (int b = 0; b < 21; ++b)
      m |= ((i >> b) & 1u) << (3 * b) | ((j >> b) & 1u) << (3 * b + 1) |
           ((k >> b) & 1u) << (3 * b + 2);
    return std::int64_t(m);
  };
  const double e = 1.1e-3; // bin edge [m]
  std::uint64_t s = 12345;
  for (int n = 0; n < 2000; ++n) {
    std::uint64_t c[3];
    for (auto& q : c) s = s * 6364136223846793005ULL + 1442695040888963407ULL, q = (s >> 43);
    // the bin's centre, so floor() sees no rounding at an edge
    const px::Vec3 x((c[0] + 0.5) * e, (c[1] + 0.5) * e, (c[2] + 0.5) * e);
    ASSERT_EQ(px::dem::spatial_key(x, 1.0 / e), naive(c[0], c[1], c[2]))
        << c[0] << " " << c[1] << " " << c[2];
    for (int a = 0; a < 3; ++a) { // one bin further along one axis: a larger key
      px::Vec3 y = x;
      y[a] += e;
      if (c[a] + 1 < (1u << 21)) {
        EXPECT_GT(px::dem::spatial_key(y, 1.0 / e), naive(c[0], c[1], c[2]));
      }
    }
  }
  EXPECT_EQ(px::dem::spatial_key(px::Vec3(-1e-3, -5.0, 0.0), 1.0 / e), 0);
  const std::int64_t top = naive((1u << 21) - 1, (1u << 21) - 1, (1u << 21) - 1);
  EXPECT_EQ(px::dem::spatial_key(px::Vec3(1e9, 1e9, 1e9), 1.0 / e), top);
  EXPECT_EQ(top, std::int64_t((1ULL << 63) - 1));
}
