#pragma once
/// \file Readers of case sections that live in their own source files (private to src/config).
#include "px/config/case.hpp"
#include "reader.hpp"

namespace px::config {

/// Read `[fluid]` into c.fluid (c.domain must be read already). `dir` resolves relative paths.
void read_fluid(Table& top, Case& c, const std::string& dir);
/// Lines for --check.
std::string describe_fluid(const Case& c);

/// Read `[[timeline]]` into c.timeline (c.run and c.fluid must be read already).
void read_timeline(Table& top, Case& c);
/// Lines for --check: one per event, inactive ones marked.
std::string describe_timeline(const Case& c);

/// Read `[coupling]` into c.coupling when the case has [fluid] and [[particles]] (refuses the
/// section otherwise), and check the coupled case's consistency (run.steps a multiple of
/// dtratio, no prescribed voidage). c.fluid, c.types and c.run must be read already.
void read_coupling(Table& top, Case& c);
/// Lines for --check.
std::string describe_coupling(const Case& c);

/// Read `[magnetic]` into c.magnetic (c.types and c.domain must be read already).
void read_magnetic(Table& top, Case& c);
/// Lines for --check ("" without the section).
std::string describe_magnetic(const Case& c);

} // namespace px::config
