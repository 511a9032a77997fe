#include "px/dem/field_io.hpp"

#include "px/core/error.hpp"
#include "px/io/checkpoint.hpp"

#include <algorithm>
#include <fmt/format.h>
#include <sstream>
#include <type_traits>

namespace px::dem {

namespace {

std::string dataset(const Field& f) {
  return "dem/" + f.spec.name;
}

/// The file's scalar type of a field (Vec3: three doubles per row).
template <class T> using Scalar = std::conditional_t<std::is_same_v<T, Vec3>, double, T>;

template <class T> const Scalar<T>* scalars(const std::vector<T>& a, std::size_t first = 0) {
  if (a.empty()) return nullptr;
  if constexpr (std::is_same_v<T, Vec3>)
    return a[first].data();
  else
    return a.data() + first;
}

/// row rows[q] of `in` (comp scalars each) into a[first + q]
template <class T>
void put_rows(const std::vector<Scalar<T>>& in, std::vector<T>& a, std::size_t first,
              const std::vector<std::size_t>& rows) {
  for (std::size_t q = 0; q < rows.size(); ++q) {
    const std::size_t s = rows[q];
    if constexpr (std::is_same_v<T, Vec3>)
      a[first + q] = Vec3(in[3 * s], in[3 * s + 1], in[3 * s + 2]);
    else
      a[first + q] = in[s];
  }
}

} // namespace

void write_fields(io::CheckpointWriter& w, const ParticleStore& p) {
  const std::size_t n = p.n_owned;
  std::string list;
  for (const Field& f : p.fields()) {
    if (!f.spec.checkpoint) continue;
    list +=
        fmt::format("{}\t{}{}\n", f.spec.name, f.spec.model, f.spec.resample ? "\tresample" : "");
    with_array(f, [&](const auto& a) { w.block(dataset(f), scalars(a), n, f.components()); });
  }
  w.attr("dem.fields", list);
}

void check_fields(const io::CheckpointReader& r, const ParticleStore& p) {
  struct Entry {
    std::string name, model;
    bool resample;
  };
  std::vector<Entry> in_file;
  if (r.has("dem.fields")) { // lines "name<TAB>model[<TAB>resample]"
    std::istringstream is(r.attr_string("dem.fields"));
    std::string line;
    while (std::getline(is, line))
      if (const auto tab = line.find('\t'); tab != std::string::npos) {
        std::string model = line.substr(tab + 1);
        const auto t2 = model.find('\t');
        const bool resample = t2 != std::string::npos && model.substr(t2 + 1) == "resample";
        if (t2 != std::string::npos) model.resize(t2);
        in_file.push_back({line.substr(0, tab), model, resample});
      }
  } else { // files written before the field table: look for each dataset
    for (const Field& f : p.fields())
      if (f.spec.checkpoint && r.has(dataset(f)))
        in_file.push_back({f.spec.name, f.spec.model, false});
  }
  for (const Field& f : p.fields()) {
    if (!f.spec.checkpoint || f.spec.resample) continue;
    const bool there = std::any_of(in_file.begin(), in_file.end(),
                                   [&](const Entry& e) { return e.name == f.spec.name; });
    if (!there)
      throw InputError(fmt::format(
          "restart file {}: this case's {} needs particle field '{}' ({}), which the file does "
          "not hold: it was written by a run without the {}",
          r.path(), f.spec.model, f.spec.name, f.spec.doc, f.spec.model));
  }
  for (const auto& [name, model, resample] : in_file) {
    const Field* f = p.find(name);
    if ((!f || !f->spec.checkpoint) && !resample)
      throw InputError(fmt::format("restart file {}: it holds particle field '{}' of the {}, "
                                   "which this case does not have (it was written by a run with "
                                   "the {})",
                                   r.path(), name, model, model));
  }
}

std::string read_fields_exact(const io::CheckpointReader& r, int rank, ParticleStore& p) {
  std::string err;
  r.read_block("dem/id", rank, 1, p.id);
  const std::size_t n = p.id.size();
  p.n_owned = n, p.n_ghost = 0;
  p.ensure_capacity(n);
  p.resize(n);
  for (const Field& f : p.fields()) {
    if (!f.spec.checkpoint || f.spec.name == "id") continue;
    if (f.spec.resample && !r.has(dataset(f))) continue; // stays zero: its model derives it
    with_array(f, [&](auto& a) {
      using T = typename std::remove_reference_t<decltype(a)>::value_type;
      std::vector<Scalar<T>> in;
      r.read_block(dataset(f), rank, f.components(), in);
      const std::size_t want = n * std::size_t(f.components());
      if (in.size() != want) {
        if (err.empty())
          err = fmt::format("restart file {}: rank {} has {} values of '{}', {} expected (its "
                            "per-rank counts disagree)",
                            r.path(), rank, in.size(), dataset(f), want);
        return;
      }
      // rows in storage order: the file's scalars are the array (a Vec3 is three packed doubles)
      if constexpr (std::is_same_v<T, Vec3>)
        std::copy(in.begin(), in.end(), a.data()->data());
      else
        std::copy(in.begin(), in.end(), a.begin());
    });
  }
  return err;
}

void read_fields_portable(const io::CheckpointReader& r, std::int64_t total,
                          const std::function<bool(const Vec3&)>& mine, ParticleStore& p) {
  constexpr std::int64_t kChunk = 1 << 16;
  std::vector<double> x;
  std::vector<std::size_t> keep;
  p.n_owned = 0, p.n_ghost = 0;
  for (std::int64_t a = 0; a < total; a += kChunk) {
    const std::int64_t m = std::min(kChunk, total - a);
    r.read("dem/x", a, m, 3, x);
    keep.clear();
    for (std::int64_t q = 0; q < m; ++q)
      if (mine(Vec3(x[3 * q], x[3 * q + 1], x[3 * q + 2]))) keep.push_back(std::size_t(q));
    const std::size_t first = p.n_owned;
    p.ensure_capacity(first + keep.size());
    p.resize(first + keep.size());
    p.n_owned = first + keep.size();
    for (const Field& f : p.fields()) {
      if (!f.spec.checkpoint || (f.spec.resample && !r.has(dataset(f)))) continue;
      with_array(f, [&](auto& arr) {
        using T = typename std::remove_reference_t<decltype(arr)>::value_type;
        if constexpr (std::is_same_v<T, Vec3>)
          if (&arr == &p.x) return put_rows<T>(x, arr, first, keep);
        std::vector<Scalar<T>> in;
        r.read(dataset(f), a, m, f.components(), in);
        put_rows<T>(in, arr, first, keep);
      });
    }
  }
}

} // namespace px::dem
