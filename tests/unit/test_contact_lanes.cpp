// The vector-lane pair contact (dem/contact_lanes.hpp) against the scalar kernel pair_contact.
#include "laws.hpp"
#include "px/dem/contact.hpp"
#include "px/dem/contact_lanes.hpp"

#include <cmath>
#include <gtest/gtest.h>
#include <numbers>
#include <random>

using namespace px;

namespace {
dem::LawCoeffs law(double kn, double e, double mu) {
  return pxtest::linear_law(kn, e, mu);
}

/// One random pair of 1 mm spheres near contact: overlaps of +-5 um (a few steps' travel at
/// 1 m/s and dt = 5 us, so contacts that began in this step and ones that end in it occur),
/// springs up to 10 um in any direction (some far out of the tangent plane: the exact turn),
/// friction low enough that many slide.
struct Pair {
  Vec3 xi, xj, vi, vj, dvi, dvj, wi, wj, shear;
  double ri, rj, mi, mj, sm;
};
Pair random_pair(std::mt19937_64& g) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  auto vec = [&](double s) { return Vec3(s * u(g), s * u(g), s * u(g)); };
  Pair p;
  p.ri = 5e-4 * (1 + 0.2 * u(g)), p.rj = 5e-4 * (1 + 0.2 * u(g));
  Vec3 n = vec(1.0);
  while (n.norm() < 0.1) n = vec(1.0);
  n.normalize();
  const double gap = 5e-6 * u(g); // > 0: apart
  p.xi = vec(1e-3);
  p.xj = p.xi + (p.ri + p.rj + gap) * n;
  p.vi = vec(0.5), p.vj = vec(0.5), p.dvi = vec(2e-3), p.dvj = vec(2e-3);
  p.wi = vec(300.0), p.wj = vec(300.0);
  const int kind = static_cast<int>(g() % 4);
  p.shear = kind == 0 ? Vec3::Zero() : vec(1e-5);
  if (kind == 1) p.shear -= p.shear.dot(n) * n; // in the tangent plane: the series turn
  p.mi = 4.19e-6 * (1 + 0.3 * u(g)), p.mj = 4.19e-6 * (1 + 0.3 * u(g));
  p.sm = dem::sqrt_meff(p.mi, p.mj);
  return p;
}

void load(dem::LaneBlock& b, int l, const Pair& p) {
  const Vec3 d = p.xj - p.xi, vr = p.vi - p.vj, om = p.ri * p.wi + p.rj * p.wj, dv = p.dvi - p.dvj;
  b.dx[l] = d[0], b.dy[l] = d[1], b.dz[l] = d[2];
  b.vx[l] = vr[0], b.vy[l] = vr[1], b.vz[l] = vr[2];
  b.ox[l] = om[0], b.oy[l] = om[1], b.oz[l] = om[2];
  b.ex[l] = dv[0], b.ey[l] = dv[1], b.ez[l] = dv[2];
  b.ri[l] = p.ri, b.rj[l] = p.rj, b.mi[l] = p.mi, b.mj[l] = p.mj;
  b.sx[l] = p.shear[0], b.sy[l] = p.shear[1], b.sz[l] = p.shear[2];
}

struct Seen {
  int touching = 0, sliding = 0, separating = 0, apart = 0, rare = 0;
};

/// The cases the lanes leave to the scalar kernel, from the pair itself: a contact that began
/// inside the step or whose start-of-step force is clipped (predicted dashpot), a spring that
/// lies out of the tangent plane by q = (s.n)^2 / |s|^2 >= 1e-4.
template <bool kClip, bool kPredict>
bool rare_case(const Pair& q, const dem::LawCoeffs& L, double dt) {
  const Vec3 d = q.xj - q.xi, vr = q.vi - q.vj;
  const double r = d.norm(), delta = q.ri + q.rj - r;
  const Vec3 n = d / r;
  const double vn = vr.dot(n), dvn = (q.dvi - q.dvj).dot(n), delta0 = delta - dt * vn;
  const double s2 = q.shear.squaredNorm(), sn = q.shear.dot(n);
  bool rare = s2 > 0 && sn * sn / s2 >= 1e-4;
  if (kPredict) rare = rare || delta0 <= 0;
  if (kPredict && kClip) rare = rare || L.kn * delta0 + L.cn * q.sm * (vn - dvn) <= 0;
  return rare;
}

/// kLanes * `blocks` random pairs through both kernels; the lanes must give pair_contact's
/// force, torques, overlap, spring and sliding flag, or flag the pair for the scalar kernel
/// exactly when it is a rare case. `laws`: lane l uses laws[l % size] (one law: the block's
/// common law, else the per-lane arrays).
template <bool kClip, bool kPredict>
Seen compare(const std::vector<dem::LawCoeffs>& laws, int blocks, double tol) {
  std::mt19937_64 g(12345 + kClip + 2 * kPredict + 4 * laws.size());
  const double dt = 5e-6, band = 2 * dt * 1.8; // max |vi - vj| of the random pairs < 1.8 m/s
  Seen seen;
  for (int bi = 0; bi < blocks; ++bi) {
    dem::LaneBlock b;
    Pair p[dem::kLanes];
    for (int l = 0; l < dem::kLanes; ++l) {
      p[l] = random_pair(g);
      load(b, l, p[l]);
      const dem::LawCoeffs& L = laws[l % laws.size()];
      b.kn[l] = L.kn, b.cn[l] = L.cn, b.kt[l] = L.kt, b.ikt[l] = L.inv_kt, b.ct[l] = L.ct,
      b.mu[l] = L.mu;
    }
    if (laws.size() == 1)
      dem::linear_lanes<kClip, kPredict, false>(b, laws[0], dt);
    else
      dem::linear_lanes<kClip, kPredict, true>(b, laws[0], dt);
    for (int l = 0; l < dem::kLanes; ++l) {
      const Pair& q = p[l];
      const dem::LawCoeffs& L = laws[l % laws.size()];
      Vec3 shear = q.shear;
      dem::ContactOut out;
      const bool force =
          dem::pair_contact<kClip, kPredict>(L, q.xi, q.xj, q.vi, q.vj, q.dvi, q.dvj, q.wi, q.wj,
                                             q.ri, q.rj, q.sm, dt, band, shear, out);
      const bool touch = force && out.overlap > 0;
      if (!touch) { // apart: no force, cleared spring; a separation inside the step goes to
                    // the scalar kernel
        EXPECT_EQ(b.sx[l], 0.0);
        EXPECT_EQ(b.sy[l], 0.0);
        EXPECT_EQ(b.sz[l], 0.0);
        EXPECT_EQ(b.fx[l], 0.0);
        EXPECT_EQ(b.fy[l], 0.0);
        EXPECT_EQ(b.fz[l], 0.0);
        EXPECT_EQ(b.tix[l], 0.0);
        EXPECT_EQ(b.tjz[l], 0.0);
        EXPECT_LT(b.overlap[l], 0.0);
        EXPECT_EQ(b.state[l], force ? 2 : 0) << "lane " << l;
        seen.separating += force, seen.apart += !force;
        continue;
      }
      const bool rare = rare_case<kClip, kPredict>(q, L, dt);
      EXPECT_EQ(b.state[l], rare ? 2 : 1) << "lane " << l;
      if (rare) {
        ++seen.rare;
        continue;
      }
      ++seen.touching, seen.sliding += out.sliding;
      EXPECT_EQ(b.sliding[l] != 0, out.sliding) << "lane " << l;
      // Scales: a force is a sum of terms that cancel (spring against dashpot; a sliding spring
      // is reset from F_t + eta_t vt), so it is compared against the size of those terms, the
      // spring at the largest overlap (5 um) plus the dashpot at the largest approach rate
      // (1.5 m/s); the spring against the length of that force's displacement; the overlap
      // against the radii it is the difference of.
      const double fs = L.kn * 5e-6 + L.cn * q.sm * 1.5, ts = fs;
      const double ss = fs / L.kt, os = q.ri + q.rj;
      EXPECT_NEAR(b.fx[l], out.f[0], tol * fs);
      EXPECT_NEAR(b.fy[l], out.f[1], tol * fs);
      EXPECT_NEAR(b.fz[l], out.f[2], tol * fs);
      const Vec3 ti(b.tix[l], b.tiy[l], b.tiz[l]), tj(b.tjx[l], b.tjy[l], b.tjz[l]);
      for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(ti[c], q.ri * out.nxft[c], tol * ts * q.ri);
        EXPECT_NEAR(tj[c], q.rj * out.nxft[c], tol * ts * q.rj);
      }
      EXPECT_NEAR(b.sx[l], shear[0], tol * ss);
      EXPECT_NEAR(b.sy[l], shear[1], tol * ss);
      EXPECT_NEAR(b.sz[l], shear[2], tol * ss);
      EXPECT_NEAR(b.overlap[l], out.overlap, tol * os);
    }
  }
  return seen;
}
} // namespace

// The two kernels do the same operations: built with -ffp-contract=off they agree bit for bit.
// With the default contraction (-march=native) the compiler fuses multiply-adds differently in
// vector and scalar code; the differences measured are below 1e-13 of the scales above (some
// above 1e-14), so 1e-12 leaves a factor of ten.
constexpr double kTol = 1e-12;

TEST(ContactLanes, AgreeWithThePairContact) {
  const std::vector<dem::LawCoeffs> one{law(1000.0, 0.9, 0.3)};
  const std::vector<dem::LawCoeffs> mixed{law(1000.0, 0.9, 0.3), law(3000.0, 0.3, 0.1),
                                          law(500.0, 0.6, 0.5)};
  for (const auto* laws : {&one, &mixed}) {
    const Seen a = compare<false, true>(*laws, 200, kTol);
    const Seen b = compare<false, false>(*laws, 200, kTol);
    const Seen c = compare<true, true>(*laws, 200, kTol);
    const Seen d = compare<true, false>(*laws, 200, kTol);
    // every path was exercised: touching, sliding, separating inside the step, apart, and the
    // rare cases of the predicted dashpot (onset, clipping) and of the spring (a large turn)
    for (const Seen& s : {a, b, c, d}) {
      EXPECT_GT(s.touching, 500);
      EXPECT_GT(s.sliding, 100);
      EXPECT_GT(s.apart, 500);
      EXPECT_GT(s.rare, 100);
    }
    EXPECT_GT(a.separating, 50);
  }
}
