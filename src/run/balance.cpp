#include "px/run/balance.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <numeric>
#include <stdexcept>

namespace px::run {

std::vector<std::int64_t> split_layers(std::span<const double> w, int parts, int min_layers) {
  const auto n = std::int64_t(w.size());
  if (parts < 1 || std::int64_t(parts) * min_layers > n)
    throw std::invalid_argument(
        fmt::format("split_layers: {} parts of >= {} layers in {} layers", parts, min_layers, n));
  std::vector<double> prefix(std::size_t(n) + 1, 0.0); // prefix[k]: the sum of w[0..k)
  for (std::int64_t k = 0; k < n; ++k)
    prefix[std::size_t(k) + 1] = prefix[std::size_t(k)] + w[std::size_t(k)];
  const double total = prefix.back();
  std::vector<std::int64_t> out;
  std::int64_t start = 0;
  for (int j = 0; j + 1 < parts; ++j) {
    const double target = total * double(j + 1) / parts;
    const std::int64_t lo = start + min_layers, hi = n - std::int64_t(parts - 1 - j) * min_layers;
    std::int64_t best = lo;
    for (std::int64_t e = lo; e <= hi; ++e) // e: the first layer of the next part
      if (std::abs(prefix[std::size_t(e)] - target) < std::abs(prefix[std::size_t(best)] - target))
        best = e;
    out.push_back(best - start);
    start = best;
  }
  out.push_back(n - start);
  return out;
}

std::string Load::describe() const {
  return fmt::format("load: particles per rank {}..{} (mean {:.0f}), cells {}..{} (mean {:.0f}); "
                     "cost = particles x (1 + {:.3g} x pairs / 2) + {:.3g} x cells: max/mean "
                     "{:.3f}, {:.3f} on balanced ranges",
                     particles_min, particles_max, particles_mean, cells_min, cells_max, cells_mean,
                     pair_cost, cell_cost, imbalance, predicted);
}

void pair_weights(std::span<const std::uint32_t> i, std::span<const std::uint32_t> j,
                  std::size_t n_owned, double pair_cost, std::vector<double>& w) {
  w.assign(n_owned, 1.0);
  const double h = 0.5 * pair_cost;
  for (std::size_t q = 0; q < i.size(); ++q) {
    if (i[q] < n_owned) w[i[q]] += h;
    if (j[q] < n_owned) w[j[q]] += h;
  }
}

Load assess_load(const grid::Decomposition& dec, std::span<const Vec3> x,
                 std::span<const double> weight, double cell_cost, double pair_cost,
                 double min_width, int min_cells) {
  if (!weight.empty() && weight.size() != x.size())
    throw std::invalid_argument("assess_load: one weight per particle, or none");
  auto wt = [&](std::size_t i) { return weight.empty() ? 1.0 : weight[i]; };
  MPI_Comm comm = dec.comm();
  const int P = dec.size();
  const auto& procs = dec.procs();
  const Vec3& h = dec.cell_size();
  std::array<int, 3> n{};
  for (int a = 0; a < 3; ++a)
    n[a] = int(std::accumulate(dec.ranges()[a].begin(), dec.ranges()[a].end(), PetscInt(0)));
  auto cell_of = [&](const Vec3& p, int a) {
    return std::clamp(int(std::floor(p[a] / h[a])), 0, n[a] - 1);
  };
  // the marginal particle counts of every split axis, and this rank's count
  std::array<std::vector<double>, 3> marg;
  for (int a = 0; a < 3; ++a)
    if (procs[a] > 1) marg[a].assign(std::size_t(n[a]), 0.0);
  for (std::size_t i = 0; i < x.size(); ++i)
    for (int a = 0; a < 3; ++a)
      if (procs[a] > 1) marg[a][std::size_t(cell_of(x[i], a))] += wt(i);
  for (int a = 0; a < 3; ++a)
    if (procs[a] > 1) MPI_Allreduce(MPI_IN_PLACE, marg[a].data(), n[a], MPI_DOUBLE, MPI_SUM, comm);
  Load L;
  L.cell_cost = cell_cost, L.pair_cost = pair_cost;
  // the balanced ranges: each split axis on its marginal cost
  for (int a = 0; a < 3; ++a) {
    const auto& r = dec.ranges()[a];
    if (procs[a] == 1) {
      L.ranges[a].assign(r.begin(), r.end());
      continue;
    }
    const double cells_per_layer = double(n[0]) * n[1] * n[2] / n[a];
    std::vector<double> w(std::size_t(n[a]));
    for (int k = 0; k < n[a]; ++k)
      w[std::size_t(k)] = marg[a][std::size_t(k)] + cell_cost * cells_per_layer;
    const int min_layers = std::max(min_cells, int(std::ceil(min_width / h[a] - 1e-9)));
    L.ranges[a] = split_layers(w, procs[a], min_layers);
  }
  // this rank's load now, and every rank's on the balanced ranges
  const std::int64_t own = std::int64_t(x.size());
  std::int64_t cells = 1;
  for (int a = 0; a < 3; ++a) cells *= dec.ranges()[a][std::size_t(dec.coord()[a])];
  // per rank: particles now, their weight now, then the weight on the balanced ranges
  std::vector<double> pc(std::size_t(3 * P), 0.0);
  pc[std::size_t(dec.rank())] = double(own);
  for (std::size_t i = 0; i < x.size(); ++i) pc[std::size_t(P + dec.rank())] += wt(i);
  std::array<std::vector<int>, 3> part_of;
  for (int a = 0; a < 3; ++a) {
    part_of[a].resize(std::size_t(n[a]));
    int c = 0;
    std::int64_t end = L.ranges[a][0];
    for (int k = 0; k < n[a]; ++k) {
      while (k >= end) end += L.ranges[a][std::size_t(++c)];
      part_of[a][std::size_t(k)] = c;
    }
  }
  for (std::size_t i = 0; i < x.size(); ++i) {
    const Vec3& p = x[i];
    const int r = part_of[0][std::size_t(cell_of(p, 0))] +
                  procs[0] * (part_of[1][std::size_t(cell_of(p, 1))] +
                              procs[1] * part_of[2][std::size_t(cell_of(p, 2))]);
    pc[std::size_t(2 * P + r)] += wt(i);
  }
  MPI_Allreduce(MPI_IN_PLACE, pc.data(), 3 * P, MPI_DOUBLE, MPI_SUM, comm);
  std::vector<std::int64_t> cc(std::size_t(P), 0);
  cc[std::size_t(dec.rank())] = cells;
  MPI_Allreduce(MPI_IN_PLACE, cc.data(), P, MPI_INT64_T, MPI_SUM, comm);
  double now_max = 0, now_sum = 0, new_max = 0, new_sum = 0;
  L.particles_min = L.cells_min = INT64_MAX;
  for (int r = 0; r < P; ++r) {
    const auto p_now = std::int64_t(pc[std::size_t(r)]);
    L.particles_min = std::min(L.particles_min, p_now),
    L.particles_max = std::max(L.particles_max, p_now);
    L.cells_min = std::min(L.cells_min, cc[std::size_t(r)]),
    L.cells_max = std::max(L.cells_max, cc[std::size_t(r)]);
    L.particles_mean += double(p_now) / P, L.cells_mean += double(cc[std::size_t(r)]) / P;
    const double c_now = pc[std::size_t(P + r)] + cell_cost * double(cc[std::size_t(r)]);
    now_max = std::max(now_max, c_now), now_sum += c_now;
    const int ix = r % procs[0], iy = (r / procs[0]) % procs[1], iz = r / (procs[0] * procs[1]);
    const double cells_new = double(L.ranges[0][std::size_t(ix)]) *
                             double(L.ranges[1][std::size_t(iy)]) *
                             double(L.ranges[2][std::size_t(iz)]);
    const double c_new = pc[std::size_t(2 * P + r)] + cell_cost * cells_new;
    new_max = std::max(new_max, c_new), new_sum += c_new;
  }
  L.imbalance = now_sum > 0 ? now_max * P / now_sum : 1.0;
  L.predicted = new_sum > 0 ? new_max * P / new_sum : 1.0;
  return L;
}

} // namespace px::run
