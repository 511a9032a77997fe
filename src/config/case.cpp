#include "px/config/case.hpp"
#include "px/config/hertz.hpp"

#include "reader.hpp"
#include "sections.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <numbers>
#include <sstream>

namespace px::config {

namespace {
constexpr double kPi = std::numbers::pi;

double sphere_volume(double d) {
  return kPi * d * d * d / 6.0;
}
double zeta_from_restitution(double e) {
  // Damped oscillator: e = exp(-pi zeta / sqrt(1 - zeta^2))  =>  zeta = -ln e / sqrt(pi^2 + ln^2 e)
  const double l = std::log(e);
  return -l / std::sqrt(kPi * kPi + l * l);
}

const std::vector<std::string> kIntegrators{"velocity-verlet", "euler", "symplectic-euler",
                                            "adams-bashforth-2"};
const std::vector<std::string> kSizeKinds{"monodisperse", "uniform", "normal", "lognormal",
                                          "discrete"};

/// Longest run: 1e15 steps (int64 holds 9e18; times t = step dt stay exact integers in double).
constexpr double kMaxSteps = 1e15;
/// Largest particle count of one placement: 1e12 (a memory check per rank follows at set-up).
constexpr double kMaxParticles = 1e12;
/// Particle diameters: 0.1 um (below it a continuum drag and a soft-sphere contact stop making
/// sense) to 1 m.
const Range kDiameter{1e-7, 1.0};

SizeDistribution read_size(Table& t) {
  SizeDistribution s;
  const std::string k = t.choice("size_distribution", "monodisperse", kSizeKinds);
  s.kind = SizeKind(std::find(kSizeKinds.begin(), kSizeKinds.end(), k) - kSizeKinds.begin());
  switch (s.kind) {
  case SizeKind::Monodisperse:
    s.d = t.real("diameter", std::nullopt, kDiameter);
    break;
  case SizeKind::Uniform:
  case SizeKind::Normal:
  case SizeKind::Lognormal:
    s.d_min = t.real("d_min", std::nullopt, kDiameter);
    s.d_max = t.real("d_max", std::nullopt, kDiameter);
    if (s.d_max < s.d_min)
      t.fail("d_max", fmt::format("= {} is smaller than d_min = {}", s.d_max, s.d_min));
    if (s.kind != SizeKind::Uniform) {
      s.d_mean = t.real("d_mean", std::nullopt, kDiameter);
      s.d_std = t.real("d_std", std::nullopt, Range::positive());
      if (s.d_mean < s.d_min || s.d_mean > s.d_max)
        t.fail("d_mean", fmt::format("= {} lies outside [d_min, d_max] = [{}, {}]", s.d_mean,
                                     s.d_min, s.d_max));
    }
    break;
  case SizeKind::Discrete: {
    s.diameters = t.reals("diameters", std::nullopt, kDiameter);
    s.fractions = t.reals("fractions", std::nullopt, Range::positive());
    if (s.diameters.empty()) t.fail("diameters", "must list at least one diameter");
    if (s.fractions.size() != s.diameters.size())
      t.fail("fractions", fmt::format("has {} entries but diameters has {}: give one number "
                                      "fraction per diameter",
                                      s.fractions.size(), s.diameters.size()));
    double sum = 0;
    for (double f : s.fractions) sum += f;
    if (std::abs(sum - 1.0) > 1e-9)
      t.fail("fractions", fmt::format("sum to {}: number fractions must sum to 1", sum));
    break;
  }
  }
  return s;
}

/// `<key>_distribution` ("constant", "uniform", "normal") with `<key>_min`, `<key>_max` and, for
/// "normal", `<key>_std`, about the type's value of `key` (which must lie in [min, max]).
PropertyDistribution read_property(Table& t, const std::string& key, double value, Range r) {
  PropertyDistribution d;
  const std::string k =
      t.choice(key + "_distribution", "constant", {"constant", "uniform", "normal"});
  if (k == "constant") return d;
  d.kind = k == "uniform" ? PropertyKind::Uniform : PropertyKind::Normal;
  d.lo = t.real(key + "_min", std::nullopt, r);
  d.hi = t.real(key + "_max", std::nullopt, r);
  if (!(d.hi > d.lo))
    t.fail(key + "_max", fmt::format("= {} must exceed {}_min = {}", d.hi, key, d.lo));
  if (value < d.lo || value > d.hi)
    t.fail(key, fmt::format("= {} lies outside [{}_min, {}_max] = [{}, {}]: with a distribution "
                            "it is the mean",
                            value, key, key, d.lo, d.hi));
  if (d.kind == PropertyKind::Normal) d.std = t.real(key + "_std", std::nullopt, Range::positive());
  return d;
}

/// output.probe_every and [[output.probe]] (docs/case-reference.md, "[output]").
void read_probes(Table& t, Case& c) {
  c.output.probe_every = t.integer("probe_every", 1, Range{1, 1e15});
  const Vec3& L = c.domain.size;
  for (Table& q : t.array_of_tables("probe")) {
    if (!c.fluid.enabled)
      q.fail("name", "a pressure probe needs the fluid: this case has no [fluid] section");
    Probe p;
    p.name = q.string("name", std::nullopt);
    const bool ok = !p.name.empty() && std::all_of(p.name.begin(), p.name.end(), [](char ch) {
      return std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-' || ch == '.';
    });
    if (!ok)
      q.fail("name", fmt::format("= \"{}\": a probe name heads a column of probes.csv; use "
                                 "letters, digits, '_', '-' and '.' only",
                                 p.name));
    for (const Probe& o : c.output.probes)
      if (o.name == p.name)
        q.fail("name",
               fmt::format("= \"{}\" is used by an earlier probe: names must be unique", p.name));
    p.position = q.vec3("position", std::nullopt);
    for (int k = 0; k < 3; ++k)
      if (!(p.position[k] >= 0 && p.position[k] <= L[k]))
        q.fail("position", fmt::format("[{}] = {} m lies outside the domain [0, {}] m along {}", k,
                                       p.position[k], L[k], "xyz"[k]));
    q.finish();
    c.output.probes.push_back(p);
  }
}

/// [output.bubbles] (docs/case-reference.md, "[output]").
void read_bubbles(Table& t, Case& c) {
  if (!t.has("bubbles")) return;
  Table b = t.sub("bubbles");
  Bubbles& s = c.output.bubbles;
  if (!c.fluid.enabled)
    t.fail("bubbles", "are found in the fluid's voidage: this case has no [fluid] section");
  s.enabled = true;
  s.every = b.integer("every", std::nullopt, Range{1, 1e15});
  s.threshold = b.real("threshold", 0.8, Range{0.0, 1.0, true, true});
  s.min_cells = int(b.integer("min_cells", 2, Range{1, 1e9}));
  s.z_min = b.real("z_min", 0.0, Range{0.0, c.domain.size[2]});
  const std::string view = b.choice("view", "wall-layer", {"wall-layer", "depth-average"});
  s.depth_average = view == "depth-average";
  s.slice_layer = int(b.integer("slice_layer", 0, Range::nonnegative()));
  if (s.slice_layer >= c.domain.cells[1])
    b.fail("slice_layer", fmt::format("= {} is not a y cell layer: the grid has {} (0 to {})",
                                      s.slice_layer, c.domain.cells[1], c.domain.cells[1] - 1));
  if (s.depth_average && b.has("slice_layer"))
    b.fail("slice_layer", "is for view = \"wall-layer\"; \"depth-average\" averages every layer");
  b.finish();
}

/// One law table. `def`: the parent law (nullptr for [contact.particle]); `wall`: a wall table
/// (it may name the wall's material under Hertz-Mindlin).
ContactLaw read_law(Table& t, const ContactLaw* def, const ContactSection& cs, bool wall) {
  ContactLaw c;
  const bool hertz = cs.kind == ContactKind::HertzMindlin;
  const char* ktxt = hertz ? "hertz-mindlin" : "linear";
  if (hertz) {
    for (const char* k : {"kn", "kt", "tangential_damping_ratio"})
      if (t.has(k))
        t.fail(k, "is a key of contact.model = \"linear\"; with \"hertz-mindlin\" the "
                  "stiffnesses follow from youngs_modulus and poisson_ratio of the [[particles]] "
                  "(and of [contact.wall] for the walls), the damping from restitution");
    if (wall) {
      c.wall_youngs_modulus =
          t.real("youngs_modulus", def ? def->wall_youngs_modulus : 0.0, Range{1e3, 1e13});
      c.wall_poisson_ratio = t.real("poisson_ratio", def ? def->wall_poisson_ratio : 0.0,
                                    Range{0.0, 0.5, false, true});
      if (t.has("poisson_ratio") && c.wall_youngs_modulus == 0)
        t.fail("poisson_ratio", "is given without youngs_modulus: the wall's material needs both");
    } else {
      for (const char* k : {"youngs_modulus", "poisson_ratio"})
        if (t.has(k))
          t.fail(k, "is a property of a material: give it in [[particles]] (per type) or in "
                    "[contact.wall] / [[contact.walls]] (the walls)");
    }
  } else {
    for (const char* k : {"youngs_modulus", "poisson_ratio"})
      if (t.has(k))
        t.fail(k, fmt::format("is a key of contact.model = \"hertz-mindlin\"; the {} law takes "
                              "kn and kt",
                              ktxt));
    c.kn = t.real("kn", def ? std::optional(def->kn) : std::nullopt, Range::positive());
    // kt defaults to 2/7 kn (equal normal and tangential periods, physics.md §4.8), or to the
    // inherited kt when this table only overrides other keys.
    const double kt_def = (def && !t.has("kn")) ? def->kt : 2.0 / 7.0 * c.kn;
    c.kt = t.real("kt", kt_def, Range::nonnegative());
  }
  // Hertz: below e = 0.01 the contact lasts over 8.4 scaled times (3.2 undamped): overdamped
  c.restitution =
      t.real("restitution", def ? std::optional(def->restitution) : std::nullopt,
             hertz ? Range{kHertzMinRestitution, 1.0, false, false} : Range{0.0, 1.0, true, false});
  c.friction =
      t.real("friction", def ? std::optional(def->friction) : std::nullopt, Range::nonnegative());
  c.rolling_friction =
      t.real("rolling_friction", def ? def->rolling_friction : 0.0, Range::nonnegative());
  if (hertz) {
    c.alpha = def && def->restitution == c.restitution
                  ? def->alpha
                  : tsuji_alpha(c.restitution, cs.clip_attractive);
  } else {
    c.zeta_n = zeta_from_restitution(c.restitution);
    c.zeta_t =
        t.real("tangential_damping_ratio",
               def && !t.has("restitution") ? std::optional(def->zeta_t) : std::optional(c.zeta_n),
               Range{0.0, 1.0, false, true});
  }
  return c;
}

/// Hertz-Mindlin: the effective moduli of materials (E_a, nu_a) and (E_b, nu_b).
void set_moduli(ContactLaw& l, double ea, double na, double eb, double nb) {
  l.e_star = 1.0 / ((1 - na * na) / ea + (1 - nb * nb) / eb);
  l.g_star = 1.0 / (2 * (2 - na) * (1 + na) / ea + 2 * (2 - nb) * (1 + nb) / eb);
}

int type_index(const Case& c, Table& t, const std::string& key, const std::string& name) {
  for (int i = 0; i < c.ntypes(); ++i)
    if (c.types[i].name == name) return i;
  std::vector<std::string> names;
  for (const auto& ty : c.types) names.push_back(ty.name);
  const std::string near = nearest(name, names);
  std::string list;
  for (const auto& n : names) list += (list.empty() ? "\"" : ", \"") + n + "\"";
  t.fail(key, fmt::format("= \"{}\" is not a particle type; defined types: {}{}", name, list,
                          near.empty() ? "" : fmt::format(" (did you mean \"{}\"?)", near)));
}

/// Lattice capacity of a box for spacing a: sites at lo + (i + 1/2) a.
std::int64_t lattice_capacity(const Vec3& lo, const Vec3& hi, double a) {
  std::int64_t n = 1;
  for (int k = 0; k < 3; ++k)
    n *= std::max<std::int64_t>(0, std::int64_t(std::floor((hi[k] - lo[k]) / a + 1e-9)));
  return n;
}

void apply_override(toml::table& root, const std::string& ov, const std::string& file) {
  const auto eq = ov.find('=');
  if (eq == std::string::npos || eq == 0)
    throw InputError(fmt::format("--set '{}': expected section.key=value (value in TOML syntax, "
                                 "strings in quotes)",
                                 ov));
  const std::string path = ov.substr(0, eq), value = ov.substr(eq + 1);
  toml::table parsed;
  try {
    parsed = toml::parse("v = " + value);
  } catch (const toml::parse_error& e) {
    throw InputError(fmt::format("--set '{}': the value '{}' is not valid TOML ({}); strings "
                                 "need quotes, e.g. --set run.integrator='\"euler\"'",
                                 ov, value, e.description()));
  }
  std::vector<std::string> parts;
  std::stringstream ss(path);
  for (std::string p; std::getline(ss, p, '.');) parts.push_back(p);
  toml::node* cur = &root;
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    const std::string& p = parts[i];
    if (auto* tbl = cur->as_table()) {
      if (!tbl->contains(p)) tbl->insert(p, toml::table{});
      cur = tbl->get(p);
    } else if (auto* arr = cur->as_array()) {
      char* end = nullptr;
      const long idx = std::strtol(p.c_str(), &end, 10);
      if (*end || idx < 0 || std::size_t(idx) >= arr->size())
        throw InputError(
            fmt::format("--set '{}': '{}' must index the array (0..{})", ov, p, arr->size() - 1));
      cur = arr->get(std::size_t(idx));
    } else {
      throw InputError(fmt::format("--set '{}': '{}' is not a table in {}", ov, p, file));
    }
  }
  auto* tbl = cur->as_table();
  if (!tbl)
    throw InputError(fmt::format("--set '{}': parent of '{}' is not a table", ov, parts.back()));
  tbl->insert_or_assign(parts.back(), *parsed.get("v"));
}

Case build(toml::table& root, const std::string& file, const std::string& dir) {
  Case c;
  c.file = file;
  c.name = std::filesystem::path(file).stem().string();
  Table top(&root, "", file);

  // ---- particle types -------------------------------------------------------------------
  auto ptabs = top.array_of_tables("particles");
  if (ptabs.empty() && !top.has("fluid"))
    top.fail("particles", "is required: define at least one particle type with [[particles]] "
                          "(name, density, diameter), or a [fluid] section for a fluid-only case");
  for (auto& t : ptabs) {
    ParticleType p;
    p.name = t.string("name", std::nullopt);
    for (const auto& o : c.types)
      if (o.name == p.name) t.fail("name", fmt::format("= \"{}\" is defined twice", p.name));
    p.density = t.real("density", std::nullopt, Range{1.0, 1e5}); // aerogel .. osmium x 4
    p.density_distribution = read_property(t, "density", p.density, Range{1.0, 1e5});
    p.size = read_size(t);
    // the material (contact.model = "hertz-mindlin"; checked against the model below)
    if (t.has("youngs_modulus")) p.youngs_modulus = t.real("youngs_modulus", 0.0, Range{1e3, 1e13});
    if (t.has("poisson_ratio"))
      p.poisson_ratio = t.real("poisson_ratio", 0.0, Range{0.0, 0.5, false, true});
    // diamagnetic down to -1 (a perfect diamagnet); ferrites reach 1e3-1e4
    p.susceptibility = t.real("susceptibility", 0.0, Range{-1.0, 1e5, true, false});
    p.susceptibility_distribution =
        read_property(t, "susceptibility", p.susceptibility, Range{-1.0, 1e5, true, false});
    t.finish();
    c.types.push_back(p);
  }
  const int nt = c.ntypes();

  // ---- run ---------------------------------------------------------------------------------
  {
    Table t = top.sub("run");
    c.run.dt = t.real("dt", std::nullopt, Range::positive());
    const bool has_steps = t.has("steps"), has_end = t.has("end_time");
    if (has_steps && has_end) t.fail("end_time", "and run.steps are both given: give one of them");
    if (has_end) {
      const double end = t.real("end_time", std::nullopt, Range::positive());
      const double steps = std::round(end / c.run.dt); // in double first: no integer overflow
      if (!(steps <= kMaxSteps))
        t.fail("end_time", fmt::format("= {} s with run.dt = {} s is {:.3g} steps; at most {:.0e} "
                                       "are allowed (the step counter and the times derived from "
                                       "it stay exact below that)",
                                       end, c.run.dt, steps, kMaxSteps));
      c.run.steps = std::int64_t(steps);
      c.run.from_end_time = true;
    } else {
      c.run.steps = t.integer("steps", std::nullopt, Range{0, kMaxSteps});
    }
    const std::string in = t.choice("integrator", "velocity-verlet", kIntegrators);
    c.run.integrator =
        Integrator(std::find(kIntegrators.begin(), kIntegrators.end(), in) - kIntegrators.begin());
    c.run.allow_unsafe_dt = t.boolean("allow_unsafe_dt", false);
    c.run.seed = std::uint64_t(t.integer("seed", 12345, Range::nonnegative()));
    c.run.gravity = t.vec3("gravity", Vec3(0, 0, -9.81));
    t.finish();
  }

  // ---- domain ------------------------------------------------------------------------------
  {
    Table t = top.sub("domain");
    c.domain.size = t.vec3("size", std::nullopt, Range::positive());
    // [x, y] (laterally periodic, walls at the bottom and top) or [x, y, z]
    const std::size_t nper = t.array_size("periodic") == 3 ? 3 : 2;
    auto per = t.booleans("periodic", nper, std::vector<bool>{false, false});
    c.domain.periodic = {per[0], per[1], nper == 3 && per[2]};
    if (c.domain.periodic[2])
      for (const char* k : {"top_wall", "top_exit"})
        if (t.has(k))
          t.fail(k, "is given but domain.periodic[2] = true: a periodic z has no bottom or top");
    c.domain.top_wall = !c.domain.periodic[2] && t.boolean("top_wall", true);
    const bool exit_given = t.has("top_exit");
    c.domain.remove_at_top = t.choice("top_exit", "stop", {"stop", "remove"}) == "remove";
    if (exit_given && c.domain.top_wall)
      t.fail("top_exit", "applies to an open top only: the top is a wall (domain.top_wall = "
                         "true, the default); set top_wall = false, or drop top_exit");
    const double dmax = c.largest_diameter();
    // Default fluid grid: cells of about 3 largest diameters (CFD-DEM rule of thumb), >= 2.
    // A fluid-only case has no particle size to go by: there the cells are required.
    std::optional<std::vector<std::int64_t>> def;
    if (nt > 0) {
      def.emplace(3);
      for (int k = 0; k < 3; ++k)
        (*def)[k] =
            std::max<std::int64_t>(2, std::int64_t(std::floor(c.domain.size[k] / (3 * dmax))));
    }
    auto cells = t.integers("cells", 3, def, Range{1, 1e9});
    for (int k = 0; k < 3; ++k) c.domain.cells[k] = int(cells[k]);
    // PETSc (Debian: 32-bit indices) numbers the cells, and the faces of the staggered grid, with
    // an int: the grid must stay below 2^31 points.
    const double total = double(cells[0] + 1) * double(cells[1] + 1) * double(cells[2] + 1);
    if (total > 2147483647.0)
      t.fail("cells", fmt::format("= [{}, {}, {}]{} gives {:.3g} grid points; PETSc's 32-bit "
                                  "indices hold at most 2^31 - 1: give coarser cells",
                                  cells[0], cells[1], cells[2],
                                  t.has("cells") ? "" : " (the default: cells of 3 d_max)", total));
    t.finish();
  }

  // ---- parallel ----------------------------------------------------------------------------
  {
    Table t = top.sub("parallel");
    auto r = t.integers("ranks", 3, std::vector<std::int64_t>{0, 0, 1}, Range{0, 1e6});
    c.ranks = {int(r[0]), int(r[1]), int(r[2])};
    Balance& b = c.balance;
    b.enabled = t.choice("balance", "none", {"none", "cost"}) == "cost";
    if (b.enabled && nt == 0)
      t.fail("balance", "= \"cost\" balances particles against cells, but the case has no "
                        "[[particles]] (a fluid-only run is balanced by its even blocks)");
    if (b.enabled) {
      b.every = t.integer("balance_every", std::nullopt, Range{1, 1e15});
      b.threshold = t.real("balance_threshold", 1.15, Range{1.0, 100.0, true, false});
      b.weight = t.real("balance_weight", 0.0, Range::nonnegative());
    } else {
      for (const char* k : {"balance_every", "balance_threshold", "balance_weight"})
        if (t.has(k)) t.fail(k, "needs balance = \"cost\"");
    }
    t.finish();
  }

  // ---- neighbour list ------------------------------------------------------------------------
  {
    Table t = top.sub("neighbor");
    c.skin = t.real("skin", nt > 0 ? 0.1 * c.largest_diameter() : 0.0,
                    nt > 0 ? Range::positive() : Range::nonnegative());
    c.spatial_sort = t.choice("sort", "spatial", {"spatial", "id"}) == "spatial";
    t.finish();
  }

  // ---- contact laws (none without particles: the section is then an unknown key) -------------
  if (nt > 0) {
    Table t = top.sub("contact");
    const std::string model = t.choice("model", "linear", {"linear", "hertz-mindlin"});
    c.contact.kind = model == "linear" ? ContactKind::Linear : ContactKind::HertzMindlin;
    const bool hertz = c.contact.kind == ContactKind::HertzMindlin;
    if (hertz)
      c.contact.impact_speed = t.real("impact_speed", 1.0, Range{1e-4, 1e3});
    else if (t.has("impact_speed"))
      t.fail("impact_speed", "is a key of contact.model = \"hertz-mindlin\" (the linear law's "
                             "contact time does not depend on the impact speed)");
    // the materials: every type under Hertz-Mindlin, none under the linear law
    for (int a = 0; a < nt; ++a) {
      for (const char* k : {"youngs_modulus", "poisson_ratio"}) {
        if (hertz && !ptabs[a].has(k))
          ptabs[a].missing(k, "a number: contact.model = \"hertz-mindlin\" takes each type's "
                              "stiffness from youngs_modulus [Pa] and poisson_ratio");
        if (!hertz && ptabs[a].has(k))
          ptabs[a].fail(k, fmt::format("is used by contact.model = \"hertz-mindlin\" only; "
                                       "this case's contact.model is \"{}\" (kn, kt in "
                                       "[contact.particle])",
                                       model));
      }
    }
    c.contact.clip_attractive = t.boolean("clip_attractive_damping", false);
    c.contact.predicted_dashpot =
        t.choice("dashpot_velocity", "predicted", {"predicted", "half-step"}) == "predicted";
    Table tp = t.sub("particle");
    const ContactLaw dpp = read_law(tp, nullptr, c.contact, false);
    tp.finish();
    Table tw = t.sub("wall");
    bool own_wall_law = false;
    for (const char* k : {"kn", "kt", "restitution", "friction", "tangential_damping_ratio",
                          "rolling_friction", "youngs_modulus", "poisson_ratio"})
      own_wall_law = own_wall_law || tw.has(k);
    const ContactLaw dpw = own_wall_law ? read_law(tw, &dpp, c.contact, true) : dpp;
    tw.finish();
    c.contact.pair.assign(nt * nt, dpp);
    c.contact.wall.assign(nt, dpw);
    for (auto& pt : t.array_of_tables("pairs")) {
      auto names = pt.strings("types");
      if (names.size() != 2) pt.fail("types", "must name exactly two particle types");
      const int a = type_index(c, pt, "types", names[0]), b = type_index(c, pt, "types", names[1]);
      const ContactLaw l = read_law(pt, &dpp, c.contact, false);
      pt.finish();
      c.contact.pair[a * nt + b] = c.contact.pair[b * nt + a] = l;
    }
    for (auto& wt : t.array_of_tables("walls")) {
      const int a = type_index(c, wt, "type", wt.string("type", std::nullopt));
      c.contact.wall[a] = read_law(wt, &dpw, c.contact, true);
      wt.finish();
    }
    t.finish();
    if (hertz) {
      for (int a = 0; a < nt; ++a) {
        const auto& A = c.types[a];
        for (int b = 0; b < nt; ++b)
          set_moduli(c.contact.pair[a * nt + b], A.youngs_modulus, A.poisson_ratio,
                     c.types[b].youngs_modulus, c.types[b].poisson_ratio);
        auto& w = c.contact.wall[a];
        const bool own = w.wall_youngs_modulus > 0; // else: a wall of the type's material
        set_moduli(w, A.youngs_modulus, A.poisson_ratio,
                   own ? w.wall_youngs_modulus : A.youngs_modulus,
                   own ? w.wall_poisson_ratio : A.poisson_ratio);
      }
    }
    for (const auto& l : c.contact.pair)
      c.contact.rolling = c.contact.rolling || l.rolling_friction > 0;
    for (const auto& l : c.contact.wall)
      c.contact.rolling = c.contact.rolling || l.rolling_friction > 0;
  }

  // ---- placement -------------------------------------------------------------------------
  auto pls = top.array_of_tables("placement");
  if (pls.empty() && nt > 0)
    top.fail("placement", "is required: add a [[placement]] (method = \"lattice\" or \"file\")");
  for (auto& t : pls) {
    Placement p;
    const std::string m = t.choice("method", std::nullopt, {"lattice", "file"});
    p.method = m == "lattice" ? PlacementMethod::Lattice : PlacementMethod::File;
    p.type =
        nt == 1 && !t.has("type") ? 0 : type_index(c, t, "type", t.string("type", std::nullopt));
    p.velocity = t.vec3("velocity", Vec3(0, 0, 0));
    if (p.method == PlacementMethod::Lattice) {
      p.velocity_jitter = t.real("velocity_jitter", 0.0, Range::nonnegative());
      p.lo = t.vec3("region_lo", Vec3(0, 0, 0));
      p.hi = t.vec3("region_hi", c.domain.size);
      for (int k = 0; k < 3; ++k) {
        if (p.lo[k] < 0 || p.hi[k] > c.domain.size[k] * (1 + 1e-12) || p.hi[k] <= p.lo[k])
          t.fail(p.lo[k] < 0 ? "region_lo" : "region_hi",
                 fmt::format("= [{}, {}, {}] .. [{}, {}, {}] is not a box inside the column "
                             "[0, {}] x [0, {}] x [0, {}]",
                             p.lo[0], p.lo[1], p.lo[2], p.hi[0], p.hi[1], p.hi[2], c.domain.size[0],
                             c.domain.size[1], c.domain.size[2]));
      }
      p.spacing = t.real("spacing", 1.1, Range{1.0, 100.0});
      p.jitter = t.real("jitter", 0.0, Range{0.0, 1.0});
      const double dmax = c.types[p.type].size.largest();
      p.capacity = lattice_capacity(p.lo, p.hi, p.spacing * dmax);
      if (t.has("count") && t.has("bulk_volume"))
        t.fail("bulk_volume", "and count are both given: give one of them");
      if (t.has("packing_fraction") && !t.has("bulk_volume"))
        t.fail("packing_fraction", "applies only with bulk_volume (the count is given directly)");
      if (t.has("bulk_volume")) {
        p.bulk_volume = t.real("bulk_volume", std::nullopt, Range::positive());
        p.packing_fraction = t.real("packing_fraction", 0.6, Range{0.0, 0.74048, true, false});
        // in double first: 1e300 m^3 must not overflow the integer, 1e-30 must not give 0
        const double n =
            std::round(p.packing_fraction * p.bulk_volume / c.types[p.type].size.mean_volume());
        if (!(n >= 1) || !(n <= kMaxParticles))
          t.fail("bulk_volume",
                 fmt::format("= {} m^3 at packing_fraction {} holds {:.3g} particles of type '{}' "
                             "(mean volume {:.4g} m^3): a fill needs 1 to {:.0e} particles",
                             p.bulk_volume, p.packing_fraction, n, c.types[p.type].name,
                             c.types[p.type].size.mean_volume(), kMaxParticles));
        p.count = std::int64_t(n);
      } else {
        p.count = t.integer("count", std::nullopt, Range{1, kMaxParticles});
      }
      if (p.count > p.capacity)
        t.fail(t.has("count") ? "count" : "bulk_volume",
               fmt::format("asks for {} particles but the fill region holds only {} on a lattice "
                           "of spacing {} x d_max = {} m: enlarge region_lo/region_hi, lower the "
                           "count or the spacing",
                           p.count, p.capacity, p.spacing, p.spacing * dmax));
    } else {
      p.path = t.string("path", std::nullopt);
      if (std::filesystem::path(p.path).is_relative())
        p.path = (std::filesystem::path(dir) / p.path).string();
      if (!std::filesystem::exists(p.path))
        t.fail("path", fmt::format("= \"{}\": file not found", p.path));
      const std::string f = t.choice("format", "lammps-data", {"lammps-data", "csv"});
      p.format = f == "csv" ? FileFormat::Csv : FileFormat::LammpsData;
      auto tile = t.integers("tile", 2, std::vector<std::int64_t>{1, 1}, Range{1, 1e4});
      p.tile = {int(tile[0]), int(tile[1])};
      p.offset = t.vec3("offset", Vec3(0, 0, 0));
      p.tile_period = t.vec3("tile_period", Vec3(0, 0, 0), Range::nonnegative());
      for (int k = 0; k < 2; ++k)
        if (p.tile[k] > 1 && p.format == FileFormat::Csv && p.tile_period[k] <= 0)
          t.fail("tile_period", fmt::format("[{}] must be > 0 to tile a CSV file along {} (its box "
                                            "is not in the file)",
                                            k, "xy"[k]));
    }
    t.finish();
    c.placement.push_back(p);
  }

  // ---- fluid ---------------------------------------------------------------------------------
  read_fluid(top, c, dir);
  read_coupling(top, c); // [coupling]: needs fluid, particles and run
  read_magnetic(top, c); // [magnetic]: needs particles and domain
  read_timeline(top, c); // [[timeline]]: needs run, fluid and magnetic

  // ---- output & watchdog -----------------------------------------------------------------
  {
    Table t = top.sub("output");
    c.output.directory = t.string("directory", "output/" + c.name);
    c.output.progress_every = t.integer("progress_every", 0, Range::nonnegative());
    c.output.diagnostics_every = t.integer("diagnostics_every", 0, Range::nonnegative());
    c.output.final_state = t.boolean("final_state", true);
    c.output.frames_every = t.integer("frames_every", 0, Range::nonnegative());
    c.output.float32 = t.choice("precision", "float32", {"float32", "float64"}) == "float32";
    if (t.has("particle_fields")) {
      // the names are checked against the particle field table when the particles are set up
      // (dem::check_output_fields, also by --check): the table knows the enabled models' fields
      c.output.particle_fields = t.strings("particle_fields");
      for (const auto& f : c.output.particle_fields) {
        if (std::count(c.output.particle_fields.begin(), c.output.particle_fields.end(), f) > 1)
          t.fail("particle_fields", fmt::format("lists '{}' twice", f));
      }
      if (nt == 0) t.fail("particle_fields", "is given but the case has no particles");
    }
    c.output.checkpoint_every = t.integer("checkpoint_every", 0, Range::nonnegative());
    c.output.checkpoint_minutes = t.real("checkpoint_minutes", 0.0, Range::nonnegative());
    c.output.checkpoint_keep = int(t.integer("checkpoint_keep", 3, Range{1, 1e6}));
    c.output.checkpoint_at_end = t.boolean("checkpoint_at_end", true);
    read_probes(t, c);
    read_bubbles(t, c);
    t.finish();
  }
  {
    Table t = top.sub("watchdog");
    c.watchdog.max_overlap = t.real("max_overlap", 0.1, Range{0.0, 1.0, true, false});
    t.finish();
  }
  top.finish();

  // ---- cross-checks that need several sections -----------------------------------------------
  const Derived d = derive(c);
  if (nt > 0 && c.run.dt > d.dt_max && !c.run.allow_unsafe_dt) {
    Table t = Table(root.get_as<toml::table>("run"), "run", file);
    t.fail("dt", fmt::format("= {} s exceeds t_c/{} = {:.4g} s for integrator {} (contact time "
                             "t_c = {:.4g} s, set by {}): use dt <= {:.4g} s ({} steps per contact "
                             "recommended), or set run.allow_unsafe_dt = true",
                             c.run.dt, d.min_steps_per_contact, d.dt_max, name(c.run.integrator),
                             d.t_contact, d.t_contact_setter, d.dt_max,
                             c.run.integrator == Integrator::EulerThesis
                                 ? std::string("600 or more (forward Euler gains energy in every "
                                               "contact), or a second-order integrator")
                                 : std::string("20-50")));
  }
  if (c.magnetic.dipoles && c.magnetic.update_auto) // the steps within a fifth of t_c
    c.magnetic.update_every = int(std::clamp(
        std::floor(kDipoleHoldFraction * d.t_contact / c.run.dt), 1.0, double(kMaxAutoDipoleHold)));
  return c;
}

} // namespace

const char* name(ContactKind k) {
  return k == ContactKind::Linear ? "linear" : "hertz-mindlin";
}

const char* name(Integrator i) {
  return kIntegrators[int(i)].c_str();
}
const char* name(SizeKind k) {
  return kSizeKinds[int(k)].c_str();
}

double SizeDistribution::smallest() const {
  switch (kind) {
  case SizeKind::Monodisperse:
    return d;
  case SizeKind::Discrete:
    return *std::min_element(diameters.begin(), diameters.end());
  default:
    return d_min;
  }
}
double SizeDistribution::largest() const {
  switch (kind) {
  case SizeKind::Monodisperse:
    return d;
  case SizeKind::Discrete:
    return *std::max_element(diameters.begin(), diameters.end());
  default:
    return d_max;
  }
}
double SizeDistribution::mean_volume() const {
  switch (kind) {
  case SizeKind::Monodisperse:
    return sphere_volume(d);
  case SizeKind::Discrete: {
    double v = 0;
    for (std::size_t i = 0; i < diameters.size(); ++i)
      v += fractions[i] * sphere_volume(diameters[i]);
    return v;
  }
  default: {
    // Numerical expectation over the truncated density (midpoint rule, 2000 bins).
    const int n = 2000;
    double num = 0, den = 0;
    for (int i = 0; i < n; ++i) {
      const double x = d_min + (i + 0.5) * (d_max - d_min) / n;
      double w = 1.0;
      if (kind == SizeKind::Normal) w = std::exp(-0.5 * std::pow((x - d_mean) / d_std, 2));
      if (kind == SizeKind::Lognormal) {
        const double s2 = std::log(1 + d_std * d_std / (d_mean * d_mean));
        const double mu = std::log(d_mean) - 0.5 * s2;
        w = std::exp(-0.5 * std::pow(std::log(x) - mu, 2) / s2) / x;
      }
      num += w * sphere_volume(x);
      den += w;
    }
    return den > 0 ? num / den : sphere_volume(0.5 * (d_min + d_max));
  }
  }
}

double Case::largest_diameter() const {
  double d = 0;
  for (const auto& t : types) d = std::max(d, t.size.largest());
  return d;
}
double Case::smallest_diameter() const {
  double d = std::numeric_limits<double>::infinity();
  for (const auto& t : types) d = std::min(d, t.size.smallest());
  return d;
}

namespace {
/// The lightest particle of type a (smallest diameter): it sets the stiffest contact time [kg].
double lightest_mass(const Case& c, int a) {
  return c.types[a].density_min() * sphere_volume(c.types[a].size.smallest());
}

/// One law's normal impact at speed v between bodies of effective mass ms and radius rs: the
/// contact time [s] and the largest overlap [m]. Linear: pi sqrt(m*/kn) and the undamped
/// v sqrt(m*/kn) (independent of v but for the overlap). Hertz-Mindlin: the damped scaled impact
/// (config/hertz.hpp) at that speed.
struct LawImpact {
  double t_c, overlap;
};
LawImpact law_impact(const ContactSection& cs, const ContactLaw& l, double ms, double rs,
                     double v) {
  if (cs.kind == ContactKind::Linear) return {kPi * std::sqrt(ms / l.kn), v * std::sqrt(ms / l.kn)};
  const double K = 4.0 / 3.0 * l.e_star * std::sqrt(rs);
  const HertzImpact h = hertz_impact(l.alpha, cs.clip_attractive);
  const double d0 = hertz_overlap_scale(ms, K, v);
  return {h.duration * d0 / v, h.max_overlap * d0};
}
/// The impact speed [m/s] whose largest overlap is `overlap` [m] (overlap ~ v, Hertz ~ v^{4/5}).
double speed_for_overlap(const ContactSection& cs, const ContactLaw& l, double ms, double rs,
                         double overlap) {
  const double at1 = law_impact(cs, l, ms, rs, 1.0).overlap;
  return cs.kind == ContactKind::Linear ? overlap / at1 : std::pow(overlap / at1, 1.25);
}
/// The speed the contact time of the dt rule is evaluated at (Hertz: contact.impact_speed).
double rule_speed(const ContactSection& cs) {
  return cs.kind == ContactKind::Linear ? 1.0 : cs.impact_speed;
}
} // namespace

Derived derive(const Case& c) {
  Derived d;
  d.t_contact = std::numeric_limits<double>::infinity();
  const int nt = c.ntypes();
  auto mmin = [&](int a) { return lightest_mass(c, a); };
  auto rmin = [&](int a) { return 0.5 * c.types[a].size.smallest(); };
  const double v = rule_speed(c.contact);
  for (int a = 0; a < nt; ++a) {
    for (int b = a; b < nt; ++b) {
      const double ma = mmin(a), mb = mmin(b), ms = ma * mb / (ma + mb);
      const double rs = rmin(a) * rmin(b) / (rmin(a) + rmin(b));
      const double tc = law_impact(c.contact, c.contact.of(a, b, nt), ms, rs, v).t_c;
      if (tc < d.t_contact)
        d.t_contact = tc,
        d.t_contact_setter = fmt::format("particle pair {}-{}", c.types[a].name, c.types[b].name);
    }
    // wall: m* = m, R* = r
    const double tc = law_impact(c.contact, c.contact.wall[a], mmin(a), rmin(a), v).t_c;
    if (tc < d.t_contact)
      d.t_contact = tc, d.t_contact_setter = fmt::format("wall-{}", c.types[a].name);
  }
  switch (c.run.integrator) { // measured: Collision.EveryIntegratorIsFaithfulAtItsLargestSafeDt
  case Integrator::EulerThesis:
    d.min_steps_per_contact = 300; // gains exp(pi^2 / (2 N)) per contact: 1.7 % at 300
    break;
  case Integrator::AdamsBashforth2:
    d.min_steps_per_contact = 40; // 7.7 % too fast a rebound at 10 steps per contact
    break;
  default:
    d.min_steps_per_contact = 10;
  }
  d.dt_max = d.t_contact / d.min_steps_per_contact;
  d.dt_warn = d.dt_max / 2;
  return d;
}

Case load_case_text(const std::string& text, const std::string& file,
                    const std::vector<std::string>& overrides, const std::string& dir) {
  toml::table root;
  try {
    root = toml::parse(text, file);
  } catch (const toml::parse_error& e) {
    throw InputError(fmt::format("{}:{}:{}: TOML syntax error: {}", file, e.source().begin.line,
                                 e.source().begin.column, e.description()));
  }
  for (const auto& ov : overrides) apply_override(root, ov, file);
  return build(root, file, dir);
}

Case load_case(const std::string& path, const std::vector<std::string>& overrides) {
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("{}: cannot open the case file", path));
  std::stringstream ss;
  ss << in.rdbuf();
  const auto dir = std::filesystem::path(path).parent_path();
  return load_case_text(ss.str(), path, overrides, dir.empty() ? "." : dir.string());
}

std::string describe(const Case& c) {
  const Derived d = derive(c);
  std::string o;
  auto line = [&]<class... A>(fmt::format_string<A...> f, A&&... a) {
    o += fmt::format(f, std::forward<A>(a)...) + "\n";
  };
  line("case {} ({})", c.name, c.file);
  line("[run]      dt = {} s, steps = {} (t_end = {} s), integrator = {}, seed = {}", c.run.dt,
       c.run.steps, c.run.dt * double(c.run.steps), name(c.run.integrator), c.run.seed);
  line("           gravity = [{}, {}, {}] m/s^2, allow_unsafe_dt = {}", c.run.gravity[0],
       c.run.gravity[1], c.run.gravity[2], c.run.allow_unsafe_dt);
  line("[domain]   size = [{}, {}, {}] m, periodic x/y/z = {}/{}/{}, top_wall = {}{}, "
       "cells = [{}, {}, {}]",
       c.domain.size[0], c.domain.size[1], c.domain.size[2], c.domain.periodic[0],
       c.domain.periodic[1], c.domain.periodic[2], c.domain.top_wall,
       c.domain.top_wall || c.domain.periodic[2]
           ? ""
           : (c.domain.remove_at_top ? " (top_exit = remove)" : " (top_exit = stop)"),
       c.domain.cells[0], c.domain.cells[1], c.domain.cells[2]);
  line("[parallel] ranks = [{}, {}, {}] (0 = PETSc decides){}", c.ranks[0], c.ranks[1], c.ranks[2],
       c.balance.enabled
           ? fmt::format("; balance: every {} steps, rebalance above max/mean {} of cells + {} "
                         "particles",
                         c.balance.every, c.balance.threshold,
                         c.balance.weight > 0 ? fmt::format("{} x", c.balance.weight)
                                              : std::string("(measured weight) x"))
           : std::string());
  if (c.ntypes() > 0)
    line(
        "[neighbor] skin = {} m; ghost cutoff d_max + skin + the longest force-model reach (set-up "
        "log){}",
        c.skin, c.spatial_sort ? "" : "; sort = id (memory order by id)");
  for (const auto& t : c.types) {
    const double ms = t.density_min() * sphere_volume(t.size.smallest());
    const double ml = t.density_max() * sphere_volume(t.size.largest());
    line("particles  '{}': density {} kg/m^3, {} diameter {}..{} m, mass {:.6g}..{:.6g} kg{}",
         t.name, t.density, name(t.size.kind), t.size.smallest(), t.size.largest(), ms, ml,
         t.susceptibility != 0 ? fmt::format(", susceptibility {} (effective {:.6g})",
                                             t.susceptibility, t.effective_susceptibility())
                               : std::string());
    // only what differs from a constant (the checkpoints' fingerprint)
    auto dist = [&](const char* what, const PropertyDistribution& pd) {
      if (pd.kind != PropertyKind::Constant)
        line("           '{}' {} drawn per particle: {} on [{}, {}]{}", t.name, what,
             pd.kind == PropertyKind::Uniform ? "uniform" : "normal", pd.lo, pd.hi,
             pd.kind == PropertyKind::Normal ? fmt::format(", std {}", pd.std) : std::string());
    };
    dist("density", t.density_distribution);
    dist("susceptibility", t.susceptibility_distribution);
  }
  const int nt = c.ntypes();
  // Per law: its contact time and the normal impact speed whose overlap reaches
  // watchdog.max_overlap of the smaller diameter (the spring, not dt, sets that limit), for the
  // smallest and lightest particles of the types (the stiffest, fastest contact)
  const bool hertz = c.contact.kind == ContactKind::HertzMindlin;
  auto limits = [&](const ContactLaw& l, double ms, double rs, double dmin) {
    const LawImpact at1 = law_impact(c.contact, l, ms, rs, 1.0);
    std::string tc = fmt::format("t_c {:.4g} s{}", at1.t_c, hertz ? " at 1 m/s" : "");
    if (hertz && c.contact.impact_speed != 1.0)
      tc += fmt::format(", {:.4g} s at impact_speed {} m/s",
                        law_impact(c.contact, l, ms, rs, c.contact.impact_speed).t_c,
                        c.contact.impact_speed);
    return fmt::format(
        "{}, overlap {:.3g} % of d at 1 m/s, watchdog.max_overlap reached at "
        "{:.3g} m/s{}",
        tc, 100 * at1.overlap / dmin,
        speed_for_overlap(c.contact, l, ms, rs, c.watchdog.max_overlap * dmin),
        l.rolling_friction > 0 ? fmt::format(", rolling_friction {}", l.rolling_friction) : "");
  };
  auto law_text = [&](const ContactLaw& l) {
    return hertz ? fmt::format("E* {:.6g} Pa, G* {:.6g} Pa, e {}, mu {}, alpha {:.6g}", l.e_star,
                               l.g_star, l.restitution, l.friction, l.alpha)
                 : fmt::format("kn {} N/m, kt {} N/m, e {}, mu {}, zeta_n {:.6g}, zeta_t {:.6g}",
                               l.kn, l.kt, l.restitution, l.friction, l.zeta_n, l.zeta_t);
  };
  auto mmin = [&](int a) { return lightest_mass(c, a); };
  auto rmin = [&](int a) { return 0.5 * c.types[a].size.smallest(); };
  if (nt > 0)
    line("contact    model = \"{}\"{}", name(c.contact.kind),
         hertz ? " (Hertz normal force, Mindlin no-slip tangential stiffness, Tsuji damping)" : "");
  for (int a = 0; a < nt; ++a)
    for (int b = a; b < nt; ++b) {
      const auto& l = c.contact.of(a, b, nt);
      const double ma = mmin(a), mb = mmin(b);
      line("contact    {}-{}: {}; {}", c.types[a].name, c.types[b].name, law_text(l),
           limits(l, ma * mb / (ma + mb), rmin(a) * rmin(b) / (rmin(a) + rmin(b)),
                  std::min(c.types[a].size.smallest(), c.types[b].size.smallest())));
    }
  for (int a = 0; a < nt; ++a) {
    const auto& l = c.contact.wall[a];
    line("wall       {}: {}; {}", c.types[a].name, law_text(l),
         limits(l, mmin(a), rmin(a), c.types[a].size.smallest()));
  }
  if (nt > 0)
    line("           clip_attractive_damping = {}, dashpot_velocity = \"{}\"{}",
         c.contact.clip_attractive, c.contact.predicted_dashpot ? "predicted" : "half-step",
         c.contact.predicted_dashpot && c.run.integrator != Integrator::VelocityVerlet
             ? " (half-step: only velocity Verlet predicts)"
             : "");
  for (std::size_t i = 0; i < c.placement.size(); ++i) {
    const auto& p = c.placement[i];
    if (p.method == PlacementMethod::Lattice)
      line(
          "placement  [{}] lattice of '{}': {} particles (lattice capacity {}, spacing {} d_max){}",
          i, c.types[p.type].name, p.count, p.capacity, p.spacing,
          p.bulk_volume > 0 ? fmt::format(", from bulk volume {} m^3 at packing fraction {}",
                                          p.bulk_volume, p.packing_fraction)
                            : "");
    else
      line("placement  [{}] file {} ({}), tile {} x {}", i, p.path,
           p.format == FileFormat::Csv ? "csv" : "lammps-data", p.tile[0], p.tile[1]);
  }
  o += describe_fluid(c);
  o += describe_coupling(c);
  o += describe_magnetic(c);
  o += describe_timeline(c);
  if (nt > 0) {
    line("derived    contact time t_c = {} = {:.6g} s, set by {}",
         c.contact.kind == ContactKind::Linear
             ? std::string("pi sqrt(m*/kn)")
             : fmt::format("the Hertz impact at {} m/s", c.contact.impact_speed),
         d.t_contact, d.t_contact_setter);
    line("           largest safe dt (t_c/{} for {}) = {:.6g} s; dt gives {:.1f} steps per "
         "contact",
         d.min_steps_per_contact, name(c.run.integrator), d.dt_max, d.t_contact / c.run.dt);
  }
  line("[output]   directory = {}, final_state = {}", c.output.directory, c.output.final_state);
  line("           checkpoints: every {} steps, every {} wall minutes, at end {}, keep {}",
       c.output.checkpoint_every, c.output.checkpoint_minutes, c.output.checkpoint_at_end,
       c.output.checkpoint_keep);
  if (const auto& b = c.output.bubbles; b.enabled)
    line("           bubbles: every {} steps, cells with eps > {} from z = {} m, components of "
         ">= {} cells not touching the top layer; 2-D view: {}",
         b.every, b.threshold, b.z_min, b.min_cells,
         b.depth_average ? std::string("depth mean over y")
                         : fmt::format("y layer {} (0: the wall y = 0)", b.slice_layer));
  line("[watchdog] max_overlap = {} of the smaller diameter", c.watchdog.max_overlap);
  return o;
}

} // namespace px::config
