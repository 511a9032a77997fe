#include "px/fluid/inlet.hpp"

#include "px/core/error.hpp"

#include <cmath>
#include <fmt/format.h>
#include <mpi.h>
#include <numbers>

namespace px::fluid {

std::vector<std::array<double, 2>> distributor_holes(const config::Inlet& in, double lx,
                                                     double ly) {
  std::vector<std::array<double, 2>> h;
  if (in.holes[0] > 0) {
    // holes = [nx, ny]: square, centred in equal sub-rectangles; triangular, rows staggered by
    // half a pitch (even rows at (a + 1/4) p, odd ones at (a + 3/4) p, symmetric in x)
    const bool tri = in.pattern == "triangular";
    for (int b = 0; b < in.holes[1]; ++b)
      for (int a = 0; a < in.holes[0]; ++a) {
        const double fx = tri ? (b % 2 ? 0.75 : 0.25) : 0.5;
        h.push_back({(a + fx) * lx / in.holes[0], (b + 0.5) * ly / in.holes[1]});
      }
    return h;
  }
  // open-area fraction phi with hole diameter dh: square pitch s^2 = pi dh^2 / (4 phi);
  // triangular pitch (one hole per sqrt(3)/2 s^2) s^2 = pi dh^2 / (2 sqrt(3) phi).
  const double a = std::numbers::pi * in.hole_diameter * in.hole_diameter / 4.0;
  const bool tri = in.pattern == "triangular";
  const double s = std::sqrt(a / (in.open_area * (tri ? std::sqrt(3.0) / 2.0 : 1.0)));
  const double row = tri ? s * std::sqrt(3.0) / 2.0 : s;
  const int ny = std::max(1, int(std::floor(ly / row)));
  const double y0 = 0.5 * (ly - (ny - 1) * row);
  for (int b = 0; b < ny; ++b) {
    const double off = (tri && (b % 2)) ? 0.5 * s : 0.0;
    const int nx = std::max(1, int(std::floor((lx - off) / s)));
    const double x0 = 0.5 * (lx - off - (nx - 1) * s) + off;
    for (int q = 0; q < nx; ++q) h.push_back({x0 + q * s, y0 + b * row});
  }
  return h;
}

std::vector<double> inlet_superficial_velocity(MPI_Comm comm, const config::Inlet& in,
                                               const grid::StaggeredGrid& g) {
  const auto& b = g.cells();
  const int nx = b.hi[0] - b.lo[0], ny = b.hi[1] - b.lo[1];
  std::vector<double> u(std::size_t(nx) * ny, in.velocity);
  if (b.lo[2] != 0) u.clear(); // only ranks holding the bottom layer own inlet faces
  if (in.kind == config::InletKind::Profile) {
    for (int j = 0; j < ny && !u.empty(); ++j)
      for (int i = 0; i < nx; ++i)
        u[std::size_t(j) * nx + i] = in.profile[std::size_t(b.lo[1] + j) * g.n(0) + b.lo[0] + i];
  } else if (in.kind == config::InletKind::Distributor) {
    const double lx = g.n(0) * g.h(0), ly = g.n(1) * g.h(1);
    const auto holes = distributor_holes(in, lx, ly);
    const double r2 = 0.25 * in.hole_diameter * in.hole_diameter;
    constexpr int kS = 64; // samples per face edge
    double local = 0;
    for (int j = 0; j < ny && !u.empty(); ++j)
      for (int i = 0; i < nx; ++i) {
        const double x0 = (b.lo[0] + i) * g.h(0), y0 = (b.lo[1] + j) * g.h(1);
        const double rh = 0.5 * in.hole_diameter;
        std::vector<std::array<double, 2>> near; // holes whose bounding box meets the face
        for (const auto& h : holes)
          if (h[0] + rh > x0 && h[0] - rh < x0 + g.h(0) && h[1] + rh > y0 &&
              h[1] - rh < y0 + g.h(1))
            near.push_back(h);
        int hit = 0;
        for (int sy = 0; sy < kS && !near.empty(); ++sy)
          for (int sx = 0; sx < kS; ++sx) {
            const double x = x0 + (sx + 0.5) * g.h(0) / kS, y = y0 + (sy + 0.5) * g.h(1) / kS;
            for (const auto& h : near)
              if ((x - h[0]) * (x - h[0]) + (y - h[1]) * (y - h[1]) < r2) {
                ++hit;
                break;
              }
          }
        const double phi = double(hit) / (kS * kS);
        u[std::size_t(j) * nx + i] = phi;
        local += phi;
      }
    double total = 0;
    MPI_Allreduce(&local, &total, 1, MPI_DOUBLE, MPI_SUM, comm);
    const double mean = total / (double(g.n(0)) * g.n(1));
    if (!(mean > 0))
      throw InputError(fmt::format(
          "fluid.inlet.hole_diameter = {} m: the holes cover none of the {} x {} sample points "
          "per bottom face; use larger holes or a uniform inlet",
          in.hole_diameter, kS, kS));
    for (double& v : u) v = in.velocity * v / mean;
  }
  return u;
}

} // namespace px::fluid
