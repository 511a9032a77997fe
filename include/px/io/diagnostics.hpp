#pragma once
/// \file Bed diagnostics of the particle state and pressure probes of the fluid, every one a
/// reduction (never a gather of particles or cells), with results that do not depend on the
/// rank count (docs/output.md, "Bed diagnostics"):
///   - bed height per physics.md §11.1: per column of fluid cells, H_col = the 95th percentile
///     of z_i + r_i of the particles whose centre lies in the column, L_B = mean of H_col over
///     the columns holding particles; and the thesis' TOPCELL variant;
///   - mean bed voidage per physics.md §11.2, eps = 1 - sum V_i / (A L_B);
///   - number of particles of each type per horizontal cell layer (physics.md §11.3);
///   - pressure at probe points (trilinear in the cell-centre pressure) and the bed pressure
///     drop from layer means (physics.md §11.2, §11.7).
#include "px/config/case.hpp"
#include "px/dem/particles.hpp"
#include "px/grid/decomposition.hpp"

#include <array>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <mpi.h>
#include <petscvec.h>
#include <string>
#include <vector>

namespace px::fluid {
class Solver;
}

namespace px::dem {
class Engine;
}

namespace px::io {

class Series;

/// Bed summary of one evaluation (identical on every rank).
struct BedSummary {
  double height = 0;         ///< L_B: mean over columns of the 95th percentile of z + r [m]
  double height_topcell = 0; ///< mean over columns of the top face of TOPCELL [m]
  double mean_voidage = 1;   ///< 1 - sum V_i / (Lx Ly L_B) [-]; 1 without particles
  double solid_volume = 0;   ///< sum of the particle volumes [m^3]
  std::int64_t particles = 0;
  std::int64_t columns = 0; ///< columns holding at least one particle centre
  std::int64_t strays = 0;  ///< particles counted for a column of another rank's x-y block
};

/// Particles of each type per horizontal layer of fluid cells, by centre z (identical on
/// every rank). count[k * ntypes + t]: layer k, type t.
struct LayerProfile {
  int layers = 0, ntypes = 0;
  double dz = 0; ///< layer thickness [m]
  std::vector<std::int64_t> count;
  std::int64_t total(int k) const;
  /// Number fraction of type t in layer k [-]; 0 in an empty layer.
  double fraction(int k, int t) const;
};

/// Bed height, voidage and layer profiles of the particles of one decomposition. Holds the
/// communicator of the ranks that share this rank's columns (one per x-y block).
class BedDiagnostics {
public:
  /// Percentile of z + r that defines a column's height [%] (physics.md §11.1).
  static constexpr int kPercent = 95;

  /// Collective over dec.comm() (splits it by x-y block). Fine bins of z + r are at most
  /// d_min / 20 wide, d_min the smallest particle diameter of the case.
  BedDiagnostics(const grid::Decomposition& dec, const config::Case& c);
  ~BedDiagnostics();
  BedDiagnostics(const BedDiagnostics&) = delete;
  BedDiagnostics& operator=(const BedDiagnostics&) = delete;

  /// Bed height (both definitions) and mean voidage of the owned particles [0, n_owned) of
  /// every rank. Collective over dec.comm().
  BedSummary evaluate(const dem::ParticleStore& p);
  /// Per-layer type counts of the owned particles. Collective over dec.comm().
  LayerProfile profile(const dem::ParticleStore& p) const;
  /// Width of the fine z + r bins [m] (<= d_min / 20): the resolution of H_col and L_B.
  double bin_width() const { return w_; }
  /// Column (i + nx j) of a centre (periodic axes wrapped, others clamped to the walls).
  long column_of(const Vec3& x) const;

private:
  struct Stray {
    std::int64_t column;
    double top, z; ///< z + r and z [m]
  };
  void exchange_strays(const std::vector<std::vector<Stray>>& out, std::vector<Stray>& in);

  const grid::Decomposition& dec_;
  MPI_Comm col_comm_ = MPI_COMM_NULL;   ///< ranks of this x-y block (all z blocks), key cz
  MPI_Comm stray_comm_ = MPI_COMM_NULL; ///< duplicate of dec.comm() for the stray messages
  std::array<int, 3> n_{1, 1, 1};       ///< cells
  Vec3 h_, len_;
  std::array<bool, 2> periodic_{false, false};
  std::array<int, 2> c0_{0, 0}, c1_{0, 0}; ///< this block's column range [c0, c1) in x, y
  int nfine_ = 1;                          ///< fine bins per cell layer
  double w_ = 0;                           ///< fine bin width [m]
  double vunit_ = 1;                       ///< fixed-point unit of the solid volume [m^3]
  int ntypes_ = 1;
  std::vector<int> neighbours_; ///< distinct ranks of the lateral neighbour blocks, same cz
  // scratch, kept between calls
  std::vector<std::int64_t> coarse_, fine_;
};

/// Pressure at the case's probes (config::Output::probes), evaluated by the rank owning each
/// point's cell and summed over ranks (no gather).
class Probes {
public:
  explicit Probes(const config::Case& c) : c_(c) {}
  /// Pressure [Pa] at each probe, trilinear in the cell-centre pressure; along a non-periodic
  /// axis a point within half a cell of a wall takes the nearest cell-centre plane's value.
  /// Identical on every rank. Collective over the solver's communicator.
  std::vector<double> sample(const fluid::Solver& s) const;

private:
  const config::Case& c_;
};

/// probes.csv of a fluid or coupled run (docs/output.md): `step,time,<probe name>...`, a row at
/// the run's first step (unless a restart kept it) and whenever sample() is called. Nothing is
/// opened when the case has no [[output.probe]]. Collective.
class ProbeSeries {
public:
  ProbeSeries(MPI_Comm comm, const config::Case& c, std::int64_t first, const fluid::Solver& s);
  ~ProbeSeries();
  /// Sample the probes (collective) and write a row for step q at time t [s].
  void sample(std::int64_t q, double t, const fluid::Solver& s);
  void flush(); ///< collective; before checkpoints and at the end
  bool enabled() const { return series_ != nullptr; }

private:
  Probes probes_;
  std::unique_ptr<Series> series_;
};

/// Pressure at point x [m] from the cell-centre pressure (local rank only): valid on the rank
/// that owns x's cell. Exposed for tests.
double interpolate_pressure(const fluid::Solver& s, Vec local_pressure, const Vec3& x);

/// Bed pressure drop [Pa]: area-mean pressure of the bottom cell layer minus that of the layer
/// containing bed_height, or of the top layer when bed_height <= 0 (no particles). Collective.
double pressure_drop(const fluid::Solver& s, double bed_height);

/// profiles.csv: header `step,time,layer,z_centre,count_total,fraction_type0,...`, then one row
/// per layer and evaluation (each ending in a newline), for io::Series::lines.
std::string profile_header(int ntypes);

/// diagnostics.csv (one row per diagnostics step: counts, energies, contacts, bed height and
/// voidage) and, for beds of two or more types, profiles.csv, of a run with particles. Every
/// rank evaluates the rows (they are reductions); rank 0 writes. `from`: 0 for a run from the
/// start, else the restart step (the files keep their rows up to it and go on).
class ParticleSeries {
public:
  ParticleSeries(MPI_Comm comm, const config::Case& c, const grid::Decomposition& dec,
                 std::int64_t from);
  ~ParticleSeries();
  /// The files already hold the row of the first step (a restart).
  bool resumed() const;
  /// The rows of the engine's current step (collective).
  void row(const dem::Engine& e);
  void flush(); ///< collective; throws OutputError
private:
  const config::Case& c_;
  std::unique_ptr<BedDiagnostics> bed_;
  std::unique_ptr<Series> series_, profiles_;
};
std::string profile_rows(std::int64_t step, double time, const LayerProfile& lp);

} // namespace px::io
