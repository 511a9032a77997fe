#include "px/dem/particles.hpp"

#include <numbers>

namespace px::dem {

void ParticleStore::resize(std::size_t n) {
  id.resize(n), type.resize(n), radius.resize(n), mass.resize(n), inv_mass.resize(n);
  inv_inertia.resize(n), x.resize(n), v.resize(n), w.resize(n), f.resize(n), t.resize(n);
  x0.resize(n);
  if (ab2_) a_prev.resize(n), v_prev.resize(n), alpha_prev.resize(n), w_prev.resize(n);
  if (fluid_) fl_v0.resize(n), fl_a0.resize(n), fl_k.resize(n), fl_ku.resize(n), fl_j.resize(n);
}

void ParticleStore::reserve(std::size_t n) {
  id.reserve(n), type.reserve(n), radius.reserve(n), mass.reserve(n), inv_mass.reserve(n);
  inv_inertia.reserve(n), x.reserve(n), v.reserve(n), w.reserve(n), f.reserve(n), t.reserve(n);
  x0.reserve(n);
  if (ab2_) a_prev.reserve(n), v_prev.reserve(n), alpha_prev.reserve(n), w_prev.reserve(n);
  if (fluid_)
    fl_v0.reserve(n), fl_a0.reserve(n), fl_k.reserve(n), fl_ku.reserve(n), fl_j.reserve(n);
}

namespace {
template <class F> void each_field(ParticleStore& p, F&& f) {
  f(p.id), f(p.type), f(p.radius), f(p.mass), f(p.inv_mass), f(p.inv_inertia);
  f(p.x), f(p.v), f(p.w), f(p.f), f(p.t), f(p.x0);
  if (p.ab2()) f(p.a_prev), f(p.v_prev), f(p.alpha_prev), f(p.w_prev);
  if (p.fluid()) f(p.fl_v0), f(p.fl_a0), f(p.fl_k), f(p.fl_ku), f(p.fl_j);
}
} // namespace

void ParticleStore::ensure_capacity(std::size_t n) {
  if (n <= x.capacity()) return;
  const std::size_t cap = n + n / 20 + 16;
  each_field(*this, [&](auto& arr) { arr.reserve(cap); });
}

void ParticleStore::compact() {
  const std::size_t n = size(), cap = n + n / 20 + 16;
  each_field(*this, [&](auto& arr) {
    if (arr.capacity() > cap) {
      std::remove_reference_t<decltype(arr)> fresh;
      fresh.reserve(cap);
      fresh.assign(arr.begin(), arr.end());
      arr.swap(fresh);
    }
  });
}

void ParticleStore::set_mass(std::size_t i, double r, double density) {
  radius[i] = r;
  mass[i] = density * 4.0 / 3.0 * std::numbers::pi * r * r * r;
  inv_mass[i] = 1.0 / mass[i];
  inv_inertia[i] = 1.0 / (0.4 * mass[i] * r * r); // solid sphere I = 2/5 m r^2
}

std::size_t ParticleStore::add(std::int64_t gid, int ty, double r, double density, const Vec3& pos,
                               const Vec3& vel, const Vec3& omega) {
  const std::size_t i = n_owned;
  resize(n_owned + n_ghost + 1);
  if (n_ghost) copy(i, n_owned + n_ghost); // keep ghost block contiguous (set-up only)
  id[i] = gid, type[i] = ty;
  set_mass(i, r, density);
  x[i] = pos, v[i] = vel, w[i] = omega, f[i].setZero(), t[i].setZero(), x0[i] = pos;
  if (ab2_) a_prev[i].setZero(), v_prev[i] = vel, alpha_prev[i].setZero(), w_prev[i] = omega;
  if (fluid_)
    fl_v0[i] = vel, fl_a0[i].setZero(), fl_k[i] = 0, fl_ku[i].setZero(), fl_j[i].setZero();
  ++n_owned;
  return i;
}

void ParticleStore::copy(std::size_t from, std::size_t to) {
  id[to] = id[from], type[to] = type[from], radius[to] = radius[from], mass[to] = mass[from];
  inv_mass[to] = inv_mass[from], inv_inertia[to] = inv_inertia[from];
  x[to] = x[from], v[to] = v[from], w[to] = w[from], f[to] = f[from], t[to] = t[from];
  x0[to] = x0[from];
  if (ab2_) {
    a_prev[to] = a_prev[from], v_prev[to] = v_prev[from];
    alpha_prev[to] = alpha_prev[from], w_prev[to] = w_prev[from];
  }
  if (fluid_) {
    fl_v0[to] = fl_v0[from], fl_a0[to] = fl_a0[from], fl_k[to] = fl_k[from];
    fl_ku[to] = fl_ku[from], fl_j[to] = fl_j[from];
  }
}

namespace {
template <class T, class Tmp>
void apply(std::vector<T>& a, const std::vector<std::uint32_t>& perm, Tmp& tmp) {
  const std::size_t n = perm.size();
  tmp.resize(n);
  for (std::size_t k = 0; k < n; ++k) tmp[k] = a[perm[k]];
  std::copy(tmp.begin(), tmp.begin() + n, a.begin());
}
} // namespace

void ParticleStore::permute_owned(const std::vector<std::uint32_t>& perm) {
  apply(id, perm, tmp_i64_);
  apply(type, perm, tmp_i32_);
  apply(radius, perm, tmp_d_), apply(mass, perm, tmp_d_), apply(inv_mass, perm, tmp_d_);
  apply(inv_inertia, perm, tmp_d_);
  apply(x, perm, tmp_v_), apply(v, perm, tmp_v_), apply(w, perm, tmp_v_);
  apply(f, perm, tmp_v_), apply(t, perm, tmp_v_), apply(x0, perm, tmp_v_);
  if (ab2_) {
    apply(a_prev, perm, tmp_v_), apply(v_prev, perm, tmp_v_);
    apply(alpha_prev, perm, tmp_v_), apply(w_prev, perm, tmp_v_);
  }
  if (fluid_) {
    apply(fl_v0, perm, tmp_v_), apply(fl_a0, perm, tmp_v_), apply(fl_k, perm, tmp_d_);
    apply(fl_ku, perm, tmp_v_), apply(fl_j, perm, tmp_v_);
  }
}

} // namespace px::dem
