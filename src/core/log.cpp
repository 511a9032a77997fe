#include "px/core/log.hpp"

#include <cstdio>

namespace px {

Log::Log(MPI_Comm comm, bool quiet) : quiet_(quiet) {
  MPI_Comm_rank(comm, &rank_);
}

void Log::info(std::string_view line) const {
  if (rank_ != 0 || quiet_) return;
  std::fwrite(line.data(), 1, line.size(), stdout);
  std::fputc('\n', stdout);
  std::fflush(stdout);
}

void Log::warn(std::string_view line) const {
  if (rank_ != 0) return;
  std::fputs("warning: ", stderr);
  std::fwrite(line.data(), 1, line.size(), stderr);
  std::fputc('\n', stderr);
  std::fflush(stderr);
}

} // namespace px
