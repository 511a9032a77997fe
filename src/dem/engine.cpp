#include "px/dem/engine.hpp"

#include "px/core/error.hpp"
#include "px/core/memory.hpp"
#include "px/dem/placement.hpp"
#include "px/dem/relaxation.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>

namespace px::dem {

using config::Integrator;

namespace {
/// Axis (0..2) along which centre x lies outside the column, or -1 (periodic axes never).
int outside_axis(const Vec3& x, const Vec3& L, const std::array<bool, 3>& periodic) {
  for (int k = 0; k < 3; ++k)
    if (!periodic[k] && (x[k] < 0 || x[k] > L[k])) return k;
  return -1;
}
const char* const kWallNames[6] = {"the wall x = 0",        "the wall x = Lx",
                                   "the wall y = 0",        "the wall y = Ly",
                                   "the bottom wall z = 0", "the top wall z = H"};
} // namespace

Engine::Engine(MPI_Comm comm, const config::Case& c, bool quiet)
    : comm_(comm), c_(c), derived_(config::derive(c)), log_(comm, quiet),
      models_(build_force_models(c)), predict_dashpot_(predicted_dashpot(c)),
      spatial_sort_(spatial_sort(c)) {
  MPI_Comm_rank(comm, &rank_);
  declare_integrator_fields(c, p_);
  for (const auto& m : models_) m->declare_fields(p_);
  fluid_ = models_.find<FluidForces>();
  check_output_fields(c, p_);
  active_wall_[0] = active_wall_[1] = !c.domain.periodic[0];
  active_wall_[2] = active_wall_[3] = !c.domain.periodic[1];
  active_wall_[4] = !c.domain.periodic[2];
  active_wall_[5] = c.domain.top_wall; // false when z is periodic
  timeline_ = timeline::Timeline(c);
}

Engine::~Engine() = default;

void Engine::add_model(std::unique_ptr<ForceModel> m) {
  if (dec_) throw std::logic_error("Engine::add_model: after set-up");
  m->declare_fields(p_);
  models_.add(std::move(m));
}

void Engine::make_layout() {
  // A pair model acts within r_i + r_j + reach; the lists are built with the skin on top, and
  // a ghost is needed within d_max + reach + skin of a block face (the Verlet rule rebuilds
  // before any particle moved more than skin / 2).
  reach_ = models_.reach();
  ghost_cutoff_ = bin_ = dem::ghost_cutoff(c_, models_);
  if (c_.ranges[0].empty()) {
    dec_ = std::make_unique<grid::Decomposition>(comm_, c_.domain, c_.ranks, ghost_cutoff_);
  } else { // the load balancer's ranges (run::run_case): the rank grid is theirs
    std::array<std::vector<PetscInt>, 3> r;
    std::array<int, 3> ranks{};
    for (int a = 0; a < 3; ++a)
      r[a].assign(c_.ranges[a].begin(), c_.ranges[a].end()), ranks[a] = int(r[a].size());
    dec_ = std::make_unique<grid::Decomposition>(comm_, c_.domain, ranks, ghost_cutoff_, &r);
  }
  ex_ = std::make_unique<parallel::ParticleExchange>(*dec_, ghost_cutoff_);
}

void Engine::setup() {
  make_layout();
  n_global_ = place_particles(c_, *dec_, p_);
  std::int64_t local = std::int64_t(p_.n_owned), sum = 0;
  MPI_Allreduce(&local, &sum, 1, MPI_INT64_T, MPI_SUM, comm_);
  if (sum != n_global_)
    throw std::logic_error("placement: owned particles do not add up to the global count");
  p_.compact(); // placement grew the arrays one particle at a time
  rebuild();
  counters_.rebuilds = 0; // count the rebuilds of the time loop only
  gravity_ = timeline_.gravity(time());
  field_factor_ = timeline_.value(timeline::Param::FieldFactor, time());
  compute_forces(true);
  if (p_.ab2()) // first Adams-Bashforth step reduces to forward Euler: history = current values
    for (std::size_t i = 0; i < p_.n_owned; ++i) {
      p_.a_prev[i] = p_.f[i] * p_.inv_mass[i], p_.v_prev[i] = p_.v[i];
      p_.alpha_prev[i] = p_.t[i] * p_.inv_inertia[i], p_.w_prev[i] = p_.w[i];
    }
  double flags[5] = {0, 0, 0, 0, 0};
  check_watchdogs(0.0, flags);
  log_.infof(
      "set-up: {} particles on {} ranks (rank grid {} x {} x {}), {} pairs in the list, "
      "contact time {:.4g} s ({:.1f} steps per contact); force models: {} (longest reach beyond "
      "contact {:.4g} m, ghost cutoff {:.4g} m)",
      n_global_, dec_->size(), dec_->procs()[0], dec_->procs()[1], dec_->procs()[2],
      [&] {
        std::int64_t np = std::int64_t(lists_.contacts.size()), s = 0;
        MPI_Allreduce(&np, &s, 1, MPI_INT64_T, MPI_SUM, comm_);
        return s;
      }(),
      derived_.t_contact, derived_.t_contact / c_.run.dt, models_.names(), reach_, ghost_cutoff_);
}

void Engine::collect_history() {
  // Touching contacts of the current lists, keyed by global ids (pairs: smaller id first, the
  // spring of that orientation, and which member was local when it was computed); both
  // tables are sorted in absorb_arrivals(). Migrating particles also get their contacts as rows
  // that travel (pair springs in the smaller-id-first orientation).
  const std::size_t no = p_.n_owned;
  const int me = dec_->rank();
  old_pairs_.clear(), old_walls_.clear();
  // exact sizes (and room for a few arrivals): this copy of the springs is the largest buffer
  // of a rebuild, alive while the new lists are built
  const std::size_t nc = lists_.contacts.sprung(), nw = lists_.walls.sprung();
  old_pairs_.reserve(nc + nc / 32 + 16), old_walls_.reserve(nw + nw / 32 + 16);
  hist_.offset.assign(no + 1, 0);
  auto migrant = [&](std::uint32_t a) { return a < no && dest_[a] != me; };
  for (int pass = 0; pass < 2; ++pass) { // 0: count rows, 1: fill them
    if (pass == 1) {
      for (std::size_t a = 0; a < no; ++a) hist_.offset[a + 1] += hist_.offset[a];
      hist_.partner.resize(std::size_t(hist_.offset[no]));
      hist_.shear.resize(std::size_t(hist_.offset[no]));
      perm_.assign(hist_.offset.begin(), hist_.offset.end() - 1); // fill cursors
    }
    auto row = [&](std::uint32_t a, std::int64_t partner, const Vec3& sh) {
      if (pass == 0)
        ++hist_.offset[a + 1];
      else
        hist_.partner[perm_[a]] = partner, hist_.shear[perm_[a]] = sh, ++perm_[a];
    };
    for (std::size_t k = 0; k < lists_.contacts.size(); ++k) {
      if (lists_.contacts.shear[k].squaredNorm() == 0) continue;
      const auto i = lists_.contacts.i[k], j = lists_.contacts.j[k];
      const OldPair e = OldPair::of(p_.id[i], p_.id[j], lists_.contacts.shear[k], i < no, j < no);
      if (pass == 0) old_pairs_.push_back(e);
      if (migrant(i)) row(i, p_.id[j], e.s);
      if (migrant(j)) row(j, p_.id[i], e.s);
    }
    for (std::size_t k = 0; k < lists_.walls.size(); ++k) {
      const Vec3& sh = lists_.walls.shear[k];
      if (sh.squaredNorm() == 0) continue;
      const auto i = lists_.walls.i[k];
      if (pass == 0) old_walls_.push_back({p_.id[i], int(lists_.walls.wall[k]), sh});
      if (migrant(i)) row(i, -(lists_.walls.wall[k] + 1), sh);
    }
  }
}

void Engine::absorb_arrivals(std::size_t first) {
  // Rows that arrived with migrated particles join the compact lists (a pair this rank already
  // had, e.g. with the arriving particle as a ghost, appears twice with the same value); then
  // both tables are sorted for restore_history()'s lookups.
  // at most this many rows arrive for either table: no doubling beyond collect_history's room
  const auto rows = std::size_t(hist_.offset[p_.n_owned] - hist_.offset[first]);
  old_pairs_.reserve(old_pairs_.size() + rows), old_walls_.reserve(old_walls_.size() + rows);
  for (std::size_t a = first; a < p_.n_owned; ++a)
    for (auto q = hist_.offset[a]; q < hist_.offset[a + 1]; ++q) {
      const std::int64_t other = hist_.partner[q];
      if (other < 0)
        old_walls_.push_back({p_.id[a], int(-other - 1), hist_.shear[q]});
      else if (p_.id[a] < other) // the arriving particle was the local member of this entry
        old_pairs_.push_back(OldPair::make(p_.id[a], other, hist_.shear[q], 1));
      else
        old_pairs_.push_back(OldPair::make(other, p_.id[a], hist_.shear[q], 2));
    }
  auto pl = [](const OldPair& x, const OldPair& y) { return x.a != y.a ? x.a < y.a : x.bs < y.bs; };
  std::sort(old_pairs_.begin(), old_pairs_.end(), pl);
  auto wl = [](const OldWall& x, const OldWall& y) {
    return x.id != y.id ? x.id < y.id : x.w < y.w;
  };
  std::sort(old_walls_.begin(), old_walls_.end(), wl);
}

void Engine::restore_history() {
  // Look the new pairs up in the compact old contacts (sorted by ids, then side). A pair takes
  // the spring its local member had: with periodic images on one rank the same id pair is
  // listed twice (a with b's image, b with a's image), each computed from its local member's
  // side, exactly as the two ranks of a split run compute it. (With images the pair list is
  // not monotone in ids - a particle and its image rank next to each other - so this is a
  // binary search, not a merge.)
  const std::size_t no = p_.n_owned;
  if (!old_pairs_.empty())
    for (std::size_t k = 0; k < lists_.contacts.size(); ++k) {
      const std::uint32_t i = lists_.contacts.i[k], j = lists_.contacts.j[k];
      const bool flip = p_.id[i] > p_.id[j]; // listed larger id first: the spring is -s
      const std::int64_t a = p_.id[flip ? j : i], b = p_.id[flip ? i : j];
      auto r =
          std::lower_bound(old_pairs_.begin(), old_pairs_.end(), std::make_pair(a, b),
                           [](const OldPair& x, const std::pair<std::int64_t, std::int64_t>& y) {
                             return x.a != y.first ? x.a < y.first : x.b() < y.second;
                           });
      const int side = (flip ? j : i) < no ? 1 : 2;
      for (; r != old_pairs_.end() && r->a == a && r->b() == b; ++r)
        if (r->side() == 0 || r->side() == side) {
          lists_.contacts.shear[k] = flip ? Vec3(-r->s) : r->s;
          break;
        }
    }
  if (!old_walls_.empty()) // sorted by (id, wall); the wall list is in slot order
    for (std::size_t k = 0; k < lists_.walls.size(); ++k) {
      const std::int64_t id = p_.id[lists_.walls.i[k]];
      const int w = lists_.walls.wall[k];
      auto q = std::lower_bound(old_walls_.begin(), old_walls_.end(), std::make_pair(id, w),
                                [](const OldWall& x, const std::pair<std::int64_t, int>& y) {
                                  return x.id != y.first ? x.id < y.first : x.w < y.second;
                                });
      if (q != old_walls_.end() && q->id == id && q->w == w) lists_.walls.shear[k] = q->s;
    }
}

void Engine::build_walls() {
  lists_.walls.clear();
  const Vec3& L = c_.domain.size;
  for (std::size_t a = 0; a < p_.n_owned; ++a) {
    const double reach = p_.radius[a] + c_.skin;
    for (int w = 0; w < 6; ++w) {
      if (!active_wall_[w]) continue;
      if (wall_gap(w, p_.x[a], L) < reach) {
        lists_.walls.i.push_back(std::uint32_t(a));
        lists_.walls.wall.push_back(std::uint8_t(w));
        lists_.walls.shear.push_back(Vec3::Zero());
        lists_.walls.sqrt_m.push_back(std::sqrt(p_.mass[a]));
      }
    }
  }
}

void Engine::rebuild() {
  evv_phi_drift_ = false; // the particles are reordered: the drift's phi-functions are stale
  {
    ScopedPhase s(timers_, Phase::Comm);
    ex_->assign_owners(p_, dest_);
    if (preloaded_history_) // restart on another layout: the history came by ids
      hist_.offset.assign(p_.n_owned + 1, 0), hist_.partner.clear(), hist_.shear.clear();
    else
      collect_history();
    preloaded_history_ = false;
    const std::size_t removed = c_.domain.remove_at_top ? remove_exits() : 0;
    const std::size_t before = p_.n_owned;
    const std::size_t sent = ex_->migrate(p_, hist_, dest_);
    counters_.migrations += std::int64_t(sent);
    absorb_arrivals(before - sent - removed); // kept particles first, arrivals after them
  }
  {
    ScopedPhase s(timers_, Phase::Neighbor);
    if (spatial_sort_) { // bins of the contact range: the order is the same whatever the models
      const double inv = 1.0 / (c_.largest_diameter() + c_.skin);
      for (std::size_t a = 0; a < p_.n_owned; ++a) p_.sort_key[a] = spatial_key(p_.x[a], inv);
    }
    grid_.canonical_order(p_, perm_);
    p_.permute_owned(perm_);
  }
  {
    ScopedPhase s(timers_, Phase::Comm);
    ex_->build_ghosts(p_);
  }
  ScopedPhase s(timers_, Phase::Neighbor);
  if (models_.needs_near()) { // the contact list is a subset of the longer-range list
    grid_.build(p_, bin_, reach_ + c_.skin, lists_.near);
    contact_subset(p_, lists_.near, c_.skin, lists_.contacts);
  } else {
    grid_.build(p_, bin_, c_.skin, lists_.contacts);
  }
  build_walls();
  restore_history();
  // the carried springs and the migrants' rows are needed during the rebuild only (about 110 B
  // per particle in a settled bed)
  release(old_pairs_), release(old_walls_);
  release(hist_.offset), release(hist_.partner), release(hist_.shear);
  for (std::size_t a = 0; a < p_.n_owned; ++a) p_.x0[a] = p_.x[a];
  ++counters_.rebuilds;
}

std::size_t Engine::remove_exits() {
  // A removed particle takes its velocity and, in a coupled run, its drag impulse of the
  // current fluid step (fl_j) with it: it is outside the fluid domain from now on.
  const double top = c_.domain.size[2];
  double loc[2] = {0, 0}, glob[2];
  for (std::size_t i = 0; i < p_.n_owned; ++i)
    if (p_.x[i][2] > top) dest_[i] = -1, loc[0] += 1, loc[1] += p_.mass[i];
  MPI_Allreduce(loc, glob, 2, MPI_DOUBLE, MPI_SUM, comm_);
  exited_ += std::int64_t(glob[0]);
  exited_mass_ += glob[1];
  n_global_ -= std::int64_t(glob[0]);
  return std::size_t(loc[0]);
}

void Engine::pre_force(double& disp2, double flags[5]) {
  ScopedPhase s(timers_, Phase::Integrate);
  const double dt = c_.run.dt, h = 0.5 * dt;
  const std::size_t n = p_.n_owned;
  auto& P = p_;
  // Watchdogs on the new positions, fused with the update: displacement since the last
  // rebuild (Verlet-list rule), non-finite state, centre outside a non-periodic side.
  const Vec3 L = c_.domain.size;
  double d2max = 0, bad = 0, v2max = 0;
  int out = 0, exits = 0;
  const bool remove_top = c_.domain.remove_at_top;
  auto watch = [&](std::size_t i) {
    const Vec3& x = P.x[i];
    d2max = std::max(d2max, (x - P.x0[i]).squaredNorm());
    v2max = std::max(v2max, P.v[i].squaredNorm());
    bad += x.sum() + P.v[i].sum() + P.w[i].sum(); // NaN/Inf propagate into the sum
    const int ax = outside_axis(x, L, c_.domain.periodic);
    if (remove_top && ax == 2 && x[2] > L[2])
      exits = 1; // through the open top: removed at the rebuild this forces
    else
      out |= ax >= 0;
  };
  const bool predict = predict_dashpot_; // the predicted dashpot's half kicks (dem/contact.hpp)
  if (coupled()) { // exponential velocity Verlet (dem/relaxation.hpp), drag exact over dt
    evv_h_.resize(n), evv_phi_.resize(n);
    for (std::size_t i = 0; i < n; ++i) evv_h_[i] = P.fl_k[i] * dt;
    phi_functions(evv_h_.data(), n, evv_phi_.data());
    evv_phi_drift_ = true;
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3 a0 = P.inv_mass[i] * P.f[i];
      const Drift d = evv_drift(P.v[i], a0, {P.fl_k[i], P.fl_ku[i]}, dt, evv_phi_[i]);
      P.fl_v0[i] = P.v[i], P.fl_a0[i] = a0;
      P.x[i] += d.dx;
      // contacts see the mean of v^n and the predicted v^{n+1}: velocity Verlet's half-step
      // velocity v^n + a^n dt/2 when there is no drag; the drag law sees v_pred (vslip_)
      const Vec3 vh = 0.5 * (P.v[i] + d.v_pred);
      if (predict) P.dv_pred[i] = d.v_pred - vh; // v_pred = vh + dv, v^n = vh - dv
      P.v[i] = vh;
      P.w[i] += (h * P.inv_inertia[i]) * P.t[i];
      watch(i);
    }
    disp2 = d2max;
    flags[0] = std::isfinite(bad) ? 0.0 : 1.0;
    flags[1] = out > 0 ? 1.0 : 0.0;
    flags[2] = exits;
    flags[4] = v2max;
    if (n == 0) ++counters_.empty_rank_steps;
    return;
  }
  switch (c_.run.integrator) {
  case Integrator::VelocityVerlet: // kick-drift; the second kick is in post_force()
    if (predict)
      for (std::size_t i = 0; i < n; ++i) {
        const Vec3 dv = (h * P.inv_mass[i]) * P.f[i];
        P.dv_pred[i] = dv;
        P.v[i] += dv;
        P.w[i] += (h * P.inv_inertia[i]) * P.t[i];
        P.x[i] += dt * P.v[i];
        watch(i);
      }
    else
      for (std::size_t i = 0; i < n; ++i) {
        P.v[i] += (h * P.inv_mass[i]) * P.f[i];
        P.w[i] += (h * P.inv_inertia[i]) * P.t[i];
        P.x[i] += dt * P.v[i];
        watch(i);
      }
    break;
  case Integrator::EulerThesis: // x^{n+1} = x^n + v^n dt, v^{n+1} = v^n + a^n dt (§9.3)
    for (std::size_t i = 0; i < n; ++i) {
      P.x[i] += dt * P.v[i];
      P.v[i] += (dt * P.inv_mass[i]) * P.f[i];
      P.w[i] += (dt * P.inv_inertia[i]) * P.t[i];
      watch(i);
    }
    break;
  case Integrator::EulerSymplectic: // v first, then x with the new v
    for (std::size_t i = 0; i < n; ++i) {
      P.v[i] += (dt * P.inv_mass[i]) * P.f[i];
      P.w[i] += (dt * P.inv_inertia[i]) * P.t[i];
      P.x[i] += dt * P.v[i];
      watch(i);
    }
    break;
  case Integrator::AdamsBashforth2: // v += dt/2 (3 a^n - a^{n-1}), x += dt/2 (3 v^n - v^{n-1})
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3 a = P.f[i] * P.inv_mass[i], al = P.t[i] * P.inv_inertia[i];
      P.x[i] += h * (3.0 * P.v[i] - P.v_prev[i]);
      P.v_prev[i] = P.v[i];
      P.v[i] += h * (3.0 * a - P.a_prev[i]);
      P.a_prev[i] = a;
      P.w_prev[i] = P.w[i];
      P.w[i] += h * (3.0 * al - P.alpha_prev[i]);
      P.alpha_prev[i] = al;
      watch(i);
    }
    break;
  }
  disp2 = d2max;
  flags[0] = std::isfinite(bad) ? 0.0 : 1.0;
  flags[1] = out > 0 ? 1.0 : 0.0;
  flags[2] = exits;
  flags[4] = v2max;
  if (n == 0) ++counters_.empty_rank_steps;
}

void Engine::post_force() {
  if (c_.run.integrator != Integrator::VelocityVerlet) return;
  ScopedPhase s(timers_, Phase::Integrate);
  const double dt = c_.run.dt, h = 0.5 * dt;
  if (coupled()) {
    auto& P = p_;
    const double* k1 = fluid_->k1();
    const Vec3* ku1 = fluid_->ku1();
    const std::size_t n = P.n_owned;
    // force_update = "fluid-step" keeps k over the step (k1 is fl_k itself): the kick's
    // kb = (k + k) / 2 = k exactly, so its phi-functions are the drift's, unless a rebuild
    // reordered the particles in between
    if (!(k1 == P.fl_k.data() && evv_phi_drift_)) {
      evv_h_.resize(n), evv_phi_.resize(n);
      for (std::size_t i = 0; i < n; ++i) evv_h_[i] = evv_kick_rate(P.fl_k[i], k1[i]) * dt;
      phi_functions(evv_h_.data(), n, evv_phi_.data());
    }
    evv_phi_drift_ = false;
    for (std::size_t i = 0; i < n; ++i) {
      const Kick kk = evv_kick(P.fl_v0[i], P.fl_a0[i], P.inv_mass[i] * P.f[i],
                               {P.fl_k[i], P.fl_ku[i]}, {k1[i], ku1[i]}, dt, evv_phi_[i]);
      P.v[i] = kk.v;
      P.fl_j[i] += P.mass[i] * kk.dv_drag;
      P.fl_k[i] = k1[i], P.fl_ku[i] = ku1[i];
      P.w[i] += (h * P.inv_inertia[i]) * P.t[i];
    }
    return;
  }
  for (std::size_t i = 0; i < p_.n_owned; ++i) {
    p_.v[i] += (h * p_.inv_mass[i]) * p_.f[i];
    p_.w[i] += (h * p_.inv_inertia[i]) * p_.t[i];
  }
}

void Engine::compute_forces(bool initial) {
  // one call per model (its own loop over the arrays); gravity first, assigning f and t
  overlap_.max = 0;
  ForceContext ctx{p_,       lists_,  c_.run.dt, gravity_,      counters_,
                   overlap_, initial, sep_band_, field_factor_, ex_.get()};
  ctx.step = initial ? step_ : step_ + 1;
  for (auto& m : models_) {
    ScopedPhase s(timers_, m->phase());
    m->compute(ctx);
  }
}

void Engine::attach_fluid(FluidForcing* forcing, bool evaluate_now) {
  if (!fluid_ || !p_.fluid())
    throw std::logic_error("Engine::attach_fluid: the case is not coupled (no fluid model)");
  fluid_->attach(forcing, p_.n_owned);
  if (evaluate_now) refresh_fluid();
}

void Engine::refresh_fluid() {
  if (!coupled()) return;
  ScopedPhase s(timers_, Phase::Coupling);
  fluid_->refresh(p_);
}

void Engine::resample_kept_fluid_force() {
  if (!coupled()) return;
  ScopedPhase s(timers_, Phase::Coupling);
  fluid_->resample_kept_force(p_);
}

void Engine::check_watchdogs(double disp2, double flags[5]) {
  // One reduction per step: [max displacement^2 since rebuild, NaN, outside, max overlap, an
  // exit through the open top, max speed^2]. Returns the global displacement in flags[3], exits
  // in flags[2], the speed in flags[4].
  double loc[6] = {disp2, flags[0], flags[1], overlap_.max, flags[2], flags[4]}, glob[6];
  {
    ScopedPhase s(timers_, Phase::Comm);
    MPI_Allreduce(loc, glob, 6, MPI_DOUBLE, MPI_MAX, comm_);
  }
  if (glob[1] > 0) fail(1);
  if (glob[2] > 0) fail(2);
  if (glob[3] > c_.watchdog.max_overlap) fail(3);
  flags[2] = glob[4];
  flags[3] = glob[0];
  flags[4] = glob[5];
}

void Engine::step() {
  // the forces of this step act at the new time (step_ + 1) dt; one timeline call per step
  gravity_ = timeline_.gravity(double(step_ + 1) * c_.run.dt);
  field_factor_ = timeline_.value(timeline::Param::FieldFactor, double(step_ + 1) * c_.run.dt);
  double disp2 = 0, flags[5] = {0, 0, 0, 0, 0};
  pre_force(disp2, flags);
  check_watchdogs(disp2, flags);
  // a pair apart now that touched at the step's start is closer than r_i + r_j + dt |v_i - v_j|
  sep_band_ = 2 * c_.run.dt * std::sqrt(flags[4]);
  const double half_skin = 0.5 * c_.skin;
  if (flags[3] > half_skin * half_skin || flags[2] > 0)
    rebuild();
  else {
    ScopedPhase s(timers_, Phase::Comm);
    ex_->forward(p_);
  }
  compute_forces();
  post_force();
  ++step_;
}

void Engine::fail(int code) {
  // Gather one candidate per rank (small, only on failure) and name the lowest id.
  struct Rec {
    double found, id, partner, x, y, z, vx, vy, vz, value;
    double kn, ms, dmin; ///< overlap: the contact's stiffness (Hertz: E*), m*, smaller diameter
    double rstar;        ///< Hertz: the contact's R*
  } mine{};
  auto set = [&](std::size_t i, double partner, double value) {
    mine = {1,          double(p_.id[i]), partner, p_.x[i][0], p_.x[i][1], p_.x[i][2], p_.v[i][0],
            p_.v[i][1], p_.v[i][2],       value,   0,          0,          0,          0};
    if (code != 3) return;
    const int nt = c_.ntypes();
    auto stiffness = [&](const config::ContactLaw& l) {
      return c_.contact.kind == config::ContactKind::Linear ? l.kn : l.e_star;
    };
    mine.kn = stiffness(c_.contact.wall[p_.type[i]]), mine.ms = p_.mass[i];
    mine.dmin = 2 * p_.radius[i], mine.rstar = p_.radius[i];
    for (std::size_t j = 0; j < p_.size() && partner >= 0; ++j) // the partner: owned or ghost
      if (double(p_.id[j]) == partner) {
        mine.kn = stiffness(c_.contact.of(p_.type[i], p_.type[j], nt));
        mine.ms = p_.mass[i] * p_.mass[j] / (p_.mass[i] + p_.mass[j]);
        mine.dmin = 2 * std::min(p_.radius[i], p_.radius[j]);
        mine.rstar = p_.radius[i] * p_.radius[j] / (p_.radius[i] + p_.radius[j]);
        break;
      }
  };
  const Vec3& L = c_.domain.size;
  for (std::size_t i = 0; i < p_.n_owned && !mine.found; ++i) {
    const Vec3& x = p_.x[i];
    if (code == 1 && !std::isfinite(x.sum() + p_.v[i].sum() + p_.w[i].sum())) set(i, -1, 0);
    if (code == 2)
      if (const int k = outside_axis(x, L, c_.domain.periodic); k >= 0) set(i, k, 0);
    if (code == 3 && p_.id[i] == overlap_.id && overlap_.max > c_.watchdog.max_overlap)
      set(i, double(overlap_.partner), overlap_.max);
  }
  int size = 1;
  MPI_Comm_size(comm_, &size);
  std::vector<Rec> all(size);
  MPI_Allgather(&mine, sizeof(Rec), MPI_BYTE, all.data(), sizeof(Rec), MPI_BYTE, comm_);
  Rec r{};
  for (const auto& a : all)
    if (a.found && (!r.found || (code == 3 ? a.value > r.value : a.id < r.id))) r = a;
  const double tc = derived_.t_contact, dt = c_.run.dt;
  const std::string when = fmt::format("at step {} (t = {:.6g} s)", step_ + 1, time() + dt);
  const std::string dtinfo = fmt::format(
      "contact time t_c = {:.4g} s ({}), dt = {:.4g} s = t_c/{:.1f}; a safe dt is <= t_c/10 = "
      "{:.4g} s, 20-50 steps per contact recommended",
      tc, derived_.t_contact_setter, dt, tc / dt, tc / 10);
  std::string msg;
  if (code == 1)
    msg = fmt::format("numerical blow-up {}: particle {} has a non-finite position or velocity. "
                      "Likely cause: dt too large for the contact stiffness or an unstable "
                      "integrator ({}); {}",
                      when, std::int64_t(r.id), config::name(c_.run.integrator), dtinfo);
  else if (code == 2)
    msg = fmt::format("particle {} left the column {} at ({:.6g}, {:.6g}, {:.6g}) m with velocity "
                      "({:.4g}, {:.4g}, {:.4g}) m/s (axis {}). Likely cause: {}; {}",
                      std::int64_t(r.id), when, r.x, r.y, r.z, r.vx, r.vy, r.vz,
                      "xyz"[int(r.partner)],
                      int(r.partner) == 2 && !c_.domain.top_wall
                          ? "the top is open (domain.top_wall = false) and it was thrown upwards "
                            "(domain.top_exit = \"remove\" removes and counts such particles)"
                          : "it passed through a wall because dt is too large for the wall "
                            "stiffness, or it started outside",
                      dtinfo);
  else {
    // The spring alone sets the overlap of an impact: delta_max ~ v sqrt(m*/kn) (undamped; the
    // dashpot lowers it). So this overlap needs an impact at >= delta sqrt(kn/m*), whatever dt;
    // dt is the cause only when it breaks the steps-per-contact rule.
    const double delta = r.value * r.dmin, ratio = r.value / c_.watchdog.max_overlap;
    std::string spring;
    if (c_.contact.kind == config::ContactKind::Linear)
      spring = fmt::format(
          "with kn = {:.4g} N/m and m* = {:.4g} kg this overlap ({:.4g} m) needs an impact at "
          ">= {:.3g} m/s (overlap ~ v sqrt(m*/kn)); at that speed watchdog.max_overlap needs "
          "kn >= {:.3g} N/m, or lower impact speeds",
          r.kn, r.ms, delta, delta * std::sqrt(r.kn / r.ms), r.kn * ratio * ratio);
    else // undamped Hertz: overlap = (15 m* v^2 / (16 E* sqrt R*))^{2/5}
      spring = fmt::format(
          "with E* = {:.4g} Pa, R* = {:.4g} m and m* = {:.4g} kg this overlap ({:.4g} m) needs an "
          "impact at >= {:.3g} m/s (Hertz: overlap = (15 m* v^2 / (16 E* sqrt R*))^(2/5)); at "
          "that speed watchdog.max_overlap needs E* >= {:.3g} Pa (a stiffer youngs_modulus), or "
          "lower impact speeds",
          r.kn, r.rstar, r.ms, delta,
          std::sqrt(16 * r.kn * std::sqrt(r.rstar) * std::pow(delta, 2.5) / (15 * r.ms)),
          r.kn * std::pow(ratio, 2.5));
    const bool dt_ok = tc / dt >= derived_.min_steps_per_contact;
    msg = fmt::format(
        "overlap of {:.3g} % of a diameter {} between particle {} and {} at ({:.6g}, {:.6g}, "
        "{:.6g}) m exceeds watchdog.max_overlap = {} %. {}; {}",
        100 * r.value, when, std::int64_t(r.id),
        r.partner < 0 ? std::string(kWallNames[-int(r.partner) - 1])
                      : fmt::format("{}", std::int64_t(r.partner)),
        r.x, r.y, r.z, 100 * c_.watchdog.max_overlap,
        dt_ok ? fmt::format("Cause: the spring is too soft for the impact, not dt ({:.1f} steps "
                            "per contact is within the rule): {}",
                            tc / dt, spring)
              : fmt::format("Likely cause: dt too large for the stiffness ({:.1f} steps per "
                            "contact, the rule asks >= {}); if not, the spring: {}",
                            tc / dt, derived_.min_steps_per_contact, spring),
        dtinfo);
  }
  throw RuntimeFailure(msg);
}

Stats Engine::stats() const {
  double loc[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}; // ke_t, ke_r, contacts, walls, p[3], n, potential
  double mx[4] = {0, -1e300, -1e300, 0};       // overlap ratio, top, top centre, wall overlap
  const std::size_t no = p_.n_owned;
  for (std::size_t i = 0; i < no; ++i) {
    loc[0] += 0.5 * p_.mass[i] * p_.v[i].squaredNorm();
    loc[1] += 0.5 / p_.inv_inertia[i] * p_.w[i].squaredNorm();
    for (int k = 0; k < 3; ++k) loc[4 + k] += p_.mass[i] * p_.v[i][k];
    mx[1] = std::max(mx[1], p_.x[i][2] + p_.radius[i]);
    mx[2] = std::max(mx[2], p_.x[i][2]);
  }
  loc[7] = double(no);
  Tally t;
  for (const auto& m : models_) m->tally(p_, lists_, t);
  loc[2] = t.contacts, loc[3] = t.wall_contacts, loc[8] = t.potential, mx[0] = t.max_overlap;
  mx[3] = t.max_wall_overlap;
  double glob[9], gmx[4];
  MPI_Allreduce(loc, glob, 9, MPI_DOUBLE, MPI_SUM, comm_);
  MPI_Allreduce(mx, gmx, 4, MPI_DOUBLE, MPI_MAX, comm_);
  Stats s;
  s.ke_trans = glob[0], s.ke_rot = glob[1], s.contacts = glob[2], s.wall_contacts = glob[3];
  s.momentum[0] = glob[4], s.momentum[1] = glob[5], s.momentum[2] = glob[6];
  s.n = std::int64_t(glob[7]);
  s.potential = glob[8];
  s.max_overlap = gmx[0], s.top = gmx[1], s.top_centre = gmx[2], s.max_wall_overlap = gmx[3];
  return s;
}

Counters Engine::counters() const {
  std::int64_t loc[6] = {counters_.rebuilds,         counters_.migrations,
                         counters_.cross_contacts,   counters_.cross_sliding,
                         counters_.empty_rank_steps, counters_.sliding};
  std::int64_t glob[6];
  MPI_Allreduce(loc, glob, 6, MPI_INT64_T, MPI_SUM, comm_);
  int size = 1;
  MPI_Comm_size(comm_, &size);
  Counters c;
  c.rebuilds = glob[0] / size; // every rank rebuilds together
  c.migrations = glob[1], c.cross_contacts = glob[2], c.cross_sliding = glob[3];
  c.empty_rank_steps = glob[4];
  c.sliding = glob[5];
  return c;
}

} // namespace px::dem
