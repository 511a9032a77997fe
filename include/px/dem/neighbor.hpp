#pragma once
/// \file Neighbour search on a grid of bins with the 13-cell half stencil (physics.md §8.2) and
/// the Verlet pair list it produces. One list at the longest range serves all pair models:
/// a pair is listed when |x_i - x_j| < r_i + r_j + skin, so a model with a longer range simply
/// builds the list with a larger `extra`. Each pair is stored once, the member first that
/// comes first in the canonical particle order (by sort key, then global id: CanonicalLess), so
/// a pair that two ranks both compute (one particle a ghost) is evaluated with identical
/// arithmetic on both.
#include "px/config/case.hpp"
#include "px/core/memory.hpp"
#include "px/dem/particles.hpp"

#include <cstdint>
#include <vector>

namespace px::dem {

/// Entries of a list whose tangential spring is set (a spring is zeroed when its pair parts).
inline std::size_t sprung_count(const std::vector<Vec3>& shear) {
  std::size_t n = 0;
  for (const Vec3& s : shear) n += s.squaredNorm() != 0;
  return n;
}

struct PairList {
  std::vector<std::uint32_t> i, j; ///< particle slots, i before j in the canonical order
  std::vector<Vec3> shear;         ///< tangential spring per pair [m]
  std::size_t size() const { return i.size(); }
  void clear() { i.clear(), j.clear(), shear.clear(); }
  /// Pairs with a tangential spring (touching: the ones a rebuild or a checkpoint carries).
  std::size_t sprung() const { return sprung_count(shear); }
};

/// Pair candidates of the longer-range models (no per-pair state): the same canonical order
/// as PairList.
struct PairIndex {
  std::vector<std::uint32_t> i, j; ///< particle slots, i before j in the canonical order
  std::size_t size() const { return i.size(); }
  void clear() { i.clear(), j.clear(); }
};

/// The contact list as the subset of `near` within r_i + r_j + skin (the same pairs, in the
/// same order, as NeighborGrid::build with extra = skin), springs zeroed.
void contact_subset(const ParticleStore& p, const PairIndex& near, double skin, PairList& out);

/// Particle-wall candidates (particles within r + skin of an active wall).
struct WallList {
  std::vector<std::uint32_t> i;
  std::vector<std::uint8_t> wall; ///< 0..5 = x-, x+, y-, y+, z-, z+
  std::vector<Vec3> shear;
  std::vector<double> sqrt_m; ///< sqrt(m_i): the wall's m* is m_i [kg^0.5]
  std::size_t size() const { return i.size(); }
  void clear() { i.clear(), wall.clear(), shear.clear(), sqrt_m.clear(); }
  std::size_t sprung() const { return sprung_count(shear); } ///< as PairList::sprung
};

/// The Morton key (z order, 21 bits per axis) of the search bin of edge 1 / inv_edge that holds
/// x, bins counted from the domain's origin (clamped to [0, 2^21)): particles sorted by it are
/// near in memory when they are near in space.
std::int64_t spatial_key(const Vec3& x, double inv_edge);

/// neighbor.sort = "spatial" in a case with particles: the store declares sort_key and every
/// rebuild sets it (the field's declaration and the engine ask this one function).
inline bool spatial_sort(const config::Case& c) {
  return c.spatial_sort && c.ntypes() > 0;
}

/// The canonical particle order: by sort_key (when the store has it: neighbor.sort =
/// "spatial"), then by global id. It depends only on the particles (ghosts carry their owner's
/// key), never on the layout, so every rank count lists a pair the same way round and every
/// particle adds its pair forces in the same order.
struct CanonicalLess {
  const std::int64_t* key; ///< nullptr: by id only
  const std::int64_t* id;
  bool operator()(std::uint32_t a, std::uint32_t b) const {
    if (key && key[a] != key[b]) return key[a] < key[b];
    return id[a] < id[b];
  }
};
inline CanonicalLess canonical_less(const ParticleStore& p) {
  return {p.sort_key.empty() ? nullptr : p.sort_key.data(), p.id.data()};
}

class NeighborGrid {
public:
  /// Build the pair list over owned + ghost particles of `p`: pairs with at least one owned
  /// particle and distance < r_i + r_j + extra. `bin` is the bin edge (>= d_max + extra).
  /// Precondition: owned particles are in the canonical order (Engine::rebuild keeps them so).
  void build(const ParticleStore& p, double bin, double extra, PairList& out);
  /// The same pairs as build(), without per-pair state (the longer-range list).
  void build(const ParticleStore& p, double bin, double extra, PairIndex& out);
  /// Permutation of owned particles into the canonical order (canonical_less). With the
  /// canonical pair order this makes results independent of the rank count; with the spatial
  /// key it also keeps neighbours close in memory however mixed the bed has become.
  void canonical_order(const ParticleStore& p, std::vector<std::uint32_t>& perm);
  /// Bytes held by the bins, orders and pair keys (0 between builds: a build frees them).
  std::size_t scratch_bytes() const {
    std::size_t b = capacity_bytes(keys_);
    for (const auto* v : {&start_, &items_, &cell_of_, &fill_, &order_, &rank_, &ghost_})
      b += capacity_bytes(*v);
    return b;
  }

private:
  void bin_particles(const ParticleStore& p, std::size_t count, double bin);
  /// The canonical pair keys into keys_ (sorted).
  void collect(const ParticleStore& p, double bin, double extra);
  void release_scratch(); ///< frees the bins, orders and keys after a build
  Vec3 lo_;
  double inv_bin_ = 1;
  int nb_[3] = {1, 1, 1};
  std::vector<std::uint32_t> start_, items_, cell_of_, fill_;
  std::vector<std::uint32_t> order_, rank_, ghost_; ///< slots in canonical order, and inverse
  std::vector<std::uint64_t> keys_;                 ///< (rank of first, rank of second)
  std::size_t last_pairs_ = 0; ///< pairs of the last build (the keys' reservation)
};

} // namespace px::dem
