#pragma once
/// \file The linear spring-dashpot pair contact (dem/contact.hpp: pair_contact with the linear
/// law, no rolling resistance) in vector lanes: a block of pairs gathered into
/// structure-of-arrays scratch and evaluated without branches (sliding or not, touching or
/// apart: both computed, one selected), so that the compiler keeps the block in SIMD
/// registers. The arithmetic is
/// pair_contact's, operation for operation (the rounding differs only where the compiler
/// contracts a multiply-add differently); `ContactLanes.AgreeWithThePairContact` compares the
/// two over random pairs of every kind (ongoing, new, clipped, sliding, turned, apart).
///
/// The lanes compute the common path only and flag the rare cases, for which the loop calls
/// pair_contact: a contact that began inside this step or whose start-of-step force is clipped
/// (predicted dashpot), a spring whose frame turned beyond the series of tangential(), and a
/// pair apart now that may have separated inside this step. Every path the lanes leave out is
/// a square root or a division fewer for all the other lanes.
#include "px/dem/contact.hpp"

#include <cmath>
#include <cstdint>

namespace px::dem {

/// Pairs per block: four AVX-512 or eight AVX2 vectors; the scratch (38 values a pair, 9.7 kB)
/// stays in L1.
inline constexpr int kLanes = 32;

/// One block of pairs, structure of arrays. Inputs: d = xj - xi, vr = vi - vj, om = ri wi + rj wj,
/// dv = dvi - dvj (predicted dashpot), the radii and masses, the spring s (updated in
/// place), the law per lane when the block mixes laws. Outputs: f (force on i) and the torques
/// r_i n x F_t (on i), r_j n x F_t (on j), all zero when apart; the overlap; and per lane
/// whether it touches, slides, or needs the scalar kernel.
struct LaneBlock {
  alignas(64) double dx[kLanes], dy[kLanes], dz[kLanes];
  alignas(64) double vx[kLanes], vy[kLanes], vz[kLanes];
  alignas(64) double ox[kLanes], oy[kLanes], oz[kLanes];
  alignas(64) double ex[kLanes], ey[kLanes], ez[kLanes]; // dv (kPredict)
  alignas(64) double ri[kLanes], rj[kLanes], mi[kLanes], mj[kLanes];
  alignas(64) double sx[kLanes], sy[kLanes], sz[kLanes];
  // the law of each lane (mixed laws only): kn, cn, kt, 1/kt, ct, mu
  alignas(64) double kn[kLanes], cn[kLanes], kt[kLanes], ikt[kLanes], ct[kLanes], mu[kLanes];
  alignas(64) double fx[kLanes], fy[kLanes], fz[kLanes];
  alignas(64) double tix[kLanes], tiy[kLanes], tiz[kLanes]; // r_i n x F_t: torque on i
  alignas(64) double tjx[kLanes], tjy[kLanes], tjz[kLanes]; // r_j n x F_t: torque on j
  alignas(64) double overlap[kLanes];                       ///< delta [m], < 0 apart

  /// 1: touching (the outputs are valid); 2: a rare case the lanes leave to the scalar kernel
  /// (a contact that began in this step, a clipped one, a spring turned beyond the series, or
  /// one apart now that touched at the step's start); 0: apart, no force
  alignas(64) std::int64_t state[kLanes];
  alignas(64) std::int64_t sliding[kLanes];
  alignas(64) std::int64_t k[kLanes]; ///< the pair's index in the list (the loop's, not the lanes')

  /// A lane that is apart and carries no spring (the padding of a short block).
  void pad(int l) {
    dx[l] = 1, dy[l] = dz[l] = 0, vx[l] = vy[l] = vz[l] = 0, ox[l] = oy[l] = oz[l] = 0;
    ex[l] = ey[l] = ez[l] = 0, ri[l] = rj[l] = 0.25, mi[l] = mj[l] = 1, sx[l] = sy[l] = sz[l] = 0;
    kn[l] = cn[l] = kt[l] = ikt[l] = ct[l] = mu[l] = 0;
  }
};

/// Evaluates the block's kLanes pairs. `L` is the law of every lane unless kMixed (then the
/// block's kn ... mu arrays).
template <bool kClip, bool kPredict, bool kMixed>
inline void linear_lanes(LaneBlock& b, const LawCoeffs& L, double dt) {
  const double h = 0.5 * dt;
#pragma GCC ivdep
  for (int l = 0; l < kLanes; ++l) {
    const double Lkn = kMixed ? b.kn[l] : L.kn, Lcn = kMixed ? b.cn[l] : L.cn;
    const double Lkt = kMixed ? b.kt[l] : L.kt, Likt = kMixed ? b.ikt[l] : L.inv_kt;
    const double Lct = kMixed ? b.ct[l] : L.ct, Lmu = kMixed ? b.mu[l] : L.mu;
    const double dx = b.dx[l], dy = b.dy[l], dz = b.dz[l];
    const double sm = sqrt_meff(b.mi[l], b.mj[l]);
    const double ri = b.ri[l], rj = b.rj[l], rs = ri + rj;
    const double r2 = dx * dx + dy * dy + dz * dz;
    const bool touch = r2 < rs * rs;
    // the same quotient as pair_contact (d * (1/r)); an apart lane computes garbage it drops
    const double r = std::sqrt(r2);
    const double inv = 1.0 / r;
    const double nx = dx * inv, ny = dy * inv, nz = dz * inv;
    const double delta = rs - r;
    const double vx = b.vx[l], vy = b.vy[l], vz = b.vz[l];
    const double vn = vx * nx + vy * ny + vz * nz;
    const double ox = b.ox[l], oy = b.oy[l], oz = b.oz[l];
    // vt = vr - vn n + om x n
    const double tx = vx - vn * nx + (oy * nz - oz * ny);
    const double ty = vy - vn * ny + (oz * nx - ox * nz);
    const double tz = vz - vn * nz + (ox * ny - oy * nx);
    double fn;
    bool rare = false; // a case the lanes leave to the scalar kernel
    if constexpr (kPredict) {
      // predicted_normal() for an ongoing contact whose start-of-step force is not clipped:
      // the closed form fn = kn delta + A vn + B dvn (DashpotMemo); a contact that began in
      // this step, or a clipped one, is rare
      const double dvn = b.ex[l] * nx + b.ey[l] * ny + b.ez[l] * nz;
      const double delta0 = delta - dt * vn; // overlap at the start of the step
      rare = !(delta0 > 0);
      if constexpr (kClip) rare = rare || !(Lkn * delta0 + Lcn * sm * (vn - dvn) > 0);
      const double q = 1.0 / (sm + Lcn * h);
      const double a = Lcn * (sm * sm + Lcn * h * sm - Lkn * h * dt) * q;
      const double bb = Lcn * sm * (sm - Lcn * h) * q;
      fn = Lkn * delta + a * vn + bb * dvn;
    } else {
      fn = Lkn * delta + Lcn * sm * vn;
    }
    if constexpr (kClip) fn = fn > 0 ? fn : 0.0;
    // tangential(): turn the spring into the tangent plane keeping its length (the series; a
    // turn beyond it, q >= 1e-4, is rare), then add vt dt. No spring (s2 = 0): s stays 0.
    double sx = b.sx[l], sy = b.sy[l], sz = b.sz[l];
    const double s2 = sx * sx + sy * sy + sz * sz;
    const double sn = sx * nx + sy * ny + sz * nz;
    const double qq = sn * sn / (s2 > 0 ? s2 : 1.0);
    rare = rare || !(qq < 1e-4);
    const double turn = 1.0 + qq * (0.5 + 0.375 * qq);
    sx = (sx - sn * nx) * turn, sy = (sy - sn * ny) * turn, sz = (sz - sn * nz) * turn;
    sx += tx * dt, sy += ty * dt, sz += tz * dt;
    const double eta_t = Lct * sm;
    double fx = -Lkt * sx - eta_t * tx, fy = -Lkt * sy - eta_t * ty, fz = -Lkt * sz - eta_t * tz;
    const double fs2 = fx * fx + fy * fy + fz * fz;
    const double fmax = Lmu * std::abs(fn);
    const bool slide = fs2 > fmax * fmax;
    const double scale = fs2 > 0 ? fmax / std::sqrt(fs2 > 0 ? fs2 : 1.0) : 0.0;
    fx = slide ? fx * scale : fx, fy = slide ? fy * scale : fy, fz = slide ? fz * scale : fz;
    sx = slide ? -(fx + eta_t * tx) * Likt : sx;
    sy = slide ? -(fy + eta_t * ty) * Likt : sy;
    sz = slide ? -(fz + eta_t * tz) * Likt : sz;
    // outputs; an apart lane has no force and clears its spring
    b.fx[l] = touch ? -fn * nx + fx : 0.0, b.fy[l] = touch ? -fn * ny + fy : 0.0;
    b.fz[l] = touch ? -fn * nz + fz : 0.0;
    const double cx = touch ? ny * fz - nz * fy : 0.0, cy = touch ? nz * fx - nx * fz : 0.0;
    const double cz = touch ? nx * fy - ny * fx : 0.0;
    b.tix[l] = ri * cx, b.tiy[l] = ri * cy, b.tiz[l] = ri * cz;
    b.tjx[l] = rj * cx, b.tjy[l] = rj * cy, b.tjz[l] = rj * cz;
    b.overlap[l] = delta;
    b.sx[l] = touch ? sx : 0.0, b.sy[l] = touch ? sy : 0.0, b.sz[l] = touch ? sz : 0.0;
    b.sliding[l] = touch && slide;
    std::int64_t state = touch ? (rare ? 2 : 1) : 0;
    if constexpr (kPredict && !kClip) {
      // apart now: did it touch at the step's start (pair_contact's test, the centres moved by
      // the half-step velocities)? Then it separated inside this step (the scalar kernel)
      const double x0 = dx + dt * vx, y0 = dy + dt * vy, z0 = dz + dt * vz;
      const double r02 = x0 * x0 + y0 * y0 + z0 * z0;
      state = touch ? state : (r02 < rs * rs ? 2 : 0);
    }
    b.state[l] = state;
  }
}

} // namespace px::dem
