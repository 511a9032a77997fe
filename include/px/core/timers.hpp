#pragma once
/// \file Per-phase wall-clock timers. Each phase accumulates seconds on its rank; report()
/// reduces max and mean over ranks, so load imbalance (max/mean > 1) is visible in the log.
#include <array>
#include <mpi.h>
#include <string>

namespace px {

/// Phases of the time loop. The last three are those of a coupled run: particle-side fluid
/// forces (sampling, drag laws), voidage and exchange deposit, and the fluid step.
enum class Phase : int {
  Neighbor = 0,
  Contacts,
  Walls,
  Integrate,
  Comm,
  Diagnostics,
  Coupling,
  Voidage,
  Fluid,
  Magnetic,
  Count
};

class PhaseTimers {
public:
  static constexpr int kCount = static_cast<int>(Phase::Count);
  void add(Phase p, double seconds) { acc_[static_cast<int>(p)] += seconds; }
  double get(Phase p) const { return acc_[static_cast<int>(p)]; }
  void reset() { acc_.fill(0.0); }
  static const char* name(Phase p);
  /// Max and mean over ranks of each phase (collective).
  struct Reduced {
    std::array<double, kCount> max{}, mean{};
  };
  Reduced reduce(MPI_Comm comm) const;
  /// A multi-line table: phase, mean s, max s, max/mean, share of loop time (collective).
  std::string report(MPI_Comm comm, double loop_seconds) const;

private:
  std::array<double, kCount> acc_{};
};

/// RAII scope that adds its lifetime to a phase.
class ScopedPhase {
public:
  ScopedPhase(PhaseTimers& t, Phase p) : t_(t), p_(p), start_(MPI_Wtime()) {}
  ~ScopedPhase() { t_.add(p_, MPI_Wtime() - start_); }
  ScopedPhase(const ScopedPhase&) = delete;
  ScopedPhase& operator=(const ScopedPhase&) = delete;

private:
  PhaseTimers& t_;
  Phase p_;
  double start_;
};

} // namespace px
