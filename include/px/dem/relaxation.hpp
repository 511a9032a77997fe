#pragma once
/// \file Stiff drag in the particle update (physics.md §3.11 [IMP], §9.3): exact exponential
/// relaxation over a step and the exponential velocity Verlet built on it. Pure kernels of one
/// particle; loops, the drag evaluation and the fluid exchange live with the caller.
///
/// Notation: k = beta/m = 1/tau [1/s] (tau the particle relaxation time), a the acceleration
/// of all other forces (contacts, gravity, -V grad P, ...) [m/s^2], u the interstitial fluid
/// velocity at the particle [m/s]; the model ODE is dv/dt = k (u - v) + a, dx/dt = v.
/// With h = k dt the phi-functions of exponential integrators (at -h) appear:
///   phi1 = (1 - e^-h)/h,  phi2 = (h - 1 + e^-h)/h^2 = (1 - phi1)/h,  phi3 = (1/2 - phi2)/h,
/// phi1, phi2, phi3 -> 1, 1/2, 1/6 as h -> 0 (no drag: the formulas become velocity Verlet).
///
/// Integration of the drag (docs/design.md, "Coupling: drag"): exponential velocity Verlet
/// (EVV). The drag part is integrated exactly over the step, with the other forces taken
/// linear in time between a^n and a^{n+1} (the trapezoid of velocity Verlet) and k, k u the
/// mean of their values at both ends:
///   evv_drift (engine pre_force):  x^{n+1} = x^n + dt v^n + dt^2 phi2(h^n) r^n,
///                                  v_pred  = v^n + dt phi1(h^n) r^n,  r^n = k^n (u^n - v^n) + a^n
///   forces at x^{n+1}, drag law at the slip u^{n+1} - v_pred  ->  a^{n+1}, k^{n+1}, u^{n+1}
///   evv_kick (engine post_force):  v^{n+1} = v^n + dt phi1(hb) (kub - kb v^n + a^n)
///                                          + dt phi2(hb) (a^{n+1} - a^n),
///   kb = (k^n + k^{n+1})/2, kub = (k^n u^n + k^{n+1} u^{n+1})/2, hb = kb dt.
/// Properties: for k = 0 this is the engine's kick-drift-kick exactly; for constant k, u, a it
/// is the exact solution (so the terminal velocity u + a/k is a fixed point for any dt, and
/// there is no overshoot at dt = 100 tau); second order in dt while dt is below about tau (the
/// drag coefficient's variation enters through the trapezoid mean, the linear part exactly);
/// for dt >> tau the order drops to one (stiff order reduction) with an error ~ |da/dt| dt tau
/// that vanishes with tau: the particle is slaved to u + a tau and follows it.
/// A Strang split (half kick, exact drag over dt, half kick) was rejected: its fixed point
/// is u + a tau (h/2) coth(h/2), 50 times the terminal slip at dt = 100 tau.
#include "px/core/vec.hpp"

#include <array>
#include <cmath>

namespace px::dem {

/// phi1, phi2, phi3 at -h (see the file comment), h = k dt >= 0.
struct Phi {
  double phi1, phi2, phi3;
};

namespace detail {
/// 1/(i+3)!, i = 0..17: the Taylor coefficients of phi3(-h) (factorials exact to 18!, the
/// last two rounded once; each entry within 2 ulp).
inline constexpr auto kPhi3Coeff = [] {
  std::array<double, 18> c{};
  double f = 6.0; // 3!
  for (int i = 0; i < 18; ++i) {
    c[i] = 1.0 / f;
    f *= i + 4;
  }
  return c;
}();
} // namespace detail

/// phi-functions for h >= 0, relative error a few ulp everywhere. Below h = 1: the Taylor
/// series of phi3 (Horner, 18 terms; truncation < h^18/21! < 2e-20) and the stable recursion
/// phi2 = 1/2 - h phi3, phi1 = 1 - h phi2. Above: expm1 and the upward recursion (its
/// cancellation is at most a factor 4 at h = 1 and shrinks as h grows).
inline Phi phi_functions(double h) {
  if (h < 1.0) {
    double s = 0.0;
    for (int i = 17; i >= 0; --i) s = detail::kPhi3Coeff[i] - h * s;
    const double p2 = 0.5 - h * s;
    return {1.0 - h * p2, p2, s};
  }
  const double p1 = -std::expm1(-h) / h;
  const double p2 = (1.0 - p1) / h;
  return {p1, p2, (0.5 - p2) / h};
}

/// phi_functions(h[i]) for i < n into out[i], the same values to the bit: the Taylor branch for
/// every h in one loop the compiler vectorizes (an 18-term Horner chain per particle is the
/// integrators' largest cost when it runs one particle at a time), then the other branch
/// where h >= 1 (rare: a particle relaxing within one step).
inline void phi_functions(const double* h, std::size_t n, Phi* out) {
  for (std::size_t i = 0; i < n; ++i) {
    const double x = h[i];
    double s = 0.0;
    for (int q = 17; q >= 0; --q) s = detail::kPhi3Coeff[q] - x * s;
    const double p2 = 0.5 - x * s;
    out[i] = {1.0 - x * p2, p2, s};
  }
  for (std::size_t i = 0; i < n; ++i)
    if (!(h[i] < 1.0)) out[i] = phi_functions(h[i]);
}

/// One step of exact relaxation for constant k, u, a over dt.
struct Relaxed {
  Vec3 v;       ///< v(dt) = u + a tau + (v0 - u - a tau) e^(-dt/tau) [m/s]
  Vec3 dx;      ///< x(dt) - x(0) = dt v0 + dt^2 phi2 (k (u - v0) + a) [m]
  Vec3 dv_drag; ///< drag impulse per mass, integral of k (u - v) dt = v - v0 - a dt [m/s]
};

/// Exact solution of dv/dt = k (u - v) + a, dx/dt = v over dt for constant k = beta/m [1/s]
/// (k >= 0; k = 0 is free flight), u [m/s], a [m/s^2]; v0 [m/s] the start velocity.
/// Written as v = v0 + dt phi1 (k (u - v0) + a): no 1/k, no e^-h cancellation, finite for
/// dt/tau from 0 to 1e300. The momentum given to the fluid is -m dv_drag.
inline Relaxed relax_exact(const Vec3& v0, const Vec3& u, const Vec3& a, double k, double dt) {
  const Phi P = phi_functions(k * dt);
  const Vec3 slip = u - v0;
  const Vec3 r = k * slip + a;
  // dv_drag = dt (phi1 k (u - v0) + (phi1 - 1) a), phi1 - 1 = -h phi2
  return {v0 + (dt * P.phi1) * r, dt * v0 + (dt * dt * P.phi2) * r,
          (dt * k) * (P.phi1 * slip - (dt * P.phi2) * a)};
}

/// Drag state of a particle at one time level: k = beta/m [1/s] and k u [m/s^2].
struct DragState {
  double k = 0; ///< beta/m [1/s], >= 0
  Vec3 ku = Vec3::Zero();
};

/// Drag state from beta [kg/s], mass m [kg] and the fluid velocity u [m/s] at the particle.
inline DragState drag_state(double beta, double m, const Vec3& u) {
  const double k = beta / m;
  return {k, k * u};
}

/// First half of EVV (engine pre_force).
struct Drift {
  Vec3 dx;     ///< x^{n+1} - x^n [m]
  Vec3 v_pred; ///< predicted v^{n+1} [m/s]: exact relaxation with a^n, k^n held; the
               ///< velocity for the drag law's slip (contacts see (v^n + v_pred) / 2)
};

/// EVV drift from v^n [m/s], a^n [m/s^2] (other forces at x^n) and the drag state at t^n.
/// `P`: phi_functions(s0.k dt), computed by the caller (the other overload does it here).
inline Drift evv_drift(const Vec3& v0, const Vec3& a0, const DragState& s0, double dt,
                       const Phi& P) {
  const Vec3 r = s0.ku - s0.k * v0 + a0;
  return {dt * v0 + (dt * dt * P.phi2) * r, v0 + (dt * P.phi1) * r};
}
inline Drift evv_drift(const Vec3& v0, const Vec3& a0, const DragState& s0, double dt) {
  return evv_drift(v0, a0, s0, dt, phi_functions(s0.k * dt));
}

/// Second half of EVV (engine post_force).
struct Kick {
  Vec3 v;       ///< v^{n+1} [m/s]
  Vec3 dv_drag; ///< drag impulse per mass over the step [m/s]: v^{n+1} - v^n minus the
                ///< trapezoid impulse dt (a^n + a^{n+1})/2 of the other forces
};

/// EVV kick from v^n, a^n, a^{n+1} (other forces at x^{n+1}) and the drag states at t^n and
/// t^{n+1} (the latter from the slip u^{n+1} - v_pred). m dv_drag is the momentum the particle
/// received from the fluid over the step; the fluid receives -m dv_drag (per sub-step; the
/// fluid source is the sum over particles and sub-steps divided by the fluid dt).
/// The mean drag rate of the kick, kb = (k^n + k^{n+1}) / 2 [1/s]; its phi-functions are those
/// of h = kb dt.
inline double evv_kick_rate(double k0, double k1) {
  return 0.5 * (k0 + k1);
}
/// `P`: phi_functions(evv_kick_rate(s0.k, s1.k) dt), computed by the caller (the other
/// overload does it here).
inline Kick evv_kick(const Vec3& v0, const Vec3& a0, const Vec3& a1, const DragState& s0,
                     const DragState& s1, double dt, const Phi& P) {
  const double kb = evv_kick_rate(s0.k, s1.k);
  const Vec3 drag0 = 0.5 * (s0.ku + s1.ku) - kb * v0; // kb (ub - v^n)
  const double h = kb * dt;
  const Vec3 v = v0 + (dt * P.phi1) * (drag0 + a0) + (dt * P.phi2) * (a1 - a0);
  // v - v0 - dt (a0 + a1)/2 = dt [phi1 drag0 + (phi1 - phi2 - 1/2) a0 + (phi2 - 1/2) a1],
  // phi1 - phi2 - 1/2 = -h (phi2 - phi3), phi2 - 1/2 = -h phi3: no cancellation as h -> 0.
  const Vec3 dv = dt * (P.phi1 * drag0 - h * ((P.phi2 - P.phi3) * a0 + P.phi3 * a1));
  return {v, dv};
}
inline Kick evv_kick(const Vec3& v0, const Vec3& a0, const Vec3& a1, const DragState& s0,
                     const DragState& s1, double dt) {
  return evv_kick(v0, a0, a1, s0, s1, dt, phi_functions(evv_kick_rate(s0.k, s1.k) * dt));
}

} // namespace px::dem
