#include "px/io/diagnostics.hpp"

#include "px/dem/engine.hpp"

#include "px/fluid/access.hpp"
#include "px/fluid/solver.hpp"
#include "px/io/series.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <numbers>
#include <stdexcept>

namespace px::io {

namespace {
// Fixed-point units for the global sums: integer sums are exact, so L_B and the solid volume
// come out bit-identical for every rank count and summation order. A column height is stored
// in units of Lz / 2^40 (rounding error <= 5e-13 Lz per column; 2^23 columns fit in int64), a
// particle volume in units of V_max / 2^32 (rounding error <= 1.2e-10 V_max per particle;
// 2^31 particles fit).
constexpr double kHeightScale = 1099511627776.0; // 2^40
constexpr double kVolumeScale = 4294967296.0;    // 2^32

int clamp_index(double s, int n) {
  const double f = std::floor(s);
  if (!(f >= 0)) return 0; // also NaN
  return f >= n ? n - 1 : int(f);
}

double sphere_volume(double r) {
  return 4.0 / 3.0 * std::numbers::pi * r * r * r;
}
} // namespace

std::int64_t LayerProfile::total(int k) const {
  std::int64_t s = 0;
  for (int t = 0; t < ntypes; ++t) s += count[std::size_t(k) * ntypes + t];
  return s;
}

double LayerProfile::fraction(int k, int t) const {
  const std::int64_t n = total(k);
  return n > 0 ? double(count[std::size_t(k) * ntypes + t]) / double(n) : 0.0;
}

// ---- bed height -------------------------------------------------------------------------------

BedDiagnostics::BedDiagnostics(const grid::Decomposition& dec, const config::Case& c)
    : dec_(dec), n_(c.domain.cells), h_(dec.cell_size()), len_(dec.length()),
      ntypes_(std::max(1, c.ntypes())) {
  const auto& co = dec.coord();
  const auto& pr = dec.procs();
  for (int a = 0; a < 2; ++a) {
    periodic_[a] = dec.periodic(a);
    c0_[a] = 0;
    for (int q = 0; q < co[a]; ++q) c0_[a] += int(dec.ranges()[a][q]);
    c1_[a] = c0_[a] + int(dec.ranges()[a][co[a]]);
  }
  // Ranks sharing this rank's columns: the same x-y block, any z block; key cz, so the bottom
  // block is the column root.
  MPI_Comm_split(dec.comm(), co[0] + pr[0] * co[1], co[2], &col_comm_);
  MPI_Comm_dup(dec.comm(), &stray_comm_);
  // Fine bins: nfine per cell layer, width hz / nfine <= d_min / 20.
  const double dmin = c.ntypes() > 0 ? c.smallest_diameter() : h_[2];
  nfine_ = std::max(1, int(std::ceil(h_[2] / (dmin / 20.0))));
  while (h_[2] / nfine_ > dmin / 20.0) ++nfine_;
  w_ = h_[2] / nfine_;
  vunit_ = c.ntypes() > 0 ? sphere_volume(0.5 * c.largest_diameter()) / kVolumeScale : 1.0;
  // Lateral neighbour blocks in the same z block: an owned particle drifts at most half a skin
  // (< the block thickness) between rebuilds, so its column lies in one of them.
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      int b[2] = {co[0] + dx, co[1] + dy};
      bool ok = true;
      for (int a = 0; a < 2; ++a) {
        if (b[a] >= 0 && b[a] < pr[a]) continue;
        if (periodic_[a])
          b[a] = (b[a] + pr[a]) % pr[a];
        else
          ok = false;
      }
      const int r = dec.rank_at(b[0], b[1], co[2]);
      if (ok && r != dec.rank() &&
          std::find(neighbours_.begin(), neighbours_.end(), r) == neighbours_.end())
        neighbours_.push_back(r);
    }
}

BedDiagnostics::~BedDiagnostics() {
  if (col_comm_ != MPI_COMM_NULL) MPI_Comm_free(&col_comm_);
  if (stray_comm_ != MPI_COMM_NULL) MPI_Comm_free(&stray_comm_);
}

long BedDiagnostics::column_of(const Vec3& x) const {
  int c[2];
  for (int a = 0; a < 2; ++a) {
    double v = x[a];
    if (periodic_[a]) v -= len_[a] * std::floor(v / len_[a]);
    c[a] = clamp_index(v / h_[a], n_[a]);
  }
  return c[0] + long(n_[0]) * c[1];
}

void BedDiagnostics::exchange_strays(const std::vector<std::vector<Stray>>& out,
                                     std::vector<Stray>& in) {
  // Symmetric neighbour sets: every pair of lateral neighbours exchanges a count, then the
  // records (usually none or a few).
  const std::size_t nn = neighbours_.size();
  std::vector<long long> nsend(nn), nrecv(nn);
  std::vector<MPI_Request> req(2 * nn);
  for (std::size_t q = 0; q < nn; ++q) {
    nsend[q] = static_cast<long long>(out[q].size());
    MPI_Irecv(&nrecv[q], 1, MPI_LONG_LONG, neighbours_[q], 1, stray_comm_, &req[q]);
    MPI_Isend(&nsend[q], 1, MPI_LONG_LONG, neighbours_[q], 1, stray_comm_, &req[nn + q]);
  }
  MPI_Waitall(int(req.size()), req.data(), MPI_STATUSES_IGNORE);
  std::vector<std::vector<Stray>> recv(nn);
  req.clear();
  for (std::size_t q = 0; q < nn; ++q) {
    MPI_Request r;
    if (nrecv[q] > 0) {
      recv[q].resize(std::size_t(nrecv[q]));
      MPI_Irecv(recv[q].data(), int(nrecv[q] * sizeof(Stray)), MPI_BYTE, neighbours_[q], 2,
                stray_comm_, &r);
      req.push_back(r);
    }
    if (nsend[q] > 0) {
      MPI_Isend(out[q].data(), int(nsend[q] * sizeof(Stray)), MPI_BYTE, neighbours_[q], 2,
                stray_comm_, &r);
      req.push_back(r);
    }
  }
  MPI_Waitall(int(req.size()), req.data(), MPI_STATUSES_IGNORE);
  in.clear();
  for (const auto& v : recv) in.insert(in.end(), v.begin(), v.end());
}

BedSummary BedDiagnostics::evaluate(const dem::ParticleStore& p) {
  const int nx = n_[0], nz = n_[2];
  const int bx = c1_[0] - c0_[0], by = c1_[1] - c0_[1];
  const std::size_t ncl = std::size_t(bx) * by; // columns of this x-y block
  const double hz = h_[2];
  const auto& co = dec_.coord();

  // 1. Each owned particle goes to the column of its centre; a stray (centre in a column of a
  //    lateral neighbour block) is sent there as (column, z + r, z).
  std::vector<std::vector<Stray>> out(neighbours_.size());
  long long vol = 0;
  std::int64_t nstray = 0;
  for (std::size_t i = 0; i < p.n_owned; ++i) {
    const long col = column_of(p.x[i]);
    const int ix = int(col % nx), iy = int(col / nx);
    const double r = p.radius[i], z = p.x[i][2];
    vol += std::llround(sphere_volume(r) / vunit_);
    if (ix >= c0_[0] && ix < c1_[0] && iy >= c0_[1] && iy < c1_[1]) continue; // in for_mine
    const int dest = dec_.rank_at(dec_.coord_of_cell(0, ix), dec_.coord_of_cell(1, iy), co[2]);
    const auto it = std::find(neighbours_.begin(), neighbours_.end(), dest);
    if (it == neighbours_.end()) { // impossible under the rebuild rule (half skin < block)
      std::fprintf(stderr,
                   "bed diagnostics: particle %lld at (%g, %g, %g) lies in column (%d, %d), "
                   "not in a lateral neighbour block of rank %d\n",
                   static_cast<long long>(p.id[i]), p.x[i][0], p.x[i][1], z, ix, iy, dec_.rank());
      MPI_Abort(dec_.comm(), 3);
    }
    out[std::size_t(it - neighbours_.begin())].push_back({col, z + r, z});
    ++nstray;
  }
  std::vector<Stray> in;
  exchange_strays(out, in);
  // The entries of this block's columns, (local column, z + r, z): the owned particles whose
  // centre lies here, then the strays that arrived. Visited twice from the store instead of
  // copied (a copy would hold 24 B per particle for the whole run).
  auto for_mine = [&](auto&& f) {
    for (std::size_t i = 0; i < p.n_owned; ++i) {
      const long col = column_of(p.x[i]);
      const int ix = int(col % nx), iy = int(col / nx);
      if (ix >= c0_[0] && ix < c1_[0] && iy >= c0_[1] && iy < c1_[1])
        f(std::size_t((ix - c0_[0]) + bx * (iy - c0_[1])), p.x[i][2] + p.radius[i], p.x[i][2]);
    }
    for (const Stray& s : in) {
      const int ix = int(s.column % nx), iy = int(s.column / nx);
      f(std::size_t((ix - c0_[0]) + bx * (iy - c0_[1])), s.top, s.z);
    }
  };

  // 2. Coarse counts per column and cell layer, of z + r (first half) and of the centre z
  //    (second half, for TOPCELL), summed over the ranks of the column.
  coarse_.assign(2 * ncl * nz, 0);
  for_mine([&](std::size_t c, double top, double z) {
    ++coarse_[c * nz + clamp_index(top / hz, nz)];
    ++coarse_[(ncl + c) * nz + clamp_index(z / hz, nz)];
  });
  int csize = 1, crank = 0;
  MPI_Comm_size(col_comm_, &csize);
  MPI_Comm_rank(col_comm_, &crank);
  if (csize > 1)
    MPI_Allreduce(MPI_IN_PLACE, coarse_.data(), int(coarse_.size()), MPI_INT64_T, MPI_SUM,
                  col_comm_);

  // 3. Per column: n, the rank m = ceil(95 n / 100) of the percentile, the layer holding the
  //    m-th smallest z + r (and the count below it), and TOPCELL = the lowest layer with at
  //    least m centres at or below it.
  std::vector<int> layer(ncl, -1);
  std::vector<std::int64_t> below(ncl, 0), need(ncl, 0);
  std::int64_t ncols = 0, topcells = 0;
  for (std::size_t c = 0; c < ncl; ++c) {
    std::int64_t n = 0;
    for (int k = 0; k < nz; ++k) n += coarse_[c * nz + k];
    if (n == 0) continue;
    const std::int64_t m = (kPercent * n + 99) / 100;
    need[c] = m;
    std::int64_t cum = 0;
    for (int k = 0; k < nz; ++k) {
      if (cum + coarse_[c * nz + k] >= m) {
        layer[c] = k, below[c] = cum;
        break;
      }
      cum += coarse_[c * nz + k];
    }
    cum = 0;
    for (int k = 0; k < nz; ++k) {
      cum += coarse_[(ncl + c) * nz + k];
      if (cum >= m) {
        topcells += k + 1; // top face of layer k: (k + 1) hz
        break;
      }
    }
    ++ncols;
  }

  // 4. Fine histogram (bins of width w <= d_min / 20) of z + r inside the layer that holds the
  //    percentile, summed to the column root. The m-th smallest value lies in the bin where the
  //    cumulative count reaches m. Within it, the f values of the bin are taken as evenly
  //    spread, the j-th at lo + w (j - 1/2) / f (j = m - cum): H_col lies inside the bin, in
  //    error by less than one bin width w, and by w / 2 at most for a bin with one value.
  fine_.assign(ncl * std::size_t(nfine_), 0);
  for_mine([&](std::size_t c, double top, double) {
    const int k = clamp_index(top / hz, nz);
    if (k == layer[c]) ++fine_[c * nfine_ + clamp_index((top - k * hz) / w_, nfine_)];
  });
  if (csize > 1)
    MPI_Reduce(crank == 0 ? MPI_IN_PLACE : fine_.data(), fine_.data(), int(fine_.size()),
               MPI_INT64_T, MPI_SUM, 0, col_comm_);
  long long hsum = 0;
  if (crank == 0)
    for (std::size_t c = 0; c < ncl; ++c) {
      if (layer[c] < 0) continue;
      std::int64_t cum = below[c];
      for (int b = 0; b < nfine_; ++b) {
        const std::int64_t f = fine_[c * nfine_ + b];
        if (cum + f >= need[c]) {
          const double H = layer[c] * hz + w_ * (b + (double(need[c] - cum) - 0.5) / double(f));
          hsum += std::llround(H / len_[2] * kHeightScale);
          break;
        }
        cum += f;
      }
    }

  // 5. One global reduction of six integers. Column counts come from the column roots only.
  long long loc[6] = {crank == 0 ? hsum : 0,
                      crank == 0 ? static_cast<long long>(topcells) : 0,
                      crank == 0 ? static_cast<long long>(ncols) : 0,
                      static_cast<long long>(p.n_owned),
                      vol,
                      static_cast<long long>(nstray)};
  long long g[6];
  MPI_Allreduce(loc, g, 6, MPI_LONG_LONG, MPI_SUM, dec_.comm());
  BedSummary s;
  s.columns = g[2], s.particles = g[3], s.strays = g[5];
  s.solid_volume = double(g[4]) * vunit_;
  if (s.columns > 0) {
    s.height = double(g[0]) / kHeightScale * len_[2] / double(s.columns);
    s.height_topcell = double(g[1]) * hz / double(s.columns);
  }
  // physics.md §11.2: eps = 1 - sum V_i / (A L_B), A = Lx Ly
  if (s.height > 0) s.mean_voidage = 1.0 - s.solid_volume / (len_[0] * len_[1] * s.height);
  return s;
}

LayerProfile BedDiagnostics::profile(const dem::ParticleStore& p) const {
  LayerProfile lp;
  lp.layers = n_[2], lp.ntypes = ntypes_, lp.dz = h_[2];
  lp.count.assign(std::size_t(lp.layers) * lp.ntypes, 0);
  for (std::size_t i = 0; i < p.n_owned; ++i)
    ++lp.count[std::size_t(clamp_index(p.x[i][2] / h_[2], n_[2])) * lp.ntypes + p.type[i]];
  MPI_Allreduce(MPI_IN_PLACE, lp.count.data(), int(lp.count.size()), MPI_INT64_T, MPI_SUM,
                dec_.comm());
  return lp;
}

std::string profile_header(int ntypes) {
  std::string h = "step,time,layer,z_centre,count_total";
  for (int t = 0; t < ntypes; ++t) h += fmt::format(",fraction_type{}", t);
  return h;
}

std::string profile_rows(std::int64_t step, double time, const LayerProfile& lp) {
  std::string out;
  for (int k = 0; k < lp.layers; ++k) {
    out += fmt::format("{},{:.9g},{},{:.9g},{}", step, time, k, (k + 0.5) * lp.dz, lp.total(k));
    for (int t = 0; t < lp.ntypes; ++t) out += fmt::format(",{:.9g}", lp.fraction(k, t));
    out += '\n';
  }
  return out;
}

// ---- probes and pressure drop -----------------------------------------------------------------

ProbeSeries::ProbeSeries(MPI_Comm comm, const config::Case& c, std::int64_t first,
                         const fluid::Solver& s)
    : probes_(c) {
  if (c.output.probes.empty()) return;
  std::string header = "step,time";
  for (const auto& p : c.output.probes) header += "," + p.name;
  series_ = std::make_unique<Series>(comm, c.output.directory + "/probes.csv", first, header);
  if (!series_->resumed()) sample(first, s.time(), s);
}

ProbeSeries::~ProbeSeries() = default;

void ProbeSeries::sample(std::int64_t q, double t, const fluid::Solver& s) {
  if (!series_) return;
  const std::vector<double> v = probes_.sample(s); // collective
  std::string line = fmt::format("{},{:.9g}", q, t);
  for (double x : v) line += fmt::format(",{:.12g}", x);
  series_->row("{}", line);
}

void ProbeSeries::flush() {
  if (series_) series_->flush();
}

double interpolate_pressure(const fluid::Solver& s, Vec local_pressure, const Vec3& x) {
  const auto& g = s.grid();
  int i0[3], i1[3];
  double t[3];
  for (int a = 0; a < 3; ++a) {
    const int n = g.n(a);
    const double sa = x[a] / g.h(a) - 0.5; // in units of cells, from the first centre
    int lo = int(std::floor(sa));
    double f = sa - lo;
    if (g.periodic(a)) { // ghosts -1 and n hold the periodic images
      i0[a] = lo, i1[a] = lo + 1, t[a] = f;
      continue;
    }
    if (lo < 0) lo = 0, f = 0;          // within half a cell of the low wall: first centre plane
    if (lo >= n - 1) lo = n - 1, f = 0; // likewise at the high wall
    i0[a] = lo, i1[a] = std::min(lo + 1, n - 1), t[a] = f;
  }
  fluid::CellView p(g.cell_dm(), local_pressure, true);
  double v = 0;
  for (int c = 0; c < 8; ++c) {
    const int b[3] = {c & 1, (c >> 1) & 1, (c >> 2) & 1};
    double wgt = 1;
    int q[3];
    for (int a = 0; a < 3; ++a) {
      wgt *= b[a] ? t[a] : 1.0 - t[a];
      q[a] = b[a] ? i1[a] : i0[a];
    }
    if (wgt != 0) v += wgt * p(q[0], q[1], q[2]);
  }
  return v;
}

std::vector<double> Probes::sample(const fluid::Solver& s) const {
  const auto& g = s.grid();
  const auto& probes = c_.output.probes;
  std::vector<double> v(probes.size(), 0.0);
  Vec loc = nullptr;
  DMGetLocalVector(g.cell_dm(), &loc);
  DMGlobalToLocalBegin(g.cell_dm(), s.pressure(), INSERT_VALUES, loc);
  DMGlobalToLocalEnd(g.cell_dm(), s.pressure(), INSERT_VALUES, loc);
  const auto& own = g.cells();
  for (std::size_t q = 0; q < probes.size(); ++q) {
    const Vec3& x = probes[q].position;
    bool mine = true;
    for (int a = 0; a < 3; ++a) {
      const int i = clamp_index(x[a] / g.h(a), g.n(a));
      mine = mine && i >= own.lo[a] && i < own.hi[a];
    }
    if (mine) v[q] = interpolate_pressure(s, loc, x); // exactly one rank owns the cell
  }
  DMRestoreLocalVector(g.cell_dm(), &loc);
  if (!v.empty())
    MPI_Allreduce(MPI_IN_PLACE, v.data(), int(v.size()), MPI_DOUBLE, MPI_SUM, g.comm());
  return v;
}

double pressure_drop(const fluid::Solver& s, double bed_height) {
  const auto& g = s.grid();
  const int nz = g.n(2);
  const int top = bed_height > 0 ? clamp_index(bed_height / g.h(2), nz) : nz - 1;
  return s.layer_mean_pressure(0) - s.layer_mean_pressure(top);
}

ParticleSeries::ParticleSeries(MPI_Comm comm, const config::Case& c, const grid::Decomposition& dec,
                               std::int64_t from)
    : c_(c), bed_(std::make_unique<BedDiagnostics>(dec, c)) {
  series_ = std::make_unique<Series>(
      comm, c.output.directory + "/diagnostics.csv", from,
      std::string("step,time_s,particles,ke_trans_J,ke_rot_J,contacts,contacts_per_particle,"
                  "wall_contacts,max_overlap_ratio,top_m,bed_height_m,bed_height_topcell_m,"
                  "mean_voidage,max_wall_overlap_ratio") +
          (c.domain.remove_at_top ? ",exited,exited_mass_kg" : ""));
  if (c.ntypes() >= 2) // profiles.csv: binary (or more) beds only
    profiles_ = std::make_unique<Series>(comm, c.output.directory + "/profiles.csv", from,
                                         profile_header(c.ntypes()));
}

ParticleSeries::~ParticleSeries() = default;

bool ParticleSeries::resumed() const {
  return series_->resumed();
}

void ParticleSeries::row(const dem::Engine& e) {
  const dem::Stats s = e.stats();
  const BedSummary b = bed_->evaluate(e.particles());
  const std::string exits = c_.domain.remove_at_top
                                ? fmt::format(",{},{:.9g}", e.exited_count(), e.exited_mass())
                                : std::string();
  series_->row("{},{:.9g},{},{:.9g},{:.9g},{:.0f},{:.6f},{:.0f},{:.6g},{:.9g},{:.9g},{:.9g},"
               "{:.9g},{:.6g}{}",
               e.step_index(), e.time(), s.n, s.ke_trans, s.ke_rot, s.contacts,
               s.n ? 2 * s.contacts / double(s.n) : 0.0, s.wall_contacts, s.max_overlap, s.top,
               b.height, b.height_topcell, b.mean_voidage, s.max_wall_overlap, exits);
  if (profiles_)
    profiles_->lines(profile_rows(e.step_index(), e.time(), bed_->profile(e.particles())));
}

void ParticleSeries::flush() {
  series_->flush();
  if (profiles_) profiles_->flush();
}

} // namespace px::io
