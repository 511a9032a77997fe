#pragma once
/// \file Checkpoint files: parallel HDF5 (float64, every rank in every collective call) inside a
/// 512-byte user block that HDF5 leaves alone. The user block holds a magic, the format version,
/// the file length, a CRC-32 of the whole file and a "complete" word written last, so a reader
/// rejects a missing, foreign, truncated, corrupted, unfinished or incompatible file with one
/// message before HDF5 sees it. A file is written as NAME.tmp, closed, checksummed, marked
/// complete, fsynced and renamed, so a crash mid-write never touches the last good checkpoint.
///
/// Data are per-rank blocks concatenated in rank order (`block`), with each rank's element
/// count stored beside them, so the same rank count reads its own block back exactly and any
/// other rank count can read any range.
#include <cstdint>
#include <mpi.h>
#include <string>
#include <vector>

namespace px::io {

inline constexpr std::uint32_t kCheckpointFormat = 1;

class CheckpointWriter {
public:
  /// Create `path`.tmp (collective).
  CheckpointWriter(MPI_Comm comm, const std::string& path);
  ~CheckpointWriter();
  CheckpointWriter(const CheckpointWriter&) = delete;
  CheckpointWriter& operator=(const CheckpointWriter&) = delete;

  /// Root attributes; every rank passes the same value.
  void attr(const std::string& name, std::int64_t v);
  void attr(const std::string& name, double v);
  void attr(const std::string& name, const std::string& v);
  /// This rank's block of `n` elements of `comp` scalars each (collective); the dataset holds
  /// all ranks' blocks in rank order, `name`.count the per-rank element counts.
  template <class T>
  void block(const std::string& name, const T* data, std::size_t n, int comp = 1);
  template <class T> void block(const std::string& name, const std::vector<T>& v, int comp = 1) {
    block(name, v.data(), v.size() / std::size_t(comp), comp);
  }
  /// A dataset in a global index space: this rank writes [start, start + n) of `total`
  /// elements (PETSc natural-ordering vectors).
  void range(const std::string& name, const double* data, std::int64_t start, std::int64_t n,
             std::int64_t total);
  /// Close, checksum, mark complete, fsync and rename (collective). Returns the file size.
  std::uint64_t commit();

private:
  /// Collective: every rank passes what failed locally ("" if nothing); if any rank failed, all
  /// throw the same OutputError (file, cause, free space) and the destructor removes the .tmp.
  void agree(const std::string& mine);
  /// A scalar root attribute of HDF5 types file_type / mem_type (hid_t), agreed on.
  void scalar_attr(const std::string& name, std::int64_t file_type, std::int64_t mem_type,
                   const void* v);
  void write_slab(const std::string& name, std::int64_t mem, const void* data, std::uint64_t start,
                  std::uint64_t n, std::uint64_t total);
  MPI_Comm comm_;
  int rank_ = 0, size_ = 1;
  std::string path_, tmp_;
  std::int64_t file_ = -1, dxpl_ = -1; ///< HDF5 ids (hid_t)
  bool failed_ = false;
  int (*old_handler_)(std::int64_t, void*) = nullptr; ///< HDF5's automatic error printing, restored
  void* old_data_ = nullptr;
};

class CheckpointReader {
public:
  /// Verify the user block and checksum (collective; throws InputError naming the file and what
  /// is wrong), then open the file with the MPI-IO driver.
  CheckpointReader(MPI_Comm comm, const std::string& path);
  ~CheckpointReader();
  CheckpointReader(const CheckpointReader&) = delete;
  CheckpointReader& operator=(const CheckpointReader&) = delete;

  const std::string& path() const { return path_; }
  bool has(const std::string& name) const;
  std::int64_t attr_int(const std::string& name) const;
  double attr_real(const std::string& name) const;
  std::string attr_string(const std::string& name) const;
  /// Per-writer-rank element counts of a block dataset.
  std::vector<std::int64_t> counts(const std::string& name) const;
  /// Elements [start, start + n) of a dataset of `comp` scalars per element (collective in the
  /// sense that every rank must call it; n may be 0).
  template <class T>
  void read(const std::string& name, std::int64_t start, std::int64_t n, int comp,
            std::vector<T>& out) const;
  /// Block of writer rank `r`.
  template <class T>
  void read_block(const std::string& name, int r, int comp, std::vector<T>& out) const;

  /// Number of values of a 1-D dataset (throws InputError if missing). Collective-safe.
  std::int64_t extent(const std::string& name) const;

private:
  [[noreturn]] void bad(const std::string& what) const;
  MPI_Comm comm_;
  std::string path_;
  std::int64_t file_ = -1, dxpl_ = -1; ///< HDF5 ids (hid_t)
};

/// Newest complete checkpoint file in `dir` (by step in the name), or "" if none.
std::string latest_checkpoint(const std::string& dir);
/// Path of the checkpoint of `step` in `dir`.
std::string checkpoint_path(const std::string& dir, std::int64_t step);
/// Move the checkpoints of steps after `step` into `dir`/abandoned (rank 0 only): a run
/// restarted from an older checkpoint must not find them as `latest`. Returns how many.
int set_aside_later_checkpoints(const std::string& dir, std::int64_t step);
/// Delete all but the newest `keep` checkpoints in `dir` (rank 0 only; leaves .tmp files of a
/// checkpoint being written alone).
void prune_checkpoints(const std::string& dir, int keep);

} // namespace px::io
