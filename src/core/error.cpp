#include "px/core/error.hpp"

#include <fmt/format.h>

namespace px {

std::string first_error(MPI_Comm comm, const std::string& mine) {
  int rank = 0, size = 1;
  MPI_Comm_rank(comm, &rank);
  MPI_Comm_size(comm, &size);
  int who = mine.empty() ? size : rank, first = size;
  MPI_Allreduce(&who, &first, 1, MPI_INT, MPI_MIN, comm);
  if (first == size) return {};
  int n = rank == first ? int(mine.size()) : 0;
  MPI_Bcast(&n, 1, MPI_INT, first, comm);
  std::string msg = rank == first ? mine : std::string(std::size_t(n), '\0');
  MPI_Bcast(msg.data(), n, MPI_CHAR, first, comm);
  return msg;
}

void throw_petsc_error(PetscErrorCode ierr, const char* expr, const char* file, int line) {
  const char* text = nullptr;
  PetscErrorMessage(ierr, &text, nullptr);
  throw std::runtime_error(fmt::format("PETSc error {} ({}) in {} at {}:{}", int(ierr),
                                       text ? text : "?", expr, file, line));
}

} // namespace px
