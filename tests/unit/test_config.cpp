// Case-file validation: every error path of the issue produces one clear message naming the
// key, the value and what is allowed.
#include "../support.hpp"
#include "px/core/error.hpp"

#include <cmath>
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
  EXPECT_NE(e.find("particles[0].diameter = -0.001 is out of range: allowed > 0"),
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
                                         "run.integrator=\"adams-bashforth-2\""});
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
