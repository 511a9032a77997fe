#pragma once
/// \file The Hertz-Mindlin normal impact with Tsuji-type damping, solved once in scaled units
/// (physics.md §4; docs/verification.md "Hertz-Mindlin"). The normal force of a contact is
///   F = K delta^{3/2} + alpha sqrt(m* K) delta^{1/4} d(delta)/dt,   K = 4/3 E* sqrt(R*),
/// and with delta = delta0 x, t = t0 tau, delta0 = (m* v^2 / K)^{2/5}, t0 = delta0 / v (v the
/// impact speed) the impact becomes x'' + alpha x^{1/4} x' + x^{3/2} = 0, x(0) = 0, x'(0) = 1:
/// one equation for every speed, mass and stiffness. So the restitution depends on alpha alone
/// (Tsuji et al. 1992). Unclipped, alpha = sqrt(5) zeta(e), zeta(e) = -ln e / sqrt(pi^2 +
/// ln^2 e) the linear law's damping ratio (EDEM/LIGGGHTS' 2 sqrt(5/6) beta sqrt(S_n m*) with
/// S_n = 2 E* a is the same coefficient): solving the scaled impact reproduces e to 2e-9 with a
/// step of 2e-6 (Kernels.HertzScaledImpactClosedForms, e = 0.3 and 0.9). With the force clipped at
/// zero the damping never pulls, the rebound is faster, and alpha is found by solving the impact.
namespace px::config {

/// One scaled impact: restitution, contact duration (in t0) and largest overlap (in delta0).
struct HertzImpact {
  double restitution = 1, duration = 0, max_overlap = 0;
};

/// Integrates the scaled impact with damping `alpha` (>= 0); `clip`: the normal force is clipped
/// at zero (contact.clip_attractive_damping), so the damping never pulls at the end. `step`: the
/// RK4 step in scaled time (the default is what the code uses; tests refine it).
HertzImpact hertz_impact(double alpha, bool clip, double step = 5e-4);

/// The damping alpha whose scaled impact rebounds with restitution e, e in [kHertzMinRestitution,
/// 1]: sqrt(5) zeta(e) unclipped; clipped by bisection to 1e-10 in alpha (e(alpha) is monotone).
double tsuji_alpha(double e, bool clip);

/// Below this restitution the Hertz contact lasts so long (8.4 t0 at 0.01, 12.4 at 0.002, 3.2
/// undamped) that a restitution input stops meaning much; refused.
inline constexpr double kHertzMinRestitution = 0.01;

/// Overlap scale delta0 = (m* v^2 / K)^{2/5} [m] and time scale t0 = delta0 / v [s] of an impact
/// at speed v with K = 4/3 E* sqrt(R*).
double hertz_overlap_scale(double m_eff, double K, double v);

} // namespace px::config
