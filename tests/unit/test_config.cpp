// Case-file validation: every error path of the issue produces one clear message naming the
// key, the value and what is allowed.
#include "../support.hpp"
#include "px/core/error.hpp"

#include <cmath>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <numbers>

using pxtest::base_case_text;
using pxtest::load;

namespace {
// The message of the InputError thrown by loading the base case with `overrides`.
std::string error_of(const std::vector<std::string>& overrides,
                     const std::string& text = base_case_text()) {
  try {
    load(text, overrides);
  } catch (const px::InputError& e) {
    return e.what();
  }
  return "(no error)";
}
} // namespace

TEST(Config, BaseCaseLoadsWithDefaults) {
  const auto c = load(base_case_text());
  EXPECT_EQ(c.types.size(), 1u);
  EXPECT_EQ(c.run.integrator, px::config::Integrator::VelocityVerlet);
  EXPECT_DOUBLE_EQ(c.run.gravity[2], -9.81);
  EXPECT_DOUBLE_EQ(c.skin, 1e-4); // default 0.1 d_max
  EXPECT_EQ(c.placement[0].count, 100);
  EXPECT_NEAR(c.contact.pair[0].kt, 1000.0 * 2 / 7, 1e-12);
  // zeta from e = 0.9: -ln e / sqrt(pi^2 + ln^2 e) (the dem-bed value 0.03351844911)
  EXPECT_NEAR(c.contact.pair[0].zeta_n, 0.03351844911, 1e-10);
  EXPECT_EQ(c.ranks[2], 1); // the vertical is not split by default
}

TEST(Config, DerivedContactTime) {
  const auto c = load(base_case_text());
  const auto d = px::config::derive(c);
  const double m = 2500.0 * std::numbers::pi * 1e-9 / 6.0;
  // particle pair m* = m/2 is smaller than the wall's m* = m, so the pair sets t_c
  EXPECT_NEAR(d.t_contact, std::numbers::pi * std::sqrt(0.5 * m / 1000.0), 1e-15);
  EXPECT_NE(d.t_contact_setter.find("glass-glass"), std::string::npos);
  EXPECT_NEAR(d.dt_max, d.t_contact / 10, 1e-18);
}

TEST(Config, UnknownKeySuggestsNearest) {
  const std::string e = error_of({"run.stesp=5"});
  EXPECT_NE(e.find("run.stesp"), std::string::npos) << e;
  EXPECT_NE(e.find("did you mean 'steps'"), std::string::npos) << e;
  const std::string e2 = error_of({"contact.particle.frction=0.1"});
  EXPECT_NE(e2.find("did you mean 'friction'"), std::string::npos) << e2;
  const std::string e3 = error_of({"domian.size=[1,1,1]"});
  EXPECT_NE(e3.find("did you mean 'domain'"), std::string::npos) << e3;
}

TEST(Config, WrongTypes) {
  EXPECT_NE(error_of({"run.steps=\"10\""}).find("wrong type: expected an integer"),
            std::string::npos);
  EXPECT_NE(error_of({"run.steps=1.5"}).find("wrong type"), std::string::npos);
  EXPECT_NE(error_of({"run.allow_unsafe_dt=1"}).find("expected true or false"), std::string::npos);
  EXPECT_NE(error_of({"domain.size=[1, 2]"}).find("expected three numbers"), std::string::npos);
  EXPECT_NE(error_of({"particles.0.name=3"}).find("expected a string"), std::string::npos);
}

TEST(Config, NegativeAndImpossibleValues) {
  const std::string e = error_of({"particles.0.diameter=-1e-3"});
  EXPECT_NE(e.find("particles[0].diameter = -0.001 is out of range: allowed [1e-07, 1]"),
            std::string::npos)
      << e;
  EXPECT_NE(error_of({"domain.size=[0.02, -0.01, 0.04]"}).find("out of range"), std::string::npos);
  EXPECT_NE(error_of({"particles.0.density=0"}).find("density"), std::string::npos);
}

TEST(Config, RestitutionMustLieInHalfOpenUnitInterval) {
  EXPECT_NE(error_of({"contact.particle.restitution=0"}).find("allowed (0, 1]"), std::string::npos);
  EXPECT_NE(error_of({"contact.particle.restitution=1.2"}).find("allowed (0, 1]"),
            std::string::npos);
  EXPECT_EQ(error_of({"contact.particle.restitution=1"}), "(no error)");
  EXPECT_NE(error_of({"contact.wall.restitution=1.01"}).find("contact.wall.restitution"),
            std::string::npos);
}

TEST(Config, FrictionNonNegative) {
  const std::string e = error_of({"contact.particle.friction=-0.1"});
  EXPECT_NE(e.find("friction = -0.1 is out of range: allowed >= 0"), std::string::npos) << e;
}

TEST(Config, FillCannotExceedRegion) {
  const std::string e = error_of({"placement.0.count=100000"});
  EXPECT_NE(e.find("asks for 100000 particles but the fill region holds only"), std::string::npos)
      << e;
  // Bulk volume at the packing fraction: count = phi V_bulk / V_p, and an impossible one.
  std::string text = base_case_text();
  text.replace(text.find("count = 100"), 11, "bulk_volume = 2e-7");
  const auto cb = load(text);
  const double vp = std::numbers::pi * 1e-9 / 6;
  EXPECT_EQ(cb.placement[0].count, std::llround(0.6 * 2e-7 / vp));
  EXPECT_NE(error_of({"placement.0.bulk_volume=4e-6"}, text).find("holds only"), std::string::npos);
  EXPECT_NE(error_of({"placement.0.packing_fraction=0.9"}, text).find("packing_fraction"),
            std::string::npos);
}

TEST(Config, FillRegionInsideColumn) {
  const std::string e = error_of({"placement.0.region_hi=[0.03, 0.01, 0.02]"});
  EXPECT_NE(e.find("is not a box inside the column"), std::string::npos) << e;
  EXPECT_NE(error_of({"placement.0.region_lo=[-0.001, 0, 0]"}).find("region_lo"),
            std::string::npos);
}

TEST(Config, UnsafeTimeStepRefusedUnlessAllowed) {
  const std::string e = error_of({"run.dt=2e-5"});
  EXPECT_NE(e.find("exceeds t_c/10"), std::string::npos) << e;
  EXPECT_NE(e.find("particle pair glass-glass"), std::string::npos) << e;
  EXPECT_EQ(error_of({"run.dt=2e-5", "run.allow_unsafe_dt=true"}), "(no error)");
}

TEST(Config, ChoicesListAllowedNames) {
  const std::string e = error_of({"run.integrator=\"velocity-verlett\""});
  EXPECT_NE(e.find("did you mean \"velocity-verlet\""), std::string::npos) << e;
  EXPECT_NE(e.find("\"adams-bashforth-2\""), std::string::npos) << e;
  EXPECT_NE(error_of({"placement.0.method=\"grid\""}).find("\"lattice\", \"file\""),
            std::string::npos);
}

TEST(Config, PairTypesMustExist) {
  std::string text = base_case_text() + R"(
[[contact.pairs]]
types = ["glass", "glas2"]
kn = 2000.0
)";
  const std::string e = error_of({}, text);
  EXPECT_NE(e.find("\"glas2\" is not a particle type"), std::string::npos) << e;
  EXPECT_NE(e.find("did you mean \"glass\""), std::string::npos) << e;
}

TEST(Config, SizeDistributions) {
  EXPECT_NE(
      error_of({"particles.0.size_distribution=\"discrete\"", "particles.0.diameters=[1e-3, 2e-3]",
                "particles.0.fractions=[0.5, 0.6]", "particles.0.diameter=1e-3"})
          .find("sum to 1.1"),
      std::string::npos);
  EXPECT_NE(error_of({"particles.0.size_distribution=\"uniform\"", "particles.0.d_min=2e-3",
                      "particles.0.d_max=1e-3"})
                .find("smaller than d_min"),
            std::string::npos);
  // monodisperse key in a uniform distribution is unknown there
  EXPECT_NE(error_of({"particles.0.size_distribution=\"uniform\"", "particles.0.d_min=1e-3",
                      "particles.0.d_max=1.2e-3"})
                .find("particles[0].diameter is not a known key"),
            std::string::npos);
}

TEST(Config, SyntaxErrorNamesLine) {
  const std::string e = error_of({}, "[run]\ndt = = 3\n");
  EXPECT_NE(e.find("test.toml:2"), std::string::npos) << e;
  EXPECT_NE(e.find("TOML syntax error"), std::string::npos) << e;
}

TEST(Config, MissingSectionsAndConflicts) {
  EXPECT_NE(error_of({}, "[run]\ndt = 1e-6\nsteps = 1\n[domain]\nsize = [1,1,1]\n")
                .find("define at least one particle type"),
            std::string::npos);
  EXPECT_NE(error_of({"run.end_time=1.0"}).find("both given"), std::string::npos);
  EXPECT_NE(error_of({"run.dt"}).find("expected section.key=value"), std::string::npos);
  EXPECT_NE(error_of({"run.integrator=euler"}).find("not valid TOML"), std::string::npos);
}

TEST(Config, SetOverridesApply) {
  const auto c = load(base_case_text(), {"run.steps=77", "contact.particle.kn=2000.0",
                                         "run.integrator=\"adams-bashforth-2\"", "run.dt=1e-6"});
  EXPECT_EQ(c.run.steps, 77);
  EXPECT_DOUBLE_EQ(c.contact.pair[0].kn, 2000.0);
  EXPECT_DOUBLE_EQ(c.contact.pair[0].kt, 2000.0 * 2 / 7); // follows kn unless given
  EXPECT_EQ(c.run.integrator, px::config::Integrator::AdamsBashforth2);
}

TEST(Config, MessagesNameFileAndLine) {
  std::string text = base_case_text();
  text.replace(text.find("density = 2500.0"), 16, "density = -5.0");
  const std::string e = error_of({}, text);
  EXPECT_NE(e.find("test.toml:11: particles[0].density = -5 is out of range"), std::string::npos)
      << e;
}

// Issue 14: overflow and nonsense are refused with the key named, before any allocation.
TEST(Config, OverflowAndNonsenseAreRefused) {
  auto has = [](const std::string& e, const std::string& what) {
    return e.find(what) != std::string::npos;
  };
  // run.end_time = 1e30 used to give a negative step count
  std::string e = error_of({"run.end_time=1e30"}, [] {
    std::string t = base_case_text();
    t.erase(t.find("steps = 10"), 10);
    return t;
  }());
  EXPECT_TRUE(has(e, "run.end_time") && has(e, "steps; at most 1e+15")) << e;
  EXPECT_TRUE(has(error_of({"run.steps=9000000000000000000"}), "run.steps")) << "steps";
  // a lattice bulk_volume of 1e300 or 1e-30 used to give 0 particles
  std::string bulk = base_case_text();
  bulk.replace(bulk.find("count = 100"), 11, "bulk_volume = 1e-30");
  e = error_of({}, bulk);
  EXPECT_TRUE(has(e, "bulk_volume") && has(e, "a fill needs 1 to")) << e;
  bulk.replace(bulk.find("bulk_volume = 1e-30"), 19, "bulk_volume = 1e300");
  e = error_of({}, bulk);
  EXPECT_TRUE(has(e, "bulk_volume") && has(e, "a fill needs 1 to")) << e;
  EXPECT_TRUE(has(error_of({"placement.0.count=1e12"}), "wrong type")) << "count as a real";
  EXPECT_TRUE(has(error_of({"placement.0.count=2000000000000"}), "placement[0].count")) << "2e12";
  // a 10 m column of 1 mm particles: the default cells of 3 d are 3333^3, beyond PETSc's indices
  e = error_of({"domain.size=[10,10,10]"});
  EXPECT_TRUE(has(e, "domain.cells") && has(e, "32-bit")) << e;
  // absurd material values: the key and the allowed range
  EXPECT_TRUE(has(error_of({"particles.0.density=1e-300"}), "density = 1e-300 is out of range"));
  EXPECT_TRUE(has(error_of({"particles.0.diameter=1e300"}), "diameter = 1e+300 is out of range"));
  const std::string fluid = std::string(pxtest::base_case_text()) + R"(
[fluid]
density = 1000.0
viscosity = 1.0e-3
[fluid.inlet]
velocity = 0.01
[coupling]
dtratio = 10
)";
  EXPECT_EQ(error_of({}, fluid), "(no error)");
  EXPECT_TRUE(has(error_of({"fluid.density=1e-300"}, fluid), "fluid.density = 1e-300 is out of"));
  EXPECT_TRUE(has(error_of({"fluid.density=1e308"}, fluid), "fluid.density = 1e+308 is out of"));
  EXPECT_TRUE(has(error_of({"fluid.viscosity=1e-30"}, fluid), "fluid.viscosity"));
  EXPECT_TRUE(has(error_of({"fluid.inlet.velocity=1e30"}, fluid), "fluid.inlet.velocity"));
}

// Issue 14: forward Euler (the thesis' integrator) needs 300 steps per contact, Adams-Bashforth
// 2 40: at t_c/20 (what the old t_c/10 rule accepted) both are refused, naming the integrator.
TEST(Config, DtLimitDependsOnTheIntegrator) {
  const auto c = load(base_case_text());
  const double tc = px::config::derive(c).t_contact;
  const std::string dt = fmt::format("run.dt={}", tc / 20);
  EXPECT_EQ(error_of({dt}), "(no error)");
  const std::string e = error_of({dt, "run.integrator=\"euler\""});
  EXPECT_NE(e.find("exceeds t_c/300"), std::string::npos) << e;
  EXPECT_NE(e.find("integrator euler"), std::string::npos) << e;
  EXPECT_NE(error_of({dt, "run.integrator=\"adams-bashforth-2\""}).find("exceeds t_c/40"),
            std::string::npos);
  EXPECT_EQ(error_of({fmt::format("run.dt={}", tc / 301), "run.integrator=\"euler\""}),
            "(no error)");
}

// contact.model = "hertz-mindlin" (issue 16, item 7): the stiffness comes from the materials,
// the damping from the restitution; the linear keys are refused with the reason, and so are
// materials under the linear law.
namespace {
std::string hertz_text(const std::string& particle_law, const std::string& material) {
  std::string t = base_case_text();
  const auto at = t.find("[contact.particle]");
  t = t.substr(0, at) + "[contact]\nmodel = \"hertz-mindlin\"\n[contact.particle]\n" +
      particle_law + "\n" + t.substr(t.find("[[placement]]"));
  return t.replace(t.find("diameter = 1.0e-3"), 17, "diameter = 1.0e-3\n" + material);
}
} // namespace

TEST(Config, HertzMindlinModuliAndDamping) {
  const auto c = load(hertz_text("restitution = 0.5\nfriction = 0.3\nrolling_friction = 0.02",
                                 "youngs_modulus = 5e6\npoisson_ratio = 0.25"));
  ASSERT_EQ(c.contact.kind, px::config::ContactKind::HertzMindlin);
  const auto& l = c.contact.pair[0];
  // like materials: E* = E / (2 (1 - nu^2)), G* = E / (4 (2 - nu)(1 + nu))
  EXPECT_NEAR(l.e_star, 5e6 / (2 * (1 - 0.0625)), 1e-6);
  EXPECT_NEAR(l.g_star, 5e6 / (4 * 1.75 * 1.25), 1e-6);
  // the wall defaults to the particle's material: the same moduli
  EXPECT_NEAR(c.contact.wall[0].e_star, l.e_star, 1e-6);
  // alpha = sqrt(5) zeta(0.5) = sqrt(5) * 0.21545376 (zeta from the linear law's closed form)
  EXPECT_NEAR(l.alpha, std::sqrt(5.0) * 0.2154537619, 1e-9);
  EXPECT_DOUBLE_EQ(l.rolling_friction, 0.02);
  EXPECT_TRUE(c.contact.rolling);
  // a rigid-ish steel wall: E* = 1 / ((1 - nu^2)/E + (1 - nu_w^2)/E_w)
  const auto w = load(hertz_text("restitution = 0.5\nfriction = 0.3\n[contact.wall]\n"
                                 "youngs_modulus = 2e11\npoisson_ratio = 0.3",
                                 "youngs_modulus = 5e6\npoisson_ratio = 0.25"));
  EXPECT_NEAR(w.contact.wall[0].e_star, 1 / ((1 - 0.0625) / 5e6 + (1 - 0.09) / 2e11), 1e-3);
  // the dt rule uses the Hertz impact at contact.impact_speed (1 m/s): t_c = 3.2181 t0 x
  // (damped: 3.5185 at e = 0.5), t0 = (m* v^2 / K)^{2/5} / v, K = 4/3 E* sqrt(R*)
  const auto d = px::config::derive(c);
  const double m = 2500.0 * std::numbers::pi * 1e-9 / 6.0, ms = 0.5 * m;
  const double K = 4.0 / 3.0 * l.e_star * std::sqrt(0.25e-3);
  EXPECT_NEAR(d.t_contact, 3.5185 * std::pow(ms / K, 0.4), 1e-4 * d.t_contact);
}

TEST(Config, HertzMindlinRefusesLinearKeysAndMissingMaterials) {
  const std::string mat = "youngs_modulus = 5e6\npoisson_ratio = 0.25";
  std::string e;
  try {
    load(hertz_text("kn = 1000\nrestitution = 0.5\nfriction = 0.3", mat));
  } catch (const px::InputError& x) {
    e = x.what();
  }
  EXPECT_NE(e.find("contact.particle.kn"), std::string::npos) << e;
  EXPECT_NE(e.find("youngs_modulus"), std::string::npos) << e;
  e.clear();
  try {
    load(hertz_text("restitution = 0.5\nfriction = 0.3", "poisson_ratio = 0.25"));
  } catch (const px::InputError& x) {
    e = x.what();
  }
  EXPECT_NE(e.find("youngs_modulus"), std::string::npos) << e;
  EXPECT_NE(e.find("hertz-mindlin"), std::string::npos) << e;
  // a material under the linear law does nothing: refused
  const std::string lin = error_of({"particles.0.youngs_modulus=1e7"});
  EXPECT_NE(lin.find("youngs_modulus"), std::string::npos) << lin;
  EXPECT_NE(lin.find("\"linear\""), std::string::npos) << lin;
  // restitution below 0.01 is refused under Hertz (a contact of more than 8 scaled times)
  e.clear();
  try {
    load(hertz_text("restitution = 0.001\nfriction = 0.3", mat));
  } catch (const px::InputError& x) {
    e = x.what();
  }
  EXPECT_NE(e.find("restitution"), std::string::npos) << e;
  EXPECT_NE(error_of({"contact.impact_speed=2.0"}).find("hertz-mindlin"), std::string::npos);
}

// A fully periodic box (issue 16, item 8): domain.periodic takes three values; a periodic z has
// no top wall, no bottom or top fluid boundary, and a mean pressure gradient only along
// periodic axes.
TEST(Config, FullyPeriodicBoxKeys) {
  const auto c = load(base_case_text(), {"domain.periodic=[true, true, true]"});
  EXPECT_TRUE(c.domain.periodic[2]);
  EXPECT_FALSE(c.domain.top_wall);
  EXPECT_NE(error_of({"domain.periodic=[true, true, true]", "domain.top_wall=true"})
                .find("domain.top_wall"),
            std::string::npos);
  EXPECT_NE(error_of({"domain.periodic=[true, true, true, true]"}).find("domain.periodic"),
            std::string::npos);
  const std::string fluid = R"(
[run]
dt = 1e-3
steps = 1
[domain]
size = [0.01, 0.01, 0.01]
cells = [4, 4, 4]
periodic = [false, true, true]
[fluid]
density = 1000.0
viscosity = 1e-3
)";
  const auto f = load(fluid + "mean_pressure_gradient = [0, 0, -5]\n");
  EXPECT_DOUBLE_EQ(f.fluid.mean_pressure_gradient[2], -5.0);
  EXPECT_EQ(f.fluid.bc[4], px::config::FaceBC::Periodic);
  EXPECT_TRUE(f.fluid.closed()); // the pressure has a null space
  const std::string e = error_of({}, fluid + "mean_pressure_gradient = [1, 0, 0]\n");
  EXPECT_NE(e.find("fluid.mean_pressure_gradient"), std::string::npos) << e;
  EXPECT_NE(e.find("not periodic"), std::string::npos) << e;
  const std::string b = error_of({}, fluid + "[fluid.boundary]\nbottom = \"no-slip\"\n");
  EXPECT_NE(b.find("fluid.boundary.bottom"), std::string::npos) << b;
  EXPECT_TRUE(load(fluid + "mean_pressure_gradient = \"weight\"\n").fluid.weight_gradient);
}

// coupling.filter_width, coupling.self_slip_correction (issue 16, item 1) and coupling.sampling
// (item 2): the correction is
// on by default with a filter; a filter narrower than the largest cell, on a coarser voidage
// mesh or in one-way mode is refused, and so is the correction without a filter, each naming
// the key and what would be allowed.
TEST(Config, FilterWidthKeys) {
  const char* sphere = "cases/verification/settling-sphere.toml"; // cells of 12.5 mm
  const auto off = pxtest::load_file(sphere, {});
  EXPECT_EQ(off.coupling.filter_width, 0.0);
  EXPECT_FALSE(off.coupling.self_slip_correction);
  const auto on = pxtest::load_file(sphere, {"coupling.filter_width=0.015"});
  EXPECT_EQ(on.coupling.filter_width, 0.015);
  EXPECT_TRUE(on.coupling.self_slip_correction);
  EXPECT_FALSE(pxtest::load_file(
                   sphere, {"coupling.filter_width=0.015", "coupling.self_slip_correction=false"})
                   .coupling.self_slip_correction);
  const auto error = [&](const std::vector<std::string>& o) {
    try {
      pxtest::load_file(sphere, o);
    } catch (const px::InputError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  const std::string narrow = error({"coupling.filter_width=0.01"});
  EXPECT_NE(narrow.find("coupling.filter_width"), std::string::npos) << narrow;
  EXPECT_NE(narrow.find("0.0125"), std::string::npos) << narrow;
  const std::string ratio = error({"coupling.filter_width=0.015", "coupling.voidage_ratio=5"});
  EXPECT_NE(ratio.find("voidage_ratio"), std::string::npos) << ratio;
  const std::string oneway = error({"coupling.filter_width=0.015", "coupling.mode=\"one-way\""});
  EXPECT_NE(oneway.find("one-way"), std::string::npos) << oneway;
  const std::string nofilter = error({"coupling.self_slip_correction=true"});
  EXPECT_NE(nofilter.find("coupling.self_slip_correction"), std::string::npos) << nofilter;
  EXPECT_NE(nofilter.find("filter_width"), std::string::npos) << nofilter;
  EXPECT_NE(error({"coupling.filter_width=-1"}).find("coupling.filter_width"), std::string::npos);
  // coupling.sampling (issue 16, item 2)
  EXPECT_FALSE(off.coupling.cell_sampling);
  EXPECT_TRUE(pxtest::load_file(sphere, {"coupling.sampling=\"cell\""}).coupling.cell_sampling);
  const std::string bad = error({"coupling.sampling=\"nearest\""});
  EXPECT_NE(bad.find("coupling.sampling"), std::string::npos) << bad;
  EXPECT_NE(bad.find("trilinear"), std::string::npos) << bad;
}

// coupling.wall_hindrance (issue 16, item 3) and the hydraulic diameter it uses: 4 A / P over the
// walled sides of the cross-section.
TEST(Config, WallHindranceKeyAndHydraulicDiameter) {
  const char* sphere = "cases/verification/settling-sphere.toml"; // walled 0.0625 m x 0.0625 m
  EXPECT_FALSE(pxtest::load_file(sphere, {}).coupling.wall_hindrance);
  const auto on = pxtest::load_file(sphere, {"coupling.wall_hindrance=\"richardson-zaki\""});
  EXPECT_TRUE(on.coupling.wall_hindrance);
  EXPECT_NE(px::config::describe(on).find("hydraulic diameter 0.0625 m"), std::string::npos);
  px::config::Domain d;
  d.size = {0.02, 0.06, 0.1};
  EXPECT_NEAR(px::config::hydraulic_diameter(d), 2 * 0.02 * 0.06 / 0.08, 1e-15); // a rectangle
  d.periodic = {false, true, false};
  EXPECT_NEAR(px::config::hydraulic_diameter(d), 0.04, 1e-15); // walls on x only: a slit, 2 Lx
  d.periodic = {true, false, false};
  EXPECT_NEAR(px::config::hydraulic_diameter(d), 0.12, 1e-15);
  d.periodic = {true, true, false};
  EXPECT_EQ(px::config::hydraulic_diameter(d), 0.0);
  try {
    pxtest::load_file(
        sphere, {"coupling.wall_hindrance=\"richardson-zaki\"", "domain.periodic=[true, true]"});
    ADD_FAILURE() << "a periodic column with wall_hindrance was accepted";
  } catch (const px::InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("coupling.wall_hindrance"), std::string::npos) << m;
    EXPECT_NE(m.find("periodic"), std::string::npos) << m;
  }
}

// neighbor.sort and coupling.force_update (issue 17): defaults, the other value, and a wrong
// value named with what is allowed.
TEST(Config, SortAndForceUpdateKeys) {
  const char* sphere = "cases/verification/settling-sphere.toml";
  const auto c = pxtest::load_file(sphere, {});
  EXPECT_TRUE(c.spatial_sort);
  EXPECT_FALSE(c.coupling.forces_per_fluid_step);
  EXPECT_EQ(px::config::describe(c).find("force_update"), std::string::npos);
  const auto o =
      pxtest::load_file(sphere, {"neighbor.sort=\"id\"", "coupling.force_update=\"fluid-step\""});
  EXPECT_FALSE(o.spatial_sort);
  EXPECT_TRUE(o.coupling.forces_per_fluid_step);
  EXPECT_NE(px::config::describe(o).find("force_update = \"fluid-step\""), std::string::npos);
  EXPECT_NE(px::config::describe(o).find("sort = id"), std::string::npos);
  for (const char* bad : {"neighbor.sort=\"morton\"", "coupling.force_update=\"never\""}) {
    try {
      pxtest::load_file(sphere, {bad});
      ADD_FAILURE() << bad << " was accepted";
    } catch (const px::InputError& e) {
      const std::string m = e.what();
      const std::string key = std::string(bad).substr(0, std::string(bad).find('='));
      EXPECT_NE(m.find(key.substr(key.find('.') + 1)), std::string::npos) << m;
      EXPECT_NE(m.find(key.rfind("neighbor", 0) == 0 ? "spatial" : "substep"), std::string::npos)
          << m;
    }
  }
}
