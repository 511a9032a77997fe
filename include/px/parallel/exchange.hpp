#pragma once
/// \file Particle communication between the blocks of a Decomposition: migration of owned
/// particles to their new owner (with contact and integrator history), creation of ghost
/// particles within the cutoff of a block face (26 neighbour channels, periodic images with a
/// shift, also on one rank), and the per-step refresh of ghost fields; which fields travel is
/// the store's field table (dem/particles.hpp), never a list here.
/// Message order and receive order are fixed by the channel list, so no result depends on
/// message arrival order.
#include "px/dem/particles.hpp"
#include "px/grid/decomposition.hpp"

#include <cstddef>
#include <string_view>
#include <vector>

namespace px::parallel {

class ParticleExchange {
public:
  ParticleExchange(const grid::Decomposition& dec, double cutoff);

  /// Wrap periodic coordinates of the owned particles and set dest[i] to the owner rank of each
  /// (from its cell). Throws RuntimeFailure (collectively) if a particle jumped further than a
  /// neighbour block since the last rebuild.
  void assign_owners(dem::ParticleStore& p, std::vector<int>& dest);
  /// Send every owned particle with dest[i] != this rank to its owner, with its history rows
  /// (rows of kept particles are kept in order); dest[i] < 0 drops particle i (removed at the
  /// open top). Received particles and their rows are appended. Returns the number of particles
  /// sent by this rank.
  std::size_t migrate(dem::ParticleStore& p, dem::HistoryRows& hist, const std::vector<int>& dest);
  /// Rebuild the ghost lists and append ghosts (clears old ghosts).
  void build_ghosts(dem::ParticleStore& p);
  /// Refresh the fields with ghost policy EveryStep (positions with the periodic image shift,
  /// velocities, angular velocities) of all ghosts.
  void forward(dem::ParticleStore& p);
  /// Refresh one field of all ghosts from their owners (a model's state that changes within a
  /// force evaluation, e.g. iterated dipole moments). Throws std::logic_error for an unknown
  /// field.
  void forward_field(dem::ParticleStore& p, std::string_view name);
  MPI_Comm comm() const { return dec_.comm(); }
  /// Add the ghosts' values of the fields with ghost policy SumBack onto their owners, channel
  /// after channel in a fixed order (the same sum on any message timing). Does nothing without
  /// such a field.
  void reverse(dem::ParticleStore& p);
  /// The ghost send lists of the last build, channel after channel (checkpoints).
  void ghost_lists(std::vector<std::int64_t>& counts, std::vector<std::uint32_t>& idx) const;
  /// Recreate the ghosts from stored send lists (restart on the same layout): the same ghosts
  /// in the same slots as the build that made the lists.
  void restore_ghosts(dem::ParticleStore& p, const std::vector<std::int64_t>& counts,
                      const std::vector<std::uint32_t>& idx);

  double cutoff() const { return cutoff_; }

private:
  void send_ghosts(dem::ParticleStore& p); ///< counts, static data and a forward()
  struct Channel {
    int offset[3];
    int send_rank = -1, recv_rank = -1; ///< -1: no neighbour that way
    Vec3 shift{0, 0, 0};                ///< added to positions sent this way
    std::vector<std::uint32_t> send_idx;
    std::size_t recv_count = 0, recv_start = 0;
  };
  const grid::Decomposition& dec_;
  double cutoff_;
  std::vector<Channel> ch_;
  std::vector<int> neighbours_; ///< unique ranks of all channels (not self), sorted
  std::vector<std::vector<double>> sbuf_, rbuf_;
  std::vector<std::vector<char>> mbuf_s_, mbuf_r_, cbuf_s_, cbuf_r_;
  /// The store's fields by policy, listed at each ghost build / migration (not per step).
  std::vector<const dem::Field*> moving_, setup_, refresh_, summed_;
  /// forward() of these fields
  void forward_fields(const std::vector<const dem::Field*>& fields);
  std::vector<const dem::Field*> one_; ///< forward_field()'s list (no allocation per call)
  std::vector<std::uint32_t> keep_;
};

} // namespace px::parallel
