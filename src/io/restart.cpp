#include "px/io/restart.hpp"

#include "px/core/about.hpp"
#include "px/core/error.hpp"
#include "px/core/log.hpp"
#include "px/core/signals.hpp"
#include "px/dem/engine.hpp"
#include "px/fluid/solver.hpp"
#include "px/grid/decomposition.hpp"

#include <filesystem>
#include <fmt/format.h>
#include <sstream>
#include <vector>

namespace px::io {

namespace fs = std::filesystem;

std::string case_fingerprint(const config::Case& c) {
  config::Case k = c;
  k.file.clear(), k.name.clear();
  k.run.steps = 0;
  k.output = config::Output{};
  k.ranks = {0, 0, 0};
  k.ranges = {};
  k.balance = config::Balance{};
  // numerics a restart may switch: the memory order (round-off) and when the fluid forces are
  // sampled (a "fluid-step" restart from a "substep" file samples its kept force once)
  k.spatial_sort = true;
  k.coupling.forces_per_fluid_step = false;
  std::string d = config::describe(k);
  // the first line names the file; the rest is physics and numerics
  const auto nl = d.find('\n');
  return nl == std::string::npos ? d : d.substr(nl + 1);
}

CheckpointInfo write_checkpoint(MPI_Comm comm, const config::Case& c,
                                const grid::Decomposition& dec, std::int64_t step, double time,
                                const dem::Engine* e, const fluid::Solver* f) {
  const double t0 = MPI_Wtime();
  const std::string dir = c.output.directory + "/checkpoints";
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  std::string err;
  if (rank == 0) {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) err = fmt::format("cannot create the checkpoint folder {}: {}", dir, ec.message());
  }
  if (const std::string msg = first_error(comm, err); !msg.empty()) throw OutputError(msg);
  CheckpointInfo info;
  info.path = checkpoint_path(dir, step);
  CheckpointWriter w(comm, info.path);
  w.attr("format", std::int64_t(kCheckpointFormat));
  w.attr("written_by", about());
  w.attr("case_name", c.name);
  w.attr("case_fingerprint", case_fingerprint(c));
  w.attr("ranks", std::int64_t(dec.size()));
  w.attr("step", step);
  w.attr("time", time);
  w.attr("has_particles", std::int64_t(e != nullptr));
  w.attr("has_fluid", std::int64_t(f != nullptr));
  w.attr("seed", std::int64_t(c.run.seed)); // random numbers are counter-based: no RNG state
  for (int a = 0; a < 3; ++a) {
    std::vector<std::int64_t> r(dec.ranges()[a].begin(), dec.ranges()[a].end());
    w.block(fmt::format("layout/ranges_{}", "xyz"[a]), r.data(), rank == 0 ? r.size() : 0);
  }
  if (e) e->save(w);
  if (f) f->save(w);
  info.bytes = w.commit();
  if (rank == 0) prune_checkpoints(dir, c.output.checkpoint_keep);
  MPI_Barrier(comm);
  info.seconds = MPI_Wtime() - t0;
  return info;
}

std::unique_ptr<CheckpointReader> open_restart(MPI_Comm comm, const config::Case& c,
                                               const std::string& path) {
  std::string file = path;
  if (path == "latest") {
    const std::string dir = c.output.directory + "/checkpoints";
    file = latest_checkpoint(dir);
    if (file.empty())
      throw InputError(fmt::format("--restart latest: no checkpoint_*.h5 in {}", dir));
  }
  auto r = std::make_unique<CheckpointReader>(comm, file);
  const std::string where = fmt::format("restart file {}", file);
  if (!r->has("case_fingerprint") || !r->has("step"))
    throw InputError(fmt::format("{}: not a px-hpc run checkpoint (no case identity)", where));
  const std::string theirs = r->attr_string("case_fingerprint"), ours = case_fingerprint(c);
  if (theirs != ours) {
    // name the differing lines (at most three) of the resolved configurations
    auto lines = [](const std::string& t) {
      std::vector<std::string> v;
      std::istringstream in(t);
      for (std::string l; std::getline(in, l);) v.push_back(l);
      return v;
    };
    const auto a = lines(theirs), b = lines(ours);
    std::string diff;
    int shown = 0;
    for (std::size_t q = 0; q < std::max(a.size(), b.size()) && shown < 3; ++q) {
      const std::string la = q < a.size() ? a[q] : "(nothing)",
                        lb = q < b.size() ? b[q] : "(nothing)";
      if (la != lb) diff += fmt::format("\n  checkpoint: {}\n  this case:  {}", la, lb), ++shown;
    }
    throw InputError(fmt::format("{} was written by case '{}' with other settings than {} (only "
                                 "run.steps, [output], the rank grid, neighbor.sort and "
                                 "coupling.force_update may change on a restart):{}",
                                 where, r->attr_string("case_name"), c.file, diff));
  }
  const bool particles = r->attr_int("has_particles") != 0, fluid = r->attr_int("has_fluid") != 0;
  if (particles != (c.ntypes() > 0) || fluid != c.fluid.enabled)
    throw InputError(
        fmt::format("{} holds {}, the case runs {}", where,
                    particles ? (fluid ? "particles and fluid" : "particles") : "fluid",
                    c.ntypes() > 0 ? (c.fluid.enabled ? "both" : "particles") : "fluid"));
  const std::int64_t step = r->attr_int("step");
  if (step >= c.run.steps)
    throw InputError(fmt::format("{} is at step {}, and run.steps = {}: nothing left to run; "
                                 "raise run.steps or run.end_time, whichever the case gives (e.g. "
                                 "--set run.steps={} or --set run.end_time={:.6g})",
                                 where, step, c.run.steps, 2 * step,
                                 2.0 * double(step) * c.run.dt));
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  if (rank == 0 && r->attr_string("written_by") != about())
    Log(MPI_COMM_SELF)
        .warnf("restart file {} was written by another build ({}): it restarts, but bit-for-bit "
               "continuation needs the same binary",
               file,
               r->attr_string("written_by").substr(0, r->attr_string("written_by").find('\n')));
  if (rank == 0) {
    const int moved = set_aside_later_checkpoints(c.output.directory + "/checkpoints", step);
    if (moved)
      Log(MPI_COMM_SELF)
          .warnf("restart from step {}: {} checkpoint(s) of later steps (an abandoned "
                 "continuation) moved to {}/checkpoints/abandoned",
                 step, moved, c.output.directory);
  }
  return r;
}

CheckpointClock::CheckpointClock(MPI_Comm comm, const config::Output& o, std::int64_t first)
    : comm_(comm), o_(o), last_(MPI_Wtime()) {
  MPI_Comm_rank(comm, &rank_);
  if (first == 0 && rank_ == 0) {
    const int moved = set_aside_later_checkpoints(o.directory + "/checkpoints", -1);
    if (moved)
      Log(MPI_COMM_SELF)
          .warnf("{} checkpoint(s) of an earlier run in {} moved to {}/checkpoints/abandoned",
                 moved, o.directory, o.directory);
  }
}

CheckpointClock::Due CheckpointClock::poll(std::int64_t step) {
  // [signal, wall-clock interval passed on rank 0]: one reduction, so all ranks agree.
  int loc[2] = {stop_signal(), rank_ == 0 && o_.checkpoint_minutes > 0 &&
                                   MPI_Wtime() - last_ >= 60.0 * o_.checkpoint_minutes};
  int glob[2];
  MPI_Allreduce(loc, glob, 2, MPI_INT, MPI_MAX, comm_);
  Due d;
  d.signal = glob[0];
  d.stop = glob[0] != 0;
  d.write = d.stop || glob[1] || (o_.checkpoint_every > 0 && step % o_.checkpoint_every == 0);
  return d;
}

void CheckpointClock::reset() {
  last_ = MPI_Wtime();
}

} // namespace px::io
