#pragma once
/// \file The DEM engine: owns the particle store, the pair and wall lists, the exchange with
/// neighbour blocks, and advances one step at a time (integrate, migrate/refresh ghosts, forces,
/// watchdogs); the loop around the steps is the run driver's (run/driver.hpp). It takes an explicit
/// communicator and a validated case, so tests can run the same scene on MPI_COMM_SELF and on
/// MPI_COMM_WORLD side by side.
#include "px/config/case.hpp"
#include "px/core/log.hpp"
#include "px/core/timers.hpp"
#include "px/dem/force_model.hpp"
#include "px/dem/models.hpp"
#include "px/dem/neighbor.hpp"
#include "px/dem/particles.hpp"
#include "px/dem/relaxation.hpp"
#include "px/grid/decomposition.hpp"
#include "px/parallel/exchange.hpp"
#include "px/timeline/timeline.hpp"

#include <functional>
#include <memory>
#include <mpi.h>

namespace px::io {
class CheckpointWriter;
class CheckpointReader;
} // namespace px::io

namespace px::dem {

/// Declare the fields this case needs: the integrator's history and each enabled force model's
/// fields (what the engine of this case would declare; --check uses it for the output names).
void declare_fields(const config::Case& c, ParticleStore& p);
/// The integrator's fields only (Adams-Bashforth 2 history).
void declare_integrator_fields(const config::Case& c, ParticleStore& p);
/// output.particle_fields against the optional output fields of the store's table; throws
/// InputError naming the key, the value and what is allowed.
void check_output_fields(const config::Case& c, const ParticleStore& p);

/// Global scalars of the particle state (collective to compute).
struct Stats {
  std::int64_t n = 0;              ///< particles
  double ke_trans = 0, ke_rot = 0; ///< [J]
  double potential = 0;            ///< elastic energy in normal and tangential springs [J]
  double contacts = 0;             ///< particle-particle contacts (delta > 0)
  double wall_contacts = 0;
  double max_overlap = 0;         ///< largest delta / smaller diameter [-]
  double max_wall_overlap = 0;    ///< largest delta / diameter against a wall [-]
  double top = 0;                 ///< highest z + r [m]
  double top_centre = 0;          ///< highest particle centre z [m]
  double momentum[3] = {0, 0, 0}; ///< [kg m/s]
};

class Engine {
public:
  Engine(MPI_Comm comm, const config::Case& c, bool quiet = false);
  ~Engine();

  /// Append a force model to the case's list (dem/force_model.hpp), before setup() or
  /// restore(): its reach enters the ghost cutoff, the bins and the pair lists. For modules and
  /// tests that bring their own physics.
  void add_model(std::unique_ptr<ForceModel> m);
  const ForceModels& models() const { return models_; }
  const Interactions& lists() const { return lists_; }
  /// Bytes this rank holds in buffers that only a rebuild needs (carried springs, migrants'
  /// rows, the search's bins and keys, the sort's scratch): 0 between rebuilds, so they do not
  /// add to the peak memory of the steps, checkpoints and diagnostics (docs/performance.md).
  std::size_t rebuild_scratch_bytes() const {
    return capacity_bytes(old_pairs_) + capacity_bytes(old_walls_) + capacity_bytes(hist_.offset) +
           capacity_bytes(hist_.partner) + capacity_bytes(hist_.shear) + grid_.scratch_bytes() +
           p_.scratch_bytes();
  }
  /// The ghost cutoff: d_max + longest model reach + skin [m] (valid after setup/restore).
  double ghost_cutoff() const { return ghost_cutoff_; }

  /// Place particles, build lists and evaluate the initial forces. Collective.
  void setup();
  /// Advance one step. Collective. Throws RuntimeFailure from a watchdog.
  void step();
  Stats stats() const;
  Counters counters() const; ///< summed over ranks
  const PhaseTimers& timers() const { return timers_; }
  PhaseTimers& timers() { return timers_; } ///< the run driver times its diagnostics rows here
  ParticleStore& particles() { return p_; }
  const ParticleStore& particles() const { return p_; }
  const grid::Decomposition& decomposition() const { return *dec_; }
  std::int64_t step_index() const { return step_; }
  double time() const { return double(step_) * c_.run.dt; }
  /// Gravity [m/s^2] and the [magnetic] field factor [-] of the next force evaluation (the
  /// timeline's values; set before each evaluation).
  const Vec3& gravity() const { return gravity_; }
  double field_factor() const { return field_factor_; }
  std::int64_t global_count() const { return n_global_; }
  /// Particles removed at the open top (domain.top_exit = "remove") so far, and their mass
  /// [kg]: global values, the same on every rank. With them the particle mass balance closes:
  /// initial = global_count() (their mass) + exited.
  std::int64_t exited_count() const { return exited_; }
  double exited_mass() const { return exited_mass_; }
  /// Write all owned particles as CSV into one file (collective MPI-IO, no gather).
  void write_state_csv(const std::string& path) const;
  /// Force a neighbour rebuild (migration, ghosts, lists) before the next force evaluation.
  void rebuild();

  /// Coupled runs (the store has the fluid state): attach the fluid forcing and, with
  /// `evaluate_now` (set-up; a restart has it in its forces already), evaluate it at the
  /// current state (refresh_fluid()). From then on every step integrates the particles with
  /// the exponential velocity Verlet of dem/relaxation.hpp: the drag is exact relaxation
  /// over the step, so dt is not limited by the particle relaxation time.
  void attach_fluid(FluidForcing* forcing, bool evaluate_now);
  /// After the fluid changed (a fluid step) at fixed positions: re-evaluate the drag state and
  /// replace the last non-drag fluid force in f by the new one, with the current v as the slip
  /// velocity. Local to each rank.
  void refresh_fluid();
  /// coupling.force_update = "fluid-step", restarted from a file without the kept fluid force
  /// (written with "substep"): sample it at the current state. Local to each rank.
  void resample_kept_fluid_force();

  /// Write the particle state with everything that sets an order of summation (storage order,
  /// pair, wall and ghost lists, last forces, integrator history, counters) into `w`, and the
  /// contact history keyed by ids for other layouts. Collective; no side effect on the run.
  void save(io::CheckpointWriter& w) const;
  /// Instead of setup(): continue from a checkpoint. On the layout that wrote it (rank count and
  /// ownership ranges) everything is read back as it was, so the run continues bit for bit;
  /// on another layout the particles go to their owners, the lists are rebuilt and the contact
  /// history is matched by ids. Returns true for the exact path. Throws InputError.
  bool restore(const io::CheckpointReader& r);

private:
  void pre_force(double& disp2, double flags[5]);
  void compute_forces(bool initial = false); ///< initial: the set-up evaluation at t = 0
  void post_force();
  void check_watchdogs(double disp2, double flags[5]);
  /// Owned particles whose centre passed the open top get dest_ = -1 (removed by the migration)
  /// and are counted into exited_; collective (rebuild() with domain.remove_at_top only).
  std::size_t remove_exits();
  [[noreturn]] void fail(int code);
  /// The lists' ranges from the model list, then the decomposition and exchange on them.
  void make_layout();
  void collect_history();
  void absorb_arrivals(std::size_t first);
  void restore_history();
  void build_walls();
  void restore_exact(const io::CheckpointReader& r);
  void restore_portable(const io::CheckpointReader& r);

  MPI_Comm comm_;
  const config::Case& c_;
  config::Derived derived_;
  Log log_;
  std::unique_ptr<grid::Decomposition> dec_;
  std::unique_ptr<parallel::ParticleExchange> ex_;
  ParticleStore p_;
  NeighborGrid grid_;
  ForceModels models_;
  bool predict_dashpot_; ///< velocity Verlet writes the half kicks dv_pred (predicted_dashpot)
  bool spatial_sort_;    ///< dem::spatial_sort(case): each rebuild sets sort_key
  /// coupled runs: the exponential velocity Verlet's h = k dt and phi-functions of the owned
  /// particles, within pre_force() and within post_force() (scratch, sized once)
  std::vector<double> evv_h_;
  std::vector<Phi> evv_phi_;
  bool evv_phi_drift_ = false;   ///< evv_phi_ holds this step's drift values, in the current order
  FluidForces* fluid_ = nullptr; ///< in models_ (coupled cases)
  Interactions lists_;
  double reach_ = 0, ghost_cutoff_ = 0;
  HistoryRows hist_; ///< contact rows of migrating particles (during a rebuild only)
  /// Touching contacts of the last lists, keyed by ids, carried over a rebuild.
  struct OldPair {
    std::int64_t a;  ///< the smaller id
    std::int64_t bs; ///< 4 b + side (ids lie below kIdLimit): (a, bs) sorts as (a, b, side)
    Vec3 s;          ///< the spring of the pair listed a -> b (listed b -> a it is -s)
    static constexpr std::int64_t kIdLimit = std::int64_t(1) << 61;
    std::int64_t b() const { return bs >> 2; }
    /// local member(s) when it was computed: 0 both, 1 a, 2 b
    int side() const { return int(bs & 3); }
    static OldPair make(std::int64_t a, std::int64_t b, const Vec3& s, int side) {
      return {a, b * 4 + (side & 3), s}; // 40 B: a separate side byte would pad it to 48
    }
    /// The entry of list pair (i, j) with spring s (the lists put either member first).
    static OldPair of(std::int64_t id_i, std::int64_t id_j, const Vec3& s, bool i_local,
                      bool j_local) {
      const int side = i_local && j_local ? 0 : i_local ? 1 : 2;
      if (id_i < id_j) return make(id_i, id_j, s, side);
      return make(id_j, id_i, -s, side == 0 ? 0 : 3 - side);
    }
  };
  struct OldWall {
    std::int64_t id;
    int w;
    Vec3 s;
  };
  std::vector<OldPair> old_pairs_;
  std::vector<OldWall> old_walls_;
  std::vector<int> dest_;
  PhaseTimers timers_;
  Counters counters_;
  std::vector<std::uint32_t> perm_;
  std::int64_t step_ = 0, n_global_ = 0;
  double bin_ = 0;
  double sep_band_ = 0; ///< 2 dt max |v| of this step (separation test of the predicted dashpot)
  OverlapWatch overlap_;
  std::int64_t exited_ = 0;        ///< removed at the open top (global)
  double exited_mass_ = 0;         ///< their mass [kg] (global)
  bool preloaded_history_ = false; ///< restart: old_pairs_/old_walls_ came from a checkpoint
  bool coupled() const { return fluid_ && fluid_->attached(); }
  bool active_wall_[6] = {false, false, false, false, false, false};
  int rank_ = 0;
  /// Gravity events (physics.md §10). gravity_ is the g of the next force evaluation, set from
  /// the timeline at the top of setup() (t = time()) and of step() (t = (step_ + 1) dt, the
  /// time of the new positions): a pure function of the step index, so a restart reproduces it.
  timeline::Timeline timeline_;
  Vec3 gravity_{0, 0, 0};   ///< [m/s^2]
  double field_factor_ = 1; ///< the [magnetic] sources' timeline factor, set with gravity_
};

} // namespace px::dem
