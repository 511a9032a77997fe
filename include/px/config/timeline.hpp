#pragma once
/// \file The `[[timeline]]` section of a case: time-scripted changes of scalar run parameters
/// (physics.md §10, the thesis' event script). Each event gives a formula of tau = t - start
/// on [start, end]; px::timeline::Timeline evaluates them. docs/case-reference.md, "[[timeline]]",
/// documents keys, formulas and semantics.
#include <cstddef>
#include <string>
#include <vector>

namespace px::config {

/// A scalar a timeline event may drive (the whitelist). The case-file names are name(p).
enum class TimelineParam {
  InletFactor,    ///< "inlet_factor": multiplies the fluid inlet velocity [-]; base 1
  GravityX,       ///< "gravity_x": run.gravity[0] [m/s^2]
  GravityY,       ///< "gravity_y": run.gravity[1] [m/s^2]
  GravityZ,       ///< "gravity_z": run.gravity[2] [m/s^2]
  OutletPressure, ///< "outlet_pressure": fluid.boundary.outlet_pressure [Pa]
  FieldFactor     ///< "field_factor": multiplies every [magnetic] source's field [-]; base 1
};
inline constexpr std::size_t kTimelineParams = 6;
const char* name(TimelineParam p);
/// True for the parameters that act on the fluid (a case without [fluid] refuses them).
bool is_fluid(TimelineParam p);

/// Formula of an event (physics.md §10; the thesis' CONSTANT, LINEAR, LINEARTWOPOINT,
/// QUADRATIC, CUBIC, EXPONENTIAL, POWER, SINE). Case-file names are name(t).
enum class TimelineType {
  Constant,       ///< p1
  Linear,         ///< p1 + p2 tau
  LinearTwoPoint, ///< p1 + (p2 - p1) tau / (end - start)
  Quadratic,      ///< p1 + p2 tau + p3 tau^2
  Cubic,          ///< p1 + p2 tau + p3 tau^2 + p4 tau^3
  Exponential,    ///< p1 + p2 exp(p3 tau)
  Power,          ///< p1 + p2 tau^p3
  Sine            ///< p1 + p2 sin(p4 tau + p3)
};
inline constexpr std::size_t kTimelineTypes = 8;
const char* name(TimelineType t);
/// Number of entries `parameters` must have for type t.
std::size_t parameter_count(TimelineType t);
/// The formula of type t in words ("p1 + p2 tau"), for messages and --check.
const char* formula(TimelineType t);

/// One validated `[[timeline]]` entry. Times in s; `parameters` in the parameter's unit (and
/// 1/s, 1/s^2, ... for the coefficients of tau; rad and rad/s for SINE's phase and frequency).
struct Event {
  TimelineParam param = TimelineParam::InletFactor;
  TimelineType type = TimelineType::Constant;
  double start = 0;               ///< [s], >= 0
  double end = 0;                 ///< [s], > start
  std::vector<double> parameters; ///< exactly parameter_count(type) finite numbers
  bool active = true;             ///< inactive events are validated but ignored
};

} // namespace px::config
