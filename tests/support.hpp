#pragma once
// Helpers shared by the tests: a small valid case as TOML text, loaded through the real
// validation path (load_case_text), so tests exercise exactly what users run.
#include "px/config/case.hpp"

#include <string>
#include <vector>

namespace pxtest {

/// A valid column case; keys changed by `overrides` ("section.key=TOML value").
inline std::string base_case_text() {
  return R"(
[run]
dt = 4e-6
steps = 10

[domain]
size = [0.02, 0.01, 0.04]

[[particles]]
name = "glass"
density = 2500.0
diameter = 1.0e-3

[contact.particle]
kn = 1000.0
restitution = 0.9
friction = 0.3

[[placement]]
method = "lattice"
count = 100
region_lo = [0.0, 0.0, 0.0]
region_hi = [0.02, 0.01, 0.02]
)";
}

inline px::config::Case load(const std::string& text,
                             const std::vector<std::string>& overrides = {}) {
  return px::config::load_case_text(text, "test.toml", overrides, PX_SOURCE_DIR);
}

inline px::config::Case load_file(const std::string& rel,
                                  const std::vector<std::string>& overrides = {}) {
  return px::config::load_case(std::string(PX_SOURCE_DIR) + "/" + rel, overrides);
}

} // namespace pxtest
