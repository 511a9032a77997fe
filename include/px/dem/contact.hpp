#pragma once
/// \file Contact kernels: linear spring-dashpot normal force with a Coulomb-capped tangential
/// history spring (Cundall & Strack 1979; physics.md §4). Pure functions of the pair state;
/// loops and communication live elsewhere.
#include "px/config/case.hpp"
#include "px/core/vec.hpp"

#include <cmath>
#include <vector>

namespace px::dem {

/// Contact law coefficients in the form the kernels use. Damping coefficients scale with the
/// effective mass: eta = c * sqrt(m*), c = 2 zeta sqrt(k) (physics.md §4.4).
struct LawCoeffs {
  double kn = 0, kt = 0, cn = 0, ct = 0, mu = 0;
  double inv_kt = 0; ///< 1/kt, 0 when kt = 0
};
LawCoeffs coeffs(const config::ContactLaw& l);

/// Law tables by type pair and by type (walls), built once at set-up.
struct LawTable {
  int ntypes = 1;
  std::vector<LawCoeffs> pair, wall;
  explicit LawTable(const config::ContactSection& c, int ntypes);
  const LawCoeffs& of(int a, int b) const { return pair[a * ntypes + b]; }
};

/// Result of one contact evaluation.
struct ContactOut {
  Vec3 f;         ///< force on the first body [N]
  Vec3 nxft;      ///< n x F_t: torque on body i is r_i n x F_t, on j r_j n x F_t [N]
  double overlap; ///< delta_n [m], > 0 in contact
  bool sliding;   ///< Coulomb limit reached
};

/// Tangential spring update shared by pair and wall contacts: rotate the stored displacement
/// into the current tangent plane keeping its length (physics.md §4.8), add vt dt, evaluate
/// F_t = -kt s - eta_t vt and cap it at mu |F_n| (Cundall-Strack: the trial force is scaled and
/// the spring reset so that kt s + eta_t vt equals the capped force).
inline Vec3 tangential(const LawCoeffs& L, const Vec3& n, const Vec3& vt, double eta_t,
                       double fn_abs, double dt, Vec3& shear, bool& sliding) {
  const double s2 = shear.squaredNorm();
  if (s2 > 0) {
    // Project onto the tangent plane and restore the length: |s|/|s_p| = 1/sqrt(1 - q),
    // q = (s.n)^2/|s|^2. The contact frame turns by ~|v| dt / d per step, so q ~ 1e-10 and
    // 1 + q/2 + 3q^2/8 is exact to round-off; the square root is kept for q > 1e-4.
    const double sn = shear.dot(n);
    const double q = sn * sn / s2;
    shear -= sn * n;
    if (q < 1e-4) {
      shear *= 1.0 + q * (0.5 + 0.375 * q);
    } else { // large turn (or a spring of round-off size along n): exact rescale
      const double p2 = shear.squaredNorm();
      if (p2 > 0) shear *= std::sqrt(s2 / p2);
    }
  }
  shear += vt * dt;
  Vec3 ft = -L.kt * shear - eta_t * vt;
  const double fs2 = ft.squaredNorm();
  const double fmax = L.mu * fn_abs;
  sliding = fs2 > fmax * fmax;
  if (sliding) {
    const double scale = fs2 > 0 ? fmax / std::sqrt(fs2) : 0.0;
    ft *= scale;
    shear = -(ft + eta_t * vt) * L.inv_kt;
  }
  return ft;
}

/// Distance from a centre to wall w (0..5 = x-, x+, y-, y+, z-, z+) of the box [0, L].
inline double wall_gap(int w, const Vec3& x, const Vec3& L) {
  const int ax = w / 2;
  return (w % 2) ? L[ax] - x[ax] : x[ax];
}

/// Pair contact, n from i to j. `clip`: clip an attractive normal force to zero.
/// Reads positions, velocities, angular velocities, radii and sqrt(m*) (`sm`, precomputed per
/// pair); updates the tangential displacement `shear` (zeroed when the spheres are apart).
template <bool kClip>
inline bool pair_contact(const LawCoeffs& L, const Vec3& xi, const Vec3& xj, const Vec3& vi,
                         const Vec3& vj, const Vec3& wi, const Vec3& wj, double ri, double rj,
                         double sm, double dt, Vec3& shear, ContactOut& out) {
  const Vec3 d = xj - xi;
  const double r2 = d.squaredNorm();
  const double rs = ri + rj;
  if (r2 >= rs * rs) {
    if (shear[0] != 0 || shear[1] != 0 || shear[2] != 0) shear.setZero(); // no store if clean
    return false;
  }
  const double r = std::sqrt(r2);
  const Vec3 n = d * (1.0 / r);
  const double delta = rs - r;
  const Vec3 vr = vi - vj;
  const double vn = vr.dot(n);
  const Vec3 vt = vr - vn * n + (ri * wi + rj * wj).cross(n);
  double fn = L.kn * delta + L.cn * sm * vn; // magnitude along -n on i (physics.md §4.2)
  if constexpr (kClip) fn = fn > 0 ? fn : 0.0;
  const Vec3 ft = tangential(L, n, vt, L.ct * sm, std::abs(fn), dt, shear, out.sliding);
  out.f = -fn * n + ft;
  out.nxft = n.cross(ft);
  out.overlap = delta;
  return true;
}

/// Wall contact for a plane normal to `axis`; `n` is the unit normal from the centre towards the
/// wall and `gap` the centre-wall distance. The wall has infinite mass (m* = m, `sm` = sqrt m).
template <bool kClip>
inline bool wall_contact(const LawCoeffs& L, const Vec3& n, double gap, const Vec3& v,
                         const Vec3& w, double r, double sm, double dt, Vec3& shear,
                         ContactOut& out) {
  const double delta = r - gap;
  if (delta <= 0) {
    shear.setZero();
    return false;
  }
  const double vn = v.dot(n);
  const Vec3 vt = v - vn * n + r * w.cross(n);
  double fn = L.kn * delta + L.cn * sm * vn;
  if constexpr (kClip) fn = fn > 0 ? fn : 0.0;
  const Vec3 ft = tangential(L, n, vt, L.ct * sm, std::abs(fn), dt, shear, out.sliding);
  out.f = -fn * n + ft;
  out.nxft = n.cross(ft);
  out.overlap = delta;
  return true;
}

} // namespace px::dem
