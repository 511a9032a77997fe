#include "px/core/error.hpp"

#include <fmt/format.h>

namespace px {

void throw_petsc_error(PetscErrorCode ierr, const char* expr, const char* file, int line) {
  const char* text = nullptr;
  PetscErrorMessage(ierr, &text, nullptr);
  throw std::runtime_error(fmt::format("PETSc error {} ({}) in {} at {}:{}", int(ierr),
                                       text ? text : "?", expr, file, line));
}

} // namespace px
