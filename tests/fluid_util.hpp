#pragma once
// Fluid helpers for tests: run a fluid-only case, and compare face velocities with a function
// (reduced over ranks), or gather a field to rank 0 in natural order (tests only).
#include "px/config/case.hpp"
#include "px/fluid/access.hpp"
#include "px/fluid/solver.hpp"

#include <functional>
#include <memory>
#include <mpi.h>
#include <petscdmda.h>
#include <vector>

namespace pxtest {

/// A solver with its decomposition, kept alive together.
struct FluidRun {
  px::config::Case c;
  std::unique_ptr<px::grid::Decomposition> dec;
  std::unique_ptr<px::fluid::Solver> s;
  std::vector<px::fluid::StepReport> reports;
  double seconds = 0;
  FluidRun(MPI_Comm comm, px::config::Case cs) : c(std::move(cs)) {
    dec = std::make_unique<px::grid::Decomposition>(comm, c.domain, c.ranks, 0.0); // no ghosts
    s = std::make_unique<px::fluid::Solver>(comm, c, *dec);
    s->initialize();
  }
  void run(std::int64_t steps = -1) {
    const double t0 = MPI_Wtime();
    for (std::int64_t q = 0; q < (steps < 0 ? c.run.steps : steps); ++q)
      reports.push_back(s->step(c.run.dt));
    seconds += MPI_Wtime() - t0;
  }
};

struct ErrorNorms {
  double l2 = 0, linf = 0;
  long n = 0;
};

/// Error of velocity component c on the interior faces against exact(x), reduced over ranks.
inline ErrorNorms face_error(const px::fluid::Solver& s, int c,
                             const std::function<double(const px::Vec3&)>& exact) {
  const auto& g = s.grid();
  const auto& b = g.faces(c);
  px::fluid::FaceView u(g.face_dm(c), s.velocity(c), true);
  double sq = 0, mx = 0;
  long n = 0;
  for (int k = b.lo[2]; k < b.hi[2]; ++k)
    for (int j = b.lo[1]; j < b.hi[1]; ++j)
      for (int i = b.lo[0]; i < b.hi[0]; ++i) {
        const px::fluid::Idx f{i, j, k};
        if (!g.periodic(c) && (f[c] == 0 || f[c] == g.n(c))) continue;
        px::Vec3 x = g.centre(i, j, k);
        x[c] = f[c] * g.h(c);
        const double e = u(f) - exact(x);
        sq += e * e, mx = std::max(mx, std::abs(e)), ++n;
      }
  double in[2] = {sq, double(n)}, out[2];
  MPI_Allreduce(in, out, 2, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  double gmx = 0;
  MPI_Allreduce(&mx, &gmx, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  return {std::sqrt(out[0] / out[1]), gmx, long(out[1])};
}

/// The whole field in natural (i fastest) order on rank 0 of the vector's communicator; empty
/// elsewhere. Tests only.
inline std::vector<double> gather_natural(DM dm, Vec global) {
  Vec nat, seq;
  DMDACreateNaturalVector(dm, &nat);
  DMDAGlobalToNaturalBegin(dm, global, INSERT_VALUES, nat);
  DMDAGlobalToNaturalEnd(dm, global, INSERT_VALUES, nat);
  VecScatter sc;
  VecScatterCreateToZero(nat, &sc, &seq);
  VecScatterBegin(sc, nat, seq, INSERT_VALUES, SCATTER_FORWARD);
  VecScatterEnd(sc, nat, seq, INSERT_VALUES, SCATTER_FORWARD);
  PetscInt n;
  VecGetLocalSize(seq, &n);
  std::vector<double> out(static_cast<std::size_t>(n));
  const PetscScalar* a;
  VecGetArrayRead(seq, &a);
  for (PetscInt q = 0; q < n; ++q) out[std::size_t(q)] = a[q];
  VecRestoreArrayRead(seq, &a);
  VecScatterDestroy(&sc);
  VecDestroy(&seq);
  VecDestroy(&nat);
  return out;
}

} // namespace pxtest
