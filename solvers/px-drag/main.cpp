// px-drag: a drag law's force for given voidage, slip, diameter and fluid, so that a user can
// check a case's setup by hand (issue 16, item 4). No MPI, no case file: the laws are the pure
// kernels of coupling/drag.hpp, the same the solver evaluates per particle.
#include "px/config/drag.hpp"
#include "px/core/error.hpp"
#include "px/coupling/drag.hpp"

#include <CLI/CLI.hpp>
#include <cmath>
#include <fmt/format.h>
#include <numbers>
#include <string>
#include <vector>

namespace {
constexpr double kPi = std::numbers::pi;
} // namespace

int main(int argc, char** argv) {
  CLI::App app{"px-drag: the drag of one particle by a px-hpc drag law (model A: the drag "
               "without the pressure-gradient force -V grad P, which acts on the particle "
               "separately)"};
  std::vector<std::string> names(px::config::kDragLawNames.begin(),
                                 px::config::kDragLawNames.end());
  std::vector<std::string> allowed = names;
  allowed.push_back("all");
  std::string law = "all";
  double eps = 1.0, slip = 0.0, d = 0.0, rho_f = 0.0, mu_f = 0.0, rho_p = 0.0, g = 9.81;
  app.add_option("--law", law, "drag law ([coupling] drag), or all")
      ->check(CLI::IsMember(allowed))
      ->capture_default_str();
  app.add_option("--voidage", eps, "fluid volume fraction at the particle [-]")
      ->check(CLI::Range(1e-6, 1.0))
      ->capture_default_str();
  app.add_option("--slip", slip, "interstitial slip speed |u - v| [m/s]")
      ->check(CLI::Range(0.0, 1e6))
      ->required();
  app.add_option("--diameter", d, "particle diameter [m]")->check(CLI::PositiveNumber)->required();
  app.add_option("--fluid-density", rho_f, "[kg/m^3]")->check(CLI::PositiveNumber)->required();
  app.add_option("--viscosity", mu_f, "fluid dynamic viscosity [Pa s]")
      ->check(CLI::PositiveNumber)
      ->required();
  app.add_option("--particle-density", rho_p,
                 "[kg/m^3]: also print the slip at which the drag carries the buoyant weight "
                 "(the terminal slip at this voidage)")
      ->check(CLI::PositiveNumber);
  app.add_option("--gravity", g, "|g| for the buoyant weight [m/s^2]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  const px::coupling::DragPoint p{eps, slip, d, rho_f, mu_f};
  const double re = px::coupling::reynolds(p), stokes = 3 * kPi * mu_f * d;
  fmt::print("voidage {} slip {} m/s, d {} m, fluid {} kg/m^3, {} Pa s: Re = rho eps slip d / mu = "
             "{:.6g} (interstitial Re_p = {:.6g})\n",
             eps, slip, d, rho_f, mu_f, re, re / eps);
  const double vol = kPi / 6 * d * d * d, w = (rho_p - rho_f) * vol * g;
  if (rho_p > 0)
    fmt::print("buoyant weight (rho_p - rho_f) V g = {:.6g} N{}\n", w,
               w <= 0 ? " (not positive: the particle rises or floats; no terminal slip)" : "");
  fmt::print("{:>17} {:>14} {:>14} {:>12}{}\n", "law", "beta [kg/s]", "F_D [N]", "F / Stokes",
             rho_p > 0 && w > 0 ? fmt::format(" {:>18}", "terminal slip [m/s]") : "");
  for (const auto& name : names) {
    if (law != "all" && law != name) continue;
    const auto l = *px::config::drag_law_from_name(name);
    const double b = px::coupling::beta(l, p);
    std::string term;
    if (rho_p > 0 && w > 0) {
      const double s = px::coupling::terminal_slip(l, p, w);
      term = s < 0 ? fmt::format(" {:>18}", "> 1e3") : fmt::format(" {:>18.6g}", s);
    }
    fmt::print("{:>17} {:>14.6g} {:>14.6g} {:>12.6g}{}\n", name, b, b * slip, b / stokes, term);
  }
  if (eps < 0.25)
    fmt::print("note: a run clamps the voidage at the particle to [coupling.drag_min_voidage "
               "(default 0.25), 1] before a law is evaluated\n");
  return 0;
}
