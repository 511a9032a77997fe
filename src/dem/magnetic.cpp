#include "px/dem/magnetic.hpp"

#include "px/dem/placement.hpp"

#include "px/core/error.hpp"
#include "px/parallel/exchange.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <mpi.h>
#include <numbers>
#include <type_traits>

namespace px::dem {

namespace {
constexpr double kPi = std::numbers::pi;
/// Mutual induction: the largest relative change of a moment in the last iteration that still
/// counts as converged.
constexpr double kMaxMutualChange = 1e-3;

} // namespace

Susceptibilities::Susceptibilities(const config::Case& c) : seed_(c.run.seed) {
  for (const auto& t : c.types) {
    chi_.push_back(t.effective_susceptibility());
    value_.push_back(t.susceptibility);
    dist_.push_back(t.susceptibility_distribution);
  }
}

double Susceptibilities::drawn(std::size_t type, std::int64_t id) const {
  const double chi =
      sample_property(value_[type], dist_[type], seed_, std::uint64_t(id), kSusceptibilityDraw);
  return chi / (1 + chi / 3);
}

Vec3 loop_field(const Vec3& c, double a, double nI, const Vec3& x) {
  const Vec3 d = x - c;
  const double rho2 = d[0] * d[0] + d[1] * d[1], rho = std::sqrt(rho2), z = d[2];
  const double C = kMu0 * nI / kPi;
  if (rho < 1e-9 * a) // on the axis (the closed form's limit)
    return Vec3(0, 0, kMu0 * nI * a * a / (2 * std::pow(a * a + z * z, 1.5)));
  const double r2 = rho2 + z * z;
  // on the wire itself the field is infinite: closer than 1e-6 a it is held at that distance
  const double alpha2 = std::max(a * a + r2 - 2 * a * rho, 1e-12 * a * a),
               beta2 = a * a + r2 + 2 * a * rho;
  const double beta = std::sqrt(beta2), k = std::sqrt(1 - alpha2 / beta2);
  const double K = std::comp_ellint_1(k), E = std::comp_ellint_2(k);
  const double brho = C * z / (2 * alpha2 * beta * rho) * ((a * a + r2) * E - alpha2 * K);
  const double bz = C / (2 * alpha2 * beta) * ((a * a - r2) * E + alpha2 * K);
  return Vec3(brho * d[0] / rho, brho * d[1] / rho, bz);
}

Vec3 rectangle_field(const Vec3& c, double sx, double sy, double nI, const Vec3& x) {
  const double hx = 0.5 * sx, hy = 0.5 * sy;
  const Vec3 corner[4] = {c + Vec3(hx, -hy, 0), c + Vec3(hx, hy, 0), c + Vec3(-hx, hy, 0),
                          c + Vec3(-hx, -hy, 0)}; // counter-clockwise seen from +z
  Vec3 b = Vec3::Zero();
  for (int s = 0; s < 4; ++s) {
    const Vec3 r1 = x - corner[s], r2 = x - corner[(s + 1) % 4];
    const double n1 = r1.norm(), n2 = r2.norm();
    // on the wire's line the field is infinite: held at 1e-12 of the side squared
    const double den = std::max(n1 * n2 * (n1 * n2 + r1.dot(r2)), 1e-24 * sx * sx * sy * sy);
    b += r1.cross(r2) * ((n1 + n2) / den);
  }
  return kMu0 * nI / (4 * kPi) * b;
}

Vec3 MagneticField::Coil::field(const Vec3& x) const {
  // into the coil's frame (a cyclic permutation, so right-handed), the z-axis field, and back
  const auto g = [&](int k) { return (axis + 1 + k) % 3; };
  const Vec3 xl(x[g(0)], x[g(1)], x[g(2)]), cl(centre[g(0)], centre[g(1)], centre[g(2)]);
  const Vec3 bl = rectangle ? rectangle_field(cl, sx, sy, nI, xl) : loop_field(cl, radius, nI, xl);
  Vec3 b;
  for (int k = 0; k < 3; ++k) b[g(k)] = bl[k];
  return b;
}

MagneticField::MagneticField(const config::Magnetic& m, const Vec3& box) {
  using K = config::FieldSourceKind;
  for (const auto& s : m.sources) {
    switch (s.kind) {
    case K::Uniform:
      b0_ += s.b0;
      break;
    case K::Gradient:
      b0_ += s.b0, g_ += s.gradient;
      break;
    case K::Force:
      k_ += s.force;
      break;
    case K::Profile: {
      Profile p{s.z, s.bz, std::vector<double>(s.z.size())};
      const std::size_t n = s.z.size();
      for (std::size_t q = 0; q < n; ++q) { // one-sided at the ends, central inside
        const std::size_t a = q == 0 ? 0 : q - 1, b = q + 1 == n ? q : q + 1;
        p.slope[q] = (s.bz[b] - s.bz[a]) / (s.z[b] - s.z[a]);
      }
      profiles_.push_back(std::move(p));
      break;
    }
    case K::Coil:
      coils_.push_back(
          {s.centre, s.radius, s.turns * s.current, s.rectangle, s.side_x, s.side_y, s.axis});
      break;
    }
  }
  const double h = m.coil_cache_spacing;
  if (coils_.empty() || h <= 0 || box.minCoeff() <= 0) return;
  // the cache: nodes from 0 to the box's far side along each axis
  for (int a = 0; a < 3; ++a) n_[a] = int(std::ceil(box[a] / h)) + 1, h_[a] = box[a] / (n_[a] - 1);
  cached_ = true;
}

void MagneticField::fill_cache() const {
  cache_.resize(std::size_t(n_[0]) * n_[1] * n_[2] * 12);
  std::size_t q = 0;
  for (int k = 0; k < n_[2]; ++k)
    for (int j = 0; j < n_[1]; ++j)
      for (int i = 0; i < n_[0]; ++i, q += 12) {
        Vec3 b;
        Mat3 g;
        coils_exact(lo_ + Vec3(i * h_[0], j * h_[1], k * h_[2]), b, g);
        for (int r = 0; r < 3; ++r) {
          cache_[q + r] = b[r];
          for (int c = 0; c < 3; ++c) cache_[q + 3 + 3 * r + c] = g(r, c);
        }
      }
}

void MagneticField::coils_exact(const Vec3& x, Vec3& b, Mat3& g) const {
  b.setZero(), g.setZero();
  for (const auto& c : coils_) {
    b += c.field(x);
    const double h = 1e-5 * c.size();
    for (int a = 0; a < 3; ++a) {
      Vec3 xp = x, xm = x;
      xp[a] += h, xm[a] -= h;
      g.col(a) += (c.field(xp) - c.field(xm)) / (2 * h);
    }
  }
}

void MagneticField::Profile::eval(double zz, double& b, double& dbdz) const {
  if (zz <= z.front()) {
    b = bz.front(), dbdz = 0;
    return;
  }
  if (zz >= z.back()) {
    b = bz.back(), dbdz = 0;
    return;
  }
  const std::size_t q = std::size_t(std::upper_bound(z.begin(), z.end(), zz) - z.begin()) - 1;
  const double h = z[q + 1] - z[q], s = (zz - z[q]) / h;
  const double s2 = s * s, s3 = s2 * s;
  // cubic Hermite basis and its derivative in s
  const double h00 = 2 * s3 - 3 * s2 + 1, h10 = s3 - 2 * s2 + s, h01 = -2 * s3 + 3 * s2,
               h11 = s3 - s2;
  const double d00 = 6 * s2 - 6 * s, d10 = 3 * s2 - 4 * s + 1, d01 = -6 * s2 + 6 * s,
               d11 = 3 * s2 - 2 * s;
  b = h00 * bz[q] + h10 * h * slope[q] + h01 * bz[q + 1] + h11 * h * slope[q + 1];
  dbdz = (d00 * bz[q] + d01 * bz[q + 1]) / h + d10 * slope[q] + d11 * slope[q + 1];
}

void MagneticField::field_and_gradient(const Vec3& x, Vec3& b, Mat3& g) const {
  sources(x, b, &g);
}

void MagneticField::sources(const Vec3& x, Vec3& b, Mat3* gp) const {
  Mat3 scratch;
  Mat3& g = gp ? *gp : scratch;
  b = b0_ + g_.cwiseProduct(x);
  if (gp) g = g_.asDiagonal();
  for (const auto& p : profiles_) {
    double bz, dbdz;
    p.eval(x[2], bz, dbdz);
    b[2] += bz;
    if (gp) g(2, 2) += dbdz;
  }
  if (coils_.empty()) return;
  if (!cached_) {
    if (!gp) { // B alone: one exact loop field per coil, no differences
      for (const auto& c : coils_) b += c.field(x);
      return;
    }
    Vec3 bc;
    Mat3 gc;
    coils_exact(x, bc, gc);
    b += bc, g += gc;
    return;
  }
  if (cache_.empty()) fill_cache();
  // trilinear in the cache (a point outside the box is clamped to it)
  int c0[3];
  double w[3];
  for (int a = 0; a < 3; ++a) {
    const double u = std::clamp((x[a] - lo_[a]) / h_[a], 0.0, double(n_[a] - 1));
    c0[a] = std::min(int(u), n_[a] - 2);
    w[a] = u - c0[a];
  }
  double v[12] = {0};
  const int nq = gp ? 12 : 3; // B alone: the first 3 values of a node
  for (int dk = 0; dk < 2; ++dk)
    for (int dj = 0; dj < 2; ++dj)
      for (int di = 0; di < 2; ++di) {
        const double wt = (di ? w[0] : 1 - w[0]) * (dj ? w[1] : 1 - w[1]) * (dk ? w[2] : 1 - w[2]);
        const double* node =
            &cache_[12 * ((std::size_t(c0[2] + dk) * n_[1] + (c0[1] + dj)) * n_[0] + (c0[0] + di))];
        for (int q = 0; q < nq; ++q) v[q] += wt * node[q];
      }
  for (int r = 0; r < 3; ++r) {
    b[r] += v[r];
    if (gp)
      for (int c = 0; c < 3; ++c) g(r, c) += v[3 + 3 * r + c];
  }
}

bool MagneticField::common_direction(Vec3& e) const {
  if (!coils_.empty()) return false;
  int axis = profiles_.empty() ? -1 : 2; // a profile is B_z(z)
  for (int a = 0; a < 3; ++a) {
    if (g_[a] == 0) continue;
    if (axis >= 0 && axis != a) return false; // B_x grows along x and B_z along z, say
    axis = a;
  }
  if (axis < 0) { // a uniform field alone
    if (b0_.squaredNorm() == 0) return false;
    e = b0_.normalized();
    return true;
  }
  for (int a = 0; a < 3; ++a)
    if (a != axis && b0_[a] != 0) return false;
  e = Vec3::Unit(axis);
  return true;
}

Vec3 MagneticField::field(const Vec3& x, double f) const {
  Vec3 b;
  sources(x, b, nullptr);
  return f * b;
}

Vec3 MagneticField::b_grad_b(const Vec3& x, double f) const {
  Vec3 b;
  Mat3 g;
  field_and_gradient(x, b, g);
  return (f * f) * (g * b + k_);
}

std::shared_ptr<const MagneticField> make_field(const config::Case& c) {
  return std::make_shared<const MagneticField>(c.magnetic, c.domain.size);
}

Magnetophoresis::Magnetophoresis(const config::Case& c, std::shared_ptr<const MagneticField> field)
    : field_(std::move(field)), chi_(c) {}

void Magnetophoresis::compute(ForceContext& ctx) {
  auto& P = ctx.p;
  const double f = ctx.field_factor;
  if (f == 0) return;
  for (std::size_t i = 0; i < P.n_owned; ++i) {
    const double chi = chi_.of(P.type[i], P.id[i]);
    if (chi == 0) continue;
    P.f[i] += magnetic_coefficient(P.radius[i], chi) * field_->b_grad_b(P.x[i], f);
  }
}

DipoleForces::DipoleForces(const config::Case& c, std::shared_ptr<const MagneticField> field)
    : field_(std::move(field)), chi_(c), cutoff_(c.magnetic.cutoff),
      reach_((c.magnetic.cutoff - 1.0) * c.largest_diameter()),
      iterations_(c.magnetic.mutual_iterations), every_(c.magnetic.update_every) {
  parallel_ = iterations_ == 0 && field_->common_direction(e_);
}

double DipoleForces::pair_energy(const Vec3& mi, const Vec3& mj, const Vec3& r) {
  const double r2 = r.squaredNorm(), rn = std::sqrt(r2);
  const Vec3 e = r / rn;
  return -kMu0 / (4.0 * kPi * r2 * rn) * (3.0 * mi.dot(e) * mj.dot(e) - mi.dot(mj));
}

Vec3 DipoleForces::dipole_field(const Vec3& m, const Vec3& r) {
  const double r2 = r.squaredNorm(), rn = std::sqrt(r2);
  return kMu0 / (4.0 * kPi * r2 * rn) * (3.0 * m.dot(r) / r2 * r - m);
}

void DipoleForces::declare_fields(ParticleStore& p) const {
  if (every_ > 1)
    p.add_field<Vec3>({.name = "mag_f",
                       .unit = "N",
                       .doc = "induced-dipole force of the last evaluation, held until the next "
                              "(magnetic.update_every)",
                       .model = "dipoles (held forces)"});
  if (iterations_ == 0) return;
  // recomputed from the positions in every evaluation: neither migrated nor checkpointed
  p.add_field<Vec3>(
      {.name = "mag_m",
       .unit = "A m^2",
       .doc = "induced magnetic moment, iterated with the neighbours' fields in every evaluation",
       .model = "dipoles (mutual induction)",
       .ghost = GhostPolicy::AtSetup,
       .migrate = false,
       .checkpoint = false});
}

void DipoleForces::moments(ForceContext& ctx, Vec3* m) {
  auto& P = ctx.p;
  const double f = ctx.field_factor;
  const std::size_t n = P.size(), no = P.n_owned;
  on_.resize(n); // grows with the ghosts of a rebuild only
  if (iterations_ > 0) coef_.resize(n), bext_.resize(n), bloc_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double chi = chi_.of(P.type[i], P.id[i]);
    on_[i] = chi != 0;
    const double c = on_[i] ? magnetic_coefficient(P.radius[i], chi) : 0.0;
    const Vec3 b = on_[i] ? field_->field(P.x[i], f) : Vec3::Zero();
    m[i] = c * b;
    if (iterations_ > 0) coef_[i] = c, bext_[i] = b;
  }
  // Mutual induction: m_i = c_i (B_ext(x_i) + sum_j B_dip,j(x_i)) over the pairs within the
  // cutoff, by fixed-point iteration from the external moments; the owners' new moments go to
  // the ghosts after each iteration (the sums follow the canonical pair order, as the forces).
  const auto& pairs = ctx.lists.near;
  for (int it = 0; it < iterations_; ++it) {
    for (std::size_t i = 0; i < no; ++i) bloc_[i] = bext_[i];
    for (std::size_t q = 0; q < pairs.size(); ++q) {
      const std::uint32_t i = pairs.i[q], j = pairs.j[q];
      Vec3 r;
      if (!on_[i] || !interacting(P, i, j, r)) continue;
      if (i < no) bloc_[i] += dipole_field(m[j], r);
      if (j < no) bloc_[j] += dipole_field(m[i], r); // the field is even in r
    }
    double loc[2] = {0, 0}, glob[2];
    for (std::size_t i = 0; i < no; ++i) {
      if (!on_[i]) continue;
      const Vec3 next = coef_[i] * bloc_[i];
      loc[0] = std::max(loc[0], (next - m[i]).norm()), loc[1] = std::max(loc[1], next.norm());
      m[i] = next;
    }
    ctx.exchange->forward_field(P, "mag_m");
    MPI_Allreduce(loc, glob, 2, MPI_DOUBLE, MPI_MAX, ctx.exchange->comm());
    last_change_ = glob[1] > 0 ? glob[0] / glob[1] : 0.0;
  }
  if (!std::isfinite(last_change_) || last_change_ > kMaxMutualChange)
    throw RuntimeFailure(fmt::format(
        "the induced dipoles' mutual induction did not converge in {} iteration(s): the last "
        "changed a moment by {:.3g} of the largest (limit {}); the susceptibility is too high "
        "for the iteration at this cutoff, or give magnetic.mutual_induction_iterations more",
        iterations_, last_change_, kMaxMutualChange));
}

void DipoleForces::compute(ForceContext& ctx) {
  auto& P = ctx.p;
  Vec3* held = nullptr;
  if (every_ > 1) {
    held = static_cast<std::vector<Vec3>*>(P.find("mag_f")->data)->data();
    if (ctx.step % every_ != 0 && !ctx.initial) { // between evaluations: the held forces
      for (std::size_t i = 0; i < P.n_owned; ++i) P.f[i] += held[i];
      return;
    }
    std::fill(held, held + P.n_owned, Vec3::Zero());
  }
  if (ctx.field_factor == 0) return;
  const std::size_t n = P.size();
  Vec3* mom = nullptr;
  if (iterations_ > 0) { // the moments live in the field the ghost exchange refreshes
    mom = static_cast<std::vector<Vec3>*>(P.find("mag_m")->data)->data();
  } else {
    m_.resize(n); // grows with the ghosts of a rebuild only
    mom = m_.data();
  }
  moments(ctx, mom);
  ++evaluations_;
  evaluate(ctx, mom, held);
}

void DipoleForces::evaluate(ForceContext& ctx, const Vec3* mom, Vec3* held) {
  if (parallel_)
    pair_sums(ctx, mom, held, pslot_);
  else
    pair_sums(ctx, mom, held, slot_);
}

template <class S>
void DipoleForces::pair_sums(ForceContext& ctx, const Vec3* mom, Vec3* held,
                             std::vector<S>& slots) {
  constexpr bool kPar = std::is_same_v<S, ParallelSlot>;
  auto& P = ctx.p;
  const std::size_t n = P.size(), no = P.n_owned;
  slots.resize(n); // grows with the ghosts of a rebuild only
  for (std::size_t i = 0; i < n; ++i) {
    S& s = slots[i];
    for (int a = 0; a < 3; ++a) s.x[a] = P.x[i][a];
    if constexpr (kPar)
      s.mu = mom[i].dot(e_);
    else
      for (int a = 0; a < 3; ++a) s.m[a] = mom[i][a];
    s.radius = P.radius[i];
  }
  const S* Sl = slots.data();
  const double cut2 = cutoff_ * cutoff_, ex = e_[0], ey = e_[1], ez = e_[2];
  const auto& pairs = ctx.lists.near;
  const std::uint32_t* I = pairs.i.data();
  const std::uint32_t* J = pairs.j.data();
  const std::size_t np = pairs.size();
  // Pairs are sorted by their first particle: its force sums in a register over its run
  // (the same sums in the same order on every rank count, as the contacts). Each run goes in
  // blocks: gather the partners (padded to whole vectors with lanes that do not act), the pair
  // forces of pair_terms() (inlined) in a loop without branches (it vectorizes; a lane out of
  // range gets 0, a partner without a moment gives 0 by itself), then the sums in list order.
  // An overlapping pair feels the force at contact distance c: the same bracket with the factor
  // 1/(|r| c^4) for 1/|r|^5, both from one division 1/(|r|^2 c^2). Every pair's force is
  // computed the same way on any rank count.
  constexpr std::size_t kB = 32, kLanes = 8;
  alignas(64) double rx[kB], ry[kB], rz[kB], mx[kB], my[kB], mz[kB], rc[kB];
  alignas(64) double fx[kB], fy[kB], fz[kB];
  for (std::size_t q = 0; q < np;) {
    const std::uint32_t i = I[q];
    std::size_t q1 = q;
    while (q1 < np && I[q1] == i) ++q1;
    if (!on_[i]) { // a particle without a moment: none of its pairs acts
      q = q1;
      continue;
    }
    const S& si = Sl[i];
    const double xi = si.x[0], yi = si.x[1], zi = si.x[2], ri = si.radius;
    double mix = 0, miy = 0, miz = 0;
    if constexpr (kPar)
      mix = si.mu;
    else
      mix = si.m[0], miy = si.m[1], miz = si.m[2];
    Vec3 fi = Vec3::Zero();
    for (; q < q1; q += kB) {
      const std::size_t nb = std::min(kB, q1 - q), nv = (nb + kLanes - 1) / kLanes * kLanes;
      for (std::size_t b = 0; b < nb; ++b) {
        const S& sj = Sl[J[q + b]];
        rx[b] = xi - sj.x[0], ry[b] = yi - sj.x[1], rz[b] = zi - sj.x[2];
        if constexpr (kPar)
          mx[b] = sj.mu;
        else
          mx[b] = sj.m[0], my[b] = sj.m[1], mz[b] = sj.m[2];
        rc[b] = ri + sj.radius;
      }
      for (std::size_t b = nb; b < nv; ++b) // padding: a lane that does not act
        rx[b] = ry[b] = rz[b] = mx[b] = my[b] = mz[b] = 0, rc[b] = 1;
#pragma GCC ivdep
      for (std::size_t b = 0; b < nv; ++b) {
        const double c2 = rc[b] * rc[b], d2 = rx[b] * rx[b] + ry[b] * ry[b] + rz[b] * rz[b];
        const bool act = (d2 < cut2 * c2) & (d2 != 0);
        const double w = 1.0 / (d2 * c2), inv2 = w * c2, inv1 = std::sqrt(inv2);
        const double u = d2 < c2 ? w * d2 : inv2; // 1/c^2 at overlap, else 1/|r|^2
        const double k = kPairConstant * inv1 * u * u;
        double f0, f1, f2; // every lane, then the select
        if constexpr (kPar)
          parallel_pair_terms(mix * mx[b], ex, ey, ez, rx[b], ry[b], rz[b], inv2, k, f0, f1, f2);
        else
          pair_terms(mix, miy, miz, mx[b], my[b], mz[b], rx[b], ry[b], rz[b], inv2, k, f0, f1, f2);
        fx[b] = act ? f0 : 0.0, fy[b] = act ? f1 : 0.0, fz[b] = act ? f2 : 0.0;
      }
      for (std::size_t b = 0; b < nb; ++b) {
        const Vec3 fij(fx[b], fy[b], fz[b]);
        const std::uint32_t j = J[q + b];
        fi += fij;
        if (!held)
          P.f[j] -= fij;
        else if (j < no)
          held[j] -= fij;
      }
    }
    q = q1;
    if (!held)
      P.f[i] += fi;
    else if (i < no)
      held[i] += fi;
  }
  // held: the sums reach f as on the steps in between (the same additions, bit for bit)
  if (held)
    for (std::size_t i = 0; i < no; ++i) P.f[i] += held[i];
}

} // namespace px::dem
