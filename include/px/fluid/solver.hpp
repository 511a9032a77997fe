#pragma once
/// \file The volume-averaged fluid (physics.md §1-2): continuity and momentum with voidage
/// eps(x, t) on the staggered grid, backward Euler in time, upwind convection with an optional
/// van Leer deferred correction, SIMPLE pressure-velocity coupling with under-relaxation, and
/// every linear system solved by PETSc KSP (pressure correction: CG + GAMG by default).
///
/// Conventions (docs/design.md, "Fluid"):
/// - u is the interstitial velocity on the faces; the mass flux through a face is
///   rho eps_f u A with eps_f the mean of the two adjacent cells.
/// - The pressure P includes the hydrostatic part; the momentum equation carries eps grad P
///   (not grad(eps P), physics.md §1.2), so the pressure datum does not matter.
/// - A cell force density f (N/m^3, on the fluid) and a drag coefficient beta (kg/(m^3 s),
///   force -beta u, implicit) enter a face as eps_f times the mean of f/eps over its two cells,
///   so a 1-D packed bed's pressure drop is the sum of its cells' force balances exactly.
#include "px/config/case.hpp"
#include "px/core/petsc_handle.hpp"
#include "px/fluid/coo.hpp"
#include "px/grid/staggered.hpp"
#include "px/timeline/timeline.hpp"

#include <array>
#include <optional>
#include <petscksp.h>
#include <string>
#include <utility>
#include <vector>

namespace px::io {
class CheckpointWriter;
class CheckpointReader;
} // namespace px::io

namespace px::fluid {

/// Per-step record of the SIMPLE loop.
struct StepReport {
  int iterations = 0;
  double momentum_residual = 0; ///< normalised, at the last iteration (before its solve)
  double mass_residual = 0;     ///< continuity of u* / reference mass flow, last iteration
  double continuity = 0;        ///< continuity of the corrected field / reference mass flow
  long pressure_ksp_its = 0;    ///< summed over the step
  long momentum_ksp_its = 0;
  double pressure_seconds = 0; ///< assembly + solve of the pressure correction
  double momentum_seconds = 0;
};

/// One pressure-correction system timed in isolation (jobs/bench_pressure.py).
struct PressureBenchmark {
  int iterations = 0;
  std::string reason;
  double assembly_seconds = 0;
  double first_solve_seconds = 0;    ///< includes the preconditioner set-up
  double solve_seconds = 0;          ///< median of the repeats, same operator, from zero
  double true_relative_residual = 0; ///< ||b - A x|| / ||b||, unpreconditioned
};

/// Residual history of one step, kept for failure messages.
struct IterationRecord {
  int it;
  double momentum, mass;
  int ksp_its;
};

/// --check and set-up: create the pressure and momentum KSPs with the case's types and the
/// command-line options, and throw InputError naming the key of an unknown KSP or PC type.
/// Collective over comm.
void check_solver_types(MPI_Comm comm, const config::Fluid& f);

class Solver {
public:
  Solver(MPI_Comm comm, const config::Case& c, const grid::Decomposition& dec);
  ~Solver();
  Solver(const Solver&) = delete;
  Solver& operator=(const Solver&) = delete;

  /// Hydrostatic pressure, initial velocity, inlet values, prescribed voidage at t = 0.
  void initialize();
  /// Advance one fluid step of size dt (backward Euler), SIMPLE to convergence. Throws
  /// RuntimeFailure (with residual history and hints) on divergence.
  StepReport step(double dt);

  /// Time the pressure-correction solve of the first SIMPLE iteration of the next step
  /// (`repeats` solves after a first one that sets up the preconditioner). Changes the state.
  PressureBenchmark benchmark_pressure(double dt, int repeats);

  /// Multiplies the inlet velocity from the next step on (tests). A case with an inlet_factor
  /// event sets the factor from its timeline at the start of every step instead (begin_step).
  void set_inlet_factor(double f) { inlet_factor_ = f; }
  double inlet_factor() const { return inlet_factor_; }
  /// Gravity [m/s^2] and outlet pressure [Pa] of the current step (timeline, physics.md §10).
  const Vec3& gravity() const { return gravity_; }
  /// The mean pressure gradient G of the periodic axes [Pa/m] (P = P' + G.x; pressure() holds
  /// P'): fluid.mean_pressure_gradient, or with "weight" rho_mix g along the periodic axes
  /// (renewed with g by the timeline).
  const Vec3& mean_pressure_gradient() const { return grad_p_mean_; }
  /// The mixture density of the "weight" gradient [kg/m^3]: the fluid's own density until a
  /// coupled run gives (rho_f V_fluid + m_particles) / V.
  void set_mixture_density(double rho_mix);
  double outlet_pressure() const { return outlet_pressure_; }
  double time() const { return time_; }
  const grid::StaggeredGrid& grid() const { return grid_; }

  /// Owned fields (global vectors): pressure and voidage at cells, velocity component c on
  /// its faces. Read with DMDAVecGetArrayRead on grid().cell_dm() / grid().face_dm(c).
  Vec pressure() const { return p_; }
  Vec voidage() const { return eps_; }
  Vec velocity(int c) const { return u_[c]; }
  /// Owned cells' voidage, pressure and cell-centre velocity (mean of the two faces, 3 per
  /// cell), x fastest, for output. Collective (refreshes the face halos).
  void pack_cell_fields(std::vector<double>& eps, std::vector<double>& p, std::vector<double>& u);
  /// Source fields a coupling (or a test) may fill; allocated on first request. In a coupled
  /// case (coupling.enabled) they are re-read at the start of every step, and the drag term is
  /// -beta (u - u^n), u^n the velocity at the start of the step: an implicit estimate of how
  /// the exchange changes with the fluid's change over the step (the coupling gives the same
  /// momentum back to the particles), zero in a steady state.
  Vec force_density(int c);
  Vec drag_coefficient();
  /// Coupled cases: the voidage from the particles. set_voidage_now() replaces eps and its
  /// old-time copy (set-up); set_next_voidage() is eps at the end of the next step (the old
  /// copy becomes the current eps). `eps` is a global vector of grid().cell_dm().
  void set_voidage_now(Vec eps);
  void set_next_voidage(Vec eps);
  /// Face velocity component c at the start of the last step (global vector of face_dm(c)).
  Vec velocity_old(int c) const { return u_old_[c]; }
  /// Mean pressure over the owned cells of layer k (collective) [Pa].
  double layer_mean_pressure(int k) const;
  /// Inflow mass rate at the current inlet factor [kg/s] (0 without an inlet).
  double inflow() const;
  /// Write the fluid state (float64, natural cell/face order, so any rank count reads it):
  /// pressure, voidage, face velocities, their old-time copies and any source fields, time and
  /// step count. Collective; no side effect on the run.
  void save(io::CheckpointWriter& w) const;
  /// Instead of initialize(): read the state back. Throws InputError on a mismatch.
  void restore(const io::CheckpointReader& r);
  std::int64_t step_count() const { return nsteps_; }
  /// KSP of the pressure correction (tests read its type and options).
  KSP pressure_ksp() const { return kspp_; }

private:
  void begin_step(double t_new);
  /// Timeline events at time t: inlet factor (only if an event drives it), gravity, outlet
  /// pressure (a change shifts the whole pressure field by the same amount); applied once per
  /// step before the inlet velocity is set.
  void apply_timeline(double t);
  void set_prescribed_voidage(double t, Vec eps);
  void set_prescribed_sources();
  void update_ergun();
  void fill_voidage_ghosts();
  void scatter_velocity();
  /// One momentum pass of a SIMPLE iteration: returns the normalised residual (before the
  /// solves) and the summed KSP iterations.
  std::pair<double, int> momentum_predictor(double dt, double uscale);
  /// Assemble component c; returns the summed unrelaxed diagonal (residual normalisation).
  double assemble_momentum(int c, double dt, double relax);
  void assemble_pressure_correction(bool build_matrix, double dt);
  double continuity_residual(double dt); // sum |b| of the continuity of the current u
  void correct(double relax_p);
  void set_boundary_values();
  void inlet_profile();
  void setup_ksp(KSP ksp, const config::SolverOptions& o, const char* prefix, bool pressure);
  [[noreturn]] void fail(const std::string& what, const std::vector<IterationRecord>& hist,
                         double dt) const;
  double velocity_scale() const;

  MPI_Comm comm_;
  const config::Case& case_;
  const config::Fluid& f_;
  grid::StaggeredGrid grid_;
  // cell fields
  // PETSc objects: owned (core/petsc_handle.hpp), destroyed with the solver
  OwnedVec p_, p_loc_, pc_, pc_loc_;
  OwnedVec eps_, eps_loc_, eps_old_, eps_old_loc_;
  OwnedVec beta_, beta_loc_; // optional (sources, coupling)
  std::array<OwnedVec, 3> force_, force_loc_;
  // face fields
  std::array<OwnedVec, 3> u_, u_loc_, u_old_, d_, d_loc_, b_, work_;
  std::vector<IterationRecord> hist_; // residual history of the current step
  std::array<OwnedMat, 3> A_;
  std::array<std::optional<CooAssembly>, 3> coo_u_; // the momentum matrices' entries
  std::optional<CooAssembly> coo_p_;                // the pressure correction's
  std::array<OwnedKSP, 3> kspm_;
  OwnedMat Ap_;
  OwnedVec bp_;
  OwnedKSP kspp_;
  OwnedNullSpace nullspace_;
  std::vector<double> inlet_u_; // superficial inlet velocity of owned bottom faces, factor 1
  double inlet_factor_ = 1.0;
  double mref_ = 0;
  /// The mass residual [kg/s] that the pressure's round-off alone leaves (one ulp of max|p| on
  /// each face's pressure difference, through the SIMPLE coefficients d); SIMPLE counts a mass
  /// residual below kRoundOffMargin times it as converged (the estimate sums the worst case of
  /// every face: 12x the stall measured in a still column with a 1e5 Pa datum).
  double mass_round_off() const;
  static constexpr double kRoundOffMargin = 1.0;
  double max_cross_section_ = 0; // largest cross-section of the column [m^2]
  double time_ = 0;
  std::int64_t nsteps_ = 0;
  bool has_ergun_ = false;
  bool coupled_ = false; // coupling.enabled: voidage and sources come from outside
  OwnedVec eps_next_;    // coupled: the voidage of the next step
  timeline::Timeline timeline_;
  Vec3 gravity_{0, 0, 0};      // run.gravity or its timeline value at the current step [m/s^2]
  Vec3 grad_p_mean_{0, 0, 0};  // mean pressure gradient along the periodic axes [Pa/m]
  double mixture_density_ = 0; // of fluid.mean_pressure_gradient = "weight" [kg/m^3]
  void update_mean_pressure_gradient();
  double outlet_pressure_ = 0; // fluid outlet pressure or its timeline value [Pa]
};

} // namespace px::fluid
