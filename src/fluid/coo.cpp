#include "px/fluid/coo.hpp"

#include "px/core/error.hpp"
#include "px/core/memory.hpp"

#include <fmt/format.h>
#include <stdexcept>

namespace px::fluid {

CooAssembly::CooAssembly(DM dm, std::size_t capacity) {
  PetscInt gs[3], gm[3];
  PX_CHECK_PETSC(DMDAGetGhostCorners(dm, &gs[0], &gs[1], &gs[2], &gm[0], &gm[1], &gm[2]));
  lay_ = Layout{int(gs[0]), int(gs[1]), int(gs[2]), std::ptrdiff_t(gm[0]),
                std::ptrdiff_t(gm[0]) * std::ptrdiff_t(gm[1])};
  i_.reserve(capacity), j_.reserve(capacity);
  v_.resize(capacity);
}

void CooAssembly::overflow() const {
  throw std::logic_error(fmt::format("CooAssembly: more than its {} entries", v_.size()));
}

void CooAssembly::finish(Mat A) {
  if (!ready_) {
    // the first assembly fixes the pattern; PETSc keeps its own copy, so the indices go
    PX_CHECK_PETSC(MatSetPreallocationCOOLocal(A, PetscCount(n_), i_.data(), j_.data()));
    count_ = n_;
    release(i_), release(j_);
    ready_ = true;
  } else if (n_ != count_) {
    throw std::logic_error(
        fmt::format("CooAssembly: {} entries where the first assembly had {}", n_, count_));
  }
  PX_CHECK_PETSC(MatSetValuesCOO(A, v_.data(), INSERT_VALUES));
}

} // namespace px::fluid
