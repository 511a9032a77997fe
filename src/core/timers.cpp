#include "px/core/timers.hpp"

#include <fmt/format.h>

namespace px {

const char* PhaseTimers::name(Phase p) {
  switch (p) {
  case Phase::Neighbor:
    return "neighbour search";
  case Phase::Contacts:
    return "contacts";
  case Phase::Walls:
    return "walls";
  case Phase::Integrate:
    return "integration";
  case Phase::Comm:
    return "communication";
  case Phase::Diagnostics:
    return "diagnostics";
  case Phase::Coupling:
    return "fluid forces";
  case Phase::Voidage:
    return "voidage+exchange";
  case Phase::Fluid:
    return "fluid step";
  case Phase::Magnetic:
    return "magnetic forces";
  default:
    return "?";
  }
}

PhaseTimers::Reduced PhaseTimers::reduce(MPI_Comm comm) const {
  Reduced r;
  int size = 1;
  MPI_Comm_size(comm, &size);
  MPI_Allreduce(acc_.data(), r.max.data(), kCount, MPI_DOUBLE, MPI_MAX, comm);
  MPI_Allreduce(acc_.data(), r.mean.data(), kCount, MPI_DOUBLE, MPI_SUM, comm);
  for (auto& m : r.mean) m /= size;
  return r;
}

std::string PhaseTimers::report(MPI_Comm comm, double loop_seconds) const {
  const Reduced r = reduce(comm);
  std::string out = fmt::format("  {:<18} {:>10} {:>10} {:>9} {:>8}\n", "phase", "mean [s]",
                                "max [s]", "max/mean", "% loop");
  for (int i = 0; i < kCount; ++i) {
    if (i >= int(Phase::Coupling) && r.max[i] == 0) continue; // a run without a fluid
    const double imb = r.mean[i] > 0 ? r.max[i] / r.mean[i] : 1.0;
    out += fmt::format("  {:<18} {:>10.4f} {:>10.4f} {:>9.3f} {:>7.1f}%\n",
                       name(static_cast<Phase>(i)), r.mean[i], r.max[i], imb,
                       loop_seconds > 0 ? 100.0 * r.max[i] / loop_seconds : 0.0);
  }
  return out;
}

} // namespace px
