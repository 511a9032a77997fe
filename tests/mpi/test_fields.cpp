// The particle field table (dem/particles.hpp): every declared field, of every model and of each
// policy, walked through migration, ghost build, ghost refresh, the reverse sum, a permutation
// and an exact and a portable restart, at 1, 2 and 3 ranks. Every value is a pure function of
// (field, particle id, component, version), computed the same way where it is written and where
// it is checked, so the checks are bit for bit (EXPECT_EQ on doubles) with no tolerance: a field
// that one path forgot or scrambled shows up as the particle and field that differ.
#include "../test_util.hpp"
#include "px/core/error.hpp"
#include "px/dem/field_io.hpp"
#include "px/dem/particles.hpp"
#include "px/grid/decomposition.hpp"
#include "px/io/checkpoint.hpp"
#include "px/parallel/exchange.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <gtest/gtest.h>
#include <map>
#include <random>

using px::Vec3;
using px::dem::Field;
using px::dem::FieldType;
using px::dem::GhostPolicy;
using px::dem::ParticleStore;
using pxtest::world_rank;
using pxtest::world_size;

namespace {

constexpr std::int64_t kN = 400;     // particles
constexpr double kSum = 0.25;        // each ghost's contribution to the summed-back field
const Vec3 kSize(0.03, 0.02, 0.045); // domain; x periodic
constexpr double kCutoff = 0.004;

/// Every model's fields, and test fields for the policies no model uses yet.
void declare_all(ParticleStore& p) {
  px::dem::declare_ab2_history(p);
  px::dem::declare_drag_state(p);
  px::dem::declare_dashpot_predictor(p);
  p.add_field<double>({.name = "test_sum",
                       .unit = "-",
                       .doc = "summed back from ghosts",
                       .model = "test",
                       .ghost = GhostPolicy::SumBack});
  p.add_field<std::int32_t>({.name = "test_tag",
                             .unit = "-",
                             .doc = "copied at ghost set-up",
                             .model = "test",
                             .ghost = GhostPolicy::AtSetup});
  p.add_field<Vec3>({.name = "test_refresh",
                     .unit = "-",
                     .doc = "refreshed every step",
                     .model = "test",
                     .ghost = GhostPolicy::EveryStep});
  p.add_field<std::int64_t>({.name = "test_local",
                             .unit = "-",
                             .doc = "not checkpointed",
                             .model = "test",
                             .checkpoint = false});
}

/// The position of particle `id` at version 0 (before migration) or 1 (after): version 1 moves
/// every particle by 0.3 of the length in x (periodic) and 0.2 of the height in z, so most change
/// their owner, and none moves further than a neighbour block (blocks of 1/3 at 3 ranks).
Vec3 pos(std::int64_t id, int version) {
  double fx = double(id % 10) / 10 + 0.05, fz = double(id / 80) / 5 + 0.1;
  const double fy = double((id / 10) % 8) / 8 + 0.06;
  if (version) fx = fx < 0.7 ? fx + 0.3 : fx - 0.7, fz = fz < 0.6 ? fz + 0.2 : fz - 0.2;
  return Vec3(fx, fy, fz).cwiseProduct(kSize);
}

/// The value of component k of field number `field` of particle id at `version`.
double real_value(std::size_t field, std::int64_t id, int k, int version) {
  return 1.0 + double(id) * 1.0e-3 + double(field) * 0.0625 + double(k) * 1.0e-7 +
         double(version) * 17.0;
}
std::int64_t int_value(std::size_t field, std::int64_t id) {
  return id * 1000 + std::int64_t(field);
}

/// The version of a field's values at a stage of the walk.
struct Expect {
  int version_refreshed = 0; ///< of the EveryStep fields
  int position_version = 0;
  std::map<std::int64_t, int> sums; ///< id -> ghost copies (summed field), empty: not yet
  bool restored = false;            ///< read back from a checkpoint: fields not in it have none
};

void set_value(const ParticleStore& p, std::size_t fi, std::size_t i, int version) {
  const Field& f = p.fields()[fi];
  const std::int64_t id = p.id[i];
  px::dem::with_array(f, [&](auto& a) {
    using T = typename std::remove_reference_t<decltype(a)>::value_type;
    if constexpr (std::is_same_v<T, Vec3>)
      a[i] = Vec3(real_value(fi, id, 0, version), real_value(fi, id, 1, version),
                  real_value(fi, id, 2, version));
    else if constexpr (std::is_same_v<T, double>)
      a[i] = real_value(fi, id, 0, version);
    else
      a[i] = T(int_value(fi, id));
  });
}

/// Check every field of slot i (owned, or a ghost: then only the fields a ghost holds, and the
/// position up to the periodic image shift). Returns the number of differing fields.
int check_slot(const ParticleStore& p, std::size_t i, bool ghost, const Expect& e,
               const std::string& stage) {
  int bad = 0;
  const std::int64_t id = p.id[i];
  for (std::size_t fi = 0; fi < p.fields().size(); ++fi) {
    const Field& f = p.fields()[fi];
    const auto& s = f.spec;
    if (s.name == "id") continue;
    if (ghost && (s.ghost == GhostPolicy::None || s.ghost == GhostPolicy::SumBack)) continue;
    if (!ghost && s.name == "test_sum" && e.sums.empty()) continue;
    if (e.restored && !s.checkpoint) continue;
    const int version = s.ghost == GhostPolicy::EveryStep ? e.version_refreshed : 0;
    bool ok = true;
    px::dem::with_array(f, [&](const auto& a) {
      using T = typename std::remove_cvref_t<decltype(a)>::value_type;
      if constexpr (std::is_same_v<T, Vec3>) {
        if (s.name == "x" || s.name == "x0") {
          const Vec3 want = pos(id, e.position_version);
          for (int k = 0; k < 3; ++k) {
            const double L = kSize[k];
            ok = ok && (a[i][k] == want[k] ||
                        (ghost && k == 0 && (a[i][k] == want[k] + L || a[i][k] == want[k] - L)));
          }
        } else
          for (int k = 0; k < 3; ++k) ok = ok && a[i][k] == real_value(fi, id, k, version);
      } else if constexpr (std::is_same_v<T, double>) {
        if (s.name == "test_sum") {
          const auto it = e.sums.find(id);
          ok = a[i] == kSum * double(it == e.sums.end() ? 0 : it->second);
        } else
          ok = a[i] == real_value(fi, id, 0, version);
      } else
        ok = std::int64_t(a[i]) == int_value(fi, id);
    });
    if (!ok) {
      ++bad;
      ADD_FAILURE() << stage << ": rank " << world_rank() << ", particle " << id
                    << (ghost ? " (ghost)" : "") << ": field '" << s.name << "' differs";
    }
  }
  return bad;
}

int check_all(const ParticleStore& p, const Expect& e, const std::string& stage,
              bool ghosts = true) {
  int bad = 0;
  for (std::size_t i = 0; i < p.n_owned && bad < 5; ++i) bad += check_slot(p, i, false, e, stage);
  if (ghosts)
    for (std::size_t i = p.n_owned; i < p.size() && bad < 5; ++i)
      bad += check_slot(p, i, true, e, stage);
  return bad;
}

/// Each id owned exactly once over the ranks.
void expect_each_once(const ParticleStore& p, const std::string& stage) {
  std::vector<int> seen(kN, 0), all(kN, 0);
  for (std::size_t i = 0; i < p.n_owned; ++i) seen[std::size_t(p.id[i])] += 1;
  MPI_Allreduce(seen.data(), all.data(), int(kN), MPI_INT, MPI_SUM, MPI_COMM_WORLD);
  EXPECT_TRUE(std::all_of(all.begin(), all.end(), [](int k) { return k == 1; }))
      << stage << ": a particle is missing or owned twice";
}

px::config::Domain domain() {
  px::config::Domain d;
  d.size = kSize;
  d.periodic = {true, false};
  d.cells = {10, 6, 15};
  return d;
}

} // namespace

TEST(FieldTable, EveryFieldSurvivesEveryPathBitForBit) {
  const auto dom = domain();
  px::grid::Decomposition dec(MPI_COMM_WORLD, dom, {0, 0, 0}, kCutoff);
  px::parallel::ParticleExchange ex(dec, kCutoff);
  ParticleStore p;
  declare_all(p);
  // every policy is exercised: the table has at least one field of each
  for (auto g :
       {GhostPolicy::None, GhostPolicy::AtSetup, GhostPolicy::EveryStep, GhostPolicy::SumBack})
    EXPECT_TRUE(std::any_of(p.fields().begin(), p.fields().end(),
                            [&](const Field& f) { return f.spec.ghost == g; }));

  // set-up: each rank adds the particles it owns at version 0 and sets every field
  for (std::int64_t id = 0; id < kN; ++id)
    if (dec.owner(pos(id, 0)) == dec.rank()) {
      const std::size_t i = p.add(id, 0, 1e-3, 2500, pos(id, 0), Vec3(0, 0, 0), Vec3(0, 0, 0));
      for (std::size_t fi = 0; fi < p.fields().size(); ++fi) {
        const auto& n = p.fields()[fi].spec.name;
        if (n != "id" && n != "x" && n != "x0") set_value(p, fi, i, 0);
      }
    }
  Expect e;
  expect_each_once(p, "set-up");
  EXPECT_EQ(check_all(p, e, "set-up"), 0);

  // migration to the mirrored positions, with one contact-history row per particle
  for (std::size_t i = 0; i < p.n_owned; ++i) p.x[i] = pos(p.id[i], 1);
  px::dem::HistoryRows hist;
  hist.offset.push_back(0);
  for (std::size_t i = 0; i < p.n_owned; ++i) {
    hist.partner.push_back(p.id[i] + 7);
    hist.shear.push_back(Vec3(double(p.id[i]), 0.5, -1));
    hist.offset.push_back(std::int64_t(hist.partner.size()));
  }
  std::vector<int> dest;
  ex.assign_owners(p, dest);
  std::int64_t sent = std::int64_t(ex.migrate(p, hist, dest)), sent_all = 0;
  MPI_Allreduce(&sent, &sent_all, 1, MPI_INT64_T, MPI_SUM, MPI_COMM_WORLD);
  if (world_size() > 1) {
    EXPECT_GT(sent_all, kN / 4) << "the walk must move particles";
  }
  for (std::size_t i = 0; i < p.n_owned; ++i) p.x0[i] = p.x[i]; // as a rebuild does
  e.position_version = 1;
  expect_each_once(p, "migration");
  EXPECT_EQ(check_all(p, e, "migration"), 0);
  ASSERT_EQ(hist.offset.size(), p.n_owned + 1);
  for (std::size_t i = 0; i < p.n_owned; ++i) {
    ASSERT_EQ(hist.offset[i + 1] - hist.offset[i], 1);
    const auto q = std::size_t(hist.offset[i]);
    EXPECT_EQ(hist.partner[q], p.id[i] + 7);
    EXPECT_EQ(hist.shear[q], Vec3(double(p.id[i]), 0.5, -1));
  }

  // ghosts: made with the AtSetup and EveryStep fields, positions shifted across x periodic
  ex.build_ghosts(p);
  std::int64_t ng = std::int64_t(p.n_ghost), ng_all = 0;
  MPI_Allreduce(&ng, &ng_all, 1, MPI_INT64_T, MPI_SUM, MPI_COMM_WORLD);
  EXPECT_GT(ng_all, 20) << "the walk must make ghosts";
  EXPECT_EQ(check_all(p, e, "ghost build"), 0);

  // refresh: new values of the EveryStep fields on the owners reach the ghosts
  for (std::size_t fi = 0; fi < p.fields().size(); ++fi) {
    const auto& s = p.fields()[fi].spec;
    if (s.ghost == GhostPolicy::EveryStep && !s.position)
      for (std::size_t i = 0; i < p.n_owned; ++i) set_value(p, fi, i, 2);
  }
  ex.forward(p);
  e.version_refreshed = 2;
  EXPECT_EQ(check_all(p, e, "ghost refresh"), 0);

  // reverse: every ghost copy adds kSum onto its owner (owners start from zero)
  const Field* sum = p.find("test_sum");
  ASSERT_NE(sum, nullptr);
  auto& sv = *static_cast<std::vector<double>*>(sum->data);
  std::vector<int> copies(kN, 0), copies_all(kN, 0);
  for (std::size_t i = 0; i < p.size(); ++i) sv[i] = i < p.n_owned ? 0.0 : kSum;
  for (std::size_t i = p.n_owned; i < p.size(); ++i) copies[std::size_t(p.id[i])] += 1;
  MPI_Allreduce(copies.data(), copies_all.data(), int(kN), MPI_INT, MPI_SUM, MPI_COMM_WORLD);
  ex.reverse(p);
  for (std::int64_t id = 0; id < kN; ++id) e.sums[id] = copies_all[std::size_t(id)];
  EXPECT_EQ(check_all(p, e, "reverse sum", false), 0);

  // permutation of the owned particles (ghosts stay)
  std::vector<std::uint32_t> perm(p.n_owned);
  for (std::size_t k = 0; k < perm.size(); ++k) perm[k] = std::uint32_t(k);
  std::mt19937 rng(42 + unsigned(world_rank()));
  std::shuffle(perm.begin(), perm.end(), rng);
  const auto ids_before = p.id;
  p.permute_owned(perm);
  for (std::size_t k = 0; k < perm.size(); ++k) ASSERT_EQ(p.id[k], ids_before[perm[k]]);
  EXPECT_EQ(check_all(p, e, "permutation"), 0);

  // checkpoint: written by all ranks
  const std::string dir = fmt::format("{}/field-table-np{}", PX_BINARY_DIR, world_size());
  const std::string path = dir + "/fields.h5";
  if (world_rank() == 0) std::filesystem::create_directories(dir);
  MPI_Barrier(MPI_COMM_WORLD);
  {
    px::io::CheckpointWriter w(MPI_COMM_WORLD, path);
    w.attr("ranks", std::int64_t(world_size()));
    px::dem::write_fields(w, p);
    w.commit();
  }
  const px::io::CheckpointReader r(MPI_COMM_WORLD, path);
  Expect restored = e;
  restored.restored = true;
  { // exact: this rank's block, slot by slot
    ParticleStore q;
    declare_all(q);
    px::dem::check_fields(r, q);
    EXPECT_EQ(px::dem::read_fields_exact(r, world_rank(), q), "");
    ASSERT_EQ(q.n_owned, p.n_owned);
    EXPECT_TRUE(std::equal(q.id.begin(), q.id.end(), p.id.begin()));
    EXPECT_EQ(check_all(q, restored, "exact restart"), 0);
    const Field* local = q.find("test_local");
    ASSERT_NE(local, nullptr);
    EXPECT_FALSE(local->spec.checkpoint);
  }
  {
    // portable, on this layout: each rank keeps what it owns
    ParticleStore q;
    declare_all(q);
    px::dem::read_fields_portable(
        r, kN, [&](const Vec3& x) { return dec.owner(x) == dec.rank(); }, q);
    expect_each_once(q, "portable restart");
    EXPECT_EQ(check_all(q, restored, "portable restart"), 0);
  }
  {
    // portable, read by one rank alone (another rank count): the whole table
    const px::io::CheckpointReader one(MPI_COMM_SELF, path);
    ParticleStore q;
    declare_all(q);
    px::dem::read_fields_portable(
        one, kN, [](const Vec3&) { return true; }, q);
    EXPECT_EQ(q.n_owned, std::size_t(kN));
    EXPECT_EQ(check_all(q, restored, "portable restart on one rank"), 0);
  }
  // a case without a model's fields, or with one more, is refused naming the field and model
  {
    ParticleStore plain;
    try {
      px::dem::check_fields(r, plain);
      ADD_FAILURE() << "a file with the AB2 history accepted by a store without it";
    } catch (const px::InputError& err) {
      EXPECT_NE(std::string(err.what()).find("Adams-Bashforth 2 integrator"), std::string::npos)
          << err.what();
    }
    ParticleStore more;
    declare_all(more);
    more.add_field<double>(
        {.name = "test_new", .unit = "-", .doc = "a field the file lacks", .model = "new model"});
    try {
      px::dem::check_fields(r, more);
      ADD_FAILURE() << "a file without field 'test_new' accepted";
    } catch (const px::InputError& err) {
      EXPECT_NE(std::string(err.what()).find("'test_new'"), std::string::npos) << err.what();
    }
  }
}

TEST(FieldTable, ModelsThatAreOffDeclareAndAllocateNothing) {
  ParticleStore p;
  const std::size_t core = p.fields().size();
  for (int i = 0; i < 10; ++i) p.add(i, 0, 1e-3, 2500, Vec3(0, 0, 0), Vec3(1, 2, 3), Vec3(0, 0, 1));
  EXPECT_FALSE(p.ab2());
  EXPECT_FALSE(p.fluid());
  EXPECT_EQ(p.a_prev.capacity(), 0u);
  EXPECT_EQ(p.fl_k.capacity(), 0u);
  // core fields: id 8 + type 4 + 4 reals 32 + 6 vectors 144 = 188 bytes
  EXPECT_EQ(p.bytes_per_particle(), 188u);
  px::dem::declare_ab2_history(p);
  EXPECT_TRUE(p.ab2());
  EXPECT_EQ(p.fields().size(), core + 4);
  EXPECT_EQ(p.a_prev.size(), p.size()); // declared late: sized to the particles there are
  // a new particle's history starts from its init_from field (v_prev = v) or zero
  const std::size_t i = p.add(10, 0, 1e-3, 2500, Vec3(0, 0, 0), Vec3(4, 5, 6), Vec3(7, 8, 9));
  EXPECT_EQ(p.v_prev[i], Vec3(4, 5, 6));
  EXPECT_EQ(p.w_prev[i], Vec3(7, 8, 9));
  EXPECT_EQ(p.a_prev[i], Vec3(0, 0, 0));
  EXPECT_EQ(p.x0[i], p.x[i]);
  EXPECT_THROW(px::dem::declare_ab2_history(p), std::logic_error); // declared twice
  EXPECT_THROW(p.add_field<std::int32_t>({.name = "bad", .ghost = GhostPolicy::EveryStep}),
               std::logic_error); // an integer cannot be refreshed as reals
}
