#pragma once
/// \file The one run driver of px-hpc, for particle-only, fluid-only and coupled cases: set-up or
/// restart, the step loop, the fluid-step schedule (decided once: every step of a fluid case,
/// every coupling.dtratio-th particle step of a coupled case), the diagnostics series, probes,
/// frames, checkpoints and their clock, signals, progress lines, the loop-time definition and
/// the summary. Every output a case can ask for is written by this one loop for every kind of
/// case. Tests drive it too (run() takes an observer called after every step), so they run the
/// production loop.
///
/// Loop time (the time reported and compared by the benchmarks) is the wall time of the loop
/// minus the time spent in outputs: diagnostics rows, probes, frames, checkpoints and the
/// observer.
#include "px/config/case.hpp"

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <mpi.h>
#include <string>
#include <vector>

namespace px::dem {
class Engine;
}
namespace px::fluid {
class Solver;
}
namespace px::coupling {
class CoupledSolver;
}

namespace px::run {

enum class Kind { Particles, Fluid, Coupled };
Kind kind_of(const config::Case& c);

struct Outcome {
  int stop_signal = 0;     ///< the signal that stopped the run (a checkpoint was written), or 0
  double loop_seconds = 0; ///< loop time (above)
  std::int64_t steps = 0;  ///< steps taken by this run()
  /// [parallel] balance: the run stopped for a rebalance after writing `checkpoint`; it goes on
  /// from there on these ranges (cells per rank along x, y, z; empty: no rebalance)
  std::array<std::vector<std::int64_t>, 3> rebalance;
  std::string checkpoint;
  int rebalances = 0; ///< run_case: rebalances made
};

/// What the observer sees after each step.
struct StepEvent {
  std::int64_t step = 0; ///< the step just completed (particle steps; fluid steps in a fluid case)
  double time = 0;       ///< [s]
  bool fluid_step = false; ///< a fluid step ended with this step
};

class Driver {
public:
  /// `quiet`: no log lines (tests); the files are written all the same.
  Driver(MPI_Comm comm, const config::Case& c, bool quiet = false);
  ~Driver();
  Driver(const Driver&) = delete;
  Driver& operator=(const Driver&) = delete;

  /// Set the case up from its initial state, or continue from the checkpoint `restart` (a path,
  /// or "latest"). Collective; throws InputError for a restart file that does not fit the case.
  void start(const std::string& restart = "");
  /// Step to step `last` (default: run.steps) with all outputs, then write the summary and the
  /// final files. `observer`, if set, runs after every step (its time is not loop time) and
  /// returns false to stop after that step. Collective; throws RuntimeFailure from a watchdog
  /// and OutputError from a failed write.
  Outcome run(const std::function<bool(const StepEvent&)>& observer = {}, std::int64_t last = -1);

  Kind kind() const { return kind_; }
  /// start() continued from a checkpoint of this layout: the run continues bit for bit.
  bool restored_exactly() const { return exact_; }
  std::int64_t step_index() const;
  double time() const;
  /// The solvers of this case (null where the kind has none).
  dem::Engine* engine() { return engine_; }
  fluid::Solver* fluid() { return fluid_; }
  coupling::CoupledSolver* coupled() { return coupled_.get(); }

private:
  MPI_Comm comm_;
  const config::Case& c_;
  bool quiet_;
  Kind kind_;
  bool restarted_ = false, ran_ = false, exact_ = false;
  std::unique_ptr<dem::Engine> own_engine_;
  struct FluidOnly;
  std::unique_ptr<FluidOnly> own_fluid_;
  std::unique_ptr<coupling::CoupledSolver> coupled_;
  dem::Engine* engine_ = nullptr;
  fluid::Solver* fluid_ = nullptr;
};

/// Run case c from `restart` (a path, "latest", or "" for the start) to its end with one Driver,
/// or with [parallel] balance one per segment: a segment that stops for a rebalance is followed
/// by one on the new ranges, continued from its checkpoint (a portable restart: the results stay
/// the same to round-off). Returns the totals (steps, loop time) and the last stop signal.
Outcome run_case(MPI_Comm comm, const config::Case& c, const std::string& restart = "",
                 bool quiet = false);

} // namespace px::run
