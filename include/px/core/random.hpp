#pragma once
/// \file Counter-based random numbers: a value is a hash of (seed, id, draw), so it does not
/// depend on how many ranks draw or in which order (placement, prescribed random fields).
#include <cstdint>

namespace px {

inline std::uint64_t splitmix(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

/// Uniform number in [0, 1) from (seed, id, draw): splitmix64 hashing.
inline double hash_uniform(std::uint64_t seed, std::uint64_t id, std::uint64_t draw) {
  const std::uint64_t h =
      splitmix(splitmix(seed ^ 0x5851f42d4c957f2dULL) ^ splitmix(splitmix(id) + draw));
  return double(h >> 11) * (1.0 / 9007199254740992.0);
}

} // namespace px
