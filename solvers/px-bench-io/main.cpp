/// px-bench-io: time HDF5 frames of a large particle bed plus a fluid grid (jobs/bench_io.py).
/// The particles come from a DEM case (set up and stepped a few times, which also measures the
/// DEM's cost per step), the fluid fields from a fluid-only case on the same column; each frame
/// holds both and is timed through the collective close and an fsync of the file. Prints one
/// JSON line on rank 0. With --checkpoints N it also times N checkpoints of the same state
/// (written, checksummed, fsynced, renamed) and one restore of the particles and fields.
#include "px/config/case.hpp"
#include "px/core/error.hpp"
#include "px/core/petsc_init.hpp"
#include "px/dem/engine.hpp"
#include "px/fluid/solver.hpp"
#include "px/io/frames.hpp"
#include "px/io/restart.hpp"

#include <CLI/CLI.hpp>
#include <algorithm>
#include <fmt/format.h>

int main(int argc, char** argv) {
  CLI::App app{"px-bench-io: time parallel HDF5 frames of particles and fluid fields"};
  std::string dem_file, fluid_file, outdir = "build/bench-io/run";
  std::vector<std::string> sets;
  int frames = 3, steps = 10, checkpoints = 0;
  app.add_option("dem_case", dem_file, "DEM case (particles)")->required();
  app.add_option("fluid_case", fluid_file, "fluid-only case on the same column (fields)")
      ->required();
  app.add_option("--set", sets, "override a key of the DEM case")->allow_extra_args(false);
  app.add_option("--frames", frames, "frames to time")->check(CLI::Range(1, 1000));
  app.add_option("--steps", steps, "DEM steps timed for the cost per step")
      ->check(CLI::Range(1, 100000));
  app.add_option("--output", outdir, "where the frames go");
  app.add_option("--checkpoints", checkpoints, "checkpoints to time (0: none)")
      ->check(CLI::Range(0, 100));
  app.allow_extras();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  std::vector<std::string> extras = app.remaining();
  if (px::initialize_petsc(argv[0], extras)) return px::kExitInternal;
  int code = px::kExitOk;
  {
    MPI_Comm comm = PETSC_COMM_WORLD;
    int rank, size;
    MPI_Comm_rank(comm, &rank);
    MPI_Comm_size(comm, &size);
    try {
      auto dem = px::config::load_case(dem_file, sets);
      const auto flu = px::config::load_case(fluid_file);
      if (flu.domain.cells != dem.domain.cells || (flu.domain.size - dem.domain.size).norm() > 0)
        throw px::InputError("the two cases must have the same domain.size and domain.cells");
      dem.output.directory = outdir;
      px::dem::Engine engine(comm, dem, true);
      engine.setup();
      const double t0 = MPI_Wtime();
      for (int q = 0; q < steps; ++q) engine.step();
      const double step_s = (MPI_Wtime() - t0) / steps;
      const double cut = px::dem::ghost_cutoff(flu);
      px::grid::Decomposition dec(comm, flu.domain, dem.ranks, cut);
      px::fluid::Solver fluid(comm, flu, dec);
      fluid.initialize();
      px::config::Case both = dem; // the frame layout of a coupled run: particles and fields
      both.fluid = flu.fluid;
      px::io::FrameWriter w(comm, both, &engine.particles());
      w.set_fsync(true);
      std::vector<double> t;
      std::uintmax_t bytes = 0;
      for (int q = 0; q < frames; ++q) {
        const double before = w.seconds();
        w.write(engine.step_index() + q, engine.time(), &engine.particles(), &fluid);
        t.push_back(w.seconds() - before);
        bytes = w.last_bytes();
      }
      std::sort(t.begin(), t.end());
      const double med = t[t.size() / 2];
      std::vector<double> ck;
      std::uint64_t ck_bytes = 0;
      double restore_s = 0, solver_setup_s = 0;
      if (checkpoints > 0) {
        both.output.checkpoint_keep = 1;
        for (int q = 0; q < checkpoints; ++q) {
          const auto info =
              px::io::write_checkpoint(comm, both, engine.decomposition(), engine.step_index() + q,
                                       engine.time(), &engine, &fluid);
          ck.push_back(info.seconds), ck_bytes = info.bytes;
        }
        std::sort(ck.begin(), ck.end());
        both.run.steps = engine.step_index() + checkpoints + 1;
        // restore = verifying and reading the file into the particle store and the fluid
        // fields; building the fluid solver's matrices and KSPs is set-up, timed apart
        px::grid::Decomposition dec2(comm, flu.domain, dem.ranks, cut);
        MPI_Barrier(comm);
        double r0 = MPI_Wtime();
        px::fluid::Solver f2(comm, both, dec2);
        MPI_Barrier(comm);
        solver_setup_s = MPI_Wtime() - r0;
        r0 = MPI_Wtime();
        {
          const auto r = px::io::open_restart(comm, both, "latest");
          px::dem::Engine e2(comm, both, true);
          e2.restore(*r);
          f2.restore(*r);
        }
        MPI_Barrier(comm);
        restore_s = MPI_Wtime() - r0;
      }
      const long long n = engine.global_count();
      const long long cells = 1LL * dem.domain.cells[0] * dem.domain.cells[1] * dem.domain.cells[2];
      // fraction of the run spent writing at 30 frames per simulated second
      const double steps_per_s = 1.0 / dem.run.dt;
      const double frac = 30 * med / (30 * med + steps_per_s * step_s);
      if (rank == 0)
        fmt::print("{{\"ranks\": {}, \"particles\": {}, \"cells\": {}, \"precision\": \"{}\", "
                   "\"bytes\": {}, \"seconds_median\": {:.4f}, \"seconds_min\": {:.4f}, "
                   "\"seconds_max\": {:.4f}, \"MB_per_s\": {:.1f}, \"io_mode\": \"{}\", "
                   "\"dem_step_s\": {:.5f}, \"dt\": {:.3g}, \"output_fraction_30fps\": {:.5f}, "
                   "\"checkpoint_bytes\": {}, \"checkpoint_seconds_median\": {:.4f}, "
                   "\"restore_seconds\": {:.4f}, \"fluid_setup_seconds\": {:.4f}}}\n",
                   size, n, cells, dem.output.float32 ? "float32" : "float64", bytes, med,
                   t.front(), t.back(), double(bytes) / med / 1e6, w.io_mode(), step_s, dem.run.dt,
                   frac, ck_bytes, ck.empty() ? 0.0 : ck[ck.size() / 2], restore_s, solver_setup_s);
    } catch (const px::InputError& e) {
      if (rank == 0) fmt::print(stderr, "px-bench-io: input error: {}\n", e.what());
      code = px::kExitInput;
    }
  }
  PetscFinalize();
  return code;
}
