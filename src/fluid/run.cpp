/// Fluid-only time loop of px-hpc: progress lines, a diagnostics CSV, failure reporting.
#include "px/core/error.hpp"
#include "px/core/log.hpp"
#include "px/fluid/solver.hpp"
#include "px/io/diagnostics.hpp"
#include "px/io/frames.hpp"
#include "px/io/restart.hpp"
#include "px/io/series.hpp"

#include <cstdio>
#include <filesystem>
#include <fmt/format.h>
#include <memory>

namespace px::fluid {

RunOutcome run_fluid_case(MPI_Comm comm, const config::Case& c, const std::string& restart) {
  Log log(comm);
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  const auto d = config::derive(c);
  grid::Decomposition dec(comm, c.domain, c.ranks, d.ghost_cutoff);
  Solver s(comm, c, dec);
  if (restart.empty()) {
    s.initialize();
  } else {
    const auto r = io::open_restart(comm, c, restart);
    s.restore(*r);
    log.infof("restart: {} at step {} (t = {:.9g} s), written by {} rank(s)", r->path(),
              s.step_count(), s.time(), r->attr_int("ranks"));
    if (s.step_count() % c.fluid.pressure.interpolation_refresh != 0)
      log.warnf("restart at step {}, not a multiple of fluid.pressure.interpolation_refresh = "
                "{}: the first preconditioner is built afresh, so the continuation matches an "
                "uninterrupted run to the solver tolerances, not bit for bit",
                s.step_count(), c.fluid.pressure.interpolation_refresh);
  }
  const std::int64_t first = s.step_count();
  const auto& g = s.grid();
  log.infof("fluid: {} x {} x {} cells ({} in all) on {} x {} x {} blocks; pressure KSP {}", g.n(0),
            g.n(1), g.n(2), long(g.n(0)) * g.n(1) * g.n(2), dec.procs()[0], dec.procs()[1],
            dec.procs()[2], c.fluid.pressure.ksp_type + " + " + c.fluid.pressure.pc_type);
  io::Series csv(comm, c.output.directory + "/fluid_diagnostics.csv", first,
                 "step,time,simple_iterations,momentum_residual,mass_residual,continuity,"
                 "pressure_ksp_its,momentum_ksp_its,pressure_seconds,momentum_seconds,p_bottom,"
                 "p_top,inflow,pressure_drop");
  // probes.csv: step 0, then every output.probe_every steps (docs/output.md); a restart keeps
  // the rows up to its step and appends
  io::ProbeSeries probes(comm, c, first, s);
  std::int64_t n = c.run.steps;
  const std::int64_t every =
      c.output.progress_every > 0 ? c.output.progress_every : std::max<std::int64_t>(1, n / 20);
  const std::int64_t diag = c.output.diagnostics_every > 0 ? c.output.diagnostics_every
                                                           : std::max<std::int64_t>(1, n / 100);
  std::unique_ptr<io::FrameWriter> frames;
  if (c.output.frames_every > 0) {
    frames = std::make_unique<io::FrameWriter>(comm, c);
    frames->resume(first > 0 ? first : -1); // from step 0: an earlier run's frames go
    if (first == 0) frames->write(0, 0.0, nullptr, &s);
  }
  io::CheckpointClock clock(comm, c.output, first);
  RunOutcome out;
  std::int64_t last_checkpoint = first;
  double checkpoint_seconds = 0;
  auto checkpoint = [&](std::int64_t q) {
    csv.flush(); // the rows up to this step are on disk before the checkpoint is
    probes.flush();
    const auto info = io::write_checkpoint(comm, c, dec, q, s.time(), nullptr, &s);
    log.infof("checkpoint: {} ({:.3g} MB, {:.3f} s)", info.path, double(info.bytes) / 1e6,
              info.seconds);
    checkpoint_seconds += info.seconds;
    last_checkpoint = q;
    clock.reset();
  };
  const double t0 = MPI_Wtime(), frames0 = frames ? frames->seconds() : 0.0;
  long simple_total = 0, pits_total = 0;
  for (std::int64_t q = first + 1; q <= n; ++q) {
    const StepReport r = s.step(c.run.dt);
    if (frames && q % c.output.frames_every == 0) frames->write(q, s.time(), nullptr, &s);
    if (q % c.output.probe_every == 0) probes.sample(q, s.time(), s);
    simple_total += r.iterations;
    pits_total += r.pressure_ksp_its;
    // The row of this step comes before a checkpoint at it, so the checkpoint's rows are on disk
    // (csv.flush()) and a restart continues with the next row.
    const auto due = clock.poll(q);
    const bool show = q % every == 0 || q == n || due.stop, record = q % diag == 0 || q == n;
    if (show || record) {
      const double pb = s.layer_mean_pressure(0), pt = s.layer_mean_pressure(g.n(2) - 1);
      // A fluid-only run has no bed: io::pressure_drop(s, 0) is bottom minus top, pb - pt.
      const double dp = pb - pt;
      const double inflow = s.inflow(); // collective: computed on every rank, printed on rank 0
      if (show)
        log.infof("step {:>7} t {:.5g} s: SIMPLE {} its, momentum res {:.2e}, mass res {:.2e}, "
                  "continuity {:.2e}, pressure KSP {} its ({:.3f} s), p_bottom - p_top {:.6g} Pa",
                  q, s.time(), r.iterations, r.momentum_residual, r.mass_residual, r.continuity,
                  r.pressure_ksp_its, r.pressure_seconds, pb - pt);
      if (record)
        csv.row("{},{:.9g},{},{:.6e},{:.6e},{:.6e},{},{},{:.6e},{:.6e},{:.10g},{:.10g},{:.6e},"
                "{:.10g}",
                q, s.time(), r.iterations, r.momentum_residual, r.mass_residual, r.continuity,
                r.pressure_ksp_its, r.momentum_ksp_its, r.pressure_seconds, r.momentum_seconds, pb,
                pt, inflow, dp);
    }
    if (due.write) checkpoint(q);
    if (due.stop) {
      out.stop_signal = due.signal;
      log.warnf("stopped on signal {} after step {}: continue with --restart {}", due.signal, q,
                io::checkpoint_path(c.output.directory + "/checkpoints", q));
      n = q;
    }
  }
  if (!out.stop_signal && c.output.checkpoint_at_end && last_checkpoint != n) checkpoint(n);
  const double loop =
      MPI_Wtime() - t0 - (frames ? frames->seconds() - frames0 : 0.0) - checkpoint_seconds;
  if (frames)
    log.infof("frames: {} HDF5 frames in {}/frames ({:.3f} s); open {}/{}.xdmf in ParaView (File > "
              "Open, reader 'Xdmf3 Reader S')",
              frames->frames(), c.output.directory, frames->seconds(),
              std::filesystem::absolute(c.output.directory).string(), c.name);
  log.infof("done: {} fluid steps in {:.3f} s: {:.2f} SIMPLE iterations and {:.1f} pressure KSP "
            "iterations per step",
            n - first, loop, n > first ? double(simple_total) / double(n - first) : 0.0,
            n > first ? double(pits_total) / double(n - first) : 0.0);
  out.loop_seconds = loop;
  csv.flush();
  probes.flush();
  return out;
}

} // namespace px::fluid
