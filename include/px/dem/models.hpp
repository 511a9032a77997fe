#pragma once
/// \file The force models of the particle core (dem/force_model.hpp): gravity, pair contacts,
/// wall contacts and the fluid's forces of a coupled run. Optional physics (magnetics, minor
/// forces) adds its models next to these.
#include "px/config/case.hpp"
#include "px/dem/contact.hpp"
#include "px/dem/force_model.hpp"

#include <vector>

namespace px::dem {

/// Whether the contacts of this case use the predicted dashpot (contact.dashpot_velocity =
/// "predicted" under velocity Verlet; dem/contact.hpp predicted_normal()).
inline bool predicted_dashpot(const config::Case& c) {
  return c.ntypes() > 0 && c.contact.predicted_dashpot &&
         c.run.integrator == config::Integrator::VelocityVerlet;
}

/// Body force m g on every particle, owned and ghost (g from the timeline). First in the list:
/// it assigns f = m g and t = 0.
class Gravity final : public ForceModel {
public:
  const char* name() const override { return "gravity"; }
  Phase phase() const override { return Phase::Integrate; }
  void compute(ForceContext& ctx) override;
};

/// What the pair and wall contacts share: the law tables and the switches of the kernels
/// (law, clipping, predicted dashpot, rolling resistance), resolved once per evaluation into a
/// template instance.
class ContactModel : public ForceModel {
public:
  explicit ContactModel(const config::Case& c)
      : laws_(c.contact, c.ntypes()), kind_(c.contact.kind), clip_(c.contact.clip_attractive),
        predict_(predicted_dashpot(c)), roll_(c.contact.rolling) {}

protected:
  /// Calls run.template operator()<kLaw, kClip, kPredict, kRoll>() for this evaluation's
  /// switches (the set-up evaluation at t = 0 never predicts).
  template <class Run> void dispatch(const ForceContext& ctx, Run&& run) const {
    using K = config::ContactKind;
    const bool predict = predict_ && !ctx.initial;
    auto roll = [&]<K kLaw, bool kClip, bool kPredict>() {
      roll_ ? run.template operator()<kLaw, kClip, kPredict, true>()
            : run.template operator()<kLaw, kClip, kPredict, false>();
    };
    auto pred = [&]<K kLaw, bool kClip>() {
      predict ? roll.template operator()<kLaw, kClip, true>()
              : roll.template operator()<kLaw, kClip, false>();
    };
    auto clip = [&]<K kLaw>() {
      clip_ ? pred.template operator()<kLaw, true>() : pred.template operator()<kLaw, false>();
    };
    kind_ == K::Linear ? clip.template operator()<K::Linear>()
                       : clip.template operator()<K::HertzMindlin>();
  }
  /// Elastic energy of one contact (the tallies' potential energy) [J].
  double spring_energy(const LawCoeffs& L, double delta, double rstar, const Vec3& s) const;
  LawTable laws_;
  config::ContactKind kind_;
  bool clip_, predict_, roll_;
};

/// Linear spring-dashpot or Hertz-Mindlin contacts with Coulomb-capped tangential springs
/// between particles (dem/contact.hpp) over the contact list.
class PairContacts final : public ContactModel {
public:
  explicit PairContacts(const config::Case& c) : ContactModel(c), ntypes_(c.ntypes()) {}
  const char* name() const override { return "contacts"; }
  Phase phase() const override { return Phase::Contacts; }
  double reach() const override { return 0; }
  void compute(ForceContext& ctx) override;
  void tally(const ParticleStore& p, const Interactions& l, Tally& t) const override;

private:
  template <config::ContactKind kLaw, bool kClip, bool kPredict, bool kRoll>
  void run(ForceContext& ctx);
  /// The linear law without rolling resistance, in vector lanes (dem/contact_lanes.hpp);
  /// kMixed: more than one particle type (the law per pair); kFilter: the pairs without a
  /// force this step are dropped before the lanes (the results are the same either way).
  template <bool kClip, bool kPredict, bool kMixed, bool kFilter> void run_lanes(ForceContext& ctx);
  int ntypes_;
  /// share of the listed pairs that reached the lanes' force path in the last evaluation
  /// (touching or a rare case); below 1/2 the next one filters
  double touching_ = 1.0;
};

/// The same law against the planes of the box that are walls (not periodic), over the wall
/// list.
class WallContacts final : public ContactModel {
public:
  explicit WallContacts(const config::Case& c) : ContactModel(c), box_(c.domain.size) {}
  const char* name() const override { return "walls"; }
  Phase phase() const override { return Phase::Walls; }
  void compute(ForceContext& ctx) override;
  void tally(const ParticleStore& p, const Interactions& l, Tally& t) const override;

private:
  template <config::ContactKind kLaw, bool kClip, bool kPredict, bool kRoll>
  void run(ForceContext& ctx);
  Vec3 box_;
};

/// The fluid's forces on the particles of a coupled run (coupling::ParticleCoupling implements
/// it). One virtual call per force evaluation, never per particle.
class FluidForcing {
public:
  virtual ~FluidForcing() = default;
  /// For the owned particles [0, p.n_owned) at their current positions: the non-drag fluid
  /// force fp [N] (model A: -V grad P) and the drag state k = beta/m [1/s], ku = k u [m/s^2]
  /// with beta from the slip u - v_slip[i] (u: fluid velocity at the particle).
  virtual void evaluate(const ParticleStore& p, const Vec3* v_slip, double* k, Vec3* ku,
                        Vec3* fp) = 0;
};

/// The fluid's forces in a coupled run: the non-drag force (pressure gradient) is added to f;
/// the drag is not a force in f but a relaxation state (k, k u) that the exponential velocity
/// Verlet integrates exactly over the step (dem/relaxation.hpp). Declares the drag-state
/// fields. Does nothing until a forcing is attached (the fluid is built after the particles).
class FluidForces final : public ForceModel {
public:
  const char* name() const override { return "fluid"; }
  Phase phase() const override { return Phase::Coupling; }
  /// `per_fluid_step` (coupling.force_update = "fluid-step"): compute() keeps the state that
  /// refresh() sampled after the last fluid step (k, k u in fl_k, fl_ku; -V grad P in fl_fp).
  explicit FluidForces(bool per_fluid_step = false) : per_fluid_step_(per_fluid_step) {}
  void declare_fields(ParticleStore& p) const override {
    declare_drag_state(p);
    if (per_fluid_step_) declare_kept_fluid_force(p);
  }
  /// After the drift (pre_force): v holds (v^n + v_pred)/2 and fl_v0 holds v^n; the new drag
  /// state goes to k1()/ku1() (the kick needs both the old and the new one).
  void compute(ForceContext& ctx) override;
  /// Attach the forcing; f then holds no fluid force yet.
  void attach(FluidForcing* f, std::size_t n_owned);
  bool attached() const { return forcing_ != nullptr; }
  /// After the fluid changed at fixed positions: the drag state in place (fl_k, fl_ku) with v
  /// as the slip velocity, and the last non-drag force in f replaced by the new one.
  void refresh(ParticleStore& p);
  /// Per fluid step only, after a restart from a file without fl_fp: sample it at the current
  /// state (f, fl_k and fl_ku as read back are kept).
  void resample_kept_force(ParticleStore& p);
  const double* k1() const { return k1p_; }
  const Vec3* ku1() const { return ku1p_; }

private:
  FluidForcing* forcing_ = nullptr;
  bool per_fluid_step_;
  const double* k1p_ = nullptr; ///< the new drag state of the last compute()
  const Vec3* ku1p_ = nullptr;
  /// per owned particle, in storage order, valid from one evaluation to the next (never
  /// migrated): the new drag state, the slip velocity, the last non-drag fluid force (with
  /// per_fluid_step_ the particles' fl_k, fl_ku and fl_fp serve instead)
  std::vector<double> k1_;
  std::vector<Vec3> ku1_, vslip_, fp_;
};

} // namespace px::dem
