#include "px/io/bubbles.hpp"

#include "px/core/error.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <map>
#include <numbers>
#include <petscdmda.h>

namespace px::io {

Components find_bubbles(const std::vector<char>& mask, std::array<int, 3> n, Vec3 h,
                        std::array<bool, 3> periodic, int min_cells, bool planar) {
  const std::int64_t nx = n[0], ny = n[1], nz = n[2], total = nx * ny * nz;
  Components out;
  out.label.assign(std::size_t(total), -1);
  std::vector<int> seen(std::size_t(total), 0); // visited by the search
  // the search's stack: cell index and its unwrapped coordinates (periodic axes may leave [0, n))
  struct Item {
    std::int64_t cell;
    std::array<std::int64_t, 3> u;
  };
  std::vector<Item> stack;
  std::vector<std::int64_t> members;
  const double cell_size = planar ? h[0] * h[2] : h[0] * h[1] * h[2];
  for (std::int64_t start = 0; start < total; ++start) {
    if (!mask[std::size_t(start)] || seen[std::size_t(start)]) continue;
    seen[std::size_t(start)] = 1;
    const std::array<std::int64_t, 3> s0{start % nx, (start / nx) % ny, start / (nx * ny)};
    stack.assign(1, Item{start, s0});
    members.clear();
    std::array<std::int64_t, 3> lo = s0, hi = s0;
    std::array<double, 3> sum{0, 0, 0};
    bool top = false;
    while (!stack.empty()) {
      const Item it = stack.back();
      stack.pop_back();
      members.push_back(it.cell);
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], it.u[a]), hi[a] = std::max(hi[a], it.u[a]);
        sum[a] += double(it.u[a]);
      }
      const std::array<std::int64_t, 3> w{it.cell % nx, (it.cell / nx) % ny, it.cell / (nx * ny)};
      top = top || w[2] == nz - 1;
      for (int a = 0; a < 3; ++a)
        for (int sgn = -1; sgn <= 1; sgn += 2) {
          std::array<std::int64_t, 3> q = w;
          q[a] += sgn;
          if (q[a] < 0 || q[a] >= n[a]) {
            if (!periodic[a] || n[a] == 1) continue;
            q[a] = (q[a] + n[a]) % n[a];
          }
          const std::int64_t c = q[0] + nx * (q[1] + ny * q[2]);
          if (!mask[std::size_t(c)] || seen[std::size_t(c)]) continue;
          seen[std::size_t(c)] = 1;
          std::array<std::int64_t, 3> u = it.u;
          u[a] += sgn;
          stack.push_back({c, u});
        }
    }
    const auto m = std::int64_t(members.size());
    if (top || m < min_cells) continue;
    Bubble b;
    b.cells = m;
    b.size = double(m) * cell_size;
    b.d_eq = planar ? std::sqrt(4.0 * b.size / std::numbers::pi)
                    : std::cbrt(6.0 * b.size / std::numbers::pi);
    for (int a = 0; a < 3; ++a) {
      double x = (sum[a] / double(m) + 0.5) * h[a]; // mean cell centre, unwrapped
      const double L = double(n[a]) * h[a];
      if (periodic[a]) x -= L * std::floor(x / L);
      b.centre[a] = x;
    }
    b.width = double(std::min(hi[0] - lo[0] + 1, std::int64_t(nx))) * h[0];
    b.height = double(hi[2] - lo[2] + 1) * h[2];
    const int id = int(out.bubbles.size());
    for (std::int64_t c : members) out.label[std::size_t(c)] = id;
    out.bubbles.push_back(b);
  }
  return out;
}

void BubbleTracker::track(Components& now, std::int64_t step, double t) {
  const std::size_t nb = now.bubbles.size();
  std::vector<int> best(nb, -1);
  std::vector<std::int64_t> best_overlap(nb, 0);
  if (have_prev_ && prev_.label.size() == now.label.size()) {
    std::map<std::pair<int, int>, std::int64_t> overlap; // (now, prev) -> cells
    for (std::size_t c = 0; c < now.label.size(); ++c)
      if (now.label[c] >= 0 && prev_.label[c] >= 0) ++overlap[{now.label[c], prev_.label[c]}];
    for (const auto& [key, cells] : overlap) // ties: the lower previous index, in map order
      if (cells > best_overlap[std::size_t(key.first)])
        best[std::size_t(key.first)] = key.second, best_overlap[std::size_t(key.first)] = cells;
    // a previous bubble continues in the one bubble that overlaps it most
    std::vector<int> heir(prev_.bubbles.size(), -1);
    for (std::size_t b = 0; b < nb; ++b) {
      const int p = best[b];
      if (p < 0) continue;
      int& h = heir[std::size_t(p)];
      if (h < 0 || best_overlap[b] > best_overlap[std::size_t(h)]) h = int(b);
    }
    for (std::size_t b = 0; b < nb; ++b)
      if (best[b] >= 0 && heir[std::size_t(best[b])] != int(b)) best[b] = -1;
  }
  for (std::size_t b = 0; b < nb; ++b) {
    Bubble& x = now.bubbles[b];
    if (best[b] >= 0) {
      const Bubble& p = prev_.bubbles[std::size_t(best[b])];
      x.track = p.track;
      x.rise = (x.centre[2] - p.centre[2]) / (t - t_prev_);
      x.tracked = true;
    } else {
      x.track = fmt::format("{}-{}", step, b);
    }
  }
  prev_ = now;
  t_prev_ = t, have_prev_ = true;
}

namespace {
/// Mean and standard deviation of the bubbles' d_eq ("nan" for none; std 0 for one).
std::pair<double, double> mean_std(const std::vector<Bubble>& b) {
  if (b.empty()) return {NAN, NAN};
  double s = 0, s2 = 0;
  for (const auto& x : b) s += x.d_eq;
  const double m = s / double(b.size());
  for (const auto& x : b) s2 += (x.d_eq - m) * (x.d_eq - m);
  return {m, std::sqrt(s2 / double(b.size()))};
}
} // namespace

BubbleSeries::BubbleSeries(MPI_Comm comm, const config::Case& c, DM cell_dm, std::int64_t first)
    : comm_(comm), b_(c.output.bubbles), dm_(cell_dm) {
  PetscInt mx, my, mz;
  PX_CHECK_PETSC(DMDAGetInfo(dm_, nullptr, &mx, &my, &mz, nullptr, nullptr, nullptr, nullptr,
                             nullptr, nullptr, nullptr, nullptr, nullptr));
  n_ = {int(mx), int(my), int(mz)};
  for (int a = 0; a < 3; ++a) h_[a] = c.domain.size[a] / n_[a], periodic_[a] = c.domain.periodic[a];
  PX_CHECK_PETSC(DMDACreateNaturalVector(dm_, natural_.out()));
  PX_CHECK_PETSC(VecScatterCreateToZero(natural_, scatter_.out(), seq_.out()));
  int rank = 0;
  MPI_Comm_rank(comm_, &rank);
  if (rank == 0) {
    const std::size_t total = std::size_t(n_[0]) * n_[1] * n_[2];
    mask3_.resize(total), mask2_.resize(std::size_t(n_[0]) * n_[2]);
    column_.resize(std::size_t(n_[0]) * n_[2]);
  }
  const std::string dir = c.output.directory;
  rows_ = std::make_unique<Series>(comm_, dir + "/bubbles.csv", first,
                                   "step,time,view,track,cells,size,d_eq,x,y,z,width,height,"
                                   "rise_velocity");
  stats_ = std::make_unique<Series>(comm_, dir + "/bubble_stats.csv", first,
                                    "step,time,count_3d,mean_d_eq_3d,std_d_eq_3d,volume_3d,"
                                    "mean_rise_3d,count_2d,mean_d_eq_2d,std_d_eq_2d,mean_rise_2d");
}

BubbleSeries::~BubbleSeries() = default;

void BubbleSeries::sample(std::int64_t q, double t, Vec eps) {
  PX_CHECK_PETSC(DMDAGlobalToNaturalBegin(dm_, eps, INSERT_VALUES, natural_));
  PX_CHECK_PETSC(DMDAGlobalToNaturalEnd(dm_, eps, INSERT_VALUES, natural_));
  PX_CHECK_PETSC(VecScatterBegin(scatter_, natural_, seq_, INSERT_VALUES, SCATTER_FORWARD));
  PX_CHECK_PETSC(VecScatterEnd(scatter_, natural_, seq_, INSERT_VALUES, SCATTER_FORWARD));
  std::string rows, stat;
  if (!mask3_.empty()) { // rank 0
    const PetscScalar* e;
    PX_CHECK_PETSC(VecGetArrayRead(seq_, &e));
    const int nx = n_[0], ny = n_[1], nz = n_[2];
    const int k0 = int(std::ceil(b_.z_min / h_[2] - 0.5 - 1e-12)); // first centre >= z_min
    std::fill(column_.begin(), column_.end(), 0.0);
    for (int k = 0; k < nz; ++k)
      for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
          const std::size_t c = std::size_t(i) + std::size_t(nx) * (j + std::size_t(ny) * k);
          const double v = double(e[c]);
          mask3_[c] = k >= k0 && v > b_.threshold;
          const std::size_t p = std::size_t(i) + std::size_t(nx) * k;
          if (b_.depth_average)
            column_[p] += v / ny;
          else if (j == b_.slice_layer)
            column_[p] = v;
        }
    PX_CHECK_PETSC(VecRestoreArrayRead(seq_, &e));
    for (int k = 0; k < nz; ++k)
      for (int i = 0; i < nx; ++i) {
        const std::size_t p = std::size_t(i) + std::size_t(nx) * k;
        mask2_[p] = k >= k0 && column_[p] > b_.threshold;
      }
    last3_ = find_bubbles(mask3_, n_, h_, periodic_, b_.min_cells, false);
    last2_ = find_bubbles(mask2_, {nx, 1, nz}, h_, {periodic_[0], false, periodic_[2]},
                          b_.min_cells, true);
    track3_.track(last3_, q, t);
    track2_.track(last2_, q, t);
    auto rise = [](const std::vector<Bubble>& b) {
      double s = 0;
      int m = 0;
      for (const auto& x : b)
        if (x.tracked) s += x.rise, ++m;
      return m > 0 ? s / m : NAN;
    };
    double vol = 0;
    for (const auto& x : last3_.bubbles) vol += x.size;
    for (const auto* set : {&last3_, &last2_})
      for (const auto& x : set->bubbles)
        rows += fmt::format("{},{:.9g},{},{},{},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},"
                            "{}\n",
                            q, t, set == &last3_ ? "3d" : "2d", x.track, x.cells, x.size, x.d_eq,
                            x.centre[0], x.centre[1], x.centre[2], x.width, x.height,
                            x.tracked ? fmt::format("{:.6g}", x.rise) : "nan");
    const auto [m3, s3] = mean_std(last3_.bubbles);
    const auto [m2, s2] = mean_std(last2_.bubbles);
    stat = fmt::format("{},{:.9g},{},{:.6g},{:.6g},{:.6g},{:.6g},{},{:.6g},{:.6g},{:.6g}", q, t,
                       last3_.bubbles.size(), m3, s3, vol, rise(last3_.bubbles),
                       last2_.bubbles.size(), m2, s2, rise(last2_.bubbles));
  }
  rows_->lines(rows);
  stats_->row("{}", stat);
}

void BubbleSeries::flush() {
  rows_->flush();
  stats_->flush();
}

} // namespace px::io
