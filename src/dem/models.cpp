#include "px/dem/models.hpp"

#include "px/dem/contact_lanes.hpp"
#include "px/dem/magnetic.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <stdexcept>

namespace px::dem {

double ForceModels::reach() const {
  double r = 0;
  for (const auto& m : models_) r = std::max(r, m->reach());
  return r;
}

std::string ForceModels::names() const {
  std::string s;
  for (const auto& m : models_) s += (s.empty() ? "" : ", ") + std::string(m->name());
  return s;
}

ForceModels build_force_models(const config::Case& c) {
  ForceModels m;
  m.add(std::make_unique<Gravity>());
  if (c.ntypes() > 0) m.add(std::make_unique<PairContacts>(c));
  // the walls: every box has a bottom but a fully periodic one (which pays nothing for walls)
  if (!c.domain.periodic[2]) m.add(std::make_unique<WallContacts>(c));
  if (c.coupling.enabled) m.add(std::make_unique<FluidForces>(c.coupling.forces_per_fluid_step));
  // magnetics last: a case without [magnetic] keeps its summation order
  if (c.magnetic.enabled && (c.magnetic.has_force() || c.magnetic.dipoles)) {
    const auto field = make_field(c); // one field (and coil cache) for both models
    if (c.magnetic.has_force()) m.add(std::make_unique<Magnetophoresis>(c, field));
    if (c.magnetic.dipoles) m.add(std::make_unique<DipoleForces>(c, field));
  }
  return m;
}

double ghost_cutoff(const config::Case& c, const ForceModels& m) {
  return c.largest_diameter() + m.reach() + c.skin;
}

double ghost_cutoff(const config::Case& c) {
  return ghost_cutoff(c, build_force_models(c));
}

void Gravity::compute(ForceContext& ctx) {
  auto& P = ctx.p;
  const Vec3 g = ctx.gravity;
  for (std::size_t i = 0; i < P.size(); ++i) P.f[i] = P.mass[i] * g, P.t[i].setZero();
}

void PairContacts::compute(ForceContext& ctx) {
  dispatch(ctx, [&]<config::ContactKind kLaw, bool kClip, bool kPredict, bool kRoll>() {
    // the linear law without rolling resistance (the common case) in vector lanes
    if constexpr (kLaw == config::ContactKind::Linear && !kRoll) {
      // a loose bed (most listed pairs apart) first drops the pairs without a force; a dense
      // one evaluates every pair (a test per pair would cost more than the lanes it spares)
      const bool filter = touching_ < 0.5;
      if (ntypes_ == 1)
        filter ? run_lanes<kClip, kPredict, false, true>(ctx)
               : run_lanes<kClip, kPredict, false, false>(ctx);
      else
        filter ? run_lanes<kClip, kPredict, true, true>(ctx)
               : run_lanes<kClip, kPredict, true, false>(ctx);
    } else {
      run<kLaw, kClip, kPredict, kRoll>(ctx);
    }
  });
}

namespace {
/// What a pair loop counts over one evaluation: the largest overlap / smaller diameter and its
/// pair, the sliding contacts, the contacts across ranks (a pair with a ghost) and those of
/// them sliding. Branch-free counts, so the lane loop can call it for every pair.
struct PairTally {
  double worst = 0;
  std::size_t worst_k = 0;
  std::int64_t cross = 0, cross_slide = 0, slide = 0;
  /// pair k with overlap delta (<= 0 apart: no change); tested without a division in the
  /// common case
  void overlap(double delta, double ri, double rj, std::size_t k) {
    if (delta > worst * 2.0 * std::min(ri, rj)) [[unlikely]]
      worst = delta / (2.0 * std::min(ri, rj)), worst_k = k;
  }
  /// a pair that touches (`touching`), slides (implies touching), has a ghost (`ghost`)
  void count(std::int64_t touching, std::int64_t sliding, std::int64_t ghost) {
    slide += sliding, cross += ghost & touching, cross_slide += ghost & sliding;
  }
  /// into the context: the counters, and the largest overlap with the ids of its pair
  void publish(ForceContext& ctx, const PairList& pairs) const {
    ctx.counters.cross_contacts += cross;
    ctx.counters.cross_sliding += cross_slide;
    ctx.counters.sliding += slide;
    if (worst > ctx.overlap.max) {
      const auto& id = ctx.p.id;
      ctx.overlap.max = worst;
      ctx.overlap.id = id[pairs.i[worst_k]], ctx.overlap.partner = id[pairs.j[worst_k]];
    }
  }
};

/// pair_contact (linear law) for the rare pairs of the lanes, out of line: inlined, its
/// registers would push the lane loop's accumulators onto the stack
template <bool kClip, bool kPredict>
[[gnu::noinline]] bool scalar_pair(const LawCoeffs& L, const ParticleStore& P, const Vec3* DV,
                                   std::uint32_t i, std::uint32_t j, double dt, double band,
                                   Vec3& shear, ContactOut& out) {
  return pair_contact<kClip, kPredict>(
      L, P.x[i], P.x[j], P.v[i], P.v[j], DV[kPredict ? i : 0], DV[kPredict ? j : 0], P.w[i], P.w[j],
      P.radius[i], P.radius[j], sqrt_meff(P.mass[i], P.mass[j]), dt, band, shear, out);
}
} // namespace

template <bool kClip, bool kPredict, bool kMixed, bool kFilter>
void PairContacts::run_lanes(ForceContext& ctx) {
  const double dt = ctx.dt;
  auto& P = ctx.p;
  auto& pairs = ctx.lists.contacts;
  const std::size_t no = P.n_owned, np = pairs.size();
  const std::uint32_t* I = pairs.i.data();
  const std::uint32_t* J = pairs.j.data();
  const Vec3 zero = Vec3::Zero();
  const Vec3* DV = kPredict ? P.dv_pred.data() : &zero; // half kicks (predicted dashpot)
  const double band = ctx.sep_band;
  const LawCoeffs& L0 = laws_.pair[0];
  PairTally tally;
  std::int64_t near = 0;
  LaneBlock b; // on the stack: 9.7 kB, in L1 for the whole loop
  // Pairs are sorted by their first particle: its force and torque are summed over the run of
  // pairs that share it and added when the run ends, the partners' as each pair is done (the
  // order of the scalar loop run<>: the same sums on every rank count).
  std::uint32_t cur = np > 0 ? I[0] : 0;
  Vec3 fi = Vec3::Zero(), ti = Vec3::Zero();
  // a pair farther apart than this has no force this step (the predicted dashpot's
  // separation inside the step lies within the band); the factor keeps the filter a superset
  // of the lanes' own test, whatever the rounding of r2
  const double grow = kPredict && !kClip ? band : 0.0;
  for (std::size_t next = 0; next < np;) {
    // gather: the next kLanes pairs that touch or may have separated in this step into the
    // lanes, in list order (the partners' lines load in parallel; the partners a block ahead
    // are prefetched). A pair apart beyond that has no force: its spring is cleared here.
    int nb = 0;
    for (; next < np && nb < kLanes; ++next) {
      const std::size_t k = next;
      const std::uint32_t i = I[k], j = J[k];
      if (k + kLanes < np) {
        const std::uint32_t jn = J[k + kLanes];
        __builtin_prefetch(&P.x[jn]), __builtin_prefetch(&P.v[jn]), __builtin_prefetch(&P.w[jn]);
        __builtin_prefetch(&P.radius[jn]), __builtin_prefetch(&P.mass[jn]);
        if constexpr (kPredict) __builtin_prefetch(&DV[jn]);
      }
      const double ri = P.radius[i], rj = P.radius[j];
      const Vec3 d = P.x[j] - P.x[i];
      const double reach = (ri + rj + grow) * (1.0 + 1e-12);
      if (kFilter && !(d.squaredNorm() < reach * reach)) {
        Vec3& s = pairs.shear[k];
        if (s[0] != 0 || s[1] != 0 || s[2] != 0) s.setZero(); // no store if clean
        continue;
      }
      const int l = nb++;
      b.k[l] = static_cast<std::int64_t>(k);
      const Vec3 vr = P.v[i] - P.v[j];
      const Vec3 om = ri * P.w[i] + rj * P.w[j];
      b.dx[l] = d[0], b.dy[l] = d[1], b.dz[l] = d[2];
      b.vx[l] = vr[0], b.vy[l] = vr[1], b.vz[l] = vr[2];
      b.ox[l] = om[0], b.oy[l] = om[1], b.oz[l] = om[2];
      if constexpr (kPredict) {
        const Vec3 dv = DV[i] - DV[j];
        b.ex[l] = dv[0], b.ey[l] = dv[1], b.ez[l] = dv[2];
      }
      b.ri[l] = ri, b.rj[l] = rj, b.mi[l] = P.mass[i], b.mj[l] = P.mass[j];
      const Vec3& s = pairs.shear[k];
      b.sx[l] = s[0], b.sy[l] = s[1], b.sz[l] = s[2];
      if constexpr (kMixed) {
        const LawCoeffs& L = laws_.of(P.type[i], P.type[j]);
        b.kn[l] = L.kn, b.cn[l] = L.cn, b.kt[l] = L.kt, b.ikt[l] = L.inv_kt, b.ct[l] = L.ct;
        b.mu[l] = L.mu;
      }
    }
    for (int l = nb; l < kLanes; ++l) b.pad(l);
    linear_lanes<kClip, kPredict, kMixed>(b, L0, dt);
    // scatter, in pair order
    for (int l = 0; l < nb; ++l) {
      const std::size_t k = static_cast<std::size_t>(b.k[l]);
      const std::uint32_t i = I[k], j = J[k];
      if (i != cur) {
        P.f[cur] += fi, P.t[cur] += ti;
        fi.setZero(), ti.setZero();
        cur = i;
      }
      Vec3& shear = pairs.shear[k];
      const double ri = b.ri[l], rj = b.rj[l];
      const std::int64_t ghost = (i >= no) | (j >= no);
      if (b.state[l] == 2) [[unlikely]] { // a case the lanes leave to the scalar kernel
        ContactOut out;
        const LawCoeffs& L = kMixed ? laws_.of(P.type[i], P.type[j]) : L0;
        if (!scalar_pair<kClip, kPredict>(L, P, DV, i, j, dt, band, shear, out)) continue;
        fi += out.f;
        ti += ri * out.nxft;
        P.f[j] -= out.f;
        P.t[j] += rj * out.nxft;
        tally.overlap(out.overlap, ri, rj, k);
        tally.count(out.overlap > 0, out.sliding, ghost);
        ++near;
        continue;
      }
      // touching, or apart with a zero force (added without a branch)
      const Vec3 f(b.fx[l], b.fy[l], b.fz[l]);
      fi += f;
      ti += Vec3(b.tix[l], b.tiy[l], b.tiz[l]);
      P.f[j] -= f;
      P.t[j] += Vec3(b.tjx[l], b.tjy[l], b.tjz[l]);
      shear = Vec3(b.sx[l], b.sy[l], b.sz[l]);
      tally.overlap(b.overlap[l], ri, rj, k);
      tally.count(b.state[l] == 1, b.sliding[l], ghost);
      near += b.state[l] != 0;
    }
  }
  if (np > 0) P.f[cur] += fi, P.t[cur] += ti;
  touching_ = np > 0 ? static_cast<double>(near) / static_cast<double>(np) : 1.0;
  tally.publish(ctx, pairs);
}

template <config::ContactKind kLaw, bool kClip, bool kPredict, bool kRoll>
void PairContacts::run(ForceContext& ctx) {
  const double dt = ctx.dt;
  auto& P = ctx.p;
  auto& pairs = ctx.lists.contacts;
  const std::size_t no = P.n_owned, np = pairs.size();
  const int nt = ntypes_;
  const std::uint32_t* I = pairs.i.data();
  const std::uint32_t* J = pairs.j.data();
  const Vec3 zero = Vec3::Zero();
  const Vec3* DV = kPredict ? P.dv_pred.data() : &zero; // half kicks (predicted dashpot)
  const double band = ctx.sep_band;
  PairTally tally;
  ContactOut out;
  DashpotMemo memo;
  // Pairs are sorted by their first particle: accumulate its force and torque in registers
  // over the run of pairs that share it (same sums in the same order on every rank count).
  // The partners' data are scattered in memory (bins apart): prefetched a few pairs ahead.
  constexpr std::size_t kAhead = 6;
  for (std::size_t k = 0; k < np;) {
    const std::uint32_t i = I[k];
    const Vec3 xi = P.x[i], vi = P.v[i], wi = P.w[i], dvi = DV[kPredict ? i : 0];
    const double ri = P.radius[i];
    Vec3 fi = Vec3::Zero(), ti = Vec3::Zero();
    for (; k < np && I[k] == i; ++k) {
      const std::uint32_t j = J[k];
      if (k + kAhead < np) { // the partner kAhead pairs on: its lines arrive while this one runs
        const std::uint32_t jn = J[k + kAhead];
        __builtin_prefetch(&P.x[jn]), __builtin_prefetch(&P.v[jn]), __builtin_prefetch(&P.w[jn]);
        __builtin_prefetch(&P.radius[jn]), __builtin_prefetch(&P.f[jn], 1);
        __builtin_prefetch(&P.t[jn], 1);
        if constexpr (kPredict) __builtin_prefetch(&DV[jn]);
      }
      const LawCoeffs& L = nt == 1 ? laws_.pair[0] : laws_.of(P.type[i], P.type[j]);
      const double rj = P.radius[j];
      double istar = 0; // I* = Ii Ij / (Ii + Ij)
      if constexpr (kRoll) istar = 1.0 / (P.inv_inertia[i] + P.inv_inertia[j]);
      if (!pair_contact<kClip, kPredict, kLaw, kRoll>(
              L, xi, P.x[j], vi, P.v[j], dvi, DV[kPredict ? j : 0], wi, P.w[j], ri, rj,
              sqrt_meff(P.mass[i], P.mass[j]), dt, band, pairs.shear[k], out, istar, &memo))
        continue;
      fi += out.f;
      ti += ri * out.nxft;
      P.f[j] -= out.f;
      P.t[j] += rj * out.nxft;
      if constexpr (kRoll) ti += out.mr, P.t[j] -= out.mr;
      tally.overlap(out.overlap, ri, rj, k);
      tally.count(out.overlap > 0, out.sliding, (i >= no) | (j >= no));
    }
    P.f[i] += fi;
    P.t[i] += ti;
  }
  tally.publish(ctx, pairs);
}

/// Elastic energy of a contact at overlap delta > 0 with tangential spring s [J]: linear
/// kn delta^2 / 2 + kt s^2 / 2; Hertz 2/5 K delta^{5/2} + kt(a) s^2 / 2 (K delta^{5/2} =
/// e43 a delta^2).
double ContactModel::spring_energy(const LawCoeffs& L, double delta, double rstar,
                                   const Vec3& s) const {
  if (kind_ == config::ContactKind::Linear)
    return 0.5 * (L.kn * delta * delta + L.kt * s.squaredNorm());
  const double a = std::sqrt(rstar * delta);
  return 0.4 * L.e43 * a * delta * delta + 0.5 * L.g8 * a * s.squaredNorm();
}

void PairContacts::tally(const ParticleStore& p, const Interactions& l, Tally& t) const {
  const auto& pairs = l.contacts;
  const std::size_t no = p.n_owned;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const auto i = pairs.i[k], j = pairs.j[k];
    const double rs = p.radius[i] + p.radius[j];
    const double d2 = (p.x[i] - p.x[j]).squaredNorm();
    if (d2 < rs * rs) {
      const double share = (i < no && j < no) ? 1.0 : 0.5; // a cross-rank pair is on both ranks
      t.contacts += share;
      const auto& L = laws_.of(ntypes_ == 1 ? 0 : p.type[i], ntypes_ == 1 ? 0 : p.type[j]);
      const double delta = rs - std::sqrt(d2);
      const double rstar = p.radius[i] * p.radius[j] / rs;
      t.potential += share * spring_energy(L, delta, rstar, pairs.shear[k]);
      t.max_overlap =
          std::max(t.max_overlap, (rs - std::sqrt(d2)) / (2 * std::min(p.radius[i], p.radius[j])));
    }
  }
}

void WallContacts::compute(ForceContext& ctx) {
  dispatch(ctx, [&]<config::ContactKind kLaw, bool kClip, bool kPredict, bool kRoll>() {
    run<kLaw, kClip, kPredict, kRoll>(ctx);
  });
}

template <config::ContactKind kLaw, bool kClip, bool kPredict, bool kRoll>
void WallContacts::run(ForceContext& ctx) {
  const double dt = ctx.dt;
  auto& P = ctx.p;
  auto& walls = ctx.lists.walls;
  const Vec3 zero = Vec3::Zero();
  const Vec3* DV = kPredict ? P.dv_pred.data() : &zero;
  ContactOut out;
  DashpotMemo memo;
  for (std::size_t k = 0; k < walls.size(); ++k) {
    const std::uint32_t i = walls.i[k];
    const int w = walls.wall[k], ax = w / 2;
    const bool hi = w % 2;
    const double gap = wall_gap(w, P.x[i], box_);
    Vec3 n = Vec3::Zero();
    n[ax] = hi ? 1.0 : -1.0;
    if (!wall_contact<kClip, kPredict, kLaw, kRoll>(
            laws_.wall[P.type[i]], n, gap, P.v[i], DV[kPredict ? i : 0], P.w[i], P.radius[i],
            walls.sqrt_m[k], dt, walls.shear[k], out, kRoll ? 1.0 / P.inv_inertia[i] : 0.0, &memo))
      continue;
    P.f[i] += out.f;
    P.t[i] += P.radius[i] * out.nxft;
    if constexpr (kRoll) P.t[i] += out.mr;
    const double ratio = out.overlap / (2.0 * P.radius[i]);
    if (ratio > ctx.overlap.max)
      ctx.overlap.max = ratio, ctx.overlap.id = P.id[i], ctx.overlap.partner = -(w + 1);
  }
}

void WallContacts::tally(const ParticleStore& p, const Interactions& l, Tally& t) const {
  const auto& walls = l.walls;
  for (std::size_t k = 0; k < walls.size(); ++k) {
    const auto i = walls.i[k];
    const double gap = wall_gap(walls.wall[k], p.x[i], box_);
    if (gap < p.radius[i]) {
      t.wall_contacts += 1;
      t.max_wall_overlap = std::max(t.max_wall_overlap, (p.radius[i] - gap) / (2 * p.radius[i]));
      const auto& W = laws_.wall[p.type[i]];
      const double delta = p.radius[i] - gap;
      t.potential += spring_energy(W, delta, p.radius[i], walls.shear[k]);
    }
  }
}

void FluidForces::attach(FluidForcing* f, std::size_t n_owned) {
  forcing_ = f;
  fp_.assign(n_owned, Vec3::Zero()); // set-up: f holds no fluid force yet
}

void FluidForces::compute(ForceContext& ctx) {
  if (!forcing_) return; // set-up of a coupled run: the fluid does not exist yet
  auto& P = ctx.p;
  const std::size_t n = P.n_owned;
  if (per_fluid_step_) { // the state refresh() sampled after the fluid step, kept over its steps
    k1p_ = P.fl_k.data(), ku1p_ = P.fl_ku.data();
    for (std::size_t i = 0; i < n; ++i) P.f[i] += P.fl_fp[i];
    return;
  }
  k1_.resize(n), ku1_.resize(n), vslip_.resize(n);
  k1p_ = k1_.data(), ku1p_ = ku1_.data();
  // after pre_force: v holds (v^n + v_pred)/2 and fl_v0 holds v^n, so v_pred = 2 v - v^n
  for (std::size_t i = 0; i < n; ++i) vslip_[i] = 2.0 * P.v[i] - P.fl_v0[i];
  fp_.resize(n);
  forcing_->evaluate(P, vslip_.data(), k1_.data(), ku1_.data(), fp_.data());
  for (std::size_t i = 0; i < n; ++i) P.f[i] += fp_[i];
}

void FluidForces::refresh(ParticleStore& P) {
  if (!forcing_) return;
  // fixed positions: the slip velocity is v; f holds the old fluid force fp_
  const std::size_t n = P.n_owned;
  vslip_.resize(n);
  fp_.resize(per_fluid_step_ ? 0 : n, Vec3::Zero());
  Vec3* fp = per_fluid_step_ ? P.fl_fp.data() : fp_.data();
  for (std::size_t i = 0; i < n; ++i) vslip_[i] = P.v[i], P.f[i] -= fp[i];
  forcing_->evaluate(P, vslip_.data(), P.fl_k.data(), P.fl_ku.data(), fp);
  for (std::size_t i = 0; i < n; ++i) P.f[i] += fp[i];
}

void FluidForces::resample_kept_force(ParticleStore& P) {
  if (!forcing_ || !per_fluid_step_) return;
  const std::size_t n = P.n_owned;
  k1_.resize(n), ku1_.resize(n), vslip_.resize(n);
  for (std::size_t i = 0; i < n; ++i) vslip_[i] = P.v[i];
  forcing_->evaluate(P, vslip_.data(), k1_.data(), ku1_.data(), P.fl_fp.data());
}

} // namespace px::dem
