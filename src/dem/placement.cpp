#include "px/dem/placement.hpp"

#include "px/core/error.hpp"

#include <cmath>
#include <cstdlib>
#include <fmt/format.h>
#include <fstream>
#include <numbers>
#include <sstream>
#include <unistd.h>
#include <unordered_map>
#include <unordered_set>

namespace px::dem {

namespace {
/// Memory of one particle in the run (docs/performance.md, "Memory": 565-605 bytes per particle
/// of peak RSS at 1 rank on the dem-bed scene, 713-843 before the rebuild's scratch was freed),
/// with a margin for denser packings and models with per-particle fields.
constexpr double kBytesPerParticle = 750;

double normal(std::uint64_t seed, std::uint64_t id, std::uint64_t draw) {
  // Box-Muller from two hashed uniforms.
  const double u1 = 1.0 - hash_uniform(seed, id, draw), u2 = hash_uniform(seed, id, draw + 1);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

void check_inside(const config::Case& c, const Vec3& x, double r, const std::string& what) {
  for (int k = 0; k < 3; ++k) {
    const bool per = c.domain.periodic[k];
    if (per) continue;
    if (x[k] - r < -1e-12 * c.domain.size[k] || x[k] + r > c.domain.size[k] * (1 + 1e-12))
      throw InputError(fmt::format("{}: particle at ({}, {}, {}) with radius {} lies outside the "
                                   "column [0, {}] x [0, {}] x [0, {}]",
                                   what, x[0], x[1], x[2], r, c.domain.size[0], c.domain.size[1],
                                   c.domain.size[2]));
  }
}

Vec3 wrap(const config::Case& c, Vec3 x) {
  for (int k = 0; k < 3; ++k)
    if (c.domain.periodic[k]) {
      x[k] = std::fmod(x[k], c.domain.size[k]);
      if (x[k] < 0) x[k] += c.domain.size[k];
    }
  return x;
}

std::int64_t place_lattice(const config::Case& c, const config::Placement& pl,
                           const grid::Decomposition& dec, ParticleStore& p, std::int64_t base) {
  const auto& ty = c.types[pl.type];
  const double a = pl.spacing * ty.size.largest();
  int n[3];
  for (int k = 0; k < 3; ++k) n[k] = int(std::floor((pl.hi[k] - pl.lo[k]) / a + 1e-9));
  const std::uint64_t seed = c.run.seed;
  std::int64_t placed = 0;
  for (int kz = 0; kz < n[2] && placed < pl.count; ++kz)
    for (int ky = 0; ky < n[1] && placed < pl.count; ++ky)
      for (int kx = 0; kx < n[0] && placed < pl.count; ++kx) {
        const std::int64_t gid = base + placed++;
        const std::uint64_t u = std::uint64_t(gid);
        const double d = sample_diameter(ty.size, seed, u);
        Vec3 x = pl.lo + a * Vec3(kx + 0.5, ky + 0.5, kz + 0.5);
        const double half_gap = 0.5 * (a - d);
        for (int k = 0; k < 3; ++k)
          x[k] += pl.jitter * half_gap * (2.0 * hash_uniform(seed, u, 10 + k) - 1.0);
        x = wrap(c, x);
        if (dec.owner(x) != dec.rank()) continue;
        Vec3 v = pl.velocity;
        for (int k = 0; k < 3; ++k)
          v[k] += pl.velocity_jitter * (2.0 * hash_uniform(seed, u, 20 + k) - 1.0);
        p.add(gid, pl.type, 0.5 * d,
              sample_property(ty.density, ty.density_distribution, seed, u, kDensityDraw), x, v,
              Vec3::Zero());
      }
  return placed;
}

struct FileParticle {
  std::int64_t file_id;
  double d, rho;
  Vec3 x, v{0, 0, 0}, w{0, 0, 0};
};

std::vector<FileParticle> read_lammps(const std::string& path, Vec3& box) {
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("{}: cannot open the particle file", path));
  std::string line;
  std::vector<FileParticle> out;
  std::unordered_map<std::int64_t, std::size_t> index;
  std::unordered_set<std::int64_t> seen_velocity;
  double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  int section = 0; // 0 header, 1 atoms, 2 velocities, 3 other
  long lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (lineno == 1) continue; // the first line of a LAMMPS data file is its title
    const auto hash = line.find('#');
    std::string body = line.substr(0, hash);
    std::istringstream ss(body);
    std::string first;
    if (!(ss >> first)) continue;
    if (first == "Atoms") {
      section = 1;
      continue;
    }
    if (first == "Velocities") {
      section = 2;
      continue;
    }
    if (std::isalpha(static_cast<unsigned char>(first[0]))) {
      section = 3;
      continue;
    }
    if (section == 0) {
      std::istringstream s2(body);
      double a, b;
      std::string k1, k2;
      if (s2 >> a >> b >> k1 >> k2) {
        const int ax = k1 == "xlo" ? 0 : k1 == "ylo" ? 1 : k1 == "zlo" ? 2 : -1;
        if (ax >= 0) lo[ax] = a, hi[ax] = b;
      }
      continue;
    }
    std::istringstream s2(body);
    if (section == 1) {
      FileParticle fp;
      int type;
      if (!(s2 >> fp.file_id >> type >> fp.d >> fp.rho >> fp.x[0] >> fp.x[1] >> fp.x[2]))
        throw InputError(fmt::format("{}:{}: expected 'id type diameter density x y z' in the "
                                     "Atoms section (atom_style sphere)",
                                     path, lineno));
      if (!(fp.d > 0) || !(fp.rho > 0))
        throw InputError(fmt::format("{}:{}: diameter {} and density {} must be > 0", path, lineno,
                                     fp.d, fp.rho));
      if (!fp.x.allFinite())
        throw InputError(fmt::format("{}:{}: position ({}, {}, {}) is not finite", path, lineno,
                                     fp.x[0], fp.x[1], fp.x[2]));
      const auto [it, fresh] = index.emplace(fp.file_id, out.size());
      if (!fresh)
        throw InputError(fmt::format("{}:{}: atom id {} appears twice in the Atoms section (first "
                                     "at atom {} of the section): ids must be unique",
                                     path, lineno, fp.file_id, it->second + 1));
      out.push_back(fp);
    } else if (section == 2) {
      std::int64_t id;
      Vec3 v, w;
      if (!(s2 >> id >> v[0] >> v[1] >> v[2] >> w[0] >> w[1] >> w[2]))
        throw InputError(
            fmt::format("{}:{}: expected 'id vx vy vz wx wy wz' in Velocities", path, lineno));
      auto it = index.find(id);
      if (it == index.end())
        throw InputError(fmt::format("{}:{}: velocity for unknown atom id {}", path, lineno, id));
      if (!v.allFinite() || !w.allFinite())
        throw InputError(fmt::format("{}:{}: velocity of atom {} is not finite", path, lineno, id));
      if (!seen_velocity.insert(id).second)
        throw InputError(fmt::format("{}:{}: atom id {} has a second line in the Velocities "
                                     "section",
                                     path, lineno, id));
      out[it->second].v = v, out[it->second].w = w;
    }
  }
  if (out.empty()) throw InputError(fmt::format("{}: no Atoms section with particles", path));
  box = Vec3(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
  return out;
}

std::vector<FileParticle> read_csv(const std::string& path, double default_rho) {
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("{}: cannot open the particle file", path));
  std::string line;
  std::vector<FileParticle> out;
  long lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    for (char& ch : line)
      if (ch == ',') ch = ' ';
    const auto hash = line.find('#');
    std::istringstream ss(line.substr(0, hash));
    std::vector<double> vals;
    // every word must be a whole finite number: `nan`, `inf` or `1.5x` stops with the line
    for (std::string word; ss >> word;) {
      char* end = nullptr;
      const double v = std::strtod(word.c_str(), &end);
      if (end == word.c_str() || *end != '\0' || !std::isfinite(v))
        throw InputError(fmt::format("{}:{}: '{}' is not a finite number (expected 'x y z "
                                     "diameter [vx vy vz]')",
                                     path, lineno, word));
      vals.push_back(v);
    }
    if (vals.empty()) continue;
    if (vals.size() != 4 && vals.size() != 7)
      throw InputError(fmt::format("{}:{}: expected 'x y z diameter [vx vy vz]', found {} "
                                   "numbers",
                                   path, lineno, vals.size()));
    FileParticle fp;
    fp.file_id = std::int64_t(out.size());
    fp.x = Vec3(vals[0], vals[1], vals[2]);
    fp.d = vals[3];
    fp.rho = default_rho;
    if (!(fp.d > 0))
      throw InputError(fmt::format("{}:{}: diameter {} must be > 0", path, lineno, fp.d));
    if (vals.size() == 7) fp.v = Vec3(vals[4], vals[5], vals[6]);
    out.push_back(fp);
  }
  if (out.empty()) throw InputError(fmt::format("{}: no particles in the file", path));
  return out;
}

std::int64_t place_file(const config::Case& c, const config::Placement& pl,
                        const grid::Decomposition& dec, ParticleStore& p, std::int64_t base) {
  Vec3 box(0, 0, 0);
  const auto parts = pl.format == config::FileFormat::LammpsData
                         ? read_lammps(pl.path, box)
                         : read_csv(pl.path, c.types[pl.type].density);
  Vec3 period = pl.tile_period;
  for (int k = 0; k < 3; ++k)
    if (period[k] <= 0) period[k] = box[k];
  std::int64_t gid = base;
  const double dmax = c.types[pl.type].size.largest(), dmin = c.types[pl.type].size.smallest();
  for (int ty = 0; ty < pl.tile[1]; ++ty)
    for (int tx = 0; tx < pl.tile[0]; ++tx)
      for (const auto& fp : parts) {
        const std::int64_t id = gid++;
        const Vec3 xw = wrap(c, fp.x + pl.offset + Vec3(tx * period[0], ty * period[1], 0));
        check_inside(c, xw, 0.0, fmt::format("{} (particle {} of the file)", pl.path, fp.file_id));
        // The contact time, hence the safe dt, comes from the type's smallest size and its
        // density: a smaller or lighter particle would collide with too few steps per contact.
        if (fp.d < dmin * (1 - 1e-9))
          throw InputError(fmt::format(
              "{}: particle {} has diameter {} m, smaller than the smallest diameter {} m of "
              "type '{}' (the contact time and the safe dt are set from the type's sizes): "
              "declare a size distribution for the type that covers the file's sizes",
              pl.path, fp.file_id, fp.d, dmin, c.types[pl.type].name));
        if (fp.rho < c.types[pl.type].density_min() * (1 - 1e-9))
          throw InputError(fmt::format("{}: particle {} has density {} kg/m^3, below the lowest "
                                       "density {} kg/m^3 of type '{}' (the contact time and the "
                                       "safe dt are set from the type): set the type's density "
                                       "(or density_min) to the file's lowest",
                                       pl.path, fp.file_id, fp.rho, c.types[pl.type].density_min(),
                                       c.types[pl.type].name));
        if (fp.d > dmax * (1 + 1e-9))
          throw InputError(fmt::format("{}: particle {} has diameter {} m, larger than the "
                                       "largest diameter {} m of type '{}' (the neighbour search "
                                       "and contact time are sized from the type)",
                                       pl.path, fp.file_id, fp.d, dmax, c.types[pl.type].name));
        if (dec.owner(xw) != dec.rank()) continue;
        p.add(id, pl.type, 0.5 * fp.d, fp.rho, xw, fp.v + pl.velocity, fp.w);
      }
  return gid - base;
}
} // namespace

double sample_diameter(const config::SizeDistribution& s, std::uint64_t seed, std::uint64_t id) {
  using K = config::SizeKind;
  switch (s.kind) {
  case K::Monodisperse:
    return s.d;
  case K::Uniform:
    return s.d_min + hash_uniform(seed, id, 0) * (s.d_max - s.d_min);
  case K::Discrete: {
    const double u = hash_uniform(seed, id, 0);
    double acc = 0;
    for (std::size_t k = 0; k < s.diameters.size(); ++k) {
      acc += s.fractions[k];
      if (u < acc) return s.diameters[k];
    }
    return s.diameters.back();
  }
  case K::Normal:
  case K::Lognormal: {
    const double s2 = std::log(1 + s.d_std * s.d_std / (s.d_mean * s.d_mean));
    const double mu = std::log(s.d_mean) - 0.5 * s2;
    for (std::uint64_t k = 0; k < 1000; ++k) { // rejection to the cut-offs [d_min, d_max]
      const double g = normal(seed, id, 2 + 2 * k);
      const double d =
          s.kind == K::Normal ? s.d_mean + s.d_std * g : std::exp(mu + std::sqrt(s2) * g);
      if (d >= s.d_min && d <= s.d_max) return d;
    }
    return std::clamp(s.d_mean, s.d_min, s.d_max);
  }
  }
  return s.d;
}

double sample_property(double value, const config::PropertyDistribution& d, std::uint64_t seed,
                       std::uint64_t id, std::uint64_t draw) {
  using K = config::PropertyKind;
  switch (d.kind) {
  case K::Constant:
    return value;
  case K::Uniform:
    return d.lo + hash_uniform(seed, id, draw) * (d.hi - d.lo);
  case K::Normal:
    for (std::uint64_t k = 0; k < 1000; ++k) { // rejection to the cut-offs [lo, hi]
      const double v = value + d.std * normal(seed, id, draw + 2 * k);
      if (v >= d.lo && v <= d.hi) return v;
    }
    return std::clamp(value, d.lo, d.hi);
  }
  return value;
}

void check_memory(const config::Case& c, const grid::Decomposition& dec) {
  // Lattice fills are counted before anything is allocated; a count no rank of this job could
  // hold even if the particles spread evenly is refused (file placements hold what their file
  // holds and are read as they come).
  // (a file placement's count is 0 until its file is read)
  double total = 0;
  std::size_t largest = 0;
  for (std::size_t k = 0; k < c.placement.size(); ++k) {
    total += double(c.placement[k].count);
    if (c.placement[k].count > c.placement[largest].count) largest = k;
  }
  if (total == 0) return;
  MPI_Comm node;
  MPI_Comm_split_type(dec.comm(), MPI_COMM_TYPE_SHARED, dec.rank(), MPI_INFO_NULL, &node);
  int on_node = 1;
  MPI_Comm_size(node, &on_node);
  MPI_Comm_free(&node);
  const double phys = double(sysconf(_SC_PHYS_PAGES)) * double(sysconf(_SC_PAGESIZE));
  double per_rank = phys / on_node, least = 0;
  MPI_Allreduce(&per_rank, &least, 1, MPI_DOUBLE, MPI_MIN, dec.comm());
  const double need = total * kBytesPerParticle / dec.size();
  if (need > least)
    throw InputError(fmt::format(
        "placement[{}].count = {}: the lattice fills ask for {:.4g} particles, about {:.3g} GB "
        "per rank at {:.0f} bytes per particle even if spread evenly over {} ranks; this node "
        "has {:.3g} GB per rank ({} ranks on it): lower the count or run on more ranks",
        largest, c.placement[largest].count, total, need / 1e9, kBytesPerParticle, dec.size(),
        least / 1e9, on_node));
}

std::int64_t place_particles(const config::Case& c, const grid::Decomposition& dec,
                             ParticleStore& p) {
  check_memory(c, dec);
  std::int64_t base = 0;
  for (std::size_t k = 0; k < c.placement.size(); ++k) {
    const auto& pl = c.placement[k];
    base += pl.method == config::PlacementMethod::Lattice ? place_lattice(c, pl, dec, p, base)
                                                          : place_file(c, pl, dec, p, base);
  }
  return base;
}

} // namespace px::dem
