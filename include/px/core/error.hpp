#pragma once
/// \file One error vocabulary: InputError for bad user input (collective: detected identically
/// on all ranks, reported once), RuntimeFailure for a numerical blow-up found by a watchdog, and
/// PX_CHECK_PETSC for PETSc return codes.
#include <mpi.h>
#include <petscsys.h>
#include <stdexcept>
#include <string>

namespace px {

/// Bad input in a case file, a restart file or on the command line. The message names the
/// file, key, value and what is allowed. Thrown on every rank alike.
class InputError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// A watchdog found the state unusable (NaN, huge overlap, particle out of the column, ...).
/// Detected collectively (the flag is reduced over ranks) so every rank throws together.
class RuntimeFailure : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// An output file (checkpoint, CSV series, frame) could not be written: full disk, a folder
/// without write permission, an I/O error. The message names the file and the cause. Detected
/// on one rank, agreed on by all (one reduction), so every rank throws together.
class OutputError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// Exit codes of px-hpc (docs/output.md, "Exit codes").
enum ExitCode : int {
  kExitOk = 0,
  kExitInput = 2,
  kExitBlowUp = 3,
  kExitInternal = 4,
  kExitStopped = 5, ///< stopped on SIGUSR1/SIGTERM after writing a checkpoint
  kExitOutput = 6   ///< output could not be written; the last complete checkpoint stays latest
};

/// Collective agreement on a rank-local failure: returns, on every rank, the message of the
/// lowest rank whose `mine` is not empty (empty when no rank failed). One MPI_Allreduce, plus a
/// broadcast of the message when a rank failed.
std::string first_error(MPI_Comm comm, const std::string& mine);

[[noreturn]] void throw_petsc_error(PetscErrorCode ierr, const char* expr, const char* file,
                                    int line);

} // namespace px

#define PX_CHECK_PETSC(expr)                                                                       \
  do {                                                                                             \
    PetscErrorCode px_ierr_ = (expr);                                                              \
    if (px_ierr_) ::px::throw_petsc_error(px_ierr_, #expr, __FILE__, __LINE__);                    \
  } while (0)
