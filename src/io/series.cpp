#include "px/io/series.hpp"

#include "px/core/error.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace px::io {

namespace fs = std::filesystem;

namespace {
std::string read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}
bool is_step(std::string_view f) {
  return !f.empty() && f.size() <= 18 &&
         std::all_of(f.begin(), f.end(), [](char ch) { return ch >= '0' && ch <= '9'; });
}
} // namespace

std::string truncate_series(const std::string& text, const std::string& header, std::int64_t step,
                            int& dropped) {
  dropped = 0;
  const auto commas = std::count(header.begin(), header.end(), ',');
  std::string out = header + '\n';
  std::size_t at = 0;
  bool first_line = true;
  std::int64_t last = -1;
  while (at < text.size()) {
    const std::size_t nl = text.find('\n', at);
    if (nl == std::string::npos) { // a torn last line (the writer was killed mid-row)
      ++dropped;
      break;
    }
    const std::string_view line(text.data() + at, nl - at);
    at = nl + 1;
    if (first_line) {
      first_line = false;
      if (line == header) continue;
      // not our header (lost in a crash before its first flush, or torn): the line is judged
      // as a row
    }
    const std::string_view f0 = line.substr(0, line.find(','));
    bool keep = std::count(line.begin(), line.end(), ',') == commas && is_step(f0);
    if (keep) {
      const std::int64_t s = std::stoll(std::string(f0));
      keep = s <= step && s >= last; // rows of one step may repeat (profiles: one per layer)
      if (keep) last = s;
    }
    if (keep)
      out.append(line).push_back('\n');
    else
      ++dropped;
  }
  return out;
}

Series::Series(MPI_Comm comm, std::string path, std::int64_t first, const std::string& header)
    : comm_(comm), path_(std::move(path)) {
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  std::string err;
  int resumed = 0;
  if (rank == 0) {
    std::error_code ec;
    if (first > 0 && fs::exists(path_, ec)) {
      int dropped = 0;
      const std::string kept = truncate_series(read_all(path_), header, first, dropped);
      const std::string tmp = path_ + ".tmp";
      std::FILE* t = std::fopen(tmp.c_str(), "w");
      if (!t || std::fwrite(kept.data(), 1, kept.size(), t) != kept.size() || std::fflush(t) != 0 ||
          ::fsync(fileno(t)) != 0)
        err = fmt::format("cannot rewrite {} for the restart: {}", path_, std::strerror(errno));
      if (t) std::fclose(t);
      if (err.empty() && std::rename(tmp.c_str(), path_.c_str()) != 0)
        err = fmt::format("cannot replace {}: {}", path_, std::strerror(errno));
      resumed = 1;
      if (err.empty()) file_ = std::fopen(path_.c_str(), "a");
    } else {
      file_ = std::fopen(path_.c_str(), "w");
      if (file_ && std::fprintf(file_, "%s\n", header.c_str()) < 0) error_ = errno;
    }
    if (err.empty() && !file_)
      err = fmt::format("cannot write {}: {}", path_, std::strerror(errno));
  }
  const std::string e = first_error(comm, err);
  if (!e.empty()) throw OutputError(e);
  MPI_Bcast(&resumed, 1, MPI_INT, 0, comm);
  resumed_ = resumed != 0;
}

Series::~Series() {
  if (file_) std::fclose(file_);
}

void Series::append(const std::string& line) {
  if (std::fwrite(line.data(), 1, line.size(), file_) != line.size() ||
      std::fputc('\n', file_) == EOF)
    if (!error_) error_ = errno ? errno : EIO;
}

void Series::lines(std::string_view text) {
  if (file_ && std::fwrite(text.data(), 1, text.size(), file_) != text.size())
    if (!error_) error_ = errno ? errno : EIO;
}

void Series::flush() {
  std::string err;
  if (file_) {
    if ((std::fflush(file_) != 0 || ::fsync(fileno(file_)) != 0) && !error_)
      error_ = errno ? errno : EIO;
    if (error_) err = fmt::format("cannot write {}: {}", path_, std::strerror(error_));
  }
  const std::string e = first_error(comm_, err);
  if (!e.empty()) throw OutputError(e);
}

} // namespace px::io

namespace px::io {

namespace {
/// "" if a file can be created, written and removed in folder `p`, else the cause.
std::string probe_write(const fs::path& p) {
  const std::string probe = (p / fmt::format(".px-write-test-{}", ::getpid())).string();
  std::string err;
  std::FILE* f = std::fopen(probe.c_str(), "w");
  if (!f || std::fputs("px\n", f) < 0 || std::fflush(f) != 0) err = std::strerror(errno);
  if (f) std::fclose(f);
  std::error_code ec;
  fs::remove(probe, ec);
  return err;
}
} // namespace

void prepare_output_folder(MPI_Comm comm, const std::string& dir, bool create) {
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  std::string err;
  if (rank == 0) {
    const std::string key = fmt::format("output.directory = \"{}\"", dir);
    std::error_code ec;
    if (dir.empty()) {
      err = "output.directory is empty: give a folder (e.g. \"output/mycase\") or --output DIR";
    } else if (fs::exists(dir, ec) && !fs::is_directory(dir, ec)) {
      err = fmt::format("{}: exists and is not a folder", key);
    } else if (create) {
      fs::create_directories(dir, ec);
      if (ec)
        err = fmt::format("{}: cannot create it: {}", key, ec.message());
      else if (const std::string w = probe_write(dir); !w.empty())
        err = fmt::format("{}: cannot write into it: {}", key, w);
    } else { // --check creates nothing: the nearest existing folder must take new files
      fs::path p = fs::absolute(dir, ec);
      while (!fs::exists(p, ec) && p.has_parent_path() && p != p.parent_path()) p = p.parent_path();
      if (!fs::is_directory(p, ec))
        err = fmt::format("{}: cannot be created: {} is not a folder", key, p.string());
      else if (const std::string w = probe_write(p); !w.empty())
        err = fmt::format("{}: {} cannot be written into: {}", key, p.string(), w);
    }
  }
  const std::string e = first_error(comm, err);
  if (!e.empty()) throw InputError(e);
}

} // namespace px::io
