#include "px/io/frames.hpp"

#include "px/core/error.hpp"
#include "px/fluid/solver.hpp"

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <fmt/format.h>
#include <hdf5.h>
#include <numbers>
#include <optional>
#include <unistd.h>

namespace px::io {

namespace {

/// RAII for HDF5 identifiers.
struct H {
  hid_t id = -1;
  herr_t (*close)(hid_t) = nullptr;
  H(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {
    if (id < 0) throw RuntimeFailure("HDF5 call failed (see the HDF5 error stack above)");
  }
  ~H() {
    if (id >= 0 && close) close(id);
  }
  H(const H&) = delete;
  H& operator=(const H&) = delete;
  operator hid_t() const { return id; }
};

void check(herr_t e, const char* what) {
  if (e < 0) throw RuntimeFailure(fmt::format("HDF5 call failed: {}", what));
}

void attribute(hid_t obj, const char* name, hid_t type, const void* v) {
  H space(H5Screate(H5S_SCALAR), H5Sclose);
  H a(H5Acreate2(obj, name, type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  check(H5Awrite(a, type, v), name);
}

/// Run f (HDF5 calls that throw on failure) on every rank, then agree: if any rank failed, all
/// throw the same OutputError naming the frame file (a rank that threw alone would leave the
/// others waiting in the next collective call).
template <class F> void agreed(MPI_Comm comm, const std::string& file, F&& f) {
  std::string err;
  try {
    f();
  } catch (const std::exception& e) {
    err = e.what();
  }
  if (const std::string msg = first_error(comm, err); !msg.empty())
    throw OutputError(fmt::format("cannot write frame {}: {}", file, msg));
}

/// Collective write of this rank's block of a dataset of global shape `dims`, the block being
/// [start, start + count) (count all zero on a rank with nothing to write). The ranks agree
/// after the dataset is created and after the write.
void write_block(MPI_Comm comm, const std::string& file, hid_t loc, const char* name,
                 hid_t file_type, hid_t mem_type, const std::vector<hsize_t>& dims,
                 const std::vector<hsize_t>& start, const std::vector<hsize_t>& count,
                 const void* data, hid_t dxpl) {
  const int rank = int(dims.size());
  std::optional<H> fspace, dset, mspace;
  hsize_t n = 1;
  for (hsize_t c : count) n *= c;
  agreed(comm, file, [&] {
    fspace.emplace(H5Screate_simple(rank, dims.data(), nullptr), H5Sclose);
    dset.emplace(H5Dcreate2(loc, name, file_type, *fspace, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                 H5Dclose);
    if (n == 0) {
      check(H5Sselect_none(*fspace), "select none");
      mspace.emplace(H5Scopy(*fspace), H5Sclose);
      check(H5Sselect_none(*mspace), "select none");
    } else {
      check(H5Sselect_hyperslab(*fspace, H5S_SELECT_SET, start.data(), nullptr, count.data(),
                                nullptr),
            "hyperslab");
      mspace.emplace(H5Screate_simple(rank, count.data(), nullptr), H5Sclose);
    }
  });
  static const double dummy = 0; // a rank that selects nothing still passes a buffer
  agreed(comm, file, [&] {
    check(H5Dwrite(*dset, mem_type, *mspace, *fspace, dxpl, n ? data : &dummy), name);
  });
}

const char* mode_name(H5D_mpio_actual_io_mode_t m) {
  switch (m) {
  case H5D_MPIO_NO_COLLECTIVE:
    return "independent";
  case H5D_MPIO_CHUNK_INDEPENDENT:
    return "chunk-independent";
  case H5D_MPIO_CHUNK_COLLECTIVE:
    return "chunk-collective";
  case H5D_MPIO_CHUNK_MIXED:
    return "chunk-mixed";
  case H5D_MPIO_CONTIGUOUS_COLLECTIVE:
    return "collective";
  }
  return "unknown";
}

} // namespace

FrameWriter::FrameWriter(MPI_Comm comm, const config::Case& c, const dem::ParticleStore* p)
    : comm_(comm), c_(c) {
  MPI_Comm_rank(comm, &rank_);
  dir_ = c.output.directory;
  cells_ = c.domain.cells;
  has_fluid_ = c.fluid.enabled;
  has_particles_ = c.ntypes() > 0;
  if (has_particles_ && !p)
    throw std::logic_error("FrameWriter: a case with particles needs the particle store");
  if (p) { // the table's output fields: the fixed ones, density, then the case's choice
    for (const dem::Field& f : p->fields())
      if (!f.spec.output.empty() && f.spec.output_always) columns_.push_back(&f);
    columns_.push_back(nullptr);
    for (const auto& name : c.output.particle_fields)
      for (const dem::Field& f : p->fields())
        if (f.spec.output == name) columns_.push_back(&f);
  }
  agreed(comm, dir_ + "/frames", [&] {
    if (rank_ == 0) std::filesystem::create_directories(dir_ + "/frames");
  });
}

void FrameWriter::write(std::int64_t step, double time, const dem::ParticleStore* p,
                        fluid::Solver* f) {
  const double t0 = MPI_Wtime();
  const std::string name = fmt::format("frames/frame_{:09d}.h5", step);
  const std::string path = dir_ + "/" + name, tmp = path + ".tmp";
  const hid_t real_file = c_.output.float32 ? H5T_IEEE_F32LE : H5T_IEEE_F64LE;
  const hid_t real_mem = c_.output.float32 ? H5T_NATIVE_FLOAT : H5T_NATIVE_DOUBLE;
  std::int64_t n_global = 0;
  {
    std::optional<H> fapl, file, dxpl;
    agreed(comm_, tmp, [&] {
      fapl.emplace(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
      check(H5Pset_fapl_mpio(*fapl, comm_, MPI_INFO_NULL), "fapl_mpio");
      file.emplace(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, *fapl), H5Fclose);
      dxpl.emplace(H5Pcreate(H5P_DATASET_XFER), H5Pclose);
      check(H5Pset_dxpl_mpio(*dxpl, H5FD_MPIO_COLLECTIVE), "dxpl_mpio");
      attribute(*file, "step", H5T_NATIVE_INT64, &step);
      attribute(*file, "time", H5T_NATIVE_DOUBLE, &time);
    });
    // Floating-point data are converted into a buffer of the file's precision first: HDF5
    // would otherwise convert itself and fall back to independent I/O (pitfalls.md).
    auto reals = [&](const double* src, std::size_t n) -> const void* {
      if (!c_.output.float32) return src;
      buf_f_.resize(n);
      for (std::size_t q = 0; q < n; ++q) buf_f_[q] = float(src[q]);
      return buf_f_.data();
    };
    if (p) {
      const std::int64_t n = std::int64_t(p->n_owned);
      std::int64_t offset = 0;
      MPI_Exscan(&n, &offset, 1, MPI_INT64_T, MPI_SUM, comm_);
      if (rank_ == 0) offset = 0;
      MPI_Allreduce(&n, &n_global, 1, MPI_INT64_T, MPI_SUM, comm_);
      std::optional<H> g;
      agreed(comm_, tmp, [&] {
        g.emplace(H5Gcreate2(*file, "particles", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
      });
      const std::vector<hsize_t> d1{hsize_t(n_global)}, s1{hsize_t(offset)}, c1{hsize_t(n)};
      const std::vector<hsize_t> d3{hsize_t(n_global), 3}, s3{hsize_t(offset), 0},
          c3{hsize_t(n), 3};
      bool first = true;
      for (const dem::Field* col : columns_) {
        if (!col) { // density: derived from mass and radius
          buf_d_.resize(std::size_t(n));
          for (std::int64_t i = 0; i < n; ++i) {
            const double r = p->radius[i];
            buf_d_[i] = p->mass[i] / (4.0 / 3.0 * std::numbers::pi * r * r * r);
          }
          write_block(comm_, tmp, *g, "density", real_file, real_mem, d1, s1, c1,
                      reals(buf_d_.data(), std::size_t(n)), *dxpl);
          continue;
        }
        const dem::Field& fl = *col;
        const char* ds = fl.spec.output.c_str();
        const void* data = dem::field_bytes(fl, 0);
        switch (fl.type) {
        case dem::FieldType::Int64:
          write_block(comm_, tmp, *g, ds, H5T_STD_I64LE, H5T_NATIVE_INT64, d1, s1, c1, data, *dxpl);
          break;
        case dem::FieldType::Int32:
          write_block(comm_, tmp, *g, ds, H5T_STD_I32LE, H5T_NATIVE_INT32, d1, s1, c1, data, *dxpl);
          break;
        case dem::FieldType::Real:
          write_block(comm_, tmp, *g, ds, real_file, real_mem, d1, s1, c1,
                      reals(static_cast<const double*>(data), std::size_t(n)), *dxpl);
          break;
        case dem::FieldType::Vec3:
          write_block(comm_, tmp, *g, ds, real_file, real_mem, d3, s3, c3,
                      reals(static_cast<const double*>(data), 3 * std::size_t(n)), *dxpl);
          break;
        }
        if (first) { // the mode HDF5 chose for the first dataset
          H5D_mpio_actual_io_mode_t mode;
          H5Pget_mpio_actual_io_mode(*dxpl, &mode);
          io_mode_ = mode_name(mode);
          first = false;
        }
      }
    }
    if (f) {
      std::vector<double> eps, pr, u;
      f->pack_cell_fields(eps, pr, u);
      const auto& b = f->grid().cells();
      std::optional<H> g;
      agreed(comm_, tmp, [&] {
        g.emplace(H5Gcreate2(*file, "fluid", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
      });
      // slowest first: (z, y, x), as XDMF and h5py expect
      const std::vector<hsize_t> d{hsize_t(cells_[2]), hsize_t(cells_[1]), hsize_t(cells_[0])};
      const std::vector<hsize_t> s{hsize_t(b.lo[2]), hsize_t(b.lo[1]), hsize_t(b.lo[0])};
      const std::vector<hsize_t> cnt{hsize_t(b.hi[2] - b.lo[2]), hsize_t(b.hi[1] - b.lo[1]),
                                     hsize_t(b.hi[0] - b.lo[0])};
      write_block(comm_, tmp, *g, "voidage", real_file, real_mem, d, s, cnt,
                  reals(eps.data(), eps.size()), *dxpl);
      write_block(comm_, tmp, *g, "pressure", real_file, real_mem, d, s, cnt,
                  reals(pr.data(), pr.size()), *dxpl);
      write_block(comm_, tmp, *g, "velocity", real_file, real_mem, {d[0], d[1], d[2], 3},
                  {s[0], s[1], s[2], 0}, {cnt[0], cnt[1], cnt[2], 3}, reals(u.data(), u.size()),
                  *dxpl);
    }
    agreed(comm_, tmp, [&] { // collective close: the metadata flush can fail (full disk)
      const hid_t id = file->id;
      file->id = -1;
      check(H5Fclose(id), "close (metadata flush)");
    });
  }
  frames_.push_back({step, time, name, n_global});
  agreed(comm_, tmp, [&] { // rank 0 alone: fsync, rename, the XDMF index
    if (rank_ != 0) return;
    if (fsync_) {
      const int fd = ::open(tmp.c_str(), O_RDONLY);
      if (fd < 0 || ::fsync(fd) != 0)
        throw RuntimeFailure(fmt::format("cannot fsync {}: {}", tmp, std::strerror(errno)));
      ::close(fd);
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0)
      throw RuntimeFailure(fmt::format("cannot rename {} to {}", tmp, path));
    last_bytes_ = std::filesystem::file_size(path);
    write_xdmf();
  });
  seconds_ += MPI_Wtime() - t0;
}

void FrameWriter::resume(std::int64_t step) {
  // Rank 0 reads each frame's attributes with the serial driver; the list is then shared.
  std::vector<double> flat; // step, time, particles per frame
  if (rank_ == 0) {
    std::vector<std::filesystem::path> files;
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator(dir_ + "/frames", ec))
      if (e.path().extension() == ".h5") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
      const hid_t h = H5Fopen(f.string().c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
      if (h < 0) continue;
      std::int64_t st = 0, np = 0;
      double t = 0;
      const hid_t a = H5Aopen(h, "step", H5P_DEFAULT), b = H5Aopen(h, "time", H5P_DEFAULT);
      if (a >= 0) H5Aread(a, H5T_NATIVE_INT64, &st), H5Aclose(a);
      if (b >= 0) H5Aread(b, H5T_NATIVE_DOUBLE, &t), H5Aclose(b);
      if (H5Lexists(h, "particles", H5P_DEFAULT) > 0) {
        const hid_t d = H5Dopen2(h, "particles/id", H5P_DEFAULT);
        const hid_t sp = H5Dget_space(d);
        hsize_t dims[1] = {0};
        H5Sget_simple_extent_dims(sp, dims, nullptr);
        np = std::int64_t(dims[0]);
        H5Sclose(sp), H5Dclose(d);
      }
      H5Fclose(h);
      if (st <= step)
        flat.insert(flat.end(), {double(st), t, double(np)});
      else
        std::filesystem::remove(f, ec);
    }
  }
  long n = long(flat.size());
  MPI_Bcast(&n, 1, MPI_LONG, 0, comm_);
  flat.resize(std::size_t(n));
  MPI_Bcast(flat.data(), int(n), MPI_DOUBLE, 0, comm_);
  frames_.clear();
  for (std::size_t q = 0; q + 2 < flat.size(); q += 3) {
    const auto st = std::int64_t(flat[q]);
    frames_.push_back(
        {st, flat[q + 1], fmt::format("frames/frame_{:09d}.h5", st), std::int64_t(flat[q + 2])});
  }
  if (rank_ == 0) write_xdmf();
  MPI_Barrier(comm_);
}

void FrameWriter::write_xdmf() const {
  // XDMF 3: a temporal collection per data set; dimensions slowest first.
  const std::string path = dir_ + "/" + c_.name + ".xdmf", tmp = path + ".tmp";
  std::FILE* out = std::fopen(tmp.c_str(), "w");
  if (!out) throw RuntimeFailure(fmt::format("cannot write {}", tmp));
  const char* prec = c_.output.float32 ? "4" : "8";
  fmt::print(out, "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n<Domain>\n");
  if (has_particles_) {
    fmt::print(out,
               "<Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n");
    for (const auto& fr : frames_) {
      const auto n = fr.particles;
      fmt::print(out,
                 " <Grid Name=\"particles\" GridType=\"Uniform\">\n  <Time Value=\"{:.9g}\"/>\n"
                 "  <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{}\"/>\n"
                 "  <Geometry GeometryType=\"XYZ\"><DataItem Dimensions=\"{} 3\" "
                 "NumberType=\"Float\" Precision=\"{}\" Format=\"HDF\">{}:/particles/position"
                 "</DataItem></Geometry>\n",
                 fr.time, n, n, prec, fr.file);
      for (const dem::Field* f : columns_) {
        if (f && f->spec.position) continue; // the geometry
        const std::string name = f ? f->spec.output : "density";
        const bool vector = f && f->type == dem::FieldType::Vec3;
        const bool integer =
            f && (f->type == dem::FieldType::Int64 || f->type == dem::FieldType::Int32);
        const char* precision = integer ? (f->type == dem::FieldType::Int64 ? "8" : "4") : prec;
        fmt::print(out,
                   "  <Attribute Name=\"{0}\" AttributeType=\"{4}\" Center=\"Node\"><DataItem "
                   "Dimensions=\"{1}{5}\" NumberType=\"{6}\" Precision=\"{2}\" "
                   "Format=\"HDF\">{3}:/particles/{0}</DataItem></Attribute>\n",
                   name, n, precision, fr.file, vector ? "Vector" : "Scalar", vector ? " 3" : "",
                   integer ? "Int" : "Float");
      }
      fmt::print(out, " </Grid>\n");
    }
    fmt::print(out, "</Grid>\n");
  }
  if (has_fluid_) {
    const double hx = c_.domain.size[0] / cells_[0], hy = c_.domain.size[1] / cells_[1],
                 hz = c_.domain.size[2] / cells_[2];
    fmt::print(out, "<Grid Name=\"fluid\" GridType=\"Collection\" CollectionType=\"Temporal\">\n");
    for (const auto& fr : frames_) {
      fmt::print(out,
                 " <Grid Name=\"fluid\" GridType=\"Uniform\">\n  <Time Value=\"{:.9g}\"/>\n"
                 "  <Topology TopologyType=\"3DCoRectMesh\" Dimensions=\"{} {} {}\"/>\n"
                 "  <Geometry GeometryType=\"ORIGIN_DXDYDZ\">\n"
                 "   <DataItem Dimensions=\"3\" Format=\"XML\">0 0 0</DataItem>\n"
                 "   <DataItem Dimensions=\"3\" Format=\"XML\">{:.9g} {:.9g} {:.9g}</DataItem>\n"
                 "  </Geometry>\n",
                 fr.time, cells_[2] + 1, cells_[1] + 1, cells_[0] + 1, hz, hy, hx);
      for (const char* v : {"voidage", "pressure"})
        fmt::print(out,
                   "  <Attribute Name=\"{0}\" AttributeType=\"Scalar\" Center=\"Cell\"><DataItem "
                   "Dimensions=\"{1} {2} {3}\" NumberType=\"Float\" Precision=\"{4}\" "
                   "Format=\"HDF\">{5}:/fluid/{0}</DataItem></Attribute>\n",
                   v, cells_[2], cells_[1], cells_[0], prec, fr.file);
      fmt::print(
          out,
          "  <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Cell\"><DataItem "
          "Dimensions=\"{} {} {} 3\" NumberType=\"Float\" Precision=\"{}\" Format=\"HDF\">"
          "{}:/fluid/velocity</DataItem></Attribute>\n </Grid>\n",
          cells_[2], cells_[1], cells_[0], prec, fr.file);
    }
    fmt::print(out, "</Grid>\n");
  }
  fmt::print(out, "</Domain>\n</Xdmf>\n");
  std::fclose(out);
  std::rename(tmp.c_str(), path.c_str());
}

} // namespace px::io
