#pragma once
/// \file Checkpoint policy around the file format of checkpoint.hpp: what a checkpoint holds
/// besides the solver states (format, version, case identity, layout, step), when one is due
/// (every N steps, every M wall minutes, on a stop signal; all ranks agree), how a restart file
/// is checked against the case before any stepping, and how the run's CSV files continue.
#include "px/config/case.hpp"
#include "px/io/checkpoint.hpp"

#include <cstdint>
#include <cstdio>
#include <memory>
#include <mpi.h>
#include <string>

namespace px::dem {
class Engine;
}
namespace px::fluid {
class Solver;
}
namespace px::grid {
class Decomposition;
}

namespace px::io {

/// The case's resolved configuration (--check text) without what a continuation may change:
/// run length, output settings and the rank grid.
std::string case_fingerprint(const config::Case& c);

struct CheckpointInfo {
  std::string path;
  std::uint64_t bytes = 0;
  double seconds = 0;
};
/// Write the checkpoint of `step` into <output.directory>/checkpoints and keep the newest
/// output.checkpoint_keep (collective). Either solver may be null.
CheckpointInfo write_checkpoint(MPI_Comm comm, const config::Case& c,
                                const grid::Decomposition& dec, std::int64_t step, double time,
                                const dem::Engine* e, const fluid::Solver* f);

/// Open `path` ("latest": the newest checkpoint in <output.directory>/checkpoints) and check it
/// against the case: format, case identity (the differing settings are named), which solvers it
/// holds, and its step against run.steps. Throws InputError; collective.
std::unique_ptr<CheckpointReader> open_restart(MPI_Comm comm, const config::Case& c,
                                               const std::string& path);

/// When a checkpoint is due. poll() is collective (one small reduction) so every rank decides
/// the same at the same step.
class CheckpointClock {
public:
  /// `first`: the run's first step. A run from step 0 sets the checkpoints an earlier run left
  /// in <output>/checkpoints aside (into abandoned/), so `latest` is never another run's.
  CheckpointClock(MPI_Comm comm, const config::Output& o, std::int64_t first);
  struct Due {
    bool write = false; ///< write a checkpoint after this step
    bool stop = false;  ///< then stop (a signal arrived)
    int signal = 0;
  };
  Due poll(std::int64_t step);
  void reset(); ///< a checkpoint was written: restart the wall-clock interval

private:
  MPI_Comm comm_;
  const config::Output& o_;
  double last_ = 0;
  int rank_ = 0;
};

} // namespace px::io
