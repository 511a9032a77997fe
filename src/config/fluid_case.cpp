/// The [fluid] section: read, validate, describe.
#include "sections.hpp"

#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <sstream>

namespace px::config {

namespace {

const std::vector<std::string> kWallNames{"no-slip", "free-slip"};

FaceBC wall_bc(const std::string& s) {
  return s == "free-slip" ? FaceBC::FreeSlip : FaceBC::NoSlip;
}

SolverOptions read_solver(Table& t, SolverOptions s, bool pressure) {
  s.ksp_type = t.string("ksp_type", s.ksp_type);
  s.pc_type = t.string("pc_type", s.pc_type);
  s.rtol = t.real("rtol", s.rtol, Range{0.0, 1.0, true, true});
  s.atol = t.real("atol", s.atol, Range::positive());
  s.max_iterations = int(t.integer("max_iterations", s.max_iterations, Range{1, 1e8}));
  s.sor_omega = t.real("sor_omega", s.sor_omega, Range{0.0, 2.0, true, true});
  s.norm = t.choice("norm", s.norm, {"default", "unpreconditioned", "preconditioned"});
  if (pressure) s.reuse_preconditioner = t.boolean("reuse_preconditioner", s.reuse_preconditioner);
  if (pressure)
    s.interpolation_refresh =
        int(t.integer("interpolation_refresh", s.interpolation_refresh, config::Range{1, 1e9}));
  if (pressure) {
    s.preconditioner_steps =
        int(t.integer("preconditioner_steps", s.preconditioner_steps, config::Range{1, 1e9}));
    if (s.preconditioner_steps > 1 && !s.reuse_preconditioner)
      t.fail("preconditioner_steps",
             fmt::format("= {} keeps the preconditioner over fluid steps, but "
                         "reuse_preconditioner = false rebuilds it at every solve (set "
                         "reuse_preconditioner = true, or preconditioner_steps = 1)",
                         s.preconditioner_steps));
  }
  t.finish();
  return s;
}

Region read_region(Table& t, const Domain& d) {
  Region r;
  r.lo = t.vec3("lo", Vec3(0, 0, 0));
  r.hi = t.vec3("hi", d.size);
  for (int k = 0; k < 3; ++k)
    if (r.hi[k] <= r.lo[k])
      t.fail("hi", fmt::format("= [{}, {}, {}] must exceed lo = [{}, {}, {}] in every component",
                               r.hi[0], r.hi[1], r.hi[2], r.lo[0], r.lo[1], r.lo[2]));
  return r;
}

std::vector<double> read_profile(Table& t, const std::string& path, const Domain& d) {
  std::ifstream in(path);
  if (!in) t.fail("file", fmt::format("= \"{}\": cannot open the inlet profile", path));
  std::vector<double> v;
  std::string line;
  int rows = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    for (char& ch : line)
      if (ch == ',') ch = ' ';
    std::istringstream ss(line);
    int cols = 0;
    for (double x; ss >> x; ++cols) v.push_back(x);
    if (!ss.eof())
      t.fail("file",
             fmt::format("= \"{}\": row {} holds a value that is not a number", path, rows + 1));
    if (cols != d.cells[0])
      t.fail("file", fmt::format("= \"{}\": row {} has {} values; domain.cells[0] = {} needs one "
                                 "superficial velocity per bottom cell along x",
                                 path, rows + 1, cols, d.cells[0]));
    ++rows;
  }
  if (rows != d.cells[1])
    t.fail("file", fmt::format("= \"{}\" has {} rows; domain.cells[1] = {} needs one row per "
                               "bottom cell along y",
                               path, rows, d.cells[1]));
  for (double x : v)
    if (!std::isfinite(x)) t.fail("file", fmt::format("= \"{}\" holds a non-finite value", path));
  return v;
}

} // namespace

const char* name(FaceBC b) {
  switch (b) {
  case FaceBC::NoSlip:
    return "no-slip wall";
  case FaceBC::FreeSlip:
    return "free-slip wall";
  case FaceBC::Periodic:
    return "periodic";
  case FaceBC::Inlet:
    return "inlet";
  case FaceBC::Outlet:
    return "outlet";
  }
  return "?";
}

void read_fluid(Table& top, Case& c, const std::string& dir) {
  if (!top.has("fluid")) {
    top.optional_sub("fluid");
    return;
  }
  Fluid& f = c.fluid;
  f.enabled = true;
  Table t = top.sub("fluid");
  // Physical ranges (the solver's scalings assume them): a rarefied gas at 1e-4 kg/m^3 to a
  // dense liquid metal; a dilute gas's 1e-7 Pa s to a thick syrup's 1e3 Pa s.
  f.density = t.real("density", std::nullopt, Range{1e-4, 1e5});
  f.viscosity = t.real("viscosity", std::nullopt, Range{1e-7, 1e3});
  const std::string conv = t.choice("convection", "upwind", {"upwind", "van-leer"});
  f.convection = conv == "van-leer" ? Convection::VanLeer : Convection::Upwind;
  f.initial_velocity = t.vec3("initial_velocity", Vec3(0, 0, 0));
  if (t.has("mean_pressure_gradient")) {
    if (!t.is_array("mean_pressure_gradient")) {
      t.choice("mean_pressure_gradient", std::nullopt, {"weight"});
      f.weight_gradient = true;
    } else {
      f.mean_pressure_gradient = t.vec3("mean_pressure_gradient", std::nullopt, Range{-1e9, 1e9});
    }
    bool any = false;
    for (int k = 0; k < 3; ++k) {
      any = any || c.domain.periodic[k];
      if (!c.domain.periodic[k] && f.mean_pressure_gradient[k] != 0)
        t.fail("mean_pressure_gradient",
               fmt::format("[{}] = {} Pa/m is along {}, which is not periodic: there the walls "
                           "or the inlet and outlet set the pressure",
                           k, f.mean_pressure_gradient[k], "xyz"[k]));
    }
    if (!any)
      t.fail("mean_pressure_gradient", "is given but no axis is periodic (domain.periodic)");
  }

  // ---- boundaries ----------------------------------------------------------------------------
  {
    Table b = t.sub("boundary");
    for (int k = 0; k < 2; ++k) {
      const std::string key = k == 0 ? "x" : "y";
      if (c.domain.periodic[k]) {
        if (b.has(key))
          b.fail(key, fmt::format("is given but domain.periodic[{}] = true: a periodic direction "
                                  "has no walls",
                                  k));
        f.bc[2 * k] = f.bc[2 * k + 1] = FaceBC::Periodic;
      } else {
        f.bc[2 * k] = f.bc[2 * k + 1] = wall_bc(b.choice(key, "no-slip", kWallNames));
      }
    }
    if (c.domain.periodic[2]) {
      for (const char* key : {"bottom", "top", "top_velocity", "outlet_pressure"})
        if (b.has(key))
          b.fail(key, "is given but domain.periodic[2] = true: a periodic z has no bottom or "
                      "top (drive the flow with fluid.mean_pressure_gradient)");
      f.bc[4] = f.bc[5] = FaceBC::Periodic;
    } else {
      const std::string bottom = b.choice("bottom", "inlet", {"inlet", "no-slip", "free-slip"});
      f.bc[4] = bottom == "inlet" ? FaceBC::Inlet : wall_bc(bottom);
      const std::string topb = b.choice("top", "outlet", {"outlet", "no-slip", "free-slip"});
      f.bc[5] = topb == "outlet" ? FaceBC::Outlet : wall_bc(topb);
    }
    if (f.bc[4] == FaceBC::Inlet && f.bc[5] != FaceBC::Outlet)
      b.fail("bottom", "= \"inlet\" needs top = \"outlet\": an inflow into a closed column has "
                       "nowhere to go");
    f.top_velocity = b.vec3("top_velocity", Vec3(0, 0, 0));
    if (f.top_velocity[2] != 0)
      b.fail("top_velocity", "must be tangential (its z component must be 0)");
    if (f.top_velocity.norm() > 0 && f.bc[5] != FaceBC::NoSlip)
      b.fail("top_velocity", "needs top = \"no-slip\" (a moving lid)");
    f.outlet_pressure = b.real("outlet_pressure", 0.0, Range{-1e8, 1e8}); // |P| <= 1000 bar
    if (b.has("outlet_pressure") && f.bc[5] != FaceBC::Outlet)
      b.fail("outlet_pressure", "is given but top is not \"outlet\"");
    b.finish();
  }

  // ---- inlet ---------------------------------------------------------------------------------
  {
    Table in = t.sub("inlet");
    if (f.bc[4] != FaceBC::Inlet) {
      if (in.has("velocity") || in.has("kind"))
        in.fail("velocity", "is given but fluid.boundary.bottom is not \"inlet\"");
      in.finish();
    } else {
      Inlet& i = f.inlet;
      const std::string k = in.choice("kind", "uniform", {"uniform", "distributor", "profile"});
      i.kind = k == "uniform"       ? InletKind::Uniform
               : k == "distributor" ? InletKind::Distributor
                                    : InletKind::Profile;
      if (i.kind != InletKind::Profile)
        i.velocity = in.real("velocity", std::nullopt, Range{-1e3, 1e3}); // |U| <= 1 km/s
      if (i.kind == InletKind::Distributor) {
        i.hole_diameter = in.real("hole_diameter", std::nullopt, Range::positive());
        const bool has_holes = in.has("holes"), has_open = in.has("open_area");
        if (has_holes == has_open)
          in.fail("holes", "or open_area: give exactly one of them for a distributor (holes = "
                           "[nx, ny] on a square pattern, or the open area fraction)");
        if (has_holes) {
          auto h = in.integers("holes", 2, std::nullopt, Range{1, 1e7});
          i.holes = {int(h[0]), int(h[1])};
          i.pattern = in.choice("pattern", "square", {"square", "triangular"});
          const double ax = c.domain.size[0] / i.holes[0], ay = c.domain.size[1] / i.holes[1];
          // staggered rows put the outer holes a quarter pitch from the walls
          const double fx = i.pattern == "triangular" ? 0.5 : 1.0;
          if (i.hole_diameter > std::min(fx * ax, ay))
            in.fail(
                "hole_diameter",
                fmt::format("= {} m does not fit the hole pitch {} x {} m of holes = [{}, {}]{}",
                            i.hole_diameter, ax, ay, i.holes[0], i.holes[1],
                            fx < 1 ? " (triangular: at most half the x pitch)" : ""));
        } else {
          i.open_area = in.real("open_area", std::nullopt, Range{0.0, 0.9, true, false});
          i.pattern = in.choice("pattern", "square", {"square", "triangular"});
        }
      }
      if (i.kind == InletKind::Profile) {
        i.profile_path = in.string("file", std::nullopt);
        if (std::filesystem::path(i.profile_path).is_relative())
          i.profile_path = (std::filesystem::path(dir) / i.profile_path).string();
        i.profile = read_profile(in, i.profile_path, c.domain);
      }
      in.finish();
    }
  }

  // ---- SIMPLE and linear solvers -------------------------------------------------------------
  {
    Table s = t.sub("simple");
    Simple& p = f.simple;
    p.simplec = s.choice("algorithm", "simple", {"simple", "simplec"}) == "simplec";
    // SIMPLEC needs no pressure under-relaxation: its default relax_pressure is 1
    if (p.simplec) p.relax_pressure = 1.0;
    p.max_iterations = int(s.integer("max_iterations", p.max_iterations, Range{1, 1e6}));
    p.min_iterations = int(s.integer("min_iterations", p.min_iterations, Range{1, 1e6}));
    if (p.min_iterations > p.max_iterations)
      s.fail("min_iterations",
             fmt::format("= {} exceeds max_iterations = {}", p.min_iterations, p.max_iterations));
    p.momentum_tolerance =
        s.real("momentum_tolerance", p.momentum_tolerance, Range{0.0, 1.0, true, true});
    p.mass_tolerance = s.real("mass_tolerance", p.mass_tolerance, Range{0.0, 1.0, true, true});
    p.relax_velocity = s.real("relax_velocity", p.relax_velocity, Range{0.0, 1.0, true, false});
    p.relax_pressure = s.real("relax_pressure", p.relax_pressure, Range{0.0, 1.0, true, false});
    p.log_iterations = s.boolean("log_iterations", p.log_iterations);
    s.finish();
  }
  {
    Table s = t.sub("pressure_solver");
    f.pressure = read_solver(s, f.pressure, true);
  }
  {
    Table s = t.sub("momentum_solver");
    f.momentum = read_solver(s, f.momentum, false);
  }

  // ---- prescribed voidage and sources (fluid-only cases) -------------------------------------
  {
    Table v = t.sub("voidage");
    VoidageSpec& e = f.voidage;
    const Range frac{0.0, 1.0, true, false};
    e.value = v.real("value", 1.0, frac);
    for (auto& r : v.array_of_tables("regions")) {
      Region g = read_region(r, c.domain);
      e.regions.emplace_back(g, r.real("value", std::nullopt, frac));
      r.finish();
    }
    Table w = v.sub("wave");
    e.wave_amplitude = w.real("amplitude", 0.0, Range{0.0, 1.0, false, true});
    e.wave_length = w.real("wavelength", c.domain.size[2], Range::positive());
    e.wave_speed = w.real("speed", 0.0);
    w.finish();
    if (v.has("random")) {
      Table rt = v.sub("random");
      e.random = true;
      e.random_min = rt.real("min", 0.4, frac);
      e.random_max = rt.real("max", 1.0, frac);
      e.random_seed = std::uint64_t(rt.integer("seed", 1, Range::nonnegative()));
      if (e.random_max < e.random_min)
        rt.fail("max", fmt::format("= {} is below min = {}", e.random_max, e.random_min));
      rt.finish();
    }
    double lo = e.value, hi = e.value;
    if (e.random) lo = std::min(lo, e.random_min), hi = std::max(hi, e.random_max);
    for (const auto& [g, x] : e.regions) lo = std::min(lo, x), hi = std::max(hi, x);
    if (lo - e.wave_amplitude <= 0 || hi + e.wave_amplitude > 1)
      v.fail("wave", fmt::format("amplitude {} takes the voidage outside (0, 1] (prescribed values "
                                 "span {}..{})",
                                 e.wave_amplitude, lo, hi));
    v.finish();
  }
  for (auto& s : t.array_of_tables("sources")) {
    Source src;
    const std::string k = s.choice("kind", std::nullopt, {"force", "ergun"});
    src.kind = k == "force" ? Source::Kind::Force : Source::Kind::Ergun;
    src.region = read_region(s, c.domain);
    if (src.kind == Source::Kind::Force)
      src.force = s.vec3("force", std::nullopt);
    else
      src.diameter = s.real("diameter", std::nullopt, Range::positive());
    s.finish();
    f.sources.push_back(src);
  }

  // Block widths: the van Leer correction reads two neighbours, so the fluid DMs have stencil
  // width 2 and every block needs at least 2 cells per direction (pitfalls.md).
  for (int k = 0; k < 3; ++k)
    if (c.domain.cells[k] < 2 && c.domain.periodic[k])
      throw InputError(fmt::format("{}: domain.cells[{}] = {}: the fluid needs at least 2 cells "
                                   "along a periodic direction",
                                   c.file, k, c.domain.cells[k]));
  t.finish();
}

std::string describe_fluid(const Case& c) {
  const Fluid& f = c.fluid;
  if (!f.enabled) return "[fluid]    none\n";
  std::string o;
  auto line = [&]<class... A>(fmt::format_string<A...> fs, A&&... a) {
    o += fmt::format(fs, std::forward<A>(a)...) + "\n";
  };
  line("[fluid]    density {} kg/m^3, viscosity {} Pa s, convection {}", f.density, f.viscosity,
       f.convection == Convection::VanLeer ? "van-leer (deferred correction)" : "upwind");
  line("           faces x-/x+ {}/{}, y-/y+ {}/{}, bottom {}, top {}", name(f.bc[0]), name(f.bc[1]),
       name(f.bc[2]), name(f.bc[3]), name(f.bc[4]), name(f.bc[5]));
  if (f.weight_gradient)
    line("           mean pressure gradient: the mixture's weight per volume along the periodic "
         "axes (fluid.mean_pressure_gradient = \"weight\")");
  else if (f.mean_pressure_gradient.norm() > 0)
    line("           mean pressure gradient [{}, {}, {}] Pa/m", f.mean_pressure_gradient[0],
         f.mean_pressure_gradient[1], f.mean_pressure_gradient[2]);
  if (f.bc[4] == FaceBC::Inlet) {
    const char* kinds[] = {"uniform", "distributor", "profile"};
    line("           inlet {} superficial velocity {} m/s{}", kinds[int(f.inlet.kind)],
         f.inlet.velocity,
         f.inlet.kind == InletKind::Profile ? " (from " + f.inlet.profile_path + ")" : "");
  }
  if (f.bc[5] == FaceBC::Outlet) line("           outlet pressure {} Pa", f.outlet_pressure);
  line("           {}: <= {} iterations, momentum tol {}, mass tol {}, relax u {} p {}",
       f.simple.simplec ? "SIMPLEC" : "SIMPLE", f.simple.max_iterations,
       f.simple.momentum_tolerance, f.simple.mass_tolerance, f.simple.relax_velocity,
       f.simple.relax_pressure);
  line("           pressure KSP {} + {} rtol {} (PETSc options override); momentum KSP {} + {} "
       "rtol {} (prefix -mom_)",
       f.pressure.ksp_type, f.pressure.pc_type, f.pressure.rtol, f.momentum.ksp_type,
       f.momentum.pc_type, f.momentum.rtol);
  line("           prescribed voidage {} with {} region(s), wave amplitude {}; {} source(s)",
       f.voidage.value, f.voidage.regions.size(), f.voidage.wave_amplitude, f.sources.size());
  if (f.closed())
    line("           closed domain: the pressure is fixed up to a constant (null space)");
  return o;
}

} // namespace px::config
