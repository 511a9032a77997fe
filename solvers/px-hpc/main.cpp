/// px-hpc: the command line. Parse, check, run; report an error once on rank 0.
#include "px/config/case.hpp"
#include "px/core/about.hpp"
#include "px/core/error.hpp"
#include "px/core/log.hpp"
#include "px/core/petsc_init.hpp"
#include "px/core/signals.hpp"
#include "px/coupling/coupled.hpp"
#include "px/dem/engine.hpp"
#include "px/dem/placement.hpp"
#include "px/fluid/solver.hpp"
#include "px/grid/staggered.hpp"
#include "px/io/restart.hpp"
#include "px/io/series.hpp"
#include "px/run/driver.hpp"
#include "px/timeline/timeline.hpp"

#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fmt/format.h>
#include <memory>
#include <petscsys.h>

namespace {

/// The wall hindrance factor of each particle type (coupling.wall_hindrance), one line each.
void log_wall_hindrance(px::Log& log, const px::config::Case& c) {
  const std::string s = px::coupling::WallHindrance(c).describe(c);
  log.info(std::string_view(s).substr(0, s.size() - 1));
}

/// The chain drag reduction of each susceptible type at the domain centre ([magnetic.chain_drag]).
void log_chain_drag(px::Log& log, const px::config::Case& c) {
  const std::string s = px::coupling::ChainDrag(c).describe(c);
  if (!s.empty()) log.info(std::string_view(s).substr(0, s.size() - 1));
  if (c.magnetic.dipoles)
    log.warn("[magnetic.chain_drag] with dipoles = true: the resolved dipole chains and the chain "
             "drag reduction may count the same chains twice (physics.md §3.3.3)");
}

int run_case(const std::string& file, const std::vector<std::string>& sets,
             const std::string& outdir, const std::string& restart, bool check_only) {
  MPI_Comm comm = PETSC_COMM_WORLD;
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  px::Log log(comm);
  std::string out_dir; // for the message of an output failure
  try {
    px::config::Case c = px::config::load_case(file, sets);
    if (!outdir.empty()) c.output.directory = outdir;
    out_dir = c.output.directory;
    const auto d = px::config::derive(c);
    // timeline events: value ranges and their physics checks (throws InputError), also on a run
    std::vector<std::string> timeline_warnings;
    const std::string timeline_report = px::timeline::check(c, timeline_warnings);
    px::io::prepare_output_folder(comm, c.output.directory, !check_only);
    if (check_only) {
      log.info(px::config::describe(c));
      if (!timeline_report.empty()) // one line per active event
        log.info(std::string_view(timeline_report).substr(0, timeline_report.size() - 1));
      for (const auto& w : timeline_warnings) log.warn(w);
      // Also build the decomposition for this run's rank count and place the particles, so
      // particle files and the rank grid are checked too (each rank keeps only its own).
      const auto models = px::dem::build_force_models(c);
      const double cutoff = c.ntypes() > 0 ? px::dem::ghost_cutoff(c, models) : 0.0;
      if (c.ntypes() > 0)
        log.infof("[forces]   models: {}; longest reach beyond contact {} m; ghost cutoff {} m",
                  models.names(), models.reach(), cutoff);
      px::grid::Decomposition dec(comm, c.domain, c.ranks, cutoff);
      if (c.ntypes() > 0) {
        px::dem::ParticleStore store;
        px::dem::declare_fields(c, store); // the enabled models' fields: output names too
        px::dem::check_output_fields(c, store);
        const auto n = px::dem::place_particles(c, dec, store);
        log.infof("placement  {} particles in all", n);
      }
      if (c.fluid.enabled) {
        px::grid::StaggeredGrid grid(dec); // checks the fluid block widths
        px::fluid::check_solver_types(comm, c.fluid);
      }
      if (c.coupling.enabled) // the voidage mesh: ratio against the blocks, ghost width
        px::coupling::VoidageMesh mesh(dec, c.coupling, c.largest_diameter(), c.skin);
      if (c.coupling.wall_hindrance) log_wall_hindrance(log, c);
      if (c.magnetic.chain_drag.enabled) log_chain_drag(log, c);
      if (!restart.empty()) { // the restart file against this case (integrity, identity, step)
        const auto r = px::io::open_restart(comm, c, restart);
        log.infof("restart    {}: step {}, t = {:.9g} s, written by {} rank(s)", r->path(),
                  r->attr_int("step"), r->attr_real("time"), r->attr_int("ranks"));
      }
      log.infof("decomposition {} x {} x {} blocks on {} ranks", dec.procs()[0], dec.procs()[1],
                dec.procs()[2], dec.size());
      log.info(fmt::format("{}: OK", file));
      return px::kExitOk;
    }
    log.info(px::about());
    for (const auto& w : timeline_warnings) log.warn(w);
    if (c.fluid.enabled) px::fluid::check_solver_types(comm, c.fluid); // before any set-up
    if (px::run::kind_of(c) != px::run::Kind::Fluid) {
      if (c.run.dt > d.dt_max)
        log.warnf("run.dt = {} s is above t_c/{} = {:.4g} s ({}): running only because "
                  "run.allow_unsafe_dt = true",
                  c.run.dt, d.min_steps_per_contact, d.dt_max, px::config::name(c.run.integrator));
      else if (c.run.dt > d.dt_warn)
        log.warnf("run.dt = {} s gives only {:.1f} steps per contact (t_c = {:.4g} s, set by {}); "
                  "{} or more are recommended for {}",
                  c.run.dt, d.t_contact / c.run.dt, d.t_contact, d.t_contact_setter,
                  2 * d.min_steps_per_contact, px::config::name(c.run.integrator));
    }
    if (c.coupling.wall_hindrance) log_wall_hindrance(log, c);
    if (c.magnetic.chain_drag.enabled) log_chain_drag(log, c);
    const auto r = px::run::run_case(comm, c, restart);
    if (r.stop_signal) return px::kExitStopped;
    return px::kExitOk;
  } catch (const px::InputError& e) {
    if (rank == 0) fmt::print(stderr, "px-hpc: input error: {}\n", e.what());
    return px::kExitInput;
  } catch (const px::RuntimeFailure& e) {
    if (rank == 0) fmt::print(stderr, "px-hpc: run stopped: {}\n", e.what());
    return px::kExitBlowUp;
  } catch (const px::OutputError& e) {
    if (rank == 0)
      fmt::print(stderr,
                 "px-hpc: output failed: {}\n(the newest complete checkpoint in {}/checkpoints "
                 "is the one to restart from)\n",
                 e.what(), out_dir);
    return px::kExitOutput;
  }
}

} // namespace

int main(int argc, char** argv) {
  // First thing: a stop signal that arrives during start-up (MPI and PETSc initialisation, case
  // loading, placement) is recorded instead of killing the rank, and honoured at the first
  // step of the loop (a checkpoint, exit code 5). Again after PetscInitialize, which replaces
  // the SIGTERM handler.
  px::install_stop_handlers();
  CLI::App app{"px-hpc: MPI-parallel CFD-DEM solver for fluidized beds.\n"
               "Usage: mpirun -np N px-hpc case.toml [options] [-petsc_options]"};
  std::string file, outdir;
  std::vector<std::string> sets;
  bool check = false;
  app.add_option("case", file, "TOML case file (docs/case-reference.md)")->required();
  app.add_flag("--check", check,
               "validate the case and print the resolved configuration with defaults and "
               "derived values (masses, contact time, largest safe dt), then exit");
  app.add_option("--set", sets,
                 "override a case key: section.key=VALUE, VALUE in TOML syntax (strings in "
                 "quotes: --set run.integrator='\"euler\"'); repeatable")
      ->allow_extra_args(false);
  app.add_option("--output", outdir, "output folder (overrides output.directory)");
  std::string restart;
  app.add_option("--restart", restart,
                 "continue from a checkpoint file (output/<case>/checkpoints/checkpoint_*.h5), "
                 "or 'latest' for the newest one in the output folder; run.steps is the total "
                 "step count, so the run goes on to it");
  app.set_version_flag("--version", px::about());
  app.allow_extras(); // PETSc options (-ksp_type cg, -log_view, ...) pass through
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e); // --help, --version and usage errors, before MPI starts
  }
  for (const auto& x : app.remaining())
    if (x.size() > 1 && x[0] == '-' && x[1] == '-') {
      fmt::print(stderr,
                 "px-hpc: unknown option '{}' (see px-hpc --help; PETSc options take a "
                 "single dash)\n",
                 x);
      return px::kExitInput;
    }
  std::vector<std::string> extras = app.remaining();
  if (px::initialize_petsc(argv[0], extras)) return px::kExitInternal;
  px::install_stop_handlers(); // after PetscInitialize, which installs its own SIGTERM handler
  int code = px::kExitInternal;
  try {
    code = run_case(file, sets, outdir, restart, check);
  } catch (const std::exception& e) {
    fmt::print(stderr, "px-hpc: internal error: {}\n", e.what());
    MPI_Abort(PETSC_COMM_WORLD, px::kExitInternal);
  }
  if (code == px::kExitOutput) {
    // HDF5 cannot close a file whose metadata flush failed (full disk): its MPI_Finalize hook
    // crashes on it. Every rank got here together (the error was agreed on), so leave without
    // finalizing: mpirun reports exit code 6.
    std::fflush(stdout), std::fflush(stderr);
    MPI_Barrier(PETSC_COMM_WORLD);
    std::_Exit(code);
  }
  PetscFinalize();
  return code;
}
