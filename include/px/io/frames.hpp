#pragma once
/// \file HDF5 frames of a run, written by all ranks collectively with parallel HDF5 (MPI-IO),
/// plus an XDMF index so ParaView opens the time series. One file per frame,
/// `<output>/frames/frame_<step>.h5`, written under a temporary name and renamed after the
/// collective close. Layout (docs/output.md):
///   /particles/{id, type, position, velocity, omega, radius, density, and the output fields
///               the case names}   (N, N x 3): the particle field table's output fields
///   /fluid/{voidage, pressure, velocity}   (nz, ny, nx[, 3]), cell centres
/// with attributes step and time on the root group. No rank gathers anything: each writes its
/// own hyperslab, and a rank without particles selects nothing but still takes part.
#include "px/config/case.hpp"
#include "px/dem/particles.hpp"

#include <cstdint>
#include <mpi.h>
#include <string>
#include <vector>

namespace px::fluid {
class Solver;
}

namespace px::io {

class FrameWriter {
public:
  /// `p`: the particle store of a case with particles (its field table sets the particle
  /// datasets: the output fields with output_always, density, then output.particle_fields).
  FrameWriter(MPI_Comm comm, const config::Case& c, const dem::ParticleStore* p = nullptr);
  /// After each frame, fsync the file (rank 0) so the timing covers the disk, not the page
  /// cache (benchmarks; checkpoints).
  void set_fsync(bool on) { fsync_ = on; }
  /// Write one frame (collective). Either source may be null.
  void write(std::int64_t step, double time, const dem::ParticleStore* p, fluid::Solver* f);
  /// Continue a run restarted at `step`: index the frames written up to it, delete later
  /// ones (they belong to the abandoned continuation) and rewrite the XDMF index; step -1 (a
  /// run from the start) deletes the frames an earlier run left in the folder. Collective.
  void resume(std::int64_t step);
  /// The I/O mode HDF5 reports for the last particle write ("collective", "independent", ...).
  const std::string& io_mode() const { return io_mode_; }
  double seconds() const { return seconds_; }
  int frames() const { return int(frames_.size()); }
  /// Size of the last frame file [bytes] (rank 0; 0 elsewhere).
  std::uintmax_t last_bytes() const { return last_bytes_; }

private:
  struct Frame {
    std::int64_t step;
    double time;
    std::string file;
    std::int64_t particles;
  };
  void write_xdmf() const;
  /// The particle datasets in order; nullptr: density (mass over volume, derived).
  std::vector<const dem::Field*> columns_;
  MPI_Comm comm_;
  int rank_ = 0;
  const config::Case& c_;
  std::string dir_;
  std::vector<Frame> frames_;
  std::array<int, 3> cells_{0, 0, 0};
  bool has_fluid_ = false, has_particles_ = false, fsync_ = false;
  std::string io_mode_;
  double seconds_ = 0;
  std::uintmax_t last_bytes_ = 0;
  std::vector<double> buf_d_;
  std::vector<float> buf_f_;
  std::vector<std::int64_t> buf_i64_;
  std::vector<std::int32_t> buf_i32_;
};

} // namespace px::io
