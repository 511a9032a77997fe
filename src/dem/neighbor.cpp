#include "px/dem/neighbor.hpp"

#include <algorithm>
#include <cmath>

namespace px::dem {

void NeighborGrid::bin_particles(const ParticleStore& p, std::size_t count, double bin) {
  Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
  for (std::size_t a = 0; a < count; ++a) lo = lo.cwiseMin(p.x[a]), hi = hi.cwiseMax(p.x[a]);
  if (count == 0) lo.setZero(), hi.setZero();
  lo_ = lo;
  // nb = floor(extent / bin) bins of edge `bin` per axis; the last one absorbs the remainder
  // (index clamped below), so every bin is at least `bin` wide.
  inv_bin_ = 1.0 / bin;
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

namespace {
/// Resize with a capacity near the size: no doubling slack in large beds.
template <class V> void fit(V& v, std::size_t np) {
  if (v.capacity() < np || v.capacity() > np + np / 4 + 64) {
    V w;
    w.reserve(np + np / 20 + 64);
    v.swap(w);
  }
  v.resize(np);
}
} // namespace

void NeighborGrid::collect(const ParticleStore& p, double bin, double extra) {
  const std::size_t n = p.size(), no = p.n_owned;
  bin_particles(p, n, bin);
  // Rank of every slot in the canonical order. Owned particles are kept in it by the engine;
  // ghosts are sorted here and merged in. A pair is then one 64-bit key (rank of the member
  // first in that order, rank of the other): sorting the keys gives the canonical pair order.
  const CanonicalLess less = canonical_less(p);
  order_.resize(n);
  rank_.resize(n);
  ghost_.resize(n - no);
  for (std::size_t g = 0; g < n - no; ++g) ghost_[g] = std::uint32_t(no + g);
  std::sort(ghost_.begin(), ghost_.end(), less);
  {
    std::size_t a = 0, g = 0, k = 0;
    while (a < no || g < ghost_.size()) {
      const bool take_owned = g == ghost_.size() || (a < no && less(std::uint32_t(a), ghost_[g]));
      order_[k] = take_owned ? std::uint32_t(a++) : ghost_[g++];
      rank_[order_[k]] = std::uint32_t(k);
      ++k;
    }
  }
  // room for the last build's count and 1/16 more: a pushed-back vector would hold up to twice
  // the keys, and both copies while it grows (the largest scratch of a rebuild)
  keys_.clear();
  if (last_pairs_) keys_.reserve(last_pairs_ + last_pairs_ / 16 + 64);
  // Half stencil, z up (physics.md §8.2): (+1,0,0), (-1,+1,0), (0,+1,0), (+1,+1,0) and the nine
  // (dx, dy, +1). Together with the pairs inside a bin every pair of bins is visited once.
  static const int st[13][3] = {{1, 0, 0},  {-1, 1, 0}, {0, 1, 0},  {1, 1, 0}, {-1, -1, 1},
                                {0, -1, 1}, {1, -1, 1}, {-1, 0, 1}, {0, 0, 1}, {1, 0, 1},
                                {-1, 1, 1}, {0, 1, 1},  {1, 1, 1}};
  auto consider = [&](std::uint32_t a, std::uint32_t b) {
    if (a >= no && b >= no) return; // ghost-ghost: another rank's business
    const double rc = p.radius[a] + p.radius[b] + extra;
    if ((p.x[a] - p.x[b]).squaredNorm() >= rc * rc) return;
    std::uint64_t ra = rank_[a], rb = rank_[b];
    if (ra > rb) std::swap(ra, rb);
    keys_.push_back(ra << 32 | rb);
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
  // Canonical order: by (first member, second member) in the canonical particle order. Each
  // particle then accumulates its pair forces in the order of its partners on every rank count, so
  // 1- and N-rank runs add the same numbers in the same order (identical to the last bit, not just
  // to round-off).
  std::sort(keys_.begin(), keys_.end());
  last_pairs_ = keys_.size();
}

void NeighborGrid::release_scratch() {
  // Bins, orders and pair keys are needed during a build only: between rebuilds they would
  // hold about 50 B per particle (the keys alone 8 B per listed pair), and with a longer-range
  // list (dipoles: about 60 pairs per particle) some 500 B.
  release(start_), release(items_), release(cell_of_), release(fill_);
  release(order_), release(rank_), release(ghost_), release(keys_);
}

void NeighborGrid::build(const ParticleStore& p, double bin, double extra, PairList& out) {
  collect(p, bin, extra);
  const std::size_t np = keys_.size();
  fit(out.i, np), fit(out.j, np), fit(out.shear, np);
  for (std::size_t k = 0; k < np; ++k) {
    const std::uint32_t a = order_[keys_[k] >> 32], b = order_[keys_[k] & 0xffffffffu];
    out.i[k] = a, out.j[k] = b;
    out.shear[k].setZero();
  }
  release_scratch();
}

void NeighborGrid::build(const ParticleStore& p, double bin, double extra, PairIndex& out) {
  collect(p, bin, extra);
  const std::size_t np = keys_.size();
  fit(out.i, np), fit(out.j, np);
  for (std::size_t k = 0; k < np; ++k)
    out.i[k] = order_[keys_[k] >> 32], out.j[k] = order_[keys_[k] & 0xffffffffu];
  release_scratch();
}

void contact_subset(const ParticleStore& p, const PairIndex& near, double skin, PairList& out) {
  // the test of NeighborGrid::build's consider() with extra = skin, on the same operands (the
  // distance is symmetric to the bit), so the subset is the list a direct build would give
  std::size_t np = 0;
  for (std::size_t k = 0; k < near.size(); ++k) {
    const std::uint32_t a = near.i[k], b = near.j[k];
    const double rc = p.radius[a] + p.radius[b] + skin;
    np += (p.x[a] - p.x[b]).squaredNorm() < rc * rc;
  }
  fit(out.i, np), fit(out.j, np), fit(out.shear, np);
  std::size_t q = 0;
  for (std::size_t k = 0; k < near.size(); ++k) {
    const std::uint32_t a = near.i[k], b = near.j[k];
    const double rc = p.radius[a] + p.radius[b] + skin;
    if ((p.x[a] - p.x[b]).squaredNorm() >= rc * rc) continue;
    out.i[q] = a, out.j[q] = b;
    out.shear[q].setZero();
    ++q;
  }
}

void NeighborGrid::canonical_order(const ParticleStore& p, std::vector<std::uint32_t>& perm) {
  perm.resize(p.n_owned);
  for (std::size_t k = 0; k < p.n_owned; ++k) perm[k] = std::uint32_t(k);
  std::sort(perm.begin(), perm.end(), canonical_less(p));
}

namespace {
/// The 21 low bits of v spread to every third bit.
std::uint64_t spread3(std::uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffULL;
  v = (v | v << 16) & 0x1f0000ff0000ffULL;
  v = (v | v << 8) & 0x100f00f00f00f00fULL;
  v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
  v = (v | v << 2) & 0x1249249249249249ULL;
  return v;
}
} // namespace

std::int64_t spatial_key(const Vec3& x, double inv_edge) {
  std::uint64_t c[3];
  for (int k = 0; k < 3; ++k) {
    const double b = std::floor(x[k] * inv_edge);
    c[k] = b > 0 ? (b < 2097151.0 ? std::uint64_t(b) : 2097151u) : 0u;
  }
  return std::int64_t(spread3(c[0]) | spread3(c[1]) << 1 | spread3(c[2]) << 2);
}

} // namespace px::dem
