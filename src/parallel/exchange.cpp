#include "px/parallel/exchange.hpp"

#include "px/core/error.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fmt/format.h>
#include <stdexcept>
#include <string>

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
  cbuf_s_.resize(ch_.size()), cbuf_r_.resize(ch_.size());
  mbuf_s_.resize(neighbours_.size()), mbuf_r_.resize(neighbours_.size());
}

void ParticleExchange::assign_owners(dem::ParticleStore& p, std::vector<int>& dest) {
  const Vec3& L = dec_.length();
  dest.resize(p.n_owned);
  int bad = 0;
  for (std::size_t i = 0; i < p.n_owned; ++i) {
    for (int k = 0; k < 3; ++k)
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
  moving_.clear();
  for (const dem::Field& f : p.fields())
    if (f.spec.migrate) moving_.push_back(&f);
  std::size_t sent = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const int o = dest[i];
    if (o < 0) continue; // removed (Engine::remove_exits): neither kept nor sent
    if (o == dec_.rank()) {
      keep_.push_back(std::uint32_t(i));
      continue;
    }
    auto it = std::lower_bound(neighbours_.begin(), neighbours_.end(), o);
    auto& b = mbuf_s_[std::size_t(it - neighbours_.begin())];
    for (const dem::Field* f : moving_) {
      const std::size_t at = b.size(), nb = f->bytes();
      b.resize(at + nb);
      std::memcpy(b.data() + at, dem::field_bytes(*f, i), nb);
    }
    Packer pk{b};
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

  // Count the arriving particles (records are the migrating fields, then the history rows),
  // make room once, then unpack in buffer order.
  const std::size_t record = p.migrate_bytes();
  std::size_t arriving = 0;
  for (std::size_t k = 0; k < nn; ++k)
    for (const char *b = mbuf_r_[k].data(), *end = b + mbuf_r_[k].size(); b < end; ++arriving) {
      std::int64_t nh = 0;
      std::memcpy(&nh, b + record, sizeof nh);
      b += record + sizeof nh + std::size_t(nh) * (sizeof(std::int64_t) + sizeof(Vec3));
    }
  const std::size_t first = p.n_owned;
  p.ensure_capacity(first + arriving);
  p.resize(first + arriving);
  std::size_t i = first;
  for (std::size_t k = 0; k < nn; ++k) {
    Unpacker u{mbuf_r_[k].data()};
    const char* end = mbuf_r_[k].data() + mbuf_r_[k].size();
    for (; u.p < end; ++i) {
      for (const dem::Field* f : moving_) {
        std::memcpy(dem::field_bytes(*f, i), u.p, f->bytes());
        u.p += f->bytes();
      }
      const auto nh = u.get<std::int64_t>();
      for (std::int64_t h = 0; h < nh; ++h) {
        hist.partner.push_back(u.get<std::int64_t>());
        hist.shear.push_back(u.vec());
      }
      hist.offset.push_back(std::int64_t(hist.partner.size()));
    }
  }
  p.n_owned = i;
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
  // fields a ghost gets when it is made, as raw bytes, field after field
  setup_.clear(), refresh_.clear(), summed_.clear();
  std::size_t record = 0;
  for (const dem::Field& f : p.fields()) {
    if (f.spec.ghost == dem::GhostPolicy::AtSetup) setup_.push_back(&f), record += f.bytes();
    if (f.spec.ghost == dem::GhostPolicy::EveryStep) refresh_.push_back(&f);
    if (f.spec.ghost == dem::GhostPolicy::SumBack) summed_.push_back(&f);
  }
  req.clear();
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    if (ch_[c].recv_rank < 0 || !ch_[c].recv_count) continue;
    cbuf_r_[c].resize(record * ch_[c].recv_count);
    req.emplace_back();
    MPI_Irecv(cbuf_r_[c].data(), int(cbuf_r_[c].size()), MPI_BYTE, ch_[c].recv_rank,
              kTagData + int(c), comm, &req.back());
  }
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    if (ch_[c].send_rank < 0 || ch_[c].send_idx.empty()) continue;
    auto& b = cbuf_s_[c];
    b.resize(record * ch_[c].send_idx.size());
    char* o = b.data();
    for (const dem::Field* f : setup_) {
      const std::size_t nb = f->bytes();
      for (std::uint32_t i : ch_[c].send_idx) std::memcpy(o, dem::field_bytes(*f, i), nb), o += nb;
    }
    req.emplace_back();
    MPI_Isend(b.data(), int(b.size()), MPI_BYTE, ch_[c].send_rank, kTagData + int(c), comm,
              &req.back());
  }
  MPI_Waitall(int(req.size()), req.data(), MPI_STATUSES_IGNORE);
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    const char* s = cbuf_r_[c].data();
    for (const dem::Field* f : setup_) {
      const std::size_t nb = f->bytes();
      char* dst = dem::field_bytes(*f, ch_[c].recv_start);
      std::memcpy(dst, s, nb * ch_[c].recv_count);
      s += nb * ch_[c].recv_count;
    }
  }
  forward(p);
}

namespace {
/// Doubles per particle of the given real fields.
std::size_t reals(const std::vector<const dem::Field*>& fs) {
  std::size_t k = 0;
  for (const dem::Field* f : fs) k += std::size_t(f->components());
  return k;
}
/// The array of a real field as doubles (a Vec3 is three packed doubles).
double* doubles_of(const dem::Field& f) {
  return reinterpret_cast<double*>(dem::field_bytes(f, 0));
}
} // namespace

void ParticleExchange::forward(dem::ParticleStore& p) {
  (void)p; // the fields are reached through the table (refresh_, made by send_ghosts)
  forward_fields(refresh_);
}

void ParticleExchange::forward_field(dem::ParticleStore& p, std::string_view name) {
  const dem::Field* f = p.find(name);
  if (!f) throw std::logic_error("ParticleExchange::forward_field: no field " + std::string(name));
  one_.assign(1, f);
  forward_fields(one_);
}

void ParticleExchange::forward_fields(const std::vector<const dem::Field*>& fields) {
  MPI_Comm comm = dec_.comm();
  const std::size_t per = reals(fields);
  MPI_Request req[52];
  int nr = 0;
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    if (ch_[c].recv_rank < 0 || !ch_[c].recv_count) continue;
    rbuf_[c].resize(per * ch_[c].recv_count);
    MPI_Irecv(rbuf_[c].data(), int(rbuf_[c].size()), MPI_DOUBLE, ch_[c].recv_rank,
              kTagData + 100 + int(c), comm, &req[nr++]);
  }
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    const Channel& ch = ch_[c];
    if (ch.send_rank < 0 || ch.send_idx.empty()) continue;
    auto& b = sbuf_[c];
    b.resize(per * ch.send_idx.size());
    double* o = b.data();
    for (const dem::Field* f : fields) { // field after field
      const double* a = doubles_of(*f);
      if (f->components() == 1) {
        for (std::uint32_t i : ch.send_idx) *o++ = a[i];
      } else if (f->spec.position) {
        for (std::uint32_t i : ch.send_idx)
          for (int k = 0; k < 3; ++k) *o++ = a[3 * i + std::size_t(k)] + ch.shift[k];
      } else {
        for (std::uint32_t i : ch.send_idx)
          for (int k = 0; k < 3; ++k) *o++ = a[3 * i + std::size_t(k)];
      }
    }
    MPI_Isend(b.data(), int(b.size()), MPI_DOUBLE, ch.send_rank, kTagData + 100 + int(c), comm,
              &req[nr++]);
  }
  MPI_Waitall(nr, req, MPI_STATUSES_IGNORE);
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    const double* s = rbuf_[c].data();
    for (const dem::Field* f : fields) {
      const std::size_t m = std::size_t(f->components()) * ch_[c].recv_count;
      std::copy(s, s + m, doubles_of(*f) + std::size_t(f->components()) * ch_[c].recv_start);
      s += m;
    }
  }
}

void ParticleExchange::reverse(dem::ParticleStore& p) {
  (void)p;
  if (summed_.empty()) return;
  MPI_Comm comm = dec_.comm();
  const std::size_t per = reals(summed_);
  MPI_Request req[52];
  int nr = 0;
  // the ghosts of channel c came from its recv_rank: their values go back there, and the values
  // of this rank's particles sent on channel c come back from its send_rank
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    if (ch_[c].send_rank < 0 || ch_[c].send_idx.empty()) continue;
    sbuf_[c].resize(per * ch_[c].send_idx.size());
    MPI_Irecv(sbuf_[c].data(), int(sbuf_[c].size()), MPI_DOUBLE, ch_[c].send_rank,
              kTagData + 200 + int(c), comm, &req[nr++]);
  }
  for (std::size_t c = 0; c < ch_.size(); ++c) {
    if (ch_[c].recv_rank < 0 || !ch_[c].recv_count) continue;
    auto& b = rbuf_[c];
    b.resize(per * ch_[c].recv_count);
    double* o = b.data();
    for (const dem::Field* f : summed_) {
      const std::size_t m = std::size_t(f->components()) * ch_[c].recv_count;
      const double* a = doubles_of(*f) + std::size_t(f->components()) * ch_[c].recv_start;
      o = std::copy(a, a + m, o);
    }
    MPI_Isend(b.data(), int(b.size()), MPI_DOUBLE, ch_[c].recv_rank, kTagData + 200 + int(c), comm,
              &req[nr++]);
  }
  MPI_Waitall(nr, req, MPI_STATUSES_IGNORE);
  for (std::size_t c = 0; c < ch_.size(); ++c) { // fixed channel order: a canonical sum
    if (ch_[c].send_rank < 0 || ch_[c].send_idx.empty()) continue;
    const double* s = sbuf_[c].data();
    for (const dem::Field* f : summed_) {
      double* a = doubles_of(*f);
      const std::size_t nc = std::size_t(f->components());
      for (std::uint32_t i : ch_[c].send_idx)
        for (std::size_t k = 0; k < nc; ++k) a[nc * i + k] += *s++;
    }
  }
}

} // namespace px::parallel
