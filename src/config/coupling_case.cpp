/// The [coupling] section: read, validate, describe (physics.md §1.2, §3, §7).
#include "sections.hpp"

#include <algorithm>
#include <fmt/format.h>

namespace px::config {

namespace {
/// The smallest filter width in largest cell edges: at one cell the filtered source is still
/// resolved to within the correction's error (docs/verification.md, self-induced slip).
constexpr double kMinFilterCells = 1.0;
} // namespace

double hydraulic_diameter(const Domain& d) {
  const double lx = d.size[0], ly = d.size[1];
  const double perimeter = (d.periodic[0] ? 0.0 : 2 * ly) + (d.periodic[1] ? 0.0 : 2 * lx);
  return perimeter > 0 ? 4 * lx * ly / perimeter : 0.0;
}

void read_coupling(Table& top, Case& c) {
  Coupling& k = c.coupling;
  k.enabled = c.fluid.enabled && c.ntypes() > 0;
  if (!k.enabled) {
    if (top.has("coupling"))
      top.fail("coupling", "is given but the case does not have both a [fluid] section and "
                           "[[particles]]: the coupling joins the two");
    return;
  }
  Table t = top.sub("coupling");
  k.voidage_method = t.choice("voidage_method", "cube", {"cube", "centre"}) == "cube"
                         ? VoidageMethod::Cube
                         : VoidageMethod::Centre;
  if (t.is_array("voidage_ratio")) {
    const auto r = t.integers("voidage_ratio", 3, std::nullopt, Range{1, 64});
    k.voidage_ratio = {int(r[0]), int(r[1]), int(r[2])};
  } else {
    const int r = int(t.integer("voidage_ratio", 1, Range{1, 64}));
    k.voidage_ratio = {r, r, r};
  }
  k.voidage_floor = t.real("voidage_floor", 0.3, Range{0, 1, true, true});
  k.voidage_abort = t.real("voidage_abort", 0.05, Range{0, 1, false, true});
  if (k.voidage_abort >= k.voidage_floor)
    t.fail("voidage_abort", fmt::format("= {} must lie below voidage_floor = {}: the run stops "
                                        "below the abort threshold, the closures see the floor",
                                        k.voidage_abort, k.voidage_floor));
  std::vector<std::string> laws(kDragLawNames.begin(), kDragLawNames.end());
  k.drag.law = *drag_law_from_name(t.choice("drag", "di-felice", laws));
  k.drag.min_voidage = t.real("drag_min_voidage", 0.25, Range{0, 1, true, true});
  k.dtratio = int(t.integer("dtratio", 1, Range{1, 10000}));
  k.two_way = t.choice("mode", "two-way", {"two-way", "one-way"}) == "two-way";
  k.filter_width = t.real("filter_width", 0.0, Range::nonnegative());
  if (k.filter_width > 0) {
    double hmax = 0;
    for (int a = 0; a < 3; ++a)
      if (c.domain.cells[a] > 1) hmax = std::max(hmax, c.domain.size[a] / c.domain.cells[a]);
    if (k.filter_width < kMinFilterCells * hmax)
      t.fail("filter_width",
             fmt::format("= {} m is below the largest fluid cell edge, {} m: the grid must "
                         "resolve the filter for the self-induced slip to be independent of "
                         "the cells (use 0 for no filter, or >= {} m)",
                         k.filter_width, hmax, kMinFilterCells * hmax));
    if (k.voidage_ratio != std::array<int, 3>{1, 1, 1})
      t.fail("filter_width", "is set with a voidage_ratio > 1: the filter smooths the voidage "
                             "over its own width (remove voidage_ratio, or the filter)");
    if (!k.two_way)
      t.fail("filter_width", "is set in one-way mode, where the particles put nothing into the "
                             "fluid to filter (remove it, or use mode = \"two-way\")");
  }
  k.self_slip_correction = t.boolean("self_slip_correction", k.filter_width > 0);
  k.cell_sampling = t.choice("sampling", "trilinear", {"trilinear", "cell"}) == "cell";
  k.wall_hindrance =
      t.choice("wall_hindrance", "none", {"none", "richardson-zaki"}) == "richardson-zaki";
  if (k.wall_hindrance && hydraulic_diameter(c.domain) == 0)
    t.fail("wall_hindrance", "= \"richardson-zaki\" needs walls: the column is periodic in x "
                             "and y (set domain.periodic to false on an axis, or use \"none\")");
  k.forces_per_fluid_step =
      t.choice("force_update", "substep", {"substep", "fluid-step"}) == "fluid-step";
  if (k.self_slip_correction && k.filter_width == 0)
    t.fail("self_slip_correction", "= true needs a filter_width: the correction is the "
                                   "disturbance of a Gaussian-filtered source");
  t.finish();
  validate(k);
  if (c.run.from_end_time) // end on a fluid step: round up to a multiple of dtratio
    c.run.steps = (c.run.steps + k.dtratio - 1) / k.dtratio * k.dtratio;
  if (c.run.steps % k.dtratio != 0)
    top.fail("run", fmt::format("steps = {} is not a multiple of coupling.dtratio = {}: the run "
                                "ends on a fluid step",
                                c.run.steps, k.dtratio));
  const auto& v = c.fluid.voidage;
  if (v.value != 1.0 || !v.regions.empty() || v.random || v.wave_amplitude > 0)
    top.fail("fluid", "has a prescribed [fluid.voidage] but the case has particles: the voidage "
                      "comes from the particles (remove [fluid.voidage])");
  for (const auto& src : c.fluid.sources)
    if (src.kind == Source::Kind::Ergun)
      top.fail("fluid", "has an Ergun [[fluid.sources]] but the case has particles: their drag "
                        "comes from coupling.drag (a force source is allowed)");
}

std::string describe_coupling(const Case& c) {
  const Coupling& k = c.coupling;
  if (!k.enabled) return "";
  return fmt::format(
      "[coupling] drag = {} (voidage clamped to >= {}), model A: -V grad P + drag on particles\n"
      "           voidage {} method on cells of {} x {} x {} fluid cells, floor {}, abort below "
      "{}\n"
      "           dtratio = {}: fluid dt = {:.6g} s, {} fluid steps; mode = {}\n{}{}{}{}",
      name(k.drag.law), k.drag.min_voidage, name(k.voidage_method), k.voidage_ratio[0],
      k.voidage_ratio[1], k.voidage_ratio[2], k.voidage_floor, k.voidage_abort, k.dtratio,
      k.dtratio * c.run.dt, c.run.steps / k.dtratio,
      k.two_way ? "two-way" : "one-way (the fluid does not see the particles)",
      // only what differs from the defaults: a restart compares this text with the
      // checkpoint's, and a checkpoint of the defaults must keep restarting
      k.cell_sampling ? "           the drag law sees the voidage of its deposit cells and the "
                        "superficial velocity over it (sampling = \"cell\")\n"
                      : "",
      k.filter_width > 0
          ? fmt::format("           exchange fields filtered by a Gaussian of sigma = {:.4g} m; "
                        "self-induced slip {}\n",
                        k.filter_width,
                        k.self_slip_correction ? "corrected (drag on the undisturbed slip)"
                                               : "not corrected")
          : std::string(),
      k.wall_hindrance
          ? fmt::format("           wall hindrance (Richardson-Zaki): column hydraulic diameter "
                        "{:.4g} m, the drag of each type x its factor (--check prints them)\n",
                        hydraulic_diameter(c.domain))
          : std::string(),
      k.forces_per_fluid_step ? "           fluid forces on the particles sampled once per fluid "
                                "step (force_update = \"fluid-step\")\n"
                              : "");
}

} // namespace px::config
