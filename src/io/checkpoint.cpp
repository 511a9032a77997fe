#include "px/io/checkpoint.hpp"

#include "px/core/error.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <fmt/format.h>
#include <hdf5.h>
#include <sys/stat.h>
#include <type_traits>
#include <unistd.h>
#include <zlib.h>

namespace px::io {

namespace fs = std::filesystem;

static_assert(std::is_same_v<hid_t, std::int64_t>, "hid_t is stored as int64_t in the header");

namespace {
template <class T> hid_t h5_type();
template <> hid_t h5_type<double>() {
  return H5T_NATIVE_DOUBLE;
}
template <> hid_t h5_type<std::int64_t>() {
  return H5T_NATIVE_INT64;
}
template <> hid_t h5_type<std::int32_t>() {
  return H5T_NATIVE_INT32;
}
template <> hid_t h5_type<std::uint32_t>() {
  return H5T_NATIVE_UINT32;
}
template <> hid_t h5_type<std::uint8_t>() {
  return H5T_NATIVE_UINT8;
}

// ---- user block -------------------------------------------------------------------------------
constexpr std::size_t kUserBlock = 512;
constexpr char kMagic[8] = {'P', 'X', 'C', 'K', 'P', 'T', '\r', '\n'};
constexpr std::uint32_t kComplete = 0x454e4f44;  // the bytes "DONE": written last
constexpr std::size_t kCrcAt = 24, kCrcEnd = 32; // crc (4 bytes) + complete (4): not summed

struct Header {
  char magic[8];
  std::uint32_t format;
  std::uint32_t reserved;
  std::uint64_t size;
  std::uint32_t crc;
  std::uint32_t complete;
};
static_assert(sizeof(Header) == 32);

void h5check(herr_t e, const std::string& what) {
  if (e < 0) throw RuntimeFailure(fmt::format("HDF5 call failed: {}", what));
}
hid_t h5id(hid_t id, const std::string& what) {
  if (id < 0) throw RuntimeFailure(fmt::format("HDF5 call failed: {}", what));
  return id;
}

/// The HDF5 error stack of the last failed call, innermost last ("; "-joined), e.g. "...;
/// MPI_File_write_at_all failed; No space left on device".
std::string h5_error_text() {
  // the three innermost entries: where the failure was detected, and its first callers
  std::vector<std::string> entries;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_UPWARD,
      [](unsigned, const H5E_error2_t* e, void* data) -> herr_t {
        auto& v = *static_cast<std::vector<std::string>*>(data);
        if (e->desc && *e->desc && v.size() < 3) v.emplace_back(e->desc);
        return 0;
      },
      &entries);
  return fmt::format("{}", fmt::join(entries, "; "));
}

/// Free bytes on the file system that holds `path` (-1 if unknown).
long long free_bytes(const std::string& path) {
  std::error_code ec;
  const auto sp = fs::space(fs::path(path).parent_path(), ec);
  return ec ? -1 : static_cast<long long>(sp.available);
}

/// Start of rank r's share of the checksum: rank 0 always takes the whole user block, which it
/// wrote itself (no cross-node cache coherence needed for it).
std::uint64_t crc_share(std::uint64_t size, int r, int nr) {
  if (r == 0) return 0;
  if (r >= nr) return size;
  return std::min(size,
                  std::max<std::uint64_t>(kUserBlock, size * std::uint64_t(r) / std::uint64_t(nr)));
}

/// CRC-32 of the file, the bytes [24, 32) (crc and complete word) counted as zero. Every rank
/// sums one contiguous share; rank 0 combines them in order (zlib's crc32_combine).
std::uint32_t parallel_crc(MPI_Comm comm, const std::string& path, std::uint64_t size) {
  int rank = 0, nr = 1;
  MPI_Comm_rank(comm, &rank);
  MPI_Comm_size(comm, &nr);
  const std::uint64_t a = crc_share(size, rank, nr), b = crc_share(size, rank + 1, nr);
  uLong crc = crc32(0L, Z_NULL, 0);
  int ok = 1;
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) ok = 0;
  std::vector<unsigned char> buf(std::size_t(1) << 22);
  for (std::uint64_t off = a; ok && off < b;) {
    const std::size_t want = std::size_t(std::min<std::uint64_t>(buf.size(), b - off));
    const ssize_t got = ::pread(fd, buf.data(), want, off_t(off));
    if (got <= 0) {
      ok = 0;
      break;
    }
    for (std::uint64_t q = std::max(off, std::uint64_t(kCrcAt));
         q < std::min(off + std::uint64_t(got), std::uint64_t(kCrcEnd)); ++q)
      buf[q - off] = 0;
    crc = crc32_z(crc, buf.data(), std::size_t(got));
    off += std::uint64_t(got);
  }
  if (fd >= 0) ::close(fd);
  int all_ok = 0;
  MPI_Allreduce(&ok, &all_ok, 1, MPI_INT, MPI_MIN, comm);
  if (!all_ok) throw RuntimeFailure(fmt::format("cannot read {} back for its checksum", path));
  std::vector<unsigned long> crcs(static_cast<std::size_t>(nr));
  unsigned long mine = crc;
  MPI_Gather(&mine, 1, MPI_UNSIGNED_LONG, crcs.data(), 1, MPI_UNSIGNED_LONG, 0, comm);
  unsigned long total = 0;
  if (rank == 0) {
    total = crcs[0];
    for (int r = 1; r < nr; ++r) {
      const std::uint64_t len = crc_share(size, r + 1, nr) - crc_share(size, r, nr);
      total = crc32_combine(total, crcs[std::size_t(r)], z_off_t(len));
    }
  }
  MPI_Bcast(&total, 1, MPI_UNSIGNED_LONG, 0, comm);
  return std::uint32_t(total);
}

void write_all(int fd, const void* p, std::size_t n, off_t at, const std::string& path) {
  if (::pwrite(fd, p, n, at) != ssize_t(n))
    throw RuntimeFailure(
        fmt::format("cannot write the header of {}: {}", path, std::strerror(errno)));
}

} // namespace

// ---- writer -----------------------------------------------------------------------------------

CheckpointWriter::CheckpointWriter(MPI_Comm comm, const std::string& path)
    : comm_(comm), path_(path), tmp_(path + ".tmp") {
  MPI_Comm_rank(comm, &rank_);
  MPI_Comm_size(comm, &size_);
  // HDF5's own error printing is off while the writer lives: a failure is reported once, as an
  // OutputError naming the file and HDF5's cause.
  H5Eget_auto2(H5E_DEFAULT, &old_handler_, &old_data_);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  std::string err;
  const hid_t fapl = H5Pcreate(H5P_FILE_ACCESS), fcpl = H5Pcreate(H5P_FILE_CREATE);
  if (fapl < 0 || fcpl < 0 || H5Pset_fapl_mpio(fapl, comm, MPI_INFO_NULL) < 0 ||
      H5Pset_userblock(fcpl, kUserBlock) < 0)
    err = "HDF5 property lists: " + h5_error_text();
  else {
    file_ = H5Fcreate(tmp_.c_str(), H5F_ACC_TRUNC, fcpl, fapl);
    if (file_ < 0) err = "cannot create it: " + h5_error_text();
  }
  if (fcpl >= 0) H5Pclose(fcpl);
  if (fapl >= 0) H5Pclose(fapl);
  if (err.empty()) {
    dxpl_ = H5Pcreate(H5P_DATASET_XFER);
    if (dxpl_ < 0 || H5Pset_dxpl_mpio(dxpl_, H5FD_MPIO_COLLECTIVE) < 0)
      err = "HDF5 transfer list: " + h5_error_text();
  }
  agree(err);
}

CheckpointWriter::~CheckpointWriter() {
  if (dxpl_ >= 0) H5Pclose(dxpl_);
  if (file_ >= 0) H5Fclose(file_); // only after an exception (collective: all ranks threw)
  if (failed_ && rank_ == 0) {     // the incomplete file goes; the last good checkpoint stays
    std::error_code ec;
    fs::remove(tmp_, ec);
  }
  H5Eset_auto2(H5E_DEFAULT, old_handler_, old_data_);
}

void CheckpointWriter::agree(const std::string& mine) {
  const std::string e = first_error(comm_, mine);
  if (e.empty()) return;
  failed_ = true;
  const long long avail = free_bytes(tmp_);
  throw OutputError(fmt::format(
      "cannot write checkpoint {}: {}{}", tmp_, e,
      avail >= 0 ? fmt::format(" ({} bytes free on its file system)", avail) : std::string()));
}

namespace {
/// Run f, which makes HDF5 calls through h5check/h5id, and return what failed ("" if nothing).
template <class F> std::string attempt(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    const std::string h = h5_error_text();
    return h.empty() ? e.what() : fmt::format("{} ({})", e.what(), h);
  }
  return {};
}
} // namespace

void CheckpointWriter::scalar_attr(const std::string& name, std::int64_t file_type,
                                   std::int64_t mem_type, const void* v) {
  agree(attempt([&] {
    const hid_t sp = h5id(H5Screate(H5S_SCALAR), "space");
    const hid_t a =
        h5id(H5Acreate2(file_, name.c_str(), file_type, sp, H5P_DEFAULT, H5P_DEFAULT), name);
    h5check(H5Awrite(a, mem_type, v), name);
    H5Aclose(a), H5Sclose(sp);
  }));
}
void CheckpointWriter::attr(const std::string& name, std::int64_t v) {
  scalar_attr(name, H5T_STD_I64LE, H5T_NATIVE_INT64, &v);
}
void CheckpointWriter::attr(const std::string& name, double v) {
  scalar_attr(name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &v);
}
void CheckpointWriter::attr(const std::string& name, const std::string& v) {
  hid_t t = -1;
  agree(attempt([&] {
    t = h5id(H5Tcopy(H5T_C_S1), "string type");
    h5check(H5Tset_size(t, std::max<std::size_t>(1, v.size())), "string size");
  }));
  const std::string padded = v.empty() ? std::string(1, '\0') : v;
  scalar_attr(name, t, t, padded.data());
  H5Tclose(t);
}

namespace {
/// Select [start, start + n) of the 1-D file space `fs` and return the matching memory space;
/// a rank with n = 0 selects nothing in both but still takes part in the collective call.
hid_t select_range(hid_t fs, std::uint64_t start, std::uint64_t n) {
  if (n == 0) {
    h5check(H5Sselect_none(fs), "select none");
    const hid_t ms = h5id(H5Scopy(fs), "space");
    h5check(H5Sselect_none(ms), "select none");
    return ms;
  }
  const hsize_t st[1] = {hsize_t(start)}, ct[1] = {hsize_t(n)};
  h5check(H5Sselect_hyperslab(fs, H5S_SELECT_SET, st, nullptr, ct, nullptr), "hyperslab");
  return h5id(H5Screate_simple(1, ct, nullptr), "space");
}
} // namespace

void CheckpointWriter::write_slab(const std::string& name, std::int64_t mem, const void* data,
                                  std::uint64_t start, std::uint64_t n, std::uint64_t total) {
  // Two agreements: after the dataset is created (every rank must enter the collective write),
  // and after the write (a full disk shows on the ranks that aggregate the data).
  hid_t fs = -1, lcpl = -1, ftype = -1, d = -1, ms = -1;
  auto close = [&] {
    if (ms >= 0) H5Sclose(ms);
    if (d >= 0) H5Dclose(d);
    if (ftype >= 0) H5Tclose(ftype);
    if (lcpl >= 0) H5Pclose(lcpl);
    if (fs >= 0) H5Sclose(fs);
  };
  std::string err = attempt([&] {
    const hsize_t dims[1] = {hsize_t(total)};
    fs = h5id(H5Screate_simple(1, dims, nullptr), "space");
    lcpl = h5id(H5Pcreate(H5P_LINK_CREATE), "lcpl");
    h5check(H5Pset_create_intermediate_group(lcpl, 1), "intermediate groups");
    ftype = h5id(H5Tget_native_type(mem, H5T_DIR_DEFAULT), "type");
    d = h5id(H5Dcreate2(file_, name.c_str(), ftype, fs, lcpl, H5P_DEFAULT, H5P_DEFAULT),
             "create " + name);
    ms = select_range(fs, start, n);
  });
  try {
    agree(err);
  } catch (...) {
    close();
    throw;
  }
  static const double dummy = 0;
  err = attempt(
      [&] { h5check(H5Dwrite(d, mem, ms, fs, dxpl_, n ? data : &dummy), "write " + name); });
  close();
  agree(err);
}

template <class T>
void CheckpointWriter::block(const std::string& name, const T* data, std::size_t n, int comp) {
  const std::int64_t mine = std::int64_t(n);
  std::int64_t start = 0, total = 0;
  MPI_Exscan(&mine, &start, 1, MPI_INT64_T, MPI_SUM, comm_);
  if (rank_ == 0) start = 0;
  MPI_Allreduce(&mine, &total, 1, MPI_INT64_T, MPI_SUM, comm_);
  const auto c = std::uint64_t(comp);
  write_slab(name, h5_type<T>(), data, std::uint64_t(start) * c, std::uint64_t(n) * c,
             std::uint64_t(total) * c);
  write_slab(name + ".count", H5T_NATIVE_INT64, &mine, std::uint64_t(rank_), 1,
             std::uint64_t(size_));
}

void CheckpointWriter::range(const std::string& name, const double* data, std::int64_t start,
                             std::int64_t n, std::int64_t total) {
  write_slab(name, H5T_NATIVE_DOUBLE, data, std::uint64_t(start), std::uint64_t(n),
             std::uint64_t(total));
}

std::uint64_t CheckpointWriter::commit() {
  H5Pclose(dxpl_), dxpl_ = -1;
  const herr_t closed = H5Fclose(file_); // collective: flushes the metadata
  file_ = -1;
  agree(closed < 0 ? "closing it (the metadata flush) failed: " + h5_error_text() : "");
  // 1. rank 0 writes the header (crc and complete still zero), 2. all ranks checksum the file,
  // 3. rank 0 writes the crc, fsyncs, writes the complete word last, fsyncs and renames.
  std::uint64_t size = 0;
  int ok = 1;
  std::string err;
  int fd = -1;
  auto guarded = [&](auto&& f) {
    if (rank_ == 0 && ok) try {
        f();
      } catch (const std::exception& e) {
        ok = 0, err = e.what();
      }
    MPI_Bcast(&ok, 1, MPI_INT, 0, comm_);
    if (!ok) {
      if (fd >= 0) ::close(fd);
      fd = -1;
      agree(rank_ == 0 ? err : "checkpoint commit failed on rank 0"); // throws on every rank
    }
  };
  guarded([&] {
    size = fs::file_size(tmp_);
    fd = ::open(tmp_.c_str(), O_WRONLY);
    if (fd < 0) throw RuntimeFailure(fmt::format("cannot open {} for its header", tmp_));
    Header h{};
    std::memcpy(h.magic, kMagic, sizeof kMagic);
    h.format = kCheckpointFormat, h.size = size;
    write_all(fd, &h, sizeof h, 0, tmp_);
    const char note[] = "px-hpc checkpoint: an HDF5 file after this 512-byte user block. Header: "
                        "magic, format, size, CRC-32 of the file (its 8 bytes of crc and "
                        "complete word as zeros), complete word.\n";
    static_assert(sizeof note < kUserBlock - 64);
    write_all(fd, note, sizeof note - 1, 64, tmp_);
  });
  MPI_Bcast(&size, 1, MPI_UINT64_T, 0, comm_);
  const std::uint32_t crc = parallel_crc(comm_, tmp_, size);
  guarded([&] {
    write_all(fd, &crc, sizeof crc, off_t(offsetof(Header, crc)), tmp_);
    if (::fsync(fd) != 0)
      throw RuntimeFailure(fmt::format("cannot fsync {}: {}", tmp_, std::strerror(errno)));
    const std::uint32_t done = kComplete; // last: a file without it was never finished
    write_all(fd, &done, sizeof done, off_t(offsetof(Header, complete)), tmp_);
    if (::fsync(fd) != 0)
      throw RuntimeFailure(fmt::format("cannot fsync {}: {}", tmp_, std::strerror(errno)));
    ::close(fd);
    fd = -1;
    if (std::rename(tmp_.c_str(), path_.c_str()) != 0)
      throw RuntimeFailure(fmt::format("cannot rename {} to {}", tmp_, path_));
    const int dfd = ::open(fs::path(path_).parent_path().c_str(), O_RDONLY);
    if (dfd >= 0) ::fsync(dfd), ::close(dfd);
  });
  return size;
}

// ---- reader -----------------------------------------------------------------------------------

void CheckpointReader::bad(const std::string& what) const {
  throw InputError(fmt::format("restart file {}: {}", path_, what));
}

CheckpointReader::CheckpointReader(MPI_Comm comm, const std::string& path)
    : comm_(comm), path_(path) {
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  // Rank 0 checks the user block; everyone learns the verdict.
  std::string verdict;
  std::uint64_t size = 0;
  std::uint32_t crc = 0;
  if (rank == 0) {
    std::error_code ec;
    if (!fs::exists(path, ec))
      verdict = "file not found";
    else if (!fs::is_regular_file(path, ec))
      verdict = "not a regular file";
    else {
      size = fs::file_size(path, ec);
      Header h{};
      const int fd = ::open(path.c_str(), O_RDONLY);
      if (fd < 0)
        verdict = "cannot be opened for reading";
      else {
        const ssize_t got = ::pread(fd, &h, sizeof h, 0);
        ::close(fd);
        if (got != ssize_t(sizeof h) || std::memcmp(h.magic, kMagic, sizeof kMagic) != 0)
          verdict = "not a px-hpc checkpoint (no px-hpc header in its first bytes)";
        else if (h.format != kCheckpointFormat)
          verdict = fmt::format("checkpoint format version {} is not supported by this binary, "
                                "which reads version {}",
                                h.format, kCheckpointFormat);
        else if (h.complete != kComplete)
          verdict = "incomplete: the writer stopped before marking it complete (use an older "
                    "checkpoint)";
        else if (h.size != size)
          verdict = fmt::format("truncated or damaged: it has {} bytes, its header says {}", size,
                                h.size);
        else
          crc = h.crc;
      }
    }
  }
  int n = int(verdict.size());
  MPI_Bcast(&n, 1, MPI_INT, 0, comm);
  verdict.resize(std::size_t(n));
  MPI_Bcast(verdict.data(), n, MPI_CHAR, 0, comm);
  if (n) bad(verdict);
  MPI_Bcast(&size, 1, MPI_UINT64_T, 0, comm);
  MPI_Bcast(&crc, 1, MPI_UINT32_T, 0, comm);
  const std::uint32_t have = parallel_crc(comm, path, size);
  if (have != crc)
    bad(fmt::format("damaged: its CRC-32 is {:08x}, its header says {:08x} (a changed byte "
                    "somewhere in its {} bytes)",
                    have, crc, size));
  const hid_t fapl = h5id(H5Pcreate(H5P_FILE_ACCESS), "fapl");
  h5check(H5Pset_fapl_mpio(fapl, comm, MPI_INFO_NULL), "fapl_mpio");
  file_ = H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl);
  H5Pclose(fapl);
  if (file_ < 0) bad("HDF5 cannot open it");
  dxpl_ = h5id(H5Pcreate(H5P_DATASET_XFER), "dxpl");
  h5check(H5Pset_dxpl_mpio(dxpl_, H5FD_MPIO_COLLECTIVE), "dxpl_mpio");
}

CheckpointReader::~CheckpointReader() {
  if (dxpl_ >= 0) H5Pclose(dxpl_);
  if (file_ >= 0) H5Fclose(file_);
}

bool CheckpointReader::has(const std::string& name) const {
  return H5Aexists(file_, name.c_str()) > 0 || H5Lexists(file_, name.c_str(), H5P_DEFAULT) > 0;
}

std::int64_t CheckpointReader::attr_int(const std::string& name) const {
  if (H5Aexists(file_, name.c_str()) <= 0) bad(fmt::format("attribute '{}' is missing", name));
  std::int64_t v = 0;
  const hid_t a = h5id(H5Aopen(file_, name.c_str(), H5P_DEFAULT), name);
  h5check(H5Aread(a, H5T_NATIVE_INT64, &v), name);
  H5Aclose(a);
  return v;
}
double CheckpointReader::attr_real(const std::string& name) const {
  if (H5Aexists(file_, name.c_str()) <= 0) bad(fmt::format("attribute '{}' is missing", name));
  double v = 0;
  const hid_t a = h5id(H5Aopen(file_, name.c_str(), H5P_DEFAULT), name);
  h5check(H5Aread(a, H5T_NATIVE_DOUBLE, &v), name);
  H5Aclose(a);
  return v;
}
std::string CheckpointReader::attr_string(const std::string& name) const {
  if (H5Aexists(file_, name.c_str()) <= 0) bad(fmt::format("attribute '{}' is missing", name));
  const hid_t a = h5id(H5Aopen(file_, name.c_str(), H5P_DEFAULT), name);
  const hid_t t = h5id(H5Aget_type(a), name);
  std::string v(H5Tget_size(t), '\0');
  h5check(H5Aread(a, t, v.data()), name);
  H5Tclose(t), H5Aclose(a);
  while (!v.empty() && v.back() == '\0') v.pop_back();
  return v;
}

namespace {
void read_slab(hid_t file, hid_t dxpl, const std::string& name, hid_t mem, void* data,
               std::uint64_t start, std::uint64_t n, const std::string& path) {
  if (H5Lexists(file, name.c_str(), H5P_DEFAULT) <= 0)
    throw InputError(fmt::format("restart file {}: dataset '{}' is missing", path, name));
  const hid_t d = h5id(H5Dopen2(file, name.c_str(), H5P_DEFAULT), name);
  const hid_t fs = h5id(H5Dget_space(d), name);
  hsize_t dims[1] = {0};
  H5Sget_simple_extent_dims(fs, dims, nullptr);
  if (start + n > dims[0])
    throw InputError(fmt::format("restart file {}: dataset '{}' has {} values, {} needed", path,
                                 name, dims[0], start + n));
  static double dummy = 0;
  const hid_t ms = select_range(fs, start, n);
  h5check(H5Dread(d, mem, ms, fs, dxpl, n ? data : &dummy), "read " + name);
  H5Sclose(ms), H5Sclose(fs), H5Dclose(d);
}
} // namespace

std::int64_t CheckpointReader::extent(const std::string& name) const {
  if (H5Lexists(file_, name.c_str(), H5P_DEFAULT) <= 0)
    bad(fmt::format("dataset '{}' is missing", name));
  const hid_t d = h5id(H5Dopen2(file_, name.c_str(), H5P_DEFAULT), name);
  const hid_t fs = h5id(H5Dget_space(d), name);
  hsize_t dims[1] = {0};
  const int nd = H5Sget_simple_extent_ndims(fs);
  if (nd == 1) H5Sget_simple_extent_dims(fs, dims, nullptr);
  H5Sclose(fs), H5Dclose(d);
  if (nd != 1) bad(fmt::format("dataset '{}' is not one-dimensional", name));
  return std::int64_t(dims[0]);
}

std::vector<std::int64_t> CheckpointReader::counts(const std::string& name) const {
  const std::string cn = name + ".count";
  if (H5Lexists(file_, cn.c_str(), H5P_DEFAULT) <= 0) bad(fmt::format("'{}' is missing", cn));
  const hid_t d = h5id(H5Dopen2(file_, cn.c_str(), H5P_DEFAULT), cn);
  const hid_t fs = h5id(H5Dget_space(d), cn);
  hsize_t dims[1] = {0};
  H5Sget_simple_extent_dims(fs, dims, nullptr);
  H5Sclose(fs), H5Dclose(d);
  std::vector<std::int64_t> c(dims[0]);
  // every rank reads the whole (small) count list, collectively
  read_slab(file_, dxpl_, cn, H5T_NATIVE_INT64, c.data(), 0, dims[0], path_);
  return c;
}

template <class T>
void CheckpointReader::read(const std::string& name, std::int64_t start, std::int64_t n, int comp,
                            std::vector<T>& out) const {
  out.resize(std::size_t(n) * std::size_t(comp));
  read_slab(file_, dxpl_, name, h5_type<T>(), out.data(),
            std::uint64_t(start) * std::uint64_t(comp), std::uint64_t(n) * std::uint64_t(comp),
            path_);
}

template <class T>
void CheckpointReader::read_block(const std::string& name, int r, int comp,
                                  std::vector<T>& out) const {
  // Every rank reads the same count list, so every verdict below is the same on all ranks.
  const auto c = counts(name);
  if (r < 0 || std::size_t(r) >= c.size())
    bad(fmt::format("'{}' has blocks of {} ranks, rank {} asked", name, c.size(), r));
  std::int64_t sum = 0;
  for (auto k : c) {
    if (k < 0) bad(fmt::format("'{}.count' holds a negative count {}", name, k));
    sum += k;
  }
  if (const std::int64_t have = extent(name); have != sum * comp)
    bad(fmt::format("'{}' holds {} values, its per-rank counts ({} ranks) add up to {} x {}", name,
                    have, c.size(), sum, comp));
  std::int64_t start = 0;
  for (int q = 0; q < r; ++q) start += c[std::size_t(q)];
  read(name, start, c[std::size_t(r)], comp, out);
}

#define PX_INSTANTIATE(T)                                                                          \
  template void CheckpointWriter::block<T>(const std::string&, const T*, std::size_t, int);        \
  template void CheckpointReader::read<T>(const std::string&, std::int64_t, std::int64_t, int,     \
                                          std::vector<T>&) const;                                  \
  template void CheckpointReader::read_block<T>(const std::string&, int, int, std::vector<T>&)     \
      const;
PX_INSTANTIATE(double)
PX_INSTANTIATE(std::int64_t)
PX_INSTANTIATE(std::int32_t)
PX_INSTANTIATE(std::uint32_t)
PX_INSTANTIATE(std::uint8_t)
#undef PX_INSTANTIATE

// ---- files ------------------------------------------------------------------------------------

std::string checkpoint_path(const std::string& dir, std::int64_t step) {
  return fmt::format("{}/checkpoint_{:010d}.h5", dir, step);
}

namespace {
std::vector<std::pair<std::int64_t, std::string>> list_checkpoints(const std::string& dir) {
  std::vector<std::pair<std::int64_t, std::string>> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  const std::string pre = "checkpoint_", post = ".h5";
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string(); // checkpoint_<digits>.h5
    if (n.size() <= pre.size() + post.size() || n.compare(0, pre.size(), pre) != 0 ||
        n.compare(n.size() - post.size(), post.size(), post) != 0)
      continue;
    const std::string digits = n.substr(pre.size(), n.size() - pre.size() - post.size());
    if (digits.find_first_not_of("0123456789") == std::string::npos)
      out.emplace_back(std::stoll(digits), e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}
} // namespace

std::string latest_checkpoint(const std::string& dir) {
  const auto l = list_checkpoints(dir);
  return l.empty() ? std::string() : l.back().second;
}

int set_aside_later_checkpoints(const std::string& dir, std::int64_t step) {
  int moved = 0;
  for (const auto& [st, path] : list_checkpoints(dir)) {
    if (st <= step) continue;
    std::error_code ec;
    fs::create_directories(dir + "/abandoned", ec);
    fs::rename(path, dir + "/abandoned/" + fs::path(path).filename().string(), ec);
    moved += !ec;
  }
  return moved;
}

void prune_checkpoints(const std::string& dir, int keep) {
  auto l = list_checkpoints(dir);
  for (std::size_t k = 0; k + std::size_t(keep) < l.size(); ++k) {
    std::error_code ec;
    fs::remove(l[k].second, ec);
  }
}

} // namespace px::io
