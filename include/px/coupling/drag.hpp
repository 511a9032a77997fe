#pragma once
/// \file Drag laws as pure kernels (physics.md §1.2, §3.3). Each law returns the drag
/// coefficient beta_i [kg/s] of one particle such that the drag force on it is
///   F_D = beta_i (u - v),
/// u the interstitial fluid velocity at the particle centre, v the particle velocity. All laws
/// use the Reynolds number of the superficial slip (Di Felice 1994; physics.md §1.2, §3.3.1)
///   Re = rho_f eps |u - v| d / mu_f,
/// and are written in terms of C_D Re (finite as Re -> 0), so Re = 0 gives the finite Stokes
/// limit, never 0 * inf. The drag is the "model A" drag: the particle also gets -V grad P with
/// the full pressure (pressure_gradient_force), the fluid eps grad P and minus the summed drag.
/// Loops and dispatch: drag_coefficients() (one switch per call, a monomorphic loop inside).
#include "px/config/drag.hpp"
#include "px/core/vec.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <span>
#include <string>
#include <vector>

namespace px::config {
struct Case;
}

namespace px::coupling {

/// What a drag law reads for one particle.
struct DragPoint {
  double eps;   ///< fluid volume fraction at the particle [-], in (0, 1]
  double slip;  ///< |u - v|, interstitial slip speed [m/s], >= 0
  double d;     ///< particle diameter [m], > 0
  double rho_f; ///< fluid density [kg/m^3], > 0
  double mu_f;  ///< fluid dynamic viscosity [Pa s], > 0
};

/// Re = rho_f eps |u - v| d / mu_f [-], on the superficial slip (physics.md §3.3.1).
inline double reynolds(const DragPoint& p) {
  return p.rho_f * p.eps * p.slip * p.d / p.mu_f;
}

namespace detail {
/// Floor for logarithms and negative powers of Re: every term it touches is then below 1e-90
/// of the Stokes part, so Re = 0 gives the Stokes limit without log(0) or 0 * inf.
inline constexpr double kReFloor = 1e-30;
inline constexpr double kPi = std::numbers::pi;
} // namespace detail

/// Di Felice (1994) with the Dallavalle coefficient (physics.md §3.3.1, thesis Eqs. 2.2.12-14):
///   C_D0 = (0.63 + 4.8 / sqrt(Re))^2,  chi = 3.7 - 0.65 exp(-(1.5 - log10 Re)^2 / 2),
///   F_D = pi/8 C_D0 rho_f d^2 eps^(2-chi) |u-v| (u-v),
/// so beta = pi/8 C_D0 rho_f d^2 eps^(2-chi) |u-v| = pi/8 mu_f d eps^(1-chi) (C_D0 Re), with
/// C_D0 Re = (0.63 sqrt(Re) + 4.8)^2. Stokes limit (Re -> 0, chi -> 3.7):
/// beta -> (23.04/8) pi mu_f d eps^-2.7, 4 % below Stokes' 3 pi mu d at eps = 1.
/// Validity: all eps; Di Felice's data span about 1e-2 < Re < 1e4.
inline double beta_di_felice(const DragPoint& p) {
  const double re = reynolds(p);
  const double t = 1.5 - std::log10(std::max(re, detail::kReFloor));
  const double chi = 3.7 - 0.65 * std::exp(-0.5 * t * t);
  const double s = 0.63 * std::sqrt(re) + 4.8; // sqrt(C_D0 Re)
  return detail::kPi / 8 * p.mu_f * p.d * std::pow(p.eps, 1.0 - chi) * (s * s);
}

/// Ergun (1952) in Gidaspow's (1994) form (physics.md §3.3.2), per volume
///   beta_exch = 150 (1-eps)^2 mu_f / (eps d^2) + 1.75 (1-eps) rho_f |u-v| / d [kg/(m^3 s)],
/// per particle beta = beta_exch V / (1-eps) = (pi mu_f d / eps) (25 (1-eps) + 1.75 Re / 6).
/// Stokes limit: beta -> 25 pi mu_f d (1-eps)/eps (vanishes at eps = 1: a packed-bed law).
/// Validity: packed and dense beds, eps below about 0.8.
inline double beta_ergun(const DragPoint& p) {
  const double re = reynolds(p);
  const double phi = std::max(1.0 - p.eps, 0.0); // eps > 1 by round-off: no negative drag
  return detail::kPi * p.mu_f * p.d / p.eps * (25.0 * phi + (1.75 / 6.0) * re);
}

/// Wen & Yu (1966) in Gidaspow's form (physics.md §3.3.2): per volume
///   beta_exch = 3/4 C_D eps (1-eps) rho_f |u-v| / d eps^-2.65, Schiller-Naumann C_D:
///   C_D Re = 24 (1 + 0.15 Re^0.687) for Re < 1000, 0.44 Re for Re >= 1000,
/// per particle beta = pi/8 mu_f d eps^-2.65 (C_D Re) (the Di Felice form with chi = 3.65).
/// Stokes limit: beta -> 3 pi mu_f d eps^-2.65. The C_D switch at Re = 1000 jumps by 0.4 %.
/// Validity: dilute suspensions, eps above about 0.8.
inline double beta_wen_yu(const DragPoint& p) {
  const double re = reynolds(p);
  const double cdre = re < 1000.0 ? 24.0 * (1.0 + 0.15 * std::pow(re, 0.687)) : 0.44 * re;
  return detail::kPi / 8 * p.mu_f * p.d * std::pow(p.eps, -2.65) * cdre;
}

/// The thesis' legacy law (AZTECA, physics.md §3.3.2): Ergun for eps <= 0.8, Wen-Yu above.
/// [WEAK] discontinuous at eps = 0.8: in the Stokes limit Ergun/Wen-Yu = 25 (0.2/0.8) /
/// (3 * 0.8^-2.65) = 1.153 (a 15 % jump), larger at higher Re. Use gidaspow for a smooth law.
inline double beta_ergun_wen_yu(const DragPoint& p) {
  return p.eps <= 0.8 ? beta_ergun(p) : beta_wen_yu(p);
}

/// Weight of Wen-Yu in the Huilin-Gidaspow blend (Lu & Gidaspow 2003; physics.md §3.3.2):
///   phi = 1/2 + arctan(262.5 (0.2 - eps_s)) / pi, eps_s = 1 - eps; phi(0.8) = 1/2.
inline double gidaspow_weight(double eps) {
  return 0.5 + std::atan(262.5 * (eps - 0.8)) / detail::kPi;
}

/// Huilin-Gidaspow blend: beta = (1 - phi) beta_Ergun + phi beta_WenYu, smooth in eps.
/// Stokes limit: the same blend of 25 pi mu d (1-eps)/eps and 3 pi mu d eps^-2.65.
inline double beta_gidaspow(const DragPoint& p) {
  const double w = gidaspow_weight(p.eps);
  return (1.0 - w) * beta_ergun(p) + w * beta_wen_yu(p);
}

/// Beetstra, van der Hoef & Kuipers (2007), AIChE J. 53, 489-501, monodisperse random arrays
/// (lattice-Boltzmann data; van der Hoef et al. 2005, JFM 528, for Re -> 0):
///   F = 10 phi/(1-phi)^2 + (1-phi)^2 (1 + 1.5 sqrt(phi))
///     + 0.413 Re / (24 (1-phi)^2) * [1/(1-phi) + 3 phi (1-phi) + 8.4 Re^-0.343]
///                                 / [1 + 10^(3 phi) Re^-((1 + 4 phi)/2)],
///   F_D = 3 pi mu_f d eps (u - v) F,  phi = 1 - eps,  Re = rho_f eps |u-v| d / mu_f,
/// so beta = 3 pi mu_f d eps F. F is the drag without the mean pressure gradient (its dense
/// Stokes part 10 phi/eps^2 is Carman-Kozeny's 180 per eps, not per eps^2), i.e. the model-A
/// drag. Validity (the paper): 0.1 <= phi <= 0.6, Re <= 1000; fit within about 10 % of the
/// simulations. Below phi = 0.1 it tends to Stokes at low Re but overshoots the isolated-sphere
/// drag at high Re (F = 30.8 against Schiller-Naumann's 18.3 at phi = 0, Re = 1000). The
/// Re-term is evaluated multiplied through by Re^p, p = (1 + 4 phi)/2, so that Re = 0 gives
/// the Stokes part (to 1e-90).
/// Stokes limit: beta -> 3 pi mu_f d eps [10 phi/eps^2 + eps^2 (1 + 1.5 sqrt(phi))].
inline double beta_beetstra(const DragPoint& p) {
  const double phi = std::max(1.0 - p.eps, 0.0), e2 = p.eps * p.eps; // sqrt(phi) needs >= 0
  const double re = std::max(reynolds(p), detail::kReFloor);
  const double stokes = 10.0 * phi / e2 + e2 * (1.0 + 1.5 * std::sqrt(phi));
  const double ex = 0.5 * (1.0 + 4.0 * phi);
  const double lre = std::log(re);
  const double re_p = std::exp(ex * lre); // Re^p
  const double num = (1.0 / p.eps + 3.0 * phi * p.eps) * re * re_p +
                     8.4 * std::exp((0.657 + ex) * lre); // Re^(1 + p), Re^(1 - 0.343 + p)
  const double den = re_p + std::pow(10.0, 3.0 * phi);
  const double inertial = 0.413 / (24.0 * e2) * num / den;
  return 3.0 * detail::kPi * p.mu_f * p.d * p.eps * (stokes + inertial);
}

/// Schiller & Naumann (1933), the standard drag curve of an isolated sphere (Clift, Grace &
/// Weber 1978, §5.4): C_D Re = 24 (1 + 0.15 Re^0.687) for Re < 1000, 0.44 Re above, on the
/// interstitial slip Re_p = rho_f |u-v| d / mu_f, with no voidage function:
/// beta = pi/8 mu_f d (C_D Re_p). Stokes limit: 3 pi mu_f d exactly. For single particles,
/// dilute suspensions and one-way checks; it ignores hindrance (a bed expands far too much).
inline double beta_schiller_naumann(const DragPoint& p) {
  const double re = p.rho_f * p.slip * p.d / p.mu_f;
  const double cdre = re < 1000.0 ? 24.0 * (1.0 + 0.15 * std::pow(re, 0.687)) : 0.44 * re;
  return detail::kPi / 8 * p.mu_f * p.d * cdre;
}

/// Tenneti, Garg & Subramaniam (2011), Int. J. Multiphase Flow 37, 1072-1092, Eq. (10): fixed
/// random arrays, particle-resolved DNS, 0.1 <= phi <= 0.5, 0.01 <= Re <= 300:
///   F = F_isol / eps^3 + F_phi + F_phiRe,   F_isol = 1 + 0.15 Re^0.687,
///   F_phi = 5.81 phi / eps^3 + 0.48 phi^(1/3) / eps^4,
///   F_phiRe = phi^3 Re (0.95 + 0.61 phi^3 / eps^2),   phi = 1 - eps, Re on the superficial slip,
/// F the whole fluid force on a particle (mean pressure gradient included) over
/// 3 pi mu_f d eps |u-v|. The model-A drag (the pressure gradient acts on the particle
/// separately) is eps times that force: beta = 3 pi mu_f d eps^2 F. At phi = 0 this is
/// Schiller-Naumann's curve (without its switch at Re = 1000).
inline double beta_tenneti(const DragPoint& p) {
  const double re = reynolds(p);
  const double eps = p.eps, phi = std::max(1.0 - eps, 0.0);
  const double e3 = eps * eps * eps, phi3 = phi * phi * phi;
  const double f = (1.0 + 0.15 * std::pow(re, 0.687)) / e3 + 5.81 * phi / e3 +
                   0.48 * std::cbrt(phi) / (e3 * eps) +
                   phi3 * re * (0.95 + 0.61 * phi3 / (eps * eps));
  return 3.0 * detail::kPi * p.mu_f * p.d * eps * eps * f;
}

/// Rong, Dong & Yu (2013), Chem. Eng. Sci. 99, 44-58 (lattice-Boltzmann, 0.4 <= eps <= 0.9,
/// 1 <= Re <= 1000): Di Felice's form with the exponent
///   chi = 2.65 (eps + 1) - (5.3 - 3.5 eps) eps^2 exp(-(1.5 - log10 Re)^2 / 2),
/// beta = pi/8 mu_f d eps^(1-chi) (C_D0 Re), C_D0 Re = (0.63 sqrt(Re) + 4.8)^2 (Dallavalle).
/// At eps = 1 it is Di Felice's (the same single-sphere drag).
inline double beta_rong(const DragPoint& p) {
  const double re = reynolds(p), eps = p.eps;
  const double t = 1.5 - std::log10(std::max(re, detail::kReFloor));
  const double chi = 2.65 * (eps + 1.0) - (5.3 - 3.5 * eps) * eps * eps * std::exp(-0.5 * t * t);
  const double s = 0.63 * std::sqrt(re) + 4.8;
  return detail::kPi / 8 * p.mu_f * p.d * std::pow(eps, 1.0 - chi) * (s * s);
}

/// Law functors: a static `beta(DragPoint)` each, for templated loops (no call per particle
/// through a pointer). `kLaw` ties a functor to its enum value.
struct DiFelice {
  static constexpr config::DragLaw kLaw = config::DragLaw::DiFelice;
  static double beta(const DragPoint& p) { return beta_di_felice(p); }
};
struct ErgunWenYu {
  static constexpr config::DragLaw kLaw = config::DragLaw::ErgunWenYu;
  static double beta(const DragPoint& p) { return beta_ergun_wen_yu(p); }
};
struct Gidaspow {
  static constexpr config::DragLaw kLaw = config::DragLaw::Gidaspow;
  static double beta(const DragPoint& p) { return beta_gidaspow(p); }
};
struct Beetstra {
  static constexpr config::DragLaw kLaw = config::DragLaw::Beetstra;
  static double beta(const DragPoint& p) { return beta_beetstra(p); }
};
struct SchillerNaumann {
  static constexpr config::DragLaw kLaw = config::DragLaw::SchillerNaumann;
  static double beta(const DragPoint& p) { return beta_schiller_naumann(p); }
};
struct Tenneti {
  static constexpr config::DragLaw kLaw = config::DragLaw::Tenneti;
  static double beta(const DragPoint& p) { return beta_tenneti(p); }
};
struct Rong {
  static constexpr config::DragLaw kLaw = config::DragLaw::Rong;
  static double beta(const DragPoint& p) { return beta_rong(p); }
};

/// Calls f(Law{}) with the functor of `law`: the one switch, outside any loop. `f` is a
/// generic lambda whose body holds the loop, instantiated once per law.
template <class F> decltype(auto) with_drag_law(config::DragLaw law, F&& f) {
  switch (law) {
  case config::DragLaw::ErgunWenYu:
    return f(ErgunWenYu{});
  case config::DragLaw::Gidaspow:
    return f(Gidaspow{});
  case config::DragLaw::Beetstra:
    return f(Beetstra{});
  case config::DragLaw::SchillerNaumann:
    return f(SchillerNaumann{});
  case config::DragLaw::Tenneti:
    return f(Tenneti{});
  case config::DragLaw::Rong:
    return f(Rong{});
  case config::DragLaw::DiFelice:
    break;
  }
  return f(DiFelice{});
}

/// beta [kg/s] of one particle by law (a switch per call: set-up, tests, diagnostics; loops
/// use with_drag_law or drag_coefficients).
inline double beta(config::DragLaw law, const DragPoint& p) {
  return with_drag_law(law, [&](auto L) { return decltype(L)::beta(p); });
}

/// The terminal slip at the voidage of `p`: the slip s with beta(s) s = w [N] (the drag carries
/// the weight w), by bisection (beta(s) s grows with s for every law); p.slip is ignored.
/// Returns 0 for w <= 0 and -1 if w is not reached below 1e3 m/s.
double terminal_slip(config::DragLaw law, DragPoint p, double w);

/// Richardson & Zaki's (1954) wall term as a drag factor (coupling.wall_hindrance): in a
/// column of hydraulic diameter `column` [m] a particle of diameter d settles at
/// u_i = u_t 10^(-d / column) instead of its terminal speed u_t (the law's at eps = 1 under the
/// weight w [N]). The factor f = F(u_t) / F(u_i) of the law's drag at eps = 1 makes f beta give
/// exactly u_i; applied to every voidage it shifts the bed's whole expansion curve by the same
/// u_i / u_t, as the correlation does (n unchanged). f lies between 10^(d/D) (Stokes drag,
/// F ~ u; also the limit for w <= 0) and 10^(2 d/D) (Newton, F ~ u^2).
double wall_hindrance_factor(config::DragLaw law, double d, double rho_f, double mu_f, double w,
                             double column);

/// The wall hindrance factors of a case (coupling.wall_hindrance = "richardson-zaki"), per
/// particle type and diameter: wall_hindrance_factor() under the case's initial gravity, in the
/// column's hydraulic diameter (config::hydraulic_diameter), tabulated at 65 diameters over a
/// size distribution's range and interpolated linearly (a monodisperse type has one value).
class WallHindrance {
public:
  explicit WallHindrance(const config::Case& c);
  double factor(int type, double d) const {
    const Table& t = types_[std::size_t(type)];
    if (t.f.size() == 1) return t.f[0];
    const double s = std::clamp((d - t.d0) / t.step, 0.0, double(t.f.size() - 1) - 1e-9);
    const auto i = std::size_t(s);
    return t.f[i] + (s - double(i)) * (t.f[i + 1] - t.f[i]);
  }
  /// One line per type: its factor (range) and u_i / u_t, for the set-up log and --check.
  std::string describe(const config::Case& c) const;

private:
  struct Table {
    double d0 = 0, step = 1;
    std::vector<double> f;
  };
  std::vector<Table> types_;
  double column_ = 0;
};

/// Drag force on the particle [N]: F_D = beta (u - v); beta [kg/s], u, v [m/s].
inline Vec3 drag_force(double beta, const Vec3& u, const Vec3& v) {
  return beta * (u - v);
}

/// Pressure-gradient force on a sphere of diameter d [m] (model A, physics.md §1.2):
/// F_P = -V grad P, V = pi d^3 / 6, grad P [Pa/m] the full (hydrostatic included) pressure
/// gradient at the centre. In fluid at rest grad P = rho_f g and this is the buoyancy.
inline Vec3 pressure_gradient_force(double d, const Vec3& grad_p) {
  return (-detail::kPi / 6.0 * d * d * d) * grad_p;
}

/// Per-particle inputs of drag_coefficients(); spans of one length n (owned particles).
struct DragInputs {
  std::span<const double> eps; ///< voidage at the particle [-] (clamped, see config::Drag)
  std::span<const Vec3> u;     ///< interstitial fluid velocity at the particle [m/s]
  std::span<const Vec3> v;     ///< particle velocity [m/s]
  std::span<const double> d;   ///< diameter [m]
  double rho_f = 0;            ///< fluid density [kg/m^3]
  double mu_f = 0;             ///< fluid viscosity [Pa s]
};

/// beta[i] [kg/s] for every particle with the law of `c` (one switch, then a monomorphic
/// loop); eps is clamped to [c.min_voidage, 1]. Reads `in`, writes `beta` (length n).
void drag_coefficients(const config::Drag& c, const DragInputs& in, std::span<double> beta);

} // namespace px::coupling
