#pragma once
/// \file Start PETSc with the command-line words CLI11 left over (the single-dash PETSc options
/// such as -ksp_type cg or -log_view), so they reach PETSc's options database.
#include <petscsys.h>
#include <string>
#include <vector>

namespace px {

/// PetscInitialize with argv0 followed by `extras`; returns PETSc's error code. The strings must
/// outlive PetscFinalize (PETSc may keep pointers into them).
inline PetscErrorCode initialize_petsc(char* argv0, std::vector<std::string>& extras) {
  std::vector<char*> argv{argv0};
  for (auto& x : extras) argv.push_back(x.data());
  argv.push_back(nullptr);
  int argc = int(argv.size()) - 1;
  char** a = argv.data();
  return PetscInitialize(&argc, &a, nullptr, nullptr);
}

} // namespace px
