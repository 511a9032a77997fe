#pragma once
/// \file Time-series CSV files of a run (diagnostics.csv, fluid_diagnostics.csv, probes.csv,
/// profiles.csv, voidage_layers.csv; docs/output.md, "CSV series").
///
/// Every rank holds a Series and calls row() for every row: the arguments are evaluated on every
/// rank and only rank 0 formats and writes them, so a value that needs a collective (a global
/// sum) can never be computed on rank 0 alone. The first column is the step. On a restart
/// (first > 0) the file keeps its header and the complete rows up to the checkpoint's step;
/// rows after it, a torn last row and rows with the wrong number of columns go, and a missing
/// header is written again. flush() is called before every checkpoint (the rows up to the
/// checkpoint are on disk when it is), and reports a write error (full disk) on every rank.
#include <cstdint>
#include <cstdio>
#include <fmt/format.h>
#include <mpi.h>
#include <string>
#include <string_view>

namespace px::io {

class Series {
public:
  /// Collective over `comm`. Rank 0 opens (restart: truncates) the file; an error is thrown as
  /// OutputError on every rank, naming the file and the cause (the folder itself was checked
  /// before any stepping, prepare_output_folder()).
  Series(MPI_Comm comm, std::string path, std::int64_t first, const std::string& header);
  ~Series();
  Series(const Series&) = delete;
  Series& operator=(const Series&) = delete;

  /// Append one line (the newline is added). Call on every rank; only rank 0 writes.
  template <class... A> void row(fmt::format_string<A...> f, A&&... a) {
    if (file_) append(fmt::vformat(f, fmt::make_format_args(a...)));
  }
  /// Append text of one or more complete lines, each ending in '\n' (rank 0 writes).
  void lines(std::string_view text);
  /// Collective: rank 0 flushes the rows to disk (fflush + fsync). A write error since the last
  /// flush throws OutputError on every rank, naming the file and the cause.
  void flush();
  /// Rows were kept from an earlier run (same on every rank).
  bool resumed() const { return resumed_; }
  const std::string& path() const { return path_; }

private:
  void append(const std::string& line);
  MPI_Comm comm_;
  std::string path_;
  std::FILE* file_ = nullptr; ///< rank 0 only
  int error_ = 0;             ///< errno of the first failed write (rank 0)
  bool resumed_ = false;
};

/// Rows kept by a restart at `step`: the file's text with the header (if it equals `header`)
/// and the complete rows whose first field is a step <= `step` and whose column count matches
/// the header's. `dropped` counts the lines removed. Pure function (tested on its own).
std::string truncate_series(const std::string& text, const std::string& header, std::int64_t step,
                            int& dropped);

} // namespace px::io

namespace px::io {

/// Check the output folder (output.directory or --output) before any stepping: an empty path,
/// a path whose existing part is a file, or a folder that cannot be written is an InputError
/// naming the key, the path and the cause. With `create` (a run) the folder is created and a
/// probe file written and removed in it; without (--check) nothing is created: the nearest
/// existing parent must be a writable folder. Collective (rank 0 tests, all ranks throw).
void prepare_output_folder(MPI_Comm comm, const std::string& dir, bool create);

} // namespace px::io
