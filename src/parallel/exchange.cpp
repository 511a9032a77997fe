#include "px/parallel/exchange.hpp"

#include "px/core/error.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fmt/format.h>

namespace px::parallel {

namespace {
constexpr int kTagCount = 1000, kTagData = 2000, kTagMigrate = 3000;

struct Packer {
  std::vector<char>& b;
  template <class T> void put(const T& v) {
    const std::size_t n = b.size();
    b.resize(n + sizeof(T));
    std::memcpy(b.data() + n, &v, sizeof(T));
  }
  void put(const Vec3& v) { put(v[0]), put(v[1]), put(v[2]); }
};
struct Unpacker {
  const char* p;
  template <class T> T get() {
    T v;
    std::memcpy(&v, p, sizeof(T));
    p += sizeof(T);
    return v;
  }
  Vec3 vec() {
    const double a = get<double>(), b = get<double>(), c = get<double>();
    return {a, b, c};
  }
};
} // namespace

ParticleExchange::ParticleExchange(const grid::Decomposition& dec, double cutoff)
    : dec_(dec), cutoff_(cutoff) {
  const auto& P = dec.procs();
  const auto& c = dec.coord();
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        if (!dx && !dy && !dz) continue;
        Channel ch;
        ch.offset[0] = dx, ch.offset[1] = dy, ch.offset[2] = dz;
        const int d[3] = {dx, dy, dz};
        int to[3], from[3];
        bool send_ok = true, recv_ok = true;
        for (int k = 0; k < 3; ++k) {
          to[k] = c[k] + d[k], from[k] = c[k] - d[k];
          if (d[k] && P[k] == 1 && !dec.periodic(k)) send_ok = recv_ok = false;
          if (to[k] < 0 || to[k] >= P[k]) {
            if (!dec.periodic(k))
              send_ok = false;
            else {
              ch.shift[k] = -d[k] * dec.length()[k];
              to[k] = (to[k] + P[k]) % P[k];
            }
          }
          if (from[k] < 0 || from[k] >= P[k]) {
            if (!dec.periodic(k))
              recv_ok = false;
            else
              from[k] = (from[k] + P[k]) % P[k];
          }
        }
        if (send_ok) ch.send_rank = dec.rank_at(to[0], to[1], to[2]);
        if (recv_ok) ch.recv_rank = dec.rank_at(from[0], from[1], from[2]);
        if (!send_ok && !recv_ok) continue;
        for (int r : {ch.send_rank, ch.recv_rank})
          if (r >= 0 && r != dec.rank()) neighbours_.push_back(r);
        ch_.push_back(std::move(ch));
      }
  std::sort(neighbours_.begin(), neighbours_.end());
  neighbours_.erase(std::unique(neighbours_.begin(), neighbours_.end()), neighbours_.end());
  sbuf_.resize(ch_.size()), rbuf_.resize(ch_.size());
  mbuf_s_.resize(neighbours_.size()), mbuf_r_.resize(neighbours_.size());
}

void ParticleExchange::assign_owners(dem::ParticleStore& p, std::vector<int>& dest) {
  const Vec3& L = dec_.length();
  dest.resize(p.n_owned);
  int bad = 0;
  for (std::size_t i = 0; i < p.n_owned; ++i) {
    for (int k = 0; k < 2; ++k)
      if (dec_.periodic(k)) {
        if (p.x[i][k] < 0)
          p.x[i][k] += L[k];
        else if (p.x[i][k] >= L[k])
          p.x[i][k] -= L[k];
      }
    const int o = dec_.owner(p.x[i]);
    dest[i] = o;
    if (o != dec_.rank() && !std::binary_search(neighbours_.begin(), neighbours_.end(), o)) bad = 1;
  }
  int any_bad = 0;
  MPI_Allreduce(&bad, &any_bad, 1, MPI_INT, MPI_MAX, dec_.comm());
  if (any_bad)
    throw RuntimeFailure("a particle moved further than one block between two neighbour-list "
                         "rebuilds (blow-up): reduce dt or check the contact stiffness");
}

std::size_t ParticleExchange::migrate(dem::ParticleStore& p, dem::HistoryRows& hist,
                                      const std::vector<int>& dest) {
  MPI_Comm comm = dec_.comm();
  const std::size_t n = p.n_owned;
  p.n_ghost = 0; // ghosts are rebuilt after migration
  for (auto& b : mbuf_s_) b.clear();
  keep_.clear();
  std::size_t sent = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const int o = dest[i];
    if (o < 0) continue; // removed (Engine::remove_exits): neither kept nor sent
    if (o == dec_.rank()) {
      keep_.push_back(std::uint32_t(i));
      continue;
    }
    auto it = std::lower_bound(neighbours_.begin(), neighbours_.end(), o);
    Packer pk{mbuf_s_[it - neighbours_.begin()]};
    pk.put(p.id[i]), pk.put(p.type[i]), pk.put(p.radius[i]), pk.put(p.mass[i]);
    pk.put(p.inv_mass[i]), pk.put(p.inv_inertia[i]);
    pk.put(p.x[i]), pk.put(p.v[i]), pk.put(p.w[i]), pk.put(p.f[i]), pk.put(p.t[i]);
    if (p.ab2())
      pk.put(p.a_prev[i]), pk.put(p.v_prev[i]), pk.put(p.alpha_prev[i]), pk.put(p.w_prev[i]);
    if (p.fluid())
      pk.put(p.fl_v0[i]), pk.put(p.fl_a0[i]), pk.put(p.fl_k[i]), pk.put(p.fl_ku[i]),
          pk.put(p.fl_j[i]);
    const std::int64_t hb = hist.offset[i], he = hist.offset[i + 1];
    pk.put(std::int64_t(he - hb));
    for (auto q = hb; q < he; ++q) pk.put(hist.partner[q]), pk.put(hist.shear[q]);
    ++sent;
  }

  // Compact the kept particles and their history rows (stable: order is preserved).
  std::size_t q = 0, hq = 0;
  for (std::uint32_t i : keep_) {
    const std::int64_t hb = hist.offset[i], he = hist.offset[i + 1];
    if (q != i) p.copy(i, q);
    hist.offset[q] = std::int64_t(hq);
    for (auto r = hb; r < he; ++r, ++hq)
      hist.partner[hq] = hist.partner[r], hist.shear[hq] = hist.shear[r];
    ++q;
  }
  hist.offset.resize(q + 1);
  hist.offset[q] = std::int64_t(hq);
  hist.partner.resize(hq), hist.shear.resize(hq);
  p.n_owned = q;

  // Exchange sizes, then payloads, with every neighbour rank (fixed order).
  const std::size_t nn = neighbours_.size();
  std::vector<long> scount(nn), rcount(nn);
  std::vector<MPI_Request> req;
  req.reserve(4 * nn);
  for (std::size_t k = 0; k < nn; ++k) {
    scount[k] = long(mbuf_s_[k].size());
    req.emplace_back();
    MPI_Irecv(&rcount[k], 1, MPI_LONG, neighbours_[k], kTagMigrate, comm, &req.back());
  }
  for (std::size_t k = 0; k < nn; ++k) {
    req.emplace_back();
    MPI_Isend(&scount[k], 1, MPI_LONG, neighbours_[k], kTagMigrate, comm, &req.back());
  }
  MPI_Waitall(int(req.size()), req.data(), MPI_STATUSES_IGNORE);
  req.clear();
  for (std::size_t k = 0; k < nn; ++k) {
    mbuf_r_[k].resize(std::size_t(rcount[k]));
    req.emplace_back();
    MPI_Irecv(mbuf_r_[k].data(), int(rcount[k]), MPI_CHAR, neighbours_[k], kTagMigrate + 1, comm,
              &req.back());
  }
  for (std::size_t k = 0; k < nn; ++k) {
    req.emplace_back();
    MPI_Isend(mbuf_s_[k].data(), int(scount[k]), MPI_CHAR, neighbours_[k], kTagMigrate + 1, comm,
              &req.back());
  }
  MPI_Waitall(int(req.size()), req.data(), MPI_STATUSES_IGNORE);

  std::size_t incoming = 0; // bytes -> upper bound on particles: reserve once, no doubling
  for (std::size_t k = 0; k < nn; ++k) incoming += mbuf_r_[k].size();
  p.ensure_capacity(p.n_owned + incoming / (sizeof(std::int64_t) + 4 + 4 * 8 + 15 * 8));
  for (std::size_t k = 0; k < nn; ++k) {
    Unpacker u{mbuf_r_[k].data()};
    const char* end = mbuf_r_[k].data() + mbuf_r_[k].size();
    while (u.p < end) {
      const std::size_t i = p.n_owned;
      p.resize(i + 1);
      p.id[i] = u.get<std::int64_t>(), p.type[i] = u.get<std::int32_t>();
      p.radius[i] = u.get<double>(), p.mass[i] = u.get<double>();
      p.inv_mass[i] = u.get<double>(), p.inv_inertia[i] = u.get<double>();
      p.x[i] = u.vec(), p.v[i] = u.vec(), p.w[i] = u.vec(), p.f[i] = u.vec(), p.t[i] = u.vec();
      if (p.ab2())
        p.a_prev[i] = u.vec(), p.v_prev[i] = u.vec(), p.alpha_prev[i] = u.vec(),
        p.w_prev[i] = u.vec();
      if (p.fluid())
        p.fl_v0[i] = u.vec(), p.fl_a0[i] = u.vec(), p.fl_k[i] = u.get<double>(),
        p.fl_ku[i] = u.vec(), p.fl_j[i] = u.vec();
      const auto nh = u.get<std::int64_t>();
      for (std::int64_t h = 0; h < nh; ++h) {
        hist.partner.push_back(u.get<std::int64_t>());
        hist.shear.push_back(u.vec());
      }
      hist.offset.push_back(std::int64_t(hist.partner.size()));
      ++p.n_owned;
    }
  }
  p.resize(p.n_owned);
  return sent;
}

void ParticleExchange::build_ghosts(dem::ParticleStore& p) {
  const std::size_t n = p.n_owned;
  p.n_ghost = 0;
  const Vec3& lo = dec_.block_lo();
  const Vec3& hi = dec_.block_hi();
  for (auto& ch : ch_) {
    ch.send_idx.clear();
    if (ch.send_rank < 0) continue;
    for (std::size_t i = 0; i < n; ++i) {
      bool in = true;
      for (int k = 0; k < 3 && in; ++k) {
        if (ch.offset[k] > 0)
          in = p.x[i][k] >= hi[k] - cutoff_;
        else if (ch.offset[k] < 0)
          in = p.x[i][k] < lo[k] + cutoff_;
      }
      if (in) ch.send_idx.push_back(std::uint32_t(i));
    }
  }
  send_ghosts(p);
}

void ParticleExchange::ghost_lists(std::vector<std::int64_t>& counts,
                                   std::vector<std::uint32_t>& idx) const {
  counts.clear(), idx.clear();
  for (const auto& ch : ch_) {
    counts.push_back(std::int64_t(ch.send_idx.size()));
    idx.insert(idx.end(), ch.send_idx.begin(), ch.send_idx.end());
  }
}

void ParticleExchange::restore_ghosts(dem::ParticleStore& p,
                                      const std::vector<std::int64_t>& counts,
                                      const std::vector<std::uint32_t>& idx) {
  // Checked on every rank, then agreed on: a rank that threw alone would leave its neighbours
  // waiting in send_ghosts().
  std::string err;
  std::int64_t sum = 0;
  for (auto k : counts) sum += k < 0 ? std::int64_t(idx.size()) + 1 : k;
  if (counts.size() != ch_.size())
    err = fmt::format("restart: the checkpoint has {} ghost channels on rank {}, this layout {}",
                      counts.size(), dec_.rank(), ch_.size());
  else if (sum != std::int64_t(idx.size()))
    err = fmt::format("restart: the ghost channel counts of rank {} add up to {}, its send list "
                      "has {} entries",
                      dec_.rank(), sum, idx.size());
  else if (std::any_of(idx.begin(), idx.end(), [&](std::uint32_t i) { return i >= p.n_owned; }))
    err = fmt::format("restart: a ghost send list of rank {} refers to a particle it does not own",
                      dec_.rank());
  if (const std::string e = first_error(dec_.comm(), err); !e.empty()) throw InputError(e);
  std::size_t q = 0;
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    ch_[c].send_idx.assign(idx.begin() + std::ptrdiff_t(q),
                           idx.begin() + std::ptrdiff_t(q + std::size_t(counts[c])));
    q += std::size_t(counts[c]);
  }
  p.n_ghost = 0;
  send_ghosts(p);
}

void ParticleExchange::send_ghosts(dem::ParticleStore& p) {
  MPI_Comm comm = dec_.comm();
  const std::size_t n = p.n_owned;
  // counts
  std::vector<long> scount(ch_.size()), rcount(ch_.size(), 0);
  std::vector<MPI_Request> req;
  req.reserve(2 * ch_.size());
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    if (ch_[c].recv_rank < 0) continue;
    req.emplace_back();
    MPI_Irecv(&rcount[c], 1, MPI_LONG, ch_[c].recv_rank, kTagCount + int(c), comm, &req.back());
  }
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    if (ch_[c].send_rank < 0) continue;
    scount[c] = long(ch_[c].send_idx.size());
    req.emplace_back();
    MPI_Isend(&scount[c], 1, MPI_LONG, ch_[c].send_rank, kTagCount + int(c), comm, &req.back());
  }
  MPI_Waitall(int(req.size()), req.data(), MPI_STATUSES_IGNORE);
  std::size_t total = 0;
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    ch_[c].recv_start = n + total;
    ch_[c].recv_count = std::size_t(rcount[c]);
    total += ch_[c].recv_count;
  }
  p.ensure_capacity(n + total);
  p.resize(n + total);
  p.n_ghost = total;
  // static data: id, type, radius, mass as doubles (ids < 2^53 are exact in a double)
  constexpr int kStatic = 4;
  req.clear();
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    if (ch_[c].recv_rank < 0 || !ch_[c].recv_count) continue;
    rbuf_[c].resize(kStatic * ch_[c].recv_count);
    req.emplace_back();
    MPI_Irecv(rbuf_[c].data(), int(rbuf_[c].size()), MPI_DOUBLE, ch_[c].recv_rank,
              kTagData + int(c), comm, &req.back());
  }
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    if (ch_[c].send_rank < 0 || ch_[c].send_idx.empty()) continue;
    auto& b = sbuf_[c];
    b.clear();
    for (std::uint32_t i : ch_[c].send_idx)
      b.push_back(double(p.id[i])), b.push_back(p.type[i]), b.push_back(p.radius[i]),
          b.push_back(p.mass[i]);
    req.emplace_back();
    MPI_Isend(b.data(), int(b.size()), MPI_DOUBLE, ch_[c].send_rank, kTagData + int(c), comm,
              &req.back());
  }
  MPI_Waitall(int(req.size()), req.data(), MPI_STATUSES_IGNORE);
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    for (std::size_t k = 0; k < ch_[c].recv_count; ++k) {
      const std::size_t g = ch_[c].recv_start + k;
      const double* s = rbuf_[c].data() + kStatic * k;
      p.id[g] = std::int64_t(s[0]), p.type[g] = std::int32_t(s[1]);
      p.radius[g] = s[2], p.mass[g] = s[3];
      p.inv_mass[g] = 1.0 / s[3];
      p.inv_inertia[g] = 1.0 / (0.4 * s[3] * s[2] * s[2]);
    }
  }
  forward(p);
}

void ParticleExchange::forward(dem::ParticleStore& p) {
  MPI_Comm comm = dec_.comm();
  constexpr int kDyn = 9;
  MPI_Request req[52];
  int nr = 0;
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    if (ch_[c].recv_rank < 0 || !ch_[c].recv_count) continue;
    rbuf_[c].resize(kDyn * ch_[c].recv_count);
    MPI_Irecv(rbuf_[c].data(), int(rbuf_[c].size()), MPI_DOUBLE, ch_[c].recv_rank,
              kTagData + 100 + int(c), comm, &req[nr++]);
  }
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    const Channel& ch = ch_[c];
    if (ch.send_rank < 0 || ch.send_idx.empty()) continue;
    auto& b = sbuf_[c];
    b.resize(kDyn * ch.send_idx.size());
    double* o = b.data();
    for (std::uint32_t i : ch.send_idx) {
      const Vec3 xs = p.x[i] + ch.shift;
      o[0] = xs[0], o[1] = xs[1], o[2] = xs[2];
      o[3] = p.v[i][0], o[4] = p.v[i][1], o[5] = p.v[i][2];
      o[6] = p.w[i][0], o[7] = p.w[i][1], o[8] = p.w[i][2];
      o += kDyn;
    }
    MPI_Isend(b.data(), int(b.size()), MPI_DOUBLE, ch.send_rank, kTagData + 100 + int(c), comm,
              &req[nr++]);
  }
  MPI_Waitall(nr, req, MPI_STATUSES_IGNORE);
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    const double* s = rbuf_[c].data();
    for (std::size_t k = 0; k < ch_[c].recv_count; ++k, s += kDyn) {
      const std::size_t g = ch_[c].recv_start + k;
      p.x[g] = Vec3(s[0], s[1], s[2]);
      p.v[g] = Vec3(s[3], s[4], s[5]);
      p.w[g] = Vec3(s[6], s[7], s[8]);
    }
  }
}

} // namespace px::parallel
