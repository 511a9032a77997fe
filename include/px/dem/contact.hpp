#pragma once
/// \file Contact kernels: linear spring-dashpot or Hertz-Mindlin normal force with a
/// Coulomb-capped tangential history spring (Cundall & Strack 1979; physics.md §4), and an
/// optional rolling resistance. Pure functions of the pair state; loops and communication live
/// elsewhere.
#include "px/config/case.hpp"
#include "px/core/vec.hpp"

#include <cmath>
#include <vector>

namespace px::dem {

/// Contact law coefficients in the form the kernels use. Damping coefficients scale with the
/// effective mass: eta = c * sqrt(m*), c = 2 zeta sqrt(k) (physics.md §4.4).
/// Hertz-Mindlin (config::ContactKind::HertzMindlin) uses e43, g8 and alpha instead of the
/// linear kn, kt, cn, ct; mu and mu_r belong to both.
struct LawCoeffs {
  double kn = 0, kt = 0, cn = 0, ct = 0, mu = 0;
  double inv_kt = 0; ///< 1/kt, 0 when kt = 0
  double mu_r = 0;   ///< rolling resistance coefficient
  /// Hertz-Mindlin: 4/3 E* (normal stiffness per contact radius: K delta^{1/2} = e43 a with
  /// a = sqrt(R* delta)), 8 G* (Mindlin's tangential stiffness per contact radius), Tsuji's alpha
  double e43 = 0, g8 = 0, alpha = 0;
};
LawCoeffs coeffs(const config::ContactLaw& l);

/// Law tables by type pair and by type (walls), built once at set-up.
struct LawTable {
  int ntypes = 1;
  std::vector<LawCoeffs> pair, wall;
  explicit LawTable(const config::ContactSection& c, int ntypes);
  const LawCoeffs& of(int a, int b) const { return pair[a * ntypes + b]; }
};

/// sqrt(m*) of a pair, m* = m_a m_b / (m_a + m_b), for the dashpots [kg^0.5]; computed where
/// it is used (the pair list stores none: 8 B a pair).
[[gnu::always_inline]] inline double sqrt_meff(double ma, double mb) {
  return std::sqrt(ma * mb / (ma + mb));
}

/// Result of one contact evaluation.
struct ContactOut {
  Vec3 f;         ///< force on the first body [N]
  Vec3 nxft;      ///< n x F_t: torque on body i is r_i n x F_t, on j r_j n x F_t [N]
  Vec3 mr;        ///< rolling resistance torque on body i, -mr on j [N m] (kRoll only)
  double overlap; ///< delta_n [m], > 0 in contact
  bool sliding;   ///< Coulomb limit reached
};

/// Tangential spring update shared by pair and wall contacts: rotate the stored displacement
/// into the current tangent plane keeping its length (physics.md §4.8), add vt dt, evaluate
/// F_t = -kt s - eta_t vt and cap it at mu |F_n| (Cundall-Strack: the trial force is scaled and
/// the spring reset so that kt s + eta_t vt equals the capped force).
/// `kt` the tangential stiffness (linear: L.kt; Hertz-Mindlin: 8 G* a) and `inv_kt` its
/// inverse (0 when kt = 0).
[[gnu::always_inline]] inline Vec3 tangential(double kt, double inv_kt, double mu, const Vec3& n,
                                              const Vec3& vt, double eta_t, double fn_abs,
                                              double dt, Vec3& shear, bool& sliding) {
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
  Vec3 ft = -kt * shear - eta_t * vt;
  const double fs2 = ft.squaredNorm();
  const double fmax = mu * fn_abs;
  sliding = fs2 > fmax * fmax;
  if (sliding) {
    const double scale = fs2 > 0 ? fmax / std::sqrt(fs2) : 0.0;
    ft *= scale;
    shear = -(ft + eta_t * vt) * inv_kt;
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
///
/// An ongoing contact (delta0 > 0, fn0 unclipped) has the closed form
/// fn = kn delta + A vn + B dvn, with (h = dt/2, c = cn, m* = sm^2)
///   A = c (m* + c h sm - kn h dt) / (sm + c h),  B = c sm (sm - c h) / (sm + c h),
/// which depend on the law and sm only: `memo` keeps them for the last (law, sm), so a bed of
/// one size pays no division per contact (dt is fixed over one force evaluation). The vector
/// lanes (dem/contact_lanes.hpp) compute the same A and B per lane.
struct DashpotMemo {
  const LawCoeffs* law = nullptr;
  double sm = -1, a = 0, b = 0;
  [[gnu::always_inline]] inline void use(const LawCoeffs& L, double sm_, double dt) {
    if (&L == law && sm_ == sm) return;
    const double h = 0.5 * dt, c = L.cn, q = 1.0 / (sm_ + c * h);
    law = &L, sm = sm_;
    a = c * (sm_ * sm_ + c * h * sm_ - L.kn * h * dt) * q;
    b = c * sm_ * (sm_ - c * h) * q;
  }
};
template <bool kClip>
[[gnu::always_inline]] inline double predicted_normal(const LawCoeffs& L, double delta, double vn,
                                                      double dvn, double sm, double dt,
                                                      DashpotMemo& memo) {
  const double h = 0.5 * dt;
  const double delta0 = delta - dt * vn; // overlap at the start of the step
  const double ms = sm * sm;             // m*
  double s = 1.0, fn0 = 0.0;
  if (delta0 > 0) {
    fn0 = L.kn * delta0 + L.cn * sm * (vn - dvn);
    if (!kClip || fn0 > 0) {
      memo.use(L, sm, dt);
      return L.kn * delta + memo.a * vn + memo.b * dvn;
    }
    fn0 = 0.0; // clipped: the start's force is 0
  } else if (vn > 0) {
    const double phi = delta / (dt * vn);
    s = 0.5 + (phi < 1.0 ? phi : 1.0);
  }
  // fn = kn delta + s cn sm (vn + dvn + h (fn0 - fn) / m*), solved for fn (one division)
  return (L.kn * delta * sm + s * L.cn * (ms * (vn + dvn) + h * fn0)) / (sm + s * L.cn * h);
}
template <bool kClip>
inline double predicted_normal(const LawCoeffs& L, double delta, double vn, double dvn, double sm,
                               double dt) {
  DashpotMemo memo;
  return predicted_normal<kClip>(L, delta, vn, dvn, sm, dt, memo);
}

/// Hertz normal force parts at overlap delta > 0 between bodies of effective radius `rstar` and
/// sqrt(m*) `sm`: the contact radius a = sqrt(R* delta), the spring K delta^{3/2} = 4/3 E* a
/// delta and Tsuji's dashpot coefficient eta = alpha sqrt(m* K) delta^{1/4} = alpha sm
/// sqrt(4/3 E* a) (config/hertz.hpp).
struct HertzNormal {
  double a, spring, eta;
};
[[gnu::always_inline]] inline HertzNormal hertz_normal(const LawCoeffs& L, double rstar,
                                                       double delta, double sm) {
  const double a = std::sqrt(rstar * delta), k = L.e43 * a;
  return {a, k * delta, L.alpha * sm * std::sqrt(k)};
}

/// The first and the last step of a Hertz contact (predicted dashpot): the dashpot force grows
/// as delta^{1/4}, i.e. as (t - t_on)^{1/4}, which velocity Verlet's kicks integrate with an
/// O(1) error in that step. The kick of the step's end force f covers [t - dt/2, t + dt/2]; the
/// exact impulse over the same span from the onset, part p of the step before it, is
/// 0.8 (p + 1/2)^{5/4} dt / p^{1/4} f: this weight (the linear dashpot's constant force gives
/// p + 1/2, predicted_normal()) makes the first step exact for a rate constant over it, and
/// the mirror image does the separation (separation_force()).
[[gnu::always_inline]] inline double hertz_edge_weight(double p) {
  const double q = p + 0.5;
  return 0.8 * q * std::sqrt(std::sqrt(q)) / std::sqrt(std::sqrt(p));
}

/// Separation inside this step (predicted dashpot, no clipping): the pair touched at the step's
/// start (overlap delta0 > 0) and is apart now (delta1 <= 0). Velocity Verlet gave its last
/// dashpot force fd0 (linear: cn sm (vn - dvn); Hertz: eta(delta0) (vn - dvn)) a weight of dt;
/// the contact lasted psi dt of this step, psi = delta0 / (delta0 - delta1), and the exact
/// weight of the span from dt/2 before the step's start to the separation is (psi + 1/2) dt for
/// the linear dashpot's constant force and hertz_edge_weight(psi) dt for Hertz's delta^{1/4}.
/// This force at the current time, with weight dt as well, removes the difference (along -n on
/// the first body); `rstar` is R* (Hertz only).
template <config::ContactKind kLaw>
inline double separation_force(const LawCoeffs& L, double rstar, double delta0, double delta1,
                               double vn, double dvn, double sm) {
  const double psi = delta0 / (delta0 - delta1);
  if constexpr (kLaw == config::ContactKind::HertzMindlin) {
    const double eta0 = hertz_normal(L, rstar, delta0, sm).eta;
    return (hertz_edge_weight(psi) - 1.0) * eta0 * (vn - dvn);
  } else {
    (void)rstar;
    return -(0.5 - psi) * L.cn * sm * (vn - dvn);
  }
}

/// The Hertz normal force (magnitude along -n on the first body) with the predicted dashpot:
/// the dashpot sees the end-of-step rate vn + dvn + h (fn0 - fn) / m*, fn0 the force at the
/// step's start recomputed from its overlap delta - dt vn and rate vn - dvn (as
/// predicted_normal()); in the step of the onset the dashpot is weighted by
/// hertz_edge_weight(phi) (below).
template <bool kClip>
[[gnu::always_inline]] inline double hertz_predicted(const LawCoeffs& L, const HertzNormal& hn,
                                                     double rstar, double delta, double vn,
                                                     double dvn, double sm, double dt) {
  const double h = 0.5 * dt, delta0 = delta - dt * vn, ms = sm * sm;
  double fn0 = 0, eta = hn.eta;
  if (delta0 > 0) {
    const HertzNormal h0 = hertz_normal(L, rstar, delta0, sm);
    fn0 = h0.spring + h0.eta * (vn - dvn);
    if constexpr (kClip) fn0 = fn0 > 0 ? fn0 : 0.0;
  } else if (vn > 0) { // began in this step, part phi = delta / (dt vn) of it
    const double phi = delta / (dt * vn);
    eta *= hertz_edge_weight(phi < 1.0 ? phi : 1.0);
  }
  return (hn.spring * ms + eta * (ms * (vn + dvn) + h * fn0)) / (ms + eta * h);
}

/// Rolling resistance (constant directional torque, Ai et al. 2011 model A): the torque on the
/// first body, mu_r R* |F_n| against the relative rolling rotation w_r (wi - wj without its
/// twist about n), capped at I* |w_r| / dt so that it stops the rotation instead of reversing it
/// (I* = Ii Ij / (Ii + Ij), a wall: Ii): a resting contact carries no torque jitter.
[[gnu::always_inline]] inline Vec3 rolling_torque(double mu_r, double rstar, double fn_abs,
                                                  const Vec3& wrel, const Vec3& n, double istar,
                                                  double dt) {
  const Vec3 wr = wrel - wrel.dot(n) * n;
  const double w2 = wr.squaredNorm();
  if (!(w2 > 0)) return Vec3::Zero();
  const double w = std::sqrt(w2), m = mu_r * rstar * fn_abs, cap = istar * w / dt;
  return -((m < cap ? m : cap) / w) * wr;
}

/// The force of a touching contact (overlap delta > 0) along the unit normal n (from the first
/// body towards the other: the pair's j, the wall): normal rate vn, the half kicks' normal rate
/// dvn (kPredict), contact-point velocity vt, relative spin wrel, R* `rstar` (Hertz, kRoll),
/// sqrt(m*) `sm` and I* `istar` (kRoll). Shared by pair_contact and wall_contact; fills `out`.
template <bool kClip, bool kPredict, config::ContactKind kLaw, bool kRoll>
[[gnu::always_inline]] inline void
touching_contact(const LawCoeffs& L, const Vec3& n, double delta, double vn, double dvn,
                 const Vec3& vt, const Vec3& wrel, double rstar, double sm, double istar, double dt,
                 Vec3& shear, ContactOut& out, DashpotMemo& memo) {
  double fn; // magnitude along -n on the first body (physics.md §4.2)
  Vec3 ft;
  if constexpr (kLaw == config::ContactKind::HertzMindlin) {
    const HertzNormal hn = hertz_normal(L, rstar, delta, sm);
    if constexpr (kPredict)
      fn = hertz_predicted<kClip>(L, hn, rstar, delta, vn, dvn, sm, dt);
    else
      fn = hn.spring + hn.eta * vn;
    if constexpr (kClip) fn = fn > 0 ? fn : 0.0;
    // Mindlin's no-slip stiffness kt = 8 G* a; the damping ratio of EDEM/LIGGGHTS,
    // eta_t / eta_n = sqrt(kt / S_n) with S_n = 2 E* a: eta_n = alpha sm sqrt(2/3 S_n), so
    // eta_t = alpha sm sqrt(2/3 kt)
    const double kt = L.g8 * hn.a;
    ft = tangential(kt, 1.0 / kt, L.mu, n, vt, L.alpha * sm * std::sqrt(2.0 / 3.0 * kt),
                    std::abs(fn), dt, shear, out.sliding);
  } else {
    if constexpr (kPredict)
      fn = predicted_normal<kClip>(L, delta, vn, dvn, sm, dt, memo);
    else
      fn = L.kn * delta + L.cn * sm * vn;
    if constexpr (kClip) fn = fn > 0 ? fn : 0.0;
    ft = tangential(L.kt, L.inv_kt, L.mu, n, vt, L.ct * sm, std::abs(fn), dt, shear, out.sliding);
  }
  out.f = -fn * n + ft;
  out.nxft = n.cross(ft);
  out.overlap = delta;
  if constexpr (kRoll) out.mr = rolling_torque(L.mu_r, rstar, std::abs(fn), wrel, n, istar, dt);
}

/// The output of a separation correction: the normal force fn (along -n on the first body) alone.
template <bool kRoll>
[[gnu::always_inline]] inline void separated(double fn, const Vec3& n, double overlap,
                                             ContactOut& out) {
  out.f = -fn * n;
  out.nxft.setZero();
  if constexpr (kRoll) out.mr.setZero();
  out.overlap = overlap;
  out.sliding = false;
}

/// Pair contact, n from i to j. `clip`: clip an attractive normal force to zero. `kPredict`:
/// the predicted dashpot (predicted_normal(), separation_force()) with the half kicks dvi, dvj;
/// otherwise the dashpot sees the half-step velocity (dvi, dvj unused).
/// Reads positions, velocities, angular velocities, radii and sqrt(m*) (`sm`, precomputed per
/// pair); updates the tangential displacement `shear` (zeroed when the spheres are apart).
/// `band` (kPredict): 2 dt max|v|, the separation test's shell beyond contact.
/// Returns false when no force acts; a separation correction returns true with overlap <= 0.
/// `kLaw`: the normal and tangential law; `kRoll`: add the rolling resistance torque out.mr
/// (`istar` the pair's effective moment of inertia). `memo`: the predicted dashpot's
/// coefficients kept over the calls of one force evaluation (DashpotMemo; none: this call's own).
template <bool kClip, bool kPredict = false, config::ContactKind kLaw = config::ContactKind::Linear,
          bool kRoll = false>
[[gnu::always_inline]] inline bool
pair_contact(const LawCoeffs& L, const Vec3& xi, const Vec3& xj, const Vec3& vi, const Vec3& vj,
             const Vec3& dvi, const Vec3& dvj, const Vec3& wi, const Vec3& wj, double ri, double rj,
             double sm, double dt, double band, Vec3& shear, ContactOut& out, double istar = 0,
             DashpotMemo* memo = nullptr) {
  constexpr bool kHertz = kLaw == config::ContactKind::HertzMindlin;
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
          separated<kRoll>(separation_force<kLaw>(L, ri * rj / rs, rs - std::sqrt(r02), rs - r,
                                                  vr.dot(n), (dvi - dvj).dot(n), sm),
                           n, rs - r, out);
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
  [[maybe_unused]] double rstar = 0;
  if constexpr (kHertz || kRoll) rstar = ri * rj / (ri + rj);
  DashpotMemo own;
  touching_contact<kClip, kPredict, kLaw, kRoll>(
      L, n, delta, vn, kPredict ? (dvi - dvj).dot(n) : 0.0, vt, wi - wj, rstar, sm, istar, dt,
      shear, out, memo ? *memo : own);
  return true;
}

/// Wall contact for a plane normal to `axis`; `n` is the unit normal from the centre towards the
/// wall and `gap` the centre-wall distance. The wall has infinite mass (m* = m, `sm` = sqrt m).
/// `kPredict`, `kLaw` and `kRoll` as for pair_contact, with the particle's half kick dv and its
/// moment of inertia `inertia`; R* = r; `memo` as for pair_contact.
template <bool kClip, bool kPredict = false, config::ContactKind kLaw = config::ContactKind::Linear,
          bool kRoll = false>
[[gnu::always_inline]] inline bool
wall_contact(const LawCoeffs& L, const Vec3& n, double gap, const Vec3& v, const Vec3& dv,
             const Vec3& w, double r, double sm, double dt, Vec3& shear, ContactOut& out,
             double inertia = 0, DashpotMemo* memo = nullptr) {
  const double delta = r - gap;
  if (delta <= 0) {
    shear.setZero();
    if constexpr (kPredict && !kClip) {
      const double vn = v.dot(n), delta0 = delta - dt * vn;
      if (delta0 > 0) { // separated in this step
        separated<kRoll>(separation_force<kLaw>(L, r, delta0, delta, vn, dv.dot(n), sm), n, delta,
                         out);
        return true;
      }
    }
    return false;
  }
  const double vn = v.dot(n);
  const Vec3 vt = v - vn * n + r * w.cross(n);
  DashpotMemo own;
  touching_contact<kClip, kPredict, kLaw, kRoll>(L, n, delta, vn, kPredict ? dv.dot(n) : 0.0, vt, w,
                                                 r, sm, inertia, dt, shear, out,
                                                 memo ? *memo : own);
  return true;
}

} // namespace px::dem
