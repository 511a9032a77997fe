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
[[gnu::always_inline]] inline Vec3 tangential(const LawCoeffs& L, const Vec3& n, const Vec3& vt,
                                              double eta_t, double fn_abs, double dt, Vec3& shear,
                                              bool& sliding) {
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

/// Normal force magnitude (along -n on the first body) of the predicted dashpot (velocity
/// Verlet, docs/verification.md "Restitution at 50 steps per contact"). `vn` is the half-step
/// approach rate (vi - vj).n, the rate that moved the centres over the step, and `dvn` the
/// half kicks (dv_i - dv_j).n, so the end-of-step rate is predicted as vn + dvn and the rate at
/// the step's start is vn - dvn. Three corrections of the half-step dashpot:
///  - the contact's own force is implicit in the predicted rate: the rate of the end of the
///    step is vn + dvn + h (fn_old - fn) / m*, with fn_old this contact's force at the step's
///    start recomputed from the overlap and rate there (no per-pair memory);
///  - a contact that began inside this step (overlap at the start delta - dt vn <= 0) weighs its
///    dashpot by 1/2 + phi, phi = delta / (dt vn) the part of the step in contact: the
///    trapezoid of velocity Verlet then integrates the dashpot's jump at the onset exactly to
///    first order;
///  - the matching separation correction is separation_force() below.
/// A static contact keeps fn = kn delta exactly (vn = dvn = 0).
template <bool kClip>
[[gnu::always_inline]] inline double predicted_normal(const LawCoeffs& L, double delta, double vn,
                                                      double dvn, double sm, double dt) {
  const double h = 0.5 * dt;
  const double delta0 = delta - dt * vn; // overlap at the start of the step
  const double ms = sm * sm;             // m*
  double s = 1.0, fn0 = 0.0;
  if (delta0 > 0) {
    fn0 = L.kn * delta0 + L.cn * sm * (vn - dvn);
    if constexpr (kClip) fn0 = fn0 > 0 ? fn0 : 0.0;
  } else if (vn > 0) {
    const double phi = delta / (dt * vn);
    s = 0.5 + (phi < 1.0 ? phi : 1.0);
  }
  // fn = kn delta + s cn sm (vn + dvn + h (fn0 - fn) / m*), solved for fn (one division)
  return (L.kn * delta * sm + s * L.cn * (ms * (vn + dvn) + h * fn0)) / (sm + s * L.cn * h);
}

/// Separation inside this step (predicted dashpot, no clipping): the pair touched at the step's
/// start (overlap delta0 > 0) and is apart now (delta1 <= 0). Velocity Verlet gave its last
/// dashpot force fd0 = cn sm (vn - dvn) a weight of dt, the contact lasted dt/2 + psi dt of it
/// (psi = delta0 / (delta0 - delta1)); this force at the current time, with weight dt as
/// well, removes the difference: -(1/2 - psi) fd0 along -n on the first body.
inline double separation_force(const LawCoeffs& L, double delta0, double delta1, double vn,
                               double dvn, double sm) {
  const double psi = delta0 / (delta0 - delta1);
  return -(0.5 - psi) * L.cn * sm * (vn - dvn);
}

/// Pair contact, n from i to j. `clip`: clip an attractive normal force to zero. `kPredict`:
/// the predicted dashpot (predicted_normal(), separation_force()) with the half kicks dvi, dvj;
/// otherwise the dashpot sees the half-step velocity (dvi, dvj unused).
/// Reads positions, velocities, angular velocities, radii and sqrt(m*) (`sm`, precomputed per
/// pair); updates the tangential displacement `shear` (zeroed when the spheres are apart).
/// `band` (kPredict): 2 dt max|v|, the separation test's shell beyond contact.
/// Returns false when no force acts; a separation correction returns true with overlap <= 0.
template <bool kClip, bool kPredict = false>
[[gnu::always_inline]] inline bool
pair_contact(const LawCoeffs& L, const Vec3& xi, const Vec3& xj, const Vec3& vi, const Vec3& vj,
             const Vec3& dvi, const Vec3& dvj, const Vec3& wi, const Vec3& wj, double ri, double rj,
             double sm, double dt, double band, Vec3& shear, ContactOut& out) {
  const Vec3 d = xj - xi;
  const double r2 = d.squaredNorm();
  const double rs = ri + rj;
  if (r2 >= rs * rs) {
    if (shear[0] != 0 || shear[1] != 0 || shear[2] != 0) shear.setZero(); // no store if clean
    // kPredict: a pair that touched at the step's start lies within rs + band (band = 2 dt
    // max |v|), which spares the velocities of all other apart pairs
    if constexpr (kPredict && !kClip)
      if (r2 < (rs + band) * (rs + band)) {
        // the half-step velocities moved the centres over this step: d0 is the start's distance
        const Vec3 vr = vi - vj;
        const Vec3 d0 = d + dt * vr;
        const double r02 = d0.squaredNorm();
        if (r02 < rs * rs) { // apart now, touching at the step's start: separated in this step
          const double r = std::sqrt(r2);
          const Vec3 n = d * (1.0 / r);
          const double fn =
              separation_force(L, rs - std::sqrt(r02), rs - r, vr.dot(n), (dvi - dvj).dot(n), sm);
          out.f = -fn * n;
          out.nxft.setZero();
          out.overlap = rs - r;
          out.sliding = false;
          return true;
        }
      }
    return false;
  }
  const double r = std::sqrt(r2);
  const Vec3 n = d * (1.0 / r);
  const double delta = rs - r;
  const Vec3 vr = vi - vj;
  const double vn = vr.dot(n);
  const Vec3 vt = vr - vn * n + (ri * wi + rj * wj).cross(n);
  double fn; // magnitude along -n on i (physics.md §4.2)
  if constexpr (kPredict)
    fn = predicted_normal<kClip>(L, delta, vn, (dvi - dvj).dot(n), sm, dt);
  else
    fn = L.kn * delta + L.cn * sm * vn;
  if constexpr (kClip) fn = fn > 0 ? fn : 0.0;
  const Vec3 ft = tangential(L, n, vt, L.ct * sm, std::abs(fn), dt, shear, out.sliding);
  out.f = -fn * n + ft;
  out.nxft = n.cross(ft);
  out.overlap = delta;
  return true;
}

/// Wall contact for a plane normal to `axis`; `n` is the unit normal from the centre towards the
/// wall and `gap` the centre-wall distance. The wall has infinite mass (m* = m, `sm` = sqrt m).
/// `kPredict` as for pair_contact, with the particle's half kick dv.
template <bool kClip, bool kPredict = false>
[[gnu::always_inline]] inline bool
wall_contact(const LawCoeffs& L, const Vec3& n, double gap, const Vec3& v, const Vec3& dv,
             const Vec3& w, double r, double sm, double dt, Vec3& shear, ContactOut& out) {
  const double delta = r - gap;
  if (delta <= 0) {
    shear.setZero();
    if constexpr (kPredict && !kClip) {
      const double vn = v.dot(n), delta0 = delta - dt * vn;
      if (delta0 > 0) { // separated in this step
        const double fn = separation_force(L, delta0, delta, vn, dv.dot(n), sm);
        out.f = -fn * n;
        out.nxft.setZero();
        out.overlap = delta;
        out.sliding = false;
        return true;
      }
    }
    return false;
  }
  const double vn = v.dot(n);
  const Vec3 vt = v - vn * n + r * w.cross(n);
  double fn;
  if constexpr (kPredict)
    fn = predicted_normal<kClip>(L, delta, vn, dv.dot(n), sm, dt);
  else
    fn = L.kn * delta + L.cn * sm * vn;
  if constexpr (kClip) fn = fn > 0 ? fn : 0.0;
  const Vec3 ft = tangential(L, n, vt, L.ct * sm, std::abs(fn), dt, shear, out.sliding);
  out.f = -fn * n + ft;
  out.nxft = n.cross(ft);
  out.overlap = delta;
  return true;
}

} // namespace px::dem
