/// Engine::save / Engine::restore: the particle part of a checkpoint (io/checkpoint.hpp).
#include "px/core/error.hpp"
#include "px/dem/engine.hpp"
#include "px/dem/field_io.hpp"
#include "px/io/checkpoint.hpp"

#include <algorithm>
#include <fmt/format.h>
#include <type_traits>

namespace px::dem {

namespace {
const double* flat(const std::vector<Vec3>& v) {
  return v.empty() ? nullptr : v.data()->data();
}
void unflat(const std::vector<double>& in, std::vector<Vec3>& out, std::size_t first,
            std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    out[first + i] = Vec3(in[3 * i], in[3 * i + 1], in[3 * i + 2]);
}
} // namespace

void Engine::save(io::CheckpointWriter& w) const {
  const std::size_t n = p_.n_owned;
  w.attr("dem.step", step_);
  w.attr("dem.n_global", n_global_);
  w.attr("dem.force_models", models_.names());
  write_fields(w, p_); // every checkpointed field of the table
  // lists of this layout, slot by slot
  w.block("dem/pair_i", lists_.contacts.i);
  w.block("dem/pair_j", lists_.contacts.j);
  w.block("dem/pair_shear", flat(lists_.contacts.shear), lists_.contacts.size(), 3);
  if (models_.needs_near()) { // the longer-range list of this layout
    w.block("dem/near_i", lists_.near.i);
    w.block("dem/near_j", lists_.near.j);
  }
  w.block("dem/wall_i", lists_.walls.i);
  w.block("dem/wall_w", lists_.walls.wall);
  w.block("dem/wall_shear", flat(lists_.walls.shear), lists_.walls.size(), 3);
  w.block("dem/wall_sqrt_m", lists_.walls.sqrt_m);
  std::vector<std::int64_t> counts;
  std::vector<std::uint32_t> idx;
  ex_->ghost_lists(counts, idx);
  w.block("dem/ghost_channel_count", counts);
  w.block("dem/ghost_send", idx);
  w.block("dem/ghost_id", p_.id.data() + n, p_.n_ghost);
  // contact history keyed by ids (any layout): touching springs, as collect_history sees them.
  // One column at a time, each of its exact size: a checkpoint of a large bed then adds the
  // largest column (the springs, 24 B per touching pair) to the peak memory, not all seven
  // with the slack of growing vectors (about 140 B per particle in a settled bed).
  const std::size_t nc = lists_.contacts.sprung(), nw = lists_.walls.sprung();
  auto column = [&w](const char* name, std::size_t count, auto value, auto each) {
    using T = decltype(value(std::size_t(0)));
    std::vector<T> col;
    col.reserve(count);
    each([&](std::size_t k) { col.push_back(value(k)); });
    if constexpr (std::is_same_v<T, Vec3>)
      w.block(name, flat(col), col.size(), 3);
    else
      w.block(name, col);
  };
  auto touching_pairs = [this](auto&& f) {
    for (std::size_t k = 0; k < lists_.contacts.size(); ++k)
      if (lists_.contacts.shear[k].squaredNorm() != 0) f(k);
  };
  auto touching_walls = [this](auto&& f) {
    for (std::size_t k = 0; k < lists_.walls.size(); ++k)
      if (lists_.walls.shear[k].squaredNorm() != 0) f(k);
  };
  auto entry = [this, n](std::size_t k) {
    const auto i = lists_.contacts.i[k], j = lists_.contacts.j[k];
    return OldPair::of(p_.id[i], p_.id[j], lists_.contacts.shear[k], i < n, j < n);
  };
  column(
      "dem/contact_a", nc, [&](std::size_t k) { return entry(k).a; }, touching_pairs);
  column(
      "dem/contact_b", nc, [&](std::size_t k) { return entry(k).b(); }, touching_pairs);
  column(
      "dem/contact_side", nc, [&](std::size_t k) { return std::uint8_t(entry(k).side()); },
      touching_pairs);
  column(
      "dem/contact_shear", nc, [&](std::size_t k) { return entry(k).s; }, touching_pairs);
  column(
      "dem/wall_contact_id", nw, [&](std::size_t k) { return p_.id[lists_.walls.i[k]]; },
      touching_walls);
  column(
      "dem/wall_contact_wall", nw,
      [&](std::size_t k) { return std::int32_t(lists_.walls.wall[k]); }, touching_walls);
  column(
      "dem/wall_contact_shear", nw, [&](std::size_t k) { return Vec3(lists_.walls.shear[k]); },
      touching_walls);
  const std::int64_t cnt[8] = {counters_.rebuilds,
                               counters_.migrations,
                               counters_.cross_contacts,
                               counters_.cross_sliding,
                               counters_.empty_rank_steps,
                               counters_.sliding,
                               overlap_.id,
                               overlap_.partner};
  w.block("dem/counters", cnt, 1, 8);
  w.block("dem/max_overlap", &overlap_.max, 1);
  const double exited[2] = {double(exited_), exited_mass_}; // global: the same on every rank
  w.block("dem/exited", exited, 1, 2);
}

bool Engine::restore(const io::CheckpointReader& r) {
  make_layout();
  check_fields(r, p_); // the same models on both sides
  if (r.has("dem.force_models") && r.attr_string("dem.force_models") != models_.names())
    throw InputError(fmt::format("restart file {}: it was written with the force models '{}', "
                                 "this case has '{}': restart with the case that wrote it",
                                 r.path(), r.attr_string("dem.force_models"), models_.names()));
  step_ = r.attr_int("dem.step");
  n_global_ = r.attr_int("dem.n_global");
  exited_ = 0, exited_mass_ = 0;
  if (r.has("dem/exited")) { // written since the open-top removal (older files: none removed)
    std::vector<double> ex;
    r.read_block("dem/exited", 0, 2, ex);
    exited_ = std::int64_t(ex.at(0)), exited_mass_ = ex.at(1);
  }
  // Same layout: the writer's rank count and ownership ranges.
  bool same = r.attr_int("ranks") == dec_->size();
  for (int a = 0; a < 3 && same; ++a) {
    std::vector<std::int64_t> stored;
    r.read(fmt::format("layout/ranges_{}", "xyz"[a]), 0,
           r.counts(fmt::format("layout/ranges_{}", "xyz"[a]))[0], 1, stored);
    const auto& mine = dec_->ranges()[a];
    same = stored.size() == mine.size() && std::equal(mine.begin(), mine.end(), stored.begin());
  }
  if (same)
    restore_exact(r);
  else
    restore_portable(r);
  std::int64_t local = std::int64_t(p_.n_owned), sum = 0;
  MPI_Allreduce(&local, &sum, 1, MPI_INT64_T, MPI_SUM, comm_);
  if (sum != n_global_)
    throw InputError(fmt::format("restart file {}: {} particles read, the file says {}", r.path(),
                                 sum, n_global_));
  return same;
}

void Engine::restore_exact(const io::CheckpointReader& r) {
  const int me = dec_->rank();
  std::vector<double> d;
  // Per-rank counts of a damaged or crafted file may disagree between datasets on one rank
  // only: every check below records its verdict, and the ranks agree (first_error) before the
  // next communication, so all of them refuse the file together.
  std::string err;
  auto need = [&](const char* what, std::size_t got, std::size_t want) {
    if (got != want && err.empty())
      err = fmt::format("restart file {}: rank {} has {} values of '{}', {} expected (its per-rank "
                        "counts disagree)",
                        r.path(), me, got, what, want);
    return got == want;
  };
  err = read_fields_exact(r, me, p_);
  const std::size_t n = p_.n_owned;
  if (const std::string e = first_error(comm_, err); !e.empty()) throw InputError(e);
  std::vector<std::int64_t> counts, ghost_id;
  std::vector<std::uint32_t> idx;
  r.read_block("dem/ghost_channel_count", me, 1, counts);
  r.read_block("dem/ghost_send", me, 1, idx);
  r.read_block("dem/ghost_id", me, 1, ghost_id);
  ex_->restore_ghosts(p_, counts, idx); // agrees on its own checks
  int ok = p_.n_ghost == ghost_id.size() &&
           std::equal(ghost_id.begin(), ghost_id.end(), p_.id.begin() + std::ptrdiff_t(n));
  int all = 0;
  MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, comm_);
  if (!all)
    throw InputError(fmt::format("restart file {}: the ghost particles rebuilt from its send "
                                 "lists differ from the ones it recorded",
                                 r.path()));
  auto read_vec3 = [&](const char* name, std::vector<Vec3>& out) {
    r.read_block(name, me, 3, d);
    out.resize(d.size() / 3);
    unflat(d, out, 0, out.size());
  };
  lists_.contacts.clear();
  r.read_block("dem/pair_i", me, 1, lists_.contacts.i);
  r.read_block("dem/pair_j", me, 1, lists_.contacts.j);
  read_vec3("dem/pair_shear", lists_.contacts.shear);
  lists_.near.clear();
  if (models_.needs_near()) {
    r.read_block("dem/near_i", me, 1, lists_.near.i);
    r.read_block("dem/near_j", me, 1, lists_.near.j);
    need("dem/near_j", lists_.near.j.size(), lists_.near.i.size());
    const std::size_t total = p_.size();
    for (std::size_t k = 0; k < lists_.near.j.size() && err.empty(); ++k)
      if (lists_.near.i[k] >= total || lists_.near.j[k] >= total)
        err = fmt::format("restart file {}: a pair of rank {} refers to slot {} of {}", r.path(),
                          me, std::max(lists_.near.i[k], lists_.near.j[k]), total);
  }
  lists_.walls.clear();
  r.read_block("dem/wall_i", me, 1, lists_.walls.i);
  r.read_block("dem/wall_w", me, 1, lists_.walls.wall);
  read_vec3("dem/wall_shear", lists_.walls.shear);
  r.read_block("dem/wall_sqrt_m", me, 1, lists_.walls.sqrt_m);
  const std::size_t np = lists_.contacts.i.size(), nw = lists_.walls.i.size();
  if (need("dem/pair_j", lists_.contacts.j.size(), np) &&
      need("dem/pair_shear", lists_.contacts.shear.size(), np) &&
      need("dem/wall_w", lists_.walls.wall.size(), nw) &&
      need("dem/wall_shear", lists_.walls.shear.size(), nw) &&
      need("dem/wall_sqrt_m", lists_.walls.sqrt_m.size(), nw)) {
    const std::size_t total = p_.size();
    for (std::size_t k = 0; k < np && err.empty(); ++k)
      if (lists_.contacts.i[k] >= total || lists_.contacts.j[k] >= total)
        err = fmt::format("restart file {}: a pair of rank {} refers to slot {} of {}", r.path(),
                          me, std::max(lists_.contacts.i[k], lists_.contacts.j[k]), total);
    for (std::size_t k = 0; k < nw && err.empty(); ++k)
      if (lists_.walls.i[k] >= n || lists_.walls.wall[k] > 5)
        err = fmt::format("restart file {}: a wall contact of rank {} refers to slot {} of {}",
                          r.path(), me, lists_.walls.i[k], n);
  }
  std::vector<std::int64_t> cnt;
  r.read_block("dem/counters", me, 8, cnt);
  r.read_block("dem/max_overlap", me, 1, d);
  if (need("dem/counters", cnt.size(), 8) && need("dem/max_overlap", d.size(), 1)) {
    counters_ = {cnt[0], cnt[1], cnt[2], cnt[3], cnt[4], cnt[5]};
    overlap_.id = cnt[6], overlap_.partner = cnt[7];
    overlap_.max = d[0];
  }
  if (const std::string e = first_error(comm_, err); !e.empty()) throw InputError(e);
}

void Engine::restore_portable(const io::CheckpointReader& r) {
  // Every rank streams the whole particle table in chunks and keeps the particles whose centre
  // lies in its cells: nothing is gathered, memory stays one chunk above the owned particles.
  const std::int64_t total = n_global_;
  constexpr std::int64_t kChunk = 1 << 16;
  std::vector<double> buf;
  read_fields_portable(
      r, total, [&](const Vec3& x) { return dec_->owner(x) == dec_->rank(); }, p_);
  // Contact history by ids: keep the entries that name an owned particle.
  std::vector<std::int64_t> owned(p_.id.begin(), p_.id.begin() + std::ptrdiff_t(p_.n_owned));
  std::sort(owned.begin(), owned.end());
  auto mine = [&](std::int64_t q) { return std::binary_search(owned.begin(), owned.end(), q); };
  old_pairs_.clear(), old_walls_.clear();
  {
    // the tables are read in chunks of kChunk entries, every rank all of them (collective)
    auto chunks = [&](const char* count_of, auto&& body) {
      std::int64_t total_entries = 0;
      for (auto c : r.counts(count_of)) total_entries += c;
      for (std::int64_t s = 0; s < total_entries; s += kChunk)
        body(s, std::min(kChunk, total_entries - s));
    };
    std::vector<std::int64_t> a, b;
    std::vector<std::uint8_t> side;
    std::string bad; // the first malformed entry this rank kept
    std::vector<std::int32_t> wall;
    chunks("dem/contact_a", [&](std::int64_t s, std::int64_t m) {
      r.read("dem/contact_a", s, m, 1, a);
      r.read("dem/contact_b", s, m, 1, b);
      r.read("dem/contact_side", s, m, 1, side);
      r.read("dem/contact_shear", s, m, 3, buf);
      for (std::int64_t q = 0; q < m; ++q) {
        if (!mine(a[q]) && !mine(b[q])) continue;
        if (!(a[q] >= 0 && a[q] <= b[q] && b[q] < OldPair::kIdLimit && side[q] <= 2)) {
          if (bad.empty())
            bad =
                fmt::format("restart file {}: contact history entry {} names the particle ids "
                            "{} and {} with side {} (allowed: 0 <= a <= b < 2^61, side 0, 1 or 2)",
                            r.path(), s + q, a[q], b[q], int(side[q]));
          continue;
        }
        old_pairs_.push_back(
            OldPair::make(a[q], b[q], Vec3(buf[3 * q], buf[3 * q + 1], buf[3 * q + 2]), side[q]));
      }
    });
    if (const std::string e = first_error(comm_, bad); !e.empty()) throw InputError(e);
    chunks("dem/wall_contact_id", [&](std::int64_t s, std::int64_t m) {
      r.read("dem/wall_contact_id", s, m, 1, a);
      r.read("dem/wall_contact_wall", s, m, 1, wall);
      r.read("dem/wall_contact_shear", s, m, 3, buf);
      for (std::int64_t q = 0; q < m; ++q)
        if (mine(a[q]))
          old_walls_.push_back({a[q], wall[q], Vec3(buf[3 * q], buf[3 * q + 1], buf[3 * q + 2])});
    });
    std::sort(old_walls_.begin(), old_walls_.end(), [](const OldWall& u, const OldWall& q) {
      return u.id != q.id ? u.id < q.id : u.w < q.w;
    });
  }
  // Counters: the global sums go to rank 0 (counters() sums them again).
  std::vector<std::int64_t> cnt;
  std::int64_t g[6] = {0, 0, 0, 0, 0, 0};
  const auto nwriters = r.counts("dem/counters").size();
  r.read("dem/counters", 0, std::int64_t(nwriters), 8, cnt);
  for (std::size_t q = 0; q < nwriters; ++q)
    for (int k = 0; k < 6; ++k) g[k] += cnt[8 * q + std::size_t(k)];
  const bool root = dec_->rank() == 0;
  counters_ = {g[0] / std::int64_t(nwriters),
               root ? g[1] : 0,
               root ? g[2] : 0,
               root ? g[3] : 0,
               root ? g[4] : 0,
               root ? g[5] : 0};
  p_.compact();
  preloaded_history_ = true;
  const auto rebuilds = counters_.rebuilds;
  rebuild(); // lists for this layout; the forces f, t of the last step were read back
  counters_.rebuilds = rebuilds;
  overlap_.max = 0; // the watchdog of the next step looks at the next forces
}

} // namespace px::dem
