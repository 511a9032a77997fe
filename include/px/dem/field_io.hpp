#pragma once
/// \file The particle fields of a checkpoint: every field of the store's table with
/// checkpoint = true is the block dataset "dem/<name>" (one row per owned particle, in storage
/// order), and the attribute "dem.fields" lists them with the model that declared each, so a
/// restart names a field that one of the case and the file has and the other has not.
#include "px/dem/particles.hpp"

#include <functional>
#include <string>

namespace px::io {
class CheckpointWriter;
class CheckpointReader;
} // namespace px::io

namespace px::dem {

/// Write the owned particles' checkpointed fields (collective).
void write_fields(io::CheckpointWriter& w, const ParticleStore& p);
/// The file's particle fields against the store's: throws InputError (the same verdict on every
/// rank: all read the same attribute) naming the first field one side lacks and its model.
void check_fields(const io::CheckpointReader& r, const ParticleStore& p);
/// Exact restart: the owned particles of writer rank `rank` in storage order (ghosts none).
/// Returns "" or what is wrong (per-rank counts that disagree); the caller agrees on it.
std::string read_fields_exact(const io::CheckpointReader& r, int rank, ParticleStore& p);
/// Portable restart: stream the whole particle table in chunks and append the particles for
/// which mine(position) holds (collective: every rank reads every chunk).
void read_fields_portable(const io::CheckpointReader& r, std::int64_t total,
                          const std::function<bool(const Vec3&)>& mine, ParticleStore& p);

} // namespace px::dem
