#include "px/dem/neighbor.hpp"

#include <algorithm>
#include <cmath>

namespace px::dem {

void NeighborGrid::bin_particles(const ParticleStore& p, std::size_t count, double bin) {
  Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
  for (std::size_t a = 0; a < count; ++a) lo = lo.cwiseMin(p.x[a]), hi = hi.cwiseMax(p.x[a]);
  if (count == 0) lo.setZero(), hi.setZero();
  lo_ = lo;
  // Bins at least `bin` wide: nb = floor(extent / bin), edge = extent / nb >= bin.
  double edge = bin;
  for (int k = 0; k < 3; ++k) {
    const double ext = hi[k] - lo[k];
    nb_[k] = std::max(1, int(std::floor(ext / bin)));
    edge = std::max(edge, nb_[k] > 0 && ext > 0 ? ext / nb_[k] : bin);
  }
  // One edge for all axes (the largest needed), so bins are cubes of at least `bin`.
  inv_bin_ = 1.0 / edge;
  for (int k = 0; k < 3; ++k) nb_[k] = std::max(1, int(std::floor((hi[k] - lo[k]) * inv_bin_)));
  const std::size_t nbins = std::size_t(nb_[0]) * nb_[1] * nb_[2];
  start_.assign(nbins + 1, 0);
  cell_of_.resize(count);
  for (std::size_t a = 0; a < count; ++a) {
    int c[3];
    for (int k = 0; k < 3; ++k) c[k] = std::min(nb_[k] - 1, int((p.x[a][k] - lo_[k]) * inv_bin_));
    cell_of_[a] = std::uint32_t(c[0] + nb_[0] * (c[1] + std::size_t(nb_[1]) * c[2]));
    ++start_[cell_of_[a] + 1];
  }
  for (std::size_t b = 0; b < nbins; ++b) start_[b + 1] += start_[b];
  items_.resize(count);
  fill_.assign(start_.begin(), start_.end() - 1);
  for (std::size_t a = 0; a < count; ++a) items_[fill_[cell_of_[a]]++] = std::uint32_t(a);
}

void NeighborGrid::sort_order(const ParticleStore& p, double bin,
                              std::vector<std::uint32_t>& perm) {
  bin_particles(p, p.n_owned, bin);
  perm.assign(items_.begin(), items_.end()); // counting sort: stable within a bin
}

void NeighborGrid::build(const ParticleStore& p, double bin, double extra, PairList& out) {
  out.clear();
  const std::size_t n = p.size(), no = p.n_owned;
  bin_particles(p, n, bin);
  // Half stencil, z up (physics.md §8.2): (+1,0,0), (-1,+1,0), (0,+1,0), (+1,+1,0) and the nine
  // (dx, dy, +1). Together with the pairs inside a bin every pair of bins is visited once.
  static const int st[13][3] = {{1, 0, 0},  {-1, 1, 0}, {0, 1, 0},  {1, 1, 0}, {-1, -1, 1},
                                {0, -1, 1}, {1, -1, 1}, {-1, 0, 1}, {0, 0, 1}, {1, 0, 1},
                                {-1, 1, 1}, {0, 1, 1},  {1, 1, 1}};
  auto consider = [&](std::uint32_t a, std::uint32_t b) {
    if (a >= no && b >= no) return; // ghost-ghost: another rank's business
    const double rc = p.radius[a] + p.radius[b] + extra;
    if ((p.x[a] - p.x[b]).squaredNorm() >= rc * rc) return;
    if (p.id[a] > p.id[b]) std::swap(a, b);
    out.i.push_back(a), out.j.push_back(b);
  };
  for (int cz = 0; cz < nb_[2]; ++cz)
    for (int cy = 0; cy < nb_[1]; ++cy)
      for (int cx = 0; cx < nb_[0]; ++cx) {
        const std::size_t c = cx + nb_[0] * (cy + std::size_t(nb_[1]) * cz);
        const std::uint32_t b0 = start_[c], b1 = start_[c + 1];
        for (std::uint32_t u = b0; u < b1; ++u) {
          const std::uint32_t a = items_[u];
          for (std::uint32_t w = u + 1; w < b1; ++w) consider(a, items_[w]);
          for (const auto& s : st) {
            const int nx = cx + s[0], ny = cy + s[1], nz = cz + s[2];
            if (nx < 0 || ny < 0 || nx >= nb_[0] || ny >= nb_[1] || nz >= nb_[2]) continue;
            const std::size_t c2 = nx + nb_[0] * (ny + std::size_t(nb_[1]) * nz);
            for (std::uint32_t w = start_[c2]; w < start_[c2 + 1]; ++w) consider(a, items_[w]);
          }
        }
      }
  // Canonical order: by (smaller id, larger id). Each particle then accumulates its pair forces
  // in the order of its partners' ids on every rank count, so 1- and N-rank runs add the same
  // numbers in the same order (physics identical to the last bit, not just to round-off).
  keys_.resize(out.i.size());
  for (std::size_t k = 0; k < out.i.size(); ++k)
    keys_[k] = {p.id[out.i[k]], p.id[out.j[k]], out.i[k], out.j[k]};
  std::sort(keys_.begin(), keys_.end(),
            [](const Key& a, const Key& b) { return a.a != b.a ? a.a < b.a : a.b < b.b; });
  out.sqrt_meff.resize(keys_.size());
  for (std::size_t k = 0; k < keys_.size(); ++k) {
    const std::uint32_t a = keys_[k].i, b = keys_[k].j;
    out.i[k] = a, out.j[k] = b;
    out.sqrt_meff[k] = std::sqrt(p.mass[a] * p.mass[b] / (p.mass[a] + p.mass[b]));
  }
  out.shear.assign(out.i.size(), Vec3::Zero());
}

void NeighborGrid::id_order(const ParticleStore& p, std::vector<std::uint32_t>& perm) {
  perm.resize(p.n_owned);
  for (std::size_t k = 0; k < p.n_owned; ++k) perm[k] = std::uint32_t(k);
  std::sort(perm.begin(), perm.end(),
            [&](std::uint32_t a, std::uint32_t b) { return p.id[a] < p.id[b]; });
}

} // namespace px::dem
