/// The engine's set-up of the field table from the case and its state CSV: kept out of
/// engine.cpp so that the hot loops' translation unit holds only the step (GCC's inlining of the
/// Eigen kernels into the integrator loops changed when this code shared their unit: the
/// integration phase of dem-bed 100k took 1.45 s instead of 0.79 s for 300 steps).
#include "px/core/error.hpp"
#include "px/dem/engine.hpp"

#include <algorithm>
#include <fmt/format.h>
#include <mpi.h>
#include <type_traits>

namespace px::dem {

void declare_integrator_fields(const config::Case& c, ParticleStore& p) {
  if (c.run.integrator == config::Integrator::AdamsBashforth2) declare_ab2_history(p);
  if (predicted_dashpot(c)) declare_dashpot_predictor(p);
  if (spatial_sort(c)) declare_sort_key(p);
}

void declare_fields(const config::Case& c, ParticleStore& p) {
  declare_integrator_fields(c, p);
  for (const auto& m : build_force_models(c)) m->declare_fields(p);
}

void check_output_fields(const config::Case& c, const ParticleStore& p) {
  std::vector<std::string> optional;
  for (const Field& f : p.fields())
    if (!f.spec.output.empty() && !f.spec.output_always) optional.push_back(f.spec.output);
  for (const auto& name : c.output.particle_fields)
    if (std::find(optional.begin(), optional.end(), name) == optional.end())
      throw InputError(fmt::format("{}: output.particle_fields has '{}', which is not an optional "
                                   "particle field of this case; allowed: {}",
                                   c.file, name, fmt::join(optional, ", ")));
}

void Engine::write_state_csv(const std::string& path) const {
  // the columns: the fields with state_csv, in table order (a Vec3 "v" is vx, vy, vz; a
  // position x, y, z)
  std::vector<const Field*> cols;
  for (const Field& f : p_.fields())
    if (f.spec.state_csv) cols.push_back(&f);
  std::string buf;
  if (rank_ == 0) {
    std::vector<std::string> head;
    for (const Field* f : cols) {
      if (f->components() == 1)
        head.push_back(f->spec.name);
      else
        for (const char* k : {"x", "y", "z"})
          head.push_back(f->spec.position ? std::string(k) : f->spec.name + k);
    }
    buf = fmt::format("{}\n", fmt::join(head, ","));
  }
  // each rank's rows in id order (the store is in the canonical order, which may be spatial)
  std::vector<std::size_t> rows(p_.n_owned);
  for (std::size_t k = 0; k < rows.size(); ++k) rows[k] = k;
  std::sort(rows.begin(), rows.end(),
            [&](std::size_t a, std::size_t b) { return p_.id[a] < p_.id[b]; });
  for (const std::size_t i : rows) {
    for (std::size_t q = 0; q < cols.size(); ++q) {
      if (q) buf += ',';
      with_array(*cols[q], [&](const auto& a) {
        using T = typename std::remove_cvref_t<decltype(a)>::value_type;
        if constexpr (std::is_same_v<T, Vec3>)
          fmt::format_to(std::back_inserter(buf), "{:.17g},{:.17g},{:.17g}", a[i][0], a[i][1],
                         a[i][2]);
        else if constexpr (std::is_same_v<T, double>)
          fmt::format_to(std::back_inserter(buf), "{:.17g}", a[i]);
        else
          fmt::format_to(std::back_inserter(buf), "{}", a[i]);
      });
    }
    buf += '\n';
  }
  long long len = static_cast<long long>(buf.size()), off = 0;
  MPI_Exscan(&len, &off, 1, MPI_LONG_LONG, MPI_SUM, comm_);
  if (rank_ == 0) off = 0;
  MPI_File fh;
  if (MPI_File_open(comm_, path.c_str(), MPI_MODE_CREATE | MPI_MODE_WRONLY, MPI_INFO_NULL, &fh) !=
      MPI_SUCCESS) // collective: the same verdict on every rank
    throw OutputError(fmt::format("cannot open {} for writing", path));
  int ok = MPI_File_set_size(fh, 0) == MPI_SUCCESS &&
           MPI_File_write_at_all(fh, off, buf.data(), int(buf.size()), MPI_CHAR,
                                 MPI_STATUS_IGNORE) == MPI_SUCCESS;
  ok = MPI_File_close(&fh) == MPI_SUCCESS && ok;
  int all = 0;
  MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, comm_);
  if (!all) throw OutputError(fmt::format("cannot write {} (full disk?)", path));
}

} // namespace px::dem
