#pragma once
/// \file Logging on rank 0 of a communicator. Messages from other ranks are dropped, so call
/// these collectively or with values that are already reduced.
#include <fmt/format.h>
#include <mpi.h>
#include <string_view>

namespace px {

class Log {
public:
  explicit Log(MPI_Comm comm, bool quiet = false);
  bool root() const { return rank_ == 0; }
  /// Print one line on rank 0 (stdout), flushed.
  void info(std::string_view line) const;
  /// Print one warning line on rank 0 (stderr), flushed.
  void warn(std::string_view line) const;
  template <class... A> void infof(fmt::format_string<A...> f, A&&... a) const {
    if (rank_ == 0 && !quiet_) info(fmt::format(f, std::forward<A>(a)...));
  }
  template <class... A> void warnf(fmt::format_string<A...> f, A&&... a) const {
    if (rank_ == 0) warn(fmt::format(f, std::forward<A>(a)...));
  }

private:
  int rank_ = 0;
  bool quiet_ = false;
};

} // namespace px
