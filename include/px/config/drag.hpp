#pragma once
/// \file Parameters of the fluid-particle drag (physics.md §3.3), part of the `[coupling]`
/// table of a case: `drag = "di-felice" | "ergun-wen-yu" | "gidaspow" | "beetstra"` and
/// `drag_min_voidage` (read by src/config/coupling_case.cpp); docs/design.md, "Coupling: drag",
/// describes the laws.
#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

namespace px::config {

/// Drag law (physics.md §3.3). The case-file names are name(l).
enum class DragLaw {
  DiFelice,   ///< "di-felice": Di Felice (1994) with the Dallavalle C_D0, the thesis' adopted law
  ErgunWenYu, ///< "ergun-wen-yu": Ergun (eps <= 0.8) / Wen-Yu (eps > 0.8), discontinuous
  Gidaspow,   ///< "gidaspow": Ergun and Wen-Yu blended by Huilin-Gidaspow's arctan around 0.8
  Beetstra,   ///< "beetstra": Beetstra, van der Hoef & Kuipers (2007), monodisperse
  SchillerNaumann, ///< "schiller-naumann": the isolated sphere (Schiller & Naumann 1933)
  Tenneti,         ///< "tenneti": Tenneti, Garg & Subramaniam (2011), particle-resolved DNS
  Rong             ///< "rong": Rong, Dong & Yu (2013), Di Felice's form with a fitted exponent
};
inline constexpr std::size_t kDragLaws = 7;
inline constexpr std::array<std::string_view, kDragLaws> kDragLawNames{
    "di-felice", "ergun-wen-yu", "gidaspow", "beetstra", "schiller-naumann", "tenneti", "rong"};

/// The case-file name of a law.
constexpr std::string_view name(DragLaw l) {
  return kDragLawNames[static_cast<std::size_t>(l)];
}

/// The law named `s` (exact match), or nothing; the reader's error lists drag_law_names().
constexpr std::optional<DragLaw> drag_law_from_name(std::string_view s) {
  for (std::size_t i = 0; i < kDragLaws; ++i)
    if (kDragLawNames[i] == s) return static_cast<DragLaw>(i);
  return std::nullopt;
}

/// All valid names, comma separated, for "unknown drag law" messages.
inline std::string drag_law_names() {
  std::string s;
  for (std::size_t i = 0; i < kDragLaws; ++i) {
    if (i) s += ", ";
    s += '"';
    s += kDragLawNames[i];
    s += '"';
  }
  return s;
}

/// Validated drag parameters, immutable after load.
struct Drag {
  /// `[coupling] drag`: the law; default Di Felice (physics.md §3.3.1, the thesis' choice).
  DragLaw law = DragLaw::DiFelice;
  /// `[coupling] drag_min_voidage` [-], range (0, 1): the voidage at a particle is clamped to
  /// [drag_min_voidage, 1] before a law is evaluated. Every law is singular as eps -> 0
  /// (Di Felice ~ eps^-2.7, Ergun ~ 1/eps, Beetstra ~ 1/eps^2) and interpolated voidages can
  /// leave [0, 1] by round-off or over-packing; 0.25 lies below any random packing (eps ~ 0.36).
  double min_voidage = 0.25;
};

} // namespace px::config
