#pragma once
/// \file Matrix assembly through PETSc's coordinate interface (MatSetPreallocationCOOLocal +
/// MatSetValuesCOO): the first assembly records each entry's (row, column) in the local
/// numbering of the matrix's DMDA; every later one hands PETSc the values in the same order,
/// with no index translation or row search per entry. Repeated entries are summed. After the
/// first assembly only the values are kept (8 B an entry; PETSc holds the pattern).
#include "px/fluid/access.hpp"

#include <petscmat.h>
#include <vector>

namespace px::fluid {

class CooAssembly {
public:
  /// `dm` is the matrix's DMDA (its ghost corners give the local numbering); `capacity` bounds
  /// the entries of one assembly, so none allocates after construction.
  CooAssembly(DM dm, std::size_t capacity);
  /// Local index of grid point (i, j, k) of the matrix's DM.
  PetscInt local(int i, int j, int k) const { return PetscInt(lay_.at(i, j, k)); }
  /// Start an assembly of A.
  void begin() { n_ = 0; }
  /// Entry (row, col) += v, both local indices. Every assembly must add the same entries in
  /// the same order as the first.
  void add(PetscInt row, PetscInt col, double v) {
    if (n_ == v_.size()) overflow();
    if (!ready_) i_.push_back(row), j_.push_back(col);
    v_[n_++] = v;
  }
  /// Hand the values to A (collective; A is then assembled).
  void finish(Mat A);

private:
  [[noreturn]] void overflow() const;
  Layout lay_;
  std::vector<PetscInt> i_, j_;
  std::vector<PetscScalar> v_;
  std::size_t n_ = 0, count_ = 0; ///< entries of this assembly, and of the first
  bool ready_ = false;
};

} // namespace px::fluid
