/// The [magnetic] section: read, validate, describe (physics.md §5).
#include "sections.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>

namespace px::config {

namespace {
const std::vector<std::string> kSourceNames{"uniform", "gradient", "force", "profile", "coil"};
/// Largest coil cache (nodes): 12 doubles a node on every rank, 384 MB.
constexpr double kMaxCacheNodes = 4e6;

std::string vec(const Vec3& v) {
  return fmt::format("[{}, {}, {}]", v[0], v[1], v[2]);
}
} // namespace

const char* name(FieldSourceKind k) {
  return kSourceNames[std::size_t(k)].c_str();
}

bool Magnetic::has_field() const {
  for (const auto& s : sources)
    if (s.kind != FieldSourceKind::Force) return true;
  return false;
}

bool Magnetic::has_force() const {
  for (const auto& s : sources)
    if (s.kind != FieldSourceKind::Uniform) return true;
  return false;
}

void read_magnetic(Table& top, Case& c) {
  Magnetic& m = c.magnetic;
  m.enabled = top.has("magnetic");
  if (!m.enabled) return;
  Table t = top.sub("magnetic");
  if (c.ntypes() == 0)
    top.fail("magnetic", "is given but the case has no [[particles]]: the field acts on them");
  bool susceptible = false;
  for (const auto& p : c.types)
    susceptible = susceptible || p.susceptibility != 0 ||
                  p.susceptibility_distribution.kind != PropertyKind::Constant;
  if (!susceptible)
    top.fail("magnetic", "is given but every particle type has susceptibility = 0: set "
                         "[[particles]] susceptibility (the material's chi, e.g. 0.25) for the "
                         "magnetic ones");
  for (auto& s : t.array_of_tables("source")) {
    FieldSource f;
    const std::string kind = s.choice("kind", std::nullopt, kSourceNames);
    f.kind = FieldSourceKind(std::find(kSourceNames.begin(), kSourceNames.end(), kind) -
                             kSourceNames.begin());
    switch (f.kind) {
    case FieldSourceKind::Uniform:
      f.b0 = s.vec3("B", std::nullopt);
      break;
    case FieldSourceKind::Gradient:
      f.b0 = s.vec3("B", Vec3(0, 0, 0));
      f.gradient = s.vec3("gradient", std::nullopt);
      for (int a = 0; a < 3; ++a)
        if (f.gradient[a] != 0 && c.domain.periodic[a])
          s.fail("gradient", fmt::format("= {} T/m varies the field along {}, which is periodic: "
                                         "the field would jump at the boundary (use a gradient "
                                         "along a walled axis)",
                                         vec(f.gradient), "xyz"[a]));
      break;
    case FieldSourceKind::Force:
      f.force = s.vec3("BgradB", std::nullopt);
      break;
    case FieldSourceKind::Profile: {
      f.z = s.reals("z", std::nullopt);
      f.bz = s.reals("Bz", std::nullopt);
      if (f.z.size() < 2) s.fail("z", "needs at least two heights");
      if (f.bz.size() != f.z.size())
        s.fail("Bz", fmt::format("has {} values for {} heights z: one field value per height",
                                 f.bz.size(), f.z.size()));
      for (std::size_t k = 1; k < f.z.size(); ++k)
        if (!(f.z[k] > f.z[k - 1]))
          s.fail("z", fmt::format("must increase strictly: z[{}] = {} m follows z[{}] = {} m", k,
                                  f.z[k], k - 1, f.z[k - 1]));
      if (c.domain.periodic[2])
        s.fail("kind", "= \"profile\" varies the field along z, which is periodic");
      break;
    }
    case FieldSourceKind::Coil:
      f.centre = s.vec3("centre", std::nullopt);
      f.axis = int(s.choice("axis", "z", {"x", "y", "z"})[0] - 'x');
      f.rectangle = s.choice("shape", "circle", {"circle", "rectangle"}) == "rectangle";
      if (f.rectangle) {
        const auto sides = s.reals("sides", std::nullopt, Range::positive());
        if (sides.size() != 2)
          s.fail("sides", fmt::format("has {} entries: a rectangular coil needs its two side "
                                      "lengths [along x, along y] (axis z; [y, z] for axis x, "
                                      "[z, x] for axis y)",
                                      sides.size()));
        f.side_x = sides[0], f.side_y = sides[1];
      } else {
        f.radius = s.real("radius", std::nullopt, Range::positive());
      }
      f.turns = double(s.integer("turns", 1, Range{1, 1e7}));
      f.current = s.real("current", std::nullopt);
      for (int a = 0; a < 3; ++a)
        if (c.domain.periodic[a])
          s.fail("kind", fmt::format("= \"coil\" in a box periodic along {}: a coil's field is "
                                     "not periodic",
                                     "xyz"[a]));
      break;
    }
    s.finish();
    m.sources.push_back(f);
  }
  if (m.sources.empty())
    t.fail("source", "is required: add at least one [[magnetic.source]] (kind = \"uniform\", "
                     "\"gradient\", \"force\" or \"profile\")");
  double rmin = 0;
  for (const auto& s : m.sources)
    if (s.kind == FieldSourceKind::Coil)
      rmin = rmin == 0 ? s.coil_size() : std::min(rmin, s.coil_size());
  if (rmin > 0) {
    m.coil_cache_spacing = t.real("coil_cache_spacing", rmin / 32, Range::nonnegative());
    if (m.coil_cache_spacing > 0) {
      double nodes = 1;
      for (int a = 0; a < 3; ++a) nodes *= std::floor(c.domain.size[a] / m.coil_cache_spacing) + 2;
      if (nodes > kMaxCacheNodes)
        t.fail("coil_cache_spacing",
               fmt::format("= {} m gives {:.3g} cache nodes over the domain, more than {:.0g} "
                           "(12 values each on every rank): take a larger spacing, or 0 for the "
                           "exact field",
                           m.coil_cache_spacing, nodes, kMaxCacheNodes));
    }
  }
  m.dipoles = t.boolean("dipoles", false);
  m.cutoff = t.real("cutoff", 3.0, Range{1.0, 20.0});
  m.mutual_iterations = int(t.integer("mutual_induction_iterations", 0, Range{0, 100}));
  if (t.has("update_every") && t.is_string("update_every")) {
    t.choice("update_every", "auto", {"auto"});
  } else if (t.has("update_every")) {
    m.update_every = int(t.integer("update_every", 1, Range{1, 1000}));
    m.update_auto = false;
    if (!m.dipoles)
      t.fail("update_every", "holds the induced dipoles' forces, but dipoles = false: remove it");
  }
  if (m.mutual_iterations > 0 && !m.dipoles)
    t.fail("mutual_induction_iterations", "needs dipoles = true (the neighbours' dipole fields)");
  if (m.dipoles && !m.has_field())
    t.fail("dipoles", "= true needs a field to magnetize the particles: a source of kind "
                      "\"uniform\", \"gradient\" or \"profile\" (\"force\" gives only (B.grad)B)");
  if (t.has("chain_drag")) {
    Table d = t.sub("chain_drag");
    auto& cd = m.chain_drag;
    cd.enabled = true;
    if (!c.coupling.enabled)
      t.fail("chain_drag", "reduces the fluid's drag, but the case has no [fluid] (or no "
                           "[[particles]]): remove [magnetic.chain_drag]");
    if (!m.has_field())
      t.fail("chain_drag", "needs a field: its chain strength grows with |B|^2, and \"force\" "
                           "sources give only (B.grad)B");
    cd.coefficient = d.real("coefficient", 0.56, Range::nonnegative());
    cd.exponent = d.real("exponent", 0.62, Range::positive());
    cd.min_factor = d.real("min_factor", 0.2, Range{1e-3, 1.0});
    d.finish();
  }
  t.finish();
}

std::string describe_magnetic(const Case& c) {
  const Magnetic& m = c.magnetic;
  if (!m.enabled) return "";
  std::string o;
  for (std::size_t k = 0; k < m.sources.size(); ++k) {
    const FieldSource& s = m.sources[k];
    std::string what;
    switch (s.kind) {
    case FieldSourceKind::Uniform:
      what = fmt::format("B = {} T", vec(s.b0));
      break;
    case FieldSourceKind::Gradient: {
      const double div = s.gradient[0] + s.gradient[1] + s.gradient[2];
      what = fmt::format(
          "B_a = B0_a + G_a x_a, B0 = {} T, G = {} T/m{}", vec(s.b0), vec(s.gradient),
          div != 0 ? fmt::format(" (div B = {} T/m: not a free-space field)", div) : std::string());
      break;
    }
    case FieldSourceKind::Force:
      what = fmt::format("(B.grad)B = {} T^2/m, no field", vec(s.force));
      break;
    case FieldSourceKind::Profile:
      what = fmt::format("axial profile B_z(z), {} points over z = {}..{} m, B_z = {}..{} T",
                         s.z.size(), s.z.front(), s.z.back(),
                         *std::min_element(s.bz.begin(), s.bz.end()),
                         *std::max_element(s.bz.begin(), s.bz.end()));
      break;
    case FieldSourceKind::Coil:
      what = s.rectangle
                 ? fmt::format("rectangular coil, axis {}, centre {} m, sides {} x {} m, {} turns "
                               "x {} A",
                               "xyz"[s.axis], vec(s.centre), s.side_x, s.side_y, s.turns, s.current)
                 : fmt::format("circular coil, axis {}, centre {} m, radius {} m, {} turns x {} A "
                               "(B at the centre {:.6g} T)",
                               "xyz"[s.axis], vec(s.centre), s.radius, s.turns, s.current,
                               kMu0 * s.turns * s.current / (2 * s.radius));
      break;
    }
    o +=
        fmt::format("{} source {}: {}\n", k == 0 ? "[magnetic]" : "          ", name(s.kind), what);
  }
  bool coils = false;
  for (const auto& s : m.sources) coils = coils || s.kind == FieldSourceKind::Coil;
  if (coils)
    o += m.coil_cache_spacing > 0
             ? fmt::format("           coil field and gradient cached on a grid of {} m, "
                           "trilinear between nodes\n",
                           m.coil_cache_spacing)
             : "           coil field evaluated exactly at every particle (no cache)\n";
  o += fmt::format(
      "           magnetophoretic force {}; induced point dipoles {}\n",
      m.has_force() ? "on" : "none (no gradient)",
      m.dipoles
          ? fmt::format("on, cut off at {} (r_i + r_j){}, {}", m.cutoff,
                        m.mutual_iterations > 0
                            ? fmt::format(", mutual induction ({} iterations)", m.mutual_iterations)
                            : std::string(),
                        m.update_every == 1
                            ? std::string("evaluated every step")
                            : fmt::format("evaluated every {} steps and held in between{}",
                                          m.update_every,
                                          m.update_auto ? " (auto: within t_c / 5)" : ""))
          : "off");
  if (m.chain_drag.enabled) {
    const auto& cd = m.chain_drag;
    o += fmt::format("           chain drag reduction: drag x clamp(1 - {} S^{}, {}, 1), S = "
                     "chi_eff^2 |B|^2 / (mu0 (rho_p - rho_f) |g| d)\n",
                     cd.coefficient, cd.exponent, cd.min_factor);
  }
  return o;
}

} // namespace px::config
