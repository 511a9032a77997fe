/// The [[timeline]] section: read, validate, describe (physics.md §10).
#include "sections.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>

namespace px::config {

namespace {

// Case-file names, in enum order (the one place a string becomes an enum).
const std::vector<std::string> kParamNames{"inlet_factor", "gravity_x",       "gravity_y",
                                           "gravity_z",    "outlet_pressure", "field_factor"};
const std::vector<std::string> kTypeNames{
    "constant", "linear", "linear-two-point", "quadratic", "cubic", "exponential", "power", "sine"};
constexpr std::size_t kCounts[kTimelineTypes] = {1, 2, 2, 3, 4, 3, 3, 4};
const char* const kFormulas[kTimelineTypes] = {"p1",
                                               "p1 + p2 tau",
                                               "p1 + (p2 - p1) tau / (end - start)",
                                               "p1 + p2 tau + p3 tau^2",
                                               "p1 + p2 tau + p3 tau^2 + p4 tau^3",
                                               "p1 + p2 exp(p3 tau)",
                                               "p1 + p2 tau^p3",
                                               "p1 + p2 sin(p4 tau + p3)"};

std::string list_of(const std::vector<double>& v) {
  std::string s;
  for (double x : v) s += (s.empty() ? "" : ", ") + fmt::format("{}", x);
  return "[" + s + "]";
}

} // namespace

const char* name(TimelineParam p) {
  return kParamNames[std::size_t(p)].c_str();
}
bool is_fluid(TimelineParam p) {
  return p == TimelineParam::InletFactor || p == TimelineParam::OutletPressure;
}
const char* name(TimelineType t) {
  return kTypeNames[std::size_t(t)].c_str();
}
std::size_t parameter_count(TimelineType t) {
  return kCounts[std::size_t(t)];
}
const char* formula(TimelineType t) {
  return kFormulas[std::size_t(t)];
}

void read_timeline(Table& top, Case& c) {
  for (auto& t : top.array_of_tables("timeline")) {
    Event e;
    const std::string p = t.choice("parameter", std::nullopt, kParamNames);
    e.param =
        TimelineParam(std::find(kParamNames.begin(), kParamNames.end(), p) - kParamNames.begin());
    const std::string ty = t.choice("type", std::nullopt, kTypeNames);
    e.type = TimelineType(std::find(kTypeNames.begin(), kTypeNames.end(), ty) - kTypeNames.begin());
    e.start = t.real("start", std::nullopt, Range::nonnegative());
    e.end = t.real("end", std::nullopt, Range::positive());
    if (e.end <= e.start)
      t.fail("end", fmt::format("= {} s must exceed start = {} s", e.end, e.start));
    // Range::any() accepts finite numbers only: inf and nan are refused element by element.
    e.parameters = t.reals("parameters", std::nullopt, Range::any());
    const std::size_t need = parameter_count(e.type);
    if (e.parameters.size() != need)
      t.fail("parameters",
             fmt::format("= {} has {} entries: type \"{}\" ({}) needs exactly {}",
                         list_of(e.parameters), e.parameters.size(), ty, formula(e.type), need));
    e.active = t.boolean("active", true);
    if (is_fluid(e.param)) {
      if (!c.fluid.enabled)
        t.fail("parameter", fmt::format("= \"{}\" acts on the fluid, but the case has no [fluid] "
                                        "section; without a fluid only gravity_x, gravity_y and "
                                        "gravity_z can change",
                                        p));
      if (e.param == TimelineParam::InletFactor && c.fluid.bc[4] != FaceBC::Inlet)
        t.fail("parameter", "= \"inlet_factor\" needs fluid.boundary.bottom = \"inlet\"");
      if (e.param == TimelineParam::OutletPressure && c.fluid.bc[5] != FaceBC::Outlet)
        t.fail("parameter", "= \"outlet_pressure\" needs fluid.boundary.top = \"outlet\"");
    }
    if (e.param == TimelineParam::FieldFactor && !c.magnetic.enabled)
      t.fail("parameter", "= \"field_factor\" scales the [magnetic] sources, but the case has "
                          "no [magnetic] section");
    const double span = e.end - e.start;
    if (e.type == TimelineType::Power && e.parameters[2] < 0)
      t.fail("parameters", fmt::format("= {}: the exponent p3 = {} of type \"power\" must be >= 0 "
                                       "(tau^p3 is infinite at tau = 0)",
                                       list_of(e.parameters), e.parameters[2]));
    if (e.type == TimelineType::Exponential && e.parameters[2] * span > 700)
      t.fail("parameters", fmt::format("= {}: exp(p3 (end - start)) = exp({}) overflows",
                                       list_of(e.parameters), e.parameters[2] * span));
    t.finish();
    c.timeline.push_back(e);
  }
}

std::string describe_timeline(const Case& c) {
  if (c.timeline.empty()) return "[timeline] none\n";
  std::string o;
  for (std::size_t i = 0; i < c.timeline.size(); ++i) {
    const Event& e = c.timeline[i];
    o += fmt::format("{} [{}] {} {} on [{}, {}] s: {} with p = {}{}\n",
                     i == 0 ? "[timeline]" : "          ", i, name(e.param), name(e.type), e.start,
                     e.end, formula(e.type), list_of(e.parameters),
                     e.active ? "" : " (inactive: ignored)");
  }
  return o;
}

} // namespace px::config
