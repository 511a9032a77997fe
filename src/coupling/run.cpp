/// Coupled time loop of px-hpc: the particle loop of dem::Engine::run (progress, diagnostics.csv,
/// profiles.csv) with the fluid step, fluid_diagnostics.csv, frames and checkpoints in its hook.
#include "px/core/error.hpp"
#include "px/core/log.hpp"
#include "px/coupling/coupled.hpp"
#include "px/io/diagnostics.hpp"
#include "px/io/frames.hpp"
#include "px/io/restart.hpp"

#include <cstdio>
#include <filesystem>
#include <fmt/format.h>
#include <memory>

namespace px::coupling {

fluid::RunOutcome run_coupled_case(MPI_Comm comm, const config::Case& c,
                                   const std::string& restart) {
  Log log(comm);
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  CoupledSolver cs(comm, c);
  if (restart.empty()) {
    cs.setup();
  } else {
    const auto r = io::open_restart(comm, c, restart);
    const bool exact = cs.restore(*r);
    log.infof("restart: {} at step {} (t = {:.9g} s, fluid step {}), written by {} rank(s): {}",
              r->path(), cs.engine().step_index(), cs.engine().time(), cs.fluid_steps(),
              r->attr_int("ranks"),
              exact ? "same layout (the run continues bit for bit)"
                    : "other layout (the run continues to round-off)");
  }
  dem::Engine& engine = cs.engine();
  fluid::Solver& s = cs.fluid();
  const auto& g = s.grid();
  const auto& k = c.coupling;
  const double dtf = k.dtratio * c.run.dt;
  log.infof("coupled: {} particles, fluid {} x {} x {} cells, voidage cells of {} x {} x {} fluid "
            "cells ({}), drag {}, dt {:.4g} s, fluid dt {:.4g} s (dtratio {})",
            engine.global_count(), g.n(0), g.n(1), g.n(2), k.voidage_ratio[0], k.voidage_ratio[1],
            k.voidage_ratio[2], config::name(k.voidage_method), config::name(k.drag.law), c.run.dt,
            dtf, k.dtratio);
  const std::int64_t first = engine.step_index();
  // fluid_diagnostics.csv: one row per fluid step that falls on a diagnostics step;
  // voidage_layers.csv: the mean fluid voidage of each cell layer, at the same rows
  io::CsvFile csv(nullptr, &std::fclose), vcsv(nullptr, &std::fclose);
  if (rank == 0) {
    csv = io::open_series(c.output.directory + "/fluid_diagnostics.csv", first,
                          "step,time,fluid_step,simple_iterations,momentum_residual,"
                          "mass_residual,continuity,pressure_ksp_its,p_bottom,p_top,p_inlet,"
                          "inflow,pressure_drop,min_voidage,clipped_cells,drag_impulse_x,"
                          "drag_impulse_y,drag_impulse_z,fluid_momentum_z");
    std::string header = "step,time";
    for (int layer = 0; layer < g.n(2); ++layer)
      header += fmt::format(",z{:.6g}", (layer + 0.5) * g.h(2));
    vcsv = io::open_series(c.output.directory + "/voidage_layers.csv", first, header);
  }
  const std::int64_t diag_every = c.output.diagnostics_every > 0
                                      ? c.output.diagnostics_every
                                      : std::max<std::int64_t>(1, c.run.steps / 100);
  std::unique_ptr<io::FrameWriter> frames;
  if (c.output.frames_every > 0) {
    frames = std::make_unique<io::FrameWriter>(comm, c);
    frames->resume(first > 0 ? first : -1);
    if (first == 0) frames->write(0, 0.0, &engine.particles(), &s);
  }
  io::CheckpointClock clock(comm, c.output, first);
  std::int64_t last_checkpoint = first;
  auto checkpoint = [&] {
    const auto info = io::write_checkpoint(comm, c, engine.decomposition(), engine.step_index(),
                                           engine.time(), &engine, &s);
    log.infof("checkpoint: {} ({:.3g} MB, {:.3f} s)", info.path, double(info.bytes) / 1e6,
              info.seconds);
    last_checkpoint = engine.step_index();
    clock.reset();
  };
  int stopped = 0;
  long simple_total = 0, fluid_steps = 0;
  // pressure_drop: inlet face to the outlet pressure, or to the top layer of a closed column
  const bool outlet = c.fluid.bc[5] == config::FaceBC::Outlet;
  const double t0 = MPI_Wtime();
  engine.run(c.run.steps - first, [&] {
    const std::int64_t q = engine.step_index();
    if (q % k.dtratio == 0) {
      cs.fluid_step();
      const auto& rep = cs.last_exchange();
      simple_total += rep.fluid.iterations, ++fluid_steps;
      if (q % diag_every == 0 || q == c.run.steps) {
        const double pb = s.layer_mean_pressure(0), pt = s.layer_mean_pressure(g.n(2) - 1);
        const double pin = cs.inlet_pressure();
        const std::vector<double> eps = cs.layer_voidage();
        if (vcsv) {
          fmt::print(vcsv.get(), "{},{:.9g}", q, engine.time());
          for (double e : eps) fmt::print(vcsv.get(), ",{:.8g}", e);
          fmt::print(vcsv.get(), "\n");
        }
        const Vec3 mom = cs.fluid_momentum();
        const double inflow = s.inflow(); // collective: not inside the rank-0 print
        if (csv)
          fmt::print(csv.get(),
                     "{},{:.9g},{},{},{:.6e},{:.6e},{:.6e},{},{:.10g},{:.10g},{:.10g},{:.6e},"
                     "{:.10g},{:.6g},{},{:.9e},{:.9e},{:.9e},{:.9e}\n",
                     q, engine.time(), s.step_count(), rep.fluid.iterations,
                     rep.fluid.momentum_residual, rep.fluid.mass_residual, rep.fluid.continuity,
                     rep.fluid.pressure_ksp_its, pb, pt, pin, inflow,
                     pin - (outlet ? s.outlet_pressure() : pt), rep.voidage.min_eps,
                     rep.voidage.clipped, rep.drag_impulse[0], rep.drag_impulse[1],
                     rep.drag_impulse[2], mom[2]);
      }
    }
    if (frames && q % c.output.frames_every == 0)
      frames->write(q, engine.time(), &engine.particles(), &s);
    const auto due = clock.poll(q);
    if (due.write) checkpoint();
    if (due.stop) stopped = due.signal;
    return !due.stop;
  });
  fluid::RunOutcome out;
  out.stop_signal = stopped;
  out.loop_seconds = MPI_Wtime() - t0;
  if (stopped) {
    log.warnf("stopped on signal {} after step {}: continue with --restart {}", stopped,
              engine.step_index(),
              io::checkpoint_path(c.output.directory + "/checkpoints", engine.step_index()));
    return out;
  }
  if (c.output.checkpoint_at_end && last_checkpoint != engine.step_index()) checkpoint();
  const double steps = double(c.run.steps - first);
  const double dem_loop = engine.loop_seconds(); // particle steps only (the hook excluded)
  const auto& ct = cs.timers();                  // rank 0's own times, like the engine's loop time
  log.infof("done: {} particle steps and {} fluid steps of {} particles in {:.3f} s: {:.4g} "
            "particle-steps/s, {:.2f} SIMPLE iterations per fluid step",
            c.run.steps - first, fluid_steps, engine.global_count(), out.loop_seconds,
            out.loop_seconds > 0 ? steps * double(engine.global_count()) / out.loop_seconds : 0.0,
            fluid_steps ? double(simple_total) / double(fluid_steps) : 0.0);
  log.infof("cost split (rank 0): particles (DEM + fluid forces) {:.3f} s, voidage and "
            "exchange {:.3f} s, fluid {:.3f} s, other (output, diagnostics) {:.3f} s",
            dem_loop, ct.get(Phase::Voidage), ct.get(Phase::Fluid),
            out.loop_seconds - dem_loop - ct.get(Phase::Voidage) - ct.get(Phase::Fluid));
  log.info("time per particle phase (max/mean over ranks shows load imbalance):\n" +
           engine.timers().report(comm, dem_loop));
  if (frames)
    log.infof("frames: {} HDF5 frames in {}/frames ({:.3f} s), index {}.xdmf", frames->frames(),
              c.output.directory, frames->seconds(), c.name);
  if (c.output.final_state) engine.write_state_csv(c.output.directory + "/final_particles.csv");
  log.infof("output written to {}/ (diagnostics.csv, fluid_diagnostics.csv{})",
            std::filesystem::absolute(c.output.directory).string(),
            c.output.final_state ? ", final_particles.csv" : "");
  return out;
}

} // namespace px::coupling
