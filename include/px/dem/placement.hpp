#pragma once
/// \file Initial placement of particles: lattice fills (count or bulk volume, optional jitter and
/// random velocity), reading positions/radii from a file (LAMMPS data or CSV), and lateral
/// tiling of a settled bed. Every rank walks the same global sequence and keeps only the
/// particles its block owns, so no rank stores all particles. Random numbers come from a
/// counter-based hash of (seed, global id, draw), so the state does not depend on the rank count.
#include "px/config/case.hpp"
#include "px/core/random.hpp"
#include "px/dem/particles.hpp"
#include "px/grid/decomposition.hpp"

#include <cstdint>

namespace px::dem {

using px::hash_uniform;
/// One diameter drawn from a size distribution for particle `id` [m].
double sample_diameter(const config::SizeDistribution& s, std::uint64_t seed, std::uint64_t id);
/// A property of particle `id` drawn from its distribution about `value` (the draws from
/// `draw` on, a stream of the property's own).
double sample_property(double value, const config::PropertyDistribution& d, std::uint64_t seed,
                       std::uint64_t id, std::uint64_t draw);
/// Draw streams of the per-particle properties (apart from the diameter's and the jitter's).
inline constexpr std::uint64_t kDensityDraw = 1000, kSusceptibilityDraw = 3000;

/// Refuse lattice fills that no rank of this job could hold, even spread evenly (InputError
/// naming the count, the memory per rank needed and the node's). Collective over dec.comm().
void check_memory(const config::Case& c, const grid::Decomposition& dec);

/// Place all particles of the case into `p` (owned ones only), after check_memory(). Returns
/// the global count. Collective.
std::int64_t place_particles(const config::Case& c, const grid::Decomposition& dec,
                             ParticleStore& p);

} // namespace px::dem
