#pragma once
/// \file The force-model list: every force on the particles (gravity, contacts, walls, the
/// fluid, and the optional physics of later modules) is one ForceModel. The list is built once at
/// set-up from the case (build_force_models); a model the case does not enable is never
/// constructed, declares no field and costs nothing. Each model declares the per-particle fields
/// it needs (dem/particles.hpp) and its interaction reach; the engine derives from the longest
/// reach the ghost cutoff, the bin edge and the pair lists (ForceModels::reach). The engine calls
/// each model once per force evaluation (one virtual call per model and step, never per
/// particle); the model runs its own tight loop over the arrays.
///
/// The engine owns the lists and their contact history (they are rebuilt, migrated and
/// checkpointed with the particles); the models own their laws and loops.
#include "px/config/case.hpp"
#include "px/core/timers.hpp"
#include "px/core/vec.hpp"
#include "px/dem/neighbor.hpp"
#include "px/dem/particles.hpp"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace px::parallel {
class ParticleExchange;
} // namespace px::parallel

namespace px::dem {

/// Counters that show the parallel paths were exercised (summed over ranks by
/// Engine::counters()).
struct Counters {
  std::int64_t rebuilds = 0;         ///< neighbour-list rebuilds after set-up
  std::int64_t migrations = 0;       ///< particles sent to another rank
  std::int64_t cross_contacts = 0;   ///< contact-steps between an owned particle and a ghost
  std::int64_t cross_sliding = 0;    ///< of those, at the Coulomb limit
  std::int64_t empty_rank_steps = 0; ///< steps a rank owned no particle
  std::int64_t sliding = 0;          ///< pair contact-steps at the Coulomb limit (a cross-rank
                                     ///< pair counts on both ranks)
};

/// The largest overlap of one force evaluation (delta / smaller diameter) and who had it; the
/// contact models raise it, the engine's watchdog reads it.
struct OverlapWatch {
  double max = 0;
  std::int64_t id = -1;      ///< particle id
  std::int64_t partner = -1; ///< partner id, or -(w + 1) for wall w
};

/// The interaction lists of the current neighbour build, over owned + ghost particles.
/// `contacts`: pairs within r_i + r_j + skin, with their tangential springs. `near`: pairs
/// within r_i + r_j + reach + skin for the models with a reach beyond contact; empty when no
/// such model is enabled (then the contact list is the only one). The contact list is the
/// subset of `near` within r_i + r_j + skin, in the same canonical order.
struct Interactions {
  PairList contacts;
  PairIndex near;
  WallList walls;
};

/// Local sums of the state for Engine::stats() (one rank's share; the engine reduces them).
struct Tally {
  double contacts = 0;         ///< particle-particle contacts (a cross-rank pair counts 1/2)
  double wall_contacts = 0;    ///< particle-wall contacts
  double potential = 0;        ///< elastic energy [J]
  double max_overlap = 0;      ///< largest delta / smaller diameter of the pairs [-]
  double max_wall_overlap = 0; ///< largest delta / diameter against a wall [-]
};

/// What a model's compute() works on. Forces and torques go into p.f and p.t (owned and ghost
/// slots; a ghost's share is discarded unless a model sums it back).
struct ForceContext {
  ParticleStore& p;
  Interactions& lists;
  double dt;          ///< [s]
  Vec3 gravity;       ///< of this evaluation's time (timeline) [m/s^2]
  Counters& counters; ///< this rank's
  OverlapWatch& overlap;
  /// The set-up evaluation at t = 0: velocities are v^0 itself (no half step, no previous step
  /// a contact could have begun in), so the contacts use the plain dashpot on them.
  bool initial = false;
  /// 2 dt max |v| over all particles: a pair apart now that touched at the step's start is
  /// closer than r_i + r_j + sep_band (the predicted dashpot's separation test) [m].
  double sep_band = 0;
  /// The timeline's factor on every [magnetic] source's field at this evaluation's time [-].
  double field_factor = 1;
  /// The ghost exchange, for a model whose per-particle state changes within an evaluation
  /// (forward_field(p, name) refreshes one field of the ghosts; collective).
  parallel::ParticleExchange* exchange = nullptr;
  /// The time level of this evaluation's forces (t = step dt): the step the engine is taking
  /// plus one, or the current step at set-up (a model held over several steps keys on it).
  std::int64_t step = 0;
};

class ForceModel {
public:
  virtual ~ForceModel() = default;
  /// Short name for the set-up log and the checkpoint's list of models.
  virtual const char* name() const = 0;
  /// The phase its time is booked to.
  virtual Phase phase() const = 0;
  /// Pair models: the model acts on pairs with |x_i - x_j| < r_i + r_j + reach() [m]
  /// (0: contact range). One-body models (gravity, walls, fluid): a negative value.
  virtual double reach() const { return -1; }
  /// Declare the per-particle fields the model needs (called once, before set-up).
  virtual void declare_fields(ParticleStore&) const {}
  /// Add the model's forces and torques for the current state. The first model of the list
  /// (gravity) assigns f and t instead of adding to them.
  virtual void compute(ForceContext& ctx) = 0;
  /// Add this rank's share of the model's contacts and energy.
  virtual void tally(const ParticleStore&, const Interactions&, Tally&) const {}
};

/// The enabled models, in the order their forces are added (the order of summation, which
/// results depend on to the last bit).
class ForceModels {
public:
  void add(std::unique_ptr<ForceModel> m) { models_.push_back(std::move(m)); }
  /// Longest pair reach of the enabled models beyond contact [m] (0 with contacts only, or
  /// without pair models).
  double reach() const;
  /// Whether a model needs the longer-range pair list (`Interactions::near`).
  bool needs_near() const { return reach() > 0; }
  /// "gravity, contacts, walls" (checkpoint attribute and log).
  std::string names() const;
  std::size_t size() const { return models_.size(); }
  ForceModel& operator[](std::size_t k) { return *models_[k]; }
  const ForceModel& operator[](std::size_t k) const { return *models_[k]; }
  auto begin() { return models_.begin(); }
  auto end() { return models_.end(); }
  auto begin() const { return models_.begin(); }
  auto end() const { return models_.end(); }
  /// The first model of a given class, or nullptr.
  template <class M> M* find() {
    return const_cast<M*>(static_cast<const ForceModels*>(this)->find<M>());
  }
  template <class M> const M* find() const {
    for (const auto& m : models_)
      if (const auto* x = dynamic_cast<const M*>(m.get())) return x;
    return nullptr;
  }

private:
  std::vector<std::unique_ptr<ForceModel>> models_;
};

/// The models this case enables, in summation order: gravity, pair contacts (when the case has
/// particles), walls, and the fluid forces in a coupled case.
ForceModels build_force_models(const config::Case& c);

/// The ghost cutoff of a case with these models: d_max + longest reach + skin [m]; the bin edge
/// of the neighbour grid is the same length.
double ghost_cutoff(const config::Case& c, const ForceModels& m);
/// ... with the models the case enables (what its engine uses unless a model is added).
double ghost_cutoff(const config::Case& c);

} // namespace px::dem
