#pragma once
/// \file The two-way coupled CFD-DEM solver (physics.md §1.2 "model A", §3, §7; docs/design.md,
/// "Coupled time step"). One fluid step of size dtratio * dt:
///   1. dtratio particle steps (dem::Engine) with the fluid fields of the start of the step.
///      Every force evaluation samples voidage and velocity at the particle centres
///      (FieldSampler, trilinear) for the drag, and gathers the cell pressure gradient with
///      the voidage deposit's weights (VoidageMesh::gather) for -V grad P: the transpose of
///      the solid fraction the fluid's eps grad P leaves out, so the pressure forces on fluid
///      and particles sum to the mixture's -grad P exactly (ratio 1; interior and periodic
///      faces); the drag enters
///      the exponential velocity Verlet (dem/relaxation.hpp) as exact relaxation, so dt is
///      not limited by the particle relaxation time. Each particle sums the drag impulse J_i it
///      actually received.
///   2. The voidage of the new positions (VoidageMesh, floor and watchdog).
///   3. Exchange to the fluid cells by cloud-in-cell weights W (the transpose of trilinear
///      interpolation from cell centres): the force density -sum W J_i / (dt_f V) (action =
///      reaction for the exchange averaged over the sub-steps) and the implicit coefficient
///      B = sum W m_i q_i / (dt_f V), q_i = 1 - exp(-k_i dt_f) (k = beta/m).
///   4. The fluid step with the new voidage and the drag term -B (u - u^n) (fluid::Solver).
///   5. Each particle gets q_i times the change of the fluid velocity, as the cell values the
///      fluid applied B to, gathered with the same cloud-in-cell weights: the momentum the
///      implicit term took from the fluid, so the pair conserves momentum; then the particles'
///      drag state and pressure force are re-evaluated with the new fields.
/// In a 0-D model (one fluid, one particle cloud) the slip then decays by the factor
/// (1 - q) M_f / (M_f + q M_p) per fluid step: monotone and stable for any dt_f beta / (eps
/// rho_f), and the total momentum is conserved exactly.
#include "px/config/case.hpp"
#include "px/core/petsc_handle.hpp"
#include "px/core/timers.hpp"
#include "px/coupling/chain_drag.hpp"
#include "px/coupling/drag.hpp"
#include "px/coupling/filter.hpp"
#include "px/coupling/sampler.hpp"
#include "px/coupling/self_slip.hpp"
#include "px/coupling/voidage.hpp"
#include "px/dem/engine.hpp"
#include "px/fluid/solver.hpp"

#include <array>
#include <memory>
#include <string>

namespace px::io {
class CheckpointReader;
}

namespace px::coupling {

/// Momentum bookkeeping of the last fluid step, summed over ranks (collective to read).
struct ExchangeReport {
  Vec3 drag_impulse{0, 0, 0}; ///< sum of J_i over the step [kg m/s]
  VoidageReport voidage;      ///< floor and minimum of the fluid voidage
  fluid::StepReport fluid;    ///< the fluid step
};

class CoupledSolver final : private dem::FluidForcing {
public:
  CoupledSolver(MPI_Comm comm, const config::Case& c, bool quiet = false);
  ~CoupledSolver() override;
  CoupledSolver(const CoupledSolver&) = delete;
  CoupledSolver& operator=(const CoupledSolver&) = delete;

  /// Place the particles, initialise the fluid (hydrostatic pressure, inlet), compute the
  /// voidage of the bed and the initial particle forces. Collective.
  void setup();
  /// Instead of setup(): continue from a checkpoint of a coupled run. Returns true when the
  /// particles continue on the layout that wrote it (bit for bit).
  bool restore(const io::CheckpointReader& r);
  /// The fluid step after the particle sub-steps (steps 2-5): the run driver calls it after
  /// every coupling.dtratio-th particle step (run/driver.hpp).
  void fluid_step();

  dem::Engine& engine() { return engine_; }
  const dem::Engine& engine() const { return engine_; }
  fluid::Solver& fluid() { return *fluid_; }
  const fluid::Solver& fluid() const { return *fluid_; }
  const VoidageMesh& voidage_mesh() const { return *voidage_; }
  const ExchangeReport& last_exchange() const { return report_; }
  /// The fluid fields the particles see (bound between fluid steps; positions near this
  /// rank's block only).
  const FieldSampler& sampler() const { return *sampler_; }
  /// Fluid voidage (global vector of the fluid cell DM) as last computed from the particles.
  Vec fluid_voidage() const { return eps_f_; }
  /// Fluid momentum sum over faces of rho eps_f u vol, per component [kg m/s] (collective).
  Vec3 fluid_momentum() const;
  /// Mean fluid voidage of each cell layer k = 0 .. nz-1 (collective).
  std::vector<double> layer_voidage() const;
  /// Pressure at the inlet face [Pa], area mean (collective): the bottom layer's pressure
  /// continued over the lower half-cell with that layer's own momentum balance,
  /// P_in = P_0 - h/2 (rho_f g_z + f_z / eps). The fluid applies the exchange force of cell 0
  /// half to the face above it and half to the inlet face, which has no momentum equation, so
  /// this is the pressure the bed's full weight implies (docs/validation.md, 6b).
  double inlet_pressure() const;
  /// Seconds spent in the voidage and exchange, and in the fluid solver (this rank).
  const PhaseTimers& timers() const { return timers_; }
  std::int64_t fluid_steps() const { return fluid_->step_count(); }

private:
  void evaluate(const dem::ParticleStore& p, const Vec3* v_slip, double* k, Vec3* ku,
                Vec3* fp) override;
  void make_fluid();
  void bind_fields();
  void compute_voidage();
  void deposit_exchange();
  /// One-way coupling: only the report's drag impulse (nothing goes to the fluid).
  void sum_drag_impulse();
  void kick_particles();
  void pressure_gradient_on_voidage_cells();
  /// coupling.sampling = "cell": q_l_ = eps_f u_f on the faces, ev_l_ = the cell voidage.
  void superficial_velocity_and_cell_voidage();
  /// The particle's own share of the solid fraction it samples from eps_f_ (the deposit, the
  /// filter and the sampling, axis by axis) [-].
  double own_solid_fraction(const Vec3& x, double d) const;
  /// The drag coefficient on the undisturbed slip (self_slip.hpp) for the sampled slip w and
  /// the voidage eps_seen read at the particle (interpolated, or gathered with "cell"); the
  /// law's beta times `factor` (the wall hindrance and the chain drag reduction, 1 without).
  template <class Law>
  double corrected_beta(double eps_seen, double w, const Vec3& x, double d, double factor) const;

  MPI_Comm comm_;
  const config::Case& c_;
  dem::Engine engine_;
  std::unique_ptr<fluid::Solver> fluid_;
  std::unique_ptr<VoidageMesh> voidage_;
  std::unique_ptr<FieldSampler> sampler_;
  OwnedDM xdm_; ///< dof 4 on the fluid cells: exchange force (3) and coefficient B
  OwnedVec x_glob_, x_loc_;
  OwnedVec eps_f_, eps_l_, p_l_, eps_l_kick_;
  std::array<OwnedVec, 3> u_l_, du_g_, du_l_;
  std::array<OwnedVec, 3> base_force_; ///< user [[fluid.sources]] force, if any
  /// Cell pressure gradient on the voidage cells (global, ghosted local), gathered at the
  /// particles with the deposit weights; per-particle scratch of the gather.
  std::array<OwnedVec, 3> gv_, gv_loc_;
  std::vector<Vec3> grad_p_;
  std::unique_ptr<GaussianFilter> filter_; ///< coupling.filter_width > 0 only
  std::unique_ptr<SelfMobility> mobility_; ///< coupling.self_slip_correction only
  std::unique_ptr<WallHindrance> walls_;   ///< coupling.wall_hindrance only
  std::unique_ptr<ChainDrag> chains_;      ///< [magnetic.chain_drag] only
  double self_s_ = 0; ///< std of the particle's own source as sampled (sigma and the grid) [m]
  /// coupling.sampling = "cell" only: superficial face velocity eps_f u_f (global, local), the
  /// voidage on the voidage DM for the gather (global, local), and its value per particle
  std::array<OwnedVec, 3> q_g_, q_l_;
  OwnedVec ev_g_, ev_l_;
  std::vector<double> eps_cell_;
  ExchangeReport report_;
  PhaseTimers timers_;
  int dtratio_ = 1;
};

/// A coupled run of a case: set up (or restore from `restart`, a path or "latest"), then step
/// to run.steps with progress lines, diagnostics (particles and fluid), frames and checkpoints.

} // namespace px::coupling
