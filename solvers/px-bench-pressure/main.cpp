/// px-bench-pressure: time the pressure-correction solve of a fluid case in isolation (the
/// first SIMPLE iteration of its first step), for jobs/bench_pressure.py. PETSc options pass
/// through (-ksp_type, -pc_type, -log_view, ...). Prints one JSON line on rank 0.
#include "px/config/case.hpp"
#include "px/core/error.hpp"
#include "px/core/petsc_init.hpp"
#include "px/fluid/solver.hpp"

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <petscsys.h>

int main(int argc, char** argv) {
  CLI::App app{"px-bench-pressure: time the pressure-correction KSP of a fluid case"};
  std::string file;
  std::vector<std::string> sets;
  int repeats = 3;
  app.add_option("case", file, "TOML case file with a [fluid] section")->required();
  app.add_option("--set", sets, "override a case key (as px-hpc --set)")->allow_extra_args(false);
  app.add_option("--repeats", repeats, "timed solves after the first (set-up) one")
      ->check(CLI::Range(0, 1000));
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
    int rank, size;
    MPI_Comm_rank(PETSC_COMM_WORLD, &rank);
    MPI_Comm_size(PETSC_COMM_WORLD, &size);
    try {
      const auto c = px::config::load_case(file, sets);
      if (!c.fluid.enabled) throw px::InputError(file + ": no [fluid] section");
      px::grid::Decomposition dec(PETSC_COMM_WORLD, c.domain, c.ranks, 0.0); // fluid only
      px::fluid::Solver s(PETSC_COMM_WORLD, c, dec);
      s.initialize();
      const auto r = s.benchmark_pressure(c.run.dt, repeats);
      KSPType kt;
      PC pc;
      PCType pt;
      KSPGetType(s.pressure_ksp(), &kt);
      KSPGetPC(s.pressure_ksp(), &pc);
      PCGetType(pc, &pt);
      if (rank == 0)
        fmt::print("{{\"cells\": [{}, {}, {}], \"ranks\": {}, \"ksp\": \"{}\", \"pc\": \"{}\", "
                   "\"iterations\": {}, \"reason\": \"{}\", \"assembly_s\": {:.6g}, "
                   "\"first_solve_s\": {:.6g}, \"solve_s\": {:.6g}, \"true_rel_residual\": "
                   "{:.3e}}}\n",
                   c.domain.cells[0], c.domain.cells[1], c.domain.cells[2], size, kt, pt,
                   r.iterations, r.reason, r.assembly_seconds, r.first_solve_seconds,
                   r.solve_seconds, r.true_relative_residual);
    } catch (const px::InputError& e) {
      if (rank == 0) fmt::print(stderr, "px-bench-pressure: input error: {}\n", e.what());
      code = px::kExitInput;
    }
  }
  PetscFinalize();
  return code;
}
